"""Adaptive "shrink-wrap" tessellation of the tongue surface (paper §3.3).

The surface ``f = V0`` is reached from a large near-sphere: for a small level ``V`` the far
field ``f ~ Q / |r - c|`` (``Q = rho * total_weight``, ``c`` the charge centre) makes
``{f = V}`` a sphere of radius about ``Q / V``.  An icosahedron is put on it, then ``V`` is
raised in geometric steps towards ``V0``.  After every step each vertex is moved onto the
current surface by linearised Newton steps along the gradient, and every edge that is not
*acceptable* is split:

    acceptable(a, b)  <=>  |a - b| <= lmax  and  angle(n(a), n(b)) <= alpha,

with ``n`` the unit surface normal at the end points.  A split inserts the midpoint of the edge,
projects it onto the surface and bisects *both* triangles that share the edge, so the mesh
stays a closed, consistently oriented 2-manifold at every stage.  The final level is ``V0``
itself, where the vertices are converged to ``|f - V0| / |grad f| <= 1e-7`` mm.

Beyond the paper (``docs/tessellation.md`` sums it up; the measurements and the reasons are in
``benchmarks/RESULTS.md``, Tessellation):

* splits are chosen array-wise, an independent set per pass: a triangle asks for its worst
  edge, or for its longest when the angle opposite the worst is below 30 deg (Rivara's
  longest-edge rule, so bisection breeds no needles); both triangles of an edge must agree;
* Delaunay flips, half-edge collapses of over-refined edges and tangential smoothing keep the
  triangles well shaped and the mesh lean; none of them ever makes an edge unacceptable;
* intermediate levels scale ``lmax`` with the size of their surface and cap ``alpha``;
* an optional ``tolerance_mm`` adds a deviation criterion (estimated from the second
  fundamental form along each edge, then measured at every edge midpoint and face centroid);
* a topology guard: a sphere can only become a genus-0, one-piece surface.  A Newton step that
  fails, a folded triangle, normals that jump across an edge, a pinching edge, runaway
  splitting, or an Euler characteristic / component count different from a coarse
  marching-cubes mesh means the level set changed topology on the way (a level is first
  retried with smaller steps); the tessellator then seeds from that marching-cubes mesh and
  refines it with the same machinery at ``V0``, and says so in ``mesh.info``.

Deviation bound: an edge whose end points lie on a circular arc, with end normals at angle
``theta``, lies within ``(L / 2) tan(theta / 4)`` of it, so an acceptable edge deviates by at
most ``(lmax / 2) tan(alpha / 4) ~ lmax * alpha / 8``, a triangle by at most 4/3 of that
(:func:`deviation_bound`).  With the paper's curvature bound ``beta`` (normal turning per unit
length, rad/mm), ``lmax <= alpha / beta`` makes the angle test hold on every sub-chord
(:func:`safe_lmax`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import InputError
from ..model import DEFAULT_TOPOLOGY, ShapeParams, skeleton
from ._kernels import eval_field_and_gradient
from ._marching import marching_cubes
from ._mesh import Mesh

#: Default largest angle between the surface normals at the two ends of an edge, rad (20 deg).
DEFAULT_ALPHA = math.radians(20.0)
#: Default longest edge, mm.
DEFAULT_LMAX = 6.0
#: Geometric growth of the level per step: ``V_{k+1} = V_k * (1 + growth)``.
DEFAULT_GROWTH = 0.25
#: Radius of the starting sphere in units of the skeleton radius (far-field regime).
_START_RADIUS = 2.0
#: Vertex tolerance (mm, first-order distance ``|f - V| / |grad f|``) on the final surface.
_TOL_FINAL = 1e-7
#: Smallest angle opposite an edge that a split may cut (see _nominate), rad.
_SPLIT_MIN_ANGLE = math.radians(30.0)
#: An unacceptable edge shorter than this many lmax is a topology symptom.
_MIN_EDGE = 1e-2
#: Vertex tolerance on intermediate surfaces, in units of lmax.
_TOL_SHRINK = 1e-3
#: Newton iterations allowed per projection before a vertex counts as failed.
_NEWTON_ITERS = 12
#: Collapse an edge only if every new edge has badness at most this.
_COLLAPSE_TARGET = 1.0
#: Only edges with badness below this are collapse candidates.
_COLLAPSE_BELOW = 0.7
#: Smallest radius ratio ``2 r_in / R_circ`` a collapse may create.
_MIN_QUALITY = 0.15
#: Largest normal angle used while the surface is still shrinking, rad (see _shrink_from_sphere).
_SHRINK_ALPHA_CAP = math.radians(20.0)
#: Shares of the tolerance the measured distances may use: at an edge midpoint (a quadric
#: patch deviates from a triangle by at most 4/3 of its edges' sagittae) and at the face
#: probes (a margin for the points between the probes).
_EDGE_SHARE, _FACE_SHARE = 0.75, 0.95
#: Barycentric points inside a face where the tolerance is measured: the centroid and the
#: interior points of the order-5 grid.  (The order-4 grid's three were seen to miss a patch
#: that bends near a corner: 0.32 mm at (1, 4, 1) / 6 against a tolerance of 0.3.)
_FACE_PROBES = np.array([(1 / 3, 1 / 3, 1 / 3)]
                        + [tuple(np.array(w) / 5) for w in
                           ((3, 1, 1), (1, 3, 1), (1, 1, 3), (2, 2, 1), (2, 1, 2), (1, 2, 2))])
#: Collapse / flip / relax rounds on the final surface.
_TIDY_ROUNDS = 4


@dataclass(frozen=True)
class _Field:
    """The field of one skeleton, in float64 through the bucket-padded kernel that marching
    cubes' Newton refinement uses too (so the two tessellators share compiled shapes)."""

    P: np.ndarray
    rho: float

    def eval(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return eval_field_and_gradient(self.P, self.rho, pts)


@dataclass(frozen=True)
class Criteria:
    """When an edge is acceptable (paper §3.3), optionally with a deviation tolerance.

    Attributes
    ----------
    lmax : float
        Longest edge, mm.
    alpha : float
        Largest angle between the end normals, rad.
    sagitta : float or None
        Largest estimated chord deviation ``|(n_b - n_a) . (b - a)| / 8``, mm (None: not
        used).
    """

    lmax: float
    alpha: float
    sagitta: float | None = None

    def badness(self, V: np.ndarray, N: np.ndarray, edges: np.ndarray) -> np.ndarray:
        """Largest ratio of an edge's measure to its bound; acceptable iff <= 1.

        The sagitta ratio enters as a square root so that every ratio scales like the edge
        length (halving an edge halves its badness) and one number ranks the edges.
        """
        a, b = edges[:, 0], edges[:, 1]
        dv = V[b] - V[a]
        dn = N[b] - N[a]
        length = np.sqrt(np.einsum("ij,ij->i", dv, dv))
        theta = 2.0 * np.arcsin(np.minimum(0.5 * np.sqrt(np.einsum("ij,ij->i", dn, dn)), 1.0))
        bad = np.maximum(length / self.lmax, theta / self.alpha)
        if self.sagitta is not None:
            # second fundamental form along the edge: (n_b - n_a) . (b - a) / 8 is the
            # sagitta of a quadric patch to second order; unlike the normal angle it leaves
            # out the twist of the normal about the edge, which moves no point off the chord
            sag = np.abs(np.einsum("ij,ij->i", dn, dv)) / 8.0
            bad = np.maximum(bad, np.sqrt(sag / self.sagitta))
        return bad

    def scaled(self, s: float, alpha_cap: float) -> Criteria:
        """The criteria of a surface ``s`` times larger (lengths scale, angles do not)."""
        return Criteria(self.lmax * s, min(self.alpha, alpha_cap),
                        None if self.sagitta is None else self.sagitta * s)


class _Run:
    """Mutable state of one tessellation: the mesh, the field and the counters."""

    def __init__(self, field: _Field, max_vertices: int, remesh: bool = True):
        self.field = field
        self.max_vertices = max_vertices
        self.remesh = remesh
        # set once the shrinking mesh is acceptable: from then on a large jump of the normal
        # across an edge means the surface folded
        self.watch_folds = False
        self.V = np.zeros((0, 3))
        self.N = np.zeros((0, 3))
        self.F = np.zeros((0, 3), dtype=np.int64)
        self.evaluations = 0
        self.splits = 0
        self.flips = 0
        self.collapses = 0
        self.steps = 0
        self.problem: str | None = None

    # ------------------------------------------------------------------ projection
    def project(self, pts: np.ndarray, level: float, tol: float, max_step: np.ndarray | float):
        """Newton steps ``p <- p - (f - V) grad f / |grad f|^2`` onto ``f = level``.

        Returns the points, their outward unit normals and whether each one converged to
        ``|f - level| / |grad f| <= tol`` (mm).  ``max_step`` (mm) caps a single step, so that a
        vertex near a critical point (``grad f -> 0``) cannot jump across the mesh.
        """
        x = np.array(pts, dtype=np.float64)
        ok = np.zeros(len(x), dtype=bool)
        normals = np.zeros_like(x)
        for _ in range(_NEWTON_ITERS + 1):
            f, g = self.field.eval(x)
            self.evaluations += len(x)
            gn = np.sqrt(np.sum(g * g, axis=1))
            finite = np.isfinite(f) & np.isfinite(gn) & (gn > 1e-300)
            gn_safe = np.where(finite, gn, 1.0)
            normals = -g / gn_safe[:, None]
            err = np.where(finite, np.abs(f - level) / gn_safe, np.inf)
            ok = err <= tol
            if ok.all():
                break
            step = np.where(finite, (f - level) / gn_safe, 0.0)
            step = np.clip(step, -max_step, max_step)
            # moving along -n (= +grad f / |grad f|) raises f
            x = x + np.where(ok, 0.0, step)[:, None] * normals
        return x, normals, ok

    # ------------------------------------------------------------------ helpers
    def badness(self, edges: np.ndarray, crit: Criteria) -> np.ndarray:
        return crit.badness(self.V, self.N, edges)

    def flag(self, reason: str) -> None:
        if self.problem is None:
            self.problem = reason


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle between unit vectors, rad (chord form: accurate for small angles, and cheap)."""
    d = u - v
    return 2.0 * np.arcsin(np.minimum(0.5 * np.sqrt(np.einsum("ij,ij->i", d, d)), 1.0))


@dataclass(frozen=True)
class _Connectivity:
    """Edges of a closed triangle mesh and how they attach to the faces.

    Half-edge ``h`` runs from ``F[h // 3, h % 3]`` to ``F[h // 3, (h % 3 + 1) % 3]``.
    """

    edges: np.ndarray  # (E, 2) sorted vertex pairs
    keys: np.ndarray  # (E,) sorted keys lo * n + hi
    face_edge: np.ndarray  # (F, 3) edge of half-edge (f, k)
    half: np.ndarray  # (E, 2) half-edge lo -> hi, half-edge hi -> lo
    manifold: bool
    n: int

    def has_edge(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        key = np.minimum(u, v) * self.n + np.maximum(u, v)
        i = np.clip(np.searchsorted(self.keys, key), 0, len(self.keys) - 1)
        return self.keys[i] == key

    def opposite(self, F: np.ndarray) -> np.ndarray:
        """(E, 2) vertex opposite each edge in its two faces."""
        h = self.half
        return F[h // 3, (h % 3 + 2) % 3]

    def valence(self) -> np.ndarray:
        return np.bincount(self.edges.ravel(), minlength=self.n)


def _connectivity(F: np.ndarray, n: int) -> _Connectivity:
    a = F.ravel()
    b = F[:, [1, 2, 0]].ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keys, inv, counts = np.unique(lo * n + hi, return_inverse=True, return_counts=True)
    half = np.full((len(keys), 2), -1, dtype=np.int64)
    h = np.arange(len(a))
    fwd = a < b
    half[inv[fwd], 0] = h[fwd]
    half[inv[~fwd], 1] = h[~fwd]
    filled0 = np.bincount(inv[fwd], minlength=len(keys))
    manifold = bool(np.all(counts == 2) and np.all(filled0 == 1))
    edges = np.stack([keys // n, keys % n], axis=1)
    return _Connectivity(edges, keys, inv.reshape(-1, 3), half, manifold, n)


def _face_normals(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals and twice the face areas."""
    t = V[F]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    a2 = np.linalg.norm(n, axis=1)
    return n / np.maximum(a2, 1e-300)[:, None], a2


def radius_ratio(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Triangle quality ``2 r_in / R_circ`` in [0, 1] (1 for an equilateral triangle)."""
    t = V[F]
    la = np.linalg.norm(t[:, 1] - t[:, 2], axis=-1)
    lb = np.linalg.norm(t[:, 2] - t[:, 0], axis=-1)
    lc = np.linalg.norm(t[:, 0] - t[:, 1], axis=-1)
    s = 0.5 * (la + lb + lc)
    # 2 r / R = 8 (s-a)(s-b)(s-c) / (abc), from r = A/s and R = abc / 4A
    num = 8.0 * np.maximum(s - la, 0) * np.maximum(s - lb, 0) * np.maximum(s - lc, 0)
    return num / np.maximum(la * lb * lc, 1e-300)


# ---------------------------------------------------------------------- mesh operations
def _opposite_angles(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(F, 3) angle opposite half-edge k of every face (at vertex k + 2), rad."""
    return np.stack([_angle_at(V, F[:, (k + 2) % 3], F[:, k], F[:, (k + 1) % 3])
                     for k in range(3)], axis=1)


def _nominate(con: _Connectivity, bad: np.ndarray, length: np.ndarray, V: np.ndarray,
              F: np.ndarray, min_angle: float = _SPLIT_MIN_ANGLE) -> np.ndarray:
    """Edges to split in one pass, at most one per face.

    Every face with an unacceptable edge asks for its worst edge, unless the angle opposite
    that edge is below ``min_angle`` (bisecting it would cut a thin triangle into needles):
    then it asks for its longest edge, whose opposite angle is its largest.  An edge is split
    when both faces ask for it, or when one asks and the other asks for nothing; that other
    face grants its most urgent request if the edge is its longest or its opposite angle
    there is at least ``min_angle``, and otherwise asks for its own longest edge instead
    (Rivara's longest-edge propagation, which ends because every step moves to a longer edge).
    """
    nf = len(F)
    rows = np.arange(nf)
    tie = 1e-9 * np.arange(len(bad)) / max(len(bad), 1)
    key = np.where(bad > 1.0, bad, 0.0) + tie
    fe = con.face_edge
    k_worst = np.argmax(key[fe], axis=1)
    k_long = np.argmax(length[fe] + tie[fe], axis=1)
    worst, longest = fe[rows, k_worst], fe[rows, k_long]
    opp = _opposite_angles(V, F)
    wants = bad[worst] > 1.0
    ask = np.where(opp[rows, k_worst] >= min_angle, worst, longest)
    ask = np.where(wants, ask, -1)
    need = np.where(wants, bad[worst], 0.0)
    h = con.half
    f0, f1 = h[:, 0] // 3, h[:, 1] // 3
    opp_flat = opp.ravel()
    edges = np.arange(len(bad))
    def one_sided():
        req0 = (ask[f0] == edges) & (ask[f1] == -1)
        req1 = (ask[f1] == edges) & (ask[f0] == -1)
        passive = np.where(req0, f1, f0)
        angle_there = np.where(req0, opp_flat[h[:, 1]], opp_flat[h[:, 0]])
        refuse = (req0 | req1) & (angle_there < min_angle) & (longest[passive] != edges)
        return req0, (req0 | req1) & ~refuse, refuse, passive

    for _ in range(64):
        req0, requests, refuse, passive = one_sided()
        if not refuse.any():
            break
        p = passive[refuse]
        ask[p] = longest[p]
        np.maximum.at(need, p, np.where(req0, need[f0], need[f1])[refuse])
    req0, requests, _, passive = one_sided()
    both = (ask[f0] == edges) & (ask[f1] == edges)
    urgency = np.where(req0, need[f0], need[f1]) + tie
    best = np.full(nf, -np.inf)
    np.maximum.at(best, passive[requests], urgency[requests])
    granted = requests & (best[passive] == urgency)
    return np.nonzero(both | granted)[0]


def _split_pass(run: _Run, level: float, crit: Criteria, tol: float) -> int:
    """Split an independent set of edges so that unacceptable ones go; returns how many."""
    V, F = run.V, run.F
    con = _connectivity(F, len(V))
    if not con.manifold:
        run.flag(f"the mesh stopped being a closed 2-manifold at V={level:.6g}")
        return 0
    bad = run.badness(con.edges, crit)
    if bad.max(initial=0.0) <= 1.0:
        return 0
    length = np.linalg.norm(V[con.edges[:, 1]] - V[con.edges[:, 0]], axis=1)
    tiny = (bad > 1.0) & (length < _MIN_EDGE * crit.lmax)
    if tiny.any():
        # on a smooth surface the normal turns little along a short edge; one that is still
        # unacceptable sits on a pinch or crease the level set is developing
        run.flag(f"an unacceptable edge of {length[tiny].min():.2g} mm at V={level:.6g}: "
                 "the surface pinches")
        return 0
    turned = _angle(run.N[con.edges[:, 0]], run.N[con.edges[:, 1]]).max()
    if run.watch_folds and turned > max(0.5 * math.pi, 1.5 * crit.alpha):
        # neighbours were at most alpha apart one level ago: normals this far apart mean two
        # sheets of the surface have met (a pinch, or a tunnel about to open)
        run.flag(f"the normals across an edge differ by {math.degrees(turned):.0f} deg at "
                 f"V={level:.6g}: the surface folds")
        return 0
    sel = _nominate(con, bad, length, V, F)
    if len(sel) == 0:
        # the worst edge is the worst of both its faces: asking for worst edges only always
        # splits at least that one
        sel = _nominate(con, bad, length, V, F, 0.0)
    e = con.edges[sel]
    x, nrm, ok = run.project(0.5 * (V[e[:, 0]] + V[e[:, 1]]), level, tol, 0.5 * length[sel])
    if not ok.all():
        run.flag(f"Newton projection of {int((~ok).sum())} new vertices failed at V={level:.6g}")
    _bisect(run, con, sel, x, nrm)
    return len(sel)


def _bisect(run: _Run, con: _Connectivity, sel: np.ndarray, x: np.ndarray,
            nrm: np.ndarray) -> None:
    """Insert the surface points ``x`` on edges ``sel`` and bisect both faces of each edge."""
    F = run.F
    new_index = np.full(len(con.edges), -1, dtype=np.int64)
    new_index[sel] = len(run.V) + np.arange(len(sel))
    # joining the new vertex to the opposite vertex keeps every edge shared by two faces
    h = con.half[sel].ravel()
    faces, kk = h // 3, h % 3
    a = F[faces, kk]
    b = F[faces, (kk + 1) % 3]
    c = F[faces, (kk + 2) % 3]
    m = np.repeat(new_index[sel], 2)
    F = F.copy()
    F[faces] = np.stack([a, m, c], axis=1)
    run.F = np.concatenate([F, np.stack([m, b, c], axis=1)])
    run.V = np.concatenate([run.V, x])
    run.N = np.concatenate([run.N, nrm])
    run.splits += len(sel)


def _enforce_tolerance(run: _Run, level: float, crit: Criteria, tolerance: float, tol: float,
                       max_rounds: int = 30) -> float:
    """Split until every edge midpoint is within ``0.75 * tolerance`` of the surface and
    seven interior points of every face (centroid, order-5 grid) within ``0.95 * tolerance``
    (mm); returns the largest measured distance divided by its share.

    The distances are measured, not estimated: the points are projected onto the surface
    along the gradient.  A quadric patch deviates from a triangle by at most 4/3 of its
    edges' sagittae, hence the 3/4; the face probes catch patches that are not quadric.  The
    projected midpoints of the edges split are the new vertices.
    """
    worst = math.inf
    for _ in range(max_rounds):
        V, F = run.V, run.F
        con = _connectivity(F, len(V))
        if not con.manifold:
            run.flag("the mesh stopped being a closed 2-manifold")
            return worst
        e = con.edges
        ne = len(e)
        length = np.linalg.norm(V[e[:, 1]] - V[e[:, 0]], axis=1)
        # edge midpoints and interior points of the faces in one projection
        inner = np.einsum("sk,fkd->sfd", _FACE_PROBES, V[F]).reshape(-1, 3)
        pts = np.concatenate([0.5 * (V[e[:, 0]] + V[e[:, 1]]), inner])
        face_size = length[con.face_edge].max(axis=1)
        cap = np.concatenate([0.5 * length, np.tile(face_size, len(_FACE_PROBES))])
        x, nrm, ok = run.project(pts, level, tol, cap)
        if not ok.all():
            run.flag(f"Newton projection of {int((~ok).sum())} edge midpoints failed")
            return worst
        dist = np.linalg.norm(x - pts, axis=1)
        face_dist = dist[ne:].reshape(len(_FACE_PROBES), -1).max(axis=0)
        ratio = np.concatenate([dist[:ne] / (_EDGE_SHARE * tolerance),
                                face_dist / (_FACE_SHARE * tolerance)])
        worst = float(max(dist[:ne].max() / _EDGE_SHARE, face_dist.max() / _FACE_SHARE))
        if ratio.max() <= 1.0:
            return worst
        # a face with an interior point too far asks for its longest edge
        bad = np.maximum(run.badness(e, crit), np.sqrt(ratio[:ne]))
        rows = np.arange(len(F))
        longest = con.face_edge[rows, np.argmax(length[con.face_edge], axis=1)]
        np.maximum.at(bad, longest, np.sqrt(ratio[ne:]))
        sel = _nominate(con, bad, length, V, F)
        if len(sel) == 0:
            sel = _nominate(con, bad, length, V, F, 0.0)
        _bisect(run, con, sel, x[sel], nrm[sel])
        if run.remesh:
            _flip_pass(run, crit)
    run.flag(f"the tolerance was not met in {max_rounds} rounds of splitting")
    return worst


def _refine(run: _Run, level: float, crit: Criteria, tol: float, max_passes: int = 60) -> None:
    """Split until every edge is acceptable (or the vertex budget runs out).

    With ``run.remesh`` a flip pass follows every split pass: bisection leaves long diagonals
    that Delaunay flips remove, and a well-shaped mesh keeps the next splits well shaped.
    """
    for _ in range(max_passes):
        if _split_pass(run, level, crit, tol) == 0:
            return
        if run.remesh:
            _flip_pass(run, crit)
        if len(run.V) > run.max_vertices:
            run.flag(f"runaway splitting: more than {run.max_vertices} vertices at V={level:.6g}")
            return
    run.flag(f"edge splitting did not finish in {max_passes} passes at V={level:.6g}")


def _flip_pass(run: _Run, crit: Criteria) -> int:
    """Delaunay flips of an independent set of edges, towards better faces and never towards an
    unacceptable edge (unless the edge it replaces was worse)."""
    V, N, F = run.V, run.N, run.F
    con = _connectivity(F, len(V))
    if not con.manifold:  # reported by the next split pass
        return 0
    a, b = con.edges[:, 0], con.edges[:, 1]
    opp = con.opposite(F)
    c, d = opp[:, 0], opp[:, 1]
    gain = _angle_at(V, c, a, b) + _angle_at(V, d, a, b) - math.pi
    val = con.valence()
    # cheap tests first, the face tests only on the edges that pass them
    idx = np.nonzero((gain > 1e-6) & (val[a] > 3) & (val[b] > 3) & (c != d))[0]
    idx = idx[~con.has_edge(c[idx], d[idx])]
    old_bad = run.badness(con.edges[idx], crit)
    idx = idx[run.badness(np.stack([c[idx], d[idx]], axis=1), crit) <= np.maximum(old_bad, 1.0)]
    # the two new faces (a, d, c) and (d, b, c) must face outwards and be better shaped
    new1 = np.stack([a[idx], d[idx], c[idx]], axis=1)
    new2 = np.stack([d[idx], b[idx], c[idx]], axis=1)
    old1 = F[con.half[idx, 0] // 3]
    old2 = F[con.half[idx, 1] // 3]
    ok = _faces_agree_with_normals(V, N, new1) & _faces_agree_with_normals(V, N, new2)
    q_new = np.minimum(radius_ratio(V, new1), radius_ratio(V, new2))
    q_old = np.minimum(radius_ratio(V, old1), radius_ratio(V, old2))
    ok &= q_new > q_old
    idx = idx[ok]
    if len(idx) == 0:
        return 0
    key = np.full(len(gain), -np.inf)
    key[idx] = gain[idx]
    key += 1e-9 * np.arange(len(gain)) / len(gain)
    nominated = con.face_edge[np.arange(len(F)), np.argmax(key[con.face_edge], axis=1)]
    cand = np.isfinite(key)
    votes = np.bincount(nominated[cand[nominated]], minlength=len(gain))
    sel = np.nonzero(votes == 2)[0]
    # two flips in one pass could create the same new edge; keep the first of each
    new_keys = np.minimum(c[sel], d[sel]) * len(V) + np.maximum(c[sel], d[sel])
    _, first = np.unique(new_keys, return_index=True)
    sel = sel[np.sort(first)]
    F = F.copy()
    F[con.half[sel, 0] // 3] = np.stack([a[sel], d[sel], c[sel]], axis=1)
    F[con.half[sel, 1] // 3] = np.stack([d[sel], b[sel], c[sel]], axis=1)
    run.F = F
    run.flips += len(sel)
    return len(sel)


def _angle_at(V: np.ndarray, apex: np.ndarray, u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Interior angle at ``apex`` of the triangles (apex, u, w), rad."""
    p = V[u] - V[apex]
    q = V[w] - V[apex]
    return np.arctan2(np.linalg.norm(np.cross(p, q), axis=1), np.sum(p * q, axis=1))


def _faces_agree_with_normals(V: np.ndarray, N: np.ndarray, F: np.ndarray,
                              min_cos: float = 0.5) -> np.ndarray:
    """Face normal within 60 deg of the mean surface normal at its corners (no fold)."""
    fn, a2 = _face_normals(V, F)
    sn = N[F].sum(axis=1)
    sn /= np.maximum(np.linalg.norm(sn, axis=1), 1e-300)[:, None]
    return (np.sum(fn * sn, axis=1) >= min_cos) & (a2 > 0)


def _collapse_pass(run: _Run, crit: Criteria) -> int:
    """Half-edge collapses ``b -> a`` of short, over-refined edges (independent set).

    A collapse is allowed when the link condition holds (``a`` and ``b`` share exactly the two
    opposite vertices), every new edge ``(a, w)`` stays acceptable with margin, the surviving
    faces do not fold and keep a radius ratio of at least ``_MIN_QUALITY``, and the opposite
    vertices keep valence >= 4.  ``a`` is a surface vertex already, so nothing moves.
    """
    V, N, F = run.V, run.N, run.F
    n = len(V)
    con = _connectivity(F, n)
    if not con.manifold:  # reported by the next split pass
        return 0
    bad = run.badness(con.edges, crit)
    val = con.valence()
    opp = con.opposite(F)
    short = np.nonzero((bad < _COLLAPSE_BELOW) & (val[opp[:, 0]] > 4) & (val[opp[:, 1]] > 4))[0]
    if len(short) == 0:
        return 0
    # candidates: both directions of each short edge (remove ``rem``, keep ``keep``)
    rem = np.concatenate([con.edges[short, 1], con.edges[short, 0]])
    keep = np.concatenate([con.edges[short, 0], con.edges[short, 1]])
    edge_of = np.concatenate([short, short])
    ptr, nbr = _vertex_neighbours(con.edges, n)
    owner, w = _expand(ptr, nbr, rem)
    a_pair = keep[owner]
    adjacent = con.has_edge(a_pair, w) & (w != a_pair)
    shared = np.bincount(owner, weights=adjacent, minlength=len(rem))
    new = (~adjacent) & (w != a_pair)
    new_bad = np.zeros(len(w))
    new_bad[new] = run.badness(np.stack([a_pair[new], w[new]], axis=1), crit)
    worst = np.zeros(len(rem))
    np.maximum.at(worst, owner, new_bad)
    idx = np.nonzero((shared == 2) & (worst <= _COLLAPSE_TARGET))[0]
    if len(idx) == 0:
        return 0
    # faces around the removed vertex, with b replaced by a, for the survivors only
    fptr, fidx = _vertex_faces(F, n)
    owner_f, face = _expand(fptr, fidx, rem[idx])
    tri = F[face]
    kp, rm = keep[idx][owner_f][:, None], rem[idx][owner_f][:, None]
    moved = np.where(tri == rm, kp, tri)
    good = _faces_agree_with_normals(V, N, moved) & (radius_ratio(V, moved) >= _MIN_QUALITY)
    good |= np.any(tri == kp, axis=1)  # the two faces on the edge disappear
    face_ok = np.ones(len(idx), dtype=bool)
    np.logical_and.at(face_ok, owner_f, good)
    idx = idx[face_ok]
    if len(idx) == 0:
        return 0
    # one direction per edge: the one whose new edges are least bad
    idx = idx[np.lexsort((worst[idx], edge_of[idx]))]
    _, first = np.unique(edge_of[idx], return_index=True)
    idx = idx[first]
    # independent set: closed 1-rings of removed vertices pairwise disjoint; shortest first
    prio = np.empty(len(idx), dtype=np.int64)
    prio[np.argsort(bad[edge_of[idx]], kind="stable")] = np.arange(len(idx))
    cand_ring, ring = _expand(ptr, nbr, rem[idx])
    members = np.concatenate([ring, rem[idx]])
    owner = np.concatenate([cand_ring, np.arange(len(idx))])
    claim = np.full(n, np.iinfo(np.int64).max)
    np.minimum.at(claim, members, prio[owner])
    won = np.ones(len(idx), dtype=bool)
    np.logical_and.at(won, owner, claim[members] == prio[owner])
    idx = idx[won]
    target = np.arange(n)
    target[rem[idx]] = keep[idx]
    F = target[F]
    degenerate = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    run.F = F[~degenerate]
    run.collapses += len(idx)
    _compact(run)
    return len(idx)


def _vertex_neighbours(edges: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR of the neighbours of every vertex."""
    src = np.concatenate([edges[:, 0], edges[:, 1]])
    dst = np.concatenate([edges[:, 1], edges[:, 0]])
    order = np.argsort(src, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n))])
    return ptr, dst[order]


def _expand(ptr: np.ndarray, items: np.ndarray, rows: np.ndarray):
    """Concatenate the CSR rows ``rows``: returns (position in ``rows``, item)."""
    counts = ptr[rows + 1] - ptr[rows]
    owner = np.repeat(np.arange(len(rows)), counts)
    start = np.repeat(ptr[rows] - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    return owner, items[start + np.arange(counts.sum())]


def _vertex_faces(F: np.ndarray, n: int):
    """CSR of the faces around every vertex."""
    v = F.ravel()
    order = np.argsort(v, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(v, minlength=n))])
    return ptr, order // 3


def _compact(run: _Run) -> None:
    """Drop vertices no face uses and renumber."""
    used = np.zeros(len(run.V), dtype=bool)
    used[run.F.ravel()] = True
    if used.all():
        return
    new = np.cumsum(used) - 1
    run.F = new[run.F]
    run.V = run.V[used]
    run.N = run.N[used]


def _tangential_laplacian(V: np.ndarray, N: np.ndarray, con: _Connectivity) -> np.ndarray:
    """Offset from every vertex to the centroid of its neighbours, in the tangent plane, mm."""
    e = con.edges
    acc = np.zeros_like(V)
    np.add.at(acc, e[:, 0], V[e[:, 1]])
    np.add.at(acc, e[:, 1], V[e[:, 0]])
    d = acc / np.maximum(con.valence(), 1)[:, None] - V
    return d - np.sum(d * N, axis=1)[:, None] * N


def _relax_pass(run: _Run, level: float, crit: Criteria, tol: float) -> int:
    """Tangential smoothing: move vertices half-way to their neighbours' centroid in the
    tangent plane, project them back onto the surface, and undo every move that would make an
    edge unacceptable, fold a face or create a face worse than ``_MIN_QUALITY``.
    Returns how many vertices moved."""
    V, N, F = run.V, run.N, run.F
    con = _connectivity(F, len(V))
    e = con.edges
    step = 0.5 * _tangential_laplacian(V, N, con)
    x, nrm, ok = run.project(V + step, level, tol, np.linalg.norm(step, axis=1) + 1e-9)
    moved = ok & (np.linalg.norm(step, axis=1) > 1e-9)
    newV = np.where(moved[:, None], x, V)
    newN = np.where(moved[:, None], nrm, N)
    q_old = radius_ratio(V, F)
    for _ in range(20):
        bad_e = crit.badness(newV, newN, e) > 1.0
        bad_f = ~_faces_agree_with_normals(newV, newN, F)
        bad_f |= radius_ratio(newV, F) < np.minimum(q_old, _MIN_QUALITY)
        undo = np.zeros(len(V), dtype=bool)
        undo[e[bad_e].ravel()] = True
        undo[F[bad_f].ravel()] = True
        undo &= moved
        if not undo.any():
            break
        newV[undo], newN[undo] = V[undo], N[undo]
        moved &= ~undo
    else:
        newV, newN, moved = V, N, np.zeros(len(V), dtype=bool)
    run.V, run.N = newV, newN
    return int(moved.sum())


def _tidy(run: _Run, level: float, crit: Criteria, tol: float, *, final: bool = True) -> None:
    """Collapse, flip and relax towards a lean, well-shaped mesh; every edge stays acceptable.

    On an intermediate level one light round is enough (the surface moves on); on the final
    surface the rounds repeat, with tangential relaxation, until nothing changes.
    """
    rounds, passes = (_TIDY_ROUNDS, 10) if final else (1, 4)
    if run.remesh:
        for _ in range(rounds):
            changed = 0
            for _ in range(passes):
                k = _collapse_pass(run, crit)
                changed += k
                if k == 0:
                    break
            for _ in range(passes):
                k = _flip_pass(run, crit)
                changed += k
                if k == 0:
                    break
            if final:
                changed += _relax_pass(run, level, crit, tol) > 0
            if changed == 0:
                break
    _refine(run, level, crit, tol)


def _folded_faces(run: _Run) -> int:
    """Faces whose normal points against the surface normal at their corners."""
    fn, _ = _face_normals(run.V, run.F)
    return int(np.sum(np.sum(fn * run.N[run.F].sum(axis=1), axis=1) <= 0.0))


# ---------------------------------------------------------------------- starting surfaces
def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    t = (1.0 + math.sqrt(5.0)) / 2.0
    v = np.array([
        (-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0),
        (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
        (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1),
    ], dtype=np.float64)  # fmt: skip
    f = np.array([
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
        (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
        (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
        (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ], dtype=np.int64)  # fmt: skip
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def charge_centre(P: np.ndarray) -> np.ndarray:
    """Charge-weighted centre of the skeleton's primitives, mm.

    Triangles sit at their centroids, shared edges at their midpoints and vertices at
    themselves, each with its weight from :data:`~jtongue.model.DEFAULT_TOPOLOGY`.  When the
    weights nearly cancel (total weight ~ 0) the plain mean of the points is returned.
    """
    topo = DEFAULT_TOPOLOGY
    tri = P[topo.triangles].mean(axis=1)
    mids = P[topo.edges].mean(axis=1)
    w = np.concatenate([np.ones(len(tri)), topo.edge_weights, topo.vertex_weights])
    pos = np.concatenate([tri, mids, P])
    total = w.sum()
    if abs(total) < 1e-9:
        return P.mean(axis=0)
    return (w[:, None] * pos).sum(axis=0) / total


def safe_lmax(alpha: float, beta: float) -> float:
    """Longest edge (mm) for which the angle test cannot be fooled on an acceptable surface.

    On a surface whose normal turns at most ``beta`` rad per mm (paper §3.3), the normals at
    any two points of an edge of length ``L`` differ by at most ``beta * L``; with
    ``L <= alpha / beta`` no sub-chord of an accepted edge can turn by more than ``alpha``, so an
    S-shaped wiggle cannot hide between two end points whose normals agree.
    """
    if not (alpha > 0 and beta > 0):
        raise InputError(f"alpha and beta must be positive, got alpha={alpha}, beta={beta}")
    return float(alpha / beta)


def deviation_bound(lmax: float, alpha: float) -> float:
    """Largest surface-to-triangle distance (mm) the acceptability thresholds allow.

    The sagitta of an arc with chord ``L`` and turning angle ``theta`` is
    ``(L / 2) tan(theta / 4)``; for a triangle the deviation at the circumcentre is at most
    4/3 of the edge value (equilateral triangle on a sphere).
    """
    return float(4.0 / 3.0 * 0.5 * lmax * math.tan(alpha / 4.0))


# ---------------------------------------------------------------------- driver
def _check_options(alpha: float, lmax: float, tolerance_mm: float | None, growth: float,
                   seed: str, reference_spacing_mm: float | None, max_vertices: int) -> None:
    if not (np.isfinite(alpha) and 0 < alpha < math.pi / 2):
        raise InputError(f"alpha must be an angle in (0, pi/2) rad, got {alpha}")
    if not (np.isfinite(lmax) and lmax > 0):
        raise InputError(f"lmax must be a positive length in mm, got {lmax}")
    if tolerance_mm is not None and not (np.isfinite(tolerance_mm) and tolerance_mm > 0):
        raise InputError(
            f"tolerance_mm must be a positive length in mm or None, got {tolerance_mm}"
        )
    if not (np.isfinite(growth) and 0 < growth <= 1):
        raise InputError(f"growth must be in (0, 1], got {growth}")
    if seed not in ("auto", "sphere", "marching_cubes"):
        raise InputError(f"seed must be 'auto', 'sphere' or 'marching_cubes', got {seed!r}")
    if reference_spacing_mm is not None and not (
        np.isfinite(reference_spacing_mm) and reference_spacing_mm > 0
    ):
        raise InputError(
            f"reference_spacing_mm must be a positive length in mm, got {reference_spacing_mm}"
        )
    if max_vertices < 12:
        raise InputError(f"max_vertices must be at least 12, got {max_vertices}")


def _shrink_from_sphere(run: _Run, P: np.ndarray, rho: float, V0: float, crit: Criteria,
                        growth: float) -> dict[str, Any]:
    """The paper's procedure: sphere at a small level, raise the level, split, repeat.

    A level whose step shows a topology symptom is taken again from the previous mesh with
    half the step (down to ``growth / 16``): a real pinch or tunnel shows at any step, a
    fold from too big a step does not.
    """
    centre = charge_centre(P)
    r_skel = float(np.linalg.norm(P - centre, axis=1).max())
    Q = rho * DEFAULT_TOPOLOGY.total_weight
    radius = max(_START_RADIUS * r_skel, 1.2 * (r_skel + rho / V0))
    v_start = min(Q / radius, V0)
    out = {"V_start": v_start, "start_radius_mm": radius, "step_halvings": 0}
    size_final = r_skel + rho / V0
    v, f = _icosahedron()
    run.V, run.F = centre + radius * v, f
    run.V, run.N, ok = run.project(run.V, v_start, 1e-3, 0.25 * radius)
    if not ok.all():
        run.flag("the starting sphere could not be projected onto the far-field surface")
        return out
    previous, level, step = None, v_start, growth
    while True:
        saved = (run.V, run.N, run.F, run.watch_folds, run.splits, run.flips, run.collapses)
        _advance(run, level, V0, centre, crit.scaled(
            max((r_skel + Q / level) / size_final, 1.0), _SHRINK_ALPHA_CAP
        ) if level < V0 else crit)
        if run.problem is not None and previous is not None and step > growth / 16:
            # take the level again, from the previous mesh, with half the step
            run.V, run.N, run.F, run.watch_folds, run.splits, run.flips, run.collapses = saved
            run.problem = None
            step *= 0.5
            out["step_halvings"] += 1
            level = min(previous * (1.0 + step), V0)
            continue
        if run.problem is not None or level >= V0:
            return out
        run.watch_folds = True
        previous, step = level, min(growth, 2.0 * step)
        level = min(level * (1.0 + step), V0)


def _advance(run: _Run, level: float, V0: float, centre: np.ndarray, crit: Criteria) -> None:
    """Move the mesh onto the level ``level``, then split (and tidy) to acceptability.

    The criteria of an intermediate level are scaled with that surface's size (its edges
    shrink with it) and their angle capped, so that the mesh follows the changing shape.
    """
    final = level >= V0
    # a vertex may move at most half its distance to the skeleton centre in one step
    cap = 0.5 * np.linalg.norm(run.V - centre, axis=1)
    # intermediate surfaces are left again at the next level: a loose fit is enough
    tol = _TOL_FINAL if final else _TOL_SHRINK * crit.lmax
    start = run.V
    if run.remesh:
        # A shrinking surface compresses its convex parts; half a tangential smoothing step,
        # taken with the move to the next level, keeps the triangles open.
        start = start + 0.5 * _tangential_laplacian(run.V, run.N,
                                                    _connectivity(run.F, len(run.V)))
    run.V, run.N, ok = run.project(start, level, tol, cap)
    run.steps += 1
    if not ok.all():
        run.flag(f"Newton projection of {int((~ok).sum())} vertices failed at V={level:.6g}")
    folded = _folded_faces(run)
    if folded:
        run.flag(f"{folded} triangles folded over at V={level:.6g}")
    if run.problem:
        return
    _refine(run, level, crit, tol)
    _tidy(run, level, crit, tol, final=final)


def _refine_seed(run: _Run, seed: Mesh, V0: float, crit: Criteria) -> None:
    """Adaptive refinement of a marching-cubes mesh on the final surface."""
    run.F = np.asarray(seed.faces, dtype=np.int64)
    run.V = np.asarray(seed.vertices, dtype=np.float64)
    _compact(run)
    run.V, run.N, ok = run.project(run.V, V0, _TOL_FINAL, 1.0)
    if not ok.all():
        run.flag(f"Newton projection of {int((~ok).sum())} seed vertices failed")
    _refine(run, V0, crit, _TOL_FINAL)
    _tidy(run, V0, crit, _TOL_FINAL)
    run.steps += 1


def _reference(params: ShapeParams, spacing: float) -> tuple[Mesh, dict[str, int]]:
    ref = marching_cubes(params, spacing_mm=spacing)
    return ref, {"euler_number": ref.euler_number, "n_components": ref.n_components,
                 "spacing_mm": spacing}


def shrinkwrap(params: ShapeParams, *, alpha: float = DEFAULT_ALPHA, lmax: float = DEFAULT_LMAX,
               tolerance_mm: float | None = None, growth: float = DEFAULT_GROWTH,
               seed: str = "auto", check_topology: bool = True,
               reference_spacing_mm: float | None = None, remesh: bool = True,
               max_vertices: int = 400_000) -> Mesh:
    """Adaptive triangle mesh of the tongue surface ``f = V0`` (paper §3.3, "shrink-wrap").

    Parameters
    ----------
    params : ShapeParams
        Shape parameters (scalar fields).
    alpha : float
        Largest angle between the surface normals at the two ends of an edge, rad.
    lmax : float
        Longest edge, mm.
    tolerance_mm : float, optional
        Also bound the deviation of the mesh from the surface, mm: an edge is split until its
        estimated sagitta ``(L / 2) tan(angle / 4)`` is at most 3/4 of this (a triangle
        deviates by at most 4/3 of its edges).  Not in the paper; it spends triangles where the
        error is, which ``alpha`` and ``lmax`` alone do not.
    growth : float
        Level schedule ``V_{k+1} = V_k (1 + growth)`` from the starting sphere to ``V0``.
    seed : {"auto", "sphere", "marching_cubes"}
        ``"sphere"`` runs the paper's procedure from a sphere in the far field and raises
        ``ValueError`` if it detects a topology change; ``"auto"`` then starts again from a
        marching-cubes mesh of spacing ``reference_spacing_mm``, refined adaptively at ``V0``;
        ``"marching_cubes"`` seeds from that mesh directly.
    check_topology : bool
        Compare the Euler characteristic and component count with a marching-cubes mesh of
        spacing ``reference_spacing_mm`` (the only way to see a tunnel the sphere cannot open).
    reference_spacing_mm : float, optional
        Grid spacing of the marching-cubes reference / seed, mm; default a third of the
        surface offset ``rho / V0``, at most 2 mm (fine enough for a thin tongue's topology).
    remesh : bool
        Collapse over-refined edges, flip edges and relax vertices tangentially (every edge
        stays acceptable).  ``False`` gives the paper's split-only mesh.
    max_vertices : int
        Budget; more vertices count as runaway splitting (a topology symptom).

    Returns
    -------
    Mesh
        Closed, outward-facing mesh whose vertices lie on ``f = V0`` (first-order distance
        ``|f - V0| / |grad f| <= 1e-7`` mm) and whose edges are all acceptable.  ``mesh.info``
        holds ``method``, ``alpha``, ``lmax``, ``tolerance_mm``, ``steps`` (levels visited),
        ``splits``, ``flips``, ``collapses``, ``topology_change_detected``,
        ``topology_problem`` (the symptom, or None), ``seeded_from_marching_cubes``,
        ``reference`` (Euler number and components of the marching-cubes mesh, or None),
        ``max_vertex_error_mm``, ``max_edge_badness`` (<= 1), ``deviation_bound_mm``,
        ``field_evaluations`` and ``seconds``.

    Notes
    -----
    The error of an acceptable edge is at most ``(lmax / 2) tan(alpha / 4)`` where the surface
    between its ends has bounded curvature (:func:`deviation_bound`); features narrower than
    about ``lmax`` can be stepped over, as with any sampling criterion.

    Examples
    --------
    >>> import math, jtongue
    >>> mesh = jtongue.tessellate(jtongue.ShapeParams.default(), method="shrinkwrap",
    ...                           alpha=math.radians(20), lmax=6.0)
    >>> mesh.is_watertight, mesh.euler_number, mesh.info["topology_change_detected"]
    (True, 2, False)
    """
    _check_options(alpha, lmax, tolerance_mm, growth, seed, reference_spacing_mm, max_vertices)
    params.validate()
    if reference_spacing_mm is None:
        reference_spacing_mm = min(2.0, float(params.rho) / float(params.V0) / 3.0)
    t0 = time.perf_counter()
    P = np.asarray(skeleton(params), dtype=np.float64)
    rho, V0 = float(params.rho), float(params.V0)
    field = _Field(P, rho)
    crit = Criteria(float(lmax), float(alpha),
                    None if tolerance_mm is None else _EDGE_SHARE * float(tolerance_mm))
    Q = rho * DEFAULT_TOPOLOGY.total_weight

    info: dict[str, Any] = {"V_start": None, "start_radius_mm": None}
    ref_mesh = ref_topo = None
    run = _Run(field, max_vertices, remesh)
    if seed != "marching_cubes" and Q > 0:
        info.update(_shrink_from_sphere(run, P, rho, V0, crit, growth))
        if run.problem is None and not _connectivity(run.F, len(run.V)).manifold:
            run.flag("the mesh is no longer a closed 2-manifold")
        if run.problem is None and check_topology:
            ref_mesh, ref_topo = _reference(params, reference_spacing_mm)
            mesh = Mesh(run.V, run.F)
            got = (mesh.euler_number, mesh.n_components)
            want = (ref_topo["euler_number"], ref_topo["n_components"])
            if got != want:
                run.flag(
                    f"Euler number {got[0]} and {got[1]} component(s), but marching cubes "
                    f"gives {want[0]} and {want[1]}: the surface changed topology on the way"
                )
    elif seed != "marching_cubes":
        run.flag(f"total charge {Q:g} <= 0: the far field is not a sphere")
    problem = run.problem
    if problem is not None and seed == "sphere":
        raise InputError(
            f"shrink-wrap from a sphere failed ({problem}); use seed='auto' or "
            "seed='marching_cubes'"
        )
    seeded = problem is not None or seed == "marching_cubes"
    if seeded:
        if ref_mesh is None:
            ref_mesh, ref_topo = _reference(params, reference_spacing_mm)
        first = run
        run = _Run(field, max_vertices, remesh)
        run.evaluations, run.steps = first.evaluations, first.steps
        _refine_seed(run, ref_mesh, V0, crit)
        if run.problem is not None:
            problem = run.problem if problem is None else f"{problem}; then {run.problem}"
    if tolerance_mm is not None and run.problem is None:
        _enforce_tolerance(run, V0, crit, float(tolerance_mm), _TOL_FINAL)
        if run.problem is not None:
            problem = run.problem if problem is None else f"{problem}; then {run.problem}"
    mesh = Mesh(run.V, run.F)
    f, g = field.eval(mesh.vertices)
    err = np.abs(f - V0) / np.linalg.norm(g, axis=1)
    con = _connectivity(mesh.faces, len(mesh.vertices))
    bound = deviation_bound(lmax, alpha)
    if tolerance_mm is not None:
        bound = min(bound, float(tolerance_mm))
    mesh.info.update(
        method="shrinkwrap",
        alpha=float(alpha),
        lmax=float(lmax),
        tolerance_mm=None if tolerance_mm is None else float(tolerance_mm),
        growth=float(growth),
        steps=int(run.steps),
        splits=int(run.splits),
        flips=int(run.flips),
        collapses=int(run.collapses),
        topology_change_detected=problem is not None,
        topology_problem=problem,
        seeded_from_marching_cubes=seeded,
        reference=ref_topo,
        max_vertex_error_mm=float(err.max()),
        max_edge_badness=float(run.badness(con.edges, crit).max()),
        deviation_bound_mm=bound,
        field_evaluations=int(run.evaluations),
        seconds=time.perf_counter() - t0,
        **info,
    )
    return mesh
