"""A plain NumPy reference of the skeleton and the potential field.

Written independently of :mod:`jtongue.field`: the closest point on every primitive is found
with the textbook region test (Ericson, *Real-Time Collision Detection*, §5.1.5), one primitive
at a time, vectorised over the points.  Used by the tests (agreement to 1e-10) and by the
benchmarks (the baseline the JAX kernel is timed against).
"""

from __future__ import annotations

import math

import numpy as np

TRIANGLES = np.array(
    [(0, 4, 1), (0, 1, 5), (4, 6, 1), (1, 6, 2), (1, 7, 5), (1, 2, 7),
     (6, 8, 2), (2, 8, 3), (2, 9, 7), (2, 3, 9)]
)  # fmt: skip


def skeleton(p: dict) -> np.ndarray:
    """The consistent-convention skeleton written out longhand (docs/model.md, Skeleton)."""
    t1 = p["a1"]
    t2 = t1 - p["a2"]
    t3 = t2 - p["a3"]

    def unit(t):
        return np.array([-math.cos(t), math.sin(t), 0.0])

    def normal(t):
        return np.array([math.sin(t), math.cos(t), 0.0])

    v0 = np.array([p["x0"], p["y0"], p["z0"]])
    v1 = v0 + p["l1"] * unit(t1)
    v2 = v1 + p["l2"] * unit(t2)
    v3 = v2 + p["l3"] * unit(t3)
    frames = [(v1, normal((t1 + t2) / 2)), (v2, normal((t2 + t3) / 2)), (v3, normal(t3))]
    z = np.array([0.0, 0.0, 1.0])
    pts = [v0, v1, v2, v3]
    for k in range(6):
        base, n = frames[k // 2]
        side = -1.0 if k % 2 == 0 else 1.0
        c = p[f"c{k + 4}"]
        pts.append(base + p[f"l{k + 4}"] * (side * math.cos(c) * z + math.sin(c) * n))
    return np.array(pts)


def closest_on_segment(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    denom = ab @ ab
    if denom == 0:
        return np.broadcast_to(a, x.shape)
    t = np.clip((x - a) @ ab / denom, 0.0, 1.0)
    return a + t[:, None] * ab


def closest_on_triangle(x: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Ericson's closest point on triangle abc, vectorised over points x (N, 3)."""
    n = np.cross(b - a, c - a)
    if n @ n < 1e-12 * max((b - a) @ (b - a), (c - a) @ (c - a)) ** 2:
        cands = [closest_on_segment(x, a, b), closest_on_segment(x, b, c),
                 closest_on_segment(x, c, a)]
        d = np.stack([np.sum((x - q) ** 2, 1) for q in cands])
        return np.choose(np.argmin(d, 0)[:, None], cands)
    ab, ac = b - a, c - a
    ap = x - a
    d1, d2 = ap @ ab, ap @ ac
    bp = x - b
    d3, d4 = bp @ ab, bp @ ac
    cp = x - c
    d5, d6 = cp @ ab, cp @ ac
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    out = np.empty_like(x)
    done = np.zeros(len(x), bool)

    def put(mask, val):
        nonlocal done
        m = mask & ~done
        out[m] = val[m] if val.ndim == 2 else val
        done |= m

    put((d1 <= 0) & (d2 <= 0), a)
    put((d3 >= 0) & (d4 <= d3), b)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + v[:, None] * ab)
        put((d6 >= 0) & (d5 <= d6), c)
        w = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + w[:, None] * ac)
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), b + w[:, None] * (c - b))
        denom = 1.0 / (va + vb + vc)
        v = vb * denom
        w = vc * denom
    put(np.ones(len(x), bool), a + v[:, None] * ab + w[:, None] * ac)
    return out


def weights(triangles: np.ndarray = TRIANGLES, n_points: int = 10):
    """Edge and vertex weights counted directly from the triangle list."""
    count: dict[tuple[int, int], int] = {}
    for tri in triangles:
        for i in range(3):
            e = tuple(sorted((int(tri[i]), int(tri[(i + 1) % 3]))))
            count[e] = count.get(e, 0) + 1
    shared = [e for e, c in count.items() if c == 2]
    w_v = np.zeros(n_points)
    for v in range(n_points):
        k = sum(v in tri for tri in triangles)
        e = sum(v in edge for edge in shared)
        w_v[v] = (1 - k + e) if k else 0.0
    return shared, w_v


def field(P: np.ndarray, rho: float, x: np.ndarray, eps: float = 1e-24) -> np.ndarray:
    """Potential of skeleton P at points x (N, 3), one primitive at a time."""
    x = np.asarray(x, dtype=float)
    shared, w_v = weights()
    f = np.zeros(len(x))
    for a, b, c in TRIANGLES:
        q = closest_on_triangle(x, P[a], P[b], P[c])
        f += 1.0 / np.sqrt(np.sum((x - q) ** 2, 1) + eps)
    for i, j in shared:
        q = closest_on_segment(x, P[i], P[j])
        f -= 1.0 / np.sqrt(np.sum((x - q) ** 2, 1) + eps)
    for v in np.nonzero(w_v)[0]:
        f += w_v[v] / np.sqrt(np.sum((x - P[v]) ** 2, 1) + eps)
    return rho * f
