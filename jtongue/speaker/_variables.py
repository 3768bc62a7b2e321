"""The unconstrained solver variables of a speaker's poses and anatomy, shared by the joint fit
(:func:`fitting.fit_speaker`) and the constriction solve (:meth:`Speaker.constriction`), and the
smooth volume estimate both keep constant.

A pose is 9 numbers ``u``: the tip ``(x0, y0) / 10 mm``, the orientation and the two bends as
logits within their ranges (:data:`ORIENTATION_RANGE`, :data:`BEND_RANGE`), the three stretches
as ``MAX_STRETCH tanh(sigma)`` and the width scale as a logit within
:data:`WIDTH_SCALE_RANGE`: every value of ``u`` is a plausible pose, so the solvers need no
constraints.  The anatomy is 8 numbers ``v``: ``log V0``, ``log(L_i - MIN_REST_MM)`` (rest
lengths above :data:`MIN_REST_MM`), ``log W_i`` and the log of the volume (estimate units).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..model import DEFAULT_TOPOLOGY, field_from_skeleton
from ._anatomy import (
    BEND_RANGE,
    MAX_HALF_WIDTH_MM,
    MAX_STRETCH,
    MIN_REST_MM,
    ORIENTATION_RANGE,
    WIDTH_SCALE_RANGE,
    Anatomy,
    Pose,
)

N_POSE = 9
N_ANATOMY = 8
#: Names of the pose variables, for the uncertainties in their own units.
POSE_NAMES = ("x0", "y0", "a1", "a2", "a3", "stretch1", "stretch2", "stretch3", "width_scale")
ANATOMY_NAMES = ("thickness", "rest_l1", "rest_l2", "rest_l3", "rest_w1", "rest_w2", "rest_w3",
                 "volume")
_POS_SCALE = 10.0
_RANGES = (ORIENTATION_RANGE, BEND_RANGE, BEND_RANGE)


def _logit(p):
    p = np.clip(p, 1e-6, 1 - 1e-6)
    return np.log(p / (1 - p))


def pose_from_u(u: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """``(tip, angles, stretch, width_scale)`` of the pose variables ``u`` (9,)."""
    tip = _POS_SCALE * u[0:2]
    lo = jnp.array([r[0] for r in _RANGES])
    hi = jnp.array([r[1] for r in _RANGES])
    angles = lo + (hi - lo) * jax.nn.sigmoid(u[2:5])
    stretch = MAX_STRETCH * jnp.tanh(u[5:8])
    wlo, whi = WIDTH_SCALE_RANGE
    width = wlo + (whi - wlo) * jax.nn.sigmoid(u[8])
    return tip, angles, stretch, width


def u_from_pose(pose: Pose) -> np.ndarray:
    """Inverse of :func:`pose_from_u` (values at a bound are moved just inside it)."""
    a = np.asarray(pose.angles, dtype=float)
    lo = np.array([r[0] for r in _RANGES])
    hi = np.array([r[1] for r in _RANGES])
    s = np.clip(np.asarray(pose.stretch, dtype=float) / MAX_STRETCH, -0.995, 0.995)
    wlo, whi = WIDTH_SCALE_RANGE
    return np.concatenate([
        np.asarray(pose.tip, dtype=float) / _POS_SCALE,
        _logit((a - lo) / (hi - lo)),
        np.arctanh(s),
        [_logit((float(pose.width_scale) - wlo) / (whi - wlo))],
    ])


def pose_of_u(u) -> Pose:
    """The :class:`Pose` of the variables ``u`` (host values)."""
    tip, angles, stretch, width = (np.asarray(x, dtype=float) for x in pose_from_u(jnp.asarray(u)))
    return Pose(tip, angles, stretch, float(width))


def anatomy_from_v(v: jnp.ndarray, rho, coronal):
    """``(rest_lengths, rest_widths, V0, volume)`` of the anatomy variables ``v`` (8,)."""
    V0 = jnp.exp(v[0])
    L = MIN_REST_MM + jnp.exp(v[1:4])
    W = jnp.exp(v[4:7])
    return L, W, V0, jnp.exp(v[7])


def v_from_anatomy(anatomy: Anatomy, volume_estimate: float) -> np.ndarray:
    """Inverse of :func:`anatomy_from_v` (rest lengths raised just above the floor)."""
    L = np.maximum(np.asarray(anatomy.rest_lengths, dtype=float) - MIN_REST_MM, 1e-3)
    return np.concatenate([[np.log(float(anatomy.V0))], np.log(L),
                           np.log(np.asarray(anatomy.rest_widths, dtype=float)),
                           [np.log(volume_estimate)]])


# ---------------------------------------------------------------------- volume estimate
#: Cells of the volume estimate's grid along x, y and z >= 0 (the skeleton is mirror-symmetric,
#: so half the grid suffices).  Measured on 16 symmetric random tongues: mesh volume (0.5 mm
#: marching cubes) over estimate 0.985 +- 0.25 % (spread 0.5 %), where the finer (48, 40, 20)
#: grid gives 0.996 +- 0.06 %; the joint fit calibrates the ratio on its own shapes.
VOLUME_GRID = (20, 16, 8)


def _ramp(s):
    sc = jnp.clip(s, -1.0, 1.0)
    return 0.5 + 0.75 * sc - 0.25 * sc ** 3


def _volume_quadrature(P: jnp.ndarray, t) -> jnp.ndarray:
    pad = 1.3 * t + 2.0
    lo = jnp.min(P, axis=0) - pad
    hi = jnp.max(P, axis=0) + pad
    lo = lo.at[2].set(0.0)
    n = jnp.asarray(VOLUME_GRID, dtype=P.dtype)
    h = (hi - lo) / n
    axes = [lo[i] + h[i] * (jnp.arange(VOLUME_GRID[i], dtype=P.dtype) + 0.5) for i in range(3)]
    pts = jnp.stack(jnp.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    # rho / f does not depend on rho (the field is proportional to it)
    f = field_from_skeleton(P, jnp.ones((), P.dtype), pts, DEFAULT_TOPOLOGY)
    dist = t - 1.0 / jnp.maximum(f, 1e-30)
    return 2.0 * jnp.prod(h) * jnp.sum(_ramp(dist / jnp.max(h)))


@jax.custom_jvp
def _volume(P, t):
    return _volume_quadrature(P, t)


@_volume.defjvp
def _volume_jvp(primals, tangents):
    # The estimate is one number of 31 inputs: its gradient by one reverse pass costs a few
    # evaluations, where forward mode would cost one per tangent (the joint fit pushes 17
    # tangents through every shape's residuals).
    P, t = primals
    dP, dt = tangents
    value, (gP, gt) = jax.value_and_grad(_volume_quadrature, argnums=(0, 1))(P, t)
    return value, jnp.sum(gP * dP) + gt * dt


def volume_estimate(P: jnp.ndarray, rho, V0) -> jnp.ndarray:
    """Smooth estimate (mm^3) of the volume inside ``f = V0`` of a mirror-symmetric skeleton.

    The quadrature ``2 h^3 sum H((rho/V0 - rho/f) / w)`` over the cell centres of a
    :data:`VOLUME_GRID` grid on the skeleton's box (padded by 1.3 offsets + 2 mm) in ``z >= 0``,
    with ``H`` a C1 ramp one cell wide: differentiable in the skeleton and the thickness (its
    derivative by one reverse pass, whatever the number of tangents).
    """
    return _volume(jnp.asarray(P), jnp.asarray(rho / V0, dtype=jnp.asarray(P).dtype))


#: :func:`volume_estimate` of a batch of skeletons (K, 10, 3) and thicknesses (K,), compiled.
volume_estimates = jax.jit(jax.vmap(lambda P, t: _volume(P, t)))


# ---------------------------------------------------------------------- width bound
#: Weight (per mm beyond the bound) of :func:`half_width_residual`, and its softness (mm).
HALF_WIDTH_WEIGHT = 5.0
HALF_WIDTH_SOFTNESS_MM = 0.3


def half_width_residual(P: jnp.ndarray, thickness) -> jnp.ndarray:
    """Soft bound of the tongue's half-width (the largest lateral ``|z|`` plus the thickness)
    to :data:`MAX_HALF_WIDTH_MM`: zero well inside, ``HALF_WIDTH_WEIGHT`` per mm beyond."""
    half = jnp.max(jnp.abs(P[4:, 2] - P[0, 2])) + thickness
    s = HALF_WIDTH_SOFTNESS_MM
    return HALF_WIDTH_WEIGHT * s * jax.nn.softplus((half - MAX_HALF_WIDTH_MM) / s)
