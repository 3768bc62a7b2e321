"""DICOM images: the pixel data and ``PixelSpacing`` handed to the contour digitiser.

The image (each frame of a multi-frame file) is traced by :func:`data_synthetic.trace` with a
calibration built from ``PixelSpacing`` (``[row spacing, column spacing]`` in mm; without it,
``ImagerPixelSpacing``; else ``mm_per_px`` must be given).  The mm origin is the pixel
``origin_px`` (``[col, row]``, default the top-left pixel).  The digitiser looks for a dark or
coloured curve on light paper, so an image whose median is dark (an ultrasound frame, a
MONOCHROME2 export with a bright tracing) is inverted first.  Keys: ``"0"`` for one image,
the frame number from 0 for a multi-frame file; order: the digitiser's (the anterior end
last).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from jtongue import InputError

DICOM_MAGIC_OFFSET, DICOM_MAGIC = 128, b"DICM"


def is_dicom(head: bytes) -> bool:
    """Whether the bytes start like a DICOM Part 10 file."""
    return head[DICOM_MAGIC_OFFSET:DICOM_MAGIC_OFFSET + 4] == DICOM_MAGIC


def _spacing(path: Path, ds, mm_per_px: float | None) -> tuple[float, float]:
    for tag in ("PixelSpacing", "ImagerPixelSpacing"):
        value = ds.get(tag)
        if value is not None:
            try:
                row, col = (float(v) for v in value)
            except (TypeError, ValueError):
                raise InputError(f"{path}: {tag} is {value!r}; expected two numbers") from None
            if not (np.isfinite(row) and np.isfinite(col) and row > 0 and col > 0):
                raise InputError(f"{path}: {tag} is {list(value)}; expected two numbers > 0")
            return row, col
    if mm_per_px is None:
        raise InputError(f"{path}: no PixelSpacing in the DICOM file; give mm_per_px "
                         "(--mm-per-px)")
    return mm_per_px, mm_per_px


def _to_rgb(path: Path, frame: np.ndarray, photometric: str) -> np.ndarray:
    img = np.asarray(frame, dtype=float)
    if img.ndim == 3 and img.shape[-1] in (3, 4):
        img = img[..., :3]
    elif img.ndim != 2:
        raise InputError(f"{path}: pixel data of shape {frame.shape}; expected one 2-D "
                         "image per frame")
    lo, hi = np.nanmin(img), np.nanmax(img)
    if not np.isfinite([lo, hi]).all() or hi <= lo:
        raise InputError(f"{path}: the image is blank or not finite")
    img = (img - lo) / (hi - lo)
    if photometric == "MONOCHROME1" or np.median(img) < 0.5:
        img = 1.0 - img  # light paper, dark ink: what the digitiser expects
    return np.clip(img, 0.0, 1.0)


def read_dicom(path: Path, *, mm_per_px: float | None = None, origin_px=None,
               curve: int | None = None) -> dict[str, np.ndarray]:
    """Digitise the contour of each frame of a DICOM image, mm, keyed ``"0"``, ``"1"``..."""
    import imageio.v3 as iio
    import pydicom

    from data_synthetic import trace

    try:
        ds = pydicom.dcmread(str(path))
    except Exception as exc:  # pydicom raises many types for damaged files
        raise InputError(f"{path}: not a readable DICOM file ({type(exc).__name__}: "
                         f"{exc})") from None
    if "PixelData" not in ds:
        raise InputError(f"{path}: the DICOM file has no pixel data")
    try:
        pixels = ds.pixel_array
    except Exception as exc:  # missing decoders, bad lengths...
        raise InputError(f"{path}: cannot decode the DICOM pixel data ({exc})") from None
    row_mm, col_mm = _spacing(path, ds, mm_per_px)
    frames = int(ds.get("NumberOfFrames", 1) or 1)
    stack = pixels if frames > 1 else pixels[None]
    origin = (0.0, 0.0) if origin_px is None else tuple(float(v) for v in origin_px)
    # [col, row] = M @ [x, y, 1]: columns grow with x, rows grow as y falls
    calibration = {"mm_per_px": float(np.sqrt(row_mm * col_mm)), "origin_px": list(origin),
                   "px_from_mm": [[1.0 / col_mm, 0.0, origin[0]],
                                  [0.0, -1.0 / row_mm, origin[1]]]}
    # the whole image is the plot area: a DICOM has no frame or tick labels to strip, and
    # without an area the digitiser would drop long straight strokes as frame lines
    h, w = stack.shape[1:3]
    calibration["plot_area_px"] = [[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]]
    photometric = str(ds.get("PhotometricInterpretation", "MONOCHROME2"))
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k, frame in enumerate(stack):
            png = Path(tmp) / f"frame{k}.png"
            rgb = _to_rgb(path, frame, photometric)
            iio.imwrite(png, (rgb * 255).round().astype(np.uint8))
            try:
                out[str(k)] = trace(png, calibration, curve).points_mm
            except InputError as exc:
                raise InputError(f"{path}, frame {k}: {str(exc).replace(str(png), 'image')}"
                                 ) from None
    return out
