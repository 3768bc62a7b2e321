"""Joint fits of one speaker's contours: one anatomy, one volume, one pose per shape.

:func:`fit_speaker` solves every contour of a speaker together.  The unknowns are the shared
anatomy (thickness, median rest lengths, lateral rest widths, volume: 8 numbers) and one pose
per shape (tip, orientation, two bends, three stretches, width scale: 9 numbers), in the
unconstrained variables of :mod:`jtongue.speaker._variables`, so every iterate is a plausible
tongue.  Each shape's residuals are the single fit's two-sided data residuals
(:mod:`fitting._problem`), its palate penalty, its volume condition ``log(V_k / V) = 0`` with
the lateral widths free to take up the change, and weak priors on its stretches and width
scale; the anatomy has a weak prior on the rest widths (which the midsagittal plane barely
sees).  The problem is solved with optimistix's Levenberg-Marquardt on its block structure
(:mod:`fitting._structured`).

The start: every contour is first fitted on its own (:func:`fit_contours`, which also decides
per contour whether it reaches the tip); the anatomy starts from the medians of those fits and
each pose from its own fit.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jtongue import InputError
from jtongue._config import float64
from jtongue._padding import bucket
from jtongue.geometry import Palate, sagittal_section
from jtongue.geometry._outline import nearest_on_polyline
from jtongue.model import FIELD_INFO, ShapeParams, host_vector, skeleton
from jtongue.speaker import Anatomy, Speaker
from jtongue.speaker._anatomy import (
    MIN_REST_MM,
    plausibility_violations,
    pose_from_params,
    skeleton_params,
)
from jtongue.speaker._constriction import midsagittal_excess
from jtongue.speaker._variables import (
    ANATOMY_NAMES,
    N_POSE,
    POSE_NAMES,
    anatomy_from_v,
    half_width_residual,
    pose_from_u,
    pose_of_u,
    u_from_pose,
    v_from_anatomy,
    volume_estimate,
    volume_estimates,
)

from ._api import fit_contours
from ._contour import prepare_contours
from ._problem import (
    _pieces_of,
    _problems,
    _spec,
    data_residuals,
    fit_polyline,
    padded_length,
    palate_residuals,
)
from ._settings import DEFAULT_FREE

#: Weight of each shape's volume condition ``log(V_k / V)``: a 1 % volume error costs as much
#: as a 0.5 mm RMS misfit, so the widths (which the contour barely sees) take up the change.
VOLUME_WEIGHT = 50.0
#: Prior weights (per unit of the solver variable) on each pose's stretches and width scale,
#: and on the anatomy's log rest widths about the neutral tongue's.
STRETCH_PRIOR = 0.1
WIDTH_PRIOR = 0.1
REST_WIDTH_PRIOR = 0.05
#: Weak priors on the bounded variables (angle logits about the middle of their ranges, the
#: rest lengths' logs about the neutral tongue's): where the data push a variable towards a
#: bound its derivative vanishes and, without them, the solver walks off towards the bound in
#: ever longer steps that change nothing and never meet the step tolerance.
ANGLE_PRIOR = 0.02
REST_LENGTH_PRIOR = 0.02
#: Tolerance of the joint solve (optimistix's Cauchy criterion on the variables and on every
#: residual).  Looser than a single fit's 1e-5: the joint problem has hundreds of times more
#: residuals, and the criterion holds each of them (the heavily weighted volume conditions
#: included) to it; 1e-4 in the solver variables is 1 micrometre of tip position.
JOINT_RTOL = 1e-4
#: Range (mm) of the starting thickness taken from the one-by-one fits.
THICKNESS_START_MM = (6.0, 18.0)
#: Contours whose arc lengths differ by more than this factor are taken for mixed-up units.
SCALE_RATIO_LIMIT = 3.0
#: Shape counts are padded to a power of two (at least this) so that speakers of similar size
#: share one compiled program.
MIN_SHAPES_PADDED = 4


@dataclass
class SpeakerFit:
    """Outcome of :func:`fit_speaker` (failure is a value: ``converged`` and ``message``).

    Attributes
    ----------
    speaker : jtongue.Speaker
        The anatomy, the palate and one pose per shape.
    rms_mm, max_mm : dict
        Per shape: two-sided RMS and maximum distance between the target and the model's own
        midsagittal section over the target's extent (:func:`section_distances`).
    converged : bool
        The solver reported success and every result is finite.
    message : str
    steps : int
        Iterations of the joint solve.
    seconds : float
        Wall time of the whole fit (the one-by-one starts included).
    shared_std : dict
        Laplace-approximation standard deviation of the anatomy: ``thickness`` (mm),
        ``rest_l1..3`` and ``rest_w1..3`` (mm), ``volume`` (mm^3).
    pose_std : dict
        Per shape: standard deviation of ``x0``, ``y0`` (mm), ``a1..a3`` (rad),
        ``stretch1..3`` and ``width_scale``.
    volumes_mm3 : dict
        Per shape: mesh volume (1 mm marching cubes).
    violations : dict
        Per shape: plausibility violations (:func:`jtongue.speaker.plausibility_violations`;
        empty lists by construction).
    independent : dict
        Per shape: the one-by-one :class:`FitResult` the joint fit started from.
    """

    speaker: Speaker
    rms_mm: dict[str, float]
    max_mm: dict[str, float]
    converged: bool
    message: str
    steps: int
    seconds: float
    shared_std: dict[str, float]
    pose_std: dict[str, dict[str, float]]
    volumes_mm3: dict[str, float]
    violations: dict[str, list[str]] = field(default_factory=dict)
    independent: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def volume_spread(self) -> float:
        """``(max - min) / mean`` of :attr:`volumes_mm3`."""
        v = np.array(list(self.volumes_mm3.values()))
        return float((v.max() - v.min()) / v.mean())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the speaker itself is :meth:`Speaker.to_json`)."""
        return {"rms_mm": self.rms_mm, "max_mm": self.max_mm, "converged": self.converged,
                "message": self.message, "steps": self.steps, "seconds": self.seconds,
                "shared_std": self.shared_std, "pose_std": self.pose_std,
                "volumes_mm3": self.volumes_mm3, "volume_spread": self.volume_spread,
                "violations": self.violations}


