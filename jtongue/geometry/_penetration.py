"""Penetration avoidance against the palate and the upper teeth (paper §5).

Two passes, as in the paper:

* **Pass 1** (:func:`avoid_penetration`, :func:`correct_skeleton`) keeps the ten skeleton points
  inside the *virtual* palate (:meth:`Palate.virtual`, the true palate shrunk by
  :attr:`Palate.margin`), so that the soft surface around the skeleton stays inside the true
  palate.  It works on :class:`~jtongue.ShapeParams` and returns new parameters:

  - *sphere*: a median vertex ``vl[i]`` (``i = 0, 1, 2``) outside the dome is brought onto it by
    turning its segment ``vl[i]-vl[i+1]`` about the neighbour towards the root, ``vl[i+1]``, in
    the sagittal plane; the part of the chain in front of the pivot turns with it, so *every*
    median length is invariant.  Vertices are treated from the root towards the tip (``vl2``,
    ``vl1``, ``vl0``), so a later turn never moves a vertex already treated.  A lateral vertex
    is turned about its median point within its coronal plane (a change of its coronal angle),
    the only circle on which the kinematics can place it, so its length is invariant too.  Of
    the two turns that land on the sphere (the paper's left and right rotations) the smaller
    one is taken.
  - *teeth*: a median vertex in front of the teeth plane moves along the plane normal, in steps
    of ``teeth_step_mm``, until it is behind it; its incident segments change length and the
    lateral lengths of their triangles (:data:`SEGMENT_LATERALS`) are scaled by
    ``1 + ratio`` with ``ratio = (old - new) / old`` (paper §5.1.3), applied at every step, so
    the product of sagittal and coronal length -- the triangle area -- is kept to second order
    in the step.  A lateral vertex in front of the plane is turned down in its coronal plane.

* **Pass 2** (:func:`project_into`, :func:`project_points`) projects the mesh vertices still
  outside the *true* palate onto it: radially onto the dome, along the normal onto the teeth.

An **outline palate** (:meth:`Palate.from_contour`, a speaker's own) has one boundary instead of
dome and teeth (the incisor is part of the outline), and no closed form for the turns:

* pass 1: a median vertex outside the virtual palate is turned about its neighbour towards the
  root, as for the dome, by the smaller of the two turns that bring it onto the boundary,
  found by sampling :data:`TURN_SAMPLES` turns each way (the first inside one brackets the
  boundary) and :data:`TURN_BISECTIONS` bisection steps on :meth:`Palate.excess`; the vertex
  ends on the inside end of the bracket, within ~1e-12 mm of the boundary.  There is no teeth
  pass; a lateral vertex is turned in its coronal plane by the same search.
* pass 2: a vertex outside is moved by Newton steps on the excess along its gradient (the
  outline's normal at the foot and the vault's slope in z), :data:`PROJECTION_STEPS` times.

Each path is chosen when the palate is traced (its kind is part of the pytree structure), so
the sphere palate's code and results are those of the sphere alone.

:func:`penetration_residuals` / :func:`penetration_penalty` are a smooth version of the pass-1
test for least-squares fitting: exactly zero inside the virtual palate, growing like the
penetration depth outside it (a C1 hinge), with finite gradients everywhere.

Everything here is jittable and takes the :class:`Palate` as a pytree argument, so one compile
serves every palate and every parameter set.
"""

from __future__ import annotations

from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from .._padding import bucket
from ..model import FIELDS, LATERAL_PARENT, LATERAL_SIDE, ShapeParams, median_directions, skeleton
from ..tessellate import Mesh

# MARGIN_PER_OFFSET lives with the palate, whose default margin it sets; re-exported here.
from ._palate import (
    MARGIN_PER_OFFSET as MARGIN_PER_OFFSET,
    Palate,
    _outline_query,
    lateral_drop,
)

#: Default step of the teeth pass along the plane normal, mm (paper §5.1.2).
TEETH_STEP_MM = 0.25
#: Positions evaluated along the teeth normal per vertex (deeper penetrations take longer steps).
TEETH_MAX_STEPS = 256
#: Sweeps of (sphere, teeth, laterals) in pass 1; a second sweep catches a vertex that one
#: correction pushed across the other boundary.
PASS1_SWEEPS = 3
#: Outline palate, pass 1: turns sampled each way (over half a turn) before bisection, and the
#: bisection steps on the first bracket (pi / 64 / 2^40 rad: ~1e-12 mm on a 30 mm segment).
TURN_SAMPLES = 64
TURN_BISECTIONS = 40
#: Outline palate, pass 2: Newton steps that move a vertex onto the boundary.
PROJECTION_STEPS = 8
#: Lateral points and the median segment whose triangles they close (the lateral pair at the
#: posterior end ``vl[s]`` of segment ``s``): segment 1 (tip-vl1) -> l4, l5, and so on.
SEGMENT_LATERALS = {1: (4, 5), 2: (6, 7), 3: (8, 9)}
#: Slack (mm) under which a point counts as inside in the result flags.
INSIDE_TOL_MM = 1e-9

