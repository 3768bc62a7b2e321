"""Lip-sync outputs from the coarticulated lips: Rhubarb mouth cues and Oculus viseme weights.

Three things live here, all driven by the same FACS Action Unit tracks that
:func:`jtongue.coarticulation.coarticulate` computes (paper §7.1):

* :func:`lip_shape` -- a small parametric frontal lip geometry (opening, width, protrusion,
  rounding, jaw drop, in mm) from AU intensities.  It draws the frontal view of the video
  (paper figure 7) and gives the features that pick mouth shapes.
* :func:`mouth_cues` -- mouth cues in the shapes of Rhubarb Lip Sync (A-F, plus the extended
  G, H, X), written as Rhubarb's TSV or JSON (:func:`write_mouth_cues`).  The published Rhubarb
  rules are followed: each phoneme allows a *set* of shapes (diphthongs split at 60 %, plosives
  close before their release for ``clamp(previous / 2, 40 ms, 120 ms)``), pauses hold, relax or
  rest by length (< 120 ms, <= 350 ms, longer), and a few shape pairs get a short in-between
  (tween).  Where Rhubarb picks from a set by the effort of moving from the previous shape,
  this module picks the shape whose lip features are nearest to the coarticulated AUs at that
  moment, so the look-ahead model decides (a /k/ before /u/ is rounded, F; before /i/ it is B).
  H (tongue raised behind the upper teeth) has no lip signature of its own; it is used for /l/
  only.
* :func:`viseme_weights` -- per-frame weights of the 15 Oculus / Meta OVR visemes (``sil PP FF
  TH DD kk CH SS nn RR aa E ih oh ou``, the OpenXR ``XR_META_face_tracking_visemes`` order),
  from the phoneme timeline with smooth cross-fades at segment boundaries, shifted by the
  model's visual lead; the weights of a frame sum to 1.

All coefficients of :func:`lip_shape` are display assumptions (no published geometry); the
shape sets, pause and tween rules are Rhubarb's published behaviour.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .._errors import InputError
from .._io import write_text_atomic
from ..coarticulation import AUS, CoarticulationConfig, Tracks, au_dict, coarticulate
from ..speech import Timeline

# ---------------------------------------------------------------------- lip geometry
#: Lips meet this far below the upper incisal edge at rest, mm.
LIP_LINE_Y_MM = -1.5
#: Mouth half-width (corner to midline) at rest, mm.
REST_HALF_WIDTH_MM = 25.0
#: Vermilion heights of the upper and lower lip at rest, mm.
REST_THICKNESS_MM = (7.0, 9.0)


@dataclass(frozen=True)
class LipShape:
    """Frontal lip geometry in the model frame (mm): y up, the midline at z = 0.

    Attributes
    ----------
    opening : float, mm
        Gap between the inner edges of the lips at the midline (0 = closed).
    half_width : float, mm
        Distance of each mouth corner from the midline.
    inner_half_width : float, mm
        Half-width of the opening between the lips (narrower than the mouth when rounded).
    rounding : float
        0 (spread/neutral) .. 1 (fully rounded, protruded): AU 18 lip pucker and AU 22 funneler.
    protrusion : float, mm
        Forward movement of the lips.
    upper_y, lower_y : float, mm
        Heights of the inner edges of the upper and lower lip at the midline.
    jaw_drop : float, mm
        Drop of the lower incisal edge from its rest position (AU 26, AU 27).
    upper_thickness, lower_thickness : float, mm
        Visible vermilion heights.
    labiodental : float
        0..1: the lower lip drawn in under the upper teeth (AU 28).
    press : float
        0..1: lips pressed together (AU 24).
    """

    opening: float
    half_width: float
    inner_half_width: float
    rounding: float
    protrusion: float
    upper_y: float
    lower_y: float
    jaw_drop: float
    upper_thickness: float
    lower_thickness: float
    labiodental: float
    press: float

    def features(self) -> np.ndarray:
        """Scaled features that tell the mouth shapes apart: opening (per 3 mm), rounding
        (per 0.3), labiodental contact (per 0.25), pressure (per 0.5)."""
        return np.array([self.opening / 3.0, self.rounding / 0.3, self.labiodental / 0.25,
                         self.press / 0.5])


def _au(aus: Mapping[int, float], au: int) -> float:
    v = float(aus.get(au, 0.0))
    if not math.isfinite(v):
        raise InputError(f"AU {au} intensity must be finite, got {v}")
    return min(max(v, 0.0), 1.0)


def lip_shape(aus: Mapping[int, float]) -> LipShape:
    """Frontal lip geometry from FACS AU intensities (0..1; missing AUs count as 0).

    The opening is ``AU25 (1.5 + 16 AU26 + 8 AU27 + 3 AU16 + 2 AU10) (1 - 0.8 AU24)`` mm, so
    the lips only part with AU 25 (lips part) and the jaw (AU 26) sets most of the gap; the
    upper lip takes 30 % of it (plus 3 mm per unit of AU 10, upper lip raiser), the lower lip
    the rest.  Rounding ``min(1, AU18 + 0.5 AU22)`` narrows the mouth and rounds the opening;
    AU 20 (stretcher) and AU 12 (corner puller) widen it.  Every coefficient is a display
    assumption.
    """
    a = {k: _au(aus, k) for k in AUS}
    rounding = min(1.0, a[18] + 0.5 * a[22])
    press = a[24]
    jaw = 18.0 * a[26] + 8.0 * a[27]
    opening = (a[25] * (1.5 + 16.0 * a[26] + 8.0 * a[27] + 3.0 * a[16] + 2.0 * a[10])
               * (1.0 - 0.8 * press) * (1.0 - 0.4 * a[28]))
    half_width = REST_HALF_WIDTH_MM * (1.0 + 0.2 * a[20] + 0.12 * a[12] + 0.05 * a[27]
                                       - 0.3 * a[18] - 0.15 * a[22] - 0.05 * a[23])
    half_width -= 0.15 * opening  # an open jaw pulls the corners in a little
    inner = half_width * (1.0 - 0.55 * rounding)
    upper_y = LIP_LINE_Y_MM + 3.0 * a[10] + 0.3 * opening
    lower_y = upper_y - opening
    up_t, low_t = REST_THICKNESS_MM
    upper_thickness = up_t * (1.0 + 0.3 * rounding - 0.4 * press - 0.2 * a[20])
    lower_thickness = low_t * (1.0 + 0.3 * rounding - 0.4 * press - 0.2 * a[20] - 0.5 * a[28])
    protrusion = 7.0 * a[18] + 4.0 * a[22] - 1.5 * a[24]
    return LipShape(opening=opening, half_width=half_width, inner_half_width=inner,
                    rounding=rounding, protrusion=protrusion, upper_y=upper_y, lower_y=lower_y,
                    jaw_drop=jaw, upper_thickness=upper_thickness,
                    lower_thickness=lower_thickness, labiodental=a[28], press=press)


def lip_outline(shape: LipShape, n: int = 41) -> dict[str, np.ndarray]:
    """Frontal polygons (columns z, y in mm) of the lips and of the opening between them.

    Returns ``{"upper": ..., "lower": ..., "opening": ...}``: the upper and lower lip as closed
    polygons (outer contour, then the inner edge back), and the opening (inner upper edge,
    then the inner lower edge back).  The opening is a lens whose ends are the mouth corners;
    rounding makes it a rounder, narrower oval.
    """
    w, wi = shape.half_width, shape.inner_half_width
    z = np.linspace(-w, w, n)
    u = np.clip(np.abs(z) / max(wi, 1e-6), 0.0, 1.0)
    # Inner edges: a lens, rounder (exponent towards 0.5) when the lips are rounded.
    p = 1.0 - 0.5 * shape.rounding
    bulge = (1.0 - u**2) ** p
    mid = 0.5 * (shape.upper_y + shape.lower_y)
    corner_y = mid
    inner_up = corner_y + (shape.upper_y - corner_y) * bulge
    inner_low = corner_y + (shape.lower_y - corner_y) * bulge
    # Outer contours: a cupid's bow on the upper lip, a full curve on the lower one.
    s = np.abs(z) / max(w, 1e-6)
    taper = (1.0 - s**2) ** 0.7
    bow = 1.0 - 0.18 * np.exp(-((s / 0.12) ** 2)) + 0.08 * np.exp(-(((s - 0.28) / 0.12) ** 2))
    outer_up = inner_up + shape.upper_thickness * taper * bow
    outer_low = inner_low - shape.lower_thickness * taper
    upper = np.concatenate([np.column_stack([z, outer_up]), np.column_stack([z, inner_up])[::-1]])
    lower = np.concatenate([np.column_stack([z, inner_low]),
                            np.column_stack([z, outer_low])[::-1]])
    opening = np.concatenate([np.column_stack([z, inner_up]),
                              np.column_stack([z, inner_low])[::-1]])
    return {"upper": upper, "lower": lower, "opening": opening}


# ---------------------------------------------------------------------- Rhubarb shapes
#: Rhubarb Lip Sync mouth shapes.
SHAPES = "ABCDEFGHX"
#: What each shape shows (Rhubarb's documentation).
SHAPE_DESCRIPTIONS: dict[str, str] = {
    "A": "closed mouth (P B M)",
    "B": "slightly open mouth, clenched teeth (most consonants, EE)",
    "C": "open mouth (EH, AE)",
    "D": "wide open mouth (AA)",
    "E": "slightly rounded mouth (AO, ER)",
    "F": "puckered lips (UW, OW, W)",
    "G": "upper teeth on the lower lip (F, V)",
    "H": "tongue raised behind the upper teeth (long L)",
    "X": "idle, mouth at rest",
}
#: Shape used in place of an extended shape that is switched off (Rhubarb's basic shapes).
BASIC_SHAPE = {"G": "A", "H": "C", "X": "A"}
#: AU intensities of each shape, for the nearest-shape choice (display prototypes).
SHAPE_PROTOTYPES: dict[str, dict[int, float]] = {
    "A": {24: 1.0, 23: 0.5, 17: 0.3},
    "B": {25: 0.6, 26: 0.1},
    "C": {25: 0.9, 26: 0.4},
    "D": {25: 1.0, 26: 0.8, 27: 0.2},
    "E": {25: 0.9, 26: 0.4, 18: 0.4, 22: 0.3},
    "F": {25: 0.5, 26: 0.1, 18: 1.0, 22: 0.5},
    "G": {25: 0.4, 26: 0.1, 10: 0.4, 28: 0.5},
    "H": {25: 0.8, 26: 0.35},
    "X": {},
}
_PROTOTYPE_FEATURES = {s: lip_shape(a).features() for s, a in SHAPE_PROTOTYPES.items()}

_ANY = "ABCDEFGHX"
_ANY_OPEN = "BCDEFGH"
#: Shape a pause of 120-350 ms relaxes the previous shape to.
_RELAXED = {"A": "A", "B": "B", "C": "B", "D": "C", "E": "C", "F": "B", "G": "X", "H": "B",
            "X": "X"}
#: In-betweens: (from, to) -> (tween shape, timing).  The mouth pops open and closes slowly,
#: so most rules run one way only.
_TWEENS = {("D", "A"): ("C", "early"), ("D", "B"): ("C", "centered"),
           ("D", "G"): ("C", "early"), ("D", "X"): ("C", "late"),
           ("C", "F"): ("E", "centered"), ("F", "C"): ("E", "centered"),
           ("D", "F"): ("E", "centered"), ("H", "F"): ("E", "late"),
           ("F", "H"): ("E", "early")}
#: Plosives: shapes allowed during the occlusion (before the segment) and the release.
_PLOSIVES = {"P": ("A", _ANY), "B": ("A", _ANY), "T": ("BF", _ANY_OPEN),
             "D": ("BF", _ANY_OPEN), "K": ("BCEFH", _ANY_OPEN), "G": ("BCEFH", _ANY_OPEN)}
#: Diphthongs: (nucleus, glide) shape sets, the nucleus by duration where Rhubarb does so.
_SINGLE = {"AO": "E", "AA": "D", "IY": "B", "UW": "F", "EH": "C", "IH": "B", "UH": "F",
           "AX": "BC", "AE": "C", "CH": "BF", "JH": "BF", "F": "G", "V": "G", "TH": "BF",
           "DH": "BF", "S": "BF", "Z": "BF", "SH": "BF", "ZH": "BF", "HH": _ANY, "M": "A",
           "N": "BCFH", "NG": "BCEF", "R": "BEF", "Y": "BCF", "W": "F"}


def _shape_sets(phoneme: str, duration_cs: int, previous_cs: int) -> list[tuple[int, int, str]]:
    """Allowed shapes of one phoneme as ``(start, end, shapes)`` relative to its start, cs."""
    d = duration_cs
    if phoneme in _PLOSIVES:
        occlusion, release = _PLOSIVES[phoneme]
        occ = min(max(previous_cs // 2, 4), 12)
        return [(-occ, 0, occlusion), (0, d, release)]
    diphthongs = {"EY": ("C", "B"), "AY": ("C" if d < 20 else "D", "B"), "OW": ("E", "F"),
                  "AW": ("C" if d < 30 else "D", "E"), "OY": ("E", "B")}
    if phoneme in diphthongs:
        first, second = diphthongs[phoneme]
        cut = int(d * 0.6)
        return [(0, cut, first), (cut, d, second)]
    if phoneme == "AH":
        return [(0, d, "C" if d < 20 else "D")]
    if phoneme == "ER":
        return [(0, d, "BC" if d < 7 else "E")]
    if phoneme == "L":
        return [(0, d, "BEFH" if d < 20 else "H")]
    return [(0, d, _SINGLE[phoneme])]


def _nearest_shape(allowed: str, aus: Mapping[int, float], phoneme: str) -> str:
    """The allowed shape whose lip features are nearest to ``aus``."""
    if len(allowed) == 1:
        return allowed
    candidates = [s for s in allowed if s != "H" or phoneme == "L"] or list(allowed)
    f = lip_shape(aus).features()
    return min(candidates, key=lambda s: float(np.sum((_PROTOTYPE_FEATURES[s] - f) ** 2)))


@dataclass(frozen=True)
class MouthCue:
    """One Rhubarb mouth cue: ``shape`` from ``start`` to ``end`` (s, multiples of 0.01)."""

    start: float
    end: float
    shape: str


def _runs(cs: np.ndarray) -> list[tuple[int, int, str]]:
    """Run-length encoding of a per-centisecond shape array: ``(start, end, shape)``."""
    if cs.size == 0:
        return []
    change = np.flatnonzero(cs[1:] != cs[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [cs.size]])
    return [(int(a), int(b), str(cs[a])) for a, b in zip(starts, ends, strict=True)]


def _pause_shape(previous: str, following: str, duration_cs: int) -> str:
    if duration_cs < 12:  # very short: hold the previous shape
        return previous
    if duration_cs <= 35:  # short: relax, but not into the shape that follows
        current = previous
        while True:
            relaxed = _RELAXED[current]
            if relaxed != following:
                return relaxed
            if relaxed == current:
                break
            current = relaxed
    return "X"


def _animate_pauses(cs: np.ndarray) -> np.ndarray:
    out = cs.copy()
    runs = _runs(cs)
    for k in range(1, len(runs) - 1):
        a, b, shape = runs[k]
        if shape == "X":
            out[a:b] = _pause_shape(runs[k - 1][2], runs[k + 1][2], b - a)
    return out


def _insert_tweens(cs: np.ndarray) -> np.ndarray:
    out = cs.copy()
    runs = _runs(cs)
    for (a0, a1, first), (b0, b1, second) in zip(runs[:-1], runs[1:], strict=True):
        rule = _TWEENS.get((first, second))
        if rule is None:
            continue
        shape, timing = rule
        if timing == "early":
            length = min((a1 - a0) // 3, 8)
            start = a1 - length
        elif timing == "centered":
            length = min((a1 - a0) // 4, (b1 - b0) // 4, 8)
            start = a1 - length // 2
        else:
            length = min((b1 - b0) // 3, 8)
            start = b0
        if length >= 4:
            out[start:start + length] = shape
    return out


def _check_extended(extended_shapes: str) -> str:
    ext = "".join(sorted(set(str(extended_shapes).upper())))
    if any(s not in "GHX" for s in ext):
        raise InputError(f"extended_shapes must be a subset of 'GHX', got {extended_shapes!r}")
    return ext


def mouth_cues(source, *, extended_shapes: str = "GHX") -> list[MouthCue]:
    """Rhubarb-compatible mouth cues of an utterance.

    Parameters
    ----------
    source : Tracks or Timeline
        Coarticulated tracks (their AUs choose among the allowed shapes), or a timeline, which
        is coarticulated with the look-ahead model first.
    extended_shapes : str
        Which of the optional shapes G, H, X to use (Rhubarb's ``--extendedShapes``); a shape
        left out is replaced by its basic shape (G -> A, H -> C, X -> A).

    Returns
    -------
    list of MouthCue
        Consecutive cues covering 0 .. the utterance's duration, on a 10 ms grid, no two
        neighbours with the same shape; the first starts at 0.
    """
    ext = _check_extended(extended_shapes)
    if isinstance(source, Timeline):
        source = coarticulate(source, fps=100.0)
    if not isinstance(source, Tracks):
        raise InputError(f"mouth_cues needs Tracks or a Timeline, got {type(source).__name__}")
    tracks = source
    timeline = tracks.timeline
    n = max(1, round(timeline.duration * 100))
    cs = np.full(n, "X", dtype="<U1")
    previous_cs = 0
    for seg in timeline:
        a, b = round(seg.start * 100), round(seg.end * 100)
        if not seg.is_pause:
            for r0, r1, allowed in _shape_sets(seg.phoneme, b - a, previous_cs):
                lo, hi = max(a + r0, 0), min(a + r1, n)
                if hi <= lo:
                    continue
                aus = au_dict(tracks.au_matrix_at(0.5 * (lo + hi) / 100.0)[0])
                cs[lo:hi] = _nearest_shape(allowed, aus, seg.phoneme)
        previous_cs = b - a
    cs = _insert_tweens(_animate_pauses(cs))
    for shape, basic in BASIC_SHAPE.items():
        if shape not in ext:
            cs[cs == shape] = basic
    return [MouthCue(a / 100.0, b / 100.0, s) for a, b, s in _runs(cs)]


def _closing_shape(extended_shapes: str) -> str:
    return "X" if "X" in _check_extended(extended_shapes) else BASIC_SHAPE["X"]


def _cue_lines(cues: Sequence[MouthCue], template: str) -> list[str]:
    """One line per cue, ``template`` formatted with its ``start``, ``end`` and ``shape``: the
    cue loop of every Rhubarb writer (none writes an empty cue list)."""
    if not cues:
        raise InputError("no mouth cues to write")
    return [template.format(start=c.start, end=c.end, shape=c.shape) for c in cues]


def rhubarb_tsv(cues: Sequence[MouthCue], *, extended_shapes: str = "GHX") -> str:
    """Rhubarb's TSV: ``start<TAB>shape`` per cue, then the end time with the rest shape."""
    lines = _cue_lines(cues, "{start:.2f}\t{shape}")
    lines.append(f"{cues[-1].end:.2f}\t{_closing_shape(extended_shapes)}")
    return "\n".join(lines) + "\n"


def rhubarb_json(cues: Sequence[MouthCue], *, sound_file: str = "") -> str:
    """Rhubarb's JSON: ``metadata`` (sound file, duration) and ``mouthCues`` (start, end,
    value), with times written to two decimals as Rhubarb writes them."""
    body = ",\n".join(_cue_lines(
        cues, '    {{ "start": {start:.2f}, "end": {end:.2f}, "value": "{shape}" }}'))
    return ("{\n  \"metadata\": {\n"
            f"    \"soundFile\": {json.dumps(str(sound_file))},\n"
            f"    \"duration\": {cues[-1].end:.2f}\n"
            "  },\n  \"mouthCues\": [\n" + body + "\n  ]\n}\n")


#: Rhubarb's Preston Blair names of its shapes (``--datUsePrestonBlair``).
PRESTON_BLAIR = {"A": "MBP", "B": "etc", "C": "E", "D": "AI", "E": "O", "F": "U", "G": "FV",
                 "H": "L", "X": "rest"}
#: Frame rates Rhubarb's Moho exporter accepts (``--datFrameRate``), fps.
DAT_FPS_RANGE = (24.0, 100.0)
#: Rhubarb's default frame rate of the Moho switch file, fps.
DEFAULT_DAT_FPS = 24.0
#: Mouth-cue file suffixes :func:`write_mouth_cues` and :func:`read_mouth_cues` know.
MOUTH_CUE_SUFFIXES = (".tsv", ".json", ".xml", ".dat")


def _check_dat_fps(fps: float) -> float:
    lo, hi = DAT_FPS_RANGE
    f = float(fps)
    if not (math.isfinite(f) and lo <= f <= hi):
        raise InputError(f"the Moho .dat frame rate must be between {lo:g} and {hi:g} fps "
                         f"(as in Rhubarb), got {fps}")
    return f


def dat_fps_for(fps: float) -> float:
    """The Moho frame rate for an animation at ``fps``: the same when Rhubarb accepts it
    (24 .. 100 fps), else Rhubarb's default 24."""
    lo, hi = DAT_FPS_RANGE
    return float(fps) if lo <= float(fps) <= hi else DEFAULT_DAT_FPS


def _dat_frame(seconds: float, fps: float) -> int:
    # Moho frames count from 1.  Rhubarb multiplies a double of the centiseconds, which can
    # floor an exact boundary one frame low (0.29 s * 100 = 28.999...); the centiseconds are
    # exact here, so a cue on a frame boundary starts on that frame.
    cs = round(seconds * 100)
    return 1 + math.floor(fps * cs / 100.0 + 1e-9)


def rhubarb_dat(cues: Sequence[MouthCue], *, fps: float = DEFAULT_DAT_FPS,
                extended_shapes: str = "GHX", preston_blair: bool = False) -> str:
    """Rhubarb's Moho switch data (``.dat``, also read by OpenToonz).

    The layout of Rhubarb's ``DatExporter``: a ``MohoSwitch1`` line, then ``frame shape`` per
    cue at ``fps`` (frames from 1, ``1 + floor(fps * start)``; a cue that starts in the frame
    of the previous line is left out), then the end frame with the rest shape (X, or A
    without the extended X), one frame later when it would fall on the last cue's frame.

    Parameters
    ----------
    cues : sequence of MouthCue
    fps : float
        Frame rate of the Moho scene, 24 .. 100 fps (Rhubarb's ``--datFrameRate``).
    extended_shapes : str
        The extended shapes in use (decides the closing shape).
    preston_blair : bool
        Write the Preston Blair names (``MBP etc E AI O U FV L rest``) instead of the letters
        (Rhubarb's ``--datUsePrestonBlair``).
    """
    if not cues:
        raise InputError("no mouth cues to write")
    rate = _check_dat_fps(fps)
    name = (lambda v: PRESTON_BLAIR[v]) if preston_blair else (lambda v: v)  # noqa: E731
    lines = ["MohoSwitch1"]
    last = 0
    for c in cues:
        frame = _dat_frame(c.start, rate)
        if frame == last:
            continue
        lines.append(f"{frame} {name(c.shape)}")
        last = frame
    end = _dat_frame(cues[-1].end, rate)
    if end == last:
        end += 1
    lines.append(f"{end} {name(_closing_shape(extended_shapes))}")
    return "\n".join(lines) + "\n"


def rhubarb_xml(cues: Sequence[MouthCue], *, sound_file: str = "") -> str:
    """Rhubarb's XML: ``<rhubarbResult>`` with ``<metadata>`` (sound file, duration) and
    ``<mouthCues>`` of ``<mouthCue start=".." end="..">shape</mouthCue>``, times to two
    decimals, indented by two spaces as Rhubarb writes it."""
    from xml.sax.saxutils import escape

    body = "".join(_cue_lines(
        cues, '    <mouthCue start="{start:.2f}" end="{end:.2f}">{shape}</mouthCue>\n'))
    return ('<?xml version="1.0" encoding="utf-8"?>\n<rhubarbResult>\n  <metadata>\n'
            f"    <soundFile>{escape(str(sound_file))}</soundFile>\n"
            f"    <duration>{cues[-1].end:.2f}</duration>\n  </metadata>\n  <mouthCues>\n"
            + body + "  </mouthCues>\n</rhubarbResult>\n")


def write_mouth_cues(path: str | os.PathLike, cues: Sequence[MouthCue], *,
                     sound_file: str = "", extended_shapes: str = "GHX",
                     fps: float = DEFAULT_DAT_FPS, preston_blair: bool = False) -> Path:
    """Write cues as Rhubarb TSV (``.tsv``), JSON (``.json``), XML (``.xml``) or Moho switch
    data (``.dat``, at ``fps``, optionally with Preston Blair names), atomically."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".tsv":
        text = rhubarb_tsv(cues, extended_shapes=extended_shapes)
    elif suffix == ".json":
        text = rhubarb_json(cues, sound_file=sound_file)
    elif suffix == ".xml":
        text = rhubarb_xml(cues, sound_file=sound_file)
    elif suffix == ".dat":
        text = rhubarb_dat(cues, fps=fps, extended_shapes=extended_shapes,
                           preston_blair=preston_blair)
    else:
        raise InputError(f"cannot write mouth cues to {path}: use a "
                         f"{', '.join(MOUTH_CUE_SUFFIXES[:-1])} or {MOUTH_CUE_SUFFIXES[-1]} file")
    write_text_atomic(path, text)
    return path


def _xml_rows(path: Path, text: str) -> list[tuple[float, float, str]]:
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(text)
        cues = root.find("mouthCues")
        if root.tag != "rhubarbResult" or cues is None:
            raise ValueError("no <rhubarbResult><mouthCues>")
        return [(float(c.attrib["start"]), float(c.attrib["end"]), (c.text or "").strip())
                for c in cues.findall("mouthCue")]
    except (ET.ParseError, KeyError, ValueError) as exc:
        raise InputError(f"{path}: not Rhubarb XML mouth cues ({exc})") from exc


def _dat_rows(path: Path, text: str, fps: float | None) -> list[tuple[float, float, str]]:
    if fps is None:
        raise InputError(f"{path}: a Moho .dat file has frame numbers only; give its frame "
                         "rate (fps=)")
    rate = _check_dat_fps(fps)
    letters = {v: k for k, v in PRESTON_BLAIR.items()}
    lines = [(i, line) for i, line in enumerate(text.splitlines(), 1) if line.strip()]
    if not lines or lines[0][1].strip() != "MohoSwitch1":
        raise InputError(f"{path}: not Moho switch data (the first line must be MohoSwitch1)")
    points = []
    for i, line in lines[1:]:
        parts = line.split()
        try:
            frame, shape = int(parts[0]), parts[1]
        except (IndexError, ValueError):
            raise InputError(f"{path} line {i}: expected 'frame shape', got {line!r}") from None
        if frame < 1:
            raise InputError(f"{path} line {i}: Moho frames count from 1, got {frame}")
        points.append(((frame - 1) / rate, letters.get(shape, shape)))
    if len(points) < 2:
        raise InputError(f"{path}: needs at least a cue and the closing line")
    return [(t0, t1, v) for (t0, v), (t1, _) in zip(points[:-1], points[1:], strict=True)]


def read_mouth_cues(path: str | os.PathLike, *, fps: float | None = None) -> list[MouthCue]:
    """Read Rhubarb TSV, JSON, XML or Moho ``.dat`` mouth cues (ours or Rhubarb's own),
    validating them.

    A ``.dat`` file has frame numbers only: its frame rate ``fps`` is needed, and its cues
    start at ``(frame - 1) / fps``; Preston Blair names are read back as letters.

    Raises ``ValueError`` naming the file and line for an unknown shape, a bad time or times
    that do not increase.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(f"cannot read mouth cues {path}: {exc.strerror or exc}") from exc
    suffix = path.suffix.lower()
    if suffix == ".xml":
        rows = _xml_rows(path, text)
    elif suffix == ".dat":
        rows = _dat_rows(path, text, fps)
    elif suffix == ".json":
        try:
            doc = json.loads(text)
            rows = [(float(c["start"]), float(c["end"]), str(c["value"]))
                    for c in doc["mouthCues"]]
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{path}: not Rhubarb JSON mouth cues ({exc})") from exc
    else:
        points = []
        for i, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            parts = line.split("\t")
            try:
                points.append((float(parts[0]), parts[1].strip()))
            except (IndexError, ValueError):
                raise InputError(f"{path} line {i}: expected 'time<TAB>shape', got "
                                 f"{line!r}") from None
        if len(points) < 2:
            raise InputError(f"{path}: needs at least a cue and the closing line")
        rows = [(t0, t1, s) for (t0, s), (t1, _) in zip(points[:-1], points[1:], strict=True)]
    for i, (t0, t1, s) in enumerate(rows):
        if s not in SHAPES:
            raise InputError(f"{path}: cue {i} has unknown shape {s!r}; shapes are {SHAPES}")
        if not (math.isfinite(t0) and math.isfinite(t1) and t1 >= t0 >= 0):
            raise InputError(f"{path}: cue {i} has bad times {t0}-{t1}")
        if i and t0 < rows[i - 1][1] - 1e-9:
            raise InputError(f"{path}: cue {i} starts before the previous one ends")
    return [MouthCue(t0, t1, s) for t0, t1, s in rows]


# ---------------------------------------------------------------------- Oculus visemes
#: The 15 Oculus / Meta OVR visemes in index order (= OpenXR XrFaceTrackingVisemeMETA).
VISEMES: tuple[str, ...] = ("sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa",
                            "E", "ih", "oh", "ou")
_VISEME_INDEX = {v: i for i, v in enumerate(VISEMES)}
#: ARPAbet -> viseme (diphthongs: nucleus, glide).  HH and pauses take their context.
VISEME_OF: dict[str, str | tuple[str, str]] = {
    "PAU": "sil", "P": "PP", "B": "PP", "M": "PP", "F": "FF", "V": "FF", "TH": "TH", "DH": "TH",
    "T": "DD", "D": "DD", "K": "kk", "G": "kk", "NG": "kk", "CH": "CH", "JH": "CH", "SH": "CH",
    "ZH": "CH", "S": "SS", "Z": "SS", "N": "nn", "L": "nn", "R": "RR", "ER": "RR", "W": "ou",
    "Y": "ih", "AA": "aa", "AE": "aa", "AH": "aa", "AX": "E", "EH": "E", "IH": "ih", "IY": "ih",
    "AO": "oh", "UH": "ou", "UW": "ou", "EY": ("E", "ih"), "AY": ("aa", "ih"),
    "AW": ("aa", "ou"), "OY": ("oh", "ih"), "OW": ("oh", "ou"),
}


#: Viseme naming styles of :func:`viseme_names` (``--viseme-names``).
VISEME_NAME_STYLES = ("oculus", "rpm", "arkit")
#: Ready Player Me / TalkingHead blend-shape names of the 15 visemes, in :data:`VISEMES` order
#: (their vowels are ``viseme_I``, ``viseme_O``, ``viseme_U`` for Oculus ``ih``, ``oh``, ``ou``).
RPM_VISEMES: tuple[str, ...] = tuple(
    "viseme_" + {"ih": "I", "oh": "O", "ou": "U"}.get(v, v) for v in VISEMES)
#: ARKit blend shapes (``ARFaceAnchor.BlendShapeLocation``) the viseme map uses, in the order
#: of the weights columns: the mouth and jaw shapes, then ``tongueOut``.
ARKIT_SHAPES: tuple[str, ...] = (
    "jawOpen", "jawForward", "mouthClose", "mouthFunnel", "mouthPucker", "mouthStretchLeft",
    "mouthStretchRight", "mouthSmileLeft", "mouthSmileRight", "mouthPressLeft",
    "mouthPressRight", "mouthRollLower", "mouthRollUpper", "mouthShrugUpper",
    "mouthShrugLower", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
    "mouthUpperUpRight", "tongueOut")
#: ARKit has no visemes: each viseme is this combination of ARKit coefficients (a symmetric
#: name stands for its Left and Right shape at the same value).  Display assumptions, chosen
#: after the visemes' published mouth pictures: the jaw opens most for ``aa``, then ``oh``,
#: ``E``; rounded visemes pucker or funnel; ``PP`` presses the lips, ``FF`` rolls the lower
#: lip in under the upper teeth; ``TH`` puts the tongue tip out between the teeth.
ARKIT_OF_VISEME: dict[str, dict[str, float]] = {
    "sil": {},
    "PP": {"mouthPress": 0.6, "mouthClose": 0.2},
    "FF": {"mouthRollLower": 0.7, "mouthUpperUp": 0.25, "jawOpen": 0.05},
    "TH": {"jawOpen": 0.15, "tongueOut": 0.35},
    "DD": {"jawOpen": 0.2, "mouthShrugUpper": 0.15},
    "kk": {"jawOpen": 0.3, "mouthStretch": 0.1},
    "CH": {"jawOpen": 0.15, "mouthFunnel": 0.5, "mouthPucker": 0.3, "jawForward": 0.15},
    "SS": {"jawOpen": 0.05, "mouthStretch": 0.35, "jawForward": 0.1},
    "nn": {"jawOpen": 0.15, "mouthUpperUp": 0.1, "mouthShrugLower": 0.1},
    "RR": {"jawOpen": 0.15, "mouthPucker": 0.35, "mouthFunnel": 0.25},
    "aa": {"jawOpen": 0.65, "mouthLowerDown": 0.3},
    "E": {"jawOpen": 0.4, "mouthStretch": 0.3},
    "ih": {"jawOpen": 0.2, "mouthSmile": 0.35},
    "oh": {"jawOpen": 0.45, "mouthFunnel": 0.6},
    "ou": {"jawOpen": 0.15, "mouthPucker": 0.85, "mouthFunnel": 0.3, "mouthRollUpper": 0.1},
}


def arkit_matrix() -> np.ndarray:
    """(15, len(ARKIT_SHAPES)) coefficients: row ``v`` is viseme ``v``'s ARKit combination
    (:data:`ARKIT_OF_VISEME`, symmetric names expanded to Left and Right)."""
    m = np.zeros((len(VISEMES), len(ARKIT_SHAPES)))
    col = {n: i for i, n in enumerate(ARKIT_SHAPES)}
    for v, shapes in ARKIT_OF_VISEME.items():
        for name, value in shapes.items():
            names = [name] if name in col else [name + "Left", name + "Right"]
            for n in names:
                m[_VISEME_INDEX[v], col[n]] = value
    return m


def check_viseme_style(style: str) -> str:
    """``style`` lower-cased, or ``InputError`` unless it is one of
    :data:`VISEME_NAME_STYLES`."""
    s = str(style).lower()
    if s not in VISEME_NAME_STYLES:
        raise InputError(f"unknown viseme names {style!r}; use one of "
                         f"{', '.join(VISEME_NAME_STYLES)}")
    return s


def viseme_names(style: str = "oculus") -> tuple[str, ...]:
    """Column names of a viseme track in ``style``: the 15 Oculus names (``sil PP ... ou``),
    their Ready Player Me / TalkingHead blend shapes (``viseme_sil ... viseme_U``), or the
    ARKit blend shapes of :data:`ARKIT_SHAPES`."""
    s = check_viseme_style(style)
    return VISEMES if s == "oculus" else RPM_VISEMES if s == "rpm" else ARKIT_SHAPES


_STANDARDS = {"oculus": "Oculus OVRLipSync visemes (OpenXR XR_META_face_tracking_visemes)",
              "rpm": "Ready Player Me / TalkingHead viseme blend shapes (Oculus visemes)",
              "arkit": "ARKit blend shapes (jtongue's viseme map, ARKIT_OF_VISEME)"}


@dataclass(frozen=True)
class VisemeTrack:
    """Per-frame viseme weights.

    Attributes
    ----------
    times : (N,) array, s
    weights : (N, C) array
        Columns named by :attr:`names`: the 15 Oculus visemes (:data:`VISEMES` order, every
        row sums to 1) unless :meth:`renamed`.
    fps : float or None
    names : tuple of str
        Column names (default :data:`VISEMES`).
    style : str
        ``"oculus"``, ``"rpm"`` or ``"arkit"``.
    """

    times: np.ndarray
    weights: np.ndarray
    fps: float | None = None
    names: tuple[str, ...] = VISEMES
    style: str = "oculus"

    def renamed(self, style: str) -> VisemeTrack:
        """The track under another naming style (:func:`viseme_names`): ``rpm`` renames the
        columns; ``arkit`` maps the 15 Oculus weights through :func:`arkit_matrix` onto the
        ARKit blend shapes (rows then sum to no fixed value)."""
        s = check_viseme_style(style)
        if self.style != "oculus":
            raise InputError(f"only an Oculus viseme track can be renamed, this one is "
                             f"{self.style!r}")
        w = self.weights @ arkit_matrix() if s == "arkit" else self.weights
        return replace(self, weights=w, names=viseme_names(s), style=s)

    def to_json(self, path: str | os.PathLike | None = None) -> str:
        """JSON (``format: jtongue.visemes``); written atomically with ``path``."""
        doc = {"format": "jtongue.visemes", "version": 1,
               "standard": _STANDARDS[self.style], "names": self.style,
               "visemes": list(self.names), "fps": self.fps,
               "frames": {"time": [round(float(t), 6) for t in self.times],
                          "weights": np.round(self.weights, 5).tolist()}}
        text = json.dumps(doc) + "\n"
        if path is not None:
            write_text_atomic(path, text)
        return text

    def to_csv(self, path: str | os.PathLike | None = None) -> str:
        """One row per frame: ``time`` and the weights; written atomically with ``path``."""
        out = io.StringIO()
        w = csv.writer(out, lineterminator="\n")
        w.writerow(["time", *self.names])
        for t, row in zip(self.times, self.weights, strict=True):
            w.writerow([f"{t:.6f}", *(f"{v:.5f}" for v in row)])
        text = out.getvalue()
        if path is not None:
            write_text_atomic(path, text)
        return text

    def save(self, path: str | os.PathLike) -> Path:
        """Write JSON or CSV by suffix, atomically."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".json":
            self.to_json(path)
        elif suffix == ".csv":
            self.to_csv(path)
        else:
            raise InputError(f"cannot write visemes to {path}: use a .json or .csv file")
        return path


def _viseme_items(timeline, split: float) -> list[tuple[float, float, str]]:
    """(start, end, viseme) items; HH takes the next spoken viseme, else the previous."""
    items: list[tuple[float, float, str | None]] = []
    for seg in timeline:
        v = VISEME_OF[seg.phoneme] if seg.phoneme != "HH" else None
        if isinstance(v, tuple):
            cut = seg.start + split * seg.duration
            items += [(seg.start, cut, v[0]), (cut, seg.end, v[1])]
        else:
            items.append((seg.start, seg.end, v))
    for k in range(len(items)):
        if items[k][2] is None:  # look ahead to the next spoken viseme, or back
            later = [v for _, _, v in items[k + 1:] if v not in (None, "sil")]
            earlier = [v for _, _, v in items[:k] if v not in (None, "sil")]
            items[k] = (items[k][0], items[k][1], (later or earlier[::-1] or ["sil"])[0])
    return items  # type: ignore[return-value]


def _smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def viseme_weights(source, times=None, *, crossfade_s: float = 0.06,
                   lead_s: float | None = None) -> VisemeTrack:
    """Oculus 15-viseme weights per frame.

    Parameters
    ----------
    source : Tracks or Timeline
        Tracks give the frame times, the visual lead and the diphthong split of their model
        configuration; a timeline uses the defaults.
    times : (N,) array, s, optional
        Where to evaluate (default: the frames of ``source``; required for a Timeline).
    crossfade_s : float, s
        Length of the cross-fade centred on each boundary (at most half of either segment).
    lead_s : float, s, optional
        Shift of the visemes ahead of the audio (default: the model's ``visual_lead_s``).

    Returns
    -------
    VisemeTrack
        Weights (N, 15) in :data:`VISEMES` order; each row sums to 1.  Inside a segment the
        weight of its viseme is 1; around a boundary it hands over with ``3u^2 - 2u^3``.
    """
    if not (math.isfinite(crossfade_s) and crossfade_s >= 0):
        raise InputError(f"crossfade_s must be >= 0 s, got {crossfade_s}")
    fps = None
    if isinstance(source, Tracks):
        cfg = source.info.get("config", {})
        default = CoarticulationConfig()
        lead = float(cfg.get("visual_lead_s", default.visual_lead_s)) if lead_s is None else lead_s
        split = float(cfg.get("diphthong_split", default.diphthong_split))
        timeline, fps = source.timeline, source.fps
        times = source.times if times is None else times
    elif isinstance(source, Timeline):
        default = CoarticulationConfig()
        lead = default.visual_lead_s if lead_s is None else lead_s
        split, timeline = default.diphthong_split, source
        if times is None:
            raise InputError("viseme_weights of a Timeline needs times=")
    else:
        raise InputError(f"viseme_weights needs Tracks or a Timeline, got {type(source).__name__}")
    t = np.atleast_1d(np.asarray(times, dtype=float))
    items = _viseme_items(timeline, split)
    starts = np.array([a for a, _, _ in items]) - lead
    ends = np.array([b for _, b, _ in items]) - lead
    cols = np.array([_VISEME_INDEX[v] for _, _, v in items])
    dur = ends - starts
    # Cross-fade widths at the boundaries between item k and k + 1.
    width = np.minimum(crossfade_s, 0.5 * np.minimum(dur[:-1], dur[1:]))
    k = np.clip(np.searchsorted(ends, t, side="right"), 0, len(items) - 1)
    w = np.zeros((t.size, len(VISEMES)))
    own = np.ones(t.size)
    rows = np.arange(t.size)
    has_prev = k > 0
    kp = np.maximum(k - 1, 0)
    wl = np.where(has_prev, width[np.minimum(kp, len(width) - 1)] if len(width) else 0.0, 0.0)
    left = np.where(has_prev & (wl > 0),
                    _smoothstep((t - (starts[k] - 0.5 * wl)) / np.maximum(wl, 1e-12)), 1.0)
    has_next = k < len(items) - 1
    kn = np.minimum(k, max(len(width) - 1, 0))
    wr = np.where(has_next, width[kn] if len(width) else 0.0, 0.0)
    right = np.where(has_next & (wr > 0),
                     _smoothstep((t - (ends[k] - 0.5 * wr)) / np.maximum(wr, 1e-12)), 0.0)
    own = left * (1.0 - right)
    np.add.at(w, (rows, cols[k]), own)
    np.add.at(w, (rows[has_prev], cols[kp[has_prev]]), (1.0 - left)[has_prev])
    nxt = np.minimum(k + 1, len(items) - 1)
    np.add.at(w, (rows[has_next], cols[nxt[has_next]]), (left * right)[has_next])
    return VisemeTrack(t, w, fps)
