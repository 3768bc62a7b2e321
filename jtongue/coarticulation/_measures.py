"""Measurable properties of targets and tracks (paper §4.1 and §6), used by tests and docs.

Definitions
-----------
compression
    Per median segment, ``kappa_i = 1 - l_i / l_i,neutral`` for (l1, l2, l3): positive when the
    segment is shorter than in the neutral tongue (:meth:`ShapeParams.default`).
curvature
    The discrete curvature of the median chain at its two inner points, the turning angle
    divided by the mean length of the two edges that meet there:
    ``k1 = 2 a2 / (l1 + l2)`` at vl1 and ``k2 = 2 a3 / (l2 + l3)`` at vl2, in rad/mm.
    "Curvature at targets" is this pair evaluated at the key-frames.
turning angles
    The same bends measured on the geometry: the angle (rad) between successive median edges
    of the skeleton points at vl1 and vl2, positive where the chain bends down (convex dorsum).
dorsum bulge
    The largest distance of the dorsal outline (:func:`jtongue.dorsal_outline`) from the chord
    joining its two ends, divided by the chord's length: a curvature of the tongue *surface*
    that does not depend on the tongue's size (0 for a flat outline).
dorsum height
    The height (mm, y) of the highest point of the dorsal outline
    (:func:`jtongue.dorsal_outline`): a property of the tongue *surface*.  Skeleton points are
    not used for it, because their depth under the surface is the surface offset ``rho/V0``,
    which differs from shape to shape.
displacement
    Per frame, the largest distance (mm) of a median point vl0..vl3 from its position in the
    neutral tongue.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..geometry import dorsal_outline
from ..model import ShapeParams, skeleton
from ._tongue import IDX


def _vectors(params) -> np.ndarray:
    if isinstance(params, ShapeParams):
        params = params.as_vector()
    return np.atleast_2d(np.asarray(params, dtype=float))


def median_points(params) -> np.ndarray:
    """Median skeleton points vl0..vl3 (N, 4, 2) in the sagittal plane, mm."""
    v = _vectors(params)
    pts = np.asarray(skeleton(ShapeParams.from_vector(jnp.asarray(v))))
    return pts[..., :4, :2]


def dorsum_height(params) -> np.ndarray:
    """(N,) height of the highest point of the dorsal outline (surface ``f = V0``), mm."""
    return np.array([float(np.max(np.asarray(dorsal_outline(
        ShapeParams.from_vector(jnp.asarray(v))))[:, 1])) for v in _vectors(params)])


def compression(params, neutral: ShapeParams | None = None) -> np.ndarray:
    """(N, 3) compression of (l1, l2, l3) relative to ``neutral`` (default tongue)."""
    v = _vectors(params)
    n = np.asarray((neutral or ShapeParams.default()).as_vector(), dtype=float)
    cols = [IDX["l1"], IDX["l2"], IDX["l3"]]
    return 1.0 - v[:, cols] / n[cols]


def curvature(params) -> np.ndarray:
    """(N, 2) discrete curvature of the median chain at vl1 and vl2, rad/mm."""
    v = _vectors(params)
    l1, l2, l3 = v[:, IDX["l1"]], v[:, IDX["l2"]], v[:, IDX["l3"]]
    return np.column_stack([2 * v[:, IDX["a2"]] / (l1 + l2), 2 * v[:, IDX["a3"]] / (l2 + l3)])


def turning_angles(params) -> np.ndarray:
    """(N, 2) bend of the median chain at vl1 and vl2 measured on the skeleton points, rad."""
    edges = np.diff(median_points(params), axis=-2)
    direction = np.arctan2(edges[..., 1], -edges[..., 0])  # from -x, up positive
    bend = direction[..., :-1] - direction[..., 1:]
    return (bend + np.pi) % (2 * np.pi) - np.pi


def dorsum_bulge(params) -> np.ndarray:
    """(N,) largest distance of the dorsal outline from its end-to-end chord / chord length."""
    out = []
    for v in _vectors(params):
        outline = np.asarray(dorsal_outline(ShapeParams.from_vector(jnp.asarray(v))))
        chord = outline[-1] - outline[0]
        length = float(np.linalg.norm(chord))
        normal = np.array([-chord[1], chord[0]]) / length
        out.append(float(np.max(np.abs((outline - outline[0]) @ normal))) / length)
    return np.array(out)


def displacement(params, neutral: ShapeParams | None = None) -> np.ndarray:
    """(N,) largest distance (mm) of a median point from its neutral position."""
    pts = median_points(params)
    ref = median_points(neutral or ShapeParams.default())[0]
    return np.linalg.norm(pts - ref[None], axis=-1).max(axis=-1)


def arrival_times(times: np.ndarray, params, *, fraction: float = 0.9) -> np.ndarray:
    """(4,) first time each median point has covered ``fraction`` of its total displacement
    between the first and the last sample (s); NaN-free: a point that does not move arrives at
    ``times[0]``."""
    pts = median_points(params)
    start, end = pts[0], pts[-1]
    total = np.linalg.norm(end - start, axis=-1)
    covered = np.einsum("npd,pd->np", pts - start[None], end - start) / np.maximum(total, 1e-12)
    out = np.empty(4)
    for i in range(4):
        if total[i] < 1e-9:
            out[i] = times[0]
            continue
        reached = np.nonzero(covered[:, i] >= fraction * total[i])[0]
        out[i] = times[reached[0]] if reached.size else times[-1]
    return out
