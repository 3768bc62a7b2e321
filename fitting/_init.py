"""Initial pose of the skeleton from a contour's own geometry.

The dorsal outline of the model lies about ``t = rho / V0`` outside the median chain.  So the
contour is offset inwards by ``t`` (towards the tongue body), the tip point ``vl[0]`` is put
``t`` behind the contour's tip end along that offset curve, and the two inner median points are
the breakpoints of the three-segment polyline that best follows the offset curve (a small grid
search).  The root segment therefore already bends down into the pharynx when the contour does,
instead of hanging straight back from the dorsum.  The offset's normals come from chords of a
few mm (a tracing's noise would make the spline's own normals, and so the offset, jagged), and
a contour that stops short of the tip (ultrasound) is first continued past its end, so that the
chain's tip segment reaches beyond it as the tongue does.

That search assumes the base's thickness, which can be far from the tongue's.  The chain and
the thickness are then refined together: the model's outline is, to first order, the chain's
offset by ``t`` with round caps at its ends and bends, so the refinement minimises
``sum (|p - R(p)| - t)^2`` over the contour's points ``p`` (``R(p)`` the closest point of the
chain), a 9-parameter least-squares problem solved from three thickness starts at once.  The fit
starts from whichever of the two poses has the lower loss.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jtongue.model import FIELDS, POSITIVE_FIELDS, ShapeParams, host_params, host_vector


def _resample(P: np.ndarray, n: int) -> np.ndarray:
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, P[:, 0]), np.interp(u, s, P[:, 1])])


#: Half-width (mm) of the chord that gives the offset's normals: a tracing's noise turns the
#: normals of its dense spline by tens of degrees from point to point, and the offset by ``t``
#: multiplies that into a jagged curve (2.5x the contour's length at 0.3 mm noise), which sends
#: the breakpoint search astray.
_NORMAL_HALF_WIDTH_MM = 3.0


def _inward_normals(P: np.ndarray) -> np.ndarray:
    """Unit normals to the right of the root -> tip direction (into the tongue body), for
    polylines ``P`` (..., n, 2) of evenly spaced points: from the chord between the points
    :data:`_NORMAL_HALF_WIDTH_MM` before and after each (clipped at the ends)."""
    n = P.shape[-2]
    length = np.sum(np.linalg.norm(np.diff(P, axis=-2), axis=-1), axis=-1)
    k = np.maximum(1, np.round(_NORMAL_HALF_WIDTH_MM * (n - 1) / np.maximum(length, 1e-12)))
    i = np.arange(n)
    k = k.astype(int)[..., None]
    ahead = np.minimum(i + k, n - 1)[..., None]
    behind = np.maximum(i - k, 0)[..., None]
    t = np.take_along_axis(P, ahead, axis=-2) - np.take_along_axis(P, behind, axis=-2)
    t /= np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-12)
    return np.stack([t[..., 1], -t[..., 0]], axis=-1)


def _pair_errors(C: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest distance of the points ``a..b`` of a polyline from the chord between them.

    ``C`` (B, n, 2) polylines, ``a`` and ``b`` (B, P) point indices of the pairs' ends (pairs
    of polyline ``C[i]`` in row ``i``).
    Returns (B, P); ``inf`` where the chord is degenerate or ``b <= a``.
    """
    rows = np.arange(C.shape[0])[:, None]
    A = C[rows, a]  # (B, P, 2)
    d = C[rows, b] - A
    L = np.linalg.norm(d, axis=-1)
    n = np.stack([-d[..., 1], d[..., 0]], axis=-1) / np.maximum(L, 1e-300)[..., None]
    # (C[k] - C[a]) . n for every pair and point of the polyline: one matrix product
    m = C.shape[1]
    flat = np.empty(a.size * m + 1)  # one element more: a window may end past the last row
    flat[-1] = 0.0
    dev = flat[:-1].reshape(*a.shape, m)
    np.matmul(n, C.transpose(0, 2, 1), out=dev)
    np.subtract(dev, np.sum(A * n, axis=-1)[..., None], out=dev)
    np.abs(dev, out=dev)
    # the maximum over the points a..b of each pair: windows [a, b + 1) of the flattened rows
    # (the gaps between them are reduced too and dropped), one pass over the deviations
    row = np.arange(a.size).reshape(a.shape) * m
    lo = row + np.clip(a, 0, m - 1)
    hi = row + np.clip(np.maximum(b, a) + 1, 1, m)
    err = np.maximum.reduceat(flat, np.stack([lo, hi], axis=-1).reshape(-1))[::2]
    return np.where((L >= 1e-9) & (b > a), err.reshape(a.shape), np.inf)


