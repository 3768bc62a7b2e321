"""Field kernels shared by both tessellators.

The field and its gradient are evaluated by jitted kernels on point batches padded to
:func:`jtongue._padding.bucket` sizes, so that marching cubes, its Newton refinement and every
projection of shrink-wrap reuse a handful of compiled shapes instead of compiling one per
batch size.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._padding import bucket
from ..model import field_and_gradient_from_skeleton, field_from_skeleton

#: Smallest padded batch (points).
_MIN_BATCH = 4096


@jax.jit
def _field_points(P, rho, pts):
    return field_from_skeleton(P, rho, pts)


@jax.jit
def _field_grad_points(P, rho, pts):
    return field_and_gradient_from_skeleton(P, rho, pts)


def _padded(pts: np.ndarray, dtype) -> np.ndarray:
    """``pts`` in a buffer of bucket size; padded rows repeat the first point (their values
    are computed like any other and dropped)."""
    n = len(pts)
    buf = np.zeros((bucket(n, _MIN_BATCH), 3), dtype=dtype)
    buf[:n] = pts
    buf[n:] = pts[0] if n else 0.0
    return buf


def eval_field(P: np.ndarray, rho: float, pts: np.ndarray, dtype=np.float32) -> np.ndarray:
    """Field ``f`` of the skeleton ``P`` at the (N, 3) points ``pts`` (N,).

    ``dtype`` is the precision of the evaluation: float32 is enough to sample a grid, whose
    vertices are moved onto the surface in float64 afterwards.
    """
    n = len(pts)
    f = _field_points(jnp.asarray(P, dtype), jnp.asarray(rho, dtype), _padded(pts, dtype))
    return np.asarray(f)[:n]


def eval_field_and_gradient(P: np.ndarray, rho: float,
                            pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Field (N,) and gradient (N, 3) of the skeleton ``P`` at the (N, 3) points ``pts``, in
    the default float precision (float64 under :func:`jtongue.configure`), returned as float64
    arrays so that the host-side Newton steps keep their guards (``1e-300``) in either case."""
    n = len(pts)
    f, g = _field_grad_points(jnp.asarray(P), jnp.asarray(rho), _padded(pts, np.float64))
    return np.asarray(f, np.float64)[:n], np.asarray(g, np.float64)[:n]