_LAT = np.arange(4, 10)
_LAT_PARENT = np.array([LATERAL_PARENT[i] for i in _LAT])
_LAT_SIDE = np.array([LATERAL_SIDE[i] for i in _LAT])
_LAT_LEN = tuple(f"l{i}" for i in _LAT)
_LAT_ANG = tuple(f"c{i}" for i in _LAT)


def surface_margin(params: ShapeParams) -> jnp.ndarray:
    """Virtual-palate margin (mm) that keeps the surface of ``params`` inside: 1.15 rho / V0.

    Pass it as ``margin=`` to :func:`avoid_penetration` for a tongue thicker or thinner than
    the one :meth:`Palate.default`'s margin was measured for.
    """
    return MARGIN_PER_OFFSET * params.rho / params.V0


# ---------------------------------------------------------------------- small helpers
def _wrap(angle):
    """Angle folded into [-pi, pi)."""
    return jnp.mod(angle + jnp.pi, 2.0 * jnp.pi) - jnp.pi


def _safe_norm(v, axis=-1):
    return jnp.sqrt(jnp.sum(v * v, axis=axis) + 1e-30)


def _safe_acos(x):
    # Clipped strictly inside [-1, 1] so that the derivative stays finite at the ends.
    return jnp.arccos(jnp.clip(x, -1.0 + 1e-12, 1.0 - 1e-12))


def _safe_asin(x):
    return jnp.arcsin(jnp.clip(x, -1.0 + 1e-12, 1.0 - 1e-12))


def _select(cond, a, b):
    """Tree-wise ``where``: ``a`` where ``cond`` else ``b`` (keeps untouched inputs exact)."""
    return jax.tree.map(lambda x, y: jnp.where(cond, x, y), a, b)


def _nearest(current, a, b):
    """Of the angles ``a`` and ``b``, the one closest to ``current`` (as a wrapped offset)."""
    da, db = _wrap(a - current), _wrap(b - current)
    return jnp.where(jnp.abs(da) <= jnp.abs(db), da, db)


def _sagittal_unit(theta):
    """Median edge direction at angle ``theta`` (the kinematics' convention)."""
    return jnp.stack([-jnp.cos(theta), jnp.sin(theta), jnp.zeros_like(theta)], axis=-1)


def _frame_normals(theta):
    """Dorsal normals of the coronal planes at vl1, vl2, vl3 (as in the kinematics)."""
    tangent = jnp.stack([(theta[0] + theta[1]) / 2, (theta[1] + theta[2]) / 2, theta[2]])
    return jnp.stack([jnp.sin(tangent), jnp.cos(tangent), jnp.zeros_like(tangent)], axis=-1)


def _lengths(params: ShapeParams):
    return jnp.stack([params.l1, params.l2, params.l3])


def _tip(params: ShapeParams):
    return jnp.stack([params.x0, params.y0, params.z0])


def _with(params: ShapeParams, **changes) -> ShapeParams:
    """``params`` with fields replaced, without validation (usable under ``jit``)."""
    values = tuple(jnp.asarray(v, dtype=jnp.result_type(float)) for v in changes.values())
    return eqx.tree_at(lambda p: tuple(getattr(p, k) for k in changes), params, values)


# ---------------------------------------------------------------------- inverse kinematics
def _params_from_skeleton(P, like: ShapeParams) -> ShapeParams:
    P = jnp.asarray(P)
    edges = P[1:4] - P[0:3]
    lengths = _safe_norm(edges)
    raw = jnp.arctan2(edges[:, 1], -edges[:, 0])
    theta_like = median_directions(like)
    # Unwrap onto the branch of ``like`` so that angles change continuously.
    theta = theta_like + _wrap(raw - theta_like)
    normals = _frame_normals(theta)
    lat = P[_LAT] - P[_LAT_PARENT]
    lat_len = _safe_norm(lat)
    n = normals[_LAT_PARENT - 1]
    c_raw = jnp.arctan2(jnp.sum(lat * n, -1), jnp.asarray(_LAT_SIDE) * lat[:, 2])
    c_like = jnp.stack([getattr(like, k) for k in _LAT_ANG])
    c = c_like + _wrap(c_raw - c_like)
    values = dict(
        x0=P[0, 0], y0=P[0, 1], z0=P[0, 2],
        l1=lengths[0], l2=lengths[1], l3=lengths[2],
        a1=theta[0], a2=theta[0] - theta[1], a3=theta[1] - theta[2],
        **{k: lat_len[i] for i, k in enumerate(_LAT_LEN)},
        **{k: c[i] for i, k in enumerate(_LAT_ANG)},
    )  # fmt: skip
    return ShapeParams(**{k: values.get(k, getattr(like, k)) for k in FIELDS})


