"""Poses as rows of numbers, for the speech pipeline: many frames of one speaker at once.

A *pose row* is the 9 numbers of a :class:`Pose` in a fixed order (:data:`POSE_ROW`): the tip
``x0 y0`` (mm), the orientation and the two bends ``a1 a2 a3`` (rad), the three stretches
``s1 s2 s3`` and the width scale ``w``.  Lengths and angles are the coordinates in which the
speech pipeline moves the tongue between key-frames: a median length ``L_i (1 + s_i)`` is linear
in its stretch, so a monotone path of the stretch never takes a length outside the values at
its ends.

:func:`keep_volume` gives rows of shape parameters the speaker's volume by one common factor of
their lateral lengths (the widths carry the volume, as in the joint fit): the smooth volume
estimate of :mod:`jtongue.speaker._variables`, solved by secant steps, batched and compiled once
per padded batch size.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._padding import bucket
from ..model import FIELDS, ShapeParams, skeleton
from ._anatomy import MAX_STRETCH, WIDTH_SCALE_RANGE, Anatomy
from ._variables import _volume

#: The order of a pose row.
POSE_ROW = ("x0", "y0", "a1", "a2", "a3", "s1", "s2", "s3", "w")
_I = {name: i for i, name in enumerate(FIELDS)}
_LENGTHS = [_I["l1"], _I["l2"], _I["l3"]]
_WIDTHS = [_I[f"l{k}"] for k in range(4, 10)]
#: Batches of frames are padded to powers of two from this size (one compile serves every
#: short utterance).
ROW_BUCKET = 64
#: Secant steps of :func:`keep_volume` after the proportional guess: the estimate is nearly
#: linear in the width factor, so two leave ~2e-7 relative error (one: up to ~1.2e-4, above
#: :data:`VOLUME_RTOL`, so keeping the volume twice would change a row again).
_SECANT_STEPS = 2
#: Relative volume error below which a row counts as kept (and is left unchanged).
VOLUME_RTOL = 1e-4


def pose_rows(anatomy: Anatomy, params: Any) -> np.ndarray:
    """Pose rows (N, 9) of flat parameter rows (N, 23) on ``anatomy``.

    Exact for rows made by :func:`param_rows` on the same anatomy; for other rows, the
    closest pose in the sense of :func:`jtongue.speaker.pose_from_params` (stretches and width
    scale not clipped: the pipeline keeps what it is given).
    """
    v = np.atleast_2d(np.asarray(params, dtype=float))
    L = np.asarray(anatomy.rest_lengths, dtype=float)
    W = np.asarray(anatomy.rest_widths, dtype=float)
    s = v[:, _LENGTHS] / L - 1.0
    widths = 0.5 * (v[:, _WIDTHS[0::2]] + v[:, _WIDTHS[1::2]])
    w = np.exp(np.mean(np.log(widths * (1.0 + s) / W), axis=1))
    return np.column_stack([v[:, _I["x0"]], v[:, _I["y0"]], v[:, _I["a1"]], v[:, _I["a2"]],
                            v[:, _I["a3"]], s, w])


def param_rows(anatomy: Anatomy, rows: Any) -> np.ndarray:
    """Flat parameter rows (N, 23) of pose rows (N, 9) on ``anatomy`` (the map of
    :func:`jtongue.speaker.pose_params`, on the host, vectorised)."""
    r = np.atleast_2d(np.asarray(rows, dtype=float))
    n = r.shape[0]
    L = np.asarray(anatomy.rest_lengths, dtype=float)
    W = np.asarray(anatomy.rest_widths, dtype=float)
    c = np.asarray(anatomy.coronal, dtype=float)
    s = np.clip(r[:, 5:8], -0.999, None)
    out = np.zeros((n, len(FIELDS)))
    out[:, _I["x0"]], out[:, _I["y0"]] = r[:, 0], r[:, 1]
    out[:, _LENGTHS] = L * (1.0 + s)
    widths = W * r[:, 8:9] / (1.0 + s)
    out[:, _WIDTHS[0::2]] = widths
    out[:, _WIDTHS[1::2]] = widths
    out[:, [_I["a1"], _I["a2"], _I["a3"]]] = r[:, 2:5]
    for k, name in enumerate(("c4", "c5", "c6", "c7", "c8", "c9")):
        out[:, _I[name]] = c[k // 2]
    out[:, _I["rho"]] = float(anatomy.rho)
    out[:, _I["V0"]] = float(anatomy.V0)
    return out


def clip_rows(rows: Any) -> np.ndarray:
    """Pose rows with stretches within +-MAX_STRETCH and the width scale in its range."""
    r = np.array(np.atleast_2d(rows), dtype=float)
    r[:, 5:8] = np.clip(r[:, 5:8], -MAX_STRETCH, MAX_STRETCH)
    r[:, 8] = np.clip(r[:, 8], *WIDTH_SCALE_RANGE)
    return r


def _estimate(vec: jnp.ndarray, factor: jnp.ndarray) -> jnp.ndarray:
    v = vec.at[jnp.asarray(_WIDTHS)].multiply(factor)
    P = skeleton(ShapeParams.from_vector(v))
    return _volume(P, v[_I["rho"]] / v[_I["V0"]])


def _width_factors_traced(vecs: jnp.ndarray, target: jnp.ndarray
                          ) -> tuple[jnp.ndarray, jnp.ndarray]:
    def one(vec):
        # the estimate is nearly proportional to the width factor: that guess, then secants
        c0 = jnp.ones(())
        e0 = _estimate(vec, c0)
        first = e0
        c1 = jnp.clip(target / jnp.maximum(e0, 1e-12), 0.5, 2.0)
        c1 = jnp.where(jnp.abs(c1 - 1.0) > 1e-12, c1, 1.0 + 1e-6)
        e1 = _estimate(vec, c1)
        for _ in range(_SECANT_STEPS):
            # secant slope; where the last two factors agree (converged), the slope of a
            # volume proportional to the widths, which leaves a converged factor where it is
            moved = jnp.abs(c1 - c0) > 1e-12
            slope = jnp.where(moved, (e1 - e0) / jnp.where(moved, c1 - c0, 1.0), e1 / c1)
            slope = jnp.maximum(slope, 0.1 * e1 / c1)  # the volume grows with the widths
            c2 = jnp.clip(c1 + (target - e1) / slope, 0.5, 2.0)
            c0, e0, c1 = c1, e1, c2
            e1 = _estimate(vec, c1)
        # a row already at the volume (to the solve's own accuracy) is left exactly as it is,
        # so that keeping the volume twice changes nothing
        kept = jnp.abs(first / target - 1.0) < VOLUME_RTOL
        return jnp.where(kept, 1.0, c1), jnp.where(kept, first, e1)

    return jax.vmap(one)(vecs)


def volume_estimates_of(params: Any) -> np.ndarray:
    """Smooth volume estimates (mm^3) of flat parameter rows (N, 23)."""
    v = np.atleast_2d(np.asarray(params, dtype=float))
    n = v.shape[0]
    padded = np.concatenate([v, np.repeat(v[-1:], bucket(n, ROW_BUCKET) - n, axis=0)])
    _, est = _width_factors_fixed(jnp.asarray(padded))
    return np.asarray(est)[:n]


@jax.jit
def _width_factors_fixed(vecs: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    return jnp.ones(vecs.shape[0]), jax.vmap(lambda v: _estimate(v, jnp.ones(())))(vecs)


def _sources() -> list:
    """The sources the programs of this module are traced from (their exports' key)."""
    from pathlib import Path

    from .. import geometry, model

    here = Path(__file__).parent
    return (sorted(Path(model.__file__).parent.glob("*.py"))
            + sorted(Path(geometry.__file__).parent.glob("*.py"))
            + [here / "_rows.py", here / "_variables.py", here / "_anatomy.py"])


_PROGRAMS: dict = {}


def _program(name: str, fn):
    """``fn`` compiled once per process from its export (:mod:`jtongue._export`): tracing
    these batched programs costs seconds per process and size, loading them milliseconds."""
    if name not in _PROGRAMS:
        from .._export import exported_function

        _PROGRAMS[name] = exported_function(fn, "speaker_programs", _sources())
    return _PROGRAMS[name]


def _width_factors(vecs, target):
    return _program("width_factors", _width_factors_traced)(vecs, target)


def keep_volume(params: Any, target_estimate: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows of shape parameters (N, 23) with their lateral lengths scaled so that each row's
    volume estimate is ``target_estimate`` (mm^3, the estimate's units).

    Returns
    -------
    params : (N, 23) array
    factors : (N,) array
        The width factor of each row (1: unchanged).
    """
    v = np.atleast_2d(np.asarray(params, dtype=float))
    n = v.shape[0]
    if n == 0:
        return v.copy(), np.ones(0)
    padded = np.concatenate([v, np.repeat(v[-1:], bucket(n, ROW_BUCKET) - n, axis=0)])
    factors, _ = _width_factors(jnp.asarray(padded), jnp.asarray(float(target_estimate)))
    f = np.asarray(factors)[:n]
    out = v.copy()
    out[:, _WIDTHS] *= f[:, None]
    return out, f


# ---------------------------------------------------------------------- palate clearing
#: Rigid moves of :func:`clear_palate` per frame (the excess of a rigidly moved outline changes
#: as the palate curves under it; three moves leave < 0.01 mm on the bundled speaker).
_CLEAR_STEPS = 3


def _clear_one(vec: jnp.ndarray, palate, tolerance: jnp.ndarray) -> tuple:
    from ..geometry._outline import outline_points
    from ..model import MIDSAGITTAL_TOPOLOGY

    grad = jax.grad(lambda p: palate.midsagittal_excess(p[None])[0])
    shift = jnp.zeros(2)
    excess0 = None
    for _ in range(_CLEAR_STEPS):
        v = vec.at[_I["x0"]].add(shift[0]).at[_I["y0"]].add(shift[1])
        P = skeleton(ShapeParams.from_vector(v))
        pts, _ = outline_points(P, v[_I["rho"]], v[_I["V0"]], MIDSAGITTAL_TOPOLOGY)
        ex = palate.midsagittal_excess(pts)
        k = jnp.argmax(ex)
        worst = ex[k]
        excess0 = worst if excess0 is None else excess0
        n = grad(pts[k])
        n = n / jnp.maximum(jnp.linalg.norm(n), 1e-12)  # outward: the excess grows along it
        move = jnp.where(worst > tolerance, worst - 0.5 * tolerance, 0.0)
        shift = shift - move * n
    return shift, excess0


def _clear_batch_traced(vecs, palate, tolerance):
    return jax.vmap(_clear_one, in_axes=(0, None, None))(vecs, palate, tolerance)


def _clear_batch(vecs, palate, tolerance):
    return _program("clear_palate", _clear_batch_traced)(vecs, palate, tolerance)


def clear_palate(params: Any, palate, tolerance_mm: float = 0.1
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows of shape parameters (N, 23) moved rigidly (their tip) out of the palate where their
    midsagittal section crosses it by more than ``tolerance_mm``.

    The move is along the palate's normal at the deepest point, to half the tolerance inside,
    repeated :data:`_CLEAR_STEPS` times: lengths, angles, widths and so the volume are kept, a
    tongue in contact (within the tolerance) is left where it is.

    Returns
    -------
    params : (N, 23) array
    shift : (N, 2) array, mm
        The move of each row (zero where it was inside).
    excess : (N,) array, mm
        Each row's largest excess before the move.
    """
    v = np.atleast_2d(np.asarray(params, dtype=float))
    n = v.shape[0]
    if n == 0:
        return v.copy(), np.zeros((0, 2)), np.zeros(0)
    padded = np.concatenate([v, np.repeat(v[-1:], bucket(n, ROW_BUCKET) - n, axis=0)])
    shift, excess = _clear_batch(jnp.asarray(padded), palate, jnp.asarray(float(tolerance_mm)))
    shift = np.asarray(shift)[:n]
    out = v.copy()
    out[:, _I["x0"]] += shift[:, 0]
    out[:, _I["y0"]] += shift[:, 1]
    return out, shift, np.asarray(excess)[:n]
