"""Volume of the tongue surface, and an option that keeps it constant (beyond the paper).

The paper keeps the skeleton triangle areas roughly constant (§5.1.3) and says the volume of the
equipotential surface is not conserved.  :func:`mesh_volume` measures it; :func:`keep_volume` /
:func:`solve_volume` choose the iso-value ``V0`` of each shape so that the surface encloses a
given rest volume.

How the root is found.  The mesh volume is a piecewise function of ``V0`` computed outside JAX,
so the root find runs on a smooth estimate instead and the mesh only verifies it:

1. the field is sampled once on a coarse grid of fixed size (:data:`ESTIMATE_GRID` nodes, so one
   compile serves every shape) spanning the skeleton's box plus the surface offset;
2. the estimate is the quadrature ``h^3 sum H((rho/V0 - rho/f) / w)`` of a smoothed indicator
   of ``f > V0``: ``rho / f`` is close to the distance from the skeleton, so the argument is a
   signed distance in mm and ``H`` a C1 ramp of half-width ``w`` (one coarse cell); ``f`` does
   not depend on ``V0``, so every Newton step only re-sums the grid;
3. :func:`optimistix.root_find` (Newton, in ``log V0``) solves ``estimate = rest / scale``;
4. the surface at that ``V0`` is tessellated and its volume measured; ``scale`` (mesh volume
   over estimate, which varies slowly with the shape) is updated and step 3 repeated until the
   mesh volume is within ``rtol`` of the rest volume.  The verifying mesh is returned, so a
   caller that renders the frame pays no extra tessellation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError, check_positive
from ..model import ShapeParams, field_from_skeleton, skeleton
from ..tessellate import Mesh, tessellate

#: Nodes of the coarse estimation grid along x, y, z (fixed: one compile for all shapes).
ESTIMATE_GRID = (48, 40, 40)
#: Padding of the estimation box beyond the skeleton, in units of the surface offset rho / V0.
_PAD_OFFSETS = 1.8
#: Typical mesh volume (1 mm marching cubes) over the smooth estimate, measured over the vowel
#: presets and V0 = 0.08-0.125 (0.9915-0.9929); only the first guess of :func:`solve_volume`.
ESTIMATE_SCALE = 0.992
#: Largest change of V0 one solve may make (factor either way); keeps the surface in the box.
_V0_RANGE = 2.0


def mesh_volume(params: ShapeParams, *, spacing_mm: float = 1.0) -> float:
    """Volume (mm^3) of the tessellated surface ``f = V0`` of ``params`` (the paper method)."""
    return tessellate(params, spacing_mm=spacing_mm).volume


# ---------------------------------------------------------------------- smooth estimate
def _ramp(s):
    """C1 smoothed step: 0 below -1, 1 above 1, the integral of a quadratic kernel between."""
    sc = jnp.clip(s, -1.0, 1.0)
    return 0.5 + 0.75 * sc - 0.25 * sc**3


def _estimate_from_field(f, rho, V0, cell_volume, width):
    dist = rho / V0 - rho / jnp.maximum(f, 1e-30)  # > 0 inside the surface, mm
    return cell_volume * jnp.sum(_ramp(dist / width))


@jax.jit
def _grid_field(P, rho, origin, spacing):
    axes = [origin[i] + spacing[i] * jnp.arange(ESTIMATE_GRID[i]) for i in range(3)]
    pts = jnp.stack(jnp.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return field_from_skeleton(P, rho, pts)


def _grid_for(P: np.ndarray, offset_mm: float):
    pad = _PAD_OFFSETS * _V0_RANGE**0.5 * offset_mm + 2.0
    lo = P.min(axis=0) - pad
    hi = P.max(axis=0) + pad
    spacing = (hi - lo) / (np.asarray(ESTIMATE_GRID) - 1)
    return lo, spacing


@jax.jit
def _solve_log_v0(f, rho, cell_volume, width, target, y_init):
    import optimistix as optx  # here: importing jtongue does not pay for it

    def residual(y, args):
        est = _estimate_from_field(f, rho, jnp.exp(y), cell_volume, width)
        return jnp.log(est + 1e-30) - jnp.log(target)

    lower = y_init - math.log(_V0_RANGE)
    upper = y_init + math.log(_V0_RANGE)
    sol = optx.root_find(residual, optx.Newton(rtol=1e-10, atol=1e-10), y_init,
                         throw=False, max_steps=40)
    y = jnp.clip(sol.value, lower, upper)
    ok = (sol.result == optx.RESULTS.successful) & (sol.value >= lower) & (sol.value <= upper)
    est = _estimate_from_field(f, rho, jnp.exp(y), cell_volume, width)
    return jnp.exp(y), est, ok, sol.stats["num_steps"]


def smooth_volume(params: ShapeParams) -> float:
    """The smooth volume estimate (mm^3) that :func:`solve_volume` root-finds on.

    A quadrature of a smoothed indicator of ``f > V0`` on the coarse grid
    :data:`ESTIMATE_GRID`; within a few per cent of the mesh volume, with a bias that varies
    slowly between shapes.
    """
    P = np.asarray(skeleton(params), dtype=float)
    rho, V0 = float(params.rho), float(params.V0)
    lo, h = _grid_for(P, rho / V0)
    f = _grid_field(jnp.asarray(P), rho, jnp.asarray(lo), jnp.asarray(h))
    return float(_estimate_from_field(f, rho, V0, float(np.prod(h)), float(h.max())))


# ---------------------------------------------------------------------- solver
@dataclass(frozen=True)
class VolumeResult:
    """Outcome of :func:`solve_volume`.

    Attributes
    ----------
    params : ShapeParams
        The input with ``V0`` chosen to enclose the rest volume (the best try when not
        converged).
    mesh : Mesh
        The verifying tessellation of :attr:`params`.
    volume_mm3 : float
        Volume of :attr:`mesh`, mm^3.
    rest_volume_mm3 : float
        The target, mm^3.
    relative_error : float
        ``volume / rest - 1``.
    scale : float
        Mesh volume over smooth estimate at the solution; pass it as ``scale=`` for the next
        frame of an animation to save verification passes.
    iterations : int
        Tessellations done (root finds on the estimate, each verified by a mesh).
    root_find_steps : int
        Newton steps over all root finds.
    converged : bool
        ``|relative_error| <= rtol``.
    message : str
        Why it stopped.
    """

    params: ShapeParams
    mesh: Mesh
    volume_mm3: float
    rest_volume_mm3: float
    relative_error: float
    scale: float
    iterations: int
    root_find_steps: int
    converged: bool
    message: str



def solve_volume(params: ShapeParams, rest_volume_mm3: float, *, spacing_mm: float = 1.0,
                 rtol: float = 0.005, max_iterations: int = 4,
                 scale: float | None = None) -> VolumeResult:
    """Choose ``V0`` so that the surface of ``params`` encloses ``rest_volume_mm3``.

    Parameters
    ----------
    params : ShapeParams
        Scalar shape parameters; everything but ``V0`` is kept.
    rest_volume_mm3 : float
        Target volume, mm^3 (e.g. :func:`mesh_volume` of the rest shape).
    spacing_mm : float
        Grid spacing of the verifying tessellation, mm (use the spacing you render with: the
        mesh volume depends on it by a fraction of a per cent).
    rtol : float
        Accepted relative volume error of the verifying mesh.
    max_iterations : int
        Most root-find + tessellation rounds.
    scale : float, optional
        First guess of the mesh/estimate ratio (default :data:`ESTIMATE_SCALE`); pass the
        previous frame's :attr:`VolumeResult.scale` in an animation.

    Returns
    -------
    VolumeResult
        Failure (no convergence in ``max_iterations``) is reported in ``converged`` and
        ``message``, with the best parameters found; never NaN.
    """
    params.validate()
    rest = check_positive("rest_volume_mm3", rest_volume_mm3)
    check_positive("spacing_mm", spacing_mm)
    check_positive("rtol", rtol)
    if int(max_iterations) < 1:
        raise InputError(f"max_iterations must be >= 1, got {max_iterations}")
    b = ESTIMATE_SCALE if scale is None else check_positive("scale", scale)
    P = np.asarray(skeleton(params), dtype=float)
    rho = float(params.rho)
    V0 = float(params.V0)
    best: tuple[float, ShapeParams, Mesh, float] | None = None
    steps = 0
    message = f"not within rtol={rtol} after {max_iterations} iterations"
    iterations = 0
    for iterations in range(1, int(max_iterations) + 1):  # noqa: B007 (reported below)
        lo, h = _grid_for(P, rho / V0)
        f = _grid_field(jnp.asarray(P), rho, jnp.asarray(lo), jnp.asarray(h))
        V0_new, est, ok, n = _solve_log_v0(f, rho, float(np.prod(h)), float(h.max()), rest / b,
                                           math.log(V0))
        steps += int(n)
        V0_new, est = float(V0_new), float(est)
        trial = params.replace(V0=V0_new)
        mesh = tessellate(trial, spacing_mm=spacing_mm)
        err = mesh.volume / rest - 1.0
        if best is None or abs(err) < abs(best[0]):
            best = (err, trial, mesh, mesh.volume / est)
        if abs(err) <= rtol:
            message = "converged"
            break
        if not bool(ok):
            message = "root find left its bracket; continuing from the clipped value"
        b = mesh.volume / max(est, 1e-30)
        V0 = V0_new
    assert best is not None
    err, trial, mesh, b_best = best
    return VolumeResult(
        params=trial,
        mesh=mesh,
        volume_mm3=mesh.volume,
        rest_volume_mm3=rest,
        relative_error=err,
        scale=b_best,
        iterations=iterations,
        root_find_steps=steps,
        converged=abs(err) <= rtol,
        message=message if abs(err) > rtol else "converged",
    )


def keep_volume(params: ShapeParams, rest_volume_mm3: float, *, spacing_mm: float = 1.0,
                rtol: float = 0.005, max_iterations: int = 4,
                scale: float | None = None) -> ShapeParams:
    """``params`` with ``V0`` chosen so that the surface encloses ``rest_volume_mm3``.

    See :func:`solve_volume` for the method and the options; this returns only the
    parameters and raises ``RuntimeError`` when the volume is not reached within ``rtol``.
    """
    res = solve_volume(params, rest_volume_mm3, spacing_mm=spacing_mm, rtol=rtol,
                       max_iterations=max_iterations, scale=scale)
    if not res.converged:
        raise RuntimeError(
            f"keep_volume: {res.message} (volume {res.volume_mm3:.0f} mm^3, rest "
            f"{res.rest_volume_mm3:.0f} mm^3, error {100 * res.relative_error:+.2f} %)"
        )
    return res.params
