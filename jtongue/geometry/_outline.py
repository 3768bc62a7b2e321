"""The model's dorsal outline as a differentiable function of the shape parameters.

Rays leave the median skeleton chain in the sagittal plane -- a fan around the root end, the
dorsal normal along each median edge, a fan around each bend, a fan around the tip -- and the
surface point on each ray is found by Newton's method on the "effective distance"
``g(s) = rho / f(o + s d) - rho / V0`` (exactly ``s - rho/V0`` next to a flat sheet).  The
derivative of the root with respect to the parameters is taken by the implicit function
theorem: one extra Newton step from the converged (gradient-stopped) point with a
gradient-stopped slope, ``s* = s0 - g(theta, s0) / g_s(s0)``, whose derivative is exactly
``-g_theta / g_s``.  The loop stops as soon as every ray is on the surface: next to a triangle,
an edge or a cap the field is exactly ``rho / distance``, so the start is usually the root.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..model import (
    DEFAULT_TOPOLOGY,
    Topology,
    field_analytic,
    field_and_gradient_from_skeleton,
)

#: Rays per part of the outline, root to tip: root fan, edge 3, bend at vl2, edge 2,
#: bend at vl1, edge 1, tip fan.
RAY_COUNTS = (10, 16, 6, 14, 6, 12, 12)
N_RAYS = int(sum(RAY_COUNTS))
_NEWTON_STEPS = 6
#: |g| (mm) below which, on every ray, the Newton iteration stops.  The outline point is one
#: more Newton step from there (the implicit-derivative step below), which squares the error:
#: about 1e-9 mm from a residual of 1e-4 mm (g is linear next to a primitive and curves on the
#: scale of millimetres between them).  A fit whose rays end above it is not converged.
RAY_TOL_MM = 1e-4


def _normal(d):
    """Dorsal normal of a tip->root edge direction d (2-D)."""
    return jnp.stack([d[..., 1], -d[..., 0]], axis=-1)


def _fan(n_from, n_to, k, *, endpoint_from: bool, endpoint_to: bool):
    """k unit directions turning from n_from to n_to (the short way)."""
    a0 = jnp.arctan2(n_from[1], n_from[0])
    a1 = jnp.arctan2(n_to[1], n_to[0])
    delta = jnp.mod(a1 - a0 + jnp.pi, 2 * jnp.pi) - jnp.pi
    lo = 0.0 if endpoint_from else 1.0 / (k + 1)
    hi = 1.0 if endpoint_to else k / (k + 1)
    u = jnp.linspace(lo, hi, k)
    ang = a0 + u * delta
    return jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1)


def dorsal_rays(P: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Ray origins and directions (N_RAYS, 2), root to tip, for skeleton P (10, 3)."""
    v = P[:4, :2]
    e = v[1:] - v[:-1]  # tip -> root edges
    d = e / jnp.maximum(jnp.linalg.norm(e, axis=1, keepdims=True), 1e-12)
    n = _normal(d)
    kr, k3, kb2, k2, kb1, k1, kt = RAY_COUNTS
    origins, dirs = [], []
    # root fan: from beyond the root (along d3) up to the dorsal normal of edge 3
    origins.append(jnp.broadcast_to(v[3], (kr, 2)))
    dirs.append(_fan(d[2], n[2], kr, endpoint_from=True, endpoint_to=False))
    for (k_edge, k_bend, a, b, ni, nj) in (
        (k3, kb2, 3, 2, n[2], n[1]),
        (k2, kb1, 2, 1, n[1], n[0]),
    ):
        u = jnp.linspace(0.0, 1.0, k_edge)
        origins.append(v[a] + u[:, None] * (v[b] - v[a]))
        dirs.append(jnp.broadcast_to(ni, (k_edge, 2)))
        origins.append(jnp.broadcast_to(v[b], (k_bend, 2)))
        dirs.append(_fan(ni, nj, k_bend, endpoint_from=False, endpoint_to=False))
    u = jnp.linspace(0.0, 1.0, k1)
    origins.append(v[1] + u[:, None] * (v[0] - v[1]))
    dirs.append(jnp.broadcast_to(n[0], (k1, 2)))
    origins.append(jnp.broadcast_to(v[0], (kt, 2)))
    dirs.append(_fan(n[0], -d[0], kt, endpoint_from=False, endpoint_to=True))
    return jnp.concatenate(origins), jnp.concatenate(dirs)


