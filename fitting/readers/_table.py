"""Plain point tables: our ``x_mm,y_mm[,frame]`` and the delimiter / header variants.

Separators: comma, semicolon, tab or runs of whitespace (sniffed from the first data line).
Headers (any case): ``x_mm,y_mm`` (mm), ``mmX,mmY`` (mm), ``x_cm,y_cm`` (cm), ``x_px,y_px``
(pixels), ``x,y`` / ``X,Y`` (mm unless ``units=`` says otherwise), each with an optional
``frame`` column and an optional ``time_s`` column (the frame's time in the recording, s: the
value of the frame's first row; empty cells give no time); or no header at all: two columns
``x y``, or three ``x y frame``.  A file without a frame column is one contour, keyed ``"0"``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jtongue import InputError

from ._common import (
    Raw,
    body_after,
    first_line,
    first_times,
    frame_key,
    group,
    is_number,
    sniff_separator,
    split_fields,
    table,
)

#: Header pairs -> the unit they imply (None: no unit in the name, mm by default).
COLUMN_PAIRS = {("x_mm", "y_mm"): "mm", ("mmx", "mmy"): "mm", ("x_cm", "y_cm"): "cm",
                ("x_px", "y_px"): "px", ("x", "y"): None}
FRAME_NAMES = ("frame", "frame_id", "shape")
#: The time column (s) that ``write_contours_csv`` writes when the frames have times.
TIME_NAME = "time_s"


def header_columns(fields: list[str]) -> tuple[int, int, int | None, str | None] | None:
    """``(ix, iy, iframe, unit)`` when ``fields`` is a header this reader knows, else None."""
    low = [f.strip().strip('"').lower() for f in fields]
    for (xn, yn), unit in COLUMN_PAIRS.items():
        if xn in low and yn in low:
            iframe = next((low.index(n) for n in FRAME_NAMES if n in low), None)
            return low.index(xn), low.index(yn), iframe, unit
    return None


def looks_like_table(lines: list[tuple[int, str]]) -> bool:
    """Whether the text is a point table (a known header, or 2-3 numeric columns)."""
    if not lines:
        return False
    sep = sniff_separator(lines[0][1])
    first = split_fields(lines[0][1], sep)
    if header_columns(first) is not None:
        return True
    sample = [split_fields(line, sep) for _, line in lines[:20]]
    return all(len(f) in (2, 3) and all(is_number(t) for t in f) for f in sample)


def read_table(path: Path, data: bytes | None = None) -> Raw:
    """Read a point table (see the module docstring)."""
    text, lineno, line = first_line(path, data)
    sep = sniff_separator(line)
    first = split_fields(line, sep)
    cols = header_columns(first)
    if cols is None:
        if not all(is_number(t) for t in first):
            raise InputError(f"{path}, line {lineno}: unrecognised columns {first}: "
                             "expected x_mm,y_mm (and optionally frame), or x,y / X,Y / "
                             "mmX,mmY, or no header")
        if len(first) not in (2, 3):
            raise InputError(f"{path}, line {lineno}: {len(first)} columns without a "
                             "header; expected x y or x y frame")
        ix, iy, iframe, unit = 0, 1, (2 if len(first) == 3 else None), None
        body, start, names = text, 1, ["x", "y", "frame"][:len(first)]
    else:
        ix, iy, iframe, unit = cols
        (body, start), names = body_after(text, lineno), [f.strip() for f in first]
    if not body.strip():
        raise InputError(f"{path}: no data rows")
    t = table(path, body, start, sep, len(names), what="data", comments=True)
    xy = t.floats([ix, iy], [names[ix], names[iy]], missing=())
    bad = ~np.isfinite(xy).all(axis=1)
    if bad.any():
        r = int(np.argmax(bad))
        raise InputError(f"{path}, line {t.linenos[r]}: point {xy[r].tolist()} is not finite")
    low = [n.strip('"').lower() for n in names]
    times = None
    if cols is not None and TIME_NAME in low:
        times = t.floats([low.index(TIME_NAME)], [names[low.index(TIME_NAME)]])[:, 0]
        if np.isinf(times).any():
            r = int(np.argmax(np.isinf(times)))
            raise InputError(f"{path}, line {t.linenos[r]}: {names[low.index(TIME_NAME)]} is "
                             "not finite")
    if iframe is None:
        return Raw({"0": xy}, units=unit or "mm", sequence=False,
                   times={} if times is None else first_times(["0"] * len(xy), times))
    col = t.df[iframe]
    if col.isna().any():
        r = int(np.argmax(col.isna().to_numpy()))
        raise InputError(f"{path}, line {t.linenos[r]}: the {names[iframe]} column is empty")
    keys = col.to_numpy() if col.dtype.kind in "iuf" else t.text([iframe])[:, 0]
    return Raw(group(path, keys, xy), units=unit or "mm", sequence=True,
               times={} if times is None else _times_by_frame(keys, times))


def _times_by_frame(keys: np.ndarray, times: np.ndarray) -> dict[str, float]:
    """Frame name (as :func:`group` names it) -> the time of its first row."""
    uniq, inverse = np.unique(np.asarray(keys), return_inverse=True)
    names = np.array([frame_key(u) for u in uniq.tolist()], dtype=object)
    return first_times(names[inverse.ravel()], times)
