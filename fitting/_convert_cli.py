"""``jtongue convert``: any contour format -> our ``x_mm,y_mm,frame`` CSV."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from jtongue import InputError


def cmd_convert(args: argparse.Namespace) -> int:
    from .readers import write_contours_csv
    from .readers._api import _read

    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise InputError(f"cannot write {out}: the contours file must end in .csv")
    if not (out.parent if str(out.parent) else Path(".")).is_dir():
        raise InputError(f"cannot write {out}: folder {out.parent} does not exist")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        frames, _, fmt = _read(args.file, args.format, units=args.units,
                               mm_per_px=args.mm_per_px, origin_px=args.origin_px,
                               curve=args.curve)
    for w in caught:
        print(f"jtongue convert: warning: {w.message}", file=sys.stderr)
    write_contours_csv(frames, out)
    points = sum(len(p) for p in frames.values())
    print(f"{args.file} ({fmt}): {len(frames)} contour(s), {points} points -> {out}")
    return 0


def register(sub) -> None:
    from ._cli import add_format_arguments

    p = sub.add_parser("convert", help="convert a contour file to x_mm,y_mm,frame CSV",
                       description="Read a contour file in any supported format (see "
                                   "docs/formats.md) and write it as x_mm,y_mm,frame rows.")
    p.add_argument("file", help="the contour file")
    p.add_argument("--out", required=True, metavar="contours.csv", help="the CSV to write")
    add_format_arguments(p)
    p.add_argument("--curve", type=int, help="which curve of an overlay image")
    p.set_defaults(func=cmd_convert)
