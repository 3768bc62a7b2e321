"""Reading contours from CSV files and images."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from jtongue import InputError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".gif")


def read_contour_csv(path: str | os.PathLike) -> dict[int | None, np.ndarray]:
    """Read ``x_mm,y_mm`` rows (and an optional ``frame`` column) from a CSV file.

    Returns
    -------
    dict
        ``{None: (N, 2)}`` for a single contour, or ``{frame: (N_f, 2)}`` in frame order for
        a sequence.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(f"cannot read contour file {path}: {exc.strerror or exc}") from exc
    rows = list(csv.reader(line for line in text.splitlines() if line.strip()))
    if not rows:
        raise InputError(f"{path}: the file is empty")
    header = [h.strip().lower() for h in rows[0]]
    if "x_mm" not in header or "y_mm" not in header:
        raise InputError(f"{path}: expected a header with columns x_mm,y_mm (and optionally "
                         f"frame), got {rows[0]}")
    ix, iy = header.index("x_mm"), header.index("y_mm")
    iframe = header.index("frame") if "frame" in header else None
    frames: dict[int | None, list[tuple[float, float]]] = {}
    for lineno, row in enumerate(rows[1:], start=2):
        try:
            x, y = float(row[ix]), float(row[iy])
            f = int(float(row[iframe])) if iframe is not None else None
        except (ValueError, IndexError) as exc:
            raise InputError(f"{path}, line {lineno}: cannot read numbers from {row}") from exc
        frames.setdefault(f, []).append((x, y))
    if not frames:
        raise InputError(f"{path}: no data rows")
    keys = sorted(frames) if iframe is not None else [None]
    return {k: np.asarray(frames[k], dtype=float) for k in keys}


def read_contour(path: str | os.PathLike, *, curve: int | None = None,
                 calibration=None) -> dict[int | None, np.ndarray]:
    """A contour (or a sequence) from a CSV file or an image (digitised)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"contour file {path} does not exist")
    if path.suffix.lower() in IMAGE_SUFFIXES:
        from data_synthetic import digitize

        return {None: digitize(path, calibration=calibration, curve=curve)}
    return read_contour_csv(path)
