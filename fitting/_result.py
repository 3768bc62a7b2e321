"""The outcome of a fit: :class:`FitResult`, and how a program's outputs become one."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from jtongue.geometry._outline import RAY_TOL_MM, nearest_on_polyline
from jtongue.model import ShapeParams, host_params, host_vector

from ._contour import Contour
from ._problem import _Spec
from ._programs import SolveOutput
from ._settings import PROJECTION_TOL_MM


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
    outline_std_mm : (K,) array
        Of a sensor fit (:func:`fit_points`): the standard deviation (mm) of each point of
        ``model_contour_mm`` along the outline's normal (empty for contour fits).
    notes : list of str
        Warnings about the result that do not make it fail (e.g. a tongue outside the
        palate's frame); each is also issued with :func:`warnings.warn`.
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
    outline_std_mm: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    notes: list[str] = field(default_factory=list)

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
            **({"outline_std_mm": self.outline_std_mm.tolist()}
               if len(self.outline_std_mm) else {}),
            "notes": list(self.notes),
        }


def finish(contour: Contour, init: ShapeParams, spec: _Spec, free: tuple[str, ...],
           out: SolveOutput, seconds: float, tip_visible: bool = True,
           svd: tuple[np.ndarray, np.ndarray] | None = None,
           lane: int | None = None) -> FitResult:
    """The :class:`FitResult` of a solve's outputs ``out`` (of several fits: those of ``lane``,
    read from NumPy arrays); ``svd``: the singular values and right singular vectors of its
    Jacobian, if already computed."""
    if lane is None:
        def pick(x):
            return np.asarray(x)
    else:
        def pick(x):
            return x[lane]
    vec, outline, d_t, d_m = pick(out.vector), pick(out.outline), pick(out.d_t), pick(out.d_m)
    inside, ray_res, proj_res = pick(out.inside), pick(out.ray_res), pick(out.proj_res)
    J, result, steps, ok, start = (pick(out.jacobian), pick(out.result), pick(out.steps),
                                   pick(out.ok), pick(out.start))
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
        message = "solver stopped without converging: " + result_text(code)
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
        model_contour_mm=outline_over_extent(outline, contour.points) if finite else outline[keep],
        initial_params=init, target_mm=contour.points,
        noise_mm=noise if math.isfinite(noise) else math.nan, tip_visible=bool(tip_visible),
    )


def outline_over_extent(outline: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The model's dorsal outline (root -> tip) from the foot of the target's root end to the
    foot of its anterior end: the outline over the target's whole extent (the rays' points in
    between, the feet interpolated on the outline's chords)."""
    _, (p0, p1), (i0, i1), _ = nearest_on_polyline(target[[0, -1]], outline)
    if i1 < i0:  # a degenerate fit: fall back to the points between the two feet
        i0, i1, p0, p1 = i1, i0, p1, p0
    return np.concatenate([p0[None], outline[i0 + 1:i1 + 1], p1[None]])


def result_text(code: int) -> str:
    """First line of optimistix's message for a result code."""
    import optimistix as optx

    try:
        return optx.RESULTS._index_to_message[code].split("\n")[0]
    except (AttributeError, IndexError):  # pragma: no cover - optimistix internals moved
        return f"optimistix result code {code}"


