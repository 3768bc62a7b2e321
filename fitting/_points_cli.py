"""Command-line helpers for sensor (EMA) fits and data orientation, for ``jtongue fit``:
:func:`add_orientation_options`, :func:`apply_orientation`, :func:`parse_sensors` and
:func:`sensor_points`."""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from jtongue import InputError

from ._orient import orient_contour

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def add_orientation_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--flip-x``, ``--rotate DEG`` and ``--occlusal X1,Y1,X2,Y2`` to ``parser``."""
    group = parser.add_argument_group("orientation (data in another frame)")
    group.add_argument("--flip-x", action="store_true",
                       help="mirror x -> -x first (a speaker facing left)")
    group.add_argument("--occlusal", metavar="X1,Y1,X2,Y2", default=None,
                       help="two points (back, front) of the occlusal plane in the data's "
                            "frame: the data are moved so that the front point is the "
                            "origin and the plane runs along +x")
    group.add_argument("--rotate", metavar="DEG", type=float, default=0.0,
                       help="then rotate by DEG degrees anticlockwise about the origin "
                            "(positive raises the anterior side)")


def parse_occlusal(text: str | None) -> np.ndarray | None:
    """``"X1,Y1,X2,Y2"`` -> ((x1, y1), (x2, y2)); ``None`` -> ``None``."""
    if text is None:
        return None
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise InputError(f"--occlusal: expected four numbers X1,Y1,X2,Y2 (mm; back point, "
                         f"then front point), got {text!r}")
    return np.array(values).reshape(2, 2)


def apply_orientation(args: argparse.Namespace,
                      frames: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each array of ``frames`` (name -> (N, 2) or (N, 3) points) oriented by the options of
    :func:`add_orientation_options` (:func:`fitting.orient_contour`); unchanged without
    them."""
    flip = bool(getattr(args, "flip_x", False))
    rotate = getattr(args, "rotate", 0.0) or 0.0
    occlusal = parse_occlusal(getattr(args, "occlusal", None))
    if not flip and not rotate and occlusal is None:
        return {k: np.asarray(v, dtype=float) for k, v in frames.items()}
    out = {}
    for k, v in frames.items():
        arr = np.asarray(v, dtype=float)
        if arr.ndim == 3:  # (T, S, d) sensor frames: every frame the same way
            flat = orient_contour(arr.reshape(-1, arr.shape[-1]), flip_x=flip,
                                  rotate_deg=float(rotate), occlusal=occlusal)
            out[k] = flat.reshape(arr.shape)
        else:
            out[k] = orient_contour(arr, flip_x=flip, rotate_deg=float(rotate),
                                    occlusal=occlusal)
    return out


def parse_sensors(text: str) -> dict[str, str]:
    """``"TT=ch3,TB=ch4,TD=ch5"`` -> ``{"TT": "ch3", ...}``: the tongue sensor of each
    channel (a channel name from the file, or ``chK``).

    Raises
    ------
    jtongue.InputError
        An empty spec, an item without ``=``, an empty or bad name, a sensor or channel given
        twice, fewer than two sensors.
    """
    from ._points import MAX_SENSORS, MIN_SENSORS

    if not isinstance(text, str) or not text.strip():
        raise InputError("--sensors: expected NAME=CHANNEL pairs, e.g. TT=ch3,TB=ch4,TD=ch5")
    out: dict[str, str] = {}
    for item in text.split(","):
        item = item.strip()
        if "=" not in item:
            raise InputError(f"--sensors: {item!r} is not NAME=CHANNEL (e.g. TT=ch3)")
        name, channel = (x.strip() for x in item.split("=", 1))
        if not _NAME.match(name):
            raise InputError(f"--sensors: bad sensor name {name!r} (letters, digits, _)")
        if not channel:
            raise InputError(f"--sensors: sensor {name!r} has no channel")
        if name in out:
            raise InputError(f"--sensors: sensor {name!r} is given twice")
        if channel in out.values():
            raise InputError(f"--sensors: channel {channel!r} is given twice")
        out[name] = channel
    if not MIN_SENSORS <= len(out) <= MAX_SENSORS:
        raise InputError(f"--sensors: {len(out)} sensor(s) given; the fit needs "
                         f"{MIN_SENSORS} to {MAX_SENSORS}")
    return out


def _channel_index(recording: Any, channel: str) -> int:
    names = list(recording.names)
    if channel in names:
        return names.index(channel)
    m = re.fullmatch(r"ch(\d+)", channel)
    if m and 1 <= int(m.group(1)) <= len(names):
        return int(m.group(1)) - 1
    raise InputError(f"{getattr(recording, 'source', 'recording')}: no channel {channel!r}; "
                     f"channels: {', '.join(names)} (or ch1..ch{len(names)})")


def sensor_points(recording: Any, mapping: Mapping[str, str], *,
                  axes: tuple[int, int] = (0, 1)) -> np.ndarray:
    """The (T, S, 2) positions (mm) of the sensors of ``mapping`` (name -> channel, as
    :func:`parse_sensors` gives) in a recording (:func:`fitting.read_sensors`), in the order
    of ``mapping``.

    ``axes``: the recording's columns that hold the sagittal x (anterior) and y (up); the
    default takes its first two.  NaN samples stay NaN (:func:`fitting.fit_points_sequence`
    leaves such a sensor out of that frame).
    """
    pos = np.asarray(recording.positions_mm, dtype=float)
    if pos.ndim != 3:
        raise InputError(f"{getattr(recording, 'source', 'recording')}: positions_mm must be "
                         f"(T, C, 3), got shape {pos.shape}")
    if len(axes) != 2 or any(not 0 <= a < pos.shape[2] for a in axes):
        raise InputError(f"axes must be two of the recording's columns 0..{pos.shape[2] - 1}, "
                         f"got {axes}")
    idx = [_channel_index(recording, ch) for ch in mapping.values()]
    return pos[:, idx][:, :, list(axes)]


__all__ = ["add_orientation_options", "apply_orientation", "parse_occlusal",
           "parse_sensors", "sensor_points"]
