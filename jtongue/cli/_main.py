"""The ``jtongue`` command line.

Each subcommand lives in a module that exposes ``register(subparsers)``; the module adds its
parser and sets ``func`` to a handler ``handler(args) -> int``.  Handlers raise
:class:`jtongue.InputError` for bad input (a file that cannot be read, a value out of range):
the message is printed as one line and the command exits with code 2.  Any other exception is
a bug and keeps its traceback.  Output files are written atomically by the library.

The CLI is the application layer on top of all three packages, so it may import ``fitting`` and
``data_synthetic``; the rest of the library package ``jtongue`` never does.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .._errors import InputError

#: Modules that register subcommands, in the order they appear in ``--help``.
SUBCOMMAND_MODULES = (
    "jtongue.cli._mesh",
    "data_synthetic._cli",
    "fitting._cli",
    "fitting._convert_cli",
    "fitting._speaker_cli",
    "fitting._corpus_cli",
    "jtongue.cli._speech",
    "jtongue.cli._animate",
    "jtongue.cli._blendshapes",
    "jtongue.cli._acoustics",
    "jtongue.cli._edit",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="jtongue",
        description="Soft-object tongue model: meshes, contour fitting, speech animation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name or name.startswith(str(exc.name) + "."):
                continue  # that part of the toolkit is not installed in this build
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jtongue`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    from .._config import configure

    configure()  # the command is the application: float64 and the compile cache, process-wide
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"jtongue {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
