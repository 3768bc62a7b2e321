"""Compiled fit programs: traced once, exported with :mod:`jax.export`, compiled per process.

Tracing optimistix's solver in Python costs seconds; the traced program is serialized next to
the persistent compilation cache (``fit_programs/``), so a fresh process only deserializes it
and takes the compiled code from the persistent cache.  Programs are keyed by their kind, the
static spec, the solver, the step limit, the inputs' shapes and dtypes, their shardings and
the x64 mode; exported files also by a digest of the sources they are traced from.
"""

from __future__ import annotations

import contextlib
import importlib.util
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import jax

from jtongue._export import compile_exported as _compile_exported, file_digest
from jtongue.geometry import _outline

from . import _problem, _programs, _settings
from ._problem import _Problem, _Spec
from ._programs import OUTPUT_TREEDEF, SolveOutput, _solve_batch, _solve_one, _solve_queue

#: Compile options of the fit programs: XLA's defaults.  Its cheapest backend settings
#: (``xla_backend_optimization_level=0``) compiled them only ~15 % faster and made every fit
#: about 1.5x slower (benchmarks/bench_fit.py, jax 0.10.2).
COMPILER_OPTIONS: dict = {}
#: XLA CPU settings for a process that fits one contour (the ``jtongue fit`` of one contour,
#: :func:`quick_compile`), not for a library loop or a batch: XLA's MLIR fusion emitters off
#: (the compile about 2.2x cheaper than with XLA's defaults) and LLVM's optimisation off
#: (``xla_backend_optimization_level=0``: with the emitters off, LLVM's passes were about
#: half of what was left of the compile, XLA's HLO passes the rest).  The one-contour program
#: then compiles in about a quarter of the CPU time of XLA's defaults, its solver steps run
#: about 2x slower than with the emitters off alone (about 2.5x slower than the defaults': a
#: fit of 40 steps ~0.08 -> ~0.2 s), and the results agree with the defaults' to
#: about 1e-13 mm (benchmarks/bench_start.py, jax 0.10.2).
QUICK_COMPILE_OPTIONS: dict = {"xla_cpu_use_fusion_emitters": False,
                               "xla_backend_optimization_level": 0}
#: A fit program's first compile (trace and XLA) on an idle 2-core machine, for the notice:
#: with XLA's default options and with :data:`QUICK_COMPILE_OPTIONS`.
FIRST_COMPILE_SECONDS = {"default": 20.0, "quick": 5.0}
#: Exports shipped with the package (``python -m fitting._ship`` writes them): the
#: one-contour program of a default ``jtongue fit``, so that a first run does not trace it.
#: A file is used only while its name matches (the same key, sources and versions).
SHIPPED = Path(__file__).resolve().parent / "programs"
_compiled: dict = {}
_quick: set[str] = set()  # the program kinds compiled with QUICK_COMPILE_OPTIONS
_used: set[Path] = set()  # the exports this process compiled from
_PROGRAMS = {"one": _solve_one, "batch": _solve_batch, "queue": _solve_queue}


def _traced_sources() -> list[Path]:
    """The source files a fit program is traced from: the fitting modules of its residuals and
    solvers, and the modules of :mod:`jtongue.model` (parameters, skeleton, topology, field)."""
    import jtongue.model

    here: list[ModuleType] = [_settings, _problem, _outline, _programs]
    files = [Path(m.__file__) for m in here if m.__file__ is not None]
    # the solvers' module without importing it (it imports optimistix)
    spec = importlib.util.find_spec(f"{__package__}._solvers")
    if spec is not None and spec.origin is not None:
        files.append(Path(spec.origin))
    files += sorted(Path(jtongue.model.__file__).parent.glob("*.py"))
    return files


def _source_digest() -> str:
    """Digest of the code a fit program is traced from (invalidates exported programs)."""
    import hashlib

    h = hashlib.sha256(jax.__version__.encode())
    # optimistix's version, without importing it (a compiled program does not need it)
    spec = importlib.util.find_spec("optimistix")
    if spec is not None and spec.origin is not None:
        h.update(Path(spec.origin).read_bytes())
    for f in _traced_sources():
        h.update(f.read_bytes())
    return h.hexdigest()[:20]


