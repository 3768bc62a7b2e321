"""Fixed-topology meshes of an animation: one template carried onto every frame's surface.

Re-tessellating every frame gives each frame its own vertices, so frames have no vertex
correspondence (and marching cubes costs tens of ms a frame).  Here one good template of the
rest shape (:func:`template_mesh`, the adaptive shrink-wrap mesh, whose remeshing keeps every
triangle well shaped) is carried from frame to frame (:func:`carry_template`): every frame
starts from the previous frame's vertices (the skeleton moves little in one frame) and runs a
fixed program, jitted and scanned over the frames in one compiled call:

1. ``_NEWTON_BEFORE`` Newton projections along the field gradient onto ``f = V0``;
2. rounds of tangential relaxation (each vertex moves ``_RELAX_STEP`` of the way to the
   centroid of its neighbours, in the tangent plane of the surface), each followed by a
   Newton projection, which keep the triangles near equilateral as the surface stretches:
   at least ``_MIN_ROUNDS``, then on until the smallest angle reaches ``_TARGET_ANGLE_DEG``
   (at most ``_MAX_ROUNDS``).

Every frame is checked in the same program (see :func:`carry_template` for exactly what).  A
frame that fails is carried again from the template, along ``_RECOVERY_STEPS`` shapes from
the template's shape to the frame's, and the better of the two attempts is kept.  Why: the
umbrella relaxation leaves every affine image of a regular patch as it is, so a stretch or
shear that a large motion puts into the mesh (the root rising and the underside stretching
at a velar closure) relaxes only slowly, and the mesh keeps it when the surface moves back:
the frame that snaps back to the rest shape at an utterance's closing pause, carried from the
stretched mesh 25 mm away, folds, while the template, which holds no stretch, carries onto it
at once.  A frame that fails both is re-tessellated by marching cubes and listed with its
reason; the next frame is carried from the last frame that still lay on its surface unfolded.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError, check_positive
from ..model import (
    FIELDS,
    ShapeParams,
    field_and_gradient_from_skeleton,
    field_from_skeleton,
    skeleton,
)
from ._kernels import eval_field_and_gradient
from ._marching import marching_cubes
from ._mesh import Mesh
from ._shrinkwrap import shrinkwrap

log = logging.getLogger(__name__)

#: Default edge length of the template (shrink-wrap ``lmax``), mm.
DEFAULT_TEMPLATE_SPACING_MM = 3.5
#: Largest distance of a carried vertex from ``f = V0`` (first order, ``|f - V0| / |grad f|``).
TOLERANCE_MM = 0.05
#: Smallest corner angle a carried frame may have, degrees.
MIN_ANGLE_DEG = 15.0
#: Newton projections before the relaxation.
_NEWTON_BEFORE = 2
#: Relaxation rounds (each: one relaxation, one Newton projection) per frame: at least
#: ``_MIN_ROUNDS``, then on until the smallest angle reaches ``_TARGET_ANGLE_DEG``, at most
#: ``_MAX_ROUNDS``.  A frame that moves little stops after the minimum; a frame whose surface
#: stretches a lot (the root rising towards a velar closure) needs tens of rounds, because the
#: umbrella relaxation removes a stretch only slowly (see :func:`_relax`).
_MIN_ROUNDS = 3
_MAX_ROUNDS = 40
_TARGET_ANGLE_DEG = 20.0
#: Fraction of the way to the neighbours' centroid a vertex moves in one relaxation round.
_RELAX_STEP = 0.7
#: Longest Newton step, mm (a vertex far off the surface would overshoot).
_MAX_STEP_MM = 5.0
#: A frame that fails a check is carried again from the template (which holds no stretch)
#: along this many steps of a straight path in shape parameters from the template's shape.
_RECOVERY_STEPS = 4
#: Frames of the ramp from the template's shape onto the first frame.
_SETTLE_FRAMES = 6
#: Frame batches are padded to a multiple of this (one compile per length class).
_FRAME_BLOCK = 32
#: The approach test probes the field this many longest edges out along each normal.
_PROBE = 1.5
#: Near face pairs (all corners within this many rings) are tested exactly for crossings.
_RINGS = 3
#: Near face pairs tested per frame (the shares rotate through all of them).
_PAIRS_PER_FRAME = 4096


# ---------------------------------------------------------------------- template
def _corner_angles(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(F, 3) corner angles of the faces, degrees."""
    t = V[F]
    out = np.empty(F.shape)
    for i in range(3):
        u = t[:, (i + 1) % 3] - t[:, i]
        w = t[:, (i + 2) % 3] - t[:, i]
        c = np.sum(u * w, 1) / np.maximum(np.linalg.norm(u, axis=1)
                                          * np.linalg.norm(w, axis=1), 1e-300)
        out[:, i] = np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
    return out


