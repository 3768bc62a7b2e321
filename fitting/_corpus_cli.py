"""``jtongue corpus fit``: every frame of a corpus fitted on Dask, written to Parquet
(:func:`fitting.fit_corpus`)."""

from __future__ import annotations

import argparse
import sys

from ._cli import _positive_int, add_format_arguments


def cmd_corpus_fit(args: argparse.Namespace) -> int:
    from ._corpus import fit_corpus

    try:
        summary = fit_corpus(args.inputs, args.out, client=args.scheduler,
                             workers=args.workers, speaker=args.speaker, palate=args.palate,
                             free=args.free, solver=args.solver, tip=args.tip,
                             max_steps=args.max_steps, chunk=args.chunk,
                             format=args.format, units=args.units, mm_per_px=args.mm_per_px,
                             origin_px=args.origin_px, fps=args.fps, progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"jtongue corpus fit: interrupted; the frames written so far stay in "
              f"{args.out}, run the same command again to fit the rest", file=sys.stderr)
        return 130
    print(summary.text())
    return 1 if summary.failures else 0


def register(sub) -> None:
    p = sub.add_parser("corpus", help="fit a whole corpus on Dask into Parquet",
                       description="Fit every frame of a corpus of contour files on a Dask "
                                   "cluster (docs/corpus.md).")
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True
    f = actions.add_parser(
        "fit", help="fit every frame of the inputs, one Parquet row each",
        description="Fit every frame of every input (any contour format the readers take; "
                    "folders and glob patterns) and write one row per frame to a Parquet "
                    "dataset.  Rerunning with the same --out fits only the frames not yet "
                    "written; an input whose contents changed replaces its old rows.  Exit "
                    "status 1 when an input could not be read (listed, and in "
                    "OUT/_failures.parquet).")
    f.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="contour files, folders (every contour file under them) or quoted "
                        "glob patterns ('**' recursive)")
    f.add_argument("--out", required=True, metavar="results.parquet",
                   help="the dataset directory (created; partial runs stay readable)")
    engine = f.add_mutually_exclusive_group()
    engine.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask cluster of this scheduler (tcp://host:8786); "
                             "its workers need the project installed")
    engine.add_argument("--workers", type=_positive_int, metavar="N",
                        help="worker processes of the local cluster (default: one per core)")
    f.add_argument("--speaker", metavar="S.json",
                   help="fit in this speaker's anatomy: start from its rest pose, keep its "
                        "thickness, and keep inside its palate (unless --palate)")
    f.add_argument("--palate", metavar="P.csv",
                   help="keep the outline inside this palate (CSV with x_mm,y_mm and "
                        "optionally landmark columns; contours in its frame)")
    f.add_argument("--free", help="comma-separated fields to fit (default: the identifiable "
                                  "ones)")
    f.add_argument("--solver", default="levenberg-marquardt",
                   choices=["levenberg-marquardt", "gauss-newton", "bfgs"])
    f.add_argument("--tip", default="auto", choices=["auto", "visible", "missing"],
                   help="whether the contours reach the tip (default: decided per frame)")
    f.add_argument("--max-steps", type=_positive_int, default=256, metavar="N")
    f.add_argument("--chunk", type=_positive_int, metavar="N",
                   help="frames per task and partition (default 256; fixed for a dataset)")
    add_format_arguments(f)
    f.add_argument("--fps", type=float, metavar="HZ",
                   help="video frame rate, for the time column of inputs that number their "
                        "frames without times (DeepLabCut: index / fps)")
    f.add_argument("--quiet", action="store_true", help="no progress bar")
    f.set_defaults(func=cmd_corpus_fit)
