"""Skeleton topology and the charge weights derived from it (paper §3.3; docs/model.md,
"Topology and charges").

The paper's figure with its "9 triangles" is lost.  Ten points (tip plus three rows of
right/median/left) admit exactly 10 triangles in a mirror-symmetric conforming triangulation
(a disc with V vertices and B boundary vertices has 2V - B - 2 triangles, and B = 8 here).
The table below is that triangulation; any other table can be swapped in and the edge and
vertex weights follow from it.

Weights: every triangle ``+1``; every edge shared by two triangles ``-1`` (removes the double
charge that makes a bulge along the edge); every vertex ``1 - k + e`` where ``k`` triangles and
``e`` shared edges meet, so that close to any point of the skeleton the charges add up to one.
The total charge is ``rho * (T - E_shared + sum w_v)``, the Euler characteristic of the disc
times ``rho``, i.e. ``rho``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .._errors import InputError

#: The default topology: tip fan and two quad strips, mirror-symmetric about z = 0.
#: Rows are (right, median, left) = (4, 1, 5), (6, 2, 7), (8, 3, 9).  Triangles wind so that
#: their normals point to the dorsal side.
TRIANGLES = np.array(
    [
        (0, 4, 1), (0, 1, 5),            # tip fan: anterior segment
        (4, 6, 1), (1, 6, 2),            # middle segment strip, right
        (1, 7, 5), (1, 2, 7),            # middle segment strip, left
        (6, 8, 2), (2, 8, 3),            # dorsal segment strip, right
        (2, 9, 7), (2, 3, 9),            # dorsal segment strip, left
    ],
    dtype=np.int32,
)  # fmt: skip

#: Mirror image of every skeleton point across z = 0.
MIRROR = np.array([0, 1, 2, 3, 5, 4, 7, 6, 9, 8], dtype=np.int32)


@dataclass(frozen=True, eq=False)
class Topology:
    """A triangle table and everything derived from it.

    Attributes are plain NumPy arrays so that they are static inside ``jit``.
    """

    triangles: np.ndarray
    n_points: int = 10
    #: False drops the negative edge and positive vertex charges (shows the bulge they remove).
    bulge_correction: bool = True

    def __hash__(self) -> int:
        return hash((self.triangles.tobytes(), self.n_points, self.bulge_correction))

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Topology)
            and np.array_equal(self.triangles, other.triangles)
            and self.n_points == other.n_points
            and self.bulge_correction == other.bulge_correction
        )

    @cached_property
    def edges(self) -> np.ndarray:
        """(E, 2) unique undirected edges, sorted."""
        pairs = np.concatenate(
            [self.triangles[:, [0, 1]], self.triangles[:, [1, 2]], self.triangles[:, [2, 0]]]
        )
        return np.unique(np.sort(pairs, axis=1), axis=0)

    @cached_property
    def edge_triangle_count(self) -> np.ndarray:
        """Number of triangles using each edge (1 boundary, 2 shared)."""
        count = np.zeros(len(self.edges), dtype=int)
        for t in range(len(self.triangles)):
            count[self.triangle_edges[t]] += 1
        return count

    @cached_property
    def triangle_edges(self) -> np.ndarray:
        """(T, 3) index into :attr:`edges` of edges (v0v1, v1v2, v2v0) of each triangle."""
        lookup = {tuple(e): i for i, e in enumerate(self.edges)}
        out = np.empty((len(self.triangles), 3), dtype=np.int32)
        for t, (a, b, c) in enumerate(self.triangles):
            for k, (u, v) in enumerate(((a, b), (b, c), (c, a))):
                out[t, k] = lookup[(min(u, v), max(u, v))]
        return out

    @cached_property
    def edge_weights(self) -> np.ndarray:
        """-1 for every edge shared by two triangles, 0 for boundary edges."""
        if np.any(self.edge_triangle_count > 2):
            raise InputError("topology is not a 2-manifold: an edge has more than two triangles")
        if not self.bulge_correction:
            return np.zeros(len(self.edges))
        return np.where(self.edge_triangle_count == 2, -1.0, 0.0)

    @cached_property
    def vertex_weights(self) -> np.ndarray:
        """``1 - k + e`` per vertex (k triangles, e shared edges meet there)."""
        k = np.bincount(self.triangles.ravel(), minlength=self.n_points)
        shared = self.edges[self.edge_weights != 0]
        e = np.bincount(shared.ravel(), minlength=self.n_points)
        w = 1.0 - k + e
        w[k == 0] = 0.0  # points not on any triangle carry no charge
        if not self.bulge_correction:
            w[:] = 0.0
        return w

    @cached_property
    def triangle_weights(self) -> np.ndarray:
        """+1 for every triangle."""
        return np.ones(len(self.triangles))

    @cached_property
    def total_weight(self) -> float:
        """Sum of all weights: the far field is ``rho * total_weight / |r|``."""
        return float(
            self.triangle_weights.sum() + self.edge_weights.sum() + self.vertex_weights.sum()
        )

    def midsagittal_half(self, mirror: np.ndarray | None = None) -> WeightedTopology:
        """The primitives that give the field in the plane ``z = 0`` of a symmetric skeleton.

        When the skeleton is mirror-symmetric about ``z = 0`` (``P[mirror] = P * (1, 1, -1)``),
        a point in that plane is as far from a primitive as from its mirror image, so one of
        every mirrored pair, with twice its weight, gives the same potential: about half the
        work.  Its derivatives agree with the full field's along every symmetric motion of the
        skeleton (the two functions are equal on the symmetric skeletons), which is all a fit
        of a midsagittal contour moves while the lateral fields are held fixed.

        Parameters
        ----------
        mirror : (n_points,) int array, optional
            The mirror image of every point; default :data:`MIRROR`.
        """
        mirror = MIRROR if mirror is None else np.asarray(mirror)
        tri_key = {tuple(sorted(t)): i for i, t in enumerate(self.triangles.tolist())}
        keep, w_t = [], []
        for i, t in enumerate(self.triangles.tolist()):
            j = tri_key.get(tuple(sorted(mirror[t])))
            if j is None:
                raise InputError("topology is not mirror-symmetric under the given mirror")
            if j == i or i < j:
                keep.append(i)
                w_t.append(1.0 if j == i else 2.0)
        tris = self.triangles[keep]
        half = WeightedTopology(tris, np.asarray(w_t), np.zeros(0), np.zeros(0), self.n_points)
        full_e = {tuple(e): w for e, w in zip(self.edges.tolist(), self.edge_weights,
                                               strict=True)}
        kept_e = {tuple(e) for e in half.edges.tolist()}
        w_e = []
        for e in half.edges.tolist():
            m = tuple(sorted(mirror[e]))
            w_e.append(full_e[tuple(e)] * (1.0 if m == tuple(e) or m in kept_e else 2.0))
        w_v = np.zeros(self.n_points)
        for v in range(self.n_points):
            if mirror[v] == v:
                w_v[v] = self.vertex_weights[v]
            elif v < mirror[v]:
                w_v[v] = 2.0 * self.vertex_weights[v]
        return WeightedTopology(tris, np.asarray(w_t), np.asarray(w_e), w_v, self.n_points)

    @cached_property
    def boundary_loop(self) -> np.ndarray:
        """Vertices of the boundary, in order."""
        bnd = self.edges[self.edge_triangle_count == 1]
        nxt: dict[int, list[int]] = {}
        for a, b in bnd:
            nxt.setdefault(int(a), []).append(int(b))
            nxt.setdefault(int(b), []).append(int(a))
        start = int(bnd[0, 0])
        loop, prev, cur = [start], -1, start
        while True:
            cand = [v for v in nxt[cur] if v != prev]
            prev, cur = cur, cand[0]
            if cur == start:
                break
            loop.append(cur)
        return np.array(loop)


@dataclass(frozen=True, eq=False)
class WeightedTopology:
    """A triangle table with explicit charge weights (see :meth:`Topology.midsagittal_half`).

    Offers the attributes the field kernels read: ``triangles``, ``edges``,
    ``triangle_edges``, ``triangle_weights``, ``edge_weights``, ``vertex_weights``,
    ``n_points``.
    """

    triangles: np.ndarray
    triangle_weights: np.ndarray
    edge_weights: np.ndarray
    vertex_weights: np.ndarray
    n_points: int = 10

    def __hash__(self) -> int:
        return hash(tuple(np.asarray(a).tobytes() for a in (
            self.triangles, self.triangle_weights, self.edge_weights, self.vertex_weights)))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, WeightedTopology) and hash(self) == hash(other)

    edges = Topology.edges
    triangle_edges = Topology.triangle_edges

    @cached_property
    def total_weight(self) -> float:
        return float(
            self.triangle_weights.sum() + self.edge_weights.sum() + self.vertex_weights.sum()
        )


DEFAULT_TOPOLOGY = Topology(TRIANGLES)
#: One of every mirrored pair of primitives of :data:`DEFAULT_TOPOLOGY`, with doubled weights:
#: the same potential in the plane z = 0 of a symmetric skeleton.
MIDSAGITTAL_TOPOLOGY = DEFAULT_TOPOLOGY.midsagittal_half()
EDGES = DEFAULT_TOPOLOGY.edges
EDGE_WEIGHTS = DEFAULT_TOPOLOGY.edge_weights
VERTEX_WEIGHTS = DEFAULT_TOPOLOGY.vertex_weights
