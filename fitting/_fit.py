"""Fitting shape parameters to a measured midsagittal contour (optimistix least squares).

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

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jtongue import InputError
from jtongue.geometry import Palate
from jtongue.model import (
    DEFAULT_TOPOLOGY,
    FIELDS,
    MIDSAGITTAL_TOPOLOGY,
    POSITIVE_FIELDS,
    ShapeParams,
    Topology,
    field_and_gradient_from_skeleton,
    field_from_skeleton_compact,
    host_params,
    host_vector,
    skeleton,
)

from ._contour import Contour, extend_ends, prepare_contour, prepare_contours
from ._init import initial_candidates, initial_candidates_batch, initial_params, tip_reached
from ._outline import N_RAYS, RAY_TOL_MM, outline_points, polyline_signed_distance

#: Fields a fit moves by default: tip position, median lengths and angles, thickness.
#: Those are what a midsagittal contour determines (see docs/fitting.md: identifiability).
DEFAULT_FREE: tuple[str, ...] = ("x0", "y0", "l1", "l2", "l3", "a1", "a2", "a3", "V0")

#: Typical scale of each field in solver units (log-units for positive fields).
_SCALE = {**{k: 10.0 for k in ("x0", "y0", "z0")}, **{k: 0.3 for k in POSITIVE_FIELDS},
          **{f"a{i}": 0.3 for i in (1, 2, 3)}, **{f"c{i}": 0.3 for i in range(4, 10)}}
#: Prior: weight per unit of (scaled) deviation from the neutral tongue; none on the position.
PRIOR_WEIGHT = 0.01
_PRIOR_SIGMA = {**{k: math.inf for k in ("x0", "y0", "z0")}, **{k: 0.5 for k in POSITIVE_FIELDS},
                **{f"a{i}": 1.0 for i in (1, 2, 3)}, **{f"c{i}": 1.0 for i in range(4, 10)}}
#: Softness (mm) of the target-extent mask and of the palate penalty.
EXTENT_SOFTNESS_MM = 1.0
#: Length (mm) of the zone at each end of the target where the extent test applies.
END_ZONE_MM = 5.0
PALATE_WEIGHT = 10.0
PALATE_SOFTNESS_MM = 0.3

SOLVERS = ("levenberg-marquardt", "gauss-newton", "bfgs")
#: Contours per device solved together by :func:`fit_contours` (one vmapped program).
BATCH_CHUNK = 16
#: Solver tolerances (optimistix's Cauchy criterion on the scaled variables and the loss).
RTOL = 1e-5
ATOL = RTOL
#: Initial trust-region step size of the Levenberg-Marquardt solver (its damping is the
#: inverse: 0.1 in the units of the scaled residuals and variables), and the ratios of actual
#: to predicted reduction below which the trust region shrinks and above which it grows
#: (Moré's classical 0.25 and 0.75).  With optimistix's defaults (1; 0.01 and 0.99) the damping
#: stays so high that fits creep along the contour's weakly determined directions: on 81 noisy
#: contours 34 % more steps, the slowest fit capped at 256 steps instead of 70, and the same or
#: higher RMS (docs/fitting.md, Solvers).
LM_INITIAL_STEP = 10.0
LM_CUTOFFS = (0.25, 0.75)


def _bucket(n: int, lo: int = 128) -> int:
    # Padded sizes are powers of two, so typical tracings (up to 128 points over up to about
    # 115 mm of arc) share one compiled solver.
    return max(lo, 1 << math.ceil(math.log2(max(n, 1))))


def fit_polyline(contour: Contour) -> tuple[np.ndarray, np.ndarray]:
    """The target as the fit measures model points against it: ``(C, D)``.

    ``C`` is the contour's dense spline (:attr:`Contour.dense`, about 0.5 mm spacing; a chord of
    length L deviates from the spline by L^2 / 8R, well under a micrometre on average, which
    keeps noiseless fits exact to 1e-3 mm), ``D`` is ``C`` with its straight continuations of
    :data:`END_ZONE_MM` (:func:`extend_ends`).
    """
    C = contour.dense
    return C, extend_ends(C, END_ZONE_MM)


@dataclass
class FitResult:
    """Outcome of :func:`fit_contour` (failure is a value: see ``converged`` and ``message``).

    Attributes
    ----------
    params : ShapeParams
        Fitted parameters (never NaN; the initial pose if the solver broke down).
    rms_mm, max_mm : float
        Two-sided RMS and maximum distance between target and fitted outline.
    target_to_model_mm : (N,) array
        Distance of every target point to the fitted dorsal outline (unsigned).
    model_to_target_mm : (K,) array
        Distance of every fitted outline point within the target's extent to the target.
    converged : bool
        The solver reported success and the result is finite.
    result : int
        The solver's own result code (0: ``optimistix.RESULTS.successful``); ``message``
        says it in words.
    steps : int
        Solver iterations.
    seconds : float
        Wall time of the solve (compile excluded when warm).
    free : tuple of str
        Names of the fitted fields.
    singular_values : (p,) array
        Of the Jacobian of the target residuals w.r.t. the free fields (their own units).
    std : dict
        Laplace-approximation standard deviation of every free field (its units); ``inf`` for
        a field in a direction the contour does not determine (``None`` in JSON).
    model_contour_mm : (K, 2) array
        The fitted upper outline over the target's extent, root -> tip.
    initial_params : ShapeParams
        The pose the solver started from.
    noise_mm : float
        Estimate of the contour's measurement noise: the RMS of successive differences of the
        signed target -> model distances, divided by sqrt 2.  Differences cancel a smooth
        misfit, so a fit whose ``rms_mm`` is well above ``noise_mm`` misses the contour's
        shape, not just its noise.
    starts : int
        Solves behind the result: 2 when the fit from the first pose ended well above the
        noise and the other initial pose was tried too (the better fit is returned), one more
        when the tip hypothesis was tried the other way as well (``tip="auto"``).
    tip_visible : bool
        Whether the fit took the contour to reach the tip (the model's tip ends where the
        contour ends) or not (model points past the anterior end are not pulled on).  With
        ``tip="auto"`` a fit that ended well above the noise is solved again with the other
        tip hypothesis (see :data:`TIP_SWITCH_FACTOR`).
    """

    params: ShapeParams
    rms_mm: float
    max_mm: float
    target_to_model_mm: np.ndarray
    model_to_target_mm: np.ndarray
    converged: bool
    result: Any
    message: str
    steps: int
    seconds: float
    free: tuple[str, ...]
    singular_values: np.ndarray
    std: dict[str, float]
    model_contour_mm: np.ndarray
    initial_params: ShapeParams
    target_mm: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))
    noise_mm: float = math.nan
    starts: int = 1
    tip_visible: bool = True

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (what ``jtongue fit --json`` prints)."""
        return {
            "rms_mm": self.rms_mm,
            "max_mm": self.max_mm,
            "converged": self.converged,
            "message": self.message,
            "steps": self.steps,
            "seconds": self.seconds,
            "noise_mm": self.noise_mm if math.isfinite(self.noise_mm) else None,
            "starts": self.starts,
            "tip_visible": self.tip_visible,
            "free": list(self.free),
            "params": self.params.to_dict(),
            "std": {k: (v if math.isfinite(v) else None) for k, v in self.std.items()},
            "singular_values": self.singular_values.tolist(),
            "model_contour_mm": self.model_contour_mm.tolist(),
        }