#: Thickness starts of the chain refinement, relative to the base's ``rho / V0``.
_THICKNESS_STARTS = (1.0, 1.4, 1.8)
#: Weight (per mm) that keeps the refined chain near the grid-search chain where the contour
#: does not determine it (e.g. past the end of a contour without the tip).
_CHAIN_PRIOR = 0.02
_CHAIN_ITERATIONS = 30


#: Shortest median segment (mm) the refinement accepts without a penalty.
_MIN_SEGMENT_MM = 4.0


@jax.jit
def _chain_residuals(V, t, P):
    """``|p - R(p)| - t`` for chains ``V`` (S, 4, 2) and thicknesses ``t`` (S,), at points
    ``P`` (S, N, 2) of each: ``R(p)`` the chain's closest point; then ``max(0, L_min - L_i)``
    for the three segment lengths (a chain whose segment collapses is no tongue).  Returns
    (S, N + 3) residuals and their (S, N + 3, 9) Jacobian w.r.t. the chain's 8 coordinates and
    ``t``.

    Near the chain's ends and bends the closest point is a vertex, so the zero set is the
    chain's offset with round caps: the model's outline (tip and root fans, bends) to first
    order.  Compiled (one fused pass over the points instead of some thirty NumPy passes) and
    written per segment, so that it holds no reductions or gathers over the small axes.
    """
    S = V.shape[0]
    px, py = P[..., 0], P[..., 1]
    seg = []  # per segment: squared distance, offset from the closest point, its parameter
    for i in range(3):
        ax, ay = V[:, i, 0:1], V[:, i, 1:2]
        dx, dy = V[:, i + 1, 0:1] - ax, V[:, i + 1, 1:2] - ay
        L2 = jnp.maximum(dx * dx + dy * dy, 1e-12)
        rx, ry = px - ax, py - ay
        tau = jnp.clip((rx * dx + ry * dy) / L2, 0.0, 1.0)
        ex, ey = rx - tau * dx, ry - tau * dy
        seg.append((ex * ex + ey * ey, ex, ey, tau))
    # the closest segment of every point (the first of equals, as argmin)
    first = (seg[0][0] <= seg[1][0]) & (seg[0][0] <= seg[2][0])
    second = ~first & (seg[1][0] <= seg[2][0])
    d2, ex, ey, tk = (jnp.where(first, a, jnp.where(second, b, c))
                      for a, b, c in zip(*seg, strict=True))
    dist = jnp.sqrt(jnp.maximum(d2, 1e-24))
    # kept: fused into the Jacobian's columns below, the distances would be redone per column
    dist, nx, ny, tk, k = jax.lax.optimization_barrier(
        (dist, ex / dist, ey / dist, tk, jnp.where(first, 0, jnp.where(second, 1, 2))))
    # the closest point R = (1 - tk) V_k + tk V_{k+1}: d|p - R| / d V_j = -w_j n
    j = jnp.arange(4)
    w = (jnp.where(j == k[..., None], 1.0 - tk[..., None], 0.0)
         + jnp.where(j == k[..., None] + 1, tk[..., None], 0.0))  # (S, N, 4)
    n = jnp.stack([nx, ny], axis=-1)  # (S, N, 2)
    J_pts = jnp.concatenate([(-w[..., :, None] * n[..., None, :]).reshape(*nx.shape, 8),
                             -jnp.ones_like(nx)[..., None]], axis=-1)  # (S, N, 9)
    D = V[:, 1:] - V[:, :-1]  # (S, 3, 2)
    L = jnp.sqrt(jnp.maximum(D[..., 0] * D[..., 0] + D[..., 1] * D[..., 1], 1e-12))  # (S, 3)
    u = jnp.where((L < _MIN_SEGMENT_MM)[..., None], D / L[..., None], 0.0)  # dL_i/dV_{i+1}
    zero = jnp.zeros((S, 2))
    J_len = jnp.stack([jnp.concatenate(
        [zero] * i + [u[:, i], -u[:, i]] + [zero] * (2 - i) + [jnp.zeros((S, 1))], axis=-1)
        for i in range(3)], axis=1)  # (S, 3, 9)
    r = jnp.concatenate([dist - t[:, None], jnp.maximum(_MIN_SEGMENT_MM - L, 0.0)], axis=1)
    return r, jnp.concatenate([J_pts, J_len], axis=1)