@jax.jit
def params_from_skeleton(P: Any, *, like: ShapeParams) -> ShapeParams:
    """Inverse kinematics: the :class:`ShapeParams` whose skeleton is ``P``.

    Parameters
    ----------
    P : (10, 3) array, mm
        Skeleton points ``vl[0..9]``.
    like : ShapeParams
        Supplies ``rho`` and ``V0`` and the branch of every angle: each recovered angle is the
        one within ``pi`` of the angle of ``like``, so small changes of ``P`` give small
        changes of the parameters.

    Returns
    -------
    ShapeParams
        Lengths are the distances between the points (mm); ``a1..a3`` follow from the median
        edge directions, ``c4..c9`` from the lateral edges in the coronal frames of the
        kinematics.  ``skeleton(params_from_skeleton(P, like=q)) == P`` for every ``P`` the
        kinematics can produce (a median in one plane ``z = z0``, lateral points in their
        coronal planes); other points are projected onto that form.
    """
    return _params_from_skeleton(P, like)


# ---------------------------------------------------------------------- pass 1: sphere
def _median_sphere_turn(p, q, length, palate: Palate):
    """Turn (rad, in the ``a1`` sense) of the segment ``q -> p`` about ``q`` onto the dome.

    Both points lie in one plane ``z = const``; the dome cuts it in a circle.  The segment end
    lands on that circle at one of two angles (turning one way or the other); the smaller turn
    wins.  Returns ``(turn, feasible)``; ``feasible`` is False when no turn reaches the circle.
    """
    c = palate.center
    r2 = jnp.maximum(palate.radius**2 - (p[2] - c[2]) ** 2, 1e-12)
    g = q[:2] - c[:2]
    k = _safe_norm(g)
    C = (r2 - k * k - length * length) / (2.0 * length)
    x = C / k
    beta = jnp.arctan2(g[1], g[0])
    alpha0 = jnp.arctan2(p[1] - q[1], p[0] - q[0])
    half = _safe_acos(x)
    dalpha = _nearest(alpha0, beta + half, beta - half)
    # The vertex is q - l u(t) = q + l (cos t, -sin t): its polar angle about q is -t.
    return -dalpha, jnp.abs(x) <= 1.0


def _turn_chain(params: ShapeParams, segment: int, turn) -> ShapeParams:
    """Turn median segments ``1..segment`` (and the tip) by ``turn`` rad about ``vl[segment]``."""
    theta = median_directions(params)
    L = _lengths(params)
    tip = _tip(params)
    steps = _sagittal_unit(theta) * L[:, None]
    pivot = tip + jnp.sum(steps[:segment], axis=0)
    new_theta = theta.at[:segment].add(turn)
    new_steps = _sagittal_unit(new_theta) * L[:, None]
    new_tip = pivot - jnp.sum(new_steps[:segment], axis=0)
    changes = dict(x0=new_tip[0], y0=new_tip[1], a1=params.a1 + turn)
    if segment == 1:
        changes["a2"] = params.a2 + turn
    elif segment == 2:
        changes["a3"] = params.a3 + turn
    return _with(params, **changes)


def _median_sphere_pass(params: ShapeParams, virt: Palate):
    feasible = jnp.array(True)
    turned = jnp.zeros(10, dtype=bool)
    for vertex in (2, 1, 0):  # root first: later turns leave treated vertices in place
        segment = vertex + 1
        P = skeleton(params)
        hit = virt.sphere_excess(P[vertex]) > 0
        turn, ok = _median_sphere_turn(P[vertex], P[vertex + 1], _lengths(params)[vertex], virt)
        params = _select(hit, _turn_chain(params, segment, turn), params)
        feasible &= ok | ~hit
        turned = turned.at[vertex].set(hit)
    return params, feasible, turned


