"""A timeline of phoneme segments: label (ARPAbet, with IPA), start and end in seconds, stress."""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, replace

from .._errors import InputError
from ._phonemes import INVENTORY, PAUSE, Phoneme, inventory_text

#: Segments closer than this (s) count as touching; gaps shorter than it are closed.
TIME_TOLERANCE_S = 1e-6


@dataclass(frozen=True)
class Segment:
    """One phoneme of a timeline.

    Attributes
    ----------
    phoneme : str
        ARPAbet symbol without stress digit, or ``"PAU"``.
    start, end : float
        Times in s, ``end > start``.
    stress : int
        0 unstressed (or not a vowel), 1 primary, 2 secondary.
    label : str
        The label as it was read (for messages); defaults to ``phoneme``.
    """

    phoneme: str
    start: float
    end: float
    stress: int = 0
    label: str = ""

    @property
    def duration(self) -> float:
        """``end - start`` in s."""
        return self.end - self.start

    @property
    def mid(self) -> float:
        """Centre time in s."""
        return 0.5 * (self.start + self.end)

    @property
    def info(self) -> Phoneme:
        """The inventory entry."""
        return INVENTORY[self.phoneme]

    @property
    def ipa(self) -> str:
        return self.info.ipa

    @property
    def is_pause(self) -> bool:
        return self.phoneme == PAUSE


