"""Skeleton kinematics: shape parameters -> the ten skeleton points ``vl[0..9]`` (mm).

Two functions live here:

* :func:`skeleton` -- the model's own consistent convention (docs/model.md, "Skeleton"),
  used everywhere;
* :func:`skeleton_paper_equations` -- the paper's printed equations (§3.2) verbatim, kept for
  reference.  They are not self-consistent: with ``a1 = a2 = a3`` they fold ``vl[2]`` back onto
  the segment ``vl[0]-vl[1]``, and they reuse ``a1..a6`` for the lateral edges.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from .._errors import InputError
from ._params import ShapeParams

#: Index of the median point each lateral point hangs off, and its side (-1 right, +1 left).
LATERAL_PARENT = {4: 1, 5: 1, 6: 2, 7: 2, 8: 3, 9: 3}
LATERAL_SIDE = {4: -1.0, 5: 1.0, 6: -1.0, 7: 1.0, 8: -1.0, 9: 1.0}


def median_directions(params: ShapeParams) -> jnp.ndarray:
    """Sagittal orientation of the three median edges, in radians from -x, up positive."""
    t1 = params.a1
    t2 = t1 - params.a2
    t3 = t2 - params.a3
    return jnp.stack([t1, t2, t3], axis=-1)


def _unit(theta: jnp.ndarray) -> jnp.ndarray:
    """Unit vector in the sagittal plane at angle ``theta`` from -x (up positive)."""
    return jnp.stack([-jnp.cos(theta), jnp.sin(theta), jnp.zeros_like(theta)], axis=-1)


def _up_normal(theta: jnp.ndarray) -> jnp.ndarray:
    """In-plane normal of an edge at angle ``theta``, on the dorsal (upper/outer) side."""
    return jnp.stack([jnp.sin(theta), jnp.cos(theta), jnp.zeros_like(theta)], axis=-1)


def _skeleton_single(params: ShapeParams) -> jnp.ndarray:
    theta = median_directions(params)
    tip = jnp.stack([params.x0, params.y0, params.z0])
    lengths = jnp.stack([params.l1, params.l2, params.l3])
    steps = _unit(theta) * lengths[:, None]
    vl1 = tip + steps[0]
    vl2 = vl1 + steps[1]
    vl3 = vl2 + steps[2]
    # Coronal frame at each median point: the tangent is the mean of the incident edge
    # directions (the bisector), so the lateral plane is perpendicular to the median there.
    tangent_angle = jnp.stack([(theta[0] + theta[1]) / 2, (theta[1] + theta[2]) / 2, theta[2]])
    normals = _up_normal(tangent_angle)
    zhat = jnp.array([0.0, 0.0, 1.0], dtype=normals.dtype)
    median = [vl1, vl2, vl3]
    lateral = []
    coronal = [params.c4, params.c5, params.c6, params.c7, params.c8, params.c9]
    lat_len = [params.l4, params.l5, params.l6, params.l7, params.l8, params.l9]
    for k, idx in enumerate(range(4, 10)):
        row = LATERAL_PARENT[idx] - 1
        side = LATERAL_SIDE[idx]
        c = coronal[k]
        direction = side * jnp.cos(c) * zhat + jnp.sin(c) * normals[row]
        lateral.append(median[row] + lat_len[k] * direction)
    return jnp.stack([tip, vl1, vl2, vl3, *lateral])


@jax.jit
def skeleton(params: ShapeParams) -> jnp.ndarray:
    """The ten skeleton points of ``params`` in the consistent convention.

    Parameters
    ----------
    params : ShapeParams
        Scalar parameters, or a batch whose fields share one leading axis.

    Returns
    -------
    (10, 3) or (B, 10, 3) array, mm
        ``vl[0]`` tip, ``vl[1..3]`` the median chain towards the root, ``vl[4..9]`` the lateral
        points (even: speaker's right, -z; odd: left, +z).

    Notes
    -----
    Median edge ``i`` points along ``(-cos t_i, sin t_i, 0)`` with ``t_1 = a1``,
    ``t_2 = a1 - a2``, ``t_3 = a1 - a2 - a3``.  A lateral point is
    ``vl[m] + l (s cos c e_z + sin c n_m)`` where ``s = -1/+1`` is the side, ``c`` its coronal
    angle and ``n_m`` the dorsal normal of the median at ``vl[m]`` (bisector of the incident
    edges; the last edge at the root).
    """
    batch = jnp.ndim(params.l1)
    if batch == 0:
        return _skeleton_single(params)
    return jax.vmap(_skeleton_single)(params)


def skeleton_paper_equations(x0: Any, y0: Any, z0: Any, l: Any, a: Any) -> jnp.ndarray:
    """The paper's printed skeleton equations (§3.2), transcribed verbatim.

    Parameters
    ----------
    x0, y0, z0 : float
        Tip position, mm.
    l : sequence of 9 floats
        ``l1..l9``, mm.
    a : sequence of 6 floats
        ``a1..a6``, radians, as the paper uses them (the median equations use ``a1..a3``; the
        lateral ones reuse ``a1..a6``).

    Returns
    -------
    (10, 3) array
        ``vl[0..9]`` exactly as printed.  Kept for reference only: with ``a1 = a2 = a3`` the
        point ``vl[2]`` falls back onto the line ``vl[0]-vl[1]``, so a smoothly curved median
        cannot be expressed (docs/model.md, "Skeleton").
    """
    l = jnp.asarray(l, dtype=float)
    a = jnp.asarray(a, dtype=float)
    if l.shape != (9,) or a.shape != (6,):
        raise InputError(f"expected l of 9 and a of 6 values, got {l.shape} and {a.shape}")
    s, c = jnp.sin, jnp.cos
    v0 = jnp.array([x0, y0, z0], dtype=float)
    v1 = jnp.array([v0[0] + l[0] * s(a[0]), v0[1] - l[0] * c(a[0]), v0[2]])
    v2 = jnp.array([v1[0] - l[1] * s(a[1]), v1[1] + l[1] * c(a[1]), v1[2]])
    v3 = jnp.array([v2[0] + l[2] * s(a[2]), v2[1] - l[2] * c(a[2]), v2[2]])
    v4 = jnp.array([v1[0] + l[3] * s(a[0]), v1[1], v1[2] - l[3] * c(a[0])])
    v5 = jnp.array([v1[0] + l[4] * s(a[1]), v1[1], v1[2] + l[4] * c(a[1])])
    v6 = jnp.array([v2[0] + l[5] * s(a[2]), v2[1], v2[2] - l[5] * c(a[2])])
    v7 = jnp.array([v2[0] + l[6] * s(a[3]), v2[1], v2[2] + l[6] * c(a[3])])
    v8 = jnp.array([v3[0] + l[7] * s(a[4]), v3[1], v3[2] - l[7] * c(a[4])])
    v9 = jnp.array([v3[0] + l[8] * s(a[5]), v3[1], v3[2] + l[8] * c(a[5])])
    return jnp.stack([v0, v1, v2, v3, v4, v5, v6, v7, v8, v9])
