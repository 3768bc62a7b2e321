"""Sparse sensors (EMA) -> the whole tongue: :func:`fit_points` and :func:`fit_points_sequence`.

Electromagnetic articulography glues 2-6 coils to the tongue's upper surface along the
midline and records their positions.  A few points do not determine a tongue on their own;
a speaker does: its anatomy (thickness, rest lengths and widths, volume) is held fixed, and
the unknowns are the numbers of one pose (tip, orientation, two bends, three stretches; the
width scale follows from the volume), in the unconstrained variables of
:mod:`jtongue.speaker._variables`, so every iterate is a plausible tongue.  The residuals
are

* each sensor's position against the point of the model's median dorsal outline at the
  sensor's attachment distance (arc length, mm) behind the tip, divided by the sensor's
  standard deviation (``sensor_std_mm``);
* a Gaussian prior over the speaker's poses: the mean ``m`` and covariance ``C`` of the pose
  variables of all its poses, with a floor ``PRIOR_FLOOR**2`` added to the diagonal (so that
  a direction in which the poses do not vary is still allowed to move, and a speaker of one
  pose has a prior at all), as the whitened residual ``chol(C)^-1 (u - m)``;
* the palate's penetration penalty on the outline (as in the contour fits) and the
  half-width bound of the joint fit.

The width scale is not among the unknowns: it moves the midsagittal outline by hundredths of a
millimetre (the sensors do not see it), and is set after the solve so that every frame has
the speaker's volume (:meth:`Speaker.keep_volume`, one batched solve).  The solve has 8
unknowns.

The fit starts from the speaker's pose nearest to the sensors (by sensor residual), solved by
Levenberg-Marquardt; every frame of a sequence is one lane of one compiled, vmapped program
(frames padded to powers of two up to :data:`CHUNK`, then solved in chunks of that many;
sensors padded to :data:`MAX_SENSORS`).  Because the residuals are in units of their
standard deviations, ``(J^T J)^-1`` at the solution is the Laplace
approximation of the pose's posterior covariance: it gives the pose's standard deviations and,
pushed through the outline's Jacobian, the standard deviation of every outline point along the
outline's normal (``outline_std_mm``: small next to a sensor, large where no sensor is).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jtongue import InputError
from jtongue._config import float64
from jtongue._padding import bucket
from jtongue.geometry import Palate
from jtongue.geometry._outline import N_RAYS, RAY_TOL_MM, outline_points
from jtongue.model import MIDSAGITTAL_TOPOLOGY, ShapeParams, host_params, skeleton
from jtongue.speaker import Speaker
from jtongue.speaker._anatomy import skeleton_params
from jtongue.speaker._variables import (
    _POS_SCALE,
    N_POSE,
    POSE_NAMES,
    half_width_residual,
    pose_from_u,
    u_from_pose,
)

from ._result import FitResult
from ._settings import PALATE_SOFTNESS_MM, PALATE_WEIGHT

#: Attachment of the usual tongue sensors: mm of arc behind the tongue tip along the dorsum's
#: midline.  The conventions of the public EMA corpora, which place coils by landmark rather
#: than by a fixed distance:
#:
#: * MOCHA-TIMIT (Wrench 2000, "A multichannel articulatory database"): tongue tip coil
#:   5-10 mm behind the tip, blade about 20 mm behind it, dorsum about 20 mm behind the blade.
#: * mngu0 EMA (Richmond, Hoole & King 2011, Interspeech): T1 about 10 mm behind the tip, T3 as
#:   far back as the speaker tolerates, T2 midway.
#: * Haskins IEEE rate corpus (Tiede et al. 2017, JASA-EL): TT about 10 mm behind the apex,
#:   TR as far back as possible, TB (and TD) between.
#:
#: The values here are assumptions that follow these descriptions for an adult tongue: TT
#: 10 mm, TB 30 mm, TD 45 mm, TR 60 mm (the mngu0 names T1-T3 alias TT, TB, TD).  Give
#: ``attachments=`` with the distances measured on the speaker whenever they are known: a
#: 5 mm error in an attachment moves the fitted tongue along itself by about that much.
ATTACHMENTS_MM: dict[str, float] = {
    "TT": 10.0, "TB": 30.0, "TD": 45.0, "TR": 60.0,
    "T1": 10.0, "T2": 30.0, "T3": 45.0,
}
#: Sensors per frame the compiled program holds (fewer are padded and masked out).
MAX_SENSORS = 8
#: Frames are padded to powers of two from this count (one program serves short sequences)
#: ...
FRAME_BUCKET = 8
#: ... up to this many; longer sequences are solved in chunks of this many frames.
CHUNK = 64
#: Fewest sensors :func:`fit_points` accepts (one point leaves the orientation to the prior).
MIN_SENSORS = 2
#: Default standard deviation (mm) of a sensor's position: the tracking error of current
#: articulographs (about 0.3-0.5 mm RMS, Kroos 2012, JASA; Stella et al. 2013) plus what a
#: sagittal model misses of a coil glued to one side of the midline.
SENSOR_STD_MM = 0.5
#: Floor (in the pose variables' units: 0.03 is 0.3 mm of tip, about a degree of angle) of the
#: prior's standard deviation in every direction.
PRIOR_FLOOR = 0.03
#: Tolerances and step limit of the Levenberg-Marquardt solve.
POINTS_RTOL = 1e-6
MAX_STEPS = 100
#: Width (mm of sensor RMS distance) of the kernel that weighs the speaker's poses into each
#: frame's prior centre (:func:`_prior_centres`).
KERNEL_MM = 1.0
#: Tolerance (mm) of the palate check on the result: an outline point further outside the
#: palate than this is reported in the result's notes (the penalty holds fits in contact to
#: about 1 mm: Maeda's held-out shapes in its traced wall, up to 1.1 mm).
PALATE_NOTE_MM = 1.5


# ---------------------------------------------------------------------- the problem
class _Data(eqx.Module):
    """What one call's frames share (arrays)."""

    L: Any
    W: Any
    coronal: Any
    rho: Any
    V0: Any
    mean: Any  # (8,) mean of the speaker's pose variables but the width scale (reported)
    whiten: Any  # (8, 8) chol(C)^-1
    poses_u: Any  # (P, 9) the speaker's poses (the starts)
    arcs: Any  # (MAX_SENSORS,) attachment arc lengths (mm)
    sensor_std: Any
    palate: Any
    palate_weight: Any  # 0: no palate penalty


