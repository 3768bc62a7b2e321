"""Pose / form coordinates of a tongue shape, the space in which targets are interpolated.

:class:`~jtongue.ShapeParams` places the skeleton by its tip ``(x0, y0)`` and the orientation
``a1`` of the first median edge, so changing a turning angle at a fixed tip swings the root
through tens of millimetres.  Interpolating there mixes one target's form with another's
placement badly.  The coarticulation models therefore interpolate in *pose / form* coordinates:
the same 23-vector with ``(x0, y0, a1)`` replaced by

* ``cx, cy`` -- the centroid (mm) of the four median points vl0..vl3, and
* ``psi`` -- the mean direction (rad, from -x, up positive) of the three median edges,
  weighted by their lengths: ``psi = (l1 t1 + l2 t2 + l3 t3) / (l1 + l2 + l3)`` with
  ``t1 = a1``, ``t2 = a1 - a2``, ``t3 = a1 - a2 - a3``.

``(cx, cy, psi)`` (with ``z0``) is the rigid pose of the skeleton in the sagittal plane; the
other 20 fields -- lengths, turning angles, lateral lengths and elevations, charge -- are its
form and are unchanged by a rigid motion, so curvature is a function of the form alone.
"""

from __future__ import annotations

import numpy as np

from ._tongue import IDX

_X, _Y, _A1 = IDX["x0"], IDX["y0"], IDX["a1"]
_L1, _L2, _L3, _A2, _A3 = IDX["l1"], IDX["l2"], IDX["l3"], IDX["a2"], IDX["a3"]


def _chain_offset(v: np.ndarray, a1: np.ndarray) -> np.ndarray:
    """Centroid of vl0..vl3 relative to the tip (..., 2) for first-edge orientation ``a1``."""
    l1, l2, l3 = v[..., _L1], v[..., _L2], v[..., _L3]
    t1 = a1
    t2 = t1 - v[..., _A2]
    t3 = t2 - v[..., _A3]

    def u(t):
        return np.stack([-np.cos(t), np.sin(t)], axis=-1)

    p1 = l1[..., None] * u(t1)
    p2 = p1 + l2[..., None] * u(t2)
    p3 = p2 + l3[..., None] * u(t3)
    return (p1 + p2 + p3) / 4.0


def _mean_turn(v: np.ndarray) -> np.ndarray:
    """``a1 - psi``: the length-weighted mean of the turning accumulated along the chain."""
    l1, l2, l3 = v[..., _L1], v[..., _L2], v[..., _L3]
    return (l2 * v[..., _A2] + l3 * (v[..., _A2] + v[..., _A3])) / (l1 + l2 + l3)


def to_pose_form(vectors) -> np.ndarray:
    """Shape-parameter vectors (..., 23) -> pose/form vectors (cx, cy, psi in x0, y0, a1)."""
    v = np.array(vectors, dtype=float)
    out = v.copy()
    offset = _chain_offset(v, v[..., _A1])
    out[..., _X] = v[..., _X] + offset[..., 0]
    out[..., _Y] = v[..., _Y] + offset[..., 1]
    out[..., _A1] = v[..., _A1] - _mean_turn(v)
    return out


def from_pose_form(vectors) -> np.ndarray:
    """Inverse of :func:`to_pose_form`."""
    w = np.array(vectors, dtype=float)
    out = w.copy()
    a1 = w[..., _A1] + _mean_turn(w)
    offset = _chain_offset(w, a1)
    out[..., _A1] = a1
    out[..., _X] = w[..., _X] - offset[..., 0]
    out[..., _Y] = w[..., _Y] - offset[..., 1]
    return out


# ---------------------------------------------------------------------- median-point coordinates
#: The fields the four median points vl0..vl3 determine (in the sagittal plane).
CHAIN_FIELDS = ("x0", "y0", "l1", "l2", "l3", "a1", "a2", "a3")
_CHAIN_IDX = np.array([IDX[f] for f in CHAIN_FIELDS])


def chain_points(vectors) -> np.ndarray:
    """Median points vl0..vl3 (..., 4, 2) of shape-parameter vectors (..., 23), mm."""
    v = np.asarray(vectors, dtype=float)
    tip = np.stack([v[..., _X], v[..., _Y]], axis=-1)
    t1 = v[..., _A1]
    t2 = t1 - v[..., _A2]
    t3 = t2 - v[..., _A3]

    def u(t):
        return np.stack([-np.cos(t), np.sin(t)], axis=-1)

    p1 = tip + v[..., _L1, None] * u(t1)
    p2 = p1 + v[..., _L2, None] * u(t2)
    p3 = p2 + v[..., _L3, None] * u(t3)
    return np.stack([tip, p1, p2, p3], axis=-2)


def _near(angle: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``angle`` shifted by whole turns to lie within pi of ``reference``."""
    return angle + 2.0 * np.pi * np.round((reference - angle) / (2.0 * np.pi))


def with_chain_points(vectors, points) -> np.ndarray:
    """Vectors (..., 23) whose median chain passes through ``points`` (..., 4, 2).

    Inverse of :func:`chain_points` for the fields in :data:`CHAIN_FIELDS`; the other fields
    are kept.  Angles are taken on the branch nearest the vectors' own angles (so a turning
    angle beyond +-pi survives), and a median edge of zero length keeps the vectors' direction.
    """
    v = np.array(vectors, dtype=float)
    p = np.asarray(points, dtype=float)
    edges = np.diff(p, axis=-2)                                  # (..., 3, 2)
    lengths = np.linalg.norm(edges, axis=-1)
    ref_t1 = v[..., _A1]
    ref_t2 = ref_t1 - v[..., _A2]
    ref_t3 = ref_t2 - v[..., _A3]
    ref = np.stack([ref_t1, ref_t2, ref_t3], axis=-1)
    theta = np.arctan2(edges[..., 1], -edges[..., 0])            # from -x, up positive
    theta = np.where(lengths > 1e-9, theta, ref)
    # unwrap edge by edge so that each turning angle stays near the reference turning angle
    t1 = _near(theta[..., 0], ref[..., 0])
    a2 = _near(t1 - theta[..., 1], v[..., _A2])
    a3 = _near((t1 - a2) - theta[..., 2], v[..., _A3])
    v[..., _X], v[..., _Y] = p[..., 0, 0], p[..., 0, 1]
    v[..., _L1], v[..., _L2], v[..., _L3] = lengths[..., 0], lengths[..., 1], lengths[..., 2]
    v[..., _A1], v[..., _A2], v[..., _A3] = t1, a2, a3
    return v


def closest_placement(form_vector, points) -> np.ndarray:
    """Pose/form vector with the form of ``form_vector`` (a pose/form vector) placed rigidly
    as close as possible to the median points ``points`` (4, 2): least squares over the four
    points (2-D Kabsch), so its centroid is theirs and its mean direction is turned by the
    best-fitting rotation."""
    w = np.array(form_vector, dtype=float)
    q = chain_points(from_pose_form(w))
    p = np.asarray(points, dtype=float)
    qc, pc = q - q.mean(axis=0), p - p.mean(axis=0)
    cross = np.sum(qc[:, 0] * pc[:, 1] - qc[:, 1] * pc[:, 0])
    dot = np.sum(qc * pc)
    phi = np.arctan2(cross, dot)  # counter-clockwise turn of the best fit
    w[_X], w[_Y] = p.mean(axis=0)
    w[_A1] = w[_A1] - phi  # directions are measured from -x, up positive: a CCW turn lowers them
    return w
