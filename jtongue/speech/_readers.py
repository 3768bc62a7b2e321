"""Readers of phoneme timing files: TSV/CSV tables, label files, MBROLA ``.pho``, TextGrids.

* :func:`read_table` -- ``phoneme, start, end`` tables in seconds, and aligner CSV exports with
  word and phone rows (Montreal Forced Aligner's ``Begin,End,Label,Type,Speaker``).
* :func:`read_lab` -- whitespace ``start end label`` files: HTK ``.lab`` (100 ns units), TIMIT
  ``.phn`` (sample numbers), Audacity / WaveSurfer labels (seconds), and ESPS xlabel files.
* :func:`read_pho` (MBROLA) and :func:`read_textgrid` (Praat phone tier).

Every reader returns a :class:`~jtongue.speech.Timeline` or raises one
:class:`~jtongue.InputError` that names the file, the line (or tier) and what is wrong.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from pathlib import Path

from .._errors import InputError
from ._phonemes import PAUSE, parse_label
from ._timeline import TIME_TOLERANCE_S, Segment, Timeline

#: Tier names tried, in order, when no tier is named (compared case-insensitively; a tier
#: whose name ends with one of them, such as Montreal Forced Aligner's ``"speaker - phones"``,
#: also matches).
PHONE_TIER_NAMES = ("phones", "phone", "phonemes", "phoneme", "segments", "segment")

_HEADER_PHONEME = {"phoneme", "phone", "label", "ph", "symbol", "text"}
_HEADER_START = {"start", "begin", "onset", "tmin", "start_s", "xmin"}
_HEADER_END = {"end", "stop", "offset", "tmax", "end_s", "xmax"}
_HEADER_TYPE = {"type", "tier"}
_HEADER_SPEAKER = {"speaker", "spk"}
#: Values of an aligner CSV's ``Type`` column that mark phone rows (word rows are skipped).
PHONE_ROW_TYPES = frozenset({"phones", "phone", "phonemes", "phoneme", "segments", "segment"})

#: Units of :func:`read_lab`: ``auto`` (by suffix and content), seconds, HTK's 100 ns, samples.
LAB_UNITS = ("auto", "seconds", "htk", "samples")
#: HTK label times count 100 ns.
HTK_TIME_UNIT_S = 1e-7
#: TIMIT's sampling rate, Hz: the default unit of ``.phn`` sample numbers.
TIMIT_SAMPLE_RATE = 16000.0

# A TIMIT stop closure followed by its release is one phoneme (tcl t -> T, dcl jh -> JH).
_CLOSURE_RELEASES = {"bcl": {"B"}, "dcl": {"D", "JH"}, "gcl": {"G"}, "pcl": {"P"},
                     "tcl": {"T", "CH"}, "kcl": {"K"}}
_XLABEL_HEADER = ("signal", "type", "color", "font", "separator", "nfields", "comment")
_INTEGER_RE = re.compile(r"[+-]?\d+$")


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


def _is_number(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def _check_order(start: float, prev_end: float | None, label: str, end: float,
                 where: str) -> None:
    """Name the line of a row that starts before the previous row ends, or before 0."""
    if start < 0:
        raise InputError(f"{where}: segment {label!r} starts at {start:g} s, before 0")
    if prev_end is not None and start < prev_end - TIME_TOLERANCE_S:
        raise InputError(f"{where}: segment {label!r} ({start:g}-{end:g} s) overlaps the "
                         f"previous segment, which ends at {prev_end:g} s")


def read_table(path: str | os.PathLike, *, alphabet: str = "auto",
               delimiter: str | None = None, speaker: str | None = None) -> Timeline:
    """Read a ``phoneme, start, end`` table (seconds), tab- or comma-separated.

    Parameters
    ----------
    path : path
        A ``.tsv``, ``.csv`` or ``.txt`` file.  An optional header line names the columns
        (``phoneme``/``label``, ``start``/``begin``, ``end``; an optional ``stress`` column is
        read too); without a header the first three columns are phoneme, start, end, or
        start, end, phoneme when the first two are numbers.  A ``type`` column (aligner
        exports such as Montreal Forced Aligner's ``Begin,End,Label,Type,Speaker``) keeps only
        the rows whose type is in :data:`PHONE_ROW_TYPES` (``phones``), skips the word rows,
        and orders the phones by start time.  Blank lines and lines starting with ``#`` are
        skipped.
    alphabet : {"auto", "arpabet", "ipa", "sampa"}
        How labels are read (:func:`~jtongue.speech.parse_label`).
    delimiter : str, optional
        Column separator; by default a tab if the first data line has one, else a comma.
    speaker : str, optional
        With a ``speaker`` column, the speaker whose phones are read; needed when the file
        holds several.

    Returns
    -------
    Timeline
        Gaps between rows become pauses.

    Raises
    ------
    InputError
        Naming the file and line: a missing column, a time that is not a number, an unknown
        phoneme, a segment without positive length or one that overlaps the previous one; or
        the file: no phone rows, several speakers and none chosen.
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
    columns: dict[str, int | None] = {"phoneme": 0, "start": 1, "end": 2, "stress": None,
                                      "type": None, "speaker": None}
    first = [c.strip().lower() for c in rows[0]]
    body = list(zip([n for n, _ in lines], rows, strict=True))
    header_names = (_HEADER_PHONEME | _HEADER_START | _HEADER_END | _HEADER_TYPE
                    | _HEADER_SPEAKER | {"stress"})
    if first and first[0] in header_names:
        columns = _header_columns(first, path)
        body = body[1:]
        if not body:
            raise InputError(f"{path}: header but no phoneme rows")
    elif len(first) >= 3 and _is_number(first[0]) and _is_number(first[1]) \
            and not _is_number(first[2]):
        columns["phoneme"], columns["start"], columns["end"] = 2, 0, 1
    if speaker is not None and columns["speaker"] is None:
        raise InputError(f"{path}: speaker {speaker!r} asked for but the file has no speaker "
                         "column")
    need = max(c for c in columns.values() if c is not None) + 1
    kept: list[tuple[str, float, float, str, int | None]] = []
    types: set[str] = set()
    speakers: dict[str, int] = {}
    for lineno, row in body:
        where = f"{path} line {lineno}"
        if len(row) < need:
            raise InputError(
                f"{where}: expected {need} columns ({_column_names(columns)}), got "
                f"{len(row)} value(s) {row!r}"
            )
        if columns["type"] is not None:
            kind = row[columns["type"]].strip().lower()
            types.add(kind)
            if kind not in PHONE_ROW_TYPES:
                continue  # word (or other) rows of an aligner export
        if columns["speaker"] is not None:
            who = row[columns["speaker"]].strip()
            speakers.setdefault(who, lineno)
            if speaker is not None and who != speaker:
                continue
        start = _number(row[columns["start"]].strip(), where=where, what="start")
        end = _number(row[columns["end"]].strip(), where=where, what="end")
        stress_override = None
        istress = columns["stress"]
        if istress is not None and row[istress].strip():
            stress_override = int(_number(row[istress].strip(), where=where, what="stress"))
        kept.append((where, start, end, row[columns["phoneme"]], stress_override))
    if columns["type"] is not None and not kept and not speakers:
        raise InputError(f"{path}: no phone rows (the type column holds {sorted(types)}; "
                         f"phone rows have one of {sorted(PHONE_ROW_TYPES)})")
    if speaker is not None and speaker not in speakers:
        raise InputError(f"{path}: no rows of speaker {speaker!r}; speakers are "
                         f"{sorted(speakers)}")
    if speaker is None and len(speakers) > 1:
        raise InputError(f"{path}: phones of several speakers {sorted(speakers)}; choose one "
                         "(speaker=...)")
    if columns["type"] is not None:  # exports list words and phones tier by tier
        kept.sort(key=lambda r: r[1])
    segments: list[Segment] = []
    prev_end = None
    for where, start, end, label, stress_override in kept:
        _check_order(start, prev_end, label.strip(), end, where)
        segments.extend(_segments_for(label, start, end, alphabet, where, stress_override))
        prev_end = end
    return _timeline(segments, path)


def _column_names(columns: dict[str, int | None]) -> str:
    named = sorted((i, name) for name, i in columns.items() if i is not None)
    return ", ".join(name for _, name in named)


def _header_columns(header: list[str], path: Path) -> dict[str, int | None]:
    def find(names: set[str], what: str) -> int:
        for i, h in enumerate(header):
            if h in names:
                return i
        raise InputError(f"{path}: header {header} has no {what} column")

    def optional(names: set[str]) -> int | None:
        return next((i for i, h in enumerate(header) if h in names), None)

    return {"phoneme": find(_HEADER_PHONEME, "phoneme"), "start": find(_HEADER_START, "start"),
            "end": find(_HEADER_END, "end"), "stress": optional({"stress"}),
            "type": optional(_HEADER_TYPE), "speaker": optional(_HEADER_SPEAKER)}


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
    return Timeline(_join_closures(segments), source=str(path))


def _join_closures(segments: list[Segment]) -> list[Segment]:
    """One segment for a TIMIT stop closure and the release that follows it."""
    out: list[Segment] = []
    for seg in segments:
        if out:
            prev = out[-1]
            releases = _CLOSURE_RELEASES.get(prev.label.strip().lower(), ())
            if seg.phoneme in releases and abs(seg.start - prev.end) <= TIME_TOLERANCE_S:
                out[-1] = Segment(seg.phoneme, prev.start, seg.end, seg.stress,
                                  label=f"{prev.label} {seg.label}")
                continue
        out.append(seg)
    return out


def read_lab(path: str | os.PathLike, *, units: str = "auto",
             sample_rate: float = TIMIT_SAMPLE_RATE, alphabet: str = "auto") -> Timeline:
    """Read a ``start end label`` file: HTK ``.lab``, TIMIT ``.phn``, seconds, ESPS xlabel.

    Parameters
    ----------
    path : path
        One segment a line, whitespace-separated ``start end label``; further columns (HTK
        scores, word labels) are ignored, as are blank lines and lines starting with ``#`` or
        ``;``.  An HTK file that lists alternative transcriptions after ``///`` is read up to
        the first.  A file whose header ends with a line ``#`` (ESPS xlabel, as WaveSurfer and
        Emu write it) lists ``end_time color label`` in seconds instead.
    units : {"auto", "seconds", "htk", "samples"}
        Unit of the times.  ``auto``: samples for ``.phn``; for ``.lab`` HTK's 100 ns when all
        times are whole numbers, else seconds; for other suffixes seconds, unless all times are
        whole numbers, which is an error (the unit cannot be told).
    sample_rate : float
        Hz, for ``units="samples"`` (TIMIT: 16000).
    alphabet : {"auto", "arpabet", "ipa", "sampa"}
        How labels are read; TIMIT's and HTK's (``h#``, ``tcl``, ``ix``, ``sil``) are ARPAbet.

    Returns
    -------
    Timeline
        A TIMIT closure followed by its release (``tcl t``) is one segment.

    Raises
    ------
    InputError
        Naming the file and line: fewer than three columns, a time that is not a number, an
        unknown label, a segment without positive length or overlapping the previous one.
    """
    path = Path(path)
    if units not in LAB_UNITS:
        raise InputError(f"unknown time unit {units!r} for {path}; use one of {LAB_UNITS}")
    if not isinstance(sample_rate, int | float) or not math.isfinite(sample_rate) \
            or sample_rate <= 0:
        raise InputError(f"sample_rate must be a positive number of Hz, got {sample_rate!r}")
    text = _read_text(path)
    lines = text.splitlines()
    if _xlabel_body(lines) is not None:
        return _read_xlabel(path, lines, alphabet)
    rows: list[tuple[str, str, str, str]] = []
    for lineno, line in enumerate(lines, 1):
        stripped = line.strip()
        if not stripped or stripped.startswith(("#", ";")):
            continue
        if stripped == "///":
            break
        where = f"{path} line {lineno}"
        fields = stripped.split()
        if len(fields) < 3:
            raise InputError(f"{where}: expected 'start end label', got {stripped!r}")
        rows.append((where, fields[0], fields[1], fields[2]))
    if not rows:
        raise InputError(f"{path}: no phoneme rows")
    unit = _lab_units(units, path, rows)
    scale = {"seconds": 1.0, "htk": HTK_TIME_UNIT_S, "samples": 1.0 / sample_rate}[unit]
    segments: list[Segment] = []
    prev_end = None
    for where, a, b, label in rows:
        start = _number(a, where=where, what="start") * scale
        end = _number(b, where=where, what="end") * scale
        _check_order(start, prev_end, label, end, where)
        segments.extend(_segments_for(label, start, end, alphabet, where))
        prev_end = end
    return _timeline(segments, path)


def _lab_units(units: str, path: Path, rows: list[tuple[str, str, str, str]]) -> str:
    if units != "auto":
        return units
    suffix = path.suffix.lower()
    if suffix == ".phn":
        return "samples"
    whole = all(_INTEGER_RE.match(a) and _INTEGER_RE.match(b) for _, a, b, _ in rows)
    if suffix == ".lab":
        return "htk" if whole else "seconds"
    if whole:
        raise InputError(
            f"{path}: the times are whole numbers and the suffix {suffix or '(none)'} does not "
            "tell their unit; name the file .lab (HTK, 100 ns) or .phn (TIMIT samples), or "
            "give units='seconds', 'htk' or 'samples'"
        )
    return "seconds"


def _xlabel_body(lines: list[str]) -> int | None:
    """Index of the ``#`` line that ends an ESPS xlabel header, or None."""
    for k, line in enumerate(lines):
        if line.strip() == "#":
            header = [h.split(maxsplit=1)[0].lower() for h in lines[:k] if h.strip()]
            return k if header and all(h in _XLABEL_HEADER for h in header) else None
    return None


def _read_xlabel(path: Path, lines: list[str], alphabet: str) -> Timeline:
    body = _xlabel_body(lines)
    assert body is not None
    segments: list[Segment] = []
    prev_end = 0.0
    for lineno in range(body + 2, len(lines) + 1):
        stripped = lines[lineno - 1].strip()
        if not stripped:
            continue
        where = f"{path} line {lineno}"
        fields = stripped.split(maxsplit=2)
        if len(fields) < 2:
            raise InputError(f"{where}: expected 'end_time color label', got {stripped!r}")
        end = _number(fields[0], where=where, what="end time")
        label = fields[2].split(";")[0].strip() if len(fields) > 2 else ""
        if end < prev_end - TIME_TOLERANCE_S:
            raise InputError(f"{where}: end time {end:g} s is before the previous one "
                             f"({prev_end:g} s)")
        if end - prev_end > TIME_TOLERANCE_S:
            segments.extend(_segments_for(label, prev_end, end, alphabet, where))
        prev_end = max(prev_end, end)
    return _timeline(segments, path)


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

    Returns
    -------
    Timeline
        Spanning the TextGrid from its xmin to its xmax: the silence before the first and
        after the last labelled interval is a pause segment, whether the file writes it as an
        empty interval or leaves it out.

    Raises
    ------
    InputError
        A missing or unreadable file, no phone tier (the message lists the tiers), a point
        tier, no labelled interval, or a bad label (naming the tier and interval).
    """
    from praatio import textgrid as tgio

    path = Path(path)
    if not path.is_file():
        raise InputError(f"TextGrid file {path} does not exist")
    try:
        grid = tgio.openTextgrid(str(path), includeEmptyIntervals=True)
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
        if not label.strip() and float(end) - float(start) <= TIME_TOLERANCE_S:
            continue  # a rounding sliver between two intervals
        where = f"{path} tier {chosen!r} interval {k + 1}"
        segments.extend(_segments_for(label, float(start), float(end), alphabet, where))
    if not any(not s.is_pause for s in segments):
        raise InputError(f"{path}: tier {chosen!r} has no labelled intervals")
    # The silences before the first and after the last interval are part of the recording:
    # the timeline spans the TextGrid, xmin to xmax, even when the file leaves them implicit.
    xmin = min(float(entry.minTimestamp), float(grid.minTimestamp))
    xmax = max(float(entry.maxTimestamp), float(grid.maxTimestamp))
    if segments[0].start - xmin > TIME_TOLERANCE_S:
        segments.insert(0, Segment(PAUSE, max(xmin, 0.0), segments[0].start, label="(start)"))
    if xmax - segments[-1].end > TIME_TOLERANCE_S:
        segments.append(Segment(PAUSE, segments[-1].end, xmax, label="(end)"))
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
                  alphabet: str | None = None, units: str = "auto",
                  sample_rate: float = TIMIT_SAMPLE_RATE,
                  speaker: str | None = None) -> Timeline:
    """Read a timing file, choosing the reader by suffix and content.

    ``.TextGrid`` -> :func:`read_textgrid`, ``.pho`` -> :func:`read_pho`, ``.lab`` / ``.phn``
    and any file whose first row is ``start end label`` (whitespace-separated numbers first)
    or that is an ESPS xlabel file -> :func:`read_lab` (with ``units`` and ``sample_rate``),
    anything else (``.tsv``, ``.csv``, ``.txt``) -> :func:`read_table` (with ``speaker``).
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".textgrid":
        return read_textgrid(path, tier=tier, alphabet=alphabet or "auto")
    if suffix == ".pho":
        return read_pho(path, alphabet=alphabet or "sampa")
    if suffix in (".lab", ".phn") or _looks_like_lab(Path(path)):
        return read_lab(path, units=units, sample_rate=sample_rate, alphabet=alphabet or "auto")
    return read_table(path, alphabet=alphabet or "auto", speaker=speaker)


def _looks_like_lab(path: Path) -> bool:
    """The first row is ``start end label`` split by whitespace, or the file is an xlabel."""
    lines = _read_text(path).splitlines()
    if _xlabel_body(lines) is not None:
        return True
    for line in lines:
        stripped = line.strip()
        if not stripped or stripped.startswith(("#", ";")):
            continue
        fields = stripped.split()
        return len(fields) >= 3 and _is_number(fields[0]) and _is_number(fields[1]) \
            and not _is_number(fields[2])
    return False
