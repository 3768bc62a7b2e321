"""``jtongue fit`` and ``jtongue presets``."""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

from jtongue import InputError


def _check_out(path: str | None, suffixes: tuple[str, ...], what: str) -> None:
    if path is None:
        return
    p = Path(path)
    if not p.parent.is_dir():
        raise InputError(f"cannot write {path}: folder {p.parent} does not exist")
    if p.suffix.lower() not in suffixes:
        raise InputError(f"cannot write {path}: {what} must end in {' or '.join(suffixes)}")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def _origin(text: str) -> tuple[float, float]:
    try:
        col, row = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be COL,ROW (two numbers), got {text!r}") from None
    return col, row


def add_format_arguments(p: argparse.ArgumentParser) -> None:
    """``--format``, ``--units``, ``--mm-per-px`` and ``--origin-px`` of the contour readers."""
    from .readers import FORMATS

    p.add_argument("--format", default="auto", choices=["auto", *FORMATS],
                   help="the file's format (default: told by its content)")
    p.add_argument("--units", choices=["mm", "cm", "m", "px"],
                   help="unit of the file's numbers (default: the format's; mm for tables)")
    p.add_argument("--mm-per-px", type=float, metavar="S",
                   help="pixel size for pixel coordinates (DeepLabCut, EdgeTrak, --units px)")
    p.add_argument("--origin-px", type=_origin, metavar="COL,ROW",
                   help="pixel of the mm origin (default 0,0; rows grow downwards)")


def cmd_fit(args: argparse.Namespace) -> int:
    _check_out(args.out, (".json",), "the params file")
    _check_out(args.plot, (".png",), "the plot")
    from jtongue.geometry import Palate, read_palate_csv

    from . import fit_contour, fit_contours
    from ._points_cli import apply_orientation
    from .readers._api import _read

    # --palate alone: the default palate; --palate FILE.csv: a speaker's traced outline
    palate = (None if args.palate is None else
              Palate.default() if args.palate is True else read_palate_csv(args.palate))
    if args.sensors is not None:
        return _fit_sensors(args, palate)
    if args.speaker is not None or args.sensor_axes is not None:
        raise InputError("--speaker and --sensor-axes belong to sensor fits: give --sensors "
                         "NAME=CHANNEL,... for an EMA recording")
    calibration = None
    if args.calibrate:
        from data_synthetic.calibration import calibration_from_cli

        calibration = calibration_from_cli(args.calibrate)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        frames, _, _ = _read(args.contour, args.format, units=args.units,
                             mm_per_px=args.mm_per_px, origin_px=args.origin_px,
                             curve=args.curve, calibration=calibration)
        frames = apply_orientation(args, frames)
        if len(frames) == 1:  # one contour: one result, printed as one object
            (points,) = frames.values()
            from ._cache import quick_compile

            with quick_compile():  # one fit: a cheaper compile beats faster solver steps
                results = {None: fit_contour(points, free=args.free, palate=palate,
                                             solver=args.solver, tip=args.tip,
                                             name=args.contour)}
        else:
            fits = fit_contours(list(frames.values()), free=args.free, palate=palate,
                                solver=args.solver, tip=args.tip, progress=not args.json,
                                workers=args.workers)
            results = dict(zip(frames, fits, strict=True))
    for w in caught:
        print(f"jtongue fit: warning: {w.message}", file=sys.stderr)
    _write_outputs(args, results, palate, sequence=list(results) != [None])
    if args.json:
        if list(results) == [None]:
            print(json.dumps(results[None].to_dict()))
        else:
            print(json.dumps([{"frame": str(k), **r.to_dict()} for k, r in results.items()]))
    else:
        for k, r in results.items():
            label = "" if k is None else f"frame {k}: "
            state = "converged" if r.converged else f"NOT converged ({r.message})"
            noise = f", noise ~{r.noise_mm:.3f} mm" if math.isfinite(r.noise_mm) else ""
            tip = "" if r.tip_visible else ", tip not in the contour"
            print(f"{label}two-sided RMS {r.rms_mm:.3f} mm, max {r.max_mm:.3f} mm{noise}, "
                  f"{r.steps} steps{tip}, {state}")
    return 0 if all(r.converged for r in results.values()) else 1


#: The recording's columns of sagittal x (anterior) and y (up) by format, when
#: ``--sensor-axes`` is not given: Carstens' AG500/AG501 keep z vertical (x, y horizontal);
#: EST tracks (mngu0, MOCHA-TIMIT) and Haskins' HPRC files put x anterior-posterior and y
#: (or the second column) vertical.
_SENSOR_AXES = {"carstens-pos": "x,z"}