def template_mesh(params: ShapeParams, *, spacing_mm: float = DEFAULT_TEMPLATE_SPACING_MM
                  ) -> Mesh:
    """A well-shaped template mesh of the surface of ``params`` (the rest shape) to carry.

    The adaptive shrink-wrap tessellator with edges of at most ``spacing_mm``: its remeshing
    (edge collapses, flips and tangential relaxation) leaves near-equilateral triangles, which
    the carry keeps (about 30 degrees smallest angle at 3 mm on the default shape).

    Parameters
    ----------
    params : ShapeParams
        Rest shape (scalar fields).
    spacing_mm : float
        Longest edge, mm.

    Returns
    -------
    Mesh
        Closed, outward-facing mesh; ``info`` adds ``template_spacing_mm``,
        ``min_angle_deg`` and ``params`` (the 23 shape parameters, to carry from).
    """
    h = check_positive("spacing_mm", spacing_mm)
    mesh = shrinkwrap(params, lmax=h)
    angles = _corner_angles(mesh.vertices, mesh.faces)
    mesh.info.update(template_spacing_mm=h, min_angle_deg=float(angles.min()),
                     params=[float(v) for v in np.asarray(params.as_vector(), np.float64)])
    return mesh


# ---------------------------------------------------------------------- connectivity
@dataclass(frozen=True)
class _Topology:
    """What the carry program needs of the template's connectivity (host arrays)."""

    faces: np.ndarray       # (F, 3) int32
    neighbours: np.ndarray  # (N, K) int32, padded with the vertex itself
    weights: np.ndarray     # (N, K) 1 / valence for a neighbour, 0 for padding
    near_pairs: np.ndarray  # (R, M, 2) int32 shares of the face pairs sharing no vertex, all
    #                         corners within `rings` rings (padded with the pair (0, 0))
    rings: int
    n_pairs: int