# ---------------------------------------------------------------------- pass 1: outline
def _boundary_turn(f):
    """The smaller turn ``t`` (rad, either sense, within half a turn) that brings a point from
    outside (``f(0) > 0``) onto the boundary ``f = 0``, landing on the inside (``f(t) <= 0``).

    ``f`` maps an array of turns to the excess of the turned point.  Returns
    ``(turn, feasible)``; where no sampled turn is inside, the turn of least excess (the
    closest approach) and False.
    """
    S = TURN_SAMPLES
    k = jnp.arange(1, S + 1) * (jnp.pi / S)
    values = f(jnp.concatenate([k, -k]))
    inside = values <= 0
    has = jnp.stack([jnp.any(inside[:S]), jnp.any(inside[S:])])
    first = jnp.where(has, jnp.stack([jnp.argmax(inside[:S]), jnp.argmax(inside[S:])]), S)
    forward = first[0] <= first[1]
    i = jnp.where(forward, first[0], first[1])
    sense = jnp.where(forward, 1.0, -1.0)
    step = jnp.pi / S

    def bisect(_, bracket):
        out, inn = bracket
        mid = 0.5 * (out + inn)
        ok = f(mid[None])[0] <= 0
        return jnp.where(ok, out, mid), jnp.where(ok, mid, inn)

    _, turn = jax.lax.fori_loop(0, TURN_BISECTIONS, bisect,
                                (sense * i * step, sense * (i + 1) * step))
    feasible = jnp.any(has)
    closest = jnp.concatenate([k, -k])[jnp.argmin(values)]
    return jnp.where(feasible, turn, closest), feasible


def _median_boundary_pass(params: ShapeParams, virt: Palate):
    """As :func:`_median_sphere_pass`, the turn found numerically on ``virt.excess``."""
    feasible = jnp.array(True)
    turned = jnp.zeros(10, dtype=bool)
    for vertex in (2, 1, 0):  # root first: later turns leave treated vertices in place
        P = skeleton(params)
        hit = virt.excess(P[vertex]) > 0
        q = P[vertex + 1]
        length = _lengths(params)[vertex]
        theta = median_directions(params)[vertex]

        def excess_at(t, q=q, length=length, theta=theta):
            # vl[i] = vl[i+1] + l (cos theta, -sin theta): the kinematics' convention
            pts = jnp.stack([q[0] + length * jnp.cos(theta + t),
                             q[1] - length * jnp.sin(theta + t),
                             jnp.broadcast_to(q[2], t.shape)], -1)
            return virt.excess(pts)

        turn, ok = _boundary_turn(excess_at)
        params = _select(hit, _turn_chain(params, vertex + 1, turn), params)
        feasible &= ok | ~hit
        turned = turned.at[vertex].set(hit)
    return params, feasible, turned


def _lateral_boundary_pass(params: ShapeParams, virt: Palate):
    """Turn lateral points outside ``virt`` in their coronal planes onto its boundary."""
    _, m, n, lengths, angles = _lateral_geometry(params)
    side = jnp.asarray(_LAT_SIDE)
    zhat = jnp.array([0.0, 0.0, 1.0])
    hit = virt.excess(_lateral_point(m, n, lengths, angles)) > 0

    def solve(mi, ni, li, ci, si):
        def excess_at(t):
            c = ci + t
            d = (si * jnp.cos(c))[:, None] * zhat + jnp.sin(c)[:, None] * ni
            return virt.excess(mi + li * d)

        return _boundary_turn(excess_at)

    turn, ok = jax.vmap(solve)(m, n, lengths, angles, side)
    angles = angles + jnp.where(hit, turn, 0.0)
    new = _with(params, **{k: angles[i] for i, k in enumerate(_LAT_ANG)})
    turned = jnp.zeros(10, dtype=bool).at[4:].set(hit)
    return _select(jnp.any(hit), new, params), ok | ~hit, turned


# ---------------------------------------------------------------------- pass 1: teeth
def _median_teeth_pass(params: ShapeParams, virt: Palate, step):
    """Step penetrating median vertices along the teeth normal; compensate laterally.

    The coronal compensation ``l_cor <- l_cor (1 + (old - new) / old)`` is applied at every
    step of the iteration (the steps are evaluated all at once: :data:`TEETH_MAX_STEPS`
    positions per vertex), so the product of the sagittal and coronal lengths is kept to
    second order in the *step*, not in the whole displacement.
    """
    P = skeleton(params)
    med = P[:4]
    excess = virt.teeth_excess(med)
    excess = excess.at[3].set(-jnp.inf)  # the root is the fixed base of the chain
    hit = excess > 0
    depth = jnp.where(hit, excess, 0.0)
    n_steps = jnp.ceil(depth / step)
    # One extra step when the ceil lands exactly on the plane (excess an exact multiple).
    n_steps = jnp.where(hit & (n_steps * step <= depth), n_steps + 1.0, n_steps)
    total = n_steps * step
    # Very deep penetrations take longer steps rather than more of them.
    s_eff = jnp.maximum(step, total / TEETH_MAX_STEPS)
    k = jnp.arange(TEETH_MAX_STEPS + 1, dtype=total.dtype)
    disp = jnp.minimum(k[:, None] * s_eff[None, :], total[None, :])  # (K + 1, 4)
    path = med[None] + disp[..., None] * virt.teeth_normal  # (K + 1, 4, 3)
    seg = _safe_norm(path[:, 1:] - path[:, :-1])  # (K + 1, 3)
    factor = jnp.prod(1.0 + (seg[:-1] - seg[1:]) / seg[:-1], axis=0)  # (3,)
    P_new = P.at[:4].set(path[-1])
    new = _params_from_skeleton(P_new, params)
    # The lateral points follow the kinematics of the new median with their old coronal
    # angles; their lengths get the compensation.
    changes = {k: getattr(params, k) for k in _LAT_ANG}
    for s, pair in SEGMENT_LATERALS.items():
        for idx in pair:
            changes[f"l{idx}"] = getattr(params, f"l{idx}") * factor[s - 1]
    stepped = jnp.zeros(10, dtype=bool).at[:4].set(hit)
    return _select(jnp.any(hit), _with(new, **changes), params), stepped


