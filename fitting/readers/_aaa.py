"""Articulate Assistant Advanced (AAA) spline exports.

One frame per row, tab-separated: the metadata columns the user chose in the export dialog
(speaker, prompt, time in the recording, ...), then one value pair per fan line:
``X1 Y1 ... Xn Yn`` (Cartesian, mm) or, for a polar export, ``R1 T1 ... Rn Tn`` (the radius
along fan line k, mm, and its angle).  ``*`` marks a fan line where the spline is missing;
such points are dropped.  A header line is optional.

* With a header, the data columns are the ones named ``X<k>``/``Y<k>`` (or ``R<k>`` and
  ``T<k>``/``A<k>``/``Theta<k>`` for polar) and every other column is metadata.
* Without one, the data are the longest run of numeric (or ``*``) columns at the end of the
  row; when that run is odd its first column is metadata too (a time, say).  A header-less
  polar file is only read as polar with ``format="aaa-polar"``.

Polar values are turned into mm as ``x = x0 + r cos(theta)``, ``y = y0 + r sin(theta)``,
theta measured anticlockwise from +x (anterior) about the probe origin ``(x0, y0)``
(``probe_origin_mm``, default ``(0, 0)``); angles are degrees, unless every one of them lies
within +-2 pi, then radians.

Keys: the row's metadata cells joined with ``"/"`` (repeats numbered), or the row number from
0 when there is no metadata.  Times: with a header, the metadata column named like a time in
the recording -- AAA's ``Time of sample in recording``, else ``Time``, ``time_s``, ``Time (s)``
or ``Time (ms)`` and the like (a name starting with "time"; ms where it says so) -- gives each
frame its time, s, where its cell is a number.  ``Date and time of recording`` is a date, not
a time in the recording, and is not used; a header-less file gives no times.

Order: AAA numbers its fan lines from the tip side in the common probe placement, but not
always, so each spline is turned to run root -> tip with the anterior (larger x) end last.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from jtongue import InputError

from ._common import (
    Raw,
    body_after,
    data_lines,
    decode_text,
    is_number,
    read_bytes,
    seconds,
    table,
    unique_keys,
)

_X = re.compile(r"(?i)^x\s*(\d+)$")
_Y = re.compile(r"(?i)^y\s*(\d+)$")
_R = re.compile(r"(?i)^r(?:adius)?\s*(\d+)$")
_T = re.compile(r"(?i)^(?:t|a|theta|angle)\s*(\d+)$")
MIN_PAIRS = 3
#: A metadata column that holds the frame's time in the recording: AAA's own name first.
_AAA_TIME = re.compile(r"(?i)^time of sample in recording\b")
_TIME = re.compile(r"(?i)^(time|t)(\b|_)")
_MS = re.compile(r"(?i)(\(ms\)|\[ms\]|_ms$|\bms$|millisecond)")


def time_column(names: list[str], meta: list[int]) -> tuple[int, float] | None:
    """``(column, seconds per unit)`` of the metadata column holding the frame's time, or None.

    AAA's ``Time of sample in recording`` wins; else the first name starting with ``time`` or
    ``t`` as a word (``Time``, ``time_s``, ``Time (ms)``, ``t``).  A name saying ms is in ms."""
    for pattern in (_AAA_TIME, _TIME):
        for i in meta:
            name = names[i].strip().strip('"')
            if pattern.search(name):
                return i, 1e-3 if _MS.search(name) else 1.0
    return None


def _pairs(fields: list[str], first: re.Pattern, second: re.Pattern
           ) -> list[tuple[int, int]] | None:
    """Column pairs ``(i_first, i_second)`` by fan-line number, or None when absent."""
    a = {int(m.group(1)): i for i, f in enumerate(fields) if (m := first.match(f.strip()))}
    b = {int(m.group(1)): i for i, f in enumerate(fields) if (m := second.match(f.strip()))}
    common = sorted(set(a) & set(b))
    if len(common) < MIN_PAIRS:
        return None
    return [(a[k], b[k]) for k in common]


def header_kind(fields: list[str]) -> str | None:
    """``"cartesian"`` / ``"polar"`` when ``fields`` is an AAA header, else None."""
    if _pairs(fields, _X, _Y):
        return "cartesian"
    if _pairs(fields, _R, _T):
        return "polar"
    return None


def _numeric_tail(rows: list[list[str]]) -> int:
    """How many columns at the end of every row are numbers or ``*``."""
    width = min(len(r) for r in rows)
    n = 0
    while n < width and all(is_number(r[-1 - n]) or r[-1 - n].strip() in ("*", "")
                            for r in rows):
        n += 1
    return n


def looks_like_aaa(lines: list[tuple[int, str]]) -> bool:
    """Whether tab-separated text is an AAA export (a header, or many numeric pairs)."""
    if not lines or "\t" not in lines[0][1]:
        return False
    first = lines[0][1].split("\t")
    if header_kind(first):
        return True
    rows = [line.split("\t") for _, line in lines[:20]]
    return _numeric_tail(rows) >= 2 * MIN_PAIRS


def read_aaa(path: Path, data: bytes | None = None, *, polar: bool | None = None,
             probe_origin_mm=(0.0, 0.0)) -> Raw:
    """Read an AAA spline export (see the module docstring).

    ``polar`` forces the reading of the value pairs (None: from the header, else Cartesian).
    """
    text = decode_text(path, read_bytes(path) if data is None else data)
    lines = data_lines(text, limit=20, comments=False)
    if not lines:
        raise InputError(f"{path}: the file is empty")
    first = [f.strip() for f in lines[0][1].split("\t")]
    kind = header_kind(first)
    if kind is not None:
        body, start = body_after(text, lines[0][0])
        if not body.strip():
            raise InputError(f"{path}: no splines after the header")
        if polar is None:
            polar = kind == "polar"
        pairs = _pairs(first, _R, _T) if kind == "polar" else _pairs(first, _X, _Y)
        assert pairs is not None
        used = {i for p in pairs for i in p}
        meta = [i for i in range(len(first)) if i not in used]
        names = first
    else:
        body, start = text, 1
        width = len(first)
        rows = [line.split("\t") for _, line in lines]
        n = _numeric_tail([r[:width] + [""] * (width - len(r)) for r in rows])
        n -= n % 2
        if n < 2 * MIN_PAIRS:
            raise InputError(f"{path}: no AAA header and fewer than {MIN_PAIRS} numeric X/Y "
                             "pairs at the end of the rows")
        pairs = [(width - n + 2 * k, width - n + 2 * k + 1) for k in range(n // 2)]
        meta = list(range(width - n))
        names = [f"column {i + 1}" for i in range(width)]
        polar = bool(polar)
    t = table(path, body, start, "\t", len(names), what="spline", text_cols=tuple(meta))
    cols = [i for p in pairs for i in p]
    values = t.floats(cols, [names[i] for i in cols])
    linenos = t.linenos
    if np.isinf(values).any():
        r = int(np.argmax(np.isinf(values).any(axis=1)))
        raise InputError(f"{path}, line {linenos[r]}: a spline value is infinite")
    a, b = values[:, 0::2], values[:, 1::2]
    if polar:
        x0, y0 = (float(v) for v in probe_origin_mm)
        theta = b if np.nanmax(np.abs(b), initial=0.0) <= 2 * np.pi else np.radians(b)
        if np.any(a < 0):
            r = int(np.argmax((a < 0).any(axis=1)))
            raise InputError(f"{path}, line {linenos[r]}: a fan-line radius is negative")
        a, b = x0 + a * np.cos(theta), y0 + a * np.sin(theta)
    if meta:
        keys = unique_keys(["/".join(row) or str(r)
                            for r, row in enumerate(t.text(meta).tolist())])
    else:
        keys = [str(r) for r in range(len(values))]
    times: dict[str, float] = {}
    found = time_column(names, meta) if kind is not None else None
    if found is not None:
        col, scale = found
        row_times = seconds(t.text([col])[:, 0]) * scale
        times = {k: float(v) for k, v in zip(keys, row_times, strict=True) if np.isfinite(v)}
    out = {}
    for key, xs, ys in zip(keys, a, b, strict=True):
        xy = np.column_stack([xs, ys])
        xy = xy[~np.isnan(xy).any(axis=1)]
        if len(xy) >= 2 and xy[0, 0] > xy[-1, 0]:
            xy = xy[::-1]  # tip -> root as exported: the anterior end goes last
        out[key] = xy
    return Raw(out, units="mm", times=times)
