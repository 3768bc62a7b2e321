"""``jtongue convert``: any contour format -> our ``x_mm,y_mm,frame[,time_s]`` CSV."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from jtongue import InputError


def cmd_convert(args: argparse.Namespace) -> int:
    from .readers import write_contours_csv
    from .readers._api import _read_frames

    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise InputError(f"cannot write {out}: the contours file must end in .csv")
    if not (out.parent if str(out.parent) else Path(".")).is_dir():
        raise InputError(f"cannot write {out}: folder {out.parent} does not exist")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        frames = _read_frames(args.file, args.format, units=args.units,
                              mm_per_px=args.mm_per_px, origin_px=args.origin_px,
                              curve=args.curve, fps=args.fps)
    for w in caught:
        print(f"jtongue convert: warning: {w.message}", file=sys.stderr)
    write_contours_csv(frames, out)  # with a time_s column where the frames have times
    points = sum(len(p) for p in frames.points)
    timed = sum(t is not None for t in frames.times_s)
    times = f", {timed} with times" if timed else ""
    print(f"{args.file} ({frames.format}): {len(frames)} contour(s), {points} points{times} "
          f"-> {out}")
    return 0


def register(sub) -> None:
    from ._cli import add_format_arguments

    p = sub.add_parser("convert", help="convert a contour file to x_mm,y_mm,frame CSV",
                       description="Read a contour file in any supported format (see "
                                   "docs/formats.md) and write it as x_mm,y_mm,frame rows, "
                                   "with a time_s column (s) where the file gives times.")
    p.add_argument("file", help="the contour file")
    p.add_argument("--out", required=True, metavar="contours.csv", help="the CSV to write")
    add_format_arguments(p)
    p.add_argument("--curve", type=int, help="which curve of an overlay image")
    p.add_argument("--fps", type=float, metavar="HZ",
                   help="video frame rate: times of a DeepLabCut file's frames (index / fps)")
    p.set_defaults(func=cmd_convert)
