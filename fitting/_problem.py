"""The fit's problem: the solver's data for a contour, and its residuals.

The loss is two-sided, so the skeleton cannot cheat by growing past the target:

* target -> model: signed distance of every target point to the model's dorsal outline,
  weighted by the point's share of the arc length (uneven spacing does not bias);
* model -> target: signed distance of every model outline point to the (spline-interpolated)
  target, for the model points that fall within the target's extent (a smooth mask, so a
  target without a tip does not pull on the model's tip);
* a weak prior towards the neutral tongue on the free lengths, angles and thickness (what the
  contour cannot see stays neutral), and
* when a palate is given, a smooth penalty on model outline points outside it.

The solver works on scaled, unconstrained variables: logarithms of the positive fields, so the
lengths stay positive by construction, divided by a typical scale so that one unit is a
comparable change everywhere.
"""

# jaxtyping shapes ("*b n 2") are not Python expressions: pyflakes reads them as broken
# forward annotations
# ruff: noqa: F722

from __future__ import annotations

import dataclasses
import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from jtongue import InputError
from jtongue._padding import bucket
from jtongue.geometry import Palate
from jtongue.geometry._outline import N_RAYS, _lift, outline_points, polyline_signed_distance
from jtongue.model import (
    DEFAULT_TOPOLOGY,
    FIELDS,
    MIDSAGITTAL_TOPOLOGY,
    POSITIVE_FIELDS,
    ShapeParams,
    Topology,
    field_and_gradient_from_skeleton,
    host_vector,
    skeleton,
)

from ._contour import Contour, extend_ends
from ._init import tip_reached
from ._settings import (
    _PRIOR_SIGMA,
    _PROJECTION_EXIT_MM,
    _PROJECTION_STEPS,
    _SCALE,
    END_ZONE_MM,
    EXTENT_SOFTNESS_MM,
    PALATE_SOFTNESS_MM,
    PALATE_WEIGHT,
    PRIOR_WEIGHT,
    check_tip,
)


def padded_length(n: int) -> int:
    """The padded length of a target or polyline of ``n`` points (a power of two, >= 128)."""
    # Padded sizes are powers of two, so typical tracings (up to 128 points over up to about
    # 115 mm of arc) share one compiled solver.
    return bucket(n, 128)


def fit_polyline(contour: Contour) -> tuple[np.ndarray, np.ndarray]:
    """The target as the fit measures model points against it: ``(C, D)``.

    ``C`` is the contour's dense spline (:attr:`Contour.dense`, about 0.5 mm spacing; a chord of
    length L deviates from the spline by L^2 / 8R, well under a micrometre on average, which
    keeps noiseless fits exact to 1e-3 mm), ``D`` is ``C`` with its straight continuations of
    :data:`END_ZONE_MM` (:func:`extend_ends`).
    """
    C = contour.dense
    return C, extend_ends(C, END_ZONE_MM)


class _Problem(eqx.Module):
    """Everything the residual function needs besides the solver variable (all arrays).

    Shapes are those of one fit (``*b``: the leading axes of stacked problems); ``p`` is the
    number of free fields, ``n`` the padded target length, ``m`` the padded polyline's.
    """

    base: Float[Array, "*b 23"]  # full parameter vector, fixed fields
    z0: Float[Array, "*b p"]  # transformed initial values of the free fields
    base_alt: Float[Array, "*b 23"]  # a second starting pose (the fit starts from the better)
    z0_alt: Float[Array, "*b p"]
    z_neutral: Float[Array, "*b p"]  # transformed neutral values
    target: Float[Array, "*b n 2"]
    target_w: Float[Array, "*b n"]  # arc weights, 0 = padding
    dense: Float[Array, "*b m 2"]
    dense_mask: Bool[Array, "*b m-1"]  # valid segments
    ends: Float[Array, "*b 4 2"]  # root point, root tangent (inwards), tip point, tip tangent
    end_segments: Float[Array, "*b 2"]  # foot parameters within END_ZONE_MM of root / tip
    tip_free: Float[Array, "*b"]  # 1.0: the target lacks the tip, the model's tip is not pulled
    prior_weight: Float[Array, "*b"]  # weight of the prior towards the neutral tongue
    #: The palate itself, every field (float64 NumPy leaves, stacked like the rest), or None:
    #: no palate (the program then has no palate inputs at all).
    palate: Palate | None