#: Padded row counts (contours times thickness starts) of the chain refinement's residuals
#: (one compiled program each; longer batches are refined in pieces of the largest).
_REFINE_ROWS = (3, 12, 48, 96, 192)


def _refine_chains(V: np.ndarray, t0: np.ndarray, P: np.ndarray, *,
                   fit_thickness: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Levenberg-Marquardt on chain and thickness for C contours and S thickness starts at once.

    The chain whose round-capped offset by ``t`` best follows the points (least squares, with a
    weak pull towards the starting chain), per contour the best of its starts.  A contour's
    starts stop together at the first iteration in which none of them takes a real step (or
    after ``_CHAIN_ITERATIONS``), so its result does not depend on the other contours solved
    with it.

    Parameters
    ----------
    V : (C, 4, 2) starting chains; t0 : (C, S) starting thicknesses; P : (C, N, 2) points.
    fit_thickness : bool
        False keeps ``t0[:, 0]`` (and uses that start only).

    Returns
    -------
    (C, 4, 2) chains and (C,) thicknesses.
    """
    if not fit_thickness:
        t0 = t0[:, :1]
    C, S = t0.shape
    x0 = np.concatenate([np.repeat(V.reshape(C, 1, 8), S, axis=1), t0[..., None]], axis=2)
    x0 = x0.reshape(C * S, 9)
    P = np.repeat(P, S, axis=0)
    x = x0.copy()
    eye = np.eye(9)
    keep_t = 1.0 if fit_thickness else 0.0

    prior2 = _CHAIN_PRIOR ** 2

    # the residuals are evaluated for a fixed number of rows (the compiled program's), the
    # rows asked for written into them; the others are left as they are and not read
    n_rows = next((k for k in _REFINE_ROWS if k >= len(x)),
                  -(-len(x) // _REFINE_ROWS[-1]) * _REFINE_ROWS[-1])
    buf = np.concatenate([x, np.repeat(x[-1:], n_rows - len(x), axis=0)])
    P_buf = np.concatenate([P, np.repeat(P[-1:], n_rows - len(x), axis=0)])

    def cost(x, rows):
        # residuals and Jacobian of the data; the prior _CHAIN_PRIOR (x - x0) enters the sums
        buf[rows] = x
        r, J = _chain_residuals(buf[:, :8].reshape(-1, 4, 2), buf[:, 8], P_buf)
        r, J = np.asarray(r)[rows], np.asarray(J)[rows]
        J[..., 8] *= keep_t
        dev = x - x0[rows]
        return r, J, np.sum(r * r, -1) + prior2 * np.sum(dev * dev, -1)

    rows = np.arange(len(x))
    r, J, c = cost(x, rows)
    lam = np.full(len(x), 1e-2)
    active = np.ones(len(x), dtype=bool)
    for _ in range(_CHAIN_ITERATIONS):
        a = np.nonzero(active)[0]  # rows still iterating (finished ones are not recomputed)
        Ja, ra = J[a], r[a]
        A = np.matmul(Ja.transpose(0, 2, 1), Ja) + prior2 * eye
        g = np.matmul(Ja.transpose(0, 2, 1), ra[..., None])[..., 0] + prior2 * (x[a] - x0[a])
        damp = lam[a, None] * (np.diagonal(A, axis1=1, axis2=2) + 1e-9)
        dx = -np.linalg.solve(A + damp[:, :, None] * eye, g[..., None])[..., 0]
        xn = x[a] + dx
        xn[:, 8] = np.maximum(xn[:, 8], 1.0)
        rn, Jn, cn = cost(xn, a)
        better = cn < c[a]
        acc = a[better]
        x[acc], r[acc], J[acc], c[acc] = xn[better], rn[better], Jn[better], cn[better]
        lam[a] = np.where(better, np.maximum(lam[a] / 3.0, 1e-7), lam[a] * 4.0)
        # a contour's starts stop together, at the first iteration where none of them takes
        # a real step (all rejected or negligible)
        quiet = np.ones(len(x), dtype=bool)
        quiet[a] = ~better | (np.max(np.abs(dx), axis=1) < 1e-4)
        active &= ~np.repeat(quiet.reshape(C, S).all(axis=1), S)
        if not active.any():
            break
    best = np.argmin(c.reshape(C, S), axis=1) + S * np.arange(C)
    return x[best, :8].reshape(C, 4, 2), x[best, 8]


#: How far (mm) past the anterior end of a contour that stops short of the tip (ultrasound)
#: the breakpoint search assumes the tongue to go on, straight along the contour's last few
#: mm: the tip segment then reaches past the contour's end, as the tongue does, instead of the
#: chain ending there and spending a segment on the root's end.
_HIDDEN_TIP_MM = 15.0


def tip_reached(dense: np.ndarray) -> bool:
    """Whether a contour's anterior end wraps round the tip: it turns downwards over its last
    ~15 mm (the blade curls down to the tip); an ultrasound contour usually stops on the blade,
    still running forwards.  ``dense`` (M, 2), root first, densely sampled."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    tail = dense[s >= s[-1] - 15.0]
    if len(tail) < 3:
        return False
    t_end = tail[-1] - tail[-2]
    t_end = t_end / np.linalg.norm(t_end)
    t0 = tail[1] - tail[0]
    t0 = t0 / np.linalg.norm(t0)
    turn = np.degrees(np.arccos(np.clip(t0 @ t_end, -1.0, 1.0)))
    return bool(t_end[1] < -0.5 or turn > 45.0)


def _continued(dense: np.ndarray, length_mm: float) -> np.ndarray:
    """``dense`` continued straight past its anterior end by ``length_mm`` (0.5 mm spacing),
    along the direction of its last 3 mm."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    tail = dense[s >= s[-1] - 3.0]
    u = tail[-1] - tail[0]
    u = u / max(float(np.linalg.norm(u)), 1e-12)
    steps = np.linspace(0.5, length_mm, max(1, int(round(length_mm / 0.5))))
    return np.concatenate([dense, dense[-1] + steps[:, None] * u])


def _breakpoint_grid():
    grid = np.linspace(0.1, 0.9, 17)
    u1, u2 = np.nonzero(grid[None, :] > grid[:, None] + 0.05)  # breakpoint pairs, in order
    return grid, u1, u2


#: The breakpoint grid of :func:`_grid_chains`: relative positions along the contour and the
#: (root-side, tip-side) index pairs of the candidate breakpoints, in grid order.
_GRID = _breakpoint_grid()


def _grid_chains(denses, t: float, tips=None) -> np.ndarray:
    """Median chains (B, 4, 2), tip first, from the contours offset inwards by ``t``.

    Per contour: resampled to 200 points and offset by ``t``; the chain runs from a root node
    to a tip node on the offset curve, through the pair of breakpoints (from a grid) whose
    three-segment polyline deviates least from it (the smallest largest deviation; the first
    of equals in grid order).  A contour whose tip is not reached (``tips[i]`` False) is first
    continued by :data:`_HIDDEN_TIP_MM`.  All contours of the batch are searched in one set of
    array operations.
    """
    if tips is not None:
        denses = [d if seen else _continued(d, _HIDDEN_TIP_MM)
                  for d, seen in zip(denses, tips, strict=True)]
    C = np.stack([_resample(d, 200) for d in denses])
    C = C + t * _inward_normals(C)
    seg = np.diff(C, axis=1)
    s = np.concatenate([np.zeros((len(C), 1)),
                        np.cumsum(np.sqrt(seg[..., 0] ** 2 + seg[..., 1] ** 2), axis=1)], axis=1)
    total = s[:, -1]
    # the model's tip cap reaches t beyond vl0; the root fan reaches ~t/2 past vl3 along the
    # root (indices as np.searchsorted: the number of arc lengths below the value)
    i_tip = np.sum(s < np.maximum(total - t, 0.5 * total)[:, None], axis=1)
    i_root = np.sum(s < np.minimum(0.25 * t, 0.2 * total)[:, None], axis=1)
    grid, u1, u2 = _GRID
    cand = i_root[:, None] + np.round(grid[None, :] * (i_tip - i_root)[:, None]).astype(int)
    n_grid, n_pairs = len(grid), len(u1)
    # the three segments of every candidate chain: root -> cand[u1] -> cand[u2] -> tip
    ends_a = np.concatenate([np.repeat(i_root[:, None], n_grid, axis=1), cand[:, u1], cand], axis=1)
    ends_b = np.concatenate([cand, cand[:, u2], np.repeat(i_tip[:, None], n_grid, axis=1)], axis=1)
    E = _pair_errors(C, ends_a, ends_b)
    first, middle, last = E[:, :n_grid], E[:, n_grid:n_grid + n_pairs], E[:, n_grid + n_pairs:]
    e = np.maximum(np.maximum(first[:, u1], middle), last[:, u2])
    best = np.argmin(e, axis=1)
    rows = np.arange(len(C))
    i1, i2 = cand[rows, u2[best]], cand[rows, u1[best]]
    return C[rows[:, None], np.stack([i_tip, i1, i2, i_root], axis=1)]


def _chain_params(chains: np.ndarray, t: np.ndarray, base: ShapeParams) -> list[ShapeParams]:
    """Parameters of median chains ``chains`` (B, 4, 2), tip first, with thicknesses ``t``
    (B,): the tip position, segment lengths and bend angles, ``V0 = rho / t``, the other
    fields from ``base``."""
    d = chains[:, 1:] - chains[:, :-1]  # (B, 3, 2) edges tip -> root
    theta = np.arctan2(d[..., 1], -d[..., 0])  # orientation from -x, up positive

    def wrap(x):
        return (x + np.pi) % (2 * np.pi) - np.pi

    vecs = np.repeat(host_vector(base)[None], len(chains), axis=0)
    vecs[:, _CHAIN_INDEX] = np.column_stack([
        chains[:, 0, 0], chains[:, 0, 1], np.zeros(len(chains)), vecs[:, _RHO] / t,
        np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2), theta[:, 0], wrap(theta[:, 0] - theta[:, 1]),
        wrap(theta[:, 1] - theta[:, 2])])
    ok = np.all(np.isfinite(vecs), axis=1) & np.all(vecs[:, _POSITIVE_INDEX] > 0, axis=1)
    # checked here for all of them at once; a bad one is checked again to name its field
    return [host_params(v, validate=not good) for v, good in zip(vecs, ok, strict=True)]


#: Where :func:`_chain_params` writes its fields in the parameter vector.
_CHAIN_INDEX = np.array([FIELDS.index(k) for k in
                         ("x0", "y0", "z0", "V0", "l1", "l2", "l3", "a1", "a2", "a3")])
_RHO = FIELDS.index("rho")
_POSITIVE_INDEX = np.array([FIELDS.index(k) for k in POSITIVE_FIELDS])


def initial_candidates(dense: np.ndarray, *, base: ShapeParams | None = None,
                       fit_thickness: bool = True,
                       tip: bool | None = None) -> tuple[ShapeParams, ShapeParams]:
    """The grid-search pose and its refinement (see :func:`initial_params`), in that order."""
    return initial_candidates_batch([dense], base=base, fit_thickness=fit_thickness,
                                    tips=None if tip is None else [tip])[0]


def initial_candidates_batch(denses, *, base: ShapeParams | None = None,
                             fit_thickness: bool = True,
                             tips=None) -> list[tuple[ShapeParams, ShapeParams]]:
    """:func:`initial_candidates` of several contours, the refinements solved together.
    ``tips``: per contour whether it reaches the tip (default: :func:`tip_reached`)."""
    base = ShapeParams.default() if base is None else base
    t = float(base.rho) / float(base.V0)
    if tips is None:
        tips = [tip_reached(d) for d in denses]
    chains = _grid_chains(denses, t, tips)
    pts = np.stack([_resample(d, 60) for d in denses])
    starts = np.broadcast_to(t * np.asarray(_THICKNESS_STARTS), (len(denses), 3))
    refined, t_fit = _refine_chains(chains, starts, pts, fit_thickness=fit_thickness)
    geometric = _chain_params(chains, np.full(len(chains), t), base)
    fitted = _chain_params(refined, t_fit if fit_thickness else np.full(len(chains), t), base)
    return list(zip(geometric, fitted, strict=True))


def initial_params(dense: np.ndarray, *, base: ShapeParams | None = None,
                   refine: bool = True, fit_thickness: bool = True,
                   tip: bool | None = None) -> ShapeParams:
    """Initial :class:`ShapeParams` whose dorsal outline roughly follows ``dense`` (root -> tip).

    Parameters
    ----------
    dense : (M, 2) mm
        The contour, root first, densely sampled.
    base : ShapeParams, optional
        Values of the fields the contour does not determine (lateral lengths, coronal angles,
        rho); default :meth:`ShapeParams.default`.  Its ``rho / V0`` is the thickness the grid
        search assumes.
    refine : bool
        Refine the grid-search chain so that its round-capped offset follows the contour
        (least squares); False returns the grid-search pose.
    fit_thickness : bool
        Let the refinement move the thickness too (``V0``; else ``base.V0`` is kept).
    tip : bool, optional
        Whether the contour reaches the tip; default :func:`tip_reached`.  When it does not,
        the chain's tip segment reaches past the contour's end.
    """
    geometric, refined = initial_candidates(dense, base=base, fit_thickness=fit_thickness,
                                            tip=tip)
    return refined if refine else geometric