def _export_path(key) -> Path | None:
    import hashlib

    from jtongue._config import cache_dir

    folder = cache_dir() / "fit_programs"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    digest = hashlib.sha256((repr(key) + _source_digest()).encode()).hexdigest()[:32]
    return folder / f"{digest}.jaxexport"


@contextlib.contextmanager
def quick_compile(kinds: tuple[str, ...] = ("one",)) -> Iterator[None]:
    """Within the block, compile the fit programs of ``kinds`` (``"one"``: single-contour fits)
    with :data:`QUICK_COMPILE_OPTIONS` on the CPU: for a process that runs one fit, where the
    compile costs seconds and the slower steps milliseconds.  Their compiled code is kept in the
    persistent cache beside that of the default options."""
    before = set(_quick)
    _quick.update(kinds)
    try:
        yield
    finally:
        _quick.intersection_update(before)


def compile_exported(flat, leaves, key, extra_sources: tuple[Path, ...] = (), *,
                     what: str = "the fit program", options: dict | None = None,
                     seconds: float = FIRST_COMPILE_SECONDS["default"]):
    """Compile the program ``flat(*leaves) -> tuple of arrays``, from a serialized export when
    one exists for ``key`` (and the sources it is traced from; ``extra_sources``: files besides
    :func:`_traced_sources`), else tracing and exporting it
    (:func:`jtongue._export.compile_exported`).  Tracing a fit program costs seconds, loading
    its export milliseconds.  ``what`` and ``seconds`` make the compile notice; ``options``:
    XLA's (default :data:`COMPILER_OPTIONS`)."""
    path = _export_path((key, tuple(file_digest(f) for f in extra_sources)))
    if path is not None:
        _used.add(path)
    return _compile_exported(flat, leaves, path,
                             COMPILER_OPTIONS if options is None else options, what=what,
                             seconds=seconds, shipped=SHIPPED)


def _compile_program(kind: str, spec: _Spec, prob, solver_name: str, max_steps: int | None,
                     key, options: dict, seconds: float):
    """Compile the fit program, from a serialized export when one exists."""
    leaves, treedef = jax.tree_util.tree_flatten(prob)
    fn = _PROGRAMS[kind]

    def flat(*xs):
        out = fn(spec, jax.tree_util.tree_unflatten(treedef, xs), solver_name, max_steps)
        # the leaves only: an export keeps no custom pytree types
        return tuple(jax.tree_util.tree_leaves(out))

    exe = compile_exported(flat, leaves, key, options=options, seconds=seconds)
    return lambda p: jax.tree_util.tree_unflatten(OUTPUT_TREEDEF,
                                                  exe(*jax.tree_util.tree_leaves(p)))


def run(kind: str, spec: _Spec, prob: _Problem | tuple, solver_name: str,
        max_steps: int | None) -> SolveOutput:
    """Run the fit program ``kind`` (``"one"``, ``"batch"`` or ``"queue"``, see
    :mod:`._programs`) on ``prob``, compiled once per key (asynchronous: the outputs are
    JAX arrays still being computed)."""
    leaves = jax.tree_util.tree_leaves(prob)
    shapes = tuple((x.shape, str(x.dtype)) for x in leaves)
    shardings = tuple(str(getattr(x, "sharding", None)) for x in leaves)
    # NumPy float64 inputs run as float32 without x64: the mode is part of the program
    key = (kind, spec, solver_name, max_steps, shapes, shardings, bool(jax.enable_x64.value))
    quick = kind in _quick and jax.default_backend() == "cpu"
    options = {**COMPILER_OPTIONS, **QUICK_COMPILE_OPTIONS} if quick else COMPILER_OPTIONS
    exe = _compiled.get((key, quick))
    if exe is None:
        # the export (the traced program) is the same for both options: keyed without them
        exe = _compile_program(kind, spec, prob, solver_name, max_steps, key, options,
                               FIRST_COMPILE_SECONDS["quick" if quick else "default"])
        _compiled[(key, quick)] = exe
    return exe(prob)
