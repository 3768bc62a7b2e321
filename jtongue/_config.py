"""The one explicit switch for process-wide JAX settings.

Importing jtongue changes no setting that alters a result: it only switches on the persistent
compilation cache when the process has none (:func:`enable_cache`).  :func:`configure`
(called by the ``jtongue`` command, the test suite, the benchmarks and the notebooks) turns on

* float64 for the whole process (``jax_enable_x64``): the model is then evaluated in double
  precision everywhere.  The fitting layer does not depend on it: its public functions run in
  a scoped ``jax.enable_x64(True)`` context, so a fit is float64 whatever the process uses;
* the persistent compilation cache, so that a second process does not pay the XLA compile
  again.  The cache lives in ``$JTONGUE_CACHE_DIR`` if set, else in ``.jax_cache`` next to the
  source tree when the package runs from a checkout, else in ``~/.cache/jtongue/jax``;
  ``JTONGUE_NO_CACHE=1`` leaves it off.

JAX is imported only when a setting is made, so that importing :mod:`jtongue` (and the
``jtongue --help`` that does) stays cheap.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])


def cache_dir() -> Path:
    """Directory of the persistent JAX compilation cache."""
    env = os.environ.get("JTONGUE_CACHE_DIR")
    if env:
        return Path(env)
    root = Path(__file__).resolve().parent.parent
    if (root / "pyproject.toml").exists() and os.access(root, os.W_OK):
        return root / ".jax_cache"
    return Path.home() / ".cache" / "jtongue" / "jax"


def enable_cache() -> None:
    """Keep compiled programs in :func:`cache_dir`, unless the process already has a cache.

    Called when the model is first imported: it changes no result, only where compiled programs
    are kept (a second process loads them instead of compiling again).  ``JTONGUE_NO_CACHE=1``
    leaves it off.
    """
    import jax

    if os.environ.get("JTONGUE_NO_CACHE") == "1" or jax.config.jax_compilation_cache_dir:
        return
    path = cache_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", str(path))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    except OSError:  # read-only install: run without the cache
        pass


def configure(*, float64: bool = True, compilation_cache: bool = True) -> None:
    """Switch on float64 and the persistent compilation cache for this process (idempotent).

    Parameters
    ----------
    float64 : bool
        Set ``jax_enable_x64`` for the whole process.
    compilation_cache : bool
        Keep compiled programs in :func:`cache_dir` (unless ``JTONGUE_NO_CACHE=1``).
    """
    import jax

    if float64:
        jax.config.update("jax_enable_x64", True)
    if compilation_cache:
        enable_cache()


def float64(fn: F) -> F:
    """Run ``fn`` with float64 enabled in a scoped (thread-local) context.

    Used at the public boundary of code that needs double precision (fitting); the user's
    process setting is left as it was.
    """
    import jax

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with jax.enable_x64(True):
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
