"""Initial pose of the skeleton from a contour's own geometry.

The dorsal outline of the model lies about ``t = rho / V0`` outside the median chain.  So the
contour is offset inwards by ``t`` (towards the tongue body), the tip point ``vl[0]`` is put
``t`` behind the contour's tip end along that offset curve, and the two inner median points are
the breakpoints of the three-segment polyline that best follows the offset curve (a small grid
search).  The root segment therefore already bends down into the pharynx when the contour does,
instead of hanging straight back from the dorsum.
"""

from __future__ import annotations

import math

import numpy as np

from jtongue.params import ShapeParams


def _resample(P: np.ndarray, n: int) -> np.ndarray:
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, P[:, 0]), np.interp(u, s, P[:, 1])])


def _inward_normals(P: np.ndarray) -> np.ndarray:
    """Unit normals to the right of the root -> tip direction (into the tongue body)."""
    t = np.gradient(P, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    return np.column_stack([t[:, 1], -t[:, 0]])


def _segment_errors(C: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``E[i, j]``: largest distance of ``C[idx[i]..idx[j]]`` from the chord between its ends.

    ``inf`` where the chord is degenerate or ``j <= i``.
    """
    A, B = idx[:, None], idx[None, :]
    d = C[B] - C[A]  # (K, K, 2)
    L = np.linalg.norm(d, axis=-1)
    n = np.stack([-d[..., 1], d[..., 0]], axis=-1) / np.maximum(L, 1e-300)[..., None]
    k = np.arange(len(C))
    rel = C[None, None, :, :] - C[A][:, :, None, :]  # (K, K, M, 2)
    dev = np.abs(rel[..., 0] * n[..., None, 0] + rel[..., 1] * n[..., None, 1])
    within = (k >= A[..., None]) & (k <= B[..., None])
    err = np.max(np.where(within, dev, 0.0), axis=-1)
    return np.where((L >= 1e-9) & (B > A), err, np.inf)


def initial_params(dense: np.ndarray, *, base: ShapeParams | None = None) -> ShapeParams:
    """Initial :class:`ShapeParams` whose dorsal outline roughly follows ``dense`` (root -> tip).

    Parameters
    ----------
    dense : (M, 2) mm
        The contour, root first, densely sampled.
    base : ShapeParams, optional
        Values of the fields the contour does not determine (lateral lengths, coronal angles,
        rho, V0); default :meth:`ShapeParams.default`.
    """
    base = ShapeParams.default() if base is None else base
    t = float(base.rho) / float(base.V0)
    C = _resample(dense, 200)
    C = C + t * _inward_normals(C)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(C, axis=0), axis=1))])
    # the model's tip cap reaches t beyond vl0; the root fan reaches ~t/2 past vl3 along the root
    i_tip = int(np.searchsorted(s, max(s[-1] - t, 0.5 * s[-1])))
    i_root = int(np.searchsorted(s, min(0.25 * t, 0.2 * s[-1])))
    n = i_tip - i_root
    # three-segment chains (i_root, i2, i1, i_tip) over a grid of breakpoints; the best one has
    # the smallest largest deviation (first of equals in grid order)
    grid = np.linspace(0.1, 0.9, 17)
    cand = i_root + np.round(grid * n).astype(int)
    nodes = np.concatenate([[i_root], cand, [i_tip]])
    E = _segment_errors(C, nodes)
    u1, u2 = np.meshgrid(np.arange(17), np.arange(17), indexing="ij")
    ok = grid[u2] > grid[u1] + 0.05
    e = np.maximum(np.maximum(E[0, 1 + u1], E[1 + u1, 1 + u2]), E[1 + u2, -1])
    e = np.where(ok, e, np.inf)
    best = int(np.argmin(e))
    i2, i1 = int(cand[u1.flat[best]]), int(cand[u2.flat[best]])
    i3, i0 = i_root, i_tip
    v0, v1, v2, v3 = C[i0], C[i1], C[i2], C[i3]

    def angle(a, b):  # orientation of edge a -> b from -x, up positive
        d = b - a
        return math.atan2(d[1], -d[0])

    t1, t2, t3 = angle(v0, v1), angle(v1, v2), angle(v2, v3)

    def wrap(x):
        return (x + math.pi) % (2 * math.pi) - math.pi

    return base.replace(
        x0=float(v0[0]), y0=float(v0[1]), z0=0.0,
        l1=float(np.linalg.norm(v1 - v0)), l2=float(np.linalg.norm(v2 - v1)),
        l3=float(np.linalg.norm(v3 - v2)),
        a1=t1, a2=wrap(t1 - t2), a3=wrap(t2 - t3),
    )