class _Spec(eqx.Module):
    """Static description of the free fields (hashable: part of the compiled function)."""

    free_idx: tuple[int, ...] = eqx.field(static=True)
    is_log: tuple[bool, ...] = eqx.field(static=True)
    scale: tuple[float, ...] = eqx.field(static=True)
    prior: tuple[float, ...] = eqx.field(static=True)
    #: The skeleton stays mirror-symmetric about z = 0 throughout the fit, so the field in the
    #: midsagittal plane is computed from one of every mirrored pair of primitives.
    symmetric: bool = eqx.field(static=True, default=False)
    #: A palate is given: the residuals hold its penetration penalty (without one, the program
    #: has neither those 76 residuals nor their Jacobian rows).
    palate: bool = eqx.field(static=True, default=False)

    @property
    def topology(self):
        return MIDSAGITTAL_TOPOLOGY if self.symmetric else DEFAULT_TOPOLOGY


#: Fields whose fitting (or whose unequal fixed values) makes the skeleton asymmetric.
_LATERAL_FIELDS = ("z0", *(f"l{i}" for i in range(4, 10)), *(f"c{i}" for i in range(4, 10)))


def is_symmetric(params: ShapeParams) -> bool:
    """Whether the skeleton of ``params`` is mirror-symmetric about the midsagittal plane.

    True when ``z0 = 0`` and the right and left lateral lengths and coronal angles are equal
    (``l4 = l5``, ``c4 = c5`` and so on).
    """
    v = dict(zip(FIELDS, host_vector(params), strict=True))
    return (v["z0"] == 0.0 and all(v[f"{k}{i}"] == v[f"{k}{i + 1}"]
                                   for k in ("l", "c") for i in (4, 6, 8)))


def _spec(free: tuple[str, ...], symmetric: bool = False, palate: bool = False) -> _Spec:
    """``symmetric``: the fixed fields give a symmetric skeleton (:func:`is_symmetric`); the
    fit then keeps it symmetric unless ``free`` holds a lateral field or ``z0``.  ``palate``:
    the fit keeps the outline inside a palate."""
    return _Spec(
        free_idx=tuple(FIELDS.index(k) for k in free),
        is_log=tuple(k in POSITIVE_FIELDS for k in free),
        scale=tuple(_SCALE[k] for k in free),
        prior=tuple(0.0 if math.isinf(_PRIOR_SIGMA[k]) else 1.0 / _PRIOR_SIGMA[k] for k in free),
        symmetric=bool(symmetric) and not set(free) & set(_LATERAL_FIELDS),
        palate=bool(palate),
    )


def _transform(spec: _Spec, vec: np.ndarray) -> np.ndarray:
    vals = np.asarray(vec)[..., list(spec.free_idx)]
    return np.where(spec.is_log, np.log(np.maximum(vals, 1e-300)), vals)


def _vector(spec: _Spec, prob: _Problem, u: jnp.ndarray) -> jnp.ndarray:
    z = prob.z0 + jnp.asarray(spec.scale) * u
    vals = jnp.where(jnp.asarray(spec.is_log), jnp.exp(z), z)
    return prob.base.at[jnp.asarray(spec.free_idx)].set(vals)


def host_palate(palate: Palate | None) -> Palate | None:
    """``palate`` with float64 NumPy leaves (every field kept), as the problems hold it.

    Converted once per fit call: the problems built from it then need no device transfers.
    """
    if palate is None:
        return None
    if not isinstance(palate, Palate):
        raise InputError(f"palate must be a jtongue.Palate, got {type(palate).__name__}")
    return jax.tree_util.tree_map(lambda x: np.asarray(x, dtype=np.float64), palate)