class _Problem(eqx.Module):
    """Everything the residual function needs besides the solver variable (all arrays)."""

    base: jnp.ndarray  # (23,) full parameter vector, fixed fields
    z0: jnp.ndarray  # (p,) transformed initial values of the free fields
    base_alt: jnp.ndarray  # (23,) a second starting pose (the fit starts from the better one)
    z0_alt: jnp.ndarray  # (p,)
    z_neutral: jnp.ndarray  # (p,) transformed neutral values
    target: jnp.ndarray  # (Nb, 2)
    target_w: jnp.ndarray  # (Nb,) arc weights, 0 = padding
    dense: jnp.ndarray  # (Mb, 2)
    dense_mask: jnp.ndarray  # (Mb - 1,) valid segments
    ends: jnp.ndarray  # (4, 2): root point, root tangent (inwards), tip point, tip tangent
    end_segments: jnp.ndarray  # (2,) foot parameters within END_ZONE_MM of root / tip
    tip_free: jnp.ndarray  # () 1.0: the target lacks the tip, the model's tip is not pulled
    prior_weight: jnp.ndarray  # () weight of the prior towards the neutral tongue
    palate: jnp.ndarray  # (12,) flattened palate, see _palate_vector (zeros: none)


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


def _palate_vector(palate: Palate | None) -> np.ndarray:
    if palate is None:
        return np.zeros(12)
    return np.concatenate([
        np.asarray(palate.center), [float(palate.radius)], np.asarray(palate.teeth_origin),
        np.asarray(palate.teeth_up)[:2], [float(palate.teeth_height)],
        [float(palate.teeth_half_width)], [0.0],
    ])  # fmt: skip


def _palate_excess(pal: jnp.ndarray, pts2: jnp.ndarray) -> jnp.ndarray:
    """Largest penetration (mm, <= 0 inside) of midsagittal points into dome or teeth."""
    c, r = pal[0:3], pal[3]
    o, up, h = pal[4:7], pal[7:9], pal[9]
    d = jnp.sqrt(jnp.sum((pts2 - c[:2]) ** 2, -1) + c[2] ** 2)
    dome = jnp.where(pts2[:, 1] > c[1], d - r, -1e3)
    normal = jnp.array([-up[1], up[0]])  # into the mouth
    rel = pts2 - o[:2]
    along = rel @ up
    depth = -(rel @ normal)
    teeth = jnp.where((along >= 0) & (along <= h), depth, -1e3)
    return jnp.maximum(dome, teeth)


def _lift(pts2):
    return jnp.concatenate([pts2, jnp.zeros_like(pts2[:, :1])], axis=1)


#: Newton steps of the target -> surface projection, and its convergence threshold (mm).
_PROJECTION_STEPS = 10
PROJECTION_TOL_MM = 1e-6
#: |h| (mm) below which, at every point, the projection stops before its last step.
_PROJECTION_EXIT_MM = 1e-10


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
    vec = _vector(spec, prob, u)
    params = ShapeParams.from_vector(vec)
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


def _residuals_and_pieces(u, args):
    """The fit's residual vector and, as the solver's aux, the pieces the result reports
    (outline, target and model distances, extent mask, ray residuals)."""
    spec, prob = args
    params, outline, d_t, d_m, inside, ray_res = _pieces(u, spec, prob)
    wt = prob.target_w / jnp.sum(prob.target_w)
    r_t = d_t * jnp.sqrt(wt)
    wm = inside / jnp.maximum(jnp.sum(inside), 1.0)
    r_m = d_m * jnp.sqrt(wm)
    z = prob.z0 + jnp.asarray(spec.scale) * u
    r_prior = (prob.prior_weight * jnp.asarray(spec.prior) * (z - prob.z_neutral)
               / jnp.asarray(spec.scale) * 0.3)
    parts = [r_t, r_m, r_prior]
    if spec.palate:
        ex = _palate_excess(prob.palate, outline)
        pen = PALATE_SOFTNESS_MM * jax.nn.softplus(ex / PALATE_SOFTNESS_MM)
        parts.append(PALATE_WEIGHT * pen / math.sqrt(N_RAYS))
    return jnp.concatenate(parts), (outline, d_t, d_m, inside, ray_res)


def _residuals(u, args):
    return _residuals_and_pieces(u, args)[0]


def _make_solver(name: str):
    """The optimistix solver called ``name`` (see :data:`SOLVERS`)."""
    from ._solvers import make_solver

    return make_solver(name)


def _start(spec: _Spec, prob: _Problem) -> _Problem:
    """``prob`` starting from whichever of its two poses has the lower loss."""
    u0 = jnp.zeros(len(spec.free_idx))

    def loss(base, z0):
        p = eqx.tree_at(lambda q: (q.base, q.z0), prob, (base, z0))
        r = _residuals(u0, (spec, p))
        return jnp.where(jnp.all(jnp.isfinite(r)), jnp.sum(r * r), jnp.inf)

    # one vmapped evaluation for both poses: half the program of two separate ones
    losses = jax.vmap(loss)(jnp.stack([prob.base, prob.base_alt]),
                            jnp.stack([prob.z0, prob.z0_alt]))
    use_alt = losses[1] < losses[0]
    return eqx.tree_at(lambda q: (q.base, q.z0), prob,
                       (jnp.where(use_alt, prob.base_alt, prob.base),
                        jnp.where(use_alt, prob.z0_alt, prob.z0)))


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _residuals_jac_first(spec: _Spec, u, prob):
    """:func:`_residuals_and_pieces` whose derivative is a materialised Jacobian.

    The least-squares solvers linearise the residuals at every step and then apply the
    linearisation to the basis (the QR of the damped system), to the step (the trust region's
    predicted reduction) and keep it in their state.  With this rule the linearisation is one
    forward pass that computes the residuals, the pieces and the (n, p) Jacobian together; the
    linear map the solver keeps is ``J @ du``, instead of the whole tangent program of the
    residuals and everything it needs.  ``prob`` is data: its tangent is taken as zero.
    """
    return _residuals_and_pieces(u, (spec, prob))


@_residuals_jac_first.defjvp
def _residuals_jac_first_jvp(spec, primals, tangents):
    u, prob = primals
    du = tangents[0]

    def with_value(v):
        r, pieces = _residuals_and_pieces(v, (spec, prob))
        return r, (r, pieces)

    J, (r, pieces) = jax.jacfwd(with_value, has_aux=True)(u)
    zeros = jax.tree_util.tree_map(jnp.zeros_like, pieces)
    return (r, pieces), (J @ du, zeros)


def _lsq_objective(u, args):
    spec, prob = args
    return _residuals_jac_first(spec, u, prob)


def _objective(solver_name: str):
    """What the solver takes: the residuals (least squares) or half their squared norm (BFGS),
    with the pieces the result reports as aux."""
    if solver_name != "bfgs":
        return _lsq_objective

    def loss(u, a):
        r, pieces = _residuals_and_pieces(u, a)
        return 0.5 * jnp.sum(r ** 2), pieces

    return loss


