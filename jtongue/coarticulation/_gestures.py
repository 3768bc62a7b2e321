"""Gestures: the articulatory units both models work on, with their raw and ruled targets.

A *gesture* is a timeline segment, or half of a diphthong (nucleus / glide split at
``config.diphthong_split``).  Each gesture has a key time (its centre minus the visual lead), a
hold interval around it (``hold_fraction`` of its duration) and targets:

* lips -- AU intensities plus a mask of the AUs the phoneme fixes itself;
* tongue -- a flat :class:`~jtongue.ShapeParams` vector or ``None``.

:func:`apply_lookahead_rules` implements the forward and backward rules (paper §7.1-7.2);
:func:`apply_prosody` the rate, accent and loudness effects (§6);
:func:`apply_geometric_constraints` the geometric constraints (§7.1).  Both models share
:func:`raw_targets` and :func:`apply_prosody`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..speech import INVENTORY, Timeline
from ._config import CoarticulationConfig
from ._lips import AU_INDEX, AUS, CLOSURES, lip_target, specified_aus
from ._pose import from_pose_form, to_pose_form
from ._tongue import IDX, POSE_FIELDS, TongueTargets

_POSE_IDX = np.array([IDX[f] for f in POSE_FIELDS])


@dataclass
class Gesture:
    """One articulatory unit.

    Attributes
    ----------
    segment : int
        Index of its timeline segment.
    phoneme : str
        ARPAbet of the segment.
    part : str
        ``""``, or ``"nucleus"`` / ``"glide"`` for diphthongs.
    start, end : float
        s.
    stress : int
    role : str
        ``"vowel"``, ``"consonant"``, ``"rest"`` (long or edge pause) or ``"pause"`` (short,
        transparent pause).
    key_time : float
        s; where the target is aimed.
    hold : (float, float)
        s; interval during which the target is held.
    """

    segment: int
    phoneme: str
    part: str
    start: float
    end: float
    stress: int
    role: str
    key_time: float = 0.0
    hold: tuple[float, float] = (0.0, 0.0)
    lips: np.ndarray = field(default_factory=lambda: np.zeros(len(AUS)))
    lip_mask: np.ndarray = field(default_factory=lambda: np.zeros(len(AUS), dtype=bool))
    tongue: np.ndarray | None = None

    @property
    def closure(self) -> bool:
        """Bilabial closure (P B M)."""
        return self.phoneme in CLOSURES

    @property
    def is_vowel(self) -> bool:
        return self.role == "vowel"

    @property
    def label(self) -> str:
        return self.phoneme + (f":{self.part}" if self.part else "")


def make_gestures(timeline: Timeline, config: CoarticulationConfig,
                  frame_times: np.ndarray | None = None, *,
                  relative_rate: float = 1.0) -> list[Gesture]:
    """Split the timeline into gestures and time them (key time, hold).

    A pause is a rest (a phrase boundary) when it is the first or last segment or lasts at
    least ``config.rest_pause_s`` at normal rate (its duration times ``relative_rate``), so
    that speaking faster does not change the phrasing.
    """
    out: list[Gesture] = []
    last = len(timeline) - 1
    for i, seg in enumerate(timeline):
        info = INVENTORY[seg.phoneme]
        if seg.is_pause:
            rest = i in (0, last) or seg.duration * relative_rate >= config.rest_pause_s
            out.append(Gesture(i, seg.phoneme, "", seg.start, seg.end, 0,
                               "rest" if rest else "pause"))
        elif info.kind == "diphthong":
            cut = seg.start + config.diphthong_split * seg.duration
            out.append(Gesture(i, seg.phoneme, "nucleus", seg.start, cut, seg.stress, "vowel"))
            out.append(Gesture(i, seg.phoneme, "glide", cut, seg.end, seg.stress, "vowel"))
        else:
            role = "vowel" if info.is_vowel else "consonant"
            out.append(Gesture(i, seg.phoneme, "", seg.start, seg.end, seg.stress, role))
    for g in out:
        d = g.end - g.start
        g.key_time = max(g.start, 0.5 * (g.start + g.end) - config.visual_lead_s)
        half = 0.5 * config.hold_fraction * d
        g.hold = (max(g.start - config.visual_lead_s, g.key_time - half), g.key_time + half)
    if frame_times is not None and len(frame_times):
        _widen_closure_holds(out, np.asarray(frame_times, dtype=float))
    return out


def _widen_closure_holds(gestures: list[Gesture], frames: np.ndarray) -> None:
    """Make every closure's hold contain the frame nearest to its key time.

    A closure shorter than the frame interval would otherwise be missed by the sampled tracks
    (the extra-sample rule of Albrecht et al. for Cohen-Massaro, applied to both models).
    """
    for k, g in enumerate(gestures):
        if not g.closure:
            continue
        f = float(frames[np.argmin(np.abs(frames - g.key_time))])
        lo, hi = min(g.hold[0], f), max(g.hold[1], f)
        if k > 0:
            lo = max(lo, gestures[k - 1].hold[1])
        if k + 1 < len(gestures):
            hi = min(hi, gestures[k + 1].hold[0])
        g.hold = (lo, max(lo, hi))
    for k in range(1, len(gestures)):
        a, b = gestures[k - 1], gestures[k]
        if b.hold[0] < a.hold[1]:
            b.hold = (a.hold[1], max(a.hold[1], b.hold[1]))
        b.key_time = min(max(b.key_time, b.hold[0]), b.hold[1])


def raw_targets(gestures: list[Gesture], targets: TongueTargets) -> None:
    """Each gesture's own lip AUs and mask, and its context-free tongue target."""
    for g in gestures:
        if g.role == "rest":
            g.lips = np.zeros(len(AUS))
            g.lip_mask = np.ones(len(AUS), dtype=bool)
            g.tongue = targets.neutral.copy()
            continue
        g.lips = lip_target(g.phoneme, g.part)
        g.lip_mask = specified_aus(g.phoneme)
        g.tongue = None if g.role == "pause" else targets.target(g.phoneme, part=g.part)