def _palate_excess(pal: Palate, pts2: jnp.ndarray) -> jnp.ndarray:
    """Largest penetration (mm, <= 0 inside) of midsagittal points into dome or teeth.

    As :meth:`Palate.sphere_excess` and :meth:`Palate.teeth_excess` in z = 0 (so within the
    strip's half width), with a finite value (-1e3) outside either bound, which keeps the
    penalty's derivatives finite.  The palate is the one given: its ``margin`` only says how
    far :meth:`Palate.virtual` shrinks it, and is not applied here.  Either kind of palate
    (:meth:`Palate.midsagittal_excess`).
    """
    return pal.midsagittal_excess(pts2)


def _surface_distance(P, rho, V0, pts2, steps: int = _PROJECTION_STEPS,
                      topo: Topology = DEFAULT_TOPOLOGY):
    """Distance (mm) of midsagittal points to the surface, by Newton projection in z = 0.

    Newton's method runs on the effective distance ``h = rho / f - rho / V0`` (exactly the
    distance next to a flat part of the skeleton or a point charge, where Newton on ``f`` itself
    would overshoot far from the surface), with every step at most twice ``|h|`` long.
    Returns the distances and the final ``|h|`` (mm) per point: not converged where it is
    above :data:`PROJECTION_TOL_MM`.
    """
    def h_and_grad(x):
        f, g = field_and_gradient_from_skeleton(P, rho, _lift(x), topo)
        f = jnp.maximum(f, 1e-300)
        return rho / f - rho / V0, (-rho / (f * f))[:, None] * g[:, :2]

    def body(carry):
        x, _, _, i = carry
        h, gh = h_and_grad(x)
        dx = (h / jnp.maximum(jnp.sum(gh * gh, -1), 1e-300))[:, None] * gh
        length = jnp.sqrt(jnp.sum(dx * dx, -1))
        dx = dx * jnp.minimum(1.0, 2.0 * jnp.abs(h) / jnp.maximum(length, 1e-300))[:, None]
        return x - dx, x, h, i + 1

    def more(carry):
        _, _, h, i = carry
        return (i == 0) | ((i <= steps) & (jnp.max(jnp.abs(h)) > _PROJECTION_EXIT_MM))

    # Up to ``steps`` updates, each pass evaluating h at the current iterate (one copy of the
    # field kernel in the program); the loop ends early once every point is on the surface to
    # _PROJECTION_EXIT_MM, typically after 4 or 5 passes instead of 11.
    h0 = jnp.zeros(pts2.shape[0], pts2.dtype)
    _, x, h, _ = jax.lax.while_loop(more, body, (pts2, pts2, h0, jnp.asarray(0)))
    return jnp.linalg.norm(x - pts2, axis=-1), jnp.abs(h)


def _pieces(u, spec: _Spec, prob: _Problem):
    return _pieces_of(ShapeParams.from_vector(_vector(spec, prob, u)), spec, prob)


def _pieces_of(params: ShapeParams, spec: _Spec, prob: _Problem):
    """The fit's pieces for ``params``: the parameters, the model's dorsal outline, the target
    and model distances, the extent mask and the ray residuals."""
    # The skeleton and thickness as computed arrays: without the barrier XLA recomputes the
    # skeleton's trigonometry inside every fused consumer (a program several times larger).
    P, rho, V0 = jax.lax.optimization_barrier((skeleton(params), params.rho, params.V0))
    topo = spec.topology
    # target -> model: the effective distance rho/f - rho/V0, zero exactly on the surface and
    # equal to the Euclidean distance next to a flat part of the skeleton or a cap (the field
    # at the targets comes from the same kernel as the outline rays' last step)
    outline, ray_res, f_t = outline_points(P, rho, V0, topo, extra=_lift(prob.target))
    d_t = rho / f_t - rho / V0
    # model -> target, within the target's extent
    d_m, foot = polyline_signed_distance(outline, prob.dense, prob.dense_mask)
    root, root_t, tip, tip_t = prob.ends
    # Beyond an end of the target a model point's foot is that end; how far beyond is its
    # offset along the end tangent.  The half-plane test is only meaningful next to the end,
    # so it applies to points whose foot lies within the end's first few mm.
    over_root = -((outline - root) @ root_t)
    over_tip = (outline - tip) @ tip_t
    s = EXTENT_SOFTNESS_MM
    beyond_tip = jnp.where(foot > prob.end_segments[1], jax.nn.sigmoid(-over_tip / s), 1.0)
    inside = (jnp.where(foot < prob.end_segments[0], jax.nn.sigmoid(-over_root / s), 1.0)
              * (prob.tip_free * beyond_tip + (1.0 - prob.tip_free)))
    return params, outline, d_t, d_m, inside, ray_res


