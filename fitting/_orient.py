"""Orientation and frame of measured data: :func:`orient_contour`, :func:`check_orientation`
and :func:`palate_frame_notes`.

The fits assume the model frame: mm, x anterior (towards the lips), y up, origin at the upper
incisal edge.  Data from another frame -- a probe's (ultrasound), a mirrored image (the
speaker facing left), a head tilted against the occlusal plane -- fit badly without saying so:
a mirrored contour is fitted as a backwards tongue, a rotated one ends outside the palate.
:func:`orient_contour` brings such data into the model frame, :func:`check_orientation`
refuses a contour that is a mirrored tongue, and :func:`palate_frame_notes` says when a fitted
tongue leaves the palate's frame.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jtongue import InputError

#: A contour is taken for a mirrored tongue when its lower end (the root, running down the
#: pharynx) lies this fraction of the contour's extent (the larger side of its bounding box)
#: in front of its upper end (the tip or blade) ...
MIRROR_X_FRACTION = 0.15
#: ... and this fraction of the extent below it.
MIRROR_Y_FRACTION = 0.25
#: Tolerance (mm) of :func:`palate_frame_notes`: a fitted outline further outside the palate
#: than this (a fit with a palate keeps its outline within about 0.3 mm of it) ...
PALATE_EXCESS_MM = 1.5
#: ... or a tongue tip further in front of the incisal edge than this ...
TIP_AHEAD_MM = 5.0
#: ... or a target contour further outside the palate than this (the fit is then held inside
#: the palate and misses the contour where it crosses it).  Another speaker's contours reach
#: a little way into the default palate (Maeda's 41 shapes: up to 3.3 mm), a contour in
#: another frame much further (the rotated and shifted figure-4 ``AA`` of docs/fitting.md:
#: 5.7 mm).
TARGET_EXCESS_MM = 4.0


def _points(points: Any, what: str = "points") -> np.ndarray:
    try:
        arr = np.array(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} must be an (N, 2) array of numbers (mm)") from exc
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise InputError(f"{what} must be an (N, 2) array (mm), got shape {arr.shape}")
    return arr


def _rotation(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def orient_contour(points: Any, *, flip_x: bool = False, rotate_deg: float = 0.0,
                   occlusal: Any = None) -> np.ndarray:
    """Bring points (a contour, sensor positions) into the model frame.

    The steps, in this order:

    1. ``flip_x``: mirror ``x -> -x`` (data of a speaker facing left, an image read with the
       lips on the left); the origin stays where it is.
    2. ``occlusal``: two points ``(back, front)`` on the occlusal plane, in the data's frame
       (the frame the points are given in, before the flip; they are flipped with the
       points): the data are translated so that ``front`` is the origin and rotated about it
       so that the line from ``back`` to ``front`` points along ``+x`` (anterior).  Give the
       upper incisal edge as ``front`` (the model's origin) when it is the front point of the
       bite plane; otherwise the origin is the front point, and the palate must be in the
       same frame.
    3. ``rotate_deg``: rotate about the origin by this many degrees, anticlockwise (positive
       raises the anterior side: x towards y).

    Columns beyond the first two (a lateral z) are kept as they are.

    Parameters
    ----------
    points : (N, 2) or (N, 3) array_like, mm
    flip_x : bool
    rotate_deg : float
    occlusal : ((x1, y1), (x2, y2)), optional

    Returns
    -------
    (N, 2) or (N, 3) ndarray

    Raises
    ------
    jtongue.InputError
        Bad points, a non-finite angle, occlusal points that are not two distinct 2-D points.
    """
    arr = _points(points)
    xy = arr[:, :2].copy()
    if not isinstance(rotate_deg, int | float) or not math.isfinite(rotate_deg):
        raise InputError(f"rotate_deg must be a finite number of degrees, got {rotate_deg!r}")
    if flip_x:
        xy[:, 0] = -xy[:, 0]
    if occlusal is not None:
        try:
            occ = np.array(occlusal, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError("occlusal must be two points ((x1, y1), (x2, y2)) in mm") from exc
        if occ.shape != (2, 2) or not np.all(np.isfinite(occ)):
            raise InputError(f"occlusal must be two finite points (back, front) "
                             f"((x1, y1), (x2, y2)), got {occ.tolist()}")
        if flip_x:
            occ[:, 0] = -occ[:, 0]
        back, front = occ
        d = front - back
        if np.hypot(*d) < 1e-6:
            raise InputError("occlusal: the two points coincide; give two points of the "
                             "occlusal plane (back, front)")
        xy = (xy - front) @ _rotation(-math.degrees(math.atan2(d[1], d[0]))).T
    if rotate_deg:
        xy = xy @ _rotation(float(rotate_deg)).T
    out = arr.copy()
    out[:, :2] = xy
    return out


def mirrored(points: Any) -> bool:
    """Whether a contour is a mirrored tongue: its low end (the root, running down the
    pharynx) lies well in front of its high end (see :data:`MIRROR_X_FRACTION` and
    :data:`MIRROR_Y_FRACTION`).  Contours whose ends are close in height (an ultrasound
    contour cut short at both ends) are never called mirrored: they do not say which end is
    the root."""
    arr = _points(points)[:, :2]
    arr = arr[np.all(np.isfinite(arr), axis=1)]
    if len(arr) < 3:
        return False
    extent = float(np.max(np.ptp(arr, axis=0)))
    if extent <= 0:
        return False
    a, b = arr[0], arr[-1]
    low, high = (a, b) if a[1] < b[1] else (b, a)
    return bool(high[1] - low[1] > MIRROR_Y_FRACTION * extent
                and low[0] - high[0] > MIRROR_X_FRACTION * extent)


def check_orientation(points: Any, source: str = "contour") -> None:
    """Raise :class:`~jtongue.InputError` when ``points`` is a mirrored tongue (tip to the
    left; :func:`mirrored`), naming ``--flip-x`` (``flip_x=True`` of :func:`orient_contour`).

    Parameters
    ----------
    points : (N, 2) array_like, mm
    source : str
        What the points are (a file, a shape name), for the message.
    """
    if mirrored(points):
        raise InputError(
            f"{source}: the contour looks mirrored (its lower end, the root, lies in front of "
            "its upper end, the tip): the model frame has x pointing to the lips.  Flip it "
            "with --flip-x (orient_contour(points, flip_x=True)), or pass "
            "check_orientation=False if it is right")


def _incisal_x(palate: Any) -> float | None:
    """x (mm) of the palate's incisal edge, where the palate says where it is."""
    if getattr(palate, "kind", "sphere") == "outline":
        if palate.incisal is None or float(np.asarray(palate.incisal)) < 0.5:
            return None
        return float(np.max(np.asarray(palate.outline)[:, 0]))
    return float(np.asarray(palate.teeth_origin)[0])


def palate_frame_notes(outline_mm: Any, palate: Any, target_mm: Any = None) -> list[str]:
    """What says that a fitted tongue left the palate's frame, one line each (empty: none).

    Checked on the fitted outline ``outline_mm`` (a result's ``model_contour_mm``): it lies
    no more than :data:`PALATE_EXCESS_MM` outside the palate, and its most anterior point no
    more than :data:`TIP_AHEAD_MM` in front of the palate's incisal edge (where the palate
    knows it); the target ``target_mm`` (the measured contour) lies no more than
    :data:`TARGET_EXCESS_MM` outside the palate.  Each means that the contour and the palate
    are not in one frame (rotated, shifted, mirrored or scaled data).
    """
    from jtongue.speaker._constriction import midsagittal_excess

    outline = _points(outline_mm, "outline")[:, :2]
    notes: list[str] = []
    if len(outline) == 0:
        return notes
    worst = float(np.max(midsagittal_excess(palate, outline)))
    if worst > PALATE_EXCESS_MM:
        notes.append(f"the fitted tongue lies {worst:.1f} mm outside the palate (limit "
                     f"{PALATE_EXCESS_MM:g} mm): are the contour and the palate in one frame? "
                     "(see --rotate, --occlusal, --flip-x)")
    if target_mm is not None and len(target_mm):
        t_worst = float(np.max(midsagittal_excess(palate, _points(target_mm)[:, :2])))
        if t_worst > TARGET_EXCESS_MM:
            notes.append(f"the contour lies {t_worst:.1f} mm outside the palate (limit "
                         f"{TARGET_EXCESS_MM:g} mm), so the fit, held inside, misses it there: "
                         "are the contour and the palate in one frame? (see --rotate, "
                         "--occlusal, --flip-x)")
    incisal = _incisal_x(palate)
    if incisal is not None:
        ahead = float(np.max(outline[:, 0])) - incisal
        if ahead > TIP_AHEAD_MM:
            notes.append(f"the fitted tongue reaches {ahead:.1f} mm in front of the incisal "
                         f"edge (limit {TIP_AHEAD_MM:g} mm): are the contour and the palate in "
                         "one frame (x anterior, origin at the upper incisal edge)?")
    return notes


__all__ = ["check_orientation", "mirrored", "orient_contour", "palate_frame_notes"]