# ---------------------------------------------------------------------- look-ahead rules
def _lip_context(gestures: list[Gesture], k: int, col: int) -> float:
    """Forward rule, else backward rule, else rest: the value of AU column ``col`` that
    gesture ``k`` takes from its neighbours (never crossing a rest)."""
    for j in range(k + 1, len(gestures)):
        g = gestures[j]
        if g.role == "rest":
            break
        if g.lip_mask[col] and g.segment != gestures[k].segment:
            return float(g.lips[col])
    for j in range(k - 1, -1, -1):
        g = gestures[j]
        if g.role == "rest":
            break
        if g.lip_mask[col] and g.segment != gestures[k].segment:
            return float(g.lips[col])
    return 0.0


def _tongue_context(gestures: list[Gesture], k: int) -> np.ndarray | None:
    """The vowel target a gesture's tongue looks ahead to (else back to), within a phrase."""
    for step in (1, -1):
        j = k + step
        while 0 <= j < len(gestures) and gestures[j].role != "rest":
            g = gestures[j]
            if g.is_vowel and g.segment != gestures[k].segment and g.tongue is not None:
                return g.tongue
            j += step
    return None


def apply_lookahead_rules(gestures: list[Gesture], targets: TongueTargets, *,
                          relative_rate: float, config: CoarticulationConfig) -> None:
    """Forward/backward coarticulation rules for lips and tongue (in place).

    * Lips: every AU a gesture does not fix takes the value of the next gesture that fixes it
      (look-ahead across a run of deformable consonants: rounding for /u/ starts at the first
      consonant of the cluster); without one before the next rest, the previous one's
      (carry-over); else the rest value.
    * Tongue: a consonant's body moves towards the vowel it looks ahead to (else back to) by
      its deformability, with its contact imposed on top.
    * Fast speech: unstressed vowels move ``fast_vowel_reduction`` of the way towards their
      context (lips: every AU; tongue: the pose only, in pose/form coordinates).
    """
    contexts_lips = [np.array([_lip_context(gestures, k, c) for c in range(len(AUS))])
                     for k in range(len(gestures))]
    contexts_tongue = [_tongue_context(gestures, k) for k in range(len(gestures))]
    fast = relative_rate > config.fast_rate
    r = config.fast_vowel_reduction
    for k, g in enumerate(gestures):
        ctx = contexts_lips[k]
        g.lips = np.where(g.lip_mask, g.lips, ctx)
        if g.role == "consonant" and g.tongue is not None:
            g.tongue = targets.target(g.phoneme, part=g.part, context=contexts_tongue[k])
        if fast and g.is_vowel and g.stress == 0:
            g.lips = (1 - r) * g.lips + r * ctx
            tctx = contexts_tongue[k]
            if g.tongue is not None and tctx is not None:
                t, c = to_pose_form(g.tongue), to_pose_form(tctx)
                t[_POSE_IDX] = (1 - r) * t[_POSE_IDX] + r * c[_POSE_IDX]
                g.tongue = from_pose_form(t)


