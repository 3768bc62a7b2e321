"""Pixel <-> mm calibration of a contour image and its sidecar JSON.

The sidecar contract (``NAME.json`` beside ``NAME.png`` / ``NAME.jpg``):

``mm_per_px`` (number > 0) and ``origin_px`` (``[col, row]`` of the (0, 0) mm point, pixel
centres at integer indices, rows growing downwards while y grows upwards) are required.  They
define the axis-aligned map ``col = origin_col + x / mm_per_px``, ``row = origin_row -
y / mm_per_px``.  Optional keys:

``px_from_mm``
    A general (2, 3) affine map ``[col, row] = M @ [x, y, 1]`` (for rotated or sheared scans).
    When present it is used; ``origin_px`` must equal its last column and ``mm_per_px`` its
    mean scale ``1 / sqrt(|det M[:, :2]|)`` (to 0.01 px and 0.1 %), otherwise the calibration
    is inconsistent.
``image_size_px``
    ``[width, height]``; checked against the image.
``plot_area_px``
    Polygon (``[[col, row], ...]``) of the plot area; ink outside it (frame, tick labels,
    titles) is ignored.
``tip_direction``
    ``[dx, dy]`` in mm; the digitised curve ends at the end furthest along it (default
    ``[1, 0]``: the tip is the anterior end).
``curves``
    List of ``{"index": K, "color": "#rrggbb", ...}``: lets ``curve=K`` select a curve by its
    colour.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from jtongue import InputError


@dataclass(frozen=True)
class Calibration:
    """Affine mm -> pixel map of an image, with the optional sidecar hints.

    Attributes
    ----------
    px_from_mm : (2, 3) array
        ``[col, row] = px_from_mm @ [x_mm, y_mm, 1]``.
    source : str
        Where the calibration came from (for messages).
    image_size_px : (width, height) or None
    plot_area_px : (K, 2) array or None
    tip_direction : (2,) array
    curves : list of dict
        The sidecar's curve descriptions (may be empty).
    document : dict
        The whole parsed sidecar.
    """

    px_from_mm: np.ndarray
    source: str = "calibration"
    image_size_px: tuple[int, int] | None = None
    plot_area_px: np.ndarray | None = None
    tip_direction: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0]))
    curves: list = field(default_factory=list)
    document: dict = field(default_factory=dict)

    @property
    def mm_per_px(self) -> float:
        """Mean size of one pixel, mm."""
        return float(1.0 / np.sqrt(abs(np.linalg.det(self.px_from_mm[:, :2]))))

    def mm_to_px(self, points_mm: np.ndarray) -> np.ndarray:
        """(N, 2) mm -> (N, 2) ``[col, row]`` pixel coordinates."""
        p = np.asarray(points_mm, dtype=float)
        return p @ self.px_from_mm[:, :2].T + self.px_from_mm[:, 2]

    def px_to_mm(self, points_px: np.ndarray) -> np.ndarray:
        """(N, 2) ``[col, row]`` pixel coordinates -> (N, 2) mm."""
        p = np.asarray(points_px, dtype=float) - self.px_from_mm[:, 2]
        return p @ np.linalg.inv(self.px_from_mm[:, :2]).T

    @classmethod
    def from_mapping(cls, doc: Mapping[str, Any], *, source: str = "calibration") -> Calibration:
        """Parse a sidecar document (see the module docstring); ``InputError`` when invalid."""
        if not isinstance(doc, Mapping):
            raise InputError(f"{source}: calibration must be a JSON object")
        mm_per_px = _positive_number(doc, "mm_per_px", source)
        origin = _vector(doc, "origin_px", 2, source)
        if doc.get("px_from_mm") is not None:
            try:
                m = np.asarray(doc["px_from_mm"], dtype=float)
            except (TypeError, ValueError) as exc:
                raise InputError(f"{source}: px_from_mm must be a 2x3 array of numbers") from exc
            if m.shape != (2, 3) or not np.all(np.isfinite(m)):
                raise InputError(f"{source}: px_from_mm must be a 2x3 array of finite numbers")
            if abs(np.linalg.det(m[:, :2])) < 1e-12:
                raise InputError(f"{source}: px_from_mm is singular")
            _check_consistent(m, mm_per_px, origin, source)
        else:
            s = 1.0 / mm_per_px
            m = np.array([[s, 0.0, origin[0]], [0.0, -s, origin[1]]])
        size = None
        if doc.get("image_size_px") is not None:
            w, h = _vector(doc, "image_size_px", 2, source)
            if w < 1 or h < 1 or w != int(w) or h != int(h):
                raise InputError(f"{source}: image_size_px must be two positive integers")
            size = (int(w), int(h))
        area = None
        if doc.get("plot_area_px") is not None:
            try:
                area = np.asarray(doc["plot_area_px"], dtype=float)
            except (TypeError, ValueError) as exc:
                raise InputError(f"{source}: plot_area_px must be a list of [col, row]") from exc
            if area.ndim != 2 or area.shape[1] != 2 or len(area) < 3:
                raise InputError(f"{source}: plot_area_px must be >= 3 [col, row] corners")
        tip = np.array([1.0, 0.0])
        if doc.get("tip_direction") is not None:
            tip = _vector(doc, "tip_direction", 2, source)
            if np.linalg.norm(tip) == 0:
                raise InputError(f"{source}: tip_direction must not be zero")
        curves = doc.get("curves") or []
        if not isinstance(curves, list) or not all(isinstance(c, Mapping) for c in curves):
            raise InputError(f"{source}: curves must be a list of objects")
        return cls(m, source=source, image_size_px=size, plot_area_px=area,
                   tip_direction=tip, curves=list(curves), document=dict(doc))

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> Calibration:
        """Read a calibration / sidecar JSON file."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise InputError(f"cannot read calibration file {path}: {exc.strerror or exc}") from exc
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"calibration file {path}: not valid JSON ({exc})") from exc
        return cls.from_mapping(doc, source=str(path))

    @classmethod
    def from_points(cls, points: Any, *, source: str = "calibration points",
                    tip_direction: Any = None) -> Calibration:
        """Calibration from known points ``(px, py, mm_x, mm_y)``.

    ``px, py`` are pixel coordinates (``[col, row]``, pixel centres at integers, rows down),
    ``mm_x, mm_y`` the same points in mm (y up).  Two points give a similarity (rotation, one
    scale for both axes, the row flip): exact for a figure drawn to scale, rotated or not.
    Three or more give the least-squares affine map (separate x and y scales, shear): use it
    when the axes are not to scale; the points must not lie on one line.

    Parameters
    ----------
    points : sequence of (px, py, mm_x, mm_y)
    source : str
        Name used in messages.
    tip_direction : (2,), optional
        As in the sidecar (default ``[1, 0]``).

    Returns
    -------
    Calibration

    Raises
    ------
    InputError
        Fewer than 2 points, coinciding points, collinear points (3 or more).
    """
        return _from_points(cls, points, source=source, tip_direction=tip_direction)

    def check_image(self, width: int, height: int, image: str) -> None:
        """Raise ``InputError`` when the image size disagrees with ``image_size_px``."""
        if self.image_size_px is not None and self.image_size_px != (width, height):
            raise InputError(
                f"{self.source}: image_size_px {list(self.image_size_px)} does not match the "
                f"image {image} ({width} x {height} px): calibration is for another image"
            )