def _outline_of(u, d: _Data):
    tip, angles, stretch, width = pose_from_u(u)
    vec = skeleton_params(d.L, d.W, d.coronal, d.rho, d.V0, tip, angles, stretch, width)
    P = skeleton(ShapeParams.from_vector(vec))
    outline, ray_res = outline_points(P, d.rho, d.V0, MIDSAGITTAL_TOPOLOGY)
    return vec, P, outline, ray_res


def _at_arcs(outline, arcs):
    """Points of the outline (root -> tip) at arc lengths ``arcs`` behind its tip end."""
    back = outline[::-1]
    seg = jnp.sqrt(jnp.sum(jnp.diff(back, axis=0) ** 2, axis=1) + 1e-18)
    s = jnp.concatenate([jnp.zeros(1), jnp.cumsum(seg)])
    return jnp.stack([jnp.interp(arcs, s, back[:, 0]), jnp.interp(arcs, s, back[:, 1])], -1)


def _full_u(x, width_u):
    return jnp.concatenate([x, width_u[None]])


def _pieces(x, width_u, pts, mask, d: _Data, centre):
    """Residuals and outline (N_RAYS, 2) of the solve variables ``x`` (8,): the pose without
    its width scale, which the volume sets afterwards.  ``centre`` (8,) is the frame's prior
    centre (:func:`_prior_centres`)."""
    u = _full_u(x, width_u)
    vec, P, outline, ray_res = _outline_of(u, d)
    model = _at_arcs(outline, d.arcs)
    r_s = (mask[:, None] * (model - pts) / d.sensor_std).ravel()
    r_p = d.whiten @ (x - centre)
    ex = d.palate.midsagittal_excess(outline)
    r_pal = (d.palate_weight * PALATE_WEIGHT * PALATE_SOFTNESS_MM
             * jax.nn.softplus(ex / PALATE_SOFTNESS_MM) / math.sqrt(N_RAYS))
    r_w = half_width_residual(P, d.rho / d.V0)
    return jnp.concatenate([r_s, r_p, r_pal, r_w[None]]), outline, ray_res