def _sensor_axes(text: str) -> tuple[tuple[int, int], tuple[float, float]]:
    """``"x,z"`` or ``"-x,z"`` -> the columns and signs of the sagittal x and y."""
    cols, signs = [], []
    for part in text.split(","):
        part = part.strip().lower()
        sign = -1.0 if part.startswith("-") else 1.0
        name = part.lstrip("+-")
        if name not in ("x", "y", "z"):
            raise InputError(f"--sensor-axes: expected two of x, y, z (each optionally with -), "
                             f"e.g. x,z or -x,z; got {text!r}")
        cols.append("xyz".index(name))
        signs.append(sign)
    if len(cols) != 2 or cols[0] == cols[1]:
        raise InputError(f"--sensor-axes: expected two different axes, e.g. x,z; got {text!r}")
    return (cols[0], cols[1]), (signs[0], signs[1])


def _fit_sensors(args: argparse.Namespace, palate) -> int:
    """``jtongue fit RECORDING --sensors TT=ch3,...``: the whole tongue from EMA sensors."""
    import numpy as np

    from jtongue.speaker import Speaker

    from . import fit_points_sequence
    from ._points_cli import apply_orientation, parse_sensors, sensor_points
    from .readers import read_sensors

    if args.calibrate or args.curve is not None:
        raise InputError("--calibrate and --curve are for images, not sensor recordings")
    mapping = parse_sensors(args.sensors)
    recording = read_sensors(args.contour, args.format, units=args.units)
    axes_text = args.sensor_axes or _SENSOR_AXES.get(recording.format, "x,y")
    axes, signs = _sensor_axes(axes_text)
    points = sensor_points(recording, mapping, axes=axes) * np.asarray(signs)
    points = apply_orientation(args, {"sensors": points})["sensors"]
    speaker = Speaker.load(args.speaker) if args.speaker else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fits = fit_points_sequence(points, list(mapping), speaker=speaker,
                                   palate=palate if palate is not None else None)
    for w in caught:
        print(f"jtongue fit: warning: {w.message}", file=sys.stderr)
    times = np.asarray(recording.times_s, dtype=float)
    results = {f"{t:.4f}": r for t, r in zip(times, fits, strict=True)}
    _write_outputs(args, results, palate, sequence=True)
    if args.json:
        print(json.dumps([{"frame": i, "time_s": float(t), **r.to_dict()}
                          for i, (t, r) in enumerate(zip(times, fits, strict=True))]))
    else:
        rms = np.array([r.rms_mm for r in fits])
        bad = sum(not r.converged for r in fits)
        std = np.array([float(np.mean(r.outline_std_mm)) for r in fits])
        print(f"{len(fits)} samples of {len(mapping)} sensors ({', '.join(mapping)}; axes "
              f"{axes_text}): sensor RMS median {np.median(rms):.3f} mm, worst "
              f"{rms.max():.3f} mm; outline std mean {std.mean():.2f} mm; "
              + ("all converged" if not bad else f"{bad} NOT converged"))
    return 0 if all(r.converged for r in fits) else 1


def _write_outputs(args: argparse.Namespace, results: dict, palate, *, sequence: bool) -> None:
    """``--out`` and ``--plot`` of a fit (one result keyed None, or a sequence)."""
    from jtongue._io import write_text_atomic
    from jtongue.geometry import Palate

    if args.out:
        if not sequence:
            results[None].params.to_json(args.out)
        else:
            doc = {"format": "jtongue.ShapeParams-sequence", "version": 1,
                   "frames": {str(k): r.params.to_dict() for k, r in results.items()}}
            write_text_atomic(args.out, json.dumps(doc, indent=2) + "\n")
    if args.plot:
        from .plot import plot_fit, plot_fits

        if not sequence:
            plot_fit(results[None], args.plot, palate or Palate.default())
        else:
            plot_fits({f"frame {k}": r for k, r in results.items()}, args.plot, palate)