def _outputs(spec: _Spec, prob: _Problem, u, pieces, J_u, result, steps):
    """The program's outputs for one fit: from the solution ``u`` and the pieces there (the
    solver state's aux), and the Jacobian of the target distances w.r.t. ``u`` (None: by
    autodiff of the array-wise field, a far smaller program than another copy of the fused
    closed-form kernel)."""
    ok = jnp.all(jnp.isfinite(u))
    u = jnp.where(ok, u, 0.0)
    outline, d_t, d_m, inside, ray_res = (jnp.where(ok, x, 0.0) for x in pieces)
    params = ShapeParams.from_vector(_vector(spec, prob, u))
    if J_u is None:
        def target_distances(v):
            q = ShapeParams.from_vector(_vector(spec, prob, v))
            f = field_from_skeleton_compact(skeleton(q), q.rho, _lift(prob.target),
                                            spec.topology)
            return q.rho / f - q.rho / q.V0

        J_u = jax.jacfwd(target_distances)(u)
    # the Jacobian in the free fields' own units
    vec = _vector(spec, prob, u)
    vals = vec[jnp.asarray(spec.free_idx)]
    dtheta_du = jnp.asarray(spec.scale) * jnp.where(jnp.asarray(spec.is_log), vals, 1.0)
    J = J_u / dtheta_du[None, :] * (prob.target_w > 0)[:, None]
    d_proj, proj_res = _surface_distance(
        *jax.lax.stop_gradient((skeleton(params), params.rho, params.V0)), prob.target,
        topo=spec.topology)
    d_t = jnp.where(d_t < 0.0, -d_proj, d_proj)  # signed like the effective distance: + outside
    proj_res = jnp.where(prob.target_w > 0, proj_res, 0.0)
    return (vec, u, outline, d_t, d_m, inside, ray_res, proj_res, J, result, steps, ok,
            prob.base)


def _solve(spec: _Spec, prob: _Problem, solver_name: str, max_steps: int):
    import optimistix as optx

    solver = _make_solver(solver_name)
    prob = _start(spec, prob)
    u0 = jnp.zeros(len(spec.free_idx))
    args = (spec, prob)
    fn = _objective(solver_name)
    if solver_name == "bfgs":
        sol = optx.minimise(fn, solver, u0, args=args, max_steps=max_steps, throw=False,
                            has_aux=True)
        J_u = None  # BFGS keeps no residual Jacobian
    else:
        sol = optx.least_squares(fn, solver, u0, args=args, max_steps=max_steps, throw=False,
                                 has_aux=True)
        # the solver's own linearisation at the solution, materialised: the Jacobian of the
        # weighted target residuals d_t sqrt(w), from which the weights divide out
        J_r = sol.state.f_info.jac.as_matrix()[: prob.target.shape[0]]
        sw = jnp.sqrt(prob.target_w / jnp.sum(prob.target_w))
        J_u = J_r / jnp.where(sw > 0.0, sw, 1.0)[:, None]
    # The pieces at the solution are the solver state's aux: evaluated with the accepted step
    # (``sol.aux`` lags one step behind), so the program holds no further copy of them.
    return _outputs(spec, prob, sol.value, sol.state.aux, J_u, sol.result._value,
                    sol.stats["num_steps"])


#: Fits that :func:`fit_contours` solves side by side (the vmapped lanes of one program; fewer
#: in a shorter queue), and the padded lengths of its queues (one compiled program each, so
#: few of them).  A step of 4 lanes costs about 40 % of a step of 16, so a queue of a few fits
#: (restarts, small batches) runs on 4.
QUEUE_LANES = BATCH_CHUNK
QUEUE_SIZES = (4, 32, 64)


def _solve_queue(spec: _Spec, job: tuple[_Problem, Any, Any], solver_name: str, _=None):
    """Solve a queue of fits on up to :data:`QUEUE_LANES` vmapped lanes.

    ``job``: the problems stacked to a padded length Q, how many of them are real (the padding
    is never solved) and the step limit per fit (an input, so one program serves every limit).

    The solver is stepped through its documented interface (``init``, ``step``,
    ``terminate``), one step of every busy lane at a time, with the same stopping rule as
    ``optimistix.least_squares``; a lane whose fit has ended takes the next fit of the queue,
    so the lanes stay busy until the queue runs dry instead of waiting for the slowest fit of
    a chunk.
    """
    import optimistix as optx

    probs, n_real, max_steps = job
    Q = probs.target.shape[0]
    L = min(QUEUE_LANES, Q)
    solver = _make_solver(solver_name)
    fn = _objective(solver_name)
    opts: dict = {}
    tags: frozenset = frozenset()
    ok_code = optx.RESULTS.successful._value
    cap_code = optx.RESULTS.nonlinear_max_steps_reached._value
    probs = jax.vmap(lambda p: _start(spec, p))(probs)
    u0 = jnp.zeros(len(spec.free_idx))

    def init(prob):
        args = (spec, prob)
        f_struct, aux_struct = jax.eval_shape(fn, u0, args)
        return solver.init(fn, u0, args, opts, f_struct, aux_struct, tags)

    lane_probs = jax.tree_util.tree_map(lambda x: x[:L], probs)
    dyn, static = eqx.partition(eqx.filter_vmap(init)(lane_probs), eqx.is_array)

    def step(y, dyn, prob):
        args = (spec, prob)
        y, state, _ = solver.step(fn, y, args, opts, eqx.combine(dyn, static), tags)
        term, res = solver.terminate(fn, y, args, opts, state, tags)
        res = optx.RESULTS.where(jnp.all(jnp.isfinite(y)), res, optx.RESULTS.nonfinite)
        return y, eqx.filter(state, eqx.is_array), term, res._value

    def lanes_where(mask, new, old):
        return jax.tree_util.tree_map(
            lambda a, b: jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b),
            new, old)

    aux_struct = eqx.combine(dyn, static).aux

    def target_jacobian(dyn, prob):
        # the solver's own linearisation at its last accepted point (see _solve)
        J_r = eqx.combine(dyn, static).f_info.jac.as_matrix()[: prob.target.shape[0]]
        sw = jnp.sqrt(prob.target_w / jnp.sum(prob.target_w))
        return J_r / jnp.where(sw > 0.0, sw, 1.0)[:, None]

    # least squares: the Jacobians of the results are the solver's (BFGS keeps none)
    jac_out = None if solver_name == "bfgs" else jnp.zeros(
        (Q, probs.target.shape[1], u0.shape[0]))
    carry = dict(
        idx=jnp.arange(L), y=jnp.zeros((L, u0.shape[0])), dyn=dyn, prob=lane_probs,
        steps=jnp.zeros(L, jnp.int32), res=jnp.full(L, ok_code), done=jnp.zeros(L, bool),
        active=jnp.arange(L) < n_real, nxt=jnp.asarray(L),
        y_out=jnp.zeros((Q, u0.shape[0])),
        aux_out=jax.tree_util.tree_map(lambda a: jnp.zeros((Q,) + a.shape[1:], a.dtype),
                                       aux_struct),
        steps_out=jnp.zeros(Q, jnp.int32), res_out=jnp.full(Q, ok_code),
        **({} if jac_out is None else {"J_out": jac_out}),
    )

    def body(c):
        # one solver step on every busy lane
        y, new_dyn, term, res = eqx.filter_vmap(step)(c["y"], c["dyn"], c["prob"])
        run = c["active"] & ~c["done"]
        steps = c["steps"] + run
        stop = term | (res != ok_code)
        capped = ~stop & (steps >= max_steps)
        res = jnp.where(run, jnp.where(capped, cap_code, res), c["res"])
        done = c["done"] | (run & (stop | capped))
        # No lane is both busy and done here (a lane that ends is refilled or retired below),
        # so only the retired lanes did not run: their state is never read again.
        c = {**c, "y": y, "dyn": new_dyn, "steps": steps, "res": res, "done": done}
        # only on steps where some fit has ended: skipped otherwise (a batch of similar fits
        # ends on few steps)
        return jax.lax.cond(jnp.any(c["active"] & done), refill, lambda c: c, c)

    def refill(c):
        # ended fits go to the outputs (an index past the end is dropped) ...
        fin = c["active"] & c["done"]
        tgt = jnp.where(fin, c["idx"], Q)
        aux = eqx.combine(c["dyn"], static).aux
        out = dict(
            y_out=c["y_out"].at[tgt].set(c["y"], mode="drop"),
            aux_out=jax.tree_util.tree_map(lambda o, a: o.at[tgt].set(a, mode="drop"),
                                           c["aux_out"], aux),
            **({} if jac_out is None else
               {"J_out": c["J_out"].at[tgt].set(jax.vmap(target_jacobian)(c["dyn"], c["prob"]),
                                                mode="drop")}),
            steps_out=c["steps_out"].at[tgt].set(c["steps"], mode="drop"),
            res_out=c["res_out"].at[tgt].set(c["res"], mode="drop"),
        )
        # ... and their lanes take the next fits of the queue
        new = c["nxt"] + jnp.cumsum(fin) - 1
        take = fin & (new < n_real)
        prob = lanes_where(take, jax.tree_util.tree_map(lambda x: x[jnp.minimum(new, Q - 1)],
                                                        probs), c["prob"])
        fresh = eqx.filter(eqx.filter_vmap(init)(prob), eqx.is_array)
        return dict(
            idx=jnp.where(take, new, c["idx"]), y=jnp.where(take[:, None], 0.0, c["y"]),
            dyn=lanes_where(take, fresh, c["dyn"]), prob=prob,
            steps=jnp.where(take, 0, c["steps"]), res=jnp.where(take, ok_code, c["res"]),
            done=c["done"] & ~take, active=c["active"] & ~(fin & ~take),
            nxt=c["nxt"] + jnp.sum(take), **out,
        )

    c = jax.lax.while_loop(lambda c: jnp.any(c["active"]), body, carry)
    return jax.vmap(lambda prob, u, pieces, J, res, steps: _outputs(
        spec, prob, u, pieces, J, res, steps))(
        probs, c["y_out"], c["aux_out"], c.get("J_out"), c["res_out"], c["steps_out"])