# ---------------------------------------------------------------------- pass 1: laterals
def _lateral_geometry(params: ShapeParams):
    P = skeleton(params)
    normals = _frame_normals(median_directions(params))
    m = P[_LAT_PARENT]
    n = normals[_LAT_PARENT - 1]
    lengths = jnp.stack([getattr(params, k) for k in _LAT_LEN])
    angles = jnp.stack([getattr(params, k) for k in _LAT_ANG])
    return P, m, n, lengths, angles


def _lateral_point(m, n, lengths, angles):
    side = jnp.asarray(_LAT_SIDE)
    zhat = jnp.array([0.0, 0.0, 1.0])
    d = (side * jnp.cos(angles))[:, None] * zhat + jnp.sin(angles)[:, None] * n
    return m + lengths[:, None] * d


def _lateral_pass(params: ShapeParams, virt: Palate):
    """Turn penetrating lateral points in their coronal planes (sphere, then teeth)."""
    _, m, n, lengths, angles = _lateral_geometry(params)
    side = jnp.asarray(_LAT_SIDE)
    # Sphere: s g_z cos(c) + (g . n) sin(c) = (r^2 - |g|^2 - l^2) / (2 l).
    pts = _lateral_point(m, n, lengths, angles)
    g = m - virt.center
    A = side * g[:, 2]
    B = jnp.sum(g * n, -1)
    R = _safe_norm(jnp.stack([A, B], -1))
    C = (virt.radius**2 - jnp.sum(g * g, -1) - lengths**2) / (2.0 * lengths)
    phi = jnp.arctan2(B, A)
    half = _safe_acos(C / R)
    hit_s = virt.sphere_excess(pts) > 0
    angles = angles + jnp.where(hit_s, _nearest(angles, phi + half, phi - half), 0.0)
    ok_s = (jnp.abs(C / R) <= 1.0) | ~hit_s
    # Teeth: depth(c) = D - l sin(c) (n . n_teeth) with D the depth of the median point.
    pts = _lateral_point(m, n, lengths, angles)
    nt = virt.teeth_normal
    D = -((m - virt.teeth_origin) @ nt)
    a = n @ nt
    v = D / (lengths * jnp.where(jnp.abs(a) > 1e-12, a, 1e-12))
    base = _safe_asin(v)
    hit_t = virt.teeth_excess(pts) > 0
    angles = angles + jnp.where(hit_t, _nearest(angles, base, jnp.pi - base), 0.0)
    ok_t = (jnp.abs(v) <= 1.0) | ~hit_t
    new = _with(params, **{k: angles[i] for i, k in enumerate(_LAT_ANG)})
    turned = jnp.zeros(10, dtype=bool).at[4:].set(hit_s | hit_t)
    return _select(jnp.any(hit_s | hit_t), new, params), ok_s & ok_t, turned


# ---------------------------------------------------------------------- pass 1: driver
class SkeletonCorrection(eqx.Module):
    """Result of pass 1 (:func:`correct_skeleton`).

    Attributes
    ----------
    params : ShapeParams
        Corrected parameters (the input where nothing penetrated).
    points : (10, 3) array, mm
        Skeleton of :attr:`params`.
    excess_mm : (10,) array, mm
        How far each corrected point lies outside the virtual palate (<= 0 inside).
    moved : (10,) bool array
        Points that penetrated the virtual palate before the correction.
    turned : (10,) bool array
        Points turned about their pivot onto the dome (median) or in their coronal plane
        (lateral); every skeleton length is invariant under these turns.
    stepped : (10,) bool array
        Median points stepped back along the teeth normal; the segments they end change
        length, compensated in the lateral lengths.
    ok : bool array
        Every corrected point is inside the virtual palate (within 1e-9 mm) and every turn
        could reach the boundary.  False is a value, never an exception, so this works under
        ``jit``; :func:`avoid_penetration` raises on it outside ``jit``.
    root_inside : bool array
        The root ``vl[3]``, the fixed base of pass 1, lies inside the virtual palate.
    """

    params: ShapeParams
    points: Any
    excess_mm: Any
    moved: Any
    turned: Any
    stepped: Any
    ok: Any
    root_inside: Any