def outline_points(P: jnp.ndarray, rho, V0, topo: Topology = DEFAULT_TOPOLOGY,
                   extra: jnp.ndarray | None = None):
    """Surface points of the dorsal outline (N_RAYS, 2) and the final |g| residual per ray.

    ``topo`` is the field's topology (static); for a mirror-symmetric skeleton
    :data:`~jtongue.model.MIDSAGITTAL_TOPOLOGY` gives the same outline at half the cost.
    ``extra`` (M, 3): points where the field is wanted too; its values (M,) are then returned
    third, from the same differentiable field evaluation as the rays' last step (one kernel
    for both, in the fit's Jacobians).
    """
    o, d = jax.lax.optimization_barrier(dorsal_rays(P))  # computed once, not per consumer
    t = rho / V0

    # The Newton iterations run on gradient-stopped inputs, so differentiating the fit does not
    # trace through them; only the last step carries the implicit derivative.
    Pc, rhoc, oc, dc, tc = jax.lax.stop_gradient((P, rho, o, d, t))

    def g_and_slope(s):
        f, grad = field_and_gradient_from_skeleton(Pc, rhoc, _lift(oc + s[:, None] * dc), topo)
        gs = -rhoc * (grad[:, 0] * dc[:, 0] + grad[:, 1] * dc[:, 1]) / (f * f)
        return rhoc / f - tc, jnp.where(jnp.abs(gs) > 1e-3, gs, 1e-3)

    def step(carry):
        s_next, _, _, _, i = carry
        g, gs = g_and_slope(s_next)
        return jnp.clip(s_next - g / gs, 0.05 * tc, 6.0 * tc), s_next, g, gs, i + 1

    def more(carry):
        _, _, g, _, i = carry
        return (i == 0) | ((i <= _NEWTON_STEPS) & (jnp.max(jnp.abs(g)) > RAY_TOL_MM))

    # Up to _NEWTON_STEPS updates, each pass evaluating g and its slope at the current iterate
    # (one copy of the kernel in the program).  The loop ends at the first iterate where every
    # ray is on the surface to RAY_TOL_MM: next to a triangle, an edge or a cap the field is
    # exactly rho / distance (the edge and vertex charges cancel the neighbours' rims), so the
    # start s = rho / V0 usually is the root and one pass suffices.
    s0 = jnp.full(o.shape[0], 1.0) * tc
    _, s, g_c, gs, _ = jax.lax.while_loop(more, step, (s0, s0, s0, s0, jnp.asarray(0)))
    # one more Newton step, whose derivative is the implicit-function one (closed-form field
    # derivatives, gradient-stopped slope)
    ray_pts = _lift(o + s[:, None] * d)
    if extra is None:
        f_rays = field_analytic(P, rho, ray_pts, topo)
    else:
        f_all = field_analytic(P, rho, jnp.concatenate([ray_pts, extra]), topo)
        f_rays, f_extra = f_all[: o.shape[0]], f_all[o.shape[0]:]
    g = rho / f_rays - t
    s_star = s - g / gs
    out = o + s_star[:, None] * d
    if extra is None:
        return out, jnp.abs(g_c)
    return out, jnp.abs(g_c), f_extra


def _lift(pts2):
    return jnp.concatenate([pts2, jnp.zeros_like(pts2[:, :1])], axis=1)


#: Segments per section of the coarse pass of :func:`polyline_signed_distance`.
SEARCH_STRIDE = 8


def _nearest_segment(qs, ls, mask):
    """Index (N,) of the nearest segment of polyline ``ls`` (M, 2) to every point ``qs``.

    ``ls`` is one line for all points (1, M, 2) or one per point (N, M, 2).  Written per
    coordinate with the segments on the major axis, and as two plain reductions (the smallest
    squared distance, then the first segment that has it, as ``argmin``): XLA's CPU backend
    runs an ``argmin`` (a reduction of value-index pairs) over the minor axis as a scalar loop,
    which took twice as long here.
    """
    ax, ay = ls[..., :-1, 0], ls[..., :-1, 1]
    bx, by = ls[..., 1:, 0] - ax, ls[..., 1:, 1] - ay
    inv_L2 = 1.0 / jnp.maximum(bx * bx + by * by, 1e-18)
    # (segments, N): the reductions below run over the major axis
    rx = qs[None, :, 0] - jnp.moveaxis(ax, -1, 0)
    ry = qs[None, :, 1] - jnp.moveaxis(ay, -1, 0)
    bx, by, inv_L2 = (jnp.moveaxis(v, -1, 0) for v in (bx, by, inv_L2))
    t = jnp.clip((rx * bx + ry * by) * inv_L2, 0.0, 1.0)
    dx = rx - t * bx
    dy = ry - t * by
    d2 = dx * dx + dy * dy
    if mask is not None:
        d2 = jnp.where(jnp.moveaxis(mask, -1, 0), d2, jnp.inf)
    best = jnp.min(d2, axis=0)
    iota = jnp.arange(d2.shape[0], dtype=jnp.int32).reshape((-1,) + (1,) * (d2.ndim - 1))
    # (a NaN distance matches nothing: the last segment then, an index in range)
    return jnp.min(jnp.where(d2 <= best, iota, d2.shape[0] - 1), axis=0)