def _linearized(x, width_u, pts, mask, d, centre):
    """Residuals, outline, both Jacobians and the rays' residuals at ``x`` (one primal pass,
    tangents batched)."""
    def f(xx):
        r, outline, ray_res = _pieces(xx, width_u, pts, mask, d, centre)
        return (r, outline), ray_res

    (r, outline), lin, ray_res = jax.linearize(f, x, has_aux=True)
    Jr, Jo = jax.vmap(lin, out_axes=-1)(jnp.eye(x.shape[0], dtype=x.dtype))
    return r, outline, Jr, Jo, ray_res


def _lm(x0, width_u, pts, mask, d, centre, max_steps: int):
    """Levenberg-Marquardt (Marquardt's diagonal scaling, Nielsen's damping update): each
    step one linearisation at the current point and one trial evaluation.  A small program
    (the field kernels appear in three places), which compiles in a fraction of the time
    optimistix's solver takes with these residuals."""
    def cost(r):
        return 0.5 * jnp.sum(r * r)

    def body(state):
        x, lam, nu, i, done, code = state
        r, _, J, _, _ = _linearized(x, width_u, pts, mask, d, centre)
        g = J.T @ r
        A = J.T @ J
        D = jnp.diag(A) + 1e-9
        step = -jnp.linalg.solve(A + lam * jnp.diag(D), g)
        x_new = x + step
        r_new = _pieces(x_new, width_u, pts, mask, d, centre)[0]
        c, c_new = cost(r), cost(r_new)
        predicted = -(g @ step) - 0.5 * step @ (A @ step)
        rho = (c - c_new) / jnp.maximum(predicted, 1e-30)
        ok = jnp.isfinite(c_new) & (c_new < c)
        lam2 = jnp.where(ok, lam * jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3),
                         lam * nu)
        nu2 = jnp.where(ok, 2.0, 2.0 * nu)
        x2 = jnp.where(ok, x_new, x)
        small = jnp.max(jnp.abs(step)) < POINTS_RTOL * (1.0 + jnp.max(jnp.abs(x)))
        flat = ok & (c - c_new <= POINTS_RTOL ** 2 * (1.0 + c))
        stuck = lam2 > 1e12
        # a lane that has finished keeps its state (the loop runs until every lane is done)
        def pick(a, b):
            return jnp.where(done, a, b)
        return (pick(x, x2), pick(lam, lam2), pick(nu, nu2), pick(i, i + 1),
                done | small | flat | stuck, pick(code, jnp.where(stuck, 2, 0)))

    def more(state):
        return (~state[4]) & (state[3] < max_steps)

    state = (x0, jnp.asarray(1e-3, x0.dtype), jnp.asarray(2.0, x0.dtype), jnp.asarray(0),
             jnp.asarray(False), jnp.asarray(0))
    x, _, _, steps, done, code = jax.lax.while_loop(more, body, state)
    return x, steps, jnp.where(done, code, 1)


def _program(max_steps: int):
    def one(pts, mask, u0, centre, d):
        width_u = u0[8]
        x, steps, code = _lm(u0[:8], width_u, pts, mask, d, centre, max_steps)
        ok = jnp.all(jnp.isfinite(x))
        x = jnp.where(ok, x, u0[:8])  # never NaN: the start
        r, outline, J, J_out, ray_res = _linearized(x, width_u, pts, mask, d, centre)
        model = _at_arcs(outline, d.arcs)
        return _full_u(x, width_u), outline, J, J_out, model, ray_res, code, steps, ok

    def run(pts, mask, u0, centre, d):
        return jax.vmap(one, in_axes=(0, 0, 0, 0, None))(pts, mask, u0, centre, d)

    return run


def _pose_points_traced(poses_u, d):
    return (jax.vmap(lambda uu: _at_arcs(_outline_of(uu, d)[2], d.arcs))(poses_u),)


_COMPILED: dict = {}