def _excess(virt: Palate, P):
    if virt.kind == "outline":
        return virt.excess(P)
    return jnp.maximum(virt.sphere_excess(P), virt.teeth_excess(P))


def _point_excess(virt: Palate, virt_lat: Palate, P):
    """Excess of the median points over ``virt`` and of the lateral points over ``virt_lat``."""
    return jnp.concatenate([_excess(virt, P[:4]), _excess(virt_lat, P[4:])])


def _correct_single(params: ShapeParams, palate: Palate, margin, step,
                    lateral_margin=None) -> SkeletonCorrection:
    virt = palate.virtual(margin)
    virt_lat = virt if lateral_margin is None else palate.virtual(lateral_margin)
    P0 = skeleton(params)
    before = _point_excess(virt, virt_lat, P0)
    feasible = jnp.array(True)
    turned = stepped = jnp.zeros(10, dtype=bool)
    for _ in range(PASS1_SWEEPS):
        if virt.kind == "outline":  # static: the kind is part of the pytree structure
            params, ok1, t1 = _median_boundary_pass(params, virt)
            s1 = jnp.zeros(10, dtype=bool)  # the incisor is part of the outline
            params, ok2, t2 = _lateral_boundary_pass(params, virt_lat)
        else:
            params, ok1, t1 = _median_sphere_pass(params, virt)
            params, s1 = _median_teeth_pass(params, virt, step)
            params, ok2, t2 = _lateral_pass(params, virt_lat)
        feasible &= ok1 & jnp.all(ok2)
        turned |= t1 | t2
        stepped |= s1
    P = skeleton(params)
    after = _point_excess(virt, virt_lat, P)
    root_inside = before[3] <= 0
    ok = jnp.all(after <= INSIDE_TOL_MM) & root_inside & feasible
    return SkeletonCorrection(params, P, after, before > 0, turned, stepped, ok, root_inside)


@jax.jit
def _correct_jit(params, palate, margin, step, lateral_margin):
    if jnp.ndim(params.l1) == 0:
        return _correct_single(params, palate, margin, step, lateral_margin)
    return jax.vmap(_correct_single, in_axes=(0, None, None, None, None))(
        params, palate, margin, step, lateral_margin)


def correct_skeleton(params: ShapeParams, palate: Palate, *, margin: float | None = None,
                     teeth_step_mm: float = TEETH_STEP_MM,
                     lateral_margin: float | None = None) -> SkeletonCorrection:
    """Pass 1 with its diagnostics: keep the skeleton inside the virtual palate.

    Parameters
    ----------
    params : ShapeParams
        Shape parameters, scalar or batched (one leading axis).
    palate : Palate
        The true palate; the skeleton is kept inside ``palate.virtual(margin)``.
    margin : float, optional
        Shrink of the virtual palate, mm (default ``palate.margin``).
    teeth_step_mm : float
        Step of the teeth correction along the plane normal, mm.
    lateral_margin : float, optional
        Margin of the lateral points, mm (default ``margin``): a speaker's lateral points lie
        closer to the palate than its median points in its own shapes (the lateral edges
        carry less field), see :func:`jtongue.animation.animate`.

    Returns
    -------
    SkeletonCorrection
        Corrected parameters, points, remaining excess and flags.  Jittable (``margin`` and
        ``teeth_step_mm`` may be traced).
    """
    m = jnp.asarray(palate.margin if margin is None else margin, dtype=float)
    lat = m if lateral_margin is None else jnp.asarray(lateral_margin, dtype=float)
    return _correct_jit(params, palate, m, jnp.asarray(teeth_step_mm, dtype=float), lat)


def _is_traced(*values) -> bool:
    return any(isinstance(leaf, jax.core.Tracer) for v in values for leaf in jax.tree.leaves(v))