def polyline_signed_distance(q: jnp.ndarray, line: jnp.ndarray, mask=None):
    """Signed distance of points q (N, 2) to polyline ``line`` (M, 2), positive on its left.

    ``mask`` (M-1,) optionally switches segments off (padding).
    Returns (distance (N,), arc parameter of the foot point (N,) in units of segments).

    The nearest segment is chosen on gradient-stopped values (the choice is piecewise
    constant), and only the distance to that one segment is differentiated: Jacobians then cost
    O(N) instead of O(N M).  A long line is searched in two passes: the nearest of every
    :data:`SEARCH_STRIDE`-th point (a knot), then the segments of the two sections on either
    side of that knot.  On a smooth line sampled much more finely than it bends (such as a
    contour's dense spline, 0.5 mm apart) the nearest segment lies within half a section of the
    nearest knot for every point closer to the line than its radius of curvature.
    """
    qs, ls = jax.lax.stop_gradient((q, line))
    M = line.shape[0]
    c = SEARCH_STRIDE
    if M - 1 <= 4 * c:
        k = _nearest_segment(qs, ls[None], None if mask is None else mask[None])
    else:
        n_sec = -(-(M - 1) // c)
        knots = np.minimum(np.arange(n_sec + 1) * c, M - 1)
        sec_mask = None if mask is None else mask[knots[:-1]][None]
        sec = _nearest_segment(qs, ls[knots][None], sec_mask)  # (N,)
        # fine segments of sections sec - 1 .. sec + 1 (indices clipped at the ends)
        first = (sec - 1) * c
        idx = jnp.clip(first[:, None] + jnp.arange(3 * c + 1), 0, M - 1)  # (N, 3c + 1)
        win = ls[idx]  # (N, 3c + 1, 2)
        win_mask = None if mask is None else mask[jnp.minimum(idx[:, :-1], M - 2)]
        j = _nearest_segment(qs, win, win_mask)
        k = jnp.minimum(jnp.take_along_axis(idx, j[:, None], axis=1)[:, 0], M - 2)
    # the chosen segment, differentiably; written per coordinate (sums over an axis of two
    # become library reductions that cost more than the whole rest of this function)
    ak = line[k]
    abk = line[k + 1] - ak
    bx, by = abk[:, 0], abk[:, 1]
    L2k = jnp.maximum(bx * bx + by * by, 1e-18)
    rx, ry = q[:, 0] - ak[:, 0], q[:, 1] - ak[:, 1]
    tk = jnp.clip((rx * bx + ry * by) / L2k, 0.0, 1.0)
    dx, dy = rx - tk * bx, ry - tk * by
    cross = bx * dy - by * dx
    # Perpendicular distance where the foot is inside a segment (smooth through zero);
    # the distance to the end point otherwise.
    perp = cross / jnp.sqrt(L2k)
    radial = jnp.where(cross >= 0, 1.0, -1.0) * jnp.sqrt(dx * dx + dy * dy + 1e-18)
    inner = (tk > 0.0) & (tk < 1.0)
    return jnp.where(inner, perp, radial), k + tk


def nearest_on_polyline(points: np.ndarray, line: np.ndarray):
    """For every point (N, 2), on the polyline ``line`` (M, 2) (host arrays, its segments, not
    only its vertices): ``(distance (N,), foot point (N, 2), segment k (N,), fraction t (N,))``
    of the nearest foot, at fraction ``t`` of segment ``k``."""
    points = np.asarray(points, dtype=float)
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(-1)
                / np.maximum((ab ** 2).sum(1), 1e-300), 0.0, 1.0)
    feet = a[None] + t[..., None] * ab[None]
    d = np.linalg.norm(points[:, None, :] - feet, axis=-1)
    k = np.argmin(d, axis=1)
    rows = np.arange(len(points))
    return d[rows, k], feet[rows, k], k, t[rows, k]