def apply_prosody(gestures: list[Gesture], *, relative_rate: float, loudness: float,
                  config: CoarticulationConfig, jaw_moves_tongue: bool = True) -> None:
    """Rate cluster, accent and loudness effects (in place).

    * /ɑ/'s mouth stretch (AU 27) belongs to the slow (or loud) cluster only.
    * Accented vowels (primary stress) open the jaw by ``accent_jaw_boost`` (AU 26); the jaw
      carries the tongue, whose attachment drops by ``jaw_tongue_mm`` per unit of that boost
      (unless ``jaw_moves_tongue`` is False: a speaker's vowel poses are measured with their
      own jaw, so the speaker targets keep them).
    * Loudness ``L`` scales AU 26 on vowels by ``L**loudness_jaw_exponent`` and the median
      turning angles a2, a3 of every tongue target by ``L**loudness_curvature_exponent``.
    """
    c27, c26 = AU_INDEX[27], AU_INDEX[26]
    stretch = relative_rate <= config.slow_rate or loudness >= config.loud_threshold
    jaw_gain = loudness ** config.loudness_jaw_exponent
    bend_gain = loudness ** config.loudness_curvature_exponent
    for g in gestures:
        lips = g.lips.copy()
        if g.is_vowel:
            if not stretch:
                lips[c27] = 0.0
            before = lips[c26]
            if g.stress == 1:
                lips[c26] = min(1.0, lips[c26] + config.accent_jaw_boost)
            boost = lips[c26] - before
            lips[c26] = min(1.0, lips[c26] * jaw_gain)
            if g.tongue is not None and boost > 0 and jaw_moves_tongue:
                t = g.tongue.copy()
                t[IDX["y0"]] -= config.jaw_tongue_mm * boost
                g.tongue = t
        g.lips = np.clip(lips, 0.0, 1.0)
        if g.tongue is not None and g.role != "rest" and bend_gain != 1.0:
            t = to_pose_form(g.tongue)  # bend about the chain's centroid, not about the tip
            t[IDX["a2"]] *= bend_gain
            t[IDX["a3"]] *= bend_gain
            g.tongue = from_pose_form(t)


# ---------------------------------------------------------------------- geometric constraints
#: FACS AUs that lower the jaw: AU 26 jaw drop, AU 27 mouth stretch.
JAW_AUS: tuple[int, ...] = (26, 27)

#: FACS AUs that push the lips forward: AU 18 lip pucker, AU 22 lip funneler.
PROTRUSION_AUS: tuple[int, ...] = (18, 22)

#: FACS AU of the labiodental contact (F V): AU 28 lip suck, the lower lip drawn in under the
#: upper teeth.
CONTACT_AU = 28

_TIP_PLACES = frozenset({"dental", "alveolar", "postalveolar"})
# Manners that close an articulator or narrow it to a fricative channel; the approximants and
# /l/ leave it open (and /l/ wants a low jaw for its lateral channels).
_CONSTRICTING = frozenset({"stop", "nasal", "fricative", "affricate"})


def _closing_articulator(phoneme: str) -> str | None:
    """The articulator a consonant closes, or narrows to a fricative channel, with.

    ``"lips"``: the bilabial closures P B M.  ``"tip"``: the tongue tip and blade, T D N, TH DH,
    S Z, SH ZH, CH JH.  ``"body"``: the tongue body, K G NG.  ``None`` for everything else
    (vowels, pauses, F V, L R Y W, HH).
    """
    info = INVENTORY.get(phoneme)
    if info is None or info.kind != "consonant":
        return None
    if phoneme in CLOSURES:
        return "lips"
    if info.manner not in _CONSTRICTING:
        return None
    if info.place in _TIP_PLACES:
        return "tip"
    return "body" if info.place == "velar" else None


def apply_popcorn(gestures: list[Gesture], timeline: Timeline,
                  config: CoarticulationConfig) -> None:
    """Bilabial rule: a vowel between two bilabial closures keeps ``config.popcorn_scale`` of
    its opening AUs (``config.opening_aus``), in place.

    The paper's own example (§7.1): the /ɑ/ of "popcorn" is less open between its two /p/s.
    """
    cols = [AU_INDEX[a] for a in config.opening_aus]
    closures = {i for i, s in enumerate(timeline) if s.phoneme in CLOSURES}
    for g in gestures:
        if g.is_vowel and (g.segment - 1) in closures and (g.segment + 1) in closures:
            lips = g.lips.copy()
            lips[cols] *= config.popcorn_scale
            g.lips = lips


