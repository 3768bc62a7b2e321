"""``jtongue synth`` (write the figure-4 image dataset) and ``jtongue digitize`` (image -> CSV).

Top-level imports stay light: the work is imported inside the handlers.
"""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    """Add the ``synth`` and ``digitize`` subcommands to the ``jtongue`` parser."""
    synth = subparsers.add_parser(
        "synth",
        help="write the figure-4 vowel images (clean + degraded) with their sidecars",
        description="Render the seven figure-4 vowel outlines and their overlay as clean PNGs "
                    "and seeded degraded JPEGs, each with a NAME.json sidecar (calibration and "
                    "ground truth). The same seed writes byte-identical files.",
    )
    synth.add_argument("--out", required=True, help="output folder (created if missing)")
    synth.add_argument("--seed", type=int, default=0, help="seed of the degradations (default 0)")
    synth.add_argument("--only", nargs="+", metavar="NAME",
                       help="write only these images (IY IH EH AE AA UH UW overlay)")
    synth.set_defaults(func=_synth)

    dig = subparsers.add_parser(
        "digitize",
        help="digitise a tongue contour from an image into an x_mm,y_mm CSV",
        description="Trace the curve of a contour image (root -> tip) and write it in mm. The "
                    "calibration is read from the sidecar NAME.json next to the image unless "
                    "--calibration is given.",
    )
    dig.add_argument("image", help="PNG/JPEG image of the contour")
    dig.add_argument("--calibration", help="calibration JSON (mm_per_px, origin_px, ...)")
    dig.add_argument("--calibrate", action="append", metavar="PX,PY=MMX,MMY",
                     help="a known point: pixel column,row = x,y in mm; two or more replace "
                          "the sidecar (2: similarity, 3+: least-squares affine). Without "
                          "a sidecar or points the axis ticks are read")
    dig.add_argument("--curve", type=int, help="curve index (1-7 on the figure-4 overlay; "
                                                "else the K-th candidate, longest first)")
    dig.add_argument("--color", help="colour of the curve (e.g. red, '#0030ff', k)")
    dig.add_argument("--style", choices=("solid", "dashed", "dotted", "dashdot"),
                     help="line style of the curve")
    dig.add_argument("--spacing-mm", type=float, default=0.5, help="point spacing (mm)")
    dig.add_argument("--out", required=True, help="output CSV path")
    dig.set_defaults(func=_digitize)


def _synth(args: argparse.Namespace) -> int:
    from .dataset import IMAGE_NAMES, write_dataset

    names = tuple(args.only) if args.only else IMAGE_NAMES
    files = write_dataset(args.out, seed=args.seed, names=names)
    print(f"wrote {len(files)} files to {args.out} (seed {args.seed})")
    return 0


def _digitize(args: argparse.Namespace) -> int:
    from jtongue._io import write_text_atomic

    from .calibration import calibration_from_cli
    from .digitize import trace
    from .outlines import arc_length

    if args.calibrate and args.calibration:
        from jtongue import InputError

        raise InputError("give either --calibration FILE or --calibrate points, not both")
    cal = calibration_from_cli(args.calibrate) if args.calibrate else args.calibration
    result = trace(args.image, cal, args.curve, color=args.color, style=args.style,
                   spacing_mm=args.spacing_mm)
    rows = "".join(f"{x:.4f},{y:.4f}\n" for x, y in result.points_mm)
    write_text_atomic(args.out, "x_mm,y_mm\n" + rows)
    pts = result.points_mm
    print(f"{args.out}: {len(pts)} points, {arc_length(pts):.1f} mm, root ({pts[0, 0]:.1f}, "
          f"{pts[0, 1]:.1f}) -> tip ({pts[-1, 0]:.1f}, {pts[-1, 1]:.1f}) mm")
    return 0