# ---------------------------------------------------------------------- distances
def section_distances(params: ShapeParams, target_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided distances between a target contour and the model's own midsagittal section.

    Returns ``(target -> model, model -> target)``: the distance of every target point to the
    closed section (:func:`jtongue.sagittal_section`), and of every point of the section over
    the target's extent to the target.  The section over the target's extent is the arc of
    the section between the points nearest to the target's two ends, of the two arcs the one
    closer to the target (the upper surface; the other runs under the tongue), so no
    assumption about the skeleton's shape enters.
    """
    T = np.asarray(target_mm, dtype=float)
    sec = sagittal_section(params, spacing_mm=0.5)
    closed = np.concatenate([sec, sec[:1]])
    d_t = nearest_on_polyline(T, closed)[0]
    i0 = int(np.argmin(((sec - T[0]) ** 2).sum(1)))
    i1 = int(np.argmin(((sec - T[-1]) ** 2).sum(1)))
    n = len(sec)
    forward = sec[np.arange(i0, i0 + (i1 - i0) % n + 1) % n]
    backward = sec[np.arange(i0, i0 - (i0 - i1) % n - 1, -1) % n]
    best = None
    for arc in (forward, backward):
        if len(arc) < 2:
            continue
        d_m, _, k, t = nearest_on_polyline(arc, T)
        s = k + t
        inside = (s > 1e-6) & (s < len(T) - 1 - 1e-6)
        score = float(np.median(d_m))
        if best is None or score < best[0]:
            best = (score, d_m[inside])
    return d_t, best[1] if best is not None else np.zeros(0)


def two_sided(params: ShapeParams, target_mm: np.ndarray) -> tuple[float, float]:
    """``(rms, max)`` of :func:`section_distances` (mm)."""
    d_t, d_m = section_distances(params, target_mm)
    both = np.concatenate([d_t, d_m])
    return float(np.sqrt(np.mean(both ** 2))), float(both.max())


# ---------------------------------------------------------------------- the joint problem
class _Joint(eqx.Module):
    """Data of the joint problem besides the variables (arrays; stacked per shape)."""

    probs: Any  # the stacked single-fit problems (fitting._problem._Problem)
    active: Any  # (K,) 1.0 for a real shape, 0.0 for padding
    vol_scale: Any  # (K,) mesh volume over estimate, per shape (calibration)
    rho: Any
    coronal: Any  # (3,)
    log_widths0: Any  # (3,) prior centre of the log rest widths
    log_lengths0: Any  # (3,) prior centre of log(rest length - MIN_REST_MM)
    u_pad: Any  # (K, 9) pose variables the padding shapes are held at


def _shape_residuals(v, u, prob, active, vol_scale, u_pad, spec, rho, coronal):
    L, W, V0, volume = anatomy_from_v(v, rho, coronal)
    tip, angles, stretch, width = pose_from_u(u)
    vec = skeleton_params(L, W, coronal, rho, V0, tip, angles, stretch, width)
    params = ShapeParams.from_vector(vec)
    params, outline, d_t, d_m, inside, ray_res = _pieces_of(params, spec, prob)
    r_t, r_m = data_residuals(prob, d_t, d_m, inside)
    parts = [r_t, r_m]
    if spec.palate:
        parts.append(palate_residuals(prob, outline))
    P = skeleton(params)
    est = volume_estimate(P, rho, V0)
    parts.append(VOLUME_WEIGHT * (jnp.log(est * vol_scale) - jnp.log(volume))[None])
    parts.append(half_width_residual(P, rho / V0)[None])
    parts.append(ANGLE_PRIOR * u[2:5])
    parts.append(STRETCH_PRIOR * u[5:8])
    parts.append(WIDTH_PRIOR * u[8:9])
    r = jnp.concatenate(parts) * active
    # a padding shape is held at its start by a weak tie (its block stays invertible)
    r = jnp.concatenate([r, (1.0 - active) * 1e-3 * (u - u_pad)])
    return r, (vec, outline, d_t, d_m, inside, ray_res, est)


def _joint_fn(spec):
    def fn(y, joint: _Joint):
        v, U = y
        R, aux = jax.vmap(_shape_residuals, in_axes=(None, 0, 0, 0, 0, 0, None, None, None))(
            v, U, joint.probs, joint.active, joint.vol_scale, joint.u_pad, spec, joint.rho,
            joint.coronal)
        r_s = jnp.concatenate([REST_WIDTH_PRIOR * (v[4:7] - joint.log_widths0),
                               REST_LENGTH_PRIOR * (v[1:4] - joint.log_lengths0)])
        return (R, r_s), aux
    return fn


_PROGRAMS: dict[Any, Any] = {}


def _joint_program(spec, max_steps: int):
    """The joint solve and, at its solution, the blocks of the covariance, as one function of
    the variables and the problem data returning a flat tuple of arrays."""
    import optimistix as optx

    from ._structured import StructuredLevenbergMarquardt, block_covariance, block_normal

    fn = _joint_fn(spec)
    solver = StructuredLevenbergMarquardt(rtol=JOINT_RTOL, atol=JOINT_RTOL)

    def run(y0, joint):
        sol = optx.least_squares(fn, solver, y0, args=joint, has_aux=True,
                                 max_steps=max_steps, throw=False)
        y = sol.value
        res, lin, aux = jax.linearize(lambda yy: fn(yy, joint), y, has_aux=True)
        var_shared, var_local = block_covariance(block_normal(lin, res, y))
        return (*y, *res, *aux, sol.result._value, sol.stats["num_steps"], var_shared,
                var_local)

    return run


def _solve(spec, max_steps: int, y0, joint):
    """Run the joint program (compiled once per problem size, traced once per installation:
    see :func:`fitting._cache.compile_exported`).  Returns ``(y, res, aux, result, steps,
    var_shared, var_local)``."""
    from pathlib import Path

    from jtongue.speaker import _anatomy, _variables

    from . import _structured
    from ._cache import compile_exported

    args = (y0, joint)
    leaves, treedef = jax.tree_util.tree_flatten(args)
    shapes = tuple((np.shape(x), str(np.asarray(x).dtype)) for x in leaves)
    key = ("speaker", spec, int(max_steps), shapes, bool(jax.enable_x64.value))
    exe = _PROGRAMS.get(key)
    if exe is None:
        program = _joint_program(spec, max_steps)

        def flat(*xs):
            return tuple(program(*jax.tree_util.tree_unflatten(treedef, xs)))

        sources = tuple(Path(m.__file__) for m in (_anatomy, _variables, _structured))
        exe = _PROGRAMS[key] = compile_exported(flat, leaves, key,
                                                (Path(__file__), *sources))
    out = exe(*leaves)
    v, U, R, r_s = out[:4]
    aux = out[4:11]
    result, steps, var_s, var_l = out[11:]
    return (v, U), (R, r_s), aux, result, steps, var_s, var_l


# ---------------------------------------------------------------------- checks
def _checked_contours(contours) -> tuple[list[str], list[np.ndarray]]:
    if isinstance(contours, Mapping):
        items = list(contours.items())
    else:
        try:
            items = [(n, c) for n, c in contours]
        except (TypeError, ValueError) as exc:
            raise InputError("contours must map shape names to (N, 2) arrays of mm") from exc
    if not items:
        raise InputError("contours: no contours given")
    names = [str(n) for n, _ in items]
    seen: set[str] = set()
    for n in names:
        if not n:
            raise InputError("contours: every shape needs a non-empty name")
        if n in seen:
            raise InputError(f"contours: the name {n!r} is given twice")
        seen.add(n)
    return names, [np.asarray(c, dtype=float) for _, c in items]


def _check_scales(names, prepared) -> None:
    lengths = np.array([c.arc_length for c in prepared])
    i, j = int(np.argmin(lengths)), int(np.argmax(lengths))
    if lengths[j] > SCALE_RATIO_LIMIT * lengths[i]:
        raise InputError(
            f"contours of very different scale: {names[j]!r} is {lengths[j]:.1f} mm long, "
            f"{names[i]!r} {lengths[i]:.1f} mm (more than {SCALE_RATIO_LIMIT:g}x): are the "
            "units mixed up (mm, cm, pixels)?  A speaker's contours share one frame in mm")


def _check_palate(palate: Palate, names, prepared) -> None:
    """A palate below the tongue (another frame, flipped axes) is a mistake in the input."""
    for n, c in zip(names, prepared, strict=True):
        ex = midsagittal_excess(palate, c.points)
        frac = float(np.mean(ex > 3.0))
        if frac > 0.2:
            raise InputError(
                f"palate: {100 * frac:.0f} % of contour {n!r} lies more than 3 mm outside the "
                "palate (its outline runs below the tongue); palate and contours must share "
                "one frame")


# ---------------------------------------------------------------------- the fit
@float64
def fit_speaker(contours, palate: Palate | None = None, *, max_steps: int = 100,
                tip: str = "auto", name: str = "speaker") -> SpeakerFit:
    """Fit one speaker's contours jointly: one anatomy, one volume, one pose per shape.

    Parameters
    ----------
    contours : mapping of str to (N, 2) array_like
        Shape name -> midsagittal contour (mm) of one speaker, all in one frame (any
        placement; root -> tip or tip -> root).  Also accepted: a sequence of
        ``(name, contour)`` pairs.
    palate : Palate, optional
        The speaker's palate (:meth:`Palate.from_contour`) in the contours' frame; the fits
        are kept inside it (no outline point beyond it by more than 0.3 mm).  Default: no
        palate constraint, and the speaker gets :meth:`Palate.default`.
    max_steps : int
        Iterations of the joint solve.
    tip : {"auto", "visible", "missing"}
        Whether the contours reach the tip (as :func:`fit_contour`); ``"auto"`` decides per
        contour in its one-by-one start fit.
    name : str
        The speaker's name.

    Returns
    -------
    SpeakerFit
        Never NaN; a solve that does not converge says so in ``converged`` / ``message``.

    Raises
    ------
    jtongue.InputError
        No contours, duplicate or empty names, a bad contour (named), contours of very
        different scale (mixed-up units), a palate outline below the tongue.

    Warns
    -----
    UserWarning
        A single contour: it is fitted, but it says nothing about the anatomy.
    """
    from ._settings import check_max_steps, check_tip

    t0 = time.perf_counter()
    check_max_steps(max_steps)
    check_tip(tip)
    names, arrays = _checked_contours(contours)
    prepared = prepare_contours(arrays, names)
    if len(names) == 1:
        warnings.warn("fit_speaker: a single contour is fitted, but one shape says nothing "
                      "about the speaker's anatomy (thickness, rest lengths): fit several",
                      UserWarning, stacklevel=2)
    _check_scales(names, prepared)
    if palate is not None:
        if not isinstance(palate, Palate):
            raise InputError(f"palate must be a jtongue.Palate, got {type(palate).__name__}")
        _check_palate(palate, names, prepared)

    # 1. one by one: the start, and each contour's tip hypothesis
    singles = fit_contours(arrays, palate=palate, tip=tip)
    K = len(names)
    thick = np.array([float(r.params.rho) / float(r.params.V0) for r in singles])
    t_start = float(np.clip(np.median(thick), *THICKNESS_START_MM))
    lengths = np.array([[float(r.params.l1), float(r.params.l2), float(r.params.l3)]
                        for r in singles])
    neutral = ShapeParams.default()
    anatomy = Anatomy.from_params(neutral.replace(V0=float(neutral.rho) / t_start))
    anatomy = anatomy.replace(rest_lengths=np.maximum(np.median(lengths, axis=0), 8.0))
    poses = [pose_from_params(anatomy, r.params) for r in singles]

    # 2. the joint problem
    spec = _spec(DEFAULT_FREE, True, palate is not None)
    Kp = bucket(K, MIN_SHAPES_PADDED)
    polylines = [fit_polyline(c) for c in prepared]
    n_target = padded_length(max(len(c.points) for c in prepared))
    n_dense = padded_length(max(len(p[1]) for p in polylines))
    order = list(range(K)) + [0] * (Kp - K)
    inits = [ShapeParams.default()] * Kp
    tips = ["visible" if singles[i].tip_visible else "missing" for i in order]
    probs = _problems([prepared[i] for i in order], inits, spec, palate, n_target, n_dense,
                      tips, polylines=[polylines[i] for i in order])
    U0 = np.array([u_from_pose(poses[i]) for i in order])
    rho = float(anatomy.rho)
    starts = [ShapeParams.from_vector(skeleton_params(*_anatomy_arrays(anatomy),
                                                      *pose_from_u(jnp.asarray(U0[k]))))
              for k in range(K)]
    est0 = np.asarray(volume_estimates(jnp.stack([skeleton(p) for p in starts]),
                                       jnp.full(K, anatomy.thickness_mm)))
    v0 = v_from_anatomy(anatomy, float(np.median(est0)))
    joint = _Joint(
        probs=probs, active=np.array([1.0] * K + [0.0] * (Kp - K)),
        vol_scale=np.ones(Kp), rho=np.asarray(rho), coronal=np.asarray(anatomy.coronal),
        log_widths0=np.log(np.asarray(anatomy.rest_widths)),
        log_lengths0=_NEUTRAL_LOG_LENGTHS, u_pad=U0,
    )
    y, res, aux, result, steps, var_s, var_l = _solve(spec, max_steps, (v0, U0), joint)
    # 3. calibrate the volume estimate on the fitted shapes' meshes and solve once more when
    # their mesh volumes still differ (the estimate's bias varies by a few tenths of a per cent)
    vecs = np.asarray(aux[0])[:K]
    volumes = _mesh_volumes(vecs)
    ratio = volumes / np.asarray(aux[6])[:K]
    total_steps = int(steps)
    if (volumes.max() - volumes.min()) / volumes.mean() > 0.005:
        scale = np.ones(Kp)
        scale[:K] = ratio / ratio.mean()
        joint = eqx.tree_at(lambda j: j.vol_scale, joint, scale)
        y, res, aux, result, steps, var_s, var_l = _solve(spec, max_steps, y, joint)
        total_steps += int(steps)
        vecs = np.asarray(aux[0])[:K]
        volumes = _mesh_volumes(vecs)
        ratio = volumes / np.asarray(aux[6])[:K]
    v_opt, U_opt = (np.asarray(a) for a in y)
    finite = bool(np.all(np.isfinite(v_opt)) and np.all(np.isfinite(U_opt)))
    code = int(result)
    if not finite:  # never NaN: fall back to the start
        v_opt, U_opt = v0, U0
        vecs = np.array([host_vector(r.params) for r in singles])
    L, W, V0, _ = (np.asarray(a, dtype=float) for a in anatomy_from_v(
        jnp.asarray(v_opt), rho, anatomy.coronal))
    fitted_anatomy = Anatomy(L, W, anatomy.coronal, rho, float(V0),
                             volume_mm3=float(np.mean(volumes)))
    pose_objs = {n: pose_of_u(U_opt[k]) for k, n in enumerate(names)}
    speaker = Speaker(fitted_anatomy, pose_objs, palate=palate, name=name,
                      volume_scale=float(np.mean(ratio)))
    rms, mx, viol = {}, {}, {}
    for k, n in enumerate(names):
        p = speaker.params(n)
        rms[n], mx[n] = two_sided(p, prepared[k].points)
        viol[n] = plausibility_violations(p, rest_lengths=L)
    # uncertainties (Laplace approximation): residual variance per data point
    n_pts = float(np.mean([len(c.points) for c in prepared]))
    sigma2 = float(np.mean([r ** 2 for r in rms.values()]))
    shared_std = _shared_std(v_opt, np.sqrt(np.maximum(np.asarray(var_s), 0) * sigma2 / n_pts),
                             rho)
    pose_std = {n: _pose_std(U_opt[k], np.sqrt(np.maximum(np.asarray(var_l)[k], 0)
                                                * sigma2 / n_pts))
                for k, n in enumerate(names)}
    converged = finite and code == 0
    message = ("converged" if converged else
               "solver produced non-finite values; returning the one-by-one start"
               if not finite else f"joint solve stopped without converging (code {code})")
    return SpeakerFit(
        speaker=speaker, rms_mm=rms, max_mm=mx, converged=converged, message=message,
        steps=total_steps, seconds=time.perf_counter() - t0, shared_std=shared_std,
        pose_std=pose_std, volumes_mm3={n: float(volumes[k]) for k, n in enumerate(names)},
        violations=viol, independent=dict(zip(names, singles, strict=True)),
    )


_NEUTRAL_LOG_LENGTHS = np.log(np.array([FIELD_INFO[k].default for k in ("l1", "l2", "l3")])
                              - MIN_REST_MM)


def _anatomy_arrays(anatomy: Anatomy):
    return (jnp.asarray(anatomy.rest_lengths), jnp.asarray(anatomy.rest_widths),
            jnp.asarray(anatomy.coronal), jnp.asarray(anatomy.rho), jnp.asarray(anatomy.V0))


def _mesh_volumes(vecs: np.ndarray) -> np.ndarray:
    from jtongue.model import host_params
    from jtongue.tessellate import tessellate

    return np.array([tessellate(host_params(v), spacing_mm=1.0).volume for v in vecs])


def _shared_std(v, std_v, rho) -> dict[str, float]:
    # delta method: d(value) / d(variable) at the solution
    t = rho / math.exp(v[0])
    d = np.concatenate([[t], np.exp(v[1:4]), np.exp(v[4:7]), [math.exp(v[7])]])
    return {k: float(abs(d[i]) * std_v[i]) for i, k in enumerate(ANATOMY_NAMES)}


def _pose_std(u, std_u) -> dict[str, float]:
    eps = 1e-6
    d = np.empty(N_POSE)
    base = np.concatenate([np.asarray(x).ravel() for x in pose_from_u(jnp.asarray(u))])
    for j in range(N_POSE):
        du = np.array(u, dtype=float)
        du[j] += eps
        moved = np.concatenate([np.asarray(x).ravel() for x in pose_from_u(jnp.asarray(du))])
        d[j] = (moved[j] - base[j]) / eps
    return {k: float(abs(d[j]) * std_u[j]) for j, k in enumerate(POSE_NAMES)}


__all__ = ["SpeakerFit", "fit_speaker", "section_distances", "two_sided"]
