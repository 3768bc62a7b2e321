"""Readers of phoneme timing files: TSV/CSV tables, MBROLA ``.pho`` and Praat TextGrid tiers.

Every reader returns a :class:`~jtongue.speech.Timeline` or raises one
:class:`~jtongue.InputError` that names the file, the line (or tier) and what is wrong.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

from .._errors import InputError
from ._phonemes import parse_label
from ._timeline import Segment, Timeline

#: Tier names tried, in order, when no tier is named (compared case-insensitively; a tier
#: whose name ends with one of them, such as Montreal Forced Aligner's ``"speaker - phones"``,
#: also matches).
PHONE_TIER_NAMES = ("phones", "phone", "phonemes", "phoneme", "segments", "segment")

_HEADER_PHONEME = {"phoneme", "phone", "label", "ph", "symbol", "text"}
_HEADER_START = {"start", "begin", "onset", "tmin", "start_s", "xmin"}
_HEADER_END = {"end", "stop", "offset", "tmax", "end_s", "xmax"}


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError as exc:
        raise InputError(f"phoneme file {path} does not exist") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read phoneme file {path}: {exc}") from exc


def _number(text: str, *, where: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{where}: {what} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{where}: {what} {text!r} is not finite")
    return value


def read_table(path: str | os.PathLike, *, alphabet: str = "auto",
               delimiter: str | None = None) -> Timeline:
    """Read a ``phoneme, start, end`` table (seconds), tab- or comma-separated.

    Parameters
    ----------
    path : path
        A ``.tsv``, ``.csv`` or ``.txt`` file.  An optional header line names the columns
        (``phoneme``/``label``, ``start``, ``end``; an optional ``stress`` column is read too);
        without a header the first three columns are phoneme, start, end.  Blank lines and
        lines starting with ``#`` are skipped.
    alphabet : {"auto", "arpabet", "ipa", "sampa"}
        How labels are read (:func:`~jtongue.speech.parse_label`).
    delimiter : str, optional
        Column separator; by default a tab if the first data line has one, else a comma.

    Returns
    -------
    Timeline
        Gaps between rows become pauses.
    """
    path = Path(path)
    text = _read_text(path)
    lines = [(n, ln) for n, ln in enumerate(text.splitlines(), 1)
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{path}: no phoneme rows")
    if delimiter is None:
        delimiter = "\t" if "\t" in lines[0][1] else ","
    rows = list(csv.reader(io.StringIO("\n".join(ln for _, ln in lines)),
                           delimiter=delimiter, skipinitialspace=True))
    columns = (0, 1, 2, None)
    first = [c.strip().lower() for c in rows[0]]
    body = list(zip([n for n, _ in lines], rows, strict=True))
    if first and first[0] in _HEADER_PHONEME | _HEADER_START | _HEADER_END | {"stress"}:
        columns = _header_columns(first, path)
        body = body[1:]
        if not body:
            raise InputError(f"{path}: header but no phoneme rows")
    ip, i0, i1, istress = columns
    segments: list[Segment] = []
    for lineno, row in body:
        where = f"{path} line {lineno}"
        need = max(c for c in columns if c is not None) + 1
        if len(row) < need:
            raise InputError(
                f"{where}: expected columns phoneme, start, end, got {len(row)} value(s) "
                f"{row!r}"
            )
        start = _number(row[i0].strip(), where=where, what="start")
        end = _number(row[i1].strip(), where=where, what="end")
        stress_override = None
        if istress is not None and row[istress].strip():
            stress_override = int(_number(row[istress].strip(), where=where, what="stress"))
        segments.extend(_segments_for(row[ip], start, end, alphabet, where, stress_override))
    return _timeline(segments, path)


def _header_columns(header: list[str], path: Path) -> tuple[int, int, int, int | None]:
    def find(names: set[str], what: str) -> int:
        for i, h in enumerate(header):
            if h in names:
                return i
        raise InputError(f"{path}: header {header} has no {what} column")

    stress = header.index("stress") if "stress" in header else None
    return (find(_HEADER_PHONEME, "phoneme"), find(_HEADER_START, "start"),
            find(_HEADER_END, "end"), stress)


def _segments_for(label: str, start: float, end: float, alphabet: str, where: str,
                  stress_override: int | None = None) -> list[Segment]:
    """Segments of one labelled interval (an IPA combination splits the interval evenly)."""
    if end <= start:
        raise InputError(
            f"{where}: segment {label!r} has non-positive length (start {start} s, end {end} s)"
        )
    parts = parse_label(label, alphabet=alphabet, where=where)
    share = (end - start) / len(parts)
    out = []
    for k, (arpa, stress) in enumerate(parts):
        if stress_override is not None:
            stress = stress_override
        out.append(Segment(arpa, start + k * share, start + (k + 1) * share, stress,
                           label=label.strip()))
    return out


def _timeline(segments: list[Segment], path: Path) -> Timeline:
    if not segments:
        raise InputError(f"{path}: no phoneme rows")
    return Timeline(segments, source=str(path))


def read_pho(path: str | os.PathLike, *, alphabet: str = "sampa") -> Timeline:
    """Read an MBROLA ``.pho`` file: one ``phoneme duration_ms [position pitch]...`` per line.

    Phonemes follow each other from time 0.  Lines starting with ``;`` are comments; pitch
    targets are ignored.  MBROLA voices use SAMPA symbols, hence ``alphabet="sampa"`` by
    default (``_`` is a pause).
    """
    path = Path(path)
    text = _read_text(path)
    segments: list[Segment] = []
    t = 0.0
    for lineno, line in enumerate(text.splitlines(), 1):
        stripped = line.split(";", 1)[0].strip()
        if not stripped:
            continue
        where = f"{path} line {lineno}"
        fields = stripped.split()
        if len(fields) < 2:
            raise InputError(f"{where}: expected 'phoneme duration_ms [pos pitch]...', "
                             f"got {stripped!r}")
        dur = _number(fields[1], where=where, what="duration") / 1000.0
        if dur <= 0:
            raise InputError(f"{where}: segment {fields[0]!r} has non-positive duration "
                             f"{fields[1]} ms")
        pitch = fields[2:]
        if len(pitch) % 2:
            raise InputError(f"{where}: pitch targets must come in (position, Hz) pairs")
        segments.extend(_segments_for(fields[0], t, t + dur, alphabet, where))
        t += dur
    return _timeline(segments, path)


def read_textgrid(path: str | os.PathLike, *, tier: str | None = None,
                  alphabet: str = "auto") -> Timeline:
    """Read the phone tier of a Praat TextGrid (as written by forced aligners) with praatio.

    Parameters
    ----------
    path : path
        A ``.TextGrid`` file (long or short text format, or praatio JSON).
    tier : str, optional
        Name of the interval tier; by default the first tier named like
        :data:`PHONE_TIER_NAMES`.
    alphabet : {"auto", "arpabet", "ipa", "sampa"}
        How labels are read.  Empty intervals and ``sil``/``sp``/``spn`` are pauses.
    """
    from praatio import textgrid as tgio

    path = Path(path)
    if not path.is_file():
        raise InputError(f"TextGrid file {path} does not exist")
    try:
        grid = tgio.openTextgrid(str(path), includeEmptyIntervals=False)
    except Exception as exc:  # praatio raises assorted types on malformed files
        raise InputError(f"{path}: not a readable TextGrid ({type(exc).__name__}: {exc})") \
            from exc
    names = list(grid.tierNames)
    chosen = _choose_tier(names, tier, path)
    entry = grid.getTier(chosen)
    if getattr(entry, "tierType", "") != "IntervalTier":
        raise InputError(f"{path}: tier {chosen!r} is a point tier, not an interval (phone) "
                         "tier")
    segments: list[Segment] = []
    for k, (start, end, label) in enumerate(entry.entries):
        where = f"{path} tier {chosen!r} interval {k + 1}"
        segments.extend(_segments_for(label, float(start), float(end), alphabet, where))
    if not segments:
        raise InputError(f"{path}: tier {chosen!r} has no labelled intervals")
    return _timeline(segments, path)


def _choose_tier(names: list[str], tier: str | None, path: Path) -> str:
    if tier is not None:
        if tier not in names:
            raise InputError(f"{path}: no tier named {tier!r}; tiers are {names}")
        return tier
    lowered = {n: n.strip().lower() for n in names}
    for wanted in PHONE_TIER_NAMES:
        for name, low in lowered.items():
            if low == wanted or low.endswith(" " + wanted) or low.endswith("-" + wanted):
                return name
    raise InputError(
        f"{path}: no phone tier (looked for {', '.join(PHONE_TIER_NAMES)}); tiers are "
        f"{names}; name one with tier=..."
    )


def read_timeline(path: str | os.PathLike, *, tier: str | None = None,
                  alphabet: str | None = None) -> Timeline:
    """Read a timing file, choosing the reader by suffix.

    ``.TextGrid`` -> :func:`read_textgrid`, ``.pho`` -> :func:`read_pho`, anything else
    (``.tsv``, ``.csv``, ``.txt``) -> :func:`read_table`.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".textgrid":
        return read_textgrid(path, tier=tier, alphabet=alphabet or "auto")
    if suffix == ".pho":
        return read_pho(path, alphabet=alphabet or "sampa")
    return read_table(path, alphabet=alphabet or "auto")
