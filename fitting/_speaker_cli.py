"""``jtongue speaker fit`` and ``jtongue speaker show``.

``fit`` reads one speaker's contours (one CSV or image per shape, named by its file stem; a
folder stands for every CSV in it), fits them jointly (:func:`fitting._speaker.fit_speaker`)
and writes the speaker (``--out speaker.json``) and, next to it, the fit summary
``speaker.fit.json``: per shape the two-sided RMS and maximum, mesh volume, plausibility
violations, uncertainties and the target contour, so that ``show`` can print the RMS table and
draw the targets without the contours at hand.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jtongue import InputError

from ._cli import _check_out, _positive_int

#: The fit summary document written next to the speaker.
SUMMARY_FORMAT = "jtongue.SpeakerFit"
SUMMARY_VERSION = 1


def summary_path(speaker_path: str | Path) -> Path:
    """Where the fit summary of the speaker file ``speaker_path`` lives:
    ``<folder>/<stem>.fit.json``."""
    p = Path(speaker_path)
    return p.with_name(p.stem + ".fit.json")


def contour_files(arguments: Sequence[str]) -> dict[str, Path]:
    """The contour files the arguments name, keyed by file stem, in argument order (a folder:
    its ``*.csv`` files, sorted by name).

    Raises
    ------
    InputError
        A path that does not exist, a folder without CSV files, or two files with the same
        stem (naming both).
    """
    files: dict[str, Path] = {}
    for arg in arguments:
        p = Path(arg)
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() == ".csv" and q.is_file())
            if not found:
                raise InputError(f"contour folder {p} holds no .csv files")
        elif p.exists():
            found = [p]
        else:
            raise InputError(f"contour file {p} does not exist")
        for q in found:
            if q.stem in files:
                if files[q.stem].resolve() == q.resolve():
                    raise InputError(f"contour file {q} is given twice")
                raise InputError(f"two contours are named {q.stem!r}: {files[q.stem]} and {q} "
                                 "(shapes are named by file stem; rename one)")
            files[q.stem] = q
    return files


def read_contours(files: Mapping[str, Path]) -> dict[str, np.ndarray]:
    """One (N, 2) contour per file (:func:`fitting.io.read_contour`; a CSV with a frame column
    is a sequence, not one shape, and is refused)."""
    from .io import read_contour

    out = {}
    for name, path in files.items():
        frames = read_contour(path)
        if list(frames) != [None]:
            raise InputError(f"{path}: a frame column makes it a sequence of {len(frames)} "
                             "contours; a speaker takes one contour per file")
        out[name] = frames[None]
    return out


def _print_warnings(caught, command: str) -> None:
    seen = set()
    for w in caught:
        text = " ".join(str(w.message).split())  # one line each
        if text not in seen:
            seen.add(text)
            print(f"jtongue {command}: warning: {text}", file=sys.stderr)


def _fmt(values, digits: int = 1) -> str:
    return " ".join(f"{float(v):.{digits}f}" for v in np.asarray(values).ravel())


def _print_anatomy(speaker, shared_std: Mapping[str, float] | None = None) -> None:
    a = speaker.anatomy

    def pm(key: str) -> str:
        if not shared_std or key not in shared_std or not math.isfinite(shared_std[key]):
            return ""
        return f" +- {shared_std[key]:.2g}"

    print(f"speaker {speaker.name!r}: {len(speaker.names)} poses, palate "
          f"{getattr(speaker.palate, 'kind', 'sphere')}")
    print(f"  thickness    {a.thickness_mm:.2f} mm{pm('thickness')}")
    print(f"  rest lengths {_fmt(a.rest_lengths)} mm (anterior, middle, dorsal)")
    print(f"  rest widths  {_fmt(a.rest_widths)} mm (rows at vl1, vl2, vl3)")
    print(f"  volume       {speaker.volume_mm3:.0f} mm^3{pm('volume')}")


def _print_fit_table(summary: Mapping[str, Any], names: Sequence[str]) -> None:
    rms, mx, vol = summary["rms_mm"], summary["max_mm"], summary["volumes_mm3"]
    viol = summary.get("violations", {})
    width = max([5, *(len(n) for n in names)])
    print(f"{'shape':<{width}}  {'RMS mm':>7}  {'max mm':>7}  {'volume mm^3':>11}  violations")
    for n in names:
        print(f"{n:<{width}}  {rms[n]:7.3f}  {mx[n]:7.3f}  {vol[n]:11.0f}  "
              f"{len(viol.get(n, []))}")
    r = np.array([rms[n] for n in names])
    print(f"two-sided RMS median {np.median(r):.3f} mm, worst {r.max():.3f} mm; volume spread "
          f"{100 * summary['volume_spread']:.2f} %")


def _summary_document(fit, contours: Mapping[str, np.ndarray], speaker_file: Path) -> dict:
    doc = {"format": SUMMARY_FORMAT, "version": SUMMARY_VERSION,
           "speaker_file": speaker_file.name, **fit.to_dict()}
    doc["targets_mm"] = {n: np.asarray(c, dtype=float).round(4).tolist()
                         for n, c in contours.items()}
    return doc


def read_summary(path: Path, speaker) -> dict[str, Any]:
    """The fit summary at ``path`` checked against ``speaker`` (same pose names).

    Raises
    ------
    InputError
        Not a fit summary, an unknown version, missing fields, or poses that differ from the
        speaker's (the summary belongs to another fit).
    """
    from jtongue._io import read_json_source

    doc, where = read_json_source(str(path), "fit summary")
    if not isinstance(doc, Mapping) or doc.get("format") != SUMMARY_FORMAT:
        raise InputError(f"{where}: not a {SUMMARY_FORMAT} document")
    if doc.get("version") != SUMMARY_VERSION:
        raise InputError(f"{where}: unknown {SUMMARY_FORMAT} version {doc.get('version')!r}; "
                         f"this jtongue reads version {SUMMARY_VERSION}")
    for key in ("rms_mm", "max_mm", "volumes_mm3", "volume_spread"):
        if key not in doc:
            raise InputError(f"{where}: missing field {key!r}")
    for key in ("rms_mm", "max_mm", "volumes_mm3"):
        if not isinstance(doc[key], Mapping) or sorted(doc[key]) != sorted(speaker.names):
            raise InputError(f"{where}: field {key!r} does not list the speaker's poses "
                             f"({', '.join(speaker.names)}); it belongs to another fit")
    return dict(doc)


def cmd_speaker_fit(args: argparse.Namespace) -> int:
    from jtongue.geometry import read_palate_csv

    from ._speaker import fit_speaker
    from .plot import plot_speaker

    _check_out(args.out, (".json",), "the speaker file")
    _check_out(args.plot, (".png",), "the plot")
    out = Path(args.out)
    files = contour_files(args.contour)
    palate = None if args.palate is None else read_palate_csv(args.palate)
    # the warnings are printed once the fit stands: bad input is reported by its one error line
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        contours = read_contours(files)
        fit = fit_speaker(contours, palate, max_steps=args.max_steps, tip=args.tip,
                          name=args.name or out.stem)
    _print_warnings(caught, "speaker fit")
    fit.speaker.save(out)
    from jtongue._io import write_text_atomic

    write_text_atomic(summary_path(out),
                      json.dumps(_summary_document(fit, contours, out), indent=1) + "\n")
    if args.plot:
        from jtongue.render import save_figure

        save_figure(plot_speaker(fit.speaker, contours, rms=fit.rms_mm), args.plot)
    if args.json:
        print(json.dumps(fit.to_dict()))
    else:
        _print_fit_table(fit.to_dict(), fit.speaker.names)
        _print_anatomy(fit.speaker, fit.shared_std)
        state = "converged" if fit.converged else f"NOT converged ({fit.message})"
        print(f"{fit.steps} steps, {fit.seconds:.1f} s, {state}; wrote {out} and "
              f"{summary_path(out)}")
    return 0 if fit.converged else 1


def cmd_speaker_show(args: argparse.Namespace) -> int:
    import os

    from jtongue.speaker import Speaker

    _check_out(args.plot, (".png",), "the plot")
    path = Path(args.speaker)
    if not path.is_file():
        raise InputError(f"speaker file {path} does not exist")
    speaker = Speaker.load(path)
    spath = summary_path(path)
    summary = read_summary(spath, speaker) if os.path.isfile(spath) else None
    _print_anatomy(speaker, summary.get("shared_std") if summary else None)
    width = max([5, *(len(n) for n in speaker.names)])
    print(f"{'pose':<{width}}  {'tip x, y mm':>12}  {'lengths l1 l2 l3 mm':>19}  "
          f"{'angles a1 a2 a3 deg':>19}  width")
    for n in speaker.names:
        p = speaker.params(n)
        angles = np.degrees([float(p.a1), float(p.a2), float(p.a3)])
        print(f"{n:<{width}}  {float(p.x0):5.1f} {float(p.y0):6.1f}  "
              f"{float(p.l1):6.1f}{float(p.l2):6.1f}{float(p.l3):6.1f}   "
              f"{angles[0]:6.1f}{angles[1]:6.1f}{angles[2]:6.1f}    "
              f"{float(speaker.pose(n).width_scale):.2f}")
    if summary is not None:
        _print_fit_table(summary, speaker.names)
    if args.plot:
        from jtongue.render import save_figure

        from .plot import plot_speaker

        targets = summary.get("targets_mm") if summary else None
        contours = ({n: np.asarray(targets[n], dtype=float) for n in speaker.names
                     if n in targets} if isinstance(targets, Mapping) else None)
        rms = summary["rms_mm"] if summary else None
        save_figure(plot_speaker(speaker, contours, rms=rms), args.plot)
    return 0


def register(sub) -> None:
    p = sub.add_parser("speaker", help="fit one speaker's contours jointly; show a speaker",
                       description="A speaker: one anatomy (thickness, rest lengths and "
                                   "widths, volume) shared by every shape, one pose per shape.")
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True
    f = actions.add_parser("fit", help="fit contours of one speaker jointly",
                           description="Fit one speaker's contours (CSV x_mm,y_mm or images, "
                                       "one shape per file, named by the file's stem) jointly.")
    f.add_argument("contour", nargs="+",
                   help="contour files (x_mm,y_mm CSV or a digitisable image) or folders "
                        "(every .csv in them)")
    f.add_argument("--palate", metavar="PALATE.csv",
                   help="the speaker's traced palate outline in the contours' frame (CSV with "
                        "x_mm,y_mm and optionally landmark columns); default: no palate "
                        "constraint and the default palate in the speaker")
    f.add_argument("--out", required=True, metavar="speaker.json",
                   help="write the speaker here (and the fit summary as <stem>.fit.json "
                        "next to it)")
    f.add_argument("--plot", metavar="grid.png", help="one panel per shape: target, fit, "
                                                      "palate")
    f.add_argument("--json", action="store_true", help="print the fit summary as one JSON "
                                                       "object")
    f.add_argument("--tip", default="auto", choices=["auto", "visible", "missing"],
                   help="whether the contours reach the tip (default: decided per contour)")
    f.add_argument("--max-steps", type=_positive_int, default=100, metavar="N",
                   help="iterations of the joint solve (default 100)")
    f.add_argument("--name", help="the speaker's name (default: the stem of --out)")
    f.set_defaults(func=cmd_speaker_fit)
    s = actions.add_parser("show", help="print a speaker's anatomy, poses and fit",
                           description="Print the anatomy, the palate kind and every pose of a "
                                       "speaker file, and the fit's RMS table when its "
                                       "<stem>.fit.json sits next to it.")
    s.add_argument("speaker", metavar="speaker.json")
    s.add_argument("--plot", metavar="grid.png", help="draw every pose over the palate (and "
                                                      "its target, from the fit summary)")
    s.set_defaults(func=cmd_speaker_show)
