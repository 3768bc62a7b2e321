"""The soft-object potential of the skeleton (paper §3.3).

``f(r) = rho * sum_i w_i / |r - R_i(r)|`` where ``R_i(r)`` is the point of primitive ``i``
(triangle, shared edge or vertex) closest to ``r`` and ``w_i`` its weight from
:mod:`jtongue.model`.  The tongue surface is ``f = V0``.

Formulation, chosen so that XLA fuses it into one pass over the points:

* distances to all skeleton *edges* are computed once (clamped projection onto each segment);
  shared-edge charges and the rim of every triangle use them;
* the sum is unrolled over the few primitives, so every term is an elementwise expression over
  the points and XLA fuses the whole field into one loop (about 30x faster on a CPU than a
  points x primitives array formulation, which materialises large intermediates);
* a triangle's distance is the plane distance where the point projects inside it, else the
  smallest of its three edge distances (exact Euclidean distance to the closed triangle);
* everything is written with dot products against per-primitive vectors, so the per-point work
  is a few small matrix products and one fused elementwise kernel.

All divisions are guarded, so zero-area triangles and zero-length edges give finite values and
gradients; the potential is only singular on the skeleton itself (``|r - R| = 0``), where a tiny
softening ``eps`` keeps it finite.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ._params import ShapeParams
from ._skeleton import skeleton
from ._topology import DEFAULT_TOPOLOGY, Topology

#: Softening added to squared distances (mm^2), per dtype.
_EPS = {jnp.dtype("float32"): 1e-10, jnp.dtype("float64"): 1e-24}
#: Relative threshold under which a triangle counts as degenerate (no interior region).
_DEGENERATE = 1e-12


def _eps(dtype) -> float:
    return _EPS.get(jnp.dtype(dtype), 1e-10)


def _select(index: np.ndarray, n: int) -> np.ndarray:
    """One-hot matrix picking rows ``index`` of an (n, ...) array by a matrix product."""
    out = np.zeros((len(index), n))
    out[np.arange(len(index)), index] = 1.0
    return out


def _take(P: jnp.ndarray, index: np.ndarray) -> jnp.ndarray:
    # A constant one-hot product rather than a gather: under jvp/vmap (Jacobians in the
    # fitting code) gathers turn into large batched-gather programs that compile slowly.
    return jnp.asarray(_select(index, P.shape[0]), P.dtype) @ P


def _primitive_geometry(P: jnp.ndarray, topo: Topology):
    """Per-primitive vectors for the dot-product formulation (all small, per skeleton)."""
    E = topo.edges
    a = _take(P, E[:, 0])
    ab = _take(P, E[:, 1]) - a
    L2 = jnp.sum(ab * ab, axis=-1)
    tiny = jnp.asarray(1e-30, P.dtype)
    invL2 = 1.0 / jnp.maximum(L2, tiny)
    T = topo.triangles
    ta, tb, tc = _take(P, T[:, 0]), _take(P, T[:, 1]), _take(P, T[:, 2])
    n = jnp.cross(tb - ta, tc - ta)
    n2 = jnp.sum(n * n, axis=-1)
    scale = jnp.maximum(jnp.sum((tb - ta) ** 2, -1), jnp.sum((tc - ta) ** 2, -1))
    valid = n2 > _DEGENERATE * scale * scale
    inv_n2 = 1.0 / jnp.maximum(n2, tiny)
    # Inside test: the projection of x lies in the triangle iff (x - v_k) . (n x e_k) >= 0 for
    # the three directed edges e_k = v_{k+1} - v_k.
    verts = jnp.stack([ta, tb, tc], axis=1)  # (T, 3, 3)
    edge_vec = jnp.roll(verts, -1, axis=1) - verts
    m = jnp.cross(n[:, None, :], edge_vec)  # (T, 3, 3)
    m_off = jnp.sum(m * verts, axis=-1)  # (T, 3)
    n_off = jnp.sum(n * ta, axis=-1)
    return a, ab, invL2, n, inv_n2, valid, m, m_off, n_off


def _centred(P: jnp.ndarray, points: jnp.ndarray, topo: Topology):
    """Skeleton and points in the points' dtype, centred on the skeleton, and the primitives'
    geometry (float32 keeps its digits in the expanded squares)."""
    P = P.astype(points.dtype)
    centre = jax.lax.stop_gradient(jnp.mean(P, axis=0))
    P = P - centre
    return P, points - centre, _primitive_geometry(P, topo)


def field_from_skeleton(P: jnp.ndarray, rho: Any, points: jnp.ndarray,
                        topo: Topology = DEFAULT_TOPOLOGY) -> jnp.ndarray:
    """Potential at ``points`` (N, 3) of skeleton ``P`` (10, 3); not jitted (use inside jit).

    The loops below run over the (static, few) primitives, never over points: every term is
    an elementwise expression over all points, so XLA fuses the whole sum into one kernel and
    each edge distance is computed once and shared by the edge charge and the triangle rims.
    """
    dtype = points.dtype
    P, x, (a, ab, invL2, n, inv_n2, valid, m, m_off, n_off) = _centred(P, points, topo)
    x0, x1, x2 = x[:, 0], x[:, 1], x[:, 2]
    xx = x0 * x0 + x1 * x1 + x2 * x2

    def dot(v):
        return x0 * v[0] + x1 * v[1] + x2 * v[2]

    aab = jnp.sum(a * ab, -1)
    a2 = jnp.sum(a * a, -1)
    L2 = jnp.sum(ab * ab, -1)
    d2_edge = []
    for e in range(len(topo.edges)):
        s = dot(ab[e]) - aab[e]  # (x - a) . ab
        t = jnp.clip(s * invL2[e], 0.0, 1.0)
        d2_edge.append(jnp.maximum(xx - 2.0 * dot(a[e]) + a2[e] - t * (2.0 * s - t * L2[e]), 0.0))
    eps = _eps(dtype)
    f = jnp.zeros_like(xx)
    for e in np.nonzero(topo.edge_weights)[0]:
        f = f + float(topo.edge_weights[e]) * jax.lax.rsqrt(d2_edge[e] + eps)
    te = topo.triangle_edges
    for k in range(len(topo.triangles)):
        rim = jnp.minimum(jnp.minimum(d2_edge[te[k, 0]], d2_edge[te[k, 1]]), d2_edge[te[k, 2]])
        h = dot(n[k]) - n_off[k]  # (x - a) . n
        inside = valid[k]
        for j in range(3):
            inside = inside & (dot(m[k, j]) >= m_off[k, j])
        f = f + float(topo.triangle_weights[k]) * jax.lax.rsqrt(
            jnp.where(inside, h * h * inv_n2[k], rim) + eps)
    vpts = _take(P, np.nonzero(topo.vertex_weights)[0])
    for i, v in enumerate(np.nonzero(topo.vertex_weights)[0]):
        pv = vpts[i]
        d2 = jnp.maximum(xx - 2.0 * dot(pv) + jnp.sum(pv * pv), 0.0)
        f = f + float(topo.vertex_weights[v]) * jax.lax.rsqrt(d2 + eps)
    return jnp.asarray(rho, dtype) * f


def field_from_skeleton_compact(P: jnp.ndarray, rho: Any, points: jnp.ndarray,
                                topo: Topology = DEFAULT_TOPOLOGY) -> jnp.ndarray:
    """The same potential as :func:`field_from_skeleton`, written array-wise over primitives.

    A handful of (N, primitives) array operations instead of an unrolled sum: slower per point
    on large grids, but a far smaller XLA program, so it compiles in a fraction of the time.
    Used where few points are evaluated many times inside a solver (contour fitting).
    """
    dtype = points.dtype
    P, x, (a, ab, invL2, n, inv_n2, valid, m, m_off, n_off) = _centred(P, points, topo)
    rel = x[:, None, :] - a[None]  # (N, E, 3)
    t = jnp.clip(jnp.sum(rel * ab[None], -1) * invL2, 0.0, 1.0)
    diff = rel - t[..., None] * ab[None]
    d2_edge = jnp.sum(diff * diff, -1)  # (N, E)
    h = x @ n.T - n_off  # (N, T)
    side = jnp.einsum("nd,tkd->ntk", x, m) - m_off
    inside = jnp.all(side >= 0.0, axis=-1) & valid
    te = topo.triangle_edges
    ne = len(topo.edges)
    rim = d2_edge @ jnp.asarray(_select(te[:, 0], ne).T, dtype)
    for k in (1, 2):
        rim = jnp.minimum(rim, d2_edge @ jnp.asarray(_select(te[:, k], ne).T, dtype))
    d2_tri = jnp.where(inside, h * h * inv_n2, rim)
    vidx = np.nonzero(topo.vertex_weights)[0]
    d2_vert = jnp.sum((x[:, None, :] - _take(P, vidx)[None]) ** 2, -1)
    eps = _eps(dtype)
    f = (
        jax.lax.rsqrt(d2_tri + eps) @ jnp.asarray(topo.triangle_weights, dtype)
        + jax.lax.rsqrt(d2_edge + eps) @ jnp.asarray(topo.edge_weights, dtype)
        + jax.lax.rsqrt(d2_vert + eps) @ topo.vertex_weights[vidx].astype(dtype)
    )
    return jnp.asarray(rho, dtype) * f


def _value_and_skeleton_derivative(P: jnp.ndarray, points: jnp.ndarray, topo: Topology):
    """The potential for ``rho = 1`` and its derivative with respect to the skeleton points.

    Returns ``(f_unit (N,), index, D, grad)``: ``D`` (N, len(index), 3) is ``d f / d P[index]``
    for the skeleton points that the topology's primitives use (the others have zero
    derivative), ``grad`` (N, 3) is ``d f / d x = -sum_j D_j``.

    ``d f / d P_j = sum_i w_i lambda_ij (x - R_i) / |x - R_i|^3``: the closest point ``R_i`` of
    primitive ``i`` moves with the skeleton by its barycentric weights ``lambda_ij`` (its own
    motion along the primitive does not change the distance to first order, the envelope
    theorem).  A triangle's rim term acts through its nearest edge.  The sum is unrolled over
    the primitives, as in :func:`field_from_skeleton`, so every accumulator is an elementwise
    expression over the points and the whole pass is one fused loop.
    """
    P, x, (a, ab, invL2, n, inv_n2, valid, m, m_off, n_off) = _centred(P, points, topo)
    x0, x1, x2 = x[:, 0], x[:, 1], x[:, 2]

    def dot(v):
        return x0 * v[0] + x1 * v[1] + x2 * v[2]

    eps = _eps(points.dtype)
    E, T = topo.edges, topo.triangles
    D: dict[int, list] = {}

    def acc(j, c, r):
        j = int(j)
        D[j] = [c * r[k] for k in range(3)] if j not in D else [D[j][k] + c * r[k]
                                                              for k in range(3)]

    edges = []  # (|x - R|^2, x - R, t) with R = a + t ab
    for e in range(len(E)):
        s = dot(ab[e]) - jnp.sum(a[e] * ab[e])
        t = jnp.clip(s * invL2[e], 0.0, 1.0)
        r = (x0 - a[e, 0] - t * ab[e, 0], x1 - a[e, 1] - t * ab[e, 1], x2 - a[e, 2] - t * ab[e, 2])
        edges.append((r[0] * r[0] + r[1] * r[1] + r[2] * r[2], r, t))
    f = jnp.zeros_like(x0)
    beta: list = [None] * len(E)  # per edge: the factor of x - R, shared by its two end points

    def add_beta(e, c):
        beta[e] = c if beta[e] is None else beta[e] + c

    for e in np.nonzero(topo.edge_weights)[0]:
        inv = jax.lax.rsqrt(edges[e][0] + eps)
        w = float(topo.edge_weights[e])
        f = f + w * inv
        add_beta(e, w * inv * inv * inv)
    te = topo.triangle_edges
    for k in range(len(T)):
        w = float(topo.triangle_weights[k])
        d0, d1, d2 = (edges[te[k, j]][0] for j in range(3))
        first = d0 <= jnp.minimum(d1, d2)
        second = ~first & (d1 <= d2)
        rim = jnp.where(first, d0, jnp.where(second, d1, d2))
        h = dot(n[k]) - n_off[k]  # (x - a) . n
        side = [dot(m[k, j]) - m_off[k, j] for j in range(3)]  # area coordinates times |n|^2
        inside = valid[k] & (side[0] >= 0.0) & (side[1] >= 0.0) & (side[2] >= 0.0)
        inv = jax.lax.rsqrt(jnp.where(inside, h * h * inv_n2[k], rim) + eps)
        f = f + w * inv
        cube = w * inv * inv * inv
        out = jnp.where(inside, 0.0, cube)
        add_beta(te[k, 0], jnp.where(first, out, 0.0))
        add_beta(te[k, 1], jnp.where(second, out, 0.0))
        add_beta(te[k, 2], jnp.where(~first & ~second, out, 0.0))
        # on the plane x - R = h n / |n|^2; vertex k+2's barycentric weight is side k / |n|^2
        gamma = jnp.where(inside, cube * h * inv_n2[k] * inv_n2[k], 0.0)
        for j in range(3):
            acc(T[k, (j + 2) % 3], gamma * side[j], n[k])
    for e in range(len(E)):
        if beta[e] is not None:
            _, r, t = edges[e]
            bt = beta[e] * t
            acc(E[e, 0], beta[e] - bt, r)
            acc(E[e, 1], bt, r)
    vidx = np.nonzero(topo.vertex_weights)[0]
    vpts = _take(P, vidx)
    for i, v in enumerate(vidx):
        r = (x0 - vpts[i, 0], x1 - vpts[i, 1], x2 - vpts[i, 2])
        inv = jax.lax.rsqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + eps)
        w = float(topo.vertex_weights[v])
        f = f + w * inv
        acc(v, w * inv * inv * inv, r)
    index = np.array(sorted(D))
    flat = [D[j][k] for j in index for k in range(3)]
    # The barrier makes XLA compute the accumulators in one pass and keep them: fused straight
    # into the stack below, every one of them would recompute the shared distance terms.
    f, flat = jax.lax.optimization_barrier((f, flat))
    # d f / d x = -sum_j D_j (translation invariance), summed elementwise from the kept
    # accumulators: a reduction over the small skeleton axis runs as a slow library call
    # (kept too: fused into its consumers, the sum would be redone for every tangent)
    grad = jax.lax.optimization_barrier(
        jnp.stack([-functools.reduce(jnp.add, flat[k::3]) for k in range(3)], axis=-1))
    return f, index, jnp.stack(flat, axis=-1).reshape(x.shape[0], len(index), 3), grad


@functools.partial(jax.custom_jvp, nondiff_argnums=(3,))
def field_analytic(P: jnp.ndarray, rho: Any, points: jnp.ndarray,
                   topo: Topology = DEFAULT_TOPOLOGY) -> jnp.ndarray:
    """:func:`field_from_skeleton` with closed-form forward derivatives.

    Forward-mode derivatives (``jax.jvp``, ``jax.jacfwd``) with respect to the skeleton, rho
    and the points come from the closest points' barycentric weights (envelope theorem)
    instead of autodiff through the distance computations: one fused pass computes
    ``d f / d P`` (N, 10, 3) and every tangent is a small contraction with it.  This is the
    kernel of the contour fit's Jacobians.  ``topo`` is static (hashable); a contour fit of a
    symmetric skeleton passes :data:`~jtongue.model.MIDSAGITTAL_TOPOLOGY`.
    """
    return field_from_skeleton(P, rho, points, topo)


@field_analytic.defjvp
def _field_analytic_jvp(topo, primals, tangents):
    P, rho, x = primals
    dP, drho, dx = tangents
    dtype = x.dtype
    f_unit, index, D, grad = _value_and_skeleton_derivative(P, x, topo)
    rho = jnp.asarray(rho, dtype)
    # d f = rho (sum_j D_j . dP_j + grad . dx) + f_unit drho, grad = -sum_j D_j
    dP = jnp.asarray(dP, dtype)[index]
    dx = jnp.asarray(dx, dtype)
    df = (jnp.einsum("njk,jk->n", D, dP)
          + grad[:, 0] * dx[:, 0] + grad[:, 1] * dx[:, 1] + grad[:, 2] * dx[:, 2])
    return rho * f_unit, rho * df + f_unit * jnp.asarray(drho, dtype)


def field_and_gradient_from_skeleton(P, rho, points, topo: Topology = DEFAULT_TOPOLOGY):
    """``(f, grad_x f)`` at ``points`` (N, 3), written out analytically.

    For every primitive ``d(|x - R|^2)/dx = 2 (x - R)`` (the closest point moves only
    tangentially), so each term's gradient is ``-w rho (x - R) / |x - R|^3``.  The same
    unrolled, elementwise form as :func:`field_from_skeleton` keeps it one fused kernel (autodiff
    of the unrolled sum does not fuse and is ~30x slower).  Differentiable again with respect
    to ``P`` and ``rho`` through ordinary autodiff.
    """
    dtype = points.dtype
    P, x, (a, ab, invL2, n, inv_n2, valid, m, m_off, n_off) = _centred(P, points, topo)
    x0, x1, x2 = x[:, 0], x[:, 1], x[:, 2]

    def dot(v):
        return x0 * v[0] + x1 * v[1] + x2 * v[2]

    eps = _eps(dtype)
    edges = []  # (d2, (rx, ry, rz)) with r = x - R
    for e in range(len(topo.edges)):
        s = dot(ab[e]) - jnp.sum(a[e] * ab[e])
        t = jnp.clip(s * invL2[e], 0.0, 1.0)
        r = (x0 - a[e, 0] - t * ab[e, 0], x1 - a[e, 1] - t * ab[e, 1], x2 - a[e, 2] - t * ab[e, 2])
        edges.append((r[0] * r[0] + r[1] * r[1] + r[2] * r[2], r))
    f = jnp.zeros_like(x0)
    g = [jnp.zeros_like(x0) for _ in range(3)]

    def add(weight, d2, r):
        nonlocal f
        inv = jax.lax.rsqrt(d2 + eps)
        f = f + weight * inv
        c = -weight * inv * inv * inv
        for k in range(3):
            g[k] = g[k] + c * r[k]

    for e in np.nonzero(topo.edge_weights)[0]:
        add(float(topo.edge_weights[e]), *edges[e])
    te = topo.triangle_edges
    for k in range(len(topo.triangles)):
        d2, r = edges[te[k, 0]]
        for j in (1, 2):
            d2j, rj = edges[te[k, j]]
            closer = d2j < d2
            d2 = jnp.where(closer, d2j, d2)
            r = tuple(jnp.where(closer, rj[i], r[i]) for i in range(3))
        h = dot(n[k]) - n_off[k]
        inside = valid[k]
        for j in range(3):
            inside = inside & (dot(m[k, j]) >= m_off[k, j])
        hs = h * inv_n2[k]
        d2 = jnp.where(inside, h * hs, d2)
        r = tuple(jnp.where(inside, hs * n[k, i], r[i]) for i in range(3))
        add(float(topo.triangle_weights[k]), d2, r)
    vidx = np.nonzero(topo.vertex_weights)[0]
    vpts = _take(P, vidx)
    for i, v in enumerate(vidx):
        r = (x0 - vpts[i, 0], x1 - vpts[i, 1], x2 - vpts[i, 2])
        add(float(topo.vertex_weights[v]), r[0] * r[0] + r[1] * r[1] + r[2] * r[2], r)
    scale = jnp.asarray(rho, dtype)
    return scale * f, scale * jnp.stack(g, axis=-1)


def _flatten_points(points) -> tuple[jnp.ndarray, tuple[int, ...]]:
    points = jnp.asarray(points)
    if points.shape[-1] != 3:
        raise InputError(f"points must have a trailing axis of length 3, got {points.shape}")
    if not jnp.issubdtype(points.dtype, jnp.floating):
        points = points.astype(jnp.float64)
    return points.reshape(-1, 3), points.shape[:-1]


@jax.jit
def _field_jit(params: ShapeParams, pts: jnp.ndarray) -> jnp.ndarray:
    return field_from_skeleton(skeleton(params), params.rho, pts)


@jax.jit
def _value_and_point_grad(params: ShapeParams, pts: jnp.ndarray):
    return field_and_gradient_from_skeleton(skeleton(params), params.rho, pts)


def field(params: ShapeParams, points: Any) -> jnp.ndarray:
    """Potential of the skeleton of ``params`` at ``points``.

    Parameters
    ----------
    params : ShapeParams
        Shape parameters (scalar fields).
    points : (..., 3) array_like, mm
        Query points; float32 input is evaluated in float32, float64 in float64.

    Returns
    -------
    (...) array
        ``f(points)``; the surface is ``f = params.V0``.  Differentiable with respect to both
        arguments (``jax.grad`` works through it).

    Examples
    --------
    >>> import jtongue
    >>> p = jtongue.ShapeParams.default()
    >>> float(jtongue.field(p, [[0.0, 100.0, 0.0]])[0]) > 0
    True
    """
    pts, shape = _flatten_points(points)
    return _field_jit(params, pts).reshape(shape)


def field_and_gradient(params: ShapeParams, points: Any) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Potential and its spatial gradient ``(f, grad f)`` at ``points`` (..., 3)."""
    pts, shape = _flatten_points(points)
    f, g = _value_and_point_grad(params, pts)
    return f.reshape(shape), g.reshape(*shape, 3)
