"""Traced programs kept on disk: :mod:`jax.export` of a jitted function, compiled per process.

Tracing a solver written in Python (optimistix's loops over a residual with a field inside)
costs seconds to tens of seconds per process, and the persistent compilation cache does not
save it: it keeps compiled code, keyed by the traced program.  An exported program is the
traced program itself; a fresh process deserializes it in milliseconds and takes the compiled
code from the persistent cache.  Files live in :func:`jtongue._config.cache_dir` and are named
by a digest of the program's key, the jax and optimistix versions and the sources it is traced
from, so a change of any of them traces again.
"""

from __future__ import annotations

import hashlib
import importlib.util
import re
from collections.abc import Iterable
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


def compile_exported(flat, leaves, path: Path | None, options: dict | None = None):
    """Compile ``flat(*leaves) -> tuple of arrays`` from the export at ``path`` when there is
    one, else by tracing it and writing the export there."""
    exported = None
    if path is not None and path.exists():
        try:
            exported = jax.export.deserialize(bytearray(path.read_bytes()))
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


def exported_function(fn, folder: str, sources: Iterable[Path]):
    """``fn(*args)`` (pytrees of arrays in, a tuple of arrays out) compiled once per process
    and per input structure, from an export kept in ``folder`` of the cache.

    The export is keyed by the inputs' tree structure, shapes and dtypes, the x64 mode and
    ``sources``.  Nothing is traced when the export exists.
    """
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
                                                   program_path(folder, key, sources))
        return tuple(exe(*leaves))

    return call