def apply_tongue_closures(gestures: list[Gesture], timeline: Timeline,
                          config: CoarticulationConfig) -> None:
    """Tongue rule: a vowel between two tongue closures keeps less jaw drop (in place).

    Only the jaw AUs (:data:`JAW_AUS`) are scaled: the lips are free to part, but the jaw
    carries the tongue, which must reach its closure again at the vowel's end.

    * Both neighbours tongue tip/blade: ``config.tip_closure_jaw_scale`` ("tot", "sauce").
    * Both tongue body: ``config.body_closure_jaw_scale`` ("kick").
    * Two different articulators among lips, tip and body ("took", "pot"): a weaker
      ``1 - config.mixed_closure_weight * (1 - s)``, ``s`` the larger (weaker) of the two
      articulators' scales, the lips' being ``config.popcorn_scale``.
    * Two bilabials: the bilabial rule (:func:`apply_popcorn`) only.
    """
    jaw = [AU_INDEX[a] for a in JAW_AUS]
    own = {"lips": config.popcorn_scale, "tip": config.tip_closure_jaw_scale,
           "body": config.body_closure_jaw_scale}
    arts = [_closing_articulator(s.phoneme) for s in timeline]
    for g in gestures:
        if not g.is_vowel or not 0 < g.segment < len(arts) - 1:
            continue
        a, b = arts[g.segment - 1], arts[g.segment + 1]
        if a is None or b is None or a == b == "lips":
            continue
        scale = own[a] if a == b else 1.0 - config.mixed_closure_weight * (
            1.0 - max(own[a], own[b]))
        lips = g.lips.copy()
        lips[jaw] *= scale
        g.lips = lips


def apply_labiodental_rounding(gestures: list[Gesture], config: CoarticulationConfig) -> None:
    """Labiodental rule: a lip target holding AU 28 keeps ``config.labiodental_rounding_scale``
    of its protrusion (:data:`PROTRUSION_AUS`), in place.

    AU 28 draws the lower lip in under the upper teeth (the F V contact); AU 18 and 22 push the
    lips forward.  The contact wins, as the F V lip class already decides for their own
    targets, which carry no protrusion.  The two meet in one target when a lip table lets F V
    take rounding from a neighbouring rounded vowel, and when fast speech reduces an unstressed
    rounded vowel towards the F V that follows it (it then takes part of the AU 28).
    """
    c28 = AU_INDEX[CONTACT_AU]
    cols = [AU_INDEX[a] for a in PROTRUSION_AUS]
    for g in gestures:
        if g.lips[c28] > 0 and np.any(g.lips[cols] > 0):
            lips = g.lips.copy()
            lips[cols] *= config.labiodental_rounding_scale
            g.lips = lips


def apply_geometric_constraints(gestures: list[Gesture], timeline: Timeline,
                                config: CoarticulationConfig) -> None:
    """Every geometric constraint of the look-ahead model on the gestures' lip AUs (in place).

    The paper (§7.1) states the principle -- "the intensity of an action is rescaled to take
    into account the geometric relation between successive segments" -- and one example, the
    "popcorn" /ɑ/.  The rules, each with its factor (a value of 1, or a weight of 0, turns it
    off; every number is a proposal):

    1. Bilabial (:func:`apply_popcorn`): a vowel between two P B M keeps ``popcorn_scale`` of
       its opening AUs.  Source: the paper's example.
    2. Tongue (:func:`apply_tongue_closures`): a vowel between two tongue-tip/blade closures or
       fricative constrictions keeps ``tip_closure_jaw_scale`` of its jaw AUs, between two
       velar closures ``body_closure_jaw_scale``, between closures of two different
       articulators a reduction weakened by ``mixed_closure_weight``.  Source: the paper's
       principle applied to the tongue, which the jaw carries; the ordering tip > body from jaw
       heights measured during consonants (coronals highest, velars lowest of the stops: Lee,
       Beckman & Jackson 1994; Jun, Lee, Beckman & de Jong 1991; Tabain 2009).  /l/ is left
       out: its lateral channels want a low jaw (Mooshammer et al. 2003).
    3. Labiodental (:func:`apply_labiodental_rounding`): a target holding the F V contact
       (AU 28) keeps ``labiodental_rounding_scale`` of its protrusion (AU 18, 22).  Source:
       the two actions move the lower lip in opposite directions (FACS definitions).

    Lip rounding across consonant clusters ("strew") is not a constraint here: the look-ahead
    rule (:func:`apply_lookahead_rules`) already spreads it.  Tongue targets are not touched.
    """
    apply_popcorn(gestures, timeline, config)
    apply_tongue_closures(gestures, timeline, config)
    apply_labiodental_rounding(gestures, config)