def _compiled(name, fn, args):
    """``fn(*args)``, compiled once per shapes (from a serialized export and the persistent
    cache when they hold it: :func:`fitting._cache.compile_exported`)."""
    from pathlib import Path

    from jtongue.speaker import _anatomy, _variables

    from ._cache import compile_exported

    leaves, treedef = jax.tree_util.tree_flatten(args)
    key = ("points", name, str(treedef),
           tuple((np.shape(x), str(np.asarray(x).dtype)) for x in leaves),
           bool(jax.enable_x64.value))
    exe = _COMPILED.get(key)
    if exe is None:
        def flat(*xs):
            return tuple(fn(*jax.tree_util.tree_unflatten(treedef, xs)))

        sources = (Path(__file__), Path(_anatomy.__file__), Path(_variables.__file__))
        exe = _COMPILED[key] = compile_exported(flat, leaves, key, sources)
    return exe(*leaves)


def _run(pts, mask, d: _Data, max_steps: int):
    # the start of every frame: the speaker's pose whose sensor points lie nearest
    pose_pts = np.asarray(_compiled("poses", _pose_points_traced, (d.poses_u, d))[0])
    cost = np.sum(mask[:, None, :, None] * (pose_pts[None] - pts[:, None]) ** 2, axis=(2, 3))
    u0 = d.poses_u[np.argmin(cost, axis=1)]
    centre = _prior_centres(cost, mask, d.poses_u)
    out = _compiled(("fit", int(max_steps)), _program(max_steps), (pts, mask, u0, centre, d))
    return (*out, u0)


def _prior_centres(cost: np.ndarray, mask: np.ndarray, poses_u: np.ndarray) -> np.ndarray:
    """(B, 8) prior centre of every frame: the speaker's poses averaged with Gaussian weights
    of their sensor points' RMS distance to the frame's sensors (:data:`KERNEL_MM`).

    The poses' covariance says how far the pose may move; this centre says where the parts
    the sensors do not see most likely are, given what they do see.  A single Gaussian about
    the mean of all poses instead pulls every unseen part towards the average tongue: with
    three sensors of a speaker's own /i/ the root ended 4.8 mm RMS off while the sensors
    matched to 0.07 mm."""
    n = np.maximum(mask.sum(axis=1), 1.0)[:, None]
    ms = cost / n  # mean squared distance per sensor, mm^2
    logw = -0.5 * (ms - ms.min(axis=1, keepdims=True)) / KERNEL_MM ** 2
    w = np.exp(logw)
    w /= w.sum(axis=1, keepdims=True)
    return w @ poses_u[:, :8]


# ---------------------------------------------------------------------- checks
def _speaker_of(speaker) -> Speaker:
    if speaker is None:
        from jtongue import presets

        return presets.speaker()
    if not isinstance(speaker, Speaker):
        raise InputError(f"speaker must be a jtongue.Speaker, got {type(speaker).__name__}")
    if not speaker.names:
        raise InputError(f"speaker {speaker.name!r} has no poses: the sensor fit needs them "
                         "for its start and its prior")
    return speaker


def _attachments(names: Sequence[str], attachments) -> np.ndarray:
    table = dict(ATTACHMENTS_MM)
    if attachments is not None:
        if not isinstance(attachments, Mapping):
            raise InputError("attachments must map sensor names to mm of arc behind the tip")
        for k, v in attachments.items():
            try:
                value = float(v)
            except (TypeError, ValueError) as exc:
                raise InputError(f"attachments[{k!r}] must be a number (mm), got {v!r}") from exc
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"attachments[{k!r}] must be a finite distance >= 0 mm, "
                                 f"got {value}")
            table[str(k)] = value
    unknown = [n for n in names if n not in table]
    if unknown:
        raise InputError(f"unknown sensor name(s) {unknown}: known are "
                         f"{', '.join(sorted(table))}; give attachments={{name: mm behind "
                         "the tip}} for others")
    return np.array([table[n] for n in names])


def _check_names(names) -> list[str]:
    names = [str(n) for n in names]
    if len(names) < MIN_SENSORS:
        raise InputError(f"points: {len(names)} sensor(s) given; the fit needs at least "
                         f"{MIN_SENSORS}")
    if len(names) > MAX_SENSORS:
        raise InputError(f"points: {len(names)} sensors given; at most {MAX_SENSORS}")
    if len(set(names)) != len(names):
        raise InputError(f"points: sensor names must be distinct, got {names}")
    return names


def _palate_of(palate, speaker: Speaker) -> tuple[Palate, float]:
    if palate is False:
        return speaker.palate, 0.0
    if palate is None:
        palate = speaker.palate
    if not isinstance(palate, Palate):
        raise InputError(f"palate must be a jtongue.Palate (or False), got "
                         f"{type(palate).__name__}")
    return jax.tree_util.tree_map(lambda x: np.asarray(x, dtype=np.float64), palate), 1.0