def data_residuals(prob: _Problem, d_t, d_m, inside):
    """The two-sided data residuals: target -> model weighted by arc length, model -> target
    within the target's extent (each part's squares sum to its mean squared distance)."""
    wt = prob.target_w / jnp.sum(prob.target_w)
    wm = inside / jnp.maximum(jnp.sum(inside), 1.0)
    return d_t * jnp.sqrt(wt), d_m * jnp.sqrt(wm)


def palate_residuals(prob: _Problem, outline):
    """The smooth penalty on outline points outside the palate (zero well inside)."""
    ex = _palate_excess(prob.palate, outline)
    pen = PALATE_SOFTNESS_MM * jax.nn.softplus(ex / PALATE_SOFTNESS_MM)
    return PALATE_WEIGHT * pen / math.sqrt(N_RAYS)


def _residuals_and_pieces(u, args):
    """The fit's residual vector and, as the solver's aux, the pieces the result reports
    (outline, target and model distances, extent mask, ray residuals)."""
    spec, prob = args
    params, outline, d_t, d_m, inside, ray_res = _pieces(u, spec, prob)
    r_t, r_m = data_residuals(prob, d_t, d_m, inside)
    z = prob.z0 + jnp.asarray(spec.scale) * u
    r_prior = (prob.prior_weight * jnp.asarray(spec.prior) * (z - prob.z_neutral)
               / jnp.asarray(spec.scale) * 0.3)
    parts = [r_t, r_m, r_prior]
    if spec.palate:
        parts.append(palate_residuals(prob, outline))
    return jnp.concatenate(parts), (outline, d_t, d_m, inside, ray_res)


def _residuals(u, args):
    return _residuals_and_pieces(u, args)[0]


def tip_is_visible(contour: Contour) -> bool:
    """Whether the contour's anterior end wraps round the tip (X-ray/MRI tracings, drawings).

    A contour that reaches the tip turns downwards over its last ~15 mm (the blade curls down to
    the tip); an ultrasound contour usually stops on the blade, still running forwards.
    """
    return tip_reached(contour.dense)


def _problem(contour: Contour, init: ShapeParams, spec: _Spec, palate: Palate | None,
             n_target: int, n_dense: int, tip: str = "auto",
             prior_weight: float = PRIOR_WEIGHT, alt: ShapeParams | None = None,
             polyline: tuple[np.ndarray, np.ndarray] | None = None) -> _Problem:
    """The solver's data for one contour (see :func:`_problems`)."""
    stacked = _problems([contour], [init], spec, palate, n_target, n_dense, [tip],
                        prior_weight, [alt], None if polyline is None else [polyline])
    return jax.tree_util.tree_map(lambda x: x[0], stacked)