def cmd_presets(args: argparse.Namespace) -> int:
    from jtongue import presets

    if args.action == "list":
        for name in presets.names() + presets.consonants():
            e = presets.info(name)
            if "place" in e:  # a consonant of the speaker
                print(f"{name:3s} {e['place']} constriction, gap {e['gap_mm']:g} mm")
                continue
            rms = e.get("rms_mm")
            print(f"{name:3s} /{e['ipa']}/ {e['word']:7s} rms "
                  + (f"{rms:.3f} mm" if rms is not None else "n/a"))
        return 0
    from .presets import build_presets

    out = args.out
    if out is not None and not Path(out).is_dir():
        raise InputError(f"preset folder {out} does not exist")
    path, results = build_presets(out)
    for name, r in results.items():
        print(f"{name}: two-sided RMS {r.rms_mm:.3f} mm (max {r.max_mm:.3f})")
    print(f"wrote {path} and {path.with_suffix('.png')}")
    from .presets import build_speaker

    spath, fit = build_speaker(out, context_table=not args.no_context_table)
    rms = list(fit.rms_mm.values())
    print(f"one speaker (joint fit): two-sided RMS median {sorted(rms)[len(rms) // 2]:.3f} mm, "
          f"worst {max(rms):.3f} mm, volume spread {100 * fit.volume_spread:.2f} %, "
          f"thickness {fit.speaker.anatomy.thickness_mm:.1f} mm")
    table = "" if args.no_context_table else ", and every place on every vowel"
    print(f"wrote {spath} (vowels and the consonants by contact{table})")
    return 0


def register(sub) -> None:
    p = sub.add_parser("fit", help="fit shape parameters to a sagittal contour",
                       description="Fit ShapeParams to a contour file (x_mm,y_mm[,frame], "
                                   "GetContours, EdgeTrak, AAA, DeepLabCut, ...; see "
                                   "docs/formats.md) or an image (digitised).")
    p.add_argument("contour", help="contour file (a CSV x_mm,y_mm with a frame column, or any "
                                   "file with several frames, is a sequence) or an image with "
                                   "a calibration sidecar")
    add_format_arguments(p)
    p.add_argument("--free", help="comma-separated fields to fit (default: the identifiable "
                                  "ones: x0,y0,l1,l2,l3,a1,a2,a3,V0)")
    p.add_argument("--out", metavar="params.json", help="write the fitted params")
    p.add_argument("--plot", metavar="fit.png", help="write a picture of the fit")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (a list of them, each with its frame, for a "
                        "sequence)")
    p.add_argument("--solver", default="levenberg-marquardt",
                   choices=["levenberg-marquardt", "gauss-newton", "bfgs"])
    p.add_argument("--palate", nargs="?", const=True, metavar="PALATE.csv",
                   help="keep the outline inside a palate (contour in its frame): the default "
                        "one, or a speaker's traced outline (CSV with x_mm,y_mm and optionally "
                        "landmark columns)")
    p.add_argument("--curve", type=int, help="which curve of an overlay image (1-7)")
    p.add_argument("--tip", default="auto", choices=["auto", "visible", "missing"],
                   help="whether the contour reaches the tip (default: read from its end, "
                        "and tried the other way when the fit ends well above the noise)")
    p.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                   help="fit a sequence in N CPU processes (default 1; one per core is the "
                        "fastest for long sequences)")
    p.add_argument("--calibrate", action="append", metavar="PX,PY=MMX,MMY",
                   help="an image without a sidecar: a pixel and its position in mm (give "
                        "two or more; see jtongue digitize)")
    from ._points_cli import add_orientation_options

    add_orientation_options(p)
    e = p.add_argument_group("sensors (EMA recordings: Carstens .pos, EST .ema, HPRC .mat)")
    e.add_argument("--sensors", metavar="TT=ch3,TB=ch4,TD=ch5",
                   help="the tongue sensors and their channels: the whole tongue is fitted "
                        "to them, sample by sample (names: TT, TB, TD, TR, or T1-T3)")
    e.add_argument("--sensor-axes", metavar="X,Y",
                   help="the recording's axes that hold the sagittal x (anterior) and y (up), "
                        "each optionally negated, e.g. x,z or -x,z (default: x,z for "
                        "Carstens, x,y otherwise)")
    e.add_argument("--speaker", metavar="S.json",
                   help="whose tongue (anatomy and poses) the sensors are on (default: the "
                        "bundled speaker)")
    p.set_defaults(func=cmd_fit)
    q = sub.add_parser("presets", help="build or list the vowel presets")
    q.add_argument("action", choices=["build", "list"])
    q.add_argument("--out", help="folder for vowels.json (default: the package's presets)")
    q.add_argument("--no-context-table", action="store_true",
                   help="leave out the constrictions of every place on every vowel (speech "
                        "then solves them when it needs them)")
    q.set_defaults(func=cmd_presets)
