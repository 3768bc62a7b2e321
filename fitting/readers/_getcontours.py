"""GetContours exports: the long table and the wide EdgeTrak layout.

Long (tab-separated, one point per row)::

    FRAME  TIME  NOTE  POINT  X  Y  mmX  mmY

``X``/``Y`` are image pixels (``[col, row]``, rows downwards), ``mmX``/``mmY`` the same points
in mm.  The mm columns are used when they are there; without them the file is in pixels and
needs ``mm_per_px``.  Frames are keyed by their ``FRAME`` number; points keep the ``POINT``
order.  A frame's time (s) is the ``TIME`` of its first point, where that is a number.

Wide (EdgeTrak)::

    FRAME1 <TAB><TAB> FRAME2 <TAB><TAB> ...
    X <TAB> Y <TAB> X <TAB> Y ...
    rows of points, one column pair per frame (pixels; empty cells pad shorter frames)

Frames are keyed by the number after ``FRAME``.  Neither layout fixes which end is the tip, so
the order is left to the tip rule of the fit (the anterior end is the tip).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from jtongue import InputError

from ._common import (
    Raw,
    body_after,
    decode_text,
    first_line,
    first_times,
    group,
    read_bytes,
    seconds,
    table,
)

LONG_COLUMNS = ("FRAME", "POINT", "X", "Y")


def _fields(line: str) -> list[str]:
    return [f.strip() for f in line.split("\t")]


def is_long(first_line: str) -> bool:
    """Whether a first line is the GetContours long header."""
    upper = {f.upper() for f in _fields(first_line)}
    return set(LONG_COLUMNS) <= upper or {"FRAME", "POINT", "MMX", "MMY"} <= upper


def is_wide(first_line: str, second_line: str | None) -> bool:
    """Whether two first lines are the EdgeTrak header (``FRAME1 .. FRAME2`` / ``X Y X Y``)."""
    names = [f for f in _fields(first_line) if f]
    if not names or not all(re.fullmatch(r"(?i)frame\s*\d+", n) for n in names):
        return False
    if second_line is None:
        return True
    coords = [f.upper() for f in _fields(second_line) if f]
    return len(coords) >= 2 and coords == ["X", "Y"] * (len(coords) // 2)


def read_long(path: Path, data: bytes | None = None) -> Raw:
    """Read a GetContours long export (see the module docstring)."""
    text, lineno, line = first_line(path, data)
    header = _fields(line)
    upper = [h.upper() for h in header]
    if "FRAME" not in upper:
        raise InputError(f"{path}, line {lineno}: no FRAME column in the GetContours "
                         f"header {header}")
    if "MMX" in upper and "MMY" in upper:
        xc, yc, unit = upper.index("MMX"), upper.index("MMY"), "mm"
    elif "X" in upper and "Y" in upper:
        xc, yc, unit = upper.index("X"), upper.index("Y"), "px"
    else:
        raise InputError(f"{path}, line {lineno}: the GetContours header {header} has "
                         "neither mmX/mmY nor X/Y columns")
    body, start = body_after(text, lineno)
    if not body.strip():
        raise InputError(f"{path}: no points after the header")
    t = table(path, body, start, "\t", len(header), what="point")
    fc = upper.index("FRAME")
    frames = t.floats([fc], ["FRAME"], missing=())[:, 0]
    bad = ~np.isfinite(frames) | (frames != np.round(frames))
    if bad.any():
        r = int(np.argmax(bad))
        raise InputError(f"{path}, line {t.linenos[r]}: FRAME is {frames[r]!r}, not a frame "
                         "number")
    if np.abs(frames).max() > 2**53:
        raise InputError(f"{path}: FRAME numbers beyond 2**53")
    xy = t.floats([xc, yc], [header[xc], header[yc]])
    if np.isinf(xy).any():
        r = int(np.argmax(np.isinf(xy).any(axis=1)))
        raise InputError(f"{path}, line {t.linenos[r]}: point {xy[r].tolist()} is not finite")
    times = seconds(t.df[upper.index("TIME")]) if "TIME" in upper else None
    if "POINT" in upper:
        point = t.floats([upper.index("POINT")], ["POINT"])[:, 0]
        # points of a frame in POINT order (a stable sort keeps the file order of equal ones)
        order = np.lexsort((np.nan_to_num(point, nan=np.inf), frames))
        frames, xy = frames[order], xy[order]
        times = None if times is None else times[order]
    keys = frames.astype(np.int64)
    return Raw(group(path, keys, xy), units=unit,
               times={} if times is None else first_times(keys.astype(str), times))


def read_wide(path: Path, data: bytes | None = None) -> Raw:
    """Read the EdgeTrak wide layout (see the module docstring)."""
    text = decode_text(path, read_bytes(path) if data is None else data)
    raw_lines = text.splitlines()
    heads = [(i, line) for i, line in enumerate(raw_lines, start=1) if line.strip()]
    if len(heads) < 2:
        raise InputError(f"{path}: an EdgeTrak file needs the FRAME line and the X/Y line")
    (n1, line1), (n2, line2) = heads[0], heads[1]
    if not is_wide(line1, line2):
        raise InputError(f"{path}, line {n1}: expected the EdgeTrak header FRAME1<TAB><TAB>"
                         "FRAME2... and X<TAB>Y<TAB>X<TAB>Y...")
    names = [re.sub(r"(?i)frame\s*", "", f) for f in _fields(line1) if f]
    ncol = 2 * len(names)
    if len([f for f in _fields(line2) if f]) != ncol:
        raise InputError(f"{path}, line {n2}: {len(names)} frames need {ncol} X/Y columns")
    rows = [(i, line) for i, line in enumerate(raw_lines, start=1)
            if i > n2 and line.strip()]
    if not rows:
        raise InputError(f"{path}: no points after the header")
    # rows may be shorter than the header (trailing empty cells): pad them
    cells = np.full((len(rows), ncol), "", dtype=object)
    for r, (lineno, line) in enumerate(rows):
        f = _fields(line)
        if len(f) > ncol and any(f[ncol:]):
            raise InputError(f"{path}, line {lineno}: {len(f)} fields for {len(names)} frames")
        cells[r, :min(len(f), ncol)] = f[:ncol]
    values = _cells_to_floats(path, cells, [n for n, _ in rows],
                              [f"{c} of FRAME{n}" for n in names for c in "XY"])
    if np.isinf(values).any():
        r = int(np.argmax(np.isinf(values).any(axis=1)))
        raise InputError(f"{path}, line {rows[r][0]}: a coordinate is infinite")
    out = {}
    for k, name in enumerate(names):
        xy = values[:, 2 * k:2 * k + 2]
        key = name if name not in out else f"{name} #{k + 1}"
        out[key] = xy[~np.isnan(xy).any(axis=1)]
    return Raw(out, units="px")


def _cells_to_floats(path: Path, cells: np.ndarray, linenos: list[int], columns: list[str]
                     ) -> np.ndarray:
    """Padded cells -> float64 (empty / ``*`` / nan cells NaN); anything else not a number is
    an ``InputError`` naming the line and the column."""
    import pandas as pd

    flat = pd.Series(cells.ravel().astype(str)).str.strip()
    values = pd.to_numeric(flat, errors="coerce").to_numpy(dtype=float, na_value=np.nan)
    ok = flat.isin(("", "*")).to_numpy() | flat.str.lower().eq("nan").to_numpy()
    bad = np.isnan(values) & ~ok
    if bad.any():
        r, c = divmod(int(np.argmax(bad)), cells.shape[1])
        raise InputError(f"{path}, line {linenos[r]}: {columns[c]} is {str(cells[r, c])!r}, "
                         "not a number")
    return values.reshape(cells.shape)
