"""Acoustic inversion: the tongue pose of a speaker whose tract has given formants.

Many tongue shapes give the same F1-F3, so the problem is regularised toward the speaker's own
poses: the unknowns are the 8 pose variables ``u`` of :mod:`jtongue.speaker._variables` (tip,
orientation, bends, stretches; the width scale stays the reference pose's) on the speaker's
anatomy, and the residuals are

* ``(log F_k(u) - log F_k*) / FORMANT_REL_STD`` for the first ``n`` formants (a 2 % formant
  uncertainty per unit), and
* ``prior_weight (u - u_ref)``: the reference is the speaker's pose whose formants are nearest
  the target (log distance), and each solve starts from it.

Levenberg-Marquardt with forward-mode Jacobians (8 tangents through the area function and the
tube) solves it; the Laplace approximation ``(J^T J)^-1`` at the optimum gives the standard
deviation of each pose variable (large: the formants do not determine it).  Starting from the
next-nearest poses gives other solutions; those whose formants match as well and whose tongues
differ by more than :data:`DISTINCT_MM` are reported as distinct.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jtongue import InputError, Palate, ShapeParams, acoustics as ac
from jtongue.speaker import Speaker, pose_params
from jtongue.speaker._anatomy import Pose
from jtongue.speaker._variables import POSE_NAMES, pose_from_u, u_from_pose

#: Relative formant uncertainty per residual unit.
FORMANT_REL_STD = 0.02
#: Default weight of the pull toward the reference pose (per unit of ``u``).
PRIOR_WEIGHT = 0.3
#: Tongues whose grid-line widths differ by more than this RMS (mm) count as distinct.
DISTINCT_MM = 2.0
#: How many of the speaker's nearest poses start a solve.
STARTS = 3
N_FREE = 8


@dataclass
class FormantFit:
    """Outcome of :func:`fit_formants` for one formant target.

    Attributes
    ----------
    params : ShapeParams
        The recovered tongue.
    pose : Pose
        Its pose on the speaker's anatomy.
    formants_hz : (n,) array
        The recovered tract's formants.
    target_hz : (n,) array
    rel_error : (n,) array
        ``formants_hz / target_hz - 1``.
    reference : str
        The speaker's pose the solve was regularised toward.
    std : dict
        Laplace standard deviation of each pose variable (``x0``, ``y0`` in mm, angles in rad,
        stretches as fractions).
    converged : bool
    alternatives : list of FormantFit
        Other solutions as good (formants within 2 %) whose tongues differ by more than
        :data:`DISTINCT_MM` RMS.
    widths_mm : (L,) array
        The tract's width on each grid line (what the acoustics sees of the tongue).
    """

    params: ShapeParams
    pose: Pose
    formants_hz: np.ndarray
    target_hz: np.ndarray
    rel_error: np.ndarray
    reference: str
    std: dict
    converged: bool
    widths_mm: np.ndarray
    alternatives: list = field(default_factory=list)


class _Problem:
    """Compiled residuals and Jacobian of one speaker, palate, lips and formant count."""

    def __init__(self, speaker: Speaker, palate: Palate, lips: ac.Lips, n: int):
        # the cache key holds ids: keeping the objects keeps those ids theirs
        self.speaker, self.palate, self.n = speaker, palate, n
        self.tract = ac.tract(palate)
        an = speaker.anatomy
        grid = jnp.asarray(self.tract.grid)
        reach = jnp.asarray(self.tract.reach)
        wall = jnp.asarray(self.tract.wall_points)
        lips_a = ac.Lips(*(jnp.asarray(float(v)) for v in lips))
        larynx = ac.Larynx(*(jnp.asarray(v, dtype=float) for v in ac.Larynx()))
        fixed = ac._midline.default_fixed_gaps(len(self.tract.grid))

        def shape(u8, width_u):
            u = jnp.concatenate([u8, width_u[None]])
            tip, angles, stretch, width = pose_from_u(u)
            return pose_params(an, Pose(tip, angles, stretch, width))

        def widths(u8, width_u):
            return ac.tract_gaps(shape(u8, width_u), reach, grid, fixed)

        def formants(u8, width_u):
            p = shape(u8, width_u)
            gaps = ac.tract_gaps(p, reach, grid, fixed)
            inner = wall - gaps[:, None] * grid[:, 2:]
            af = ac.lines_area_function(inner, wall, lips_a, larynx, 1.0)
            return ac._tube._resonances(af.area_mm2, af.length_mm, n, ac.MAEDA)[0]

        def residual(u8, width_u, logt, uref, w):
            f = formants(u8, width_u)
            return jnp.concatenate([(jnp.log(f) - logt) / FORMANT_REL_STD, w * (u8 - uref)])

        self.formants = jax.jit(formants)
        self.widths = jax.jit(widths)
        self.residual = jax.jit(residual)
        self.jacobian = jax.jit(jax.jacfwd(residual))

    def solve(self, target, u0, width_u, w, max_steps=40):
        logt = jnp.log(jnp.asarray(target))
        u = jnp.asarray(u0[:N_FREE])
        uref = u
        wu = jnp.asarray(width_u)
        r = np.asarray(self.residual(u, wu, logt, uref, w))
        cost = float(r @ r) if np.all(np.isfinite(r)) else np.inf
        lam = 1e-2
        converged = False
        for _ in range(max_steps):
            J = np.asarray(self.jacobian(u, wu, logt, uref, w))
            if not np.all(np.isfinite(J)):
                break
            g = J.T @ r
            H = J.T @ J
            step = np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-9), -g)
            un = u + step
            rn = np.asarray(self.residual(un, wu, logt, uref, w))
            cn = float(rn @ rn) if np.all(np.isfinite(rn)) else np.inf
            if cn < cost:
                done = cost - cn < 1e-10 * max(cost, 1.0) or np.max(np.abs(step)) < 1e-7
                u, r, cost, lam = un, rn, cn, max(lam / 3, 1e-7)
                if done:
                    converged = True
                    break
            else:
                lam *= 4
                if lam > 1e8:
                    converged = True  # no descent left: a (local) optimum
                    break
        J = np.asarray(self.jacobian(u, wu, logt, uref, w))
        return np.asarray(u), J, cost, converged


_PROBLEMS: dict[Any, _Problem] = {}


def _problem(speaker, palate, lips, n) -> _Problem:
    key = (id(speaker), id(palate), tuple(float(v) for v in lips), n)
    if key not in _PROBLEMS:
        _PROBLEMS.clear()  # one compiled problem at a time
        _PROBLEMS[key] = _Problem(speaker, palate, lips, n)
    return _PROBLEMS[key]


def _std(J: np.ndarray, u: np.ndarray) -> dict:
    """Laplace std of the pose variables in their own units (by the Jacobian of u -> pose)."""
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return {k: float("inf") for k in POSE_NAMES[:N_FREE]}
    su = np.sqrt(np.maximum(np.diag(cov), 0.0))

    def flat(uu):
        tip, angles, stretch, _ = pose_from_u(jnp.concatenate([uu, jnp.zeros(1)]))
        return jnp.concatenate([tip, angles, stretch])

    d = np.abs(np.diag(np.asarray(jax.jacfwd(flat)(jnp.asarray(u)))))
    return {k: float(v) for k, v in zip(POSE_NAMES[:N_FREE], su * d, strict=True)}


def _check_target(formants_hz, n) -> np.ndarray:
    f = np.asarray(formants_hz, dtype=float)
    if f.ndim != 1 or len(f) < n:
        raise InputError(f"formants_hz must hold at least {n} formants (F1..F{n}), got shape "
                         f"{f.shape}")
    f = f[:n]
    if not (np.all(np.isfinite(f)) and np.all(f > 50) and np.all(np.diff(f) > 0)):
        raise InputError(f"formants_hz must be increasing frequencies above 50 Hz, got "
                         f"{f.tolist()}")
    return f


def fit_formants(formants_hz, *, speaker: Speaker | None = None, palate: Palate | None = None,
                 lips: ac.Lips | None = None, n: int = 3, prior_weight: float = PRIOR_WEIGHT,
                 starts: int = STARTS, references=None) -> FormantFit | list[FormantFit]:
    """The tongue pose of ``speaker`` whose tract has the formants ``formants_hz``.

    Parameters
    ----------
    formants_hz : (n,) or (T, n) array
        F1..Fn of one vowel, or a track of them (one row per frame; each frame starts from the
        previous frame's solution as well as the nearest poses).
    speaker : Speaker, optional
        Default the presets' speaker (:func:`jtongue.presets.speaker`).
    palate : Palate, optional
        Default the speaker's palate.
    lips : Lips, optional
        The lip opening (default :class:`jtongue.acoustics.Lips`).
    n : int
        Formants to match (default F1-F3).
    prior_weight : float
        Pull toward the reference pose (per unit of the pose variables).
    starts : int
        How many of the speaker's nearest poses start a solve.
    references : sequence of str, optional
        The speaker's poses to consider (default its vowel poses, without the context table).

    Returns
    -------
    FormantFit, or a list of them for a track
    """
    from jtongue import presets

    sp = presets.speaker() if speaker is None else speaker
    if not isinstance(sp, Speaker):
        raise InputError(f"speaker must be a jtongue.speaker.Speaker, got {type(sp).__name__}")
    pal = sp.palate if palate is None else palate
    lips = ac.Lips() if lips is None else lips
    if not (isinstance(n, int) and 1 <= n <= 4):
        raise InputError(f"n must be 1-4 formants, got {n!r}")
    arr = np.asarray(formants_hz, dtype=float)
    if arr.ndim == 2:
        out, prev = [], None
        for row in arr:
            res = _fit_one(row, sp, pal, lips, n, prior_weight, starts, references, prev)
            out.append(res)
            prev = res
        return out
    return _fit_one(arr, sp, pal, lips, n, prior_weight, starts, references, None)


def _reference_table(sp: Speaker, prob: _Problem, references):
    names = list(references) if references is not None else [
        k for k in sp.names if "@" not in k and ":" not in k]
    table = []
    for k in names:
        pose = sp.pose(k)
        u = u_from_pose(pose)
        f = np.asarray(prob.formants(jnp.asarray(u[:N_FREE]), jnp.asarray(u[N_FREE])))
        if np.all(np.isfinite(f)):
            table.append((k, u, f))
    if not table:
        raise InputError("none of the speaker's poses has a tract with formants")
    return table


_TABLES: dict[Any, list] = {}


def _fit_one(target, sp, pal, lips, n, w, starts, references, prev) -> FormantFit:
    target = _check_target(target, n)
    prob = _problem(sp, pal, lips, n)
    key = (id(prob), None if references is None else tuple(references))
    if key not in _TABLES:
        _TABLES.clear()
        _TABLES[key] = _reference_table(sp, prob, references)
    table = _TABLES[key]
    dist = [float(np.linalg.norm(np.log(f) - np.log(target))) for _, _, f in table]
    order = np.argsort(dist)[: max(1, int(starts))]
    cands = [(table[i][0], table[i][1]) for i in order]
    if prev is not None:
        cands.insert(0, (prev.reference, u_from_pose(prev.pose)))
    sols = []
    for name, u0 in cands:
        u, J, cost, ok = prob.solve(target, u0, u0[N_FREE], w)
        u9 = np.concatenate([u, [u0[N_FREE]]])
        f = np.asarray(prob.formants(jnp.asarray(u), jnp.asarray(u0[N_FREE])))
        widths = np.asarray(prob.widths(jnp.asarray(u), jnp.asarray(u0[N_FREE])))
        tip, angles, stretch, width = (np.asarray(x) for x in pose_from_u(jnp.asarray(u9)))
        pose = Pose(tip, angles, stretch, float(width))
        sols.append((cost, FormantFit(
            params=pose_params(sp.anatomy, pose), pose=pose, formants_hz=f, target_hz=target,
            rel_error=f / target - 1, reference=name, std=_std(J, u), converged=ok,
            widths_mm=widths)))
    sols.sort(key=lambda s: s[0])
    best = sols[0][1]
    for _, s in sols[1:]:
        good = np.all(np.abs(s.rel_error) <= 0.02)
        far = np.sqrt(np.mean((s.widths_mm - best.widths_mm) ** 2)) > DISTINCT_MM
        if good and far and all(np.sqrt(np.mean((s.widths_mm - a.widths_mm) ** 2)) > DISTINCT_MM
                                for a in best.alternatives):
            best.alternatives.append(s)
    return best