def avoid_penetration(params: ShapeParams, palate: Palate, *, margin: float | None = None,
                      teeth_step_mm: float = TEETH_STEP_MM) -> ShapeParams:
    """Pass 1 of the paper's penetration avoidance: parameters whose skeleton is inside.

    Penetrating median vertices are turned about their neighbour towards the root onto the
    virtual dome (all median lengths invariant), vertices in front of the virtual teeth plane
    step back along its normal with the coronal compensation ``ratio = (old - new) / old``, and
    lateral vertices turn in their coronal planes.  See the module docstring for the rules.

    Parameters
    ----------
    params : ShapeParams
        Shape parameters, scalar or batched.
    palate : Palate
        The true palate; the skeleton is kept inside ``palate.virtual(margin)``.
    margin : float, optional
        Shrink of the virtual palate, mm (default ``palate.margin``; see
        :func:`surface_margin` for tongues of another thickness).
    teeth_step_mm : float
        Step of the teeth correction along the plane normal, mm (paper §5.1.2).

    Returns
    -------
    ShapeParams
        Corrected parameters; bit-for-bit the input where nothing penetrates.  Where a point
        cannot be brought inside (the root, which pass 1 never moves, lies outside the
        *virtual* palate; or a segment is too short to reach the dome from its pivot) it is
        left at the closest approach the turns allow, and pass 2 handles the surface there;
        :func:`correct_skeleton` reports this as ``ok = False``.

    Raises
    ------
    InputError
        Outside ``jit`` only: when the tongue root lies outside the *true* palate
        (:meth:`Palate.check_tongue`), or ``teeth_step_mm`` is not positive.
    """
    if not _is_traced(params, palate, margin, teeth_step_mm):
        if jnp.ndim(params.l1) == 0:
            palate.check_tongue(params)
        if not float(teeth_step_mm) > 0:
            raise InputError(f"teeth_step_mm must be > 0 mm, got {teeth_step_mm}")
    return correct_skeleton(params, palate, margin=margin, teeth_step_mm=teeth_step_mm).params


# ---------------------------------------------------------------------- smooth penalty
def _soft_hinge(x, s):
    """C1 hinge: 0 for x <= 0, x^2 / (2 s) up to s, then x - s / 2 (mm)."""
    xp = jnp.maximum(x, 0.0)
    return jnp.where(xp < s, xp * xp / (2.0 * s), xp - 0.5 * s)


def _gate(x, width):
    """C1 smooth step: 1 for x >= 0, 0 for x <= -2 width (full strength on the boundary)."""
    sc = jnp.clip(x / width + 1.0, -1.0, 1.0)
    return 0.5 + 0.75 * sc - 0.25 * sc**3


def _residuals_single(params, palate, margin, softness, gate):
    virt = palate.virtual(margin)
    P = skeleton(params)
    if virt.kind == "outline":
        sd, _, over = _outline_query(virt.outline, P[:, :2])
        ex = sd + lateral_drop(P[:, 2], virt.lateral_radius) + virt.floor_drop
        # full strength where the outline bounds the point, off 2 gate_mm beyond its ends
        bounded = _soft_hinge(ex, softness) * _gate(-over, gate)
        return jnp.concatenate([bounded, jnp.zeros_like(bounded)])
    d = _safe_norm(P - virt.center)
    up = _gate(P[:, 1] - (virt.center[1] - virt.floor_drop), gate)
    sphere = up * _soft_hinge(d - virt.radius, softness)
    rel = P - virt.teeth_origin
    depth = -(rel @ virt.teeth_normal)
    along = rel @ virt.teeth_up
    z = jnp.sqrt(P[:, 2] ** 2 + 1e-12)
    within = (_gate(along, gate) * _gate(virt.teeth_height - along, gate)
              * _gate(virt.teeth_half_width - z, gate))
    teeth = within * _soft_hinge(depth, softness)
    return jnp.concatenate([sphere, teeth])


@jax.jit
def _residuals_jit(params, palate, margin, softness, gate):
    if jnp.ndim(params.l1) == 0:
        return _residuals_single(params, palate, margin, softness, gate)
    fn = jax.vmap(_residuals_single, in_axes=(0, None, None, None, None))
    return fn(params, palate, margin, softness, gate)


def penetration_residuals(params: ShapeParams, palate: Palate, *, margin: float | None = None,
                          softness_mm: float = 0.5, gate_mm: float = 1.0) -> jnp.ndarray:
    """Smooth penetration depths of the skeleton into the virtual palate, for least squares.

    Parameters
    ----------
    params : ShapeParams
        Scalar (or batched) shape parameters.
    palate : Palate
        The true palate; the residuals measure ``palate.virtual(margin)``.
    margin : float, optional
        Shrink of the virtual palate, mm (default ``palate.margin``).
    softness_mm : float
        Width of the C1 hinge that replaces ``max(depth, 0)``, mm: the residual is 0 inside,
        ``depth^2 / (2 s)`` up to ``s`` outside, ``depth - s / 2`` beyond.
    gate_mm : float
        Width of the C1 steps that switch the dome on above its rim and the teeth on within
        the strip's extent, mm: full strength inside the extent, zero ``2 gate_mm`` outside.

    Returns
    -------
    (20,) array, mm
        Ten dome residuals (points ``vl[0..9]``) then ten teeth residuals; batched parameters
        give a leading batch axis.  An outline palate gives ten residuals of its one boundary
        (the gate acting beyond the outline's ends) then ten zeros, so that the length does
        not depend on the kind.  Jittable, with finite gradients everywhere
        (add ``w * penetration_residuals(...)`` to a residual vector).
    """
    m = palate.margin if margin is None else margin
    return _residuals_jit(params, palate, jnp.asarray(m, dtype=float),
                          jnp.asarray(softness_mm, dtype=float), jnp.asarray(gate_mm, dtype=float))


