"""``read_frames``, ``read_contours``, ``read_sensors`` and ``write_contours_csv``: every format,
one shape."""

from __future__ import annotations

import csv
import io
import math
import os
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jtongue import InputError
from jtongue._errors import check_positive

from ._common import UNIT_MM, UNITS, Raw, read_bytes
from ._detect import EMA_FORMATS, FORMATS, check_format, detect
from ._ema import SensorRecording

#: Likelihood below which a DeepLabCut point is dropped (DeepLabCut's own plotting default).
MIN_LIKELIHOOD = 0.6


def _source(path: str | os.PathLike) -> tuple[Path, bytes]:
    if not isinstance(path, str | os.PathLike):
        raise InputError(f"a contour file must be a path, got {type(path).__name__} {path!r}")
    path = Path(path)
    if not path.exists():
        raise InputError(f"contour file {path} does not exist")
    return path, read_bytes(path)


def _raw(path: Path, data: bytes, fmt: str, *, mm_per_px, origin_px, min_likelihood,
         probe_origin_mm, curve, calibration) -> Raw:
    """The reader of ``fmt`` applied to the file."""
    if fmt in EMA_FORMATS:
        rec = _sensors(path, data, fmt)
        raise InputError(
            f"{path} is an EMA recording ({FORMATS[fmt].split(': ', 1)[1].split(' (')[0]}) "
            f"of sensor points, not a contour: channels {', '.join(rec.names)}; fit it with "
            "fitting.fit_points or `jtongue fit FILE --sensors TT=ch3,...` (read it with "
            "fitting.read_sensors)")
    if fmt == "table":
        from ._table import read_table
        return read_table(path, data)
    if fmt == "getcontours":
        from ._getcontours import read_long
        return read_long(path, data)
    if fmt == "edgetrak":
        from ._getcontours import read_wide
        return read_wide(path, data)
    if fmt in ("aaa", "aaa-polar"):
        from ._aaa import read_aaa
        origin = _pair(probe_origin_mm, "probe_origin_mm")
        return read_aaa(path, data, polar=fmt == "aaa-polar", probe_origin_mm=origin)
    if fmt == "deeplabcut":
        from ._deeplabcut import read_dlc_csv
        return read_dlc_csv(path, data, min_likelihood=min_likelihood)
    if fmt == "deeplabcut-h5":
        from ._deeplabcut import read_dlc_h5
        return read_dlc_h5(path, min_likelihood=min_likelihood)
    if fmt == "dicom":
        from ._dicom import read_dicom
        frames = read_dicom(path, mm_per_px=mm_per_px, origin_px=origin_px, curve=curve)
        return Raw(frames, units="mm", sequence=len(frames) > 1, notes=["calibrated"])
    if fmt == "image":
        from data_synthetic import digitize
        return Raw({"0": digitize(path, calibration=calibration, curve=curve)}, units="mm",
                   sequence=False, notes=["calibrated"])
    raise InputError(f"unknown format {fmt!r}")  # pragma: no cover - check_format guards