def _hops(F: np.ndarray, n: int) -> np.ndarray:
    """(n, n) ring distance between vertices, ``_RINGS + 1`` beyond ``_RINGS``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    A = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    A = ((A + A.T) > 0).astype(np.float64)
    d = dijkstra(A, unweighted=True, limit=_RINGS + 0.5)
    d[~np.isfinite(d)] = _RINGS + 1
    return d.astype(np.int8)


def _topology(template: Mesh) -> _Topology:
    V, F = template.vertices, template.faces.astype(np.int32)
    n = len(V)
    e = template.edges_unique
    valence = np.bincount(e.ravel(), minlength=n)
    k = int(valence.max())
    nbr = np.repeat(np.arange(n, dtype=np.int32)[:, None], k, axis=1)
    w = np.zeros((n, k))
    order = np.argsort(np.concatenate([e[:, 0], e[:, 1]]), kind="stable")
    src = np.concatenate([e[:, 0], e[:, 1]])[order]
    dst = np.concatenate([e[:, 1], e[:, 0]])[order]
    slot = np.arange(len(src)) - np.searchsorted(src, src)
    nbr[src, slot] = dst
    w[src, slot] = 1.0 / valence[src]
    hops = _hops(F, n)
    rings = _RINGS
    # Near face pairs: all nine corner pairs within `rings` rings (counted by a sparse product:
    # faces x vertices x vertices x faces), sharing no vertex.
    from scipy.sparse import coo_matrix, csr_matrix

    nf = len(F)
    B = coo_matrix((np.ones(3 * nf), (np.repeat(np.arange(nf), 3), F.ravel())),
                   shape=(nf, n)).tocsr()
    within = csr_matrix(hops <= rings, dtype=np.float64)
    count = (B @ within @ B.T).tocoo()
    shared = (B @ B.T).tocsr()
    keep = (count.data > 8.5) & (count.row < count.col)
    i, j = count.row[keep], count.col[keep]
    apart = np.asarray(shared[i, j]).ravel() == 0
    pairs = np.stack([i[apart], j[apart]], axis=1).astype(np.int32)
    R = max(1, -(-len(pairs) // _PAIRS_PER_FRAME))
    padded = np.zeros((R * _PAIRS_PER_FRAME, 2), np.int32)
    padded[:len(pairs)] = pairs
    return _Topology(F, nbr, w, padded.reshape(R, _PAIRS_PER_FRAME, 2), rings, len(pairs))


# ---------------------------------------------------------------------- the frame program
def _newton_step(x, f, g, V0):
    g2 = jnp.maximum(jnp.sum(g * g, axis=1), 1e-30)
    d = ((f - V0) / g2)[:, None] * g
    norm = jnp.sqrt(jnp.sum(d * d, axis=1, keepdims=True))
    d = jnp.where(norm > _MAX_STEP_MM, d * (_MAX_STEP_MM / jnp.maximum(norm, 1e-30)), d)
    return x - d


def _relax(x, g, nbr, w, step):
    """Each vertex ``step`` of the way to its neighbours' centroid, in the tangent plane.

    This umbrella operator keeps every affine image of a regular patch fixed (each vertex is
    still its neighbours' centroid), so a region the motion stretches or shears relaxes back
    only through its boundary, over many rounds; hence the rounds until the angles are good
    (:func:`_carry_once`) and the carry from the template when a frame fails anyway."""
    c = jnp.sum(w[:, :, None] * x[nbr], axis=1) + (1.0 - jnp.sum(w, axis=1))[:, None] * x
    d = c - x
    n = g * jax.lax.rsqrt(jnp.maximum(jnp.sum(g * g, axis=1, keepdims=True), 1e-30))
    return x + step * (d - jnp.sum(d * n, axis=1, keepdims=True) * n)


def _min_angle(x, faces):
    """Smallest corner angle of the faces, degrees."""
    t = x[faces]                                     # (F, 3, 3)
    e = jnp.roll(t, -1, axis=1) - t                  # edge i: corner i -> i+1
    L = jnp.sqrt(jnp.sum(e * e, axis=2))             # (F, 3)
    # corner i lies between edge i and the reversed edge i-1
    cosang = -jnp.sum(e * jnp.roll(e, 1, axis=1), axis=2) / jnp.maximum(
        L * jnp.roll(L, 1, axis=1), 1e-30)
    return jnp.degrees(jnp.arccos(jnp.clip(jnp.max(cosang), -1.0, 1.0)))


def _carry_once(x, P, rho, V0, nbr, w, faces):
    """The frame program from vertices ``x``: ``_NEWTON_BEFORE`` Newton steps, then rounds of
    relaxation and Newton until the angles are good (:data:`_MIN_ROUNDS`,
    :data:`_TARGET_ANGLE_DEG`, :data:`_MAX_ROUNDS`), then one more evaluation at the result.
    Returns the vertices, the field and its gradient there and their smallest angle (for the
    checks), and the number of relaxation rounds."""
    # One loop body holds the field once (each copy of the field costs compile time): the
    # first _NEWTON_BEFORE rounds relax by 0, and the gradient at the previous point serves
    # the relaxation's tangent plane (one field evaluation a round).
    def more(state):
        i, _x, _g, ang = state
        return (i < _NEWTON_BEFORE + _MAX_ROUNDS) & (
            (i < _NEWTON_BEFORE + _MIN_ROUNDS) | (ang < _TARGET_ANGLE_DEG))

    def round_(state):
        i, x, g, _ = state
        x = _relax(x, g, nbr, w, jnp.where(i < _NEWTON_BEFORE, 0.0, _RELAX_STEP))
        f, g = field_and_gradient_from_skeleton(P, rho, x)
        x = _newton_step(x, f, g, V0)
        return i + 1, x, g, _min_angle(x, faces)

    zero = jnp.zeros_like(x)
    i, x, g, ang = jax.lax.while_loop(more, round_, (0, x, zero, jnp.asarray(0.0, x.dtype)))
    f, g = field_and_gradient_from_skeleton(P, rho, x)
    return x, f, g, ang, i - _NEWTON_BEFORE


def _orient(a, b, c, d):
    return jnp.sum(jnp.cross(b - a, c - a) * (d - a), axis=-1)


def _segment_hits(p, q, a, b, c):
    """Segment pq crosses the interior of triangle abc (strictly; coplanar counts as no)."""
    s1, s2 = _orient(a, b, c, p), _orient(a, b, c, q)
    t1, t2, t3 = _orient(p, q, a, b), _orient(p, q, b, c), _orient(p, q, c, a)
    same = ((t1 > 0) & (t2 > 0) & (t3 > 0)) | ((t1 < 0) & (t2 < 0) & (t3 < 0))
    return (s1 * s2 < 0) & same


def _checks(x, f, g, min_angle, P, rho, V0, faces, nbr, pairs):
    """Per-frame measures at vertices ``x`` with field ``f``, gradient ``g`` and smallest
    angle ``min_angle`` there (the carry's last round measured it): residual (N,), min angle,
    flipped faces, separation, crossings."""
    gn = jnp.sqrt(jnp.maximum(jnp.sum(g * g, axis=1), 1e-30))
    residual = jnp.abs(f - V0) / gn
    t = x[faces]                                     # (F, 3, 3)
    e = jnp.roll(t, -1, axis=1) - t                  # edge i: corner i -> i+1
    fn = jnp.cross(e[:, 0], -e[:, 2])
    # the gradient points into the tongue, the outward face normal away from it
    flipped = jnp.sum(jnp.sum(fn * jnp.sum(g[faces], axis=1), axis=1) >= 0.0)
    # longest edge at each vertex, over its neighbours (the padding is the vertex itself, at
    # distance 0): one gather instead of six scatter-max passes over the faces
    e_n = x[nbr] - x[:, None]
    lmax = jnp.sqrt(jnp.max(jnp.sum(e_n * e_n, axis=2), axis=1))
    # approach: the field _PROBE edges out along the normal; at or above V0 the ray has
    # entered another part of the tongue (two parts of the surface coming together)
    nrm = -g / gn[:, None]
    separation = V0 / jnp.max(field_from_skeleton(P, rho, x + _PROBE * lmax[:, None] * nrm))
    A, B = x[faces[pairs[:, 0]]], x[faces[pairs[:, 1]]]   # (M, 3, 3)
    # relative to the pair's centre, so float32 keeps its digits in the orientation tests
    o = jnp.mean(A, axis=1, keepdims=True)
    A, B = A - o, B - o
    hit = jnp.zeros(pairs.shape[0], bool)
    for i in range(3):
        j = (i + 1) % 3
        hit |= _segment_hits(A[:, i], A[:, j], B[:, 0], B[:, 1], B[:, 2])
        hit |= _segment_hits(B[:, i], B[:, j], A[:, 0], A[:, 1], A[:, 2])
    return residual, g, min_angle, flipped, separation, jnp.sum(hit)


@jax.jit
def _carry_scan(x0, Ps, rhos, V0s, force, ramp_P, ramp_rho, ramp_V0, x_template, nbr, w,
                faces, pairs, n_live):
    """All frames in one program: carry, check, and carry on from the last frame that lies on
    its surface unfolded (or was forced: the ramp from the template onto the first frame).

    A frame that fails a check when carried from the previous frame is carried again from
    ``x_template`` along its ramp ``ramp_*[k]`` (``_RECOVERY_STEPS - 1`` shapes from the
    template's shape towards the frame's, then the frame's); the better of the two is kept
    (passing all checks, else on its surface unfolded, else the larger smallest angle).
    Frame ``k`` tests the face pairs of share ``k % len(pairs)`` for crossings; frames from
    ``n_live`` on (the padding of the last block) are skipped."""
    def frame(x_good, inp):
        k, P, rho, V0, forced, rP, rrho, rV0 = inp
        share = pairs[k % pairs.shape[0]]
        # the attempts' shapes: 0 the frame (from the previous frame), 1 .. R - 1 the ramp
        # (1 from the template), R the frame again; one loop body holds the carry once
        tP = jnp.concatenate([P[None], rP, P[None]])
        trho = jnp.concatenate([rho[None], rrho, rho[None]])
        tV0 = jnp.concatenate([V0[None], rV0, V0[None]])

        def carry_and_check(j, x):
            x, f, g, ang, rounds = _carry_once(x, tP[j], trho[j], tV0[j], nbr, w, faces)
            res, g, ang, flip, sep, hits = _checks(x, f, g, ang, tP[j], trho[j], tV0[j], faces,
                                                   nbr, share)
            return x, g, jnp.max(res), ang, flip, sep, hits, rounds

        def grade(out):
            on_surface = (out[2] <= TOLERANCE_MM) & (out[4] == 0) & (out[6] == 0)
            return on_surface, on_surface & (out[3] >= MIN_ANGLE_DEG)

        def more(state):
            j, _, first, _ = state
            return (j <= _RECOVERY_STEPS) & ((j != 1) | ~(grade(first)[1] | forced))

        def attempt(state):
            j, x, first, _ = state
            start = jnp.where(j == 0, x_good, jnp.where(j == 1, x_template, x))
            out = carry_and_check(j, start)
            first = jax.tree_util.tree_map(lambda a, b: jnp.where(j == 0, a, b), out, first)
            return j + 1, out[0], first, out

        blank = (x_good, jnp.zeros_like(x_good), jnp.asarray(0.0, x_good.dtype),
                 jnp.asarray(0.0, x_good.dtype), jnp.asarray(0), jnp.asarray(0.0, x_good.dtype),
                 jnp.asarray(0), jnp.asarray(0))
        j, _, first, last = jax.lax.while_loop(more, attempt, (0, x_good, blank, blank))
        recovered = j > 1
        on1, good1 = grade(first)
        on2, good2 = grade(last)
        better = recovered & ((good2 & ~good1) | (on2 & ~on1) | (
            (good2 == good1) & (on2 == on1) & (last[3] > first[3])))
        x, g, res, ang, flip, sep, hits, rounds = jax.tree_util.tree_map(
            lambda a, b: jnp.where(better, a, b), last, first)
        on_surface = grade((x, g, res, ang, flip, sep, hits))[0]
        nrm = -g * jax.lax.rsqrt(jnp.maximum(jnp.sum(g * g, axis=1, keepdims=True), 1e-30))
        # a frame that is only badly shaped still lies on its surface and is carried on (the
        # next frames relax it); one off its surface or folded is not
        return (jnp.where(on_surface | forced, x, x_good),
                (x, nrm, res, ang, flip, sep, hits, rounds, better))

    def step(x_good, inp):
        def skip(x_good, inp):
            shapes = jax.eval_shape(frame, x_good, inp)[1]
            return x_good, jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)
        return jax.lax.cond(inp[0] < n_live, frame, skip, x_good, inp)
    ks = jnp.arange(Ps.shape[0])
    _, out = jax.lax.scan(step, x0, (ks, Ps, rhos, V0s, force, ramp_P, ramp_rho, ramp_V0))
    return out


# ---------------------------------------------------------------------- result
@dataclass(frozen=True)
class CarriedMeshes:
    """Meshes of a sequence of shapes with one vertex set and one face list.

    Attributes
    ----------
    vertices : (T, N, 3) array, mm
        Carried vertices of every frame (for a fallback frame: the carry's attempt, which
        failed a check).
    normals : (T, N, 3) array
        Outward unit surface normals at the vertices (minus the normalised field gradient).
    faces : (F, 3) int array
        The template's faces, outward (counter-clockwise seen from outside).
    max_residual_mm : (T,) array
        Largest first-order distance ``|f - V0| / |grad f|`` of a vertex from the surface.
    min_angle_deg : (T,) array
        Smallest corner angle of the frame's triangles.
    fallback_frames : tuple of int
        Frames that failed a check and are re-tessellated by marching cubes.
    fallback_reasons : dict
        ``{frame: reason}`` for every fallback frame.
    flipped_faces, crossings : (T,) int arrays
        Faces whose normal does not point away from the skeleton; crossing face pairs among
        the near pairs tested exactly.
    separation : (T,) array
        ``V0`` over the largest field value 1.5 longest edges out along the vertex normals;
        at most 1 where the ray re-enters the tongue (two parts of the surface approaching).
    params : (T, 23) array
        The frames' shape parameters.
    info : dict
        ``rings``, ``near_pairs`` (face pairs tested for crossings), ``pair_shares`` (frames
        over which every near pair is tested once), ``relax_rounds`` ((T,) relaxation rounds
        of the attempt kept), ``recovered_frames`` (frames carried from the template after
        their carry from the previous frame failed a check), ``template`` (the template's
        info), ``fallback_spacing_mm``, ``seconds``.
    """

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    max_residual_mm: np.ndarray
    min_angle_deg: np.ndarray
    fallback_frames: tuple[int, ...]
    fallback_reasons: dict[int, str]
    flipped_faces: np.ndarray
    crossings: np.ndarray
    separation: np.ndarray
    params: np.ndarray
    info: dict = field(default_factory=dict)
    _fallback_meshes: dict[int, Mesh] = field(default_factory=dict, repr=False)

    @property
    def n_frames(self) -> int:
        return int(self.vertices.shape[0])

    def mesh(self, k: int) -> Mesh:
        """Frame ``k`` as a :class:`Mesh` (the marching-cubes mesh for a fallback frame)."""
        if not 0 <= k < self.n_frames:
            raise InputError(f"frame index {k} out of range 0..{self.n_frames - 1}")
        if k in self._fallback_meshes:
            return self._fallback_meshes[k]
        mesh = Mesh(self.vertices[k], self.faces, {
            "method": "fixed", "frame": k, "fixed_topology": True,
            "max_vertex_error_mm": float(self.max_residual_mm[k]),
            "min_angle_deg": float(self.min_angle_deg[k])})
        mesh.__dict__["vertex_normals"] = self.normals[k]
        # the enclosed volume by the divergence theorem (what trimesh computes, without its
        # slower mass properties: an animation asks it of every frame)
        t = self.vertices[k][self.faces]
        mesh.__dict__["volume"] = float(
            np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)
        return mesh

    def meshes(self) -> list[Mesh]:
        """Every frame as a :class:`Mesh` (fallback frames re-tessellated)."""
        return [self.mesh(k) for k in range(self.n_frames)]


def _as_rows(params_sequence: Any) -> np.ndarray:
    if isinstance(params_sequence, ShapeParams):
        rows = np.atleast_2d(np.asarray(params_sequence.as_vector(), np.float64))
    else:
        items = list(params_sequence) if not isinstance(params_sequence, np.ndarray) \
            else params_sequence
        if isinstance(items, np.ndarray):
            rows = np.atleast_2d(np.asarray(items, np.float64))
        else:
            rows = np.stack([np.asarray(p.as_vector(), np.float64) if isinstance(p, ShapeParams)
                             else np.asarray(p, np.float64) for p in items]) \
                if items else np.zeros((0, len(FIELDS)))
    if rows.ndim != 2 or rows.shape[1] != len(FIELDS) or rows.shape[0] == 0:
        raise InputError(f"params_sequence must be one or more rows of {len(FIELDS)} shape "
                         f"parameters, got shape {rows.shape}")
    if not np.all(np.isfinite(rows)):
        raise InputError("params_sequence holds a non-finite value")
    return rows


def _reason(res, ang, flip, sep, hits) -> str:
    why = []
    if res > TOLERANCE_MM:
        why.append(f"a vertex {res:.3g} mm off the surface (> {TOLERANCE_MM} mm)")
    if ang < MIN_ANGLE_DEG:
        why.append(f"smallest angle {ang:.1f} deg (< {MIN_ANGLE_DEG:g})")
    if flip:
        why.append(f"{flip} flipped face(s)")
    if not sep > 1.0:
        why.append("distant parts of the surface within two edges of each other "
                   "(the surface may touch itself: topology change)")
    if hits:
        why.append(f"{hits} crossing face pair(s)")
    return "; ".join(why)


def carry_template(template: Mesh, params_sequence: Any, *,
                   fallback_spacing_mm: float = 1.5) -> CarriedMeshes:
    """Carry ``template`` onto the surface of every shape of ``params_sequence``, in order.

    Parameters
    ----------
    template : Mesh
        A closed, outward-facing mesh on (or near) the first shape's surface, usually
        :func:`template_mesh` of the rest shape.
    params_sequence : ShapeParams, sequence of ShapeParams, or (T, 23) array
        The frames' shapes; each frame starts from the previous one's vertices.
    fallback_spacing_mm : float
        Marching-cubes spacing of the frames that fail a check, mm.

    Returns
    -------
    CarriedMeshes

    Notes
    -----
    Each frame is checked, in the compiled program, for:

    * every vertex within :data:`TOLERANCE_MM` of ``f = V0`` (first order,
      ``|f - V0| / |grad f|`` in float32 after the last Newton step);
    * every corner angle at least :data:`MIN_ANGLE_DEG`;
    * no flipped face: every face normal points away from the skeleton (negative dot product
      with the sum of the field gradients at its corners);
    * approach: the field :data:`_PROBE` (1.5) longest edges out along every vertex normal
      stays below ``V0``; where it does not, the ray has entered another part of the tongue
      within that distance: two parts of the surface are coming together (a topology change
      is near);
    * crossings, on a sample: face pairs sharing no vertex whose nine corner pairs all lie
      within ``rings`` (3) rings are tested exactly (no edge of one crosses the other),
      ``_PAIRS_PER_FRAME`` pairs a frame in rotating shares, so each is tested once every
      ``info["pair_shares"]`` frames.  Faces sharing a vertex are covered by the flip and
      angle tests only, far-apart faces by the approach test only.

    A frame that fails (the approach test aside) is carried again from the template along
    ``_RECOVERY_STEPS`` shapes from the template's shape to the frame's, and the better
    attempt is kept (``info["recovered_frames"]``: the frames where that is the second).  A
    frame that still fails is listed in ``fallback_frames`` with its reason (logged as a
    warning) and its mesh is made by marching cubes; the next frame is carried from it when
    it still lies on its surface unfolded (only badly shaped), else from the last frame that
    did.
    """
    import time

    t0 = time.perf_counter()
    rows = _as_rows(params_sequence)
    spacing = check_positive("fallback_spacing_mm", fallback_spacing_mm)
    if not isinstance(template, Mesh):
        raise InputError(f"template must be a jtongue Mesh, got {type(template).__name__}")
    if len(template.faces) < 4:
        raise InputError(f"template must be a closed mesh, got {len(template.faces)} faces")
    topo = template.__dict__.get("_carry_topology")
    if topo is None:
        topo = _topology(template)
        template.__dict__["_carry_topology"] = topo
    T = rows.shape[0]
    # The ramp: the template's own shape (when it records it) to the first frame in
    # _SETTLE_FRAMES steps of parameter space, each carried like a frame and always kept.
    start = np.asarray(template.info.get("params", rows[0]), np.float64)
    ramp = start + np.linspace(0.0, 1.0, _SETTLE_FRAMES)[:, None] * (rows[0] - start)
    seq = np.concatenate([ramp, rows])
    n = len(seq)
    padded = np.concatenate([seq, np.repeat(seq[-1:], -(-n // _FRAME_BLOCK) * _FRAME_BLOCK - n,
                                            axis=0)])
    force = np.arange(len(padded)) < _SETTLE_FRAMES
    # every frame's recovery path: the shapes 1/R .. (R-1)/R of the way from the template's
    # shape to the frame's (R = _RECOVERY_STEPS; the frame itself is the last step)
    u = np.arange(1, _RECOVERY_STEPS)[None, :, None] / _RECOVERY_STEPS
    ramps = start + u * (padded[:, None] - start)                 # (n, R - 1, 23)
    sk, rsk = (np.asarray(skeleton(ShapeParams.from_vector(jnp.asarray(a))), np.float32)
               for a in (padded, ramps.reshape(-1, len(FIELDS))))
    rsk = rsk.reshape(*ramps.shape[:2], *rsk.shape[1:])
    irho, iv0 = FIELDS.index("rho"), FIELDS.index("V0")
    f32 = np.float32
    out = _carry_scan(jnp.asarray(template.vertices, f32), jnp.asarray(sk),
                      jnp.asarray(padded[:, irho], f32), jnp.asarray(padded[:, iv0], f32),
                      jnp.asarray(force), jnp.asarray(rsk), jnp.asarray(ramps[..., irho], f32),
                      jnp.asarray(ramps[..., iv0], f32), jnp.asarray(template.vertices, f32),
                      jnp.asarray(topo.neighbours), jnp.asarray(topo.weights, f32),
                      jnp.asarray(topo.faces), jnp.asarray(topo.near_pairs), n)
    X, Nrm, res, ang, flip, sep, hits, rounds, recovered = (
        np.asarray(a)[_SETTLE_FRAMES:_SETTLE_FRAMES + T] for a in out)
    fallback: dict[int, str] = {}
    meshes: dict[int, Mesh] = {}
    for k in range(T):
        why = _reason(float(res[k]), float(ang[k]), int(flip[k]), float(sep[k]), int(hits[k]))
        if why:
            fallback[k] = why
            log.warning("fixed-topology frame %d falls back to marching cubes: %s", k, why)
            m = marching_cubes(ShapeParams.from_vector(jnp.asarray(rows[k])), spacing)
            m.info.update(fixed_topology=False, fallback_reason=why, frame=k)
            meshes[k] = m
    return CarriedMeshes(
        vertices=X.astype(np.float64), normals=Nrm.astype(np.float64),
        faces=topo.faces.astype(np.int64), max_residual_mm=res.astype(np.float64),
        min_angle_deg=ang.astype(np.float64), fallback_frames=tuple(sorted(fallback)),
        fallback_reasons=fallback, flipped_faces=flip.astype(np.int64),
        crossings=hits.astype(np.int64), separation=sep.astype(np.float64), params=rows,
        info={"rings": topo.rings, "near_pairs": topo.n_pairs,
              "pair_shares": int(topo.near_pairs.shape[0]),
              "relax_rounds": rounds.astype(np.int64),
              "recovered_frames": [int(k) for k in np.flatnonzero(recovered)],
              "template": {k: v for k, v in template.info.items() if k != "params"},
              "fallback_spacing_mm": spacing, "seconds": time.perf_counter() - t0},
        _fallback_meshes=meshes)


def exact_distance(params: ShapeParams, points: np.ndarray, steps: int = 8) -> np.ndarray:
    """Distance (mm) of ``points`` from ``f = V0`` in float64: the length of the Newton path
    that takes each point onto the surface (converged to ``1e-10`` mm)."""
    P = np.asarray(skeleton(params), np.float64)
    rho, V0 = float(params.rho), float(params.V0)
    x = np.asarray(points, np.float64).copy()
    start = x.copy()
    for _ in range(steps):
        f, g = eval_field_and_gradient(P, rho, x)
        g2 = np.maximum(np.sum(g * g, axis=1), 1e-300)
        x = x - ((f - V0) / g2)[:, None] * g
    return np.linalg.norm(x - start, axis=1)