class Timeline(Sequence[Segment]):
    """An ordered, non-overlapping sequence of :class:`Segment` (times in s).

    Parameters
    ----------
    segments : iterable of Segment
        In time order.  Every segment needs ``end > start >= 0``; consecutive segments may
        touch or leave a gap but must not overlap.
    fill_gaps : bool
        Insert pause segments into gaps (default), so that the timeline covers
        ``[start of the first segment, end of the last]`` without holes.
    source : str
        Where the timeline came from (file name, ``"espeak-ng"``, ``"cmudict"``).

    Raises
    ------
    InputError
        For an empty timeline, an unknown phoneme, a non-finite time, a negative start, a
        segment with ``end <= start`` or two overlapping segments; the message names the
        segment (index, label, times) and ``source``.
    """

    def __init__(self, segments: Iterable[Segment], *, fill_gaps: bool = True,
                 source: str = "") -> None:
        self.source = source
        items = list(segments)
        where = f"{source}: " if source else ""
        if not items:
            raise InputError(f"{where}timeline has no segments")
        out: list[Segment] = []
        for i, seg in enumerate(items):
            name = f"{where}segment {i} ({seg.label or seg.phoneme}, {seg.start}-{seg.end} s)"
            if seg.phoneme not in INVENTORY:
                raise InputError(
                    f"{name}: unknown phoneme {seg.phoneme!r}; the inventory is "
                    f"{inventory_text()}"
                )
            if not (math.isfinite(seg.start) and math.isfinite(seg.end)):
                raise InputError(f"{name}: times must be finite")
            if seg.start < 0:
                raise InputError(f"{name}: start must be >= 0 s")
            if seg.end - seg.start <= TIME_TOLERANCE_S:
                raise InputError(
                    f"{name}: non-positive length {seg.end - seg.start:.6g} s (end must be "
                    "after start)"
                )
            if seg.stress not in (0, 1, 2):
                raise InputError(f"{name}: stress must be 0, 1 or 2, got {seg.stress}")
            if out:
                prev = out[-1]
                if seg.start < prev.end - TIME_TOLERANCE_S:
                    raise InputError(
                        f"{name}: overlaps the previous segment ({prev.label or prev.phoneme}, "
                        f"ends at {prev.end} s)"
                    )
                gap = seg.start - prev.end
                if gap > TIME_TOLERANCE_S and fill_gaps:
                    out.append(Segment(PAUSE, prev.end, seg.start, label="(gap)"))
                elif 0 < gap <= TIME_TOLERANCE_S or gap < 0:
                    seg = replace(seg, start=prev.end)
            if not seg.label:
                seg = replace(seg, label=seg.phoneme)
            out.append(seg)
        self._segments: tuple[Segment, ...] = tuple(_merge_pauses(out))

    # ------------------------------------------------------------------ sequence protocol
    def __getitem__(self, index):  # type: ignore[override]
        return self._segments[index]

    def __len__(self) -> int:
        return len(self._segments)

    def __iter__(self) -> Iterator[Segment]:
        return iter(self._segments)

    def __repr__(self) -> str:
        labels = " ".join(s.phoneme + (str(s.stress) if s.info.is_vowel else "")
                          for s in self._segments)
        return f"Timeline({labels}; {self.start:.3f}-{self.end:.3f} s)"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Timeline):
            return NotImplemented
        return self._segments == other._segments

    __hash__ = None  # type: ignore[assignment]

    # ------------------------------------------------------------------ properties
    @property
    def segments(self) -> tuple[Segment, ...]:
        return self._segments

    @property
    def start(self) -> float:
        """Start of the first segment, s."""
        return self._segments[0].start

    @property
    def end(self) -> float:
        """End of the last segment, s."""
        return self._segments[-1].end

    @property
    def duration(self) -> float:
        """Length of the utterance from time 0 to :attr:`end`, s (tracks are sampled on it)."""
        return self.end

    @property
    def phonemes(self) -> list[str]:
        """ARPAbet labels in order."""
        return [s.phoneme for s in self._segments]

    @property
    def ipa(self) -> str:
        """Broad IPA of the utterance, pauses as spaces."""
        return "".join(s.ipa if not s.is_pause else " " for s in self._segments).strip()

    @property
    def speech_rate(self) -> float:
        """Phones per second of speaking time (pauses excluded); 0 if there are none."""
        speech = [s for s in self._segments if not s.is_pause]
        total = sum(s.duration for s in speech)
        return len(speech) / total if total > 0 else 0.0

    # ------------------------------------------------------------------ construction / views
    @classmethod
    def from_durations(cls, items: Iterable[tuple[str, float] | tuple[str, float, int]], *,
                       start: float = 0.0, source: str = "") -> Timeline:
        """Build from ``(label, duration_s[, stress])`` items laid end to end.

        Labels are parsed with :func:`~jtongue.speech.parse_label` (ARPAbet with
        optional stress digit, or IPA).
        """
        from ._phonemes import parse_label

        segs: list[Segment] = []
        t = float(start)
        for k, item in enumerate(items):
            label, dur = item[0], float(item[1])
            parts = parse_label(str(label), where=f"{source or 'item'} {k}")
            if not math.isfinite(dur) or dur <= 0:
                raise InputError(
                    f"{source or 'item'} {k} ({label}): duration must be > 0 s, got {dur}"
                )
            share = dur / len(parts)
            for arpa, stress in parts:
                if len(item) > 2:
                    stress = int(item[2])  # type: ignore[misc]
                segs.append(Segment(arpa, t, t + share, stress, label=str(label)))
                t += share
        return cls(segs, source=source)

    def scaled(self, factor: float) -> Timeline:
        """The same utterance with every time multiplied by ``factor`` (> 0)."""
        if not math.isfinite(factor) or factor <= 0:
            raise InputError(f"time scale factor must be > 0, got {factor}")
        return Timeline(
            [replace(s, start=s.start * factor, end=s.end * factor) for s in self._segments],
            source=self.source,
        )

    def to_rows(self) -> list[dict[str, object]]:
        """One dict per segment: phoneme, ipa, start, end, stress."""
        return [
            {"phoneme": s.phoneme, "ipa": s.ipa, "start": s.start, "end": s.end,
             "stress": s.stress}
            for s in self._segments
        ]

    def to_tsv(self) -> str:
        """Tab-separated ``phoneme start end stress`` text with a header line."""
        lines = ["phoneme\tstart\tend\tstress"]
        for s in self._segments:
            label = s.phoneme + (str(s.stress) if s.info.is_vowel else "")
            lines.append(f"{label}\t{s.start:.6f}\t{s.end:.6f}\t{s.stress}")
        return "\n".join(lines) + "\n"


def _merge_pauses(segments: list[Segment]) -> list[Segment]:
    """Join consecutive pause segments into one."""
    out: list[Segment] = []
    for seg in segments:
        if out and seg.is_pause and out[-1].is_pause:
            out[-1] = replace(out[-1], end=seg.end)
        else:
            out.append(seg)
    return out