def penetration_penalty(params: ShapeParams, palate: Palate, *, margin: float | None = None,
                        softness_mm: float = 0.5, gate_mm: float = 1.0) -> jnp.ndarray:
    """Sum of squares of :func:`penetration_residuals`, mm^2 (a scalar, or one per batch item)."""
    r = penetration_residuals(params, palate, margin=margin, softness_mm=softness_mm,
                              gate_mm=gate_mm)
    return jnp.sum(r * r, axis=-1)


# ---------------------------------------------------------------------- pass 2
_drop_slope = jax.vmap(jax.grad(lateral_drop), in_axes=(0, None))


def _project_points_outline(points, palate: Palate):
    p = points
    for _ in range(PROJECTION_STEPS):
        sd, normal, over = _outline_query(palate.outline, p[:, :2])
        ex = sd + lateral_drop(p[:, 2], palate.lateral_radius) + palate.floor_drop
        # Newton on the excess along its gradient (normal, d'(z)): exact in the plane for a
        # foot inside a segment, converging from outside on the convex vault profile.
        g = jnp.concatenate([normal, _drop_slope(p[:, 2], palate.lateral_radius)[:, None]], -1)
        move = (ex / jnp.sum(g * g, -1))[:, None] * g
        p = jnp.where(((over <= 0) & (ex > 0))[:, None], p - move, p)
    return p


def _project_points(points, palate: Palate):
    if palate.kind == "outline":
        return _project_points_outline(points, palate)
    p = points
    for _ in range(2):  # a teeth move can, in principle, leave the dome again: repeat once
        rel = p - palate.center
        d = _safe_norm(rel)
        out = palate.sphere_excess(p) > 0
        p = jnp.where(out[:, None], palate.center + rel * (palate.radius / d)[:, None], p)
        depth = palate.teeth_excess(p)
        p = jnp.where((depth > 0)[:, None], p + jnp.maximum(depth, 0.0)[:, None]
                      * palate.teeth_normal, p)
    return p


@jax.jit
def project_points(points: Any, palate: Palate) -> jnp.ndarray:
    """Pass 2 on raw points: project those outside ``palate`` onto it.

    Parameters
    ----------
    points : (N, 3) array, mm
    palate : Palate
        The true palate (not the virtual one).

    Returns
    -------
    (N, 3) array, mm
        Points outside the dome moved radially onto it, points through the teeth strip moved
        along :attr:`Palate.teeth_normal` onto its plane; the others unchanged.  Outline
        palate: points outside moved onto the boundary by Newton steps along the gradient of
        :meth:`Palate.excess` (in the plane: along the outline's normal at the foot).
    """
    return _project_points(jnp.asarray(points, dtype=float), palate)


@jax.jit
def _project_with_excess(points, palate: Palate):
    return _project_points(points, palate), _excess(palate, points)


def project_into(mesh: Mesh, palate: Palate) -> Mesh:
    """Pass 2 of the paper: the mesh with its vertices outside ``palate`` projected onto it.

    Parameters
    ----------
    mesh : Mesh
        Tongue surface (after pass 1, only a few vertices are expected outside).
    palate : Palate
        The true palate.

    Returns
    -------
    Mesh
        Same faces; ``info["projected_vertices"]`` counts the moved vertices and
        ``info["max_penetration_mm"]`` is the deepest penetration before the projection.  The
        work is :func:`project_points` (jitted; vertices padded to power-of-two counts so that
        meshes of similar size share one compile).
    """
    v = mesh.vertices
    n = len(v)
    buf = np.empty((bucket(n, 4096), 3))
    buf[:n] = v
    buf[n:] = v[0] if n else 0.0
    out, excess = _project_with_excess(jnp.asarray(buf), palate)
    out, excess = np.asarray(out)[:n], np.asarray(excess)[:n]
    info = dict(mesh.info)
    info.update(
        projected_vertices=int(np.count_nonzero(excess > 0)),
        max_penetration_mm=float(max(excess.max(initial=-np.inf), 0.0)),
    )
    return Mesh(out, mesh.faces, info)