def _candidates(contour: Contour, free: tuple[str, ...],
                tip: str = "auto") -> tuple[ShapeParams, ShapeParams]:
    """The grid-search and the refined initial pose of a contour (the thickness is refined
    only when the fit moves it; the tip segment reaches past the end of a contour without
    the tip)."""
    return initial_candidates(contour.dense, fit_thickness=_fits_thickness(free),
                              tip=_tip_visible(contour, tip))


def _fits_thickness(free: tuple[str, ...]) -> bool:
    return "V0" in free or "rho" in free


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
        tip_free=np.array([0.0 if _tip_visible(c, t) else 1.0
                           for c, t in zip(contours, tips, strict=True)]),
        prior_weight=np.full(B, float(prior_weight)),
        palate=np.repeat(_palate_vector(palate)[None].astype(np.float64), B, axis=0),
    )


#: The neutral tongue's parameter vector (the prior's centre).
_NEUTRAL_VECTOR = host_vector(ShapeParams.default())


@functools.lru_cache(maxsize=64)
def _neutral_z(spec: _Spec) -> np.ndarray:
    """The prior's centre in the solver variables of ``spec`` (read-only)."""
    z = _transform(spec, _NEUTRAL_VECTOR).astype(np.float64)
    z.flags.writeable = False
    return z
_PROBLEM_FIELDS = tuple(f.name for f in dataclasses.fields(_Problem))
_PROBLEM_TREEDEF = jax.tree_util.tree_structure(
    _Problem(**{k: np.zeros(0) for k in _PROBLEM_FIELDS}))


def _new_problem(**leaves) -> _Problem:
    """A :class:`_Problem` from its arrays, by unflattening the pytree: the same frozen module as
    equinox's ``__init__`` (which has no converters or checks here) in a tenth of the time."""
    return jax.tree_util.tree_unflatten(_PROBLEM_TREEDEF, [leaves[k] for k in _PROBLEM_FIELDS])


TIP_MODES = ("auto", "visible", "missing")


def _tip_visible(contour: Contour, tip: str) -> bool:
    if tip not in TIP_MODES:
        raise InputError(f"tip must be one of {TIP_MODES}, got {tip!r}")
    return tip_is_visible(contour) if tip == "auto" else tip == "visible"


def _check_max_steps(max_steps) -> None:
    # at least one step: the results are read from the solver state after its first step
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise InputError(f"max_steps must be a positive integer, got {max_steps!r}")


def _check_free(free) -> tuple[str, ...]:
    if free is None:
        return DEFAULT_FREE
    if isinstance(free, str):
        free = [f.strip() for f in free.split(",") if f.strip()]
    free = tuple(free)
    unknown = [k for k in free if k not in FIELDS]
    if unknown:
        raise InputError(f"free: unknown ShapeParams field(s) {unknown}; valid: {list(FIELDS)}")
    if not free:
        raise InputError("free: name at least one ShapeParams field to fit")
    if len(set(free)) != len(free):
        raise InputError(f"free: fields repeated in {list(free)}")
    return tuple(k for k in FIELDS if k in free)  # canonical order: one compile per set