def _pair(value, name: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be two numbers, got {value!r}") from None
    if not (np.isfinite(a) and np.isfinite(b)):
        raise InputError(f"{name} must be finite, got {value!r}")
    return a, b


def _to_mm(path: Path, raw: Raw, units: str | None, mm_per_px, origin_px
           ) -> dict[str, np.ndarray]:
    """The frames of ``raw`` in mm (pixels through ``mm_per_px`` and ``origin_px``)."""
    unit = raw.units if units is None else units
    if unit not in UNITS:
        raise InputError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    if "calibrated" in raw.notes:
        if units not in (None, "mm"):
            raise InputError(f"{path}: an image is calibrated by its own spacing; units= does "
                             "not apply")
        return raw.frames
    if unit == "px":
        if mm_per_px is None:
            raise InputError(f"{path} is in pixels: give mm_per_px (--mm-per-px) and "
                             "optionally origin_px (--origin-px COL,ROW)")
        s = check_positive("mm_per_px", mm_per_px)
        ox, oy = (0.0, 0.0) if origin_px is None else _pair(origin_px, "origin_px")
        # [col, row] with rows downwards -> x right, y up
        out = {k: np.column_stack([(p[:, 0] - ox) * s, (oy - p[:, 1]) * s])
               for k, p in raw.frames.items()}
    else:
        if mm_per_px is not None:
            raise InputError(f"{path} is in {unit}, not pixels: mm_per_px does not apply "
                             "(give units='px' to read its numbers as pixels)")
        scale = UNIT_MM[unit]
        out = {k: p * scale if scale != 1.0 else p for k, p in raw.frames.items()}
    for k, p in out.items():
        if not np.all(np.isfinite(p)):
            raise InputError(f"{path}: frame {k}: coordinates overflow when converted to mm")
    return out


@dataclass(frozen=True)
class Frames:
    """The frames of a contour file, in the file's order: names, times and points.

    Attributes
    ----------
    names : tuple of str
        Frame or shape names (the keys of :func:`read_contours`).
    times_s : tuple of float or None
        Each frame's time in the recording, s, where the file gives it (GetContours ``TIME``,
        an AAA time column, our CSV's ``time_s``, a DeepLabCut frame index with ``fps``),
        else None.
    points : tuple of (N, 2) float64 arrays
        Each frame's points, mm.
    format : str
        The format read (a name from :data:`FORMATS`).
    sequence : bool
        Whether the file is a sequence (its own frame names) or one contour (key ``"0"``).
    """

    names: tuple[str, ...]
    times_s: tuple[float | None, ...]
    points: tuple[np.ndarray, ...]
    format: str
    sequence: bool

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self) -> Iterator[tuple[str, float | None, np.ndarray]]:
        """``(name, time or None, points)`` of every frame."""
        return iter(zip(self.names, self.times_s, self.points, strict=True))

    def as_dict(self) -> dict[str, np.ndarray]:
        """``{name: points}``: what :func:`read_contours` returns."""
        return dict(zip(self.names, self.points, strict=True))

    def times(self) -> dict[str, float | None]:
        """``{name: time or None}``."""
        return dict(zip(self.names, self.times_s, strict=True))

    @property
    def has_times(self) -> bool:
        """Whether any frame has a time."""
        return any(t is not None for t in self.times_s)


def _read_frames(path: str | os.PathLike, format: str = "auto", *, units: str | None = None,
                 mm_per_px: float | None = None, origin_px=None,
                 min_likelihood: float = MIN_LIKELIHOOD, probe_origin_mm=(0.0, 0.0),
                 curve: int | None = None, calibration: Any = None,
                 fps: float | None = None) -> Frames:
    """:func:`read_frames` with the calibration of an image."""
    fmt = check_format(format)
    if units is not None and units not in UNITS:
        raise InputError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    if not (isinstance(min_likelihood, int | float) and 0.0 <= min_likelihood <= 1.0):
        raise InputError(f"min_likelihood must be a number in [0, 1], got {min_likelihood!r}")
    rate = None if fps is None else check_positive("fps", fps)
    path, data = _source(path)
    if fmt == "auto":
        fmt = detect(path, data)
    raw = _raw(path, data, fmt, mm_per_px=mm_per_px, origin_px=origin_px,
               min_likelihood=float(min_likelihood), probe_origin_mm=probe_origin_mm,
               curve=curve, calibration=calibration)
    frames = _to_mm(path, raw, units, mm_per_px, origin_px)
    empty = [k for k, p in frames.items() if len(p) == 0]
    if len(empty) == len(frames):
        raise InputError(f"{path}: no points in any frame" if frames else
                         f"{path}: no contours")
    if empty:
        from .._contour import ContourWarning

        shown = ", ".join(empty[:5]) + (" ..." if len(empty) > 5 else "")
        warnings.warn(f"{path}: {len(empty)} frame(s) without points left out ({shown})",
                      ContourWarning, stacklevel=4)
        frames = {k: p for k, p in frames.items() if len(p)}
    times = dict(raw.times)
    if rate is not None:  # frames numbered but without times of their own
        for k, n in raw.numbers.items():
            times.setdefault(k, n / rate)
    return Frames(tuple(frames),
                  tuple(times.get(k) for k in frames),
                  tuple(np.ascontiguousarray(p, dtype=np.float64) for p in frames.values()),
                  fmt, raw.sequence)


