"""``jtongue edit``: the interactive shape tool (paper §3.2), or one headless picture of it."""

from __future__ import annotations

import argparse
import os
import sys

from .._errors import InputError
from ._mesh import add_palate_option, load_palate

#: Interactive matplotlib backends tried, in order, when none was chosen yet.
WINDOW_BACKENDS = ("QtAgg", "GTK4Agg", "GTK3Agg", "TkAgg", "WXAgg", "MacOSX")

_HINT = "use --png FILE.png to render the tool once without a window"


def register(subparsers) -> None:
    """Add the ``edit`` subcommand."""
    p = subparsers.add_parser(
        "edit",
        help="interactive shape tool: one slider per shape parameter",
        description=(
            "Open a window with a slider for every shape parameter (tip position, lengths, "
            "median and coronal angles, rho, V0), the live midsagittal section with palate "
            "and teeth, a 3-D view, preset buttons, penetration avoidance and JSON save/load. "
            "Without a display, --png renders the tool once to a picture."
        ),
    )
    start = p.add_mutually_exclusive_group()
    start.add_argument("--params", metavar="FILE.json",
                       help="start from these shape parameters (also the file save/load use)")
    start.add_argument("--preset", metavar="NAME",
                       help="start from a preset: neutral or a vowel (IY IH EH AE AA UH UW)")
    p.add_argument("--png", metavar="FILE.png",
                   help="render the tool once to this PNG and exit (no window needed)")
    add_palate_option(p, "drawn and used by penetration avoidance")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    """Run ``jtongue edit``; returns the exit code (bad input raises ``InputError``)."""
    if args.png is not None and not str(args.png).lower().endswith(".png"):
        raise InputError(f"--png {args.png}: the picture is written as .png")
    palate = load_palate(args.palate)  # a bad file fails before a window opens
    if args.png is None:
        _choose_window_backend()  # before anything imports jtongue.render (which picks Agg)
    from ..edit import ShapeEditor, ShapeTool
    from ..model import ShapeParams

    params = None
    if args.params is not None:
        params = ShapeParams.from_json(os.fspath(args.params))
    elif args.preset is not None:
        params = ShapeEditor().apply_preset(args.preset)
    if args.png is not None:
        tool = ShapeTool(params, palate=palate, headless=True, params_path=args.params)
        path = tool.savefig(args.png)
        print(path)
        return 0
    tool = ShapeTool(params, palate=palate, headless=False, params_path=args.params)
    tool.show()
    return 0


def _display_problem() -> str | None:
    """Why no window can open here, or ``None`` (X11/Wayland systems only)."""
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            return "no display available (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def _choose_window_backend() -> str:
    """Switch matplotlib to a backend that opens windows, or raise ``InputError`` saying why."""
    problem = _display_problem()
    if problem:
        raise InputError(f"{problem}; {_HINT}")
    from ..edit import is_interactive_backend

    requested = os.environ.get("MPLBACKEND")
    if requested and not is_interactive_backend(requested):
        raise InputError(f"MPLBACKEND={requested} cannot open a window; unset it or {_HINT}")
    import matplotlib.pyplot as plt

    if not is_interactive_backend():
        reasons = []
        for name in WINDOW_BACKENDS:
            try:
                plt.switch_backend(name)
                break
            except ImportError as exc:
                reasons.append(f"{name}: {exc}")
        else:
            raise InputError("no matplotlib backend could open a window (" + "; ".join(reasons)
                             + f"); {_HINT}")
    try:  # a display variable that points nowhere fails here, not deep inside the tool
        plt.close(plt.figure())
    except Exception as exc:  # noqa: BLE001 - toolkit errors (TclError, ...) have no common base
        raise InputError(f"cannot open a window ({type(exc).__name__}: {exc}); {_HINT}") from exc
    return plt.get_backend()