def _finish(contour, init, spec, free, out, seconds, tip_visible: bool = True,
            svd: tuple[np.ndarray, np.ndarray] | None = None) -> FitResult:
    """The :class:`FitResult` of a solve's outputs ``out``; ``svd``: the singular values and
    right singular vectors of its Jacobian, if already computed."""
    vec, u, outline, d_t, d_m, inside, ray_res, proj_res, J, result, steps, ok, start = (
        np.asarray(x) for x in out)
    if not np.array_equal(start, host_vector(init)):  # the fit started from the other pose
        init = host_params(start, validate=False)
    n = len(contour.points)
    noise = float(np.sqrt(np.sum(np.diff(d_t[:n]) ** 2) / (2 * (n - 1))))
    d_t = np.abs(d_t[:n])
    keep = inside > 0.5
    d_m_in = np.abs(d_m[keep])
    both = np.concatenate([d_t, d_m_in])
    finite = bool(ok) and np.all(np.isfinite(vec)) and np.all(np.isfinite(both))
    if not finite:
        vec = host_vector(init)
    params = host_params(vec, validate=False)
    rms = float(np.sqrt(np.mean(both ** 2))) if finite else float("inf")
    mx = float(both.max()) if finite else float("inf")
    J = J[:n]
    sv = np.full(len(free), np.nan)
    std = {}
    p = len(free)
    if finite:
        sv, vt = svd if svd is not None else np.linalg.svd(J, full_matrices=False)[1:]
    if finite and n > p:
        sigma2 = float(np.sum(d_t ** 2) / (n - p))
        svals = sv
        seen = svals > 1e-8 * svals[0]
        inv = np.where(seen, 1.0 / np.where(seen, svals, 1.0) ** 2, 0.0)
        cov = sigma2 * (vt.T * inv) @ vt
        # A field that takes part in a direction the contour does not determine (a zero
        # singular value, e.g. tip position vs first length when the tip is not seen) has no
        # finite uncertainty: report it as infinite rather than hide it.
        null = np.abs(vt[~seen]).max(axis=0) if np.any(~seen) else np.zeros(p)
        std = {k: (math.inf if null[i] > 0.05 else float(math.sqrt(max(cov[i, i], 0.0))))
               for i, k in enumerate(free)}
    code = int(result)
    solver_ok = code == 0
    rays_ok = np.max(ray_res) <= RAY_TOL_MM
    n_far = int(np.sum(proj_res[:n] > PROJECTION_TOL_MM))
    converged = bool(finite and solver_ok and rays_ok and n_far == 0)
    if not finite:
        message = "solver produced non-finite values; returning the initial pose"
    elif not solver_ok:
        message = "solver stopped without converging: " + _result_text(code)
    elif not rays_ok:
        message = "model outline root finding did not converge on some rays"
    elif n_far:
        message = (f"the distance to the fitted surface did not converge for {n_far} of {n} "
                   "target points (the surface is far from them)")
    else:
        message = "converged"
    return FitResult(
        params=params, rms_mm=rms, max_mm=mx, target_to_model_mm=d_t,
        model_to_target_mm=d_m_in, converged=converged, result=code, message=message,
        steps=int(steps), seconds=seconds, free=free, singular_values=sv, std=std,
        model_contour_mm=outline[keep], initial_params=init, target_mm=contour.points,
        noise_mm=noise if math.isfinite(noise) else math.nan, tip_visible=bool(tip_visible),
    )


#: A fit from the automatic initial pose is solved again from the other candidate pose when
#: its two-sided RMS exceeds this many times its :attr:`FitResult.noise_mm` (and
#: :data:`RESTART_FLOOR_MM`), or when it did not converge.
RESTART_FACTOR = 1.5
RESTART_FLOOR_MM = 0.05


def _needs_restart(r: FitResult, factor: float = RESTART_FACTOR) -> bool:
    noise = r.noise_mm if math.isfinite(r.noise_mm) else 0.0
    return not r.converged or r.rms_mm > max(factor * noise, RESTART_FLOOR_MM)


def _other_pose(r: FitResult, alt: ShapeParams, ref: ShapeParams) -> ShapeParams | None:
    """The candidate pose ``r`` did not start from (None when both are the same)."""
    a, b = host_vector(alt), host_vector(ref)
    if np.array_equal(a, b):
        return None
    return ref if np.array_equal(host_vector(r.initial_params), a) else alt


def _better(a: FitResult, b: FitResult) -> FitResult:
    """The better of two fits of one contour (converged first, then the lower RMS), with the
    solves of both counted."""
    best = a if (a.converged, -a.rms_mm) >= (b.converged, -b.rms_mm) else b
    best.starts = a.starts + b.starts
    best.seconds = a.seconds + b.seconds
    return best


#: With ``tip="auto"``, a fit that took the contour to reach the tip and ends above this many
#: times its noise estimate (a good fit ends at 0.8-1.0 times) is solved again as a contour
#: without the tip: a contour cut where the blade already curls down reads as reaching the
#: tip, and the fit then closes the model's tip at the cut.
TIP_RETRY_FACTOR = 1.2
#: Mean point spacing (mm) above which the noise estimate cannot tell a misfit from noise
#: (successive points are too far apart for a smooth misfit to cancel in their differences), so
#: ``tip="auto"`` tries a contour read as reaching the tip without it as well, whatever its RMS.
SPARSE_SPACING_MM = 2.5


def _wants_tip_retry(r: FitResult, contour: Contour, seen: bool = True) -> bool:
    """Whether ``tip="auto"`` tries the other tip hypothesis after the fit ``r`` of the one the
    contour reads as (``seen``: reaching the tip).

    Read as reaching the tip: when the fit ends above :data:`TIP_RETRY_FACTOR` times its noise
    estimate, and always for a sparse contour (whose noise estimate cannot tell a misfit from
    noise).  Read as stopping short of it: when the fit ends above that factor and the contour
    is not sparse (a noisy contour that does reach the tip can read as stopping short, and a
    fit without the tip can end in a wrong minimum that the fit with it avoids).
    """
    n = len(contour.points)
    sparse = contour.arc_length / max(n - 1, 1) > SPARSE_SPACING_MM
    if seen:
        return sparse or _needs_restart(r, TIP_RETRY_FACTOR)
    return not sparse and _needs_restart(r, TIP_RETRY_FACTOR)
#: The contour is then solved once more as it reads, from the other hypothesis's result (that
#: fit may only have found the way out of a wrong minimum); the other hypothesis is kept when
#: its fit converged and its two-sided RMS is at least this factor lower than the better fit
#: of the contour as it reads.  (Not only when it reaches the noise: a drawn outline is all but
#: noiseless, and its misfit is the model's.)
TIP_SWITCH_FACTOR = 1.25


def _tip_choice(as_read: FitResult, other: FitResult) -> FitResult:
    """The fit of the tip hypothesis the contour reads as, or that of the other when it explains
    the contour clearly better (see :data:`TIP_SWITCH_FACTOR`), with the solves of both
    counted."""
    switch = other.converged and TIP_SWITCH_FACTOR * other.rms_mm < as_read.rms_mm
    best = other if switch else as_read
    best.starts = as_read.starts + other.starts
    best.seconds = as_read.seconds + other.seconds
    return best


def _result_text(code: int) -> str:
    """First line of optimistix's message for a result code."""
    import optimistix as optx

    try:
        return optx.RESULTS._index_to_message[code].split("\n")[0]
    except (AttributeError, IndexError):  # pragma: no cover - optimistix internals moved
        return f"optimistix result code {code}"


def initial_pose(contour_mm, *, base: ShapeParams | None = None,
                 fit_thickness: bool = True, tip: str = "auto") -> ShapeParams:
    """The refined starting pose :func:`fit_contour` builds from a contour's own geometry.

    ``base`` supplies the fields the contour does not determine (lateral lengths, coronal
    angles, rho) and the thickness the breakpoint search starts from; default
    :meth:`ShapeParams.default`.  With ``fit_thickness=False`` the pose keeps ``base``'s
    thickness (``V0``), as a fit that holds ``V0`` fixed needs.  ``tip`` as in
    :func:`fit_contour`: for a contour that does not reach the tip, the tip segment reaches
    past its end.  :func:`fit_contour` without ``init`` also tries the unrefined grid-search
    pose and starts from the one with the lower loss.
    """
    contour = prepare_contour(contour_mm)
    return initial_params(contour.dense, base=base, fit_thickness=fit_thickness,
                          tip=_tip_visible(contour, tip))