def pose_prior(speaker: Speaker, floor: float = PRIOR_FLOOR) -> tuple[np.ndarray, np.ndarray]:
    """Mean (9,) and covariance (9, 9) of the speaker's poses in the pose variables, with
    ``floor**2`` added to the diagonal: the Gaussian prior of :func:`fit_points`."""
    U = np.array([u_from_pose(speaker.pose(n)) for n in speaker.names])
    mean = U.mean(axis=0)
    cov = np.cov(U, rowvar=False) if len(U) > 1 else np.zeros((N_POSE, N_POSE))
    return mean, cov + floor ** 2 * np.eye(N_POSE)


def _data(speaker: Speaker, palate, arcs: np.ndarray, sensor_std_mm: float) -> _Data:
    a = speaker.anatomy
    mean, cov = pose_prior(speaker)
    # the width scale is not solved for (the volume sets it): the prior of the other eight
    mean, cov = mean[:8], cov[:8, :8]
    whiten = np.linalg.inv(np.linalg.cholesky(cov))
    U = np.array([u_from_pose(speaker.pose(n)) for n in speaker.names])
    pal, weight = _palate_of(palate, speaker)
    padded = np.zeros(MAX_SENSORS)
    padded[:len(arcs)] = arcs
    f = np.float64
    return _Data(L=np.asarray(a.rest_lengths, f), W=np.asarray(a.rest_widths, f),
                 coronal=np.asarray(a.coronal, f), rho=np.asarray(a.rho, f),
                 V0=np.asarray(a.V0, f),
                 mean=mean, whiten=whiten, poses_u=U, arcs=padded,
                 sensor_std=np.asarray(float(sensor_std_mm)), palate=pal,
                 palate_weight=np.asarray(weight))


def _frames(points, n_sensors: int) -> tuple[np.ndarray, np.ndarray]:
    """(T, S, 2) positions and (T, S) masks (a NaN sensor in a frame is left out)."""
    try:
        arr = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError("points must be numbers (mm)") from exc
    if arr.ndim != 3 or arr.shape[1] != n_sensors or arr.shape[2] not in (2, 3):
        raise InputError(f"points must have shape (T, {n_sensors}, 2) or (T, {n_sensors}, 3) "
                         f"(frames, sensors, mm), got {arr.shape}")
    if arr.shape[0] == 0:
        raise InputError("points: no frames given")
    xy = arr[:, :, :2]
    if np.any(np.isinf(xy)):
        raise InputError("points: infinite sensor positions")
    mask = np.all(np.isfinite(xy), axis=2)
    return np.where(mask[:, :, None], xy, 0.0), mask.astype(float)


# ---------------------------------------------------------------------- results
def _pose_std(u: np.ndarray, cov_u: np.ndarray) -> dict[str, float]:
    """Standard deviations of the pose in its own units (delta method: the map of each
    variable to its value is one-to-one, so its derivative is diagonal)."""
    from jtongue.speaker import BEND_RANGE, MAX_STRETCH, ORIENTATION_RANGE
    from jtongue.speaker._anatomy import WIDTH_SCALE_RANGE

    u = np.asarray(u, dtype=float)
    span = np.array([ORIENTATION_RANGE[1] - ORIENTATION_RANGE[0],
                     BEND_RANGE[1] - BEND_RANGE[0], BEND_RANGE[1] - BEND_RANGE[0]])
    sig = 1.0 / (1.0 + np.exp(-u[2:5]))
    sw = 1.0 / (1.0 + np.exp(-u[8]))
    d = np.concatenate([[_POS_SCALE, _POS_SCALE], span * sig * (1 - sig),
                        MAX_STRETCH * (1.0 - np.tanh(u[5:8]) ** 2),
                        [(WIDTH_SCALE_RANGE[1] - WIDTH_SCALE_RANGE[0]) * sw * (1 - sw)]])
    var = np.maximum(np.diag(cov_u), 0.0)
    return {k: float(abs(d[i]) * math.sqrt(var[i])) for i, k in enumerate(POSE_NAMES)}