def _read(path: str | os.PathLike, format: str = "auto", **kw
          ) -> tuple[dict[str, np.ndarray], bool, str]:
    """:func:`read_contours` with whether the file is a sequence and the format read."""
    frames = _read_frames(path, format, **kw)
    return frames.as_dict(), frames.sequence, frames.format


def read_frames(path: str | os.PathLike, format: str = "auto", *, units: str | None = None,
                mm_per_px: float | None = None, origin_px=None,
                min_likelihood: float = MIN_LIKELIHOOD, probe_origin_mm=(0.0, 0.0),
                curve: int | None = None, fps: float | None = None) -> Frames:
    """Read the frames of a file in any supported format with their times.

    :func:`read_contours` with each frame's time in the recording where the file gives one:
    GetContours' ``TIME``, an AAA time column (``Time of sample in recording`` and the like),
    the ``time_s`` column of our CSV, or -- with ``fps`` -- a DeepLabCut frame index
    (``index / fps``).  EMA recordings carry their sample times in
    :attr:`SensorRecording.times_s` (:func:`read_sensors`).

    Parameters
    ----------
    path, format, units, mm_per_px, origin_px, min_likelihood, probe_origin_mm, curve
        As :func:`read_contours`.
    fps : float, optional
        Frame rate of the video, for files that number their frames without times (the
        DeepLabCut index, from 0); the others give their own times or none, and ignore it.

    Returns
    -------
    Frames
        Names, times (s or None) and points (mm) in the file's order.

    Raises
    ------
    InputError
        As :func:`read_contours`; also an ``fps`` that is not a positive number.
    """
    return _read_frames(path, format, units=units, mm_per_px=mm_per_px, origin_px=origin_px,
                        min_likelihood=min_likelihood, probe_origin_mm=probe_origin_mm,
                        curve=curve, fps=fps)


def read_contours(path: str | os.PathLike, format: str = "auto", *, units: str | None = None,
                  mm_per_px: float | None = None, origin_px=None,
                  min_likelihood: float = MIN_LIKELIHOOD, probe_origin_mm=(0.0, 0.0),
                  curve: int | None = None) -> dict[str, np.ndarray]:
    """Read the contours of a file in any supported format (``docs/formats.md``).

    The frames of :func:`read_frames` without their times.

    Parameters
    ----------
    path : path
        The file.
    format : str
        ``"auto"`` (told by the content) or a name from :data:`FORMATS`.
    units : {"mm", "cm", "m", "px"}, optional
        The unit of the file's numbers, overriding the format's (mm where the format says
        nothing; pixels for DeepLabCut, EdgeTrak and GetContours' X/Y).
    mm_per_px : float, optional
        Pixel size for pixel coordinates (required for them; refused for other units).
    origin_px : (col, row), optional
        Pixel of the mm origin (default ``(0, 0)``); rows grow downwards, y upwards.
    min_likelihood : float
        DeepLabCut points below this likelihood are dropped.
    probe_origin_mm : (x, y)
        Centre of the fan of an AAA polar export, mm.
    curve : int, optional
        Which curve of an image (see :func:`data_synthetic.digitize`).

    Returns
    -------
    dict of str -> (N, 2) float64 array
        Frame or shape name -> points in mm.  A file with one contour and no frame names is
        keyed ``"0"``.  Frames are in the file's (numeric where the names are numbers) order.
        Contours run root -> tip where the format fixes the order (AAA, images); elsewhere
        in the file's order, which the fit orients (the anterior end is the tip).  Frames
        without points are left out with a warning.

    Raises
    ------
    InputError
        Unreadable file, unknown or undetectable format, a bad value (the message names the
        file and the line or field), pixels without ``mm_per_px``, or an EMA recording
        (read those with :func:`read_sensors`).
    """
    return _read(path, format, units=units, mm_per_px=mm_per_px, origin_px=origin_px,
                 min_likelihood=min_likelihood, probe_origin_mm=probe_origin_mm,
                 curve=curve)[0]