def fit_contour(contour_mm, init: ShapeParams | None = None, free=None,
                palate: Palate | None = None, solver: str = "levenberg-marquardt", *,
                tip: str = "auto", prior_weight: float = PRIOR_WEIGHT, max_steps: int = 256,
                name: str = "contour") -> FitResult:
    """Fit :class:`~jtongue.ShapeParams` to a midsagittal tongue contour.

    Parameters
    ----------
    contour_mm : (N, 2) array_like
        The measured dorsal outline in mm, in any placement (another speaker's frame), ordered
        along the tongue from root to tip or tip to root (the anterior end is the tip).  At least
        10 points; the tip may be missing; uneven spacing is fine.
    init : ShapeParams, optional
        Starting pose.  Default: built from the contour's own geometry (the median chain is the
        contour offset inwards by the surface thickness, split into three segments).
    free : sequence of str or comma-separated str, optional
        The fields the fit may move; default :data:`DEFAULT_FREE`.  Positive fields (lengths,
        rho, V0) are fitted in log space, so they stay positive.
    palate : Palate, optional
        Penalise model outline points outside this palate (in the contour's frame).
    solver : {"levenberg-marquardt", "gauss-newton", "bfgs"}
    tip : {"auto", "visible", "missing"}
        Whether the contour reaches the tip.  When it does, the model's tip must end where the
        contour ends; when it does not (ultrasound), model points past the contour's anterior
        end are not pulled on.  ``"auto"`` decides from the contour's end (see
        :func:`tip_is_visible`).
    prior_weight : float
        Weight of the prior towards the neutral tongue (per scaled unit of deviation).  The
        default is weak enough not to bias what the contour determines (noiseless fits recover
        parameters to 1e-4); larger values keep poorly determined shapes closer to neutral.

    Returns
    -------
    FitResult
        Failure is a value: ``converged=False`` with a ``message``; params are never NaN.
        Without ``init`` there are two candidate poses (grid search and its refinement); the
        fit starts from the one with the lower loss and, when it ends above
        :data:`RESTART_FACTOR` times its own noise estimate (or does not converge), is solved
        again from the other; the better of the two is returned (``starts == 2``).  With
        ``tip="auto"``, a fit that took the tip as visible and ends above
        :data:`TIP_RETRY_FACTOR` times its noise (or whose points lie more than
        :data:`SPARSE_SPACING_MM` apart on average) is also solved as a contour without the
        tip, and a fit that took it as missing and ends above that factor (points no more
        than that apart) is also solved with the tip held (see :data:`TIP_SWITCH_FACTOR`);
        ``tip_visible`` says which the result holds.

    Raises
    ------
    ValueError
        For bad input (too few points, NaN/inf, a self-crossing polyline, unknown fields or
        solver), with a message naming what is wrong.
    """
    if solver not in SOLVERS:
        raise InputError(f"unknown solver {solver!r}; use one of {', '.join(SOLVERS)}")
    _check_max_steps(max_steps)
    free = _check_free(free)
    contour = prepare_contour(contour_mm, name=name)
    seen = _tip_visible(contour, tip)
    given = init
    alt = None
    if init is None:
        alt, init = _candidates(contour, free, "visible" if seen else "missing")
    else:
        init.validate()
    spec = _spec(free, is_symmetric(init), palate is not None)
    n_target, n_dense = _bucket(len(contour.points)), _bucket(len(fit_polyline(contour)[1]))

    def solve(init, alt, tip_mode):
        prob = _problem(contour, init, spec, palate, n_target, n_dense, tip_mode,
                        prior_weight, alt)
        t0 = time.perf_counter()
        out = _run("one", spec, prob, solver, max_steps)
        jax.block_until_ready(out)
        return _finish(contour, init, spec, free, out, time.perf_counter() - t0,
                       tip_mode == "visible")

    def solve_auto(init, alt, tip_mode):
        # from the lower-loss candidate, and again from the other if that ends above the noise
        result = solve(init, alt, tip_mode)
        other = _other_pose(result, alt, init) if alt is not None else None
        if other is not None and _needs_restart(result):
            result = _better(result, solve(other, None, tip_mode))
        return result

    as_read = "visible" if seen else "missing"
    result = solve_auto(init, alt, as_read)
    if tip == "auto" and _wants_tip_retry(result, contour, seen):
        # the other tip hypothesis: a contour that stops where the blade already curls down
        # reads as reaching the tip; a noisy one that reaches it can read as stopping short
        other = "missing" if seen else "visible"
        if given is None:
            o_alt, o_init = _candidates(contour, free, other)
        else:
            o_alt, o_init = None, given
        retry = solve_auto(o_init, o_alt, other)
        if retry.converged:  # the contour as it reads again, from the other fit's result
            result = _better(result, solve(retry.params, None, as_read))
        result = _tip_choice(result, retry)
    return result