def _normals(outline: np.ndarray) -> np.ndarray:
    t = np.gradient(outline, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    return np.stack([-t[:, 1], t[:, 0]], axis=1)


def _result(k: int, out, vec: np.ndarray, pts: np.ndarray, mask: np.ndarray, n: int,
            seconds: float, excess: float | None, speaker: Speaker) -> FitResult:
    u, outline, J, J_out, model, ray_res, code, steps, ok, u0 = (x[k] for x in out)
    keep = mask[:n] > 0.5
    dist = np.linalg.norm(model[:n] - pts[:n], axis=1)
    d_seen = dist[keep]
    finite = bool(ok) and np.all(np.isfinite(vec)) and np.all(np.isfinite(outline))
    params = host_params(vec, validate=False)
    notes: list[str] = []
    # Laplace: the residuals are in units of their standard deviations
    JtJ = J.T @ J
    try:
        cov = np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:  # pragma: no cover - the prior keeps it invertible
        cov = np.linalg.pinv(JtJ)
    sv = np.linalg.svd(J[: 2 * MAX_SENSORS], compute_uv=False)
    cov9 = np.zeros((N_POSE, N_POSE))
    cov9[:8, :8] = cov
    std = _pose_std(u, cov9)
    std.pop("width_scale")  # set by the volume, not by the sensors
    nrm = _normals(outline)
    Jn = np.einsum("ij,ijk->ik", nrm, J_out)
    outline_std = np.sqrt(np.maximum(np.einsum("ik,kl,il->i", Jn, cov, Jn), 0.0))
    code = int(code)
    rays_ok = float(np.max(ray_res)) <= RAY_TOL_MM
    seen = int(np.sum(keep))
    converged = bool(finite and code == 0 and rays_ok and seen >= MIN_SENSORS)
    if not finite:
        message = "solver produced non-finite values; returning the starting pose"
    elif seen < MIN_SENSORS:
        message = (f"only {seen} of {n} sensors have a position in this frame (at least "
                   f"{MIN_SENSORS} needed): the result is the prior's nearest pose")
    elif code != 0:
        from ._result import result_text

        message = "solver stopped without converging: " + result_text(code)
    elif not rays_ok:
        message = "model outline root finding did not converge on some rays"
    else:
        message = "converged"
    if excess is not None and finite:
        worst = float(excess)
        if worst > PALATE_NOTE_MM:
            notes.append(f"the fitted tongue lies {worst:.1f} mm outside the palate (are the "
                         "sensors in the palate's frame?)")
    init = host_params(_param_rows_of_u(speaker, u0[None])[0], validate=False)
    rms = float(np.sqrt(np.mean(d_seen ** 2))) if seen else float("inf")
    return FitResult(
        params=params, rms_mm=rms if finite else float("inf"),
        max_mm=float(d_seen.max()) if seen and finite else float("inf"),
        target_to_model_mm=dist, model_to_target_mm=np.zeros(0), converged=converged,
        result=code, message=message, steps=int(steps), seconds=seconds, free=POSE_NAMES[:8],
        singular_values=sv, std=std, model_contour_mm=outline, initial_params=init,
        target_mm=pts[:n].copy(), starts=1, tip_visible=True, outline_std_mm=outline_std,
        notes=notes,
    )


def _param_rows_of_u(speaker: Speaker, U: np.ndarray) -> np.ndarray:
    """Flat parameter rows (N, 23) of pose variables (N, 9) on the speaker's anatomy."""
    from jtongue.speaker._rows import param_rows

    return param_rows(speaker.anatomy, _host_pose_rows(U))


def _host_pose_rows(U: np.ndarray) -> np.ndarray:
    """:func:`pose_from_u` of rows (N, 9) on the host, as pose rows (tip, angles, stretches,
    width scale)."""
    from jtongue.speaker import BEND_RANGE, MAX_STRETCH, ORIENTATION_RANGE
    from jtongue.speaker._anatomy import WIDTH_SCALE_RANGE

    U = np.atleast_2d(np.asarray(U, dtype=float))
    lo = np.array([ORIENTATION_RANGE[0], BEND_RANGE[0], BEND_RANGE[0]])
    hi = np.array([ORIENTATION_RANGE[1], BEND_RANGE[1], BEND_RANGE[1]])
    sig = 1.0 / (1.0 + np.exp(-U[:, 2:5]))
    wlo, whi = WIDTH_SCALE_RANGE
    width = wlo + (whi - wlo) / (1.0 + np.exp(-U[:, 8:9]))
    return np.column_stack([_POS_SCALE * U[:, 0:2], lo + (hi - lo) * sig,
                            MAX_STRETCH * np.tanh(U[:, 5:8]), width])


# ---------------------------------------------------------------------- public
@float64
def fit_points_sequence(points, names: Sequence[str], *, speaker: Speaker | None = None,
                        palate: Palate | bool | None = None,
                        attachments: Mapping[str, float] | None = None,
                        sensor_std_mm: float = SENSOR_STD_MM,
                        max_steps: int = MAX_STEPS) -> list[FitResult]:
    """Fit the whole tongue to every frame of a sensor recording (one compiled program).

    Parameters
    ----------
    points : (T, S, 2) or (T, S, 3) array_like
        Sensor positions (mm) in the model frame: x anterior, y up, origin at the upper
        incisal edge (a third column, lateral, is ignored: the model's sensors lie on the
        midline).  A NaN position leaves that sensor out of that frame.
    names : sequence of str
        The ``S`` sensor names (2 to :data:`MAX_SENSORS`), each in :data:`ATTACHMENTS_MM` or
        ``attachments``.
    speaker : jtongue.Speaker, optional
        Whose tongue: its anatomy is held, its poses are the start and the prior.  Default
        :func:`jtongue.presets.speaker`.
    palate : Palate or False, optional
        Keep the tongue inside this palate (default: the speaker's); ``False``: no palate.
    attachments : mapping of str to float, optional
        Arc length (mm) behind the tip of sensors not in :data:`ATTACHMENTS_MM`, or other
        values for those that are.
    sensor_std_mm : float
        Standard deviation of a sensor position (mm): the weight of the data against the
        prior, and the scale of the reported uncertainties.
    max_steps : int
        Levenberg-Marquardt iterations per frame.

    Returns
    -------
    list of FitResult
        One per frame.  ``target_mm`` the sensors, ``target_to_model_mm`` each sensor's
        distance to its model point, ``rms_mm`` / ``max_mm`` over the sensors present,
        ``std`` the pose's posterior standard deviations (:data:`POSE_NAMES`),
        ``model_contour_mm`` the model's dorsal outline (root -> tip) and ``outline_std_mm``
        the standard deviation (mm) of each of its points along the outline's normal;
        ``notes`` says when the tongue ends outside the palate.  Never NaN.

    Raises
    ------
    jtongue.InputError
        Fewer than 2 or more than :data:`MAX_SENSORS` sensors, unknown or repeated names,
        a bad shape, infinite positions, a bad speaker, palate or standard deviation.
    """
    from ._settings import check_max_steps

    check_max_steps(max_steps)
    names = _check_names(names)
    if not (isinstance(sensor_std_mm, int | float) and math.isfinite(sensor_std_mm)
            and sensor_std_mm > 0):
        raise InputError(f"sensor_std_mm must be a positive number, got {sensor_std_mm!r}")
    speaker = _speaker_of(speaker)
    arcs = _attachments(names, attachments)
    xy, mask = _frames(points, len(names))
    t0 = time.perf_counter()
    d = _data(speaker, palate, arcs, sensor_std_mm)
    T, S = xy.shape[:2]
    # up to CHUNK frames: one lane each, padded to a power of two; longer sequences run the
    # CHUNK-lane program on successive chunks (the lanes of one program iterate until its
    # slowest frame has converged, so a chunk bounds what one slow frame costs)
    lanes = bucket(T, FRAME_BUCKET) if T <= CHUNK else CHUNK
    B = lanes * -(-T // lanes)
    pts = np.zeros((B, MAX_SENSORS, 2))
    m = np.zeros((B, MAX_SENSORS))
    pts[:T, :S], m[:T, :S] = xy, mask
    pts[T:], m[T:] = pts[0], m[0]  # padding frames repeat the first (same solver steps)
    outs = [_run(pts[i:i + lanes], m[i:i + lanes], d, max_steps) for i in range(0, B, lanes)]
    host = [np.concatenate([np.asarray(o[j]) for o in outs]) for j in range(len(outs[0]))]
    vecs = _param_rows_of_u(speaker, host[0])
    # the width scale of every frame from the speaker's volume (one batched, compiled solve;
    # the widths move the midsagittal outline by hundredths of a millimetre)
    if math.isfinite(speaker.volume_estimate_mm3):
        vecs[:T] = speaker.keep_volume(vecs[:T])
    seconds = (time.perf_counter() - t0) / T
    excess = [None] * T
    if float(d.palate_weight) > 0:  # the largest excess of every frame's outline, at once
        from jtongue.speaker._constriction import midsagittal_excess

        ex = midsagittal_excess(d.palate, host[1][:T].reshape(-1, 2))
        excess = list(np.max(ex.reshape(T, -1), axis=1))
    results = [_result(k, host, vecs[k], pts[k], m[k], S, seconds, excess[k], speaker)
               for k in range(T)]
    for k, r in enumerate(results):
        for note in r.notes:
            warnings.warn(f"fit_points (frame {k}): {note}" if T > 1 else f"fit_points: {note}",
                          UserWarning, stacklevel=3)
    return results


@float64
def fit_points(points_mm: Mapping[str, Any], *, speaker: Speaker | None = None,
               palate: Palate | bool | None = None,
               attachments: Mapping[str, float] | None = None,
               sensor_std_mm: float = SENSOR_STD_MM, max_steps: int = MAX_STEPS) -> FitResult:
    """Fit the whole tongue to 2-8 named sensor positions of one frame.

    Parameters
    ----------
    points_mm : mapping of str to (2,) or (3,) array_like
        Sensor name (``TT``, ``TB``, ``TD``, ... see :data:`ATTACHMENTS_MM`) -> position (mm)
        in the model frame (x anterior, y up, origin at the upper incisal edge; a lateral
        third value is ignored).
    speaker, palate, attachments, sensor_std_mm, max_steps
        As :func:`fit_points_sequence`.

    Returns
    -------
    FitResult
        As one frame of :func:`fit_points_sequence`.

    Raises
    ------
    jtongue.InputError
        As :func:`fit_points_sequence`; also a position that is not 2 or 3 finite numbers.
    """
    if not isinstance(points_mm, Mapping):
        raise InputError("points_mm must map sensor names to positions (mm)")
    names = _check_names(list(points_mm))
    rows = []
    for n in names:
        try:
            p = np.asarray(points_mm[n], dtype=float).ravel()
        except (TypeError, ValueError) as exc:
            raise InputError(f"points_mm[{n!r}] must be 2 or 3 numbers (mm)") from exc
        if p.shape not in ((2,), (3,)) or not np.all(np.isfinite(p)):
            raise InputError(f"points_mm[{n!r}] must be 2 or 3 finite numbers (mm), got "
                             f"{p.tolist()}")
        rows.append(p[:2])
    return fit_points_sequence(np.array(rows)[None], names, speaker=speaker, palate=palate,
                               attachments=attachments, sensor_std_mm=sensor_std_mm,
                               max_steps=max_steps)[0]


def sensor_points_on(params: ShapeParams, arcs_mm: Sequence[float]) -> np.ndarray:
    """Points (S, 2) of the model's dorsal outline at ``arcs_mm`` behind its tip (the model
    points the sensors are fitted to)."""
    P = skeleton(params)
    outline, _ = outline_points(P, params.rho, params.V0, MIDSAGITTAL_TOPOLOGY)
    return np.asarray(_at_arcs(outline, jnp.asarray(arcs_mm, dtype=float)))


def contour_points_at(contour_mm, arcs_mm: Sequence[float]) -> np.ndarray:
    """Points (S, 2) of a measured contour (root -> tip, tip last) at ``arcs_mm`` of arc
    behind its anterior end: where sensors glued at those distances would be."""
    c = np.asarray(contour_mm, dtype=float)[::-1]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
    a = np.asarray(arcs_mm, dtype=float)
    if np.any(a > s[-1]):
        raise InputError(f"attachment {float(a.max()):.1f} mm is beyond the contour's "
                         f"{s[-1]:.1f} mm of arc")
    return np.stack([np.interp(a, s, c[:, 0]), np.interp(a, s, c[:, 1])], axis=1)


__all__ = ["ATTACHMENTS_MM", "MAX_SENSORS", "SENSOR_STD_MM", "contour_points_at",
           "fit_points", "fit_points_sequence", "pose_prior", "sensor_points_on"]
