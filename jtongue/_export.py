"""Traced programs kept on disk: :mod:`jax.export` of a jitted function, compiled per process.

Tracing a solver written in Python (optimistix's loops over a residual with a field inside)
costs seconds to tens of seconds per process, and the persistent compilation cache does not
save it: it keeps compiled code, keyed by the traced program.  An exported program is the
traced program itself; a fresh process deserializes it in milliseconds and takes the compiled
code from the persistent cache.  Files live in :func:`jtongue._config.cache_dir` and are named
by a digest of the program's key, the jax and optimistix versions and the sources it is traced
from, so a change of any of them traces again.

The ``jtongue`` command (not the library) prints one line on stderr before it compiles a program
that the persistent cache does not hold yet (:func:`show_compile_notices`): a first run
otherwise sits silent for seconds.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import jax


def file_digest(path: Path) -> str:
    """Short digest of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def versions_digest() -> str:
    """Digest of the jax version and of optimistix's source (without importing it)."""
    h = hashlib.sha256(jax.__version__.encode())
    spec = importlib.util.find_spec("optimistix")
    if spec is not None and spec.origin is not None:
        h.update(Path(spec.origin).read_bytes())
    return h.hexdigest()[:20]


def program_path(folder: str, key: Any, sources: Iterable[Path]) -> Path | None:
    """Where the export of the program ``key`` traced from ``sources`` is kept (``None``: no
    writable cache folder)."""
    from ._config import cache_dir

    where = cache_dir() / folder
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    h = hashlib.sha256((repr(key) + versions_digest()).encode())
    for f in sources:
        h.update(Path(f).read_bytes())
    return where / f"{h.hexdigest()[:32]}.jaxexport"


def export_program(flat, leaves) -> jax.export.Exported:
    """``jax.export`` of ``jax.jit(flat)`` at ``leaves``, allowing the LAPACK custom calls of
    linear solves.

    Exports are only read back by the same jax build on the same machine (the file name holds a
    digest of the versions and the sources), so the custom calls' lack of a cross-version
    compatibility guarantee does not matter here.
    """
    checks: list = []
    for _ in range(8):
        try:
            return jax.export.export(jax.jit(flat), disabled_checks=checks)(*leaves)
        except ValueError as exc:
            names = set(re.findall(r"custom_call @(\w+)", str(exc)))
            new = [jax.export.DisabledSafetyCheck.custom_call(n) for n in sorted(names)]
            if not new:
                raise
            checks += new
    raise RuntimeError("could not export the program")  # pragma: no cover


_notices: dict = {"on": False, "shown": set()}


def show_compile_notices(on: bool = True) -> None:
    """Print a line on stderr before compiling a program the persistent cache does not hold
    (the ``jtongue`` command turns this on; library calls print nothing)."""
    _notices["on"] = bool(on)


def _marker(path: Path | None, options: dict | None) -> Path | None:
    """The file that says the persistent cache holds the program exported at ``path`` compiled
    with ``options``: it lives in the cache's own folder, so clearing the cache clears it."""
    folder = jax.config.jax_compilation_cache_dir
    if path is None or not folder:
        return None
    h = hashlib.sha256(path.name.encode())
    h.update(repr(sorted((options or {}).items())).encode())
    h.update((jax.default_backend() + os.environ.get("XLA_FLAGS", "")).encode())
    return Path(folder) / f"jtongue-compiled-{h.hexdigest()[:32]}"


def compile_notice(what: str, seconds: float, cached: bool = True) -> None:
    """The one line printed before ``what`` compiles (once per process and program)."""
    if not _notices["on"] or what in _notices["shown"]:
        return
    _notices["shown"].add(what)
    when = "once per machine" if cached else "every run: the compile cache is off"
    print(f"jtongue: compiling {what} ({when}, ~{seconds:.0f} s)...", file=sys.stderr,
          flush=True)