def fit_contours(batch, init: ShapeParams | None = None, free=None,
                 palate: Palate | None = None, solver: str = "levenberg-marquardt", *,
                 tip: str = "auto", max_steps: int = 256, progress: bool = False,
                 workers: int = 1) -> list[FitResult]:
    """Fit many contours at once (an ultrasound sequence) with ``jax.vmap``.

    Parameters
    ----------
    batch : sequence of (N_i, 2) arrays
        The contours; they may have different lengths (padded internally).
    init, free, palate, solver, tip, max_steps
        As :func:`fit_contour`; ``init`` applies to every contour when given.
    progress : bool
        Show a progress bar while the batch is prepared and solved.
    workers : int
        Number of CPU processes that solve the batch (default 1: this process).  With more,
        the batch is split into contiguous shares that worker processes fit, each with one
        XLA thread, and the results are gathered in order; they equal those of one process to
        rounding.  A fit program gains little from a second core, so one worker per core is
        the fastest setting for long batches (on 2 cores: 1.3x one process on 64 contours,
        docs/fitting.md).  The workers are started on first use (a few seconds: each imports
        JAX and loads the compiled programs from the persistent cache), kept for later calls
        and stopped when this process exits or :func:`close_workers` is called.  They always
        run on the CPU.

    Returns
    -------
    list of FitResult
        One per contour, in order.  ``seconds`` is the batch's wall time (initial poses,
        solves and results) divided evenly.  Every contour takes the stages of
        :func:`fit_contour` (a restart from the other candidate pose, the retry without the
        tip); the batch solves them in rounds, each round the next stages of every contour
        that has any.

    Notes
    -----
    On one device the batch is solved in queues of 32 contours (64 from 128 contours on), each
    one compiled program of :data:`QUEUE_LANES` vmapped fits whose lanes take the queue's next
    contour as soon as their fit has ended, so a slow fit holds up no others; the next queue's
    initial poses are built while one is solved.  The results equal those of separate solves.
    When several JAX devices exist, the batch is solved in chunks of up to :data:`BATCH_CHUNK`
    contours per device (the last one padded), each chunk split evenly over the devices and every
    device solving its share independently (its own solver loop, no cross-device reductions);
    accelerators run their shares at the same time.  CPU host devices
    (``XLA_FLAGS=--xla_force_host_platform_device_count=N``) run them one after another, as
    concurrent runs of these programs were seen to stall in XLA's CPU runtime (jax 0.10.2).
    """
    if solver not in SOLVERS:
        raise InputError(f"unknown solver {solver!r}; use one of {', '.join(SOLVERS)}")
    _check_max_steps(max_steps)
    if tip not in TIP_MODES:
        raise InputError(f"tip must be one of {TIP_MODES}, got {tip!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    batch = list(batch)
    if not batch:
        raise InputError("batch: no contours given")
    free = _check_free(free)
    if init is not None:
        init.validate()
    options = dict(init=init, free=free, palate=palate, solver=solver, tip=tip,
                   max_steps=max_steps)
    t0 = time.perf_counter()
    if workers > 1:
        from ._workers import fit_in_workers

        results = fit_in_workers(batch, int(workers), options, progress)
    else:
        results = _fit_contours(batch, 0, progress=progress, **options)
    seconds = (time.perf_counter() - t0) / len(batch)
    for r in results:
        r.seconds = seconds
    return results


def _fit_contours(batch: list, first: int, init: ShapeParams | None, free: tuple[str, ...],
                  palate: Palate | None, solver: str, tip: str, max_steps: int,
                  progress: bool = False) -> list[FitResult]:
    """:func:`fit_contours` in this process on checked options; ``batch[k]`` is called
    contour ``first + k`` in messages (a worker's share)."""
    contours = prepare_contours(batch, [f"contour {first + i}" for i in range(len(batch))])
    # initial poses from the contours keep the default (symmetric) lateral fields
    spec = _spec(free, init is None or is_symmetric(init), palate is not None)
    nt = _bucket(max(len(c.points) for c in contours))
    polylines = [fit_polyline(c) for c in contours]
    nd = _bucket(max(len(D) for _, D in polylines))
    n_dev = jax.device_count()
    n = len(contours)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, desc="fitting", unit="contour")
    # One device: queues of up to QUEUE_SIZES[-1] fits, whose lanes take the next fit as soon
    # as theirs has ended.  Several: fixed chunk sizes (powers of two up to BATCH_CHUNK per
    # device), each device solving its share.  Either way a few compiled programs serve every
    # batch length, and the progress bar moves queue by queue (chunk by chunk).
    queued = n_dev == 1
    if queued:
        # at least two queues, so that the host work of the next one runs while one is solved
        size = QUEUE_SIZES[-1] if n >= 2 * QUEUE_SIZES[-1] else QUEUE_SIZES[-2]
    else:
        size = n_dev * min(BATCH_CHUNK, 1 << math.ceil(math.log2(max(1, -(-n // n_dev)))))
    per = size // n_dev
    # XLA's CPU host devices were seen to stall when running these programs concurrently
    # (jax 0.10), so there each device's share is finished before the next one is started.
    serial = n_dev > 1 and jax.default_backend() == "cpu"
    seen = [_tip_visible(c, tip) for c in contours]
    # per pass (False: the tip hypothesis the contour reads as, True: the other) the candidate
    # poses, the pose the fit started from and the results
    inits = {False: [None] * n, True: [None] * n}
    alts = {False: [None] * n, True: [None] * n}
    results = {False: [None] * n, True: [None] * n}

    # Every contour goes through its own stages (see fit_contour): the first solve, a
    # restart from the other candidate pose, the retry with the other tip hypothesis
    # (tip="auto") with its own restart, and the fit as read again from the retry's result
    # (HELD).  Each round solves the next stages of every contour that has any, so stages of
    # different contours (one's restart, another's retry) share a queue.  A first fit that
    # needs a restart and may need the retry has both in the next round: the retry does not
    # depend on the restart, only whether it is used does (decided as in fit_contour, from
    # the better of the two).
    FIRST, RESTART, RETRY, RETRY_RESTART, HELD = range(5)
    hidden_stage = (False, False, True, True, False)

    def dispatch(items):
        """Start solving ``items`` ((contour, stage) pairs, at most one chunk)."""
        idx = [i for i, _ in items]
        hidden = [hidden_stage[st] for _, st in items]
        # pass True holds the other tip hypothesis than the contour reads as
        mode = ["visible" if seen[i] != h else "missing"
                for i, h in zip(idx, hidden, strict=True)]
        fresh = [k for k, (_, st) in enumerate(items) if st in (FIRST, RETRY)]
        starts = {}
        if fresh and init is None:  # the chunk's pose refinements solved together
            cands = initial_candidates_batch([contours[idx[k]].dense for k in fresh],
                                             fit_thickness=_fits_thickness(free),
                                             tips=[mode[k] == "visible" for k in fresh])
            for k, (alt, ref) in zip(fresh, cands, strict=True):
                i, h = idx[k], hidden[k]
                alts[h][i], inits[h][i] = alt, ref
                starts[k] = (ref, alt)
        poses, alt_poses = [], []
        for k, (i, st) in enumerate(items):
            if st in (FIRST, RETRY):
                pose, alt = starts[k] if init is None else (init, None)
                if init is not None:
                    inits[hidden[k]][i] = init
            elif st == HELD:
                pose, alt = results[True][i].params, None
            else:
                pose, alt = restart_pose[hidden[k]][i], None
            poses.append(pose)
            alt_poses.append(alt)
        # padding rows repeat the last real one (never solved in a queue)
        q = len(items)
        if queued and q > 1:
            q = next(k for k in QUEUE_SIZES if k >= len(items))
        elif not queued:
            q = size
        stacked = _problems([contours[i] for i in idx], poses, spec, palate, nt, nd, mode,
                            alts=alt_poses, polylines=[polylines[i] for i in idx])
        if q > len(items):
            rows = np.minimum(np.arange(q), len(items) - 1)
            stacked = jax.tree_util.tree_map(lambda x: x[rows], stacked)
        if queued and len(items) == 1:  # the single-fit program: a quarter of the lanes
            one = jax.tree_util.tree_map(lambda x: x[0], stacked)
            return items, [_run("one", spec, one, solver, max_steps)], (poses, mode, True)
        if queued:
            job = (stacked, np.asarray(len(idx)), np.asarray(max_steps))
            parts = [_run("queue", spec, job, solver, None)]  # asynchronous
            return items, parts, (poses, mode, False)
        parts = []
        for d, dev in enumerate(jax.devices()):
            share = jax.tree_util.tree_map(lambda x, d=d: x[d * per:(d + 1) * per], stacked)
            if n_dev > 1:
                share = jax.device_put(share, dev)
            part = _run("batch", spec, share, solver, max_steps)  # asynchronous
            if serial:
                jax.block_until_ready(part)
            parts.append(part)
        return items, parts, (poses, mode, False)

    def collect(items, parts, how):
        poses, mode, single = how
        if single:
            out = [np.asarray(x)[None] for x in parts[0]]
        else:
            out = [np.concatenate([np.asarray(p[k]) for p in parts])
                   for k in range(len(parts[0]))]
        # the Jacobians' SVDs in one call (their padding rows are zero, so the singular
        # values and vectors are those of the contours' own rows)
        J = out[8][: len(items)]
        good = np.all(np.isfinite(J), axis=(1, 2))
        _, sv, vt = np.linalg.svd(np.where(good[:, None, None], J, 0.0), full_matrices=False)
        for lane, (i, st) in enumerate(items):
            one = tuple(x[lane] for x in out)
            r = _finish(contours[i], poses[lane], spec, free, one, 0.0, mode[lane] == "visible",
                        svd=(sv[lane], vt[lane]) if good[lane] else None)
            h = hidden_stage[st]
            if st in (FIRST, RETRY):
                results[h][i] = r
                if bar is not None and st == FIRST:
                    bar.update(1)
            else:  # a restart, or the fit as read from the retry's result: the better
                results[h][i] = _better(results[h][i], r)

    def wants_retry(i):  # the other tip hypothesis (see fit_contour)
        return tip == "auto" and _wants_tip_retry(results[False][i], contours[i], seen[i])

    def restart_from(i, h):
        """The other candidate pose when the fit of pass ``h`` ends badly, else None."""
        r = results[h][i]
        other = _other_pose(r, alts[h][i], inits[h][i]) if init is None else None
        if other is not None and _needs_restart(r):
            restart_pose[h][i] = other
            return other
        return None

    def after_retry(i):
        if restart_from(i, True) is not None:
            return [(i, RETRY_RESTART)]
        return [(i, HELD)] if results[True][i].converged else []  # as read, from the retry

    def advance(items):
        """The next stages after a round that solved ``items``."""
        stages: dict = {}
        for i, st in items:
            stages.setdefault(i, set()).add(st)
        nxt = []
        for i, done in stages.items():
            if FIRST in done:
                if restart_from(i, False) is not None:
                    nxt.append((i, RESTART))
                    if wants_retry(i):  # perhaps needed after the restart: solved beside it
                        nxt.append((i, RETRY))
                elif wants_retry(i):
                    nxt.append((i, RETRY))
            if RESTART in done:
                if RETRY in done:  # solved beside the restart: kept if still wanted
                    if wants_retry(i):
                        nxt += after_retry(i)
                    else:
                        results[True][i] = None
                elif wants_retry(i):
                    nxt.append((i, RETRY))
            elif RETRY in done:
                nxt += after_retry(i)
            if RETRY_RESTART in done and results[True][i].converged:
                nxt.append((i, HELD))
        return sorted(nxt)

    def run_all(items):
        # Pipelined: the next chunk's initial poses and problems are built, and the previous
        # chunk's results finished, while a chunk is being solved.
        pending = None
        for s in range(0, len(items), size):
            nxt = dispatch(items[s:s + size])
            if pending is not None:
                collect(*pending)
            pending = nxt
        if pending is not None:
            collect(*pending)

    restart_pose = {False: [None] * n, True: [None] * n}
    todo = [(i, FIRST) for i in range(n)]
    while todo:
        run_all(todo)
        todo = advance(todo)
    for i in range(n):
        if results[True][i] is not None:
            results[False][i] = _tip_choice(results[False][i], results[True][i])
    if bar is not None:
        bar.close()
    return results[False]


def _solve_batch(spec: _Spec, probs: _Problem, solver_name: str, max_steps: int):
    return jax.vmap(lambda p: _solve(spec, p, solver_name, max_steps))(probs)


#: Compile options of the fit programs: XLA's defaults.  Its cheapest backend settings
#: (``xla_backend_optimization_level=0``) compiled them only ~15 % faster and made every fit
#: about 1.5x slower (benchmarks/bench_fit.py, jax 0.10.2).
COMPILER_OPTIONS: dict = {}
_compiled: dict = {}


def _source_digest() -> str:
    """Digest of the code a fit program is traced from (invalidates exported programs)."""
    import hashlib
    import importlib.util
    from pathlib import Path

    import jtongue

    h = hashlib.sha256(jax.__version__.encode())
    # optimistix's version, without importing it (a compiled program does not need it)
    spec = importlib.util.find_spec("optimistix")
    if spec is not None and spec.origin is not None:
        h.update(Path(spec.origin).read_bytes())
    roots = [Path(__file__).parent, Path(jtongue.__file__).parent]
    names = ["_fit.py", "_solvers.py", "_outline.py", "field.py", "skeleton.py", "params.py",
             "topology.py"]
    for root in roots:
        for name in names:
            f = root / name
            if f.exists():
                h.update(f.read_bytes())
    return h.hexdigest()[:20]


def _export_path(key):
    import hashlib

    from jtongue._config import cache_dir

    folder = cache_dir() / "fit_programs"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    digest = hashlib.sha256((repr(key) + _source_digest()).encode()).hexdigest()[:32]
    return folder / f"{digest}.jaxexport"


def _export(flat, leaves):
    """``jax.export`` the program, allowing the LAPACK custom calls of the linear solves.

    Exports are only read back by the same jax build on the same machine (the file name holds a
    digest of the versions and the sources), so the custom calls' lack of a cross-version
    compatibility guarantee does not matter here.
    """
    import re

    checks: list = []
    for _ in range(8):
        try:
            return jax.export.export(jax.jit(flat), disabled_checks=checks)(*leaves)
        except ValueError as exc:
            names = set(re.findall(r"custom_call @(\w+)", str(exc)))
            new = [jax.export.DisabledSafetyCheck.custom_call(n) for n in sorted(names)]
            if not new:
                raise
            checks += new
    raise RuntimeError("could not export the fit program")  # pragma: no cover


def _compile_program(kind: str, spec: _Spec, prob: _Problem, solver_name: str, max_steps: int,
                     key):
    """Compile the fit program, from a serialized export when one exists.

    Tracing optimistix's solver in Python costs seconds; the traced program is serialized with
    :mod:`jax.export` next to the compilation cache, so a fresh process only deserializes it and
    takes the compiled code from the persistent cache.
    """
    leaves, treedef = jax.tree_util.tree_flatten(prob)
    fn = {"one": _solve, "batch": _solve_batch, "queue": _solve_queue}[kind]

    def flat(*xs):
        return fn(spec, jax.tree_util.tree_unflatten(treedef, xs), solver_name, max_steps)

    path = _export_path(key)
    exported = None
    if path is not None and path.exists():
        try:
            exported = jax.export.deserialize(bytearray(path.read_bytes()))
        except Exception:  # a stale or unreadable file, or no flatbuffers: trace again
            exported = None
    if exported is None:
        exported = _export(flat, leaves)
        if path is not None:
            try:
                from jtongue._io import write_bytes_atomic

                write_bytes_atomic(path, bytes(exported.serialize()))
            except (OSError, ValueError, ImportError):  # no flatbuffers: trace every process
                pass
    lowered = jax.jit(exported.call).lower(*leaves)
    try:
        exe = lowered.compile(COMPILER_OPTIONS)
    except Exception:  # pragma: no cover - an XLA build without these options
        exe = lowered.compile()
    return lambda p: exe(*jax.tree_util.tree_leaves(p))


def _run(kind: str, spec: _Spec, prob: _Problem, solver_name: str, max_steps: int):
    """Compile once per (kind, free set, solver, shapes) and run."""
    leaves = jax.tree_util.tree_leaves(prob)
    shapes = tuple((x.shape, str(x.dtype)) for x in leaves)
    shardings = tuple(str(getattr(x, "sharding", None)) for x in leaves)
    key = (kind, spec, solver_name, max_steps, shapes, shardings)
    exe = _compiled.get(key)
    if exe is None:
        exe = _compile_program(kind, spec, prob, solver_name, max_steps,
                               (kind, spec, solver_name, max_steps, shapes, shardings))
        _compiled[key] = exe
    return exe(prob)