def _positive_number(doc: Mapping[str, Any], key: str, source: str) -> float:
    if key not in doc:
        raise InputError(f"{source}: calibration has no {key!r}")
    v = doc[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v <= 0:
        raise InputError(f"{source}: {key} must be a positive number of mm, got {v!r}")
    return float(v)


def _vector(doc: Mapping[str, Any], key: str, n: int, source: str) -> np.ndarray:
    if key not in doc:
        raise InputError(f"{source}: calibration has no {key!r}")
    v = doc[key]
    ok = isinstance(v, list | tuple) and len(v) == n and all(
        isinstance(x, int | float) and not isinstance(x, bool) and np.isfinite(x) for x in v)
    if not ok:
        raise InputError(f"{source}: {key} must be a list of {n} finite numbers, got {v!r}")
    return np.asarray(v, dtype=float)


def _check_consistent(m: np.ndarray, mm_per_px: float, origin: np.ndarray, source: str) -> None:
    if np.max(np.abs(m[:, 2] - origin)) > 0.01:
        raise InputError(
            f"{source}: inconsistent calibration: origin_px {origin.tolist()} differs from the "
            f"translation of px_from_mm {m[:, 2].round(3).tolist()}"
        )
    scale = 1.0 / np.sqrt(abs(np.linalg.det(m[:, :2])))
    if abs(scale - mm_per_px) > 1e-3 * mm_per_px:
        raise InputError(
            f"{source}: inconsistent calibration: mm_per_px {mm_per_px} differs from the scale "
            f"of px_from_mm ({scale:.6g} mm/px)"
        )


def sidecar_path(image_path: str | os.PathLike) -> Path:
    """Where the sidecar of ``image_path`` lives: same folder and stem, suffix ``.json``."""
    return Path(image_path).with_suffix(".json")


def resolve_calibration(image_path: str | os.PathLike,
                        calibration: Calibration | Mapping[str, Any] | str | os.PathLike | None
                        ) -> Calibration:
    """The calibration to use for ``image_path``.

    ``calibration`` may be a :class:`Calibration`, a mapping (sidecar-style keys) or a JSON
    file path; when it is ``None`` the sidecar ``NAME.json`` beside the image is read.  An
    explicit calibration replaces the sidecar entirely.
    """
    if isinstance(calibration, Calibration):
        return calibration
    if isinstance(calibration, Mapping):
        return Calibration.from_mapping(calibration)
    if calibration is not None:
        return Calibration.from_json(calibration)
    side = sidecar_path(image_path)
    if not side.is_file():
        raise InputError(
            f"no calibration for {image_path}: expected the sidecar {side} (with mm_per_px and "
            f"origin_px) or an explicit calibration"
        )
    return Calibration.from_json(side)


# ---------------------------------------------------------------------------- without a sidecar
def _point_pairs(points: Any, source: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        arr = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{source}: points must be (px, py, mm_x, mm_y) numbers") from exc
    if arr.ndim != 2 or arr.shape[1] != 4 or len(arr) < 2:
        raise InputError(f"{source}: need at least 2 points (px, py, mm_x, mm_y), got "
                         f"shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{source}: points must be finite numbers")
    return arr[:, :2], arr[:, 2:]


def _from_points(cls, points: Any, *, source: str = "calibration points",
                 tip_direction: Any = None) -> Calibration:
    px, mm = _point_pairs(points, source)
    span_mm = np.ptp(mm, axis=0)
    if np.hypot(*span_mm) < 1e-9 or np.hypot(*np.ptp(px, axis=0)) < 1e-9:
        raise InputError(f"{source}: the points coincide (in mm or in pixels); pick points "
                         f"far apart")
    if len(px) == 2:
        # Similarity with the image's row axis flipped: z_px = a conj(z_mm) + b (complex).
        zp = px[:, 0] + 1j * px[:, 1]
        zm = mm[:, 0] + 1j * mm[:, 1]
        a = (zp[1] - zp[0]) / np.conj(zm[1] - zm[0])
        b = zp[0] - a * np.conj(zm[0])
        m = np.array([[a.real, a.imag, b.real], [a.imag, -a.real, b.imag]])
    else:
        design = np.column_stack([mm, np.ones(len(mm))])
        if np.linalg.matrix_rank(design, tol=1e-9 * max(1.0, np.abs(mm).max())) < 3:
            raise InputError(f"{source}: {len(px)} points on one line fix no affine map; "
                             f"pick points not in a line (or give exactly 2)")
        sol, *_ = np.linalg.lstsq(design, px, rcond=None)
        m = sol.T
    if abs(np.linalg.det(m[:, :2])) < 1e-12:
        raise InputError(f"{source}: the points give a singular map")
    tip = np.array([1.0, 0.0]) if tip_direction is None else np.asarray(tip_direction, float)
    doc = {"points": np.asarray(points, float).tolist()}
    return cls(m, source=source, tip_direction=tip, document=doc)


def calibration_from_cli(values: list[str] | tuple[str, ...]) -> Calibration:
    """Parse ``--calibrate PX,PY=MMX,MMY`` options (each one string) into a calibration.

    Parameters
    ----------
    values : list of str
        E.g. ``["152,610=-80,-40", "865,118=10,30"]``.

    Returns
    -------
    Calibration
        :meth:`Calibration.from_points` of the parsed points.

    Raises
    ------
    InputError
        A value not of the form ``PX,PY=MMX,MMY`` or fewer than two of them.
    """
    points = []
    for v in values:
        try:
            left, right = str(v).split("=")
            px = [float(t) for t in left.split(",")]
            mm = [float(t) for t in right.split(",")]
            if len(px) != 2 or len(mm) != 2:
                raise ValueError
        except ValueError:
            raise InputError(f"--calibrate {v!r}: expected PX,PY=MMX,MMY (pixel column,row = "
                             f"x,y in mm), e.g. 152,610=-80,-40") from None
        points.append((*px, *mm))
    if len(points) < 2:
        raise InputError(f"--calibrate needs at least 2 points, got {len(points)}")
    return Calibration.from_points(points, source="--calibrate")