def _sensors(path: Path, data: bytes, fmt: str) -> SensorRecording:
    from ._ema import read_est, read_hprc, read_pos

    if fmt == "carstens-pos":
        return read_pos(path, data)
    if fmt == "est-ema":
        return read_est(path, data)
    return read_hprc(path)


def read_sensors(path: str | os.PathLike, format: str = "auto", *,
                 units: str | None = None) -> SensorRecording:
    """Read an EMA recording (Carstens ``.pos``, EST ``.ema``, HPRC ``.mat``).

    Parameters
    ----------
    path : path
    format : str
        ``"auto"`` or one of ``"carstens-pos"``, ``"est-ema"``, ``"hprc-mat"``.
    units : {"mm", "cm", "m"}, optional
        The unit of the file's positions (default mm, as all three systems write).

    Returns
    -------
    SensorRecording

    Raises
    ------
    InputError
        Unreadable or damaged file, or a file that is no EMA recording.
    """
    fmt = check_format(format)
    path, data = _source(path)
    if fmt == "auto":
        fmt = detect(path, data)
    if fmt not in EMA_FORMATS:
        raise InputError(f"{path} is {FORMATS[fmt].split(':')[0]} ({fmt}), not an EMA "
                         f"recording; EMA formats: {', '.join(sorted(EMA_FORMATS))}")
    rec = _sensors(path, data, fmt)
    if units not in (None, "mm"):
        if units not in UNIT_MM:
            raise InputError(f"units must be one of {', '.join(UNIT_MM)}, got {units!r}")
        pos = rec.positions_mm * UNIT_MM[units]
        import dataclasses

        rec = dataclasses.replace(rec, positions_mm=pos)
    return rec


def _times_of(contours, times) -> Mapping[str, float | None] | None:
    """The times to write: ``times``, else those of a :class:`Frames`; None when no frame
    has one."""
    if times is None and isinstance(contours, Frames):
        times = contours.times()
    if times is None or all(t is None for t in times.values()):
        return None
    return times


def contours_csv_text(contours: Mapping[str, np.ndarray] | Frames,
                      times: Mapping[str, float | None] | None = None) -> str:
    """The ``x_mm,y_mm,frame[,time_s]`` text of ``contours`` (frame names quoted where needed).

    ``times`` (frame name -> s or None; taken from ``contours`` when it is a :class:`Frames`)
    adds the ``time_s`` column when any frame has a time, empty for the frames without one."""
    times = _times_of(contours, times)
    if isinstance(contours, Frames):
        contours = contours.as_dict()
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["x_mm", "y_mm", "frame"] + ([] if times is None else ["time_s"]))
    for key, pts in contours.items():
        p = np.asarray(pts, dtype=float).reshape(-1, 2)
        if not np.all(np.isfinite(p)):
            raise InputError(f"frame {key}: points are not finite")
        k = str(key)
        if times is None:
            w.writerows([repr(float(x)), repr(float(y)), k] for x, y in p.tolist())
            continue
        t = times.get(key)
        if t is not None and not (isinstance(t, int | float | np.floating | np.integer)
                                  and math.isfinite(t)):
            raise InputError(f"frame {key}: time {t!r} is not a finite number of seconds")
        cell = "" if t is None else repr(float(t))
        w.writerows([repr(float(x)), repr(float(y)), k, cell] for x, y in p.tolist())
    return buf.getvalue()


def write_contours_csv(contours: Mapping[str, np.ndarray] | Frames, path: str | os.PathLike,
                       times: Mapping[str, float | None] | None = None) -> None:
    """Write contours as ``x_mm,y_mm,frame`` rows, atomically (nothing is left on failure).

    With times (``times``, or those of a :class:`Frames` from :func:`read_frames`) a
    ``time_s`` column is added (s; empty for a frame without a time), which the readers read
    back."""
    from jtongue._io import write_text_atomic

    if not len(contours):
        raise InputError(f"cannot write {path}: no contours")
    write_text_atomic(path, contours_csv_text(contours, times))
