"""Reading contours from CSV files and images (the first readers, kept for their callers).

Both functions are thin wrappers of :func:`fitting.readers.read_contours`, which reads every
supported format; they keep the older key convention: ``None`` for a single contour, the
frame number (an ``int`` where it is one) for a sequence.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".gif")


def _old_keys(frames: dict[str, np.ndarray], sequence: bool) -> dict[int | str | None, np.ndarray]:
    if not sequence:
        return {None: next(iter(frames.values()))}
    return {int(k) if k.lstrip("-").isdigit() else k: v for k, v in frames.items()}


def read_contour_csv(path: str | os.PathLike) -> dict[int | str | None, np.ndarray]:
    """Read ``x_mm,y_mm`` rows (and an optional ``frame`` column) from a point table.

    Returns
    -------
    dict
        ``{None: (N, 2)}`` for a single contour, or ``{frame: (N_f, 2)}`` in frame order for
        a sequence.
    """
    from .readers._api import _read

    frames, sequence, _ = _read(path, "table")
    return _old_keys(frames, sequence)


def read_contour(path: str | os.PathLike, *, curve: int | None = None,
                 calibration=None) -> dict[int | str | None, np.ndarray]:
    """A contour (or a sequence) from a file of any supported format or an image (digitised)."""
    from .readers._api import _read

    fmt = "image" if Path(path).suffix.lower() in IMAGE_SUFFIXES else "auto"
    frames, sequence, _ = _read(path, fmt, curve=curve, calibration=calibration)
    return _old_keys(frames, sequence)