def _problems(contours: list, inits: list, spec: _Spec, palate: Palate | None,
              n_target: int, n_dense: int, tips: list, prior_weight: float = PRIOR_WEIGHT,
              alts: list | None = None, polylines: list | None = None) -> _Problem:
    """The solver's data for contours fitted from poses ``inits`` (second poses ``alts``,
    None: the same), stacked along a leading axis: targets padded to ``n_target`` points,
    the polylines :func:`fit_polyline` to ``n_dense``."""
    B = len(contours)
    if polylines is None:
        polylines = [fit_polyline(c) for c in contours]
    target = np.empty((B, n_target, 2))
    tw = np.zeros((B, n_target))
    dense = np.empty((B, n_dense, 2))
    dmask = np.zeros((B, n_dense - 1), dtype=bool)
    for b, (c, (_, D)) in enumerate(zip(contours, polylines, strict=True)):
        T = c.points
        target[b, : len(T)] = T
        target[b, len(T):] = T[-1]
        tw[b, : len(T)] = c.weights
        dense[b, : len(D)] = D
        dense[b, len(D):] = D[-1]
        dmask[b, : len(D) - 1] = True
    # the target's ends and end tangents, and the foot parameters (in segments of D) of the
    # zones around its true ends
    Cs = [C for C, _ in polylines]
    ends = np.array([[C[0], C[1] - C[0], C[-1], C[-1] - C[-2]] for C in Cs])  # (B, 4, 2)
    for j in (1, 3):
        ends[:, j] /= np.sqrt(ends[:, j, 0] ** 2 + ends[:, j, 1] ** 2)[:, None]
    lengths = np.array([[len(C), len(D)] for C, D in polylines])
    chords = np.concatenate([np.diff(C, axis=0) for C in Cs])
    first = np.concatenate([[0], np.cumsum(lengths[:-1, 0] - 1)])
    seg = np.add.reduceat(np.sqrt(chords[:, 0] ** 2 + chords[:, 1] ** 2), first) / (
        lengths[:, 0] - 1)
    head = (lengths[:, 1] - lengths[:, 0]) // 2
    zone = END_ZONE_MM / seg
    end_segments = np.stack([head + zone, head + lengths[:, 0] - 1 - zone], axis=1)
    vec = np.array([host_vector(p) for p in inits])
    vec_alt = vec.copy()
    if alts is not None:
        for b, a in enumerate(alts):
            if a is not None:
                vec_alt[b] = host_vector(a)
    # NumPy leaves: the compiled program takes them as they are (no per-array device dispatch)
    return _new_problem(
        base=vec, z0=_transform(spec, vec), base_alt=vec_alt, z0_alt=_transform(spec, vec_alt),
        z_neutral=np.repeat(_neutral_z(spec)[None], B, axis=0),
        target=target, target_w=tw, dense=dense, dense_mask=dmask, ends=ends,
        end_segments=end_segments,
        tip_free=np.array([0.0 if tip_visible(c, t) else 1.0
                           for c, t in zip(contours, tips, strict=True)]),
        prior_weight=np.full(B, float(prior_weight)),
        palate=None if palate is None else jax.tree_util.tree_map(
            lambda x: np.repeat(np.asarray(x, dtype=np.float64)[None], B, axis=0), palate),
    )


#: The neutral tongue's parameter vector (the prior's centre).
_NEUTRAL_VECTOR = host_vector(ShapeParams.default())


@functools.lru_cache(maxsize=64)
def _neutral_z(spec: _Spec) -> np.ndarray:
    """The prior's centre in the solver variables of ``spec`` (read-only)."""
    z = _transform(spec, _NEUTRAL_VECTOR).astype(np.float64)
    z.flags.writeable = False
    return z


#: The array fields of :class:`_Problem`, in pytree order (the palate, last, is a subtree).
_ARRAY_FIELDS = tuple(f.name for f in dataclasses.fields(_Problem) if f.name != "palate")


@functools.lru_cache(maxsize=8)
def _problem_treedef(palate_def):
    """The pytree structure of a :class:`_Problem` whose palate has structure ``palate_def``
    (None: no palate)."""
    palate = (None if palate_def is None else
              jax.tree_util.tree_unflatten(palate_def, [np.zeros(0)] * palate_def.num_leaves))
    return jax.tree_util.tree_structure(
        _Problem(**{k: np.zeros(0) for k in _ARRAY_FIELDS}, palate=palate))


def _new_problem(palate: Palate | None, **arrays) -> _Problem:
    """A :class:`_Problem` from its arrays, by unflattening the pytree: the same frozen module as
    equinox's ``__init__`` (which has no converters or checks here) in a tenth of the time."""
    leaves, palate_def = ([], None) if palate is None else jax.tree_util.tree_flatten(palate)
    return jax.tree_util.tree_unflatten(_problem_treedef(palate_def),
                                        [arrays[k] for k in _ARRAY_FIELDS] + leaves)


def tip_visible(contour: Contour, tip: str) -> bool:
    """Whether a fit with tip mode ``tip`` holds the model's tip at the contour's end."""
    check_tip(tip)
    return tip_is_visible(contour) if tip == "auto" else tip == "visible"


def fits_thickness(free: tuple[str, ...]) -> bool:
    """Whether a fit of the fields ``free`` moves the thickness (so the initial pose refines
    it)."""
    return "V0" in free or "rho" in free


