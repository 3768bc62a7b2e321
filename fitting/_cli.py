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


def cmd_fit(args: argparse.Namespace) -> int:
    _check_out(args.out, (".json",), "the params file")
    _check_out(args.plot, (".png",), "the plot")
    from jtongue._io import write_text_atomic
    from jtongue.geometry import Palate, read_palate_csv

    from . import fit_contour, fit_contours
    from .io import read_contour

    # --palate alone: the default palate; --palate FILE.csv: a speaker's traced outline
    palate = (None if args.palate is None else
              Palate.default() if args.palate is True else read_palate_csv(args.palate))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        frames = read_contour(args.contour, curve=args.curve)
        if list(frames) == [None]:
            results = {None: fit_contour(frames[None], free=args.free, palate=palate,
                                         solver=args.solver, tip=args.tip, name=args.contour)}
        else:
            fits = fit_contours(list(frames.values()), free=args.free, palate=palate,
                                solver=args.solver, tip=args.tip, progress=not args.json,
                                workers=args.workers)
            results = dict(zip(frames, fits, strict=True))
    for w in caught:
        print(f"jtongue fit: warning: {w.message}", file=sys.stderr)
    if args.out:
        if list(results) == [None]:
            results[None].params.to_json(args.out)
        else:
            doc = {"format": "jtongue.ShapeParams-sequence", "version": 1,
                   "frames": {str(k): r.params.to_dict() for k, r in results.items()}}
            write_text_atomic(args.out, json.dumps(doc, indent=2) + "\n")
    if args.plot:
        from .plot import plot_fit, plot_fits

        if list(results) == [None]:
            plot_fit(results[None], args.plot, palate or Palate.default())
        else:
            plot_fits({f"frame {k}": r for k, r in results.items()}, args.plot, palate)
    if args.json:
        if list(results) == [None]:
            print(json.dumps(results[None].to_dict()))
        else:
            print(json.dumps({str(k): r.to_dict() for k, r in results.items()}))
    else:
        for k, r in results.items():
            label = "" if k is None else f"frame {k}: "
            state = "converged" if r.converged else f"NOT converged ({r.message})"
            noise = f", noise ~{r.noise_mm:.3f} mm" if math.isfinite(r.noise_mm) else ""
            tip = "" if r.tip_visible else ", tip not in the contour"
            print(f"{label}two-sided RMS {r.rms_mm:.3f} mm, max {r.max_mm:.3f} mm{noise}, "
                  f"{r.steps} steps{tip}, {state}")
    return 0 if all(r.converged for r in results.values()) else 1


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
                       description="Fit ShapeParams to a contour CSV (x_mm,y_mm[,frame]) or "
                                   "an image (digitised).")
    p.add_argument("contour", help="CSV file (x_mm,y_mm; a frame column means a sequence) or "
                                   "an image with a calibration sidecar")
    p.add_argument("--free", help="comma-separated fields to fit (default: the identifiable "
                                  "ones: x0,y0,l1,l2,l3,a1,a2,a3,V0)")
    p.add_argument("--out", metavar="params.json", help="write the fitted params")
    p.add_argument("--plot", metavar="fit.png", help="write a picture of the fit")
    p.add_argument("--json", action="store_true", help="print one JSON object")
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
    p.set_defaults(func=cmd_fit)
    q = sub.add_parser("presets", help="build or list the vowel presets")
    q.add_argument("action", choices=["build", "list"])
    q.add_argument("--out", help="folder for vowels.json (default: the package's presets)")
    q.add_argument("--no-context-table", action="store_true",
                   help="leave out the constrictions of every place on every vowel (speech "
                        "then solves them when it needs them)")
    q.set_defaults(func=cmd_presets)
