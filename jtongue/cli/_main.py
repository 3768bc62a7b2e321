"""The ``jtongue`` command line.

Each subcommand lives in a module that exposes ``register(subparsers)``; the module adds its
parser and sets ``func`` to a handler ``handler(args) -> int``.  Handlers raise
:class:`jtongue.InputError` for bad input (a file that cannot be read, a value out of range):
the message is printed as one line and the command exits with code 2.  Any other exception is
a bug and keeps its traceback.  Output files are written atomically by the library.

The subcommands are listed in a static table (:data:`COMMANDS`: name, one-line help, module),
so that ``jtongue --help`` and ``jtongue --version`` import no JAX, NumPy-heavy or plotting
module; ``jtongue CMD ...`` imports only CMD's module.

The CLI is the application layer on top of all three packages, so it may import ``fitting`` and
``data_synthetic``; the rest of the library package ``jtongue`` never does.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path

from .._errors import InputError

#: Every subcommand, in the order of ``--help``: (name, one-line help, module that registers
#: it).  A module's ``register`` adds exactly its names here (tests/test_cli_start.py).
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("mesh", "tessellate a parameter set into a mesh file", "jtongue.cli._mesh"),
    ("demo", "run the main job on the embedded defaults", "jtongue.cli._mesh"),
    ("synth", "write the figure-4 vowel images (clean + degraded) with their sidecars",
     "data_synthetic._cli"),
    ("digitize", "digitise a tongue contour from an image into an x_mm,y_mm CSV",
     "data_synthetic._cli"),
    ("fit", "fit shape parameters to a sagittal contour", "fitting._cli"),
    ("presets", "build or list the vowel presets", "fitting._cli"),
    ("convert", "convert a contour file to x_mm,y_mm,frame CSV", "fitting._convert_cli"),
    ("speaker", "fit one speaker's contours jointly; show a speaker", "fitting._speaker_cli"),
    ("corpus", "fit a whole corpus on Dask into Parquet", "fitting._corpus_cli"),
    ("speech", "text or timed phonemes -> tongue and lip tracks", "jtongue.cli._speech"),
    ("animate", "text or timed phonemes -> talking-tongue video, meshes, lip-sync",
     "jtongue.cli._animate"),
    ("blendshapes", "a speaker's tongue as a blend-shape rig (GLB morph targets)",
     "jtongue.cli._blendshapes"),
    ("invert", "formants of a recording -> tongue animation", "jtongue.cli._acoustics"),
    ("formants", "formants of a tongue shape", "jtongue.cli._acoustics"),
    ("edit", "interactive shape tool: one slider per shape parameter", "jtongue.cli._edit"),
)

#: Modules that register subcommands, in the order they appear in ``--help``.
SUBCOMMAND_MODULES: tuple[str, ...] = tuple(dict.fromkeys(m for _, _, m in COMMANDS))


def module_available(name: str) -> bool:
    """Whether the module ``name`` exists, found on disk without importing it (nor its
    packages: ``fitting`` imports JAX)."""
    top, _, rest = name.partition(".")
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return False
    if spec is None:
        return False
    if not rest:
        return True
    paths = list(spec.submodule_search_locations or [])
    parts = rest.split(".")
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        package = next((Path(p) / part for p in paths
                        if (Path(p) / part / "__init__.py").is_file()), None)
        if last and (package is not None or any((Path(p) / f"{part}.py").is_file()
                                                for p in paths)):
            return True
        if package is None:
            return False
        paths = [str(package)]
    return False  # pragma: no cover - the loop returns


def _import(name: str):
    """The module ``name``, or ``None`` when that part of the toolkit is not installed."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name == name or name.startswith(str(exc.name) + "."):
            return None
        raise


def version() -> str:
    """The installed distribution's version (else the package's ``__version__``)."""
    from importlib import metadata

    try:
        return metadata.version("jtongue")
    except metadata.PackageNotFoundError:
        from .. import __version__

        return __version__


class _Version(argparse.Action):
    """``--version``, looked up only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="print the version and exit"):  # noqa: A002 - argparse's own keyword
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"jtongue {version()}")
        parser.exit()


def build_parser(load: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser: every available subcommand, with the full parsers of the commands
    in ``load`` (default: all of them; the others are listed with their help only).

    Only the modules of the commands in ``load`` are imported.
    """
    parser = argparse.ArgumentParser(
        prog="jtongue",
        description="Soft-object tongue model: meshes, contour fitting, speech animation.",
    )
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    wanted = None if load is None else {m for name, _, m in COMMANDS if name in set(load)}
    registered: set[str] = set()
    for name, help_text, module_name in COMMANDS:
        if module_name in registered:
            continue  # its register added this command already
        if not module_available(module_name):
            continue  # that part of the toolkit is not installed in this build (or not yet)
        if wanted is None or module_name in wanted:
            module = _import(module_name)
            if module is not None:
                module.register(sub)
                registered.add(module_name)
            continue
        sub.add_parser(name, help=help_text, add_help=False)
    return parser


def _command_of(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (the top level's own options take no values)."""
    return next((a for a in argv if not a.startswith("-")), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jtongue`` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = _command_of(argv)
    parser = build_parser(load=() if command is None else (command,))
    args = parser.parse_args(argv)
    from .._config import configure
    from .._export import show_compile_notices

    configure()  # the command is the application: float64 and the compile cache, process-wide
    show_compile_notices()  # one line on stderr while a program compiles for the first time
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"jtongue {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    finally:
        show_compile_notices(False)  # a library call after main() (tests) prints nothing


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