def first_run_notice(what: str, seconds: float,
                     sources: Iterable[Path]) -> Callable[[], None]:
    """The notice for programs that plain :func:`jax.jit` compiles (no export to key them by):
    printed when the persistent cache has not recorded ``what`` built from ``sources`` yet.

    Returns the function to call once the programs have run, which records them.
    """
    folder = jax.config.jax_compilation_cache_dir
    if not folder:
        compile_notice(what, seconds, cached=False)
        return lambda: None
    h = hashlib.sha256(f"{what} {jax.__version__} {jax.default_backend()}".encode())
    h.update(os.environ.get("XLA_FLAGS", "").encode())
    for f in sorted(Path(f) for f in sources):
        h.update(f.read_bytes())
    marker = Path(folder) / f"jtongue-compiled-{h.hexdigest()[:32]}"
    if not marker.exists():
        compile_notice(what, seconds)

    def done() -> None:
        try:
            marker.touch()
        except OSError:  # a read-only cache: the notice shows again next time
            pass

    return done


def compile_exported(flat, leaves, path: Path | None, options: dict | None = None, *,
                     what: str = "a program", seconds: float = 5.0,
                     shipped: Path | None = None):
    """Compile ``flat(*leaves) -> tuple of arrays`` from the export at ``path`` when there is
    one, else by tracing it and writing the export there.

    ``what`` and ``seconds`` (a typical first compile on a 2-core machine) make the notice
    printed when the persistent cache does not hold the program (:func:`show_compile_notices`).
    ``shipped``: a read-only folder of exports that came with the package, looked in for a
    file of ``path``'s name (the same program, sources and versions) before tracing.
    """
    marker = _marker(path, options)
    if marker is None or not marker.exists():
        compile_notice(what, seconds, cached=marker is not None)
    exe = _compile(flat, leaves, path, options, shipped)
    if marker is not None:
        try:
            marker.touch()
        except OSError:  # a read-only cache: the notice shows again next time
            pass
    return exe


def _compile(flat, leaves, path: Path | None, options: dict | None, shipped: Path | None):
    exported = None
    candidates = [] if path is None else [path]
    if path is not None and shipped is not None:
        candidates.append(shipped / path.name)
    for source in candidates:
        if exported is None and source.exists():
            try:
                exported = jax.export.deserialize(bytearray(source.read_bytes()))
            except Exception:  # a stale or unreadable file, or no flatbuffers: trace again
                exported = None
    if exported is None:
        exported = export_program(flat, leaves)
        if path is not None:
            try:
                from ._io import write_bytes_atomic

                write_bytes_atomic(path, bytes(exported.serialize()))
            except (OSError, ValueError, ImportError):  # no flatbuffers: trace every process
                pass
    lowered = jax.jit(exported.call).lower(*leaves)
    try:
        return lowered.compile(options or {})
    except Exception:  # pragma: no cover - an XLA build without these options
        return lowered.compile()


def exported_function(fn, folder: str, sources: Iterable[Path], what: str | None = None):
    """``fn(*args)`` (pytrees of arrays in, a tuple of arrays out) compiled once per process
    and per input structure, from an export kept in ``folder`` of the cache.

    The export is keyed by the inputs' tree structure, shapes and dtypes, the x64 mode and
    ``sources``.  Nothing is traced when the export exists.  ``what`` names the programs in
    the compile notice (default: from ``folder``).
    """
    what = what or "the " + folder.replace("_", " ")
    sources = tuple(Path(s) for s in sources)
    programs: dict = {}

    def call(*args):
        leaves, treedef = jax.tree_util.tree_flatten(args)
        shapes = tuple((tuple(jax.numpy.shape(x)), str(jax.numpy.result_type(x)))
                       for x in leaves)
        key = (getattr(fn, "__qualname__", repr(fn)), str(treedef), shapes,
               bool(jax.enable_x64.value))
        exe = programs.get(key)
        if exe is None:
            def flat(*xs):
                return tuple(fn(*jax.tree_util.tree_unflatten(treedef, xs)))

            exe = programs[key] = compile_exported(flat, leaves,
                                                   program_path(folder, key, sources),
                                                   what=what)
        return tuple(exe(*leaves))

    return call
