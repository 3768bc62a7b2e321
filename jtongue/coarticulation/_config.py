"""Every tunable number of the coarticulation models, in one frozen dataclass.

The paper (Pelachaud, van Overveld & Seah 1994, §4.1, §6, §7) gives the *rules*: look-ahead
forward/backward rules, per-AU contraction and relaxation times, the "popcorn" geometric
constraint, compressibility patterns, rate and loudness effects.  It gives **no numbers** for any
of them, and neither do the sources behind it that could be consulted (see the research note on
coarticulation).  So every value below is a **proposal-grade assumption**: a named,
documented default that a user can change with ``dataclasses.replace(config, name=value)``.  The
few values that come from a published source say so in their description.

Units: seconds for times, millimetres for lengths, radians for angles, AU intensities on a 0..1
scale (FACS A..E ~ 0.2..1.0).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from types import MappingProxyType
from typing import Any

from .._errors import InputError
from ..model import GROUPS
from ._lips import AUS


def _frozen(d: dict) -> Mapping:
    return MappingProxyType(dict(d))


@dataclass(frozen=True)
class ContactSite:
    """Where a consonant's tongue touches (or approaches) the palate or the upper teeth.

    Attributes
    ----------
    surface : {"teeth", "dome"}
        The teeth strip (lingual face) or the palate half-sphere.
    where : float
        On the teeth: fraction of the strip's height from the incisal edge (0) to the gum (1).
        On the dome: sagittal angle in degrees from the anterior direction (+x) about the
        sphere centre, upwards positive (90 = the top of the dome).
    edge : int
        Median edge (0: tip-vl1, 1: vl1-vl2, 2: vl2-vl3) carrying the contact point.
    fraction : float
        Position of the contact point along that edge, 0 = its front end.
    """

    surface: str
    where: float
    edge: int
    fraction: float


_CONTACTS = {
    # place: the articulator and where it goes (proposal; textbook places of articulation)
    "dental": ContactSite("teeth", 0.2, 0, 0.0),        # tip behind the incisal edge
    "alveolar": ContactSite("teeth", 1.0, 0, 0.0),      # tip at the gum line / alveolar ridge
    "postalveolar": ContactSite("dome", 60.0, 0, 0.6),  # blade behind the ridge
    "palatal": ContactSite("dome", 80.0, 1, 0.0),       # front of the dorsum under the hard palate
    "velar": ContactSite("dome", 112.0, 1, 0.7),        # back of the dorsum at the soft palate
    "labiovelar": ContactSite("dome", 115.0, 1, 0.8),   # /w/: dorsum towards the velum
    "R": ContactSite("dome", 68.0, 0, 0.8),             # bunched /r/: blade raised, no contact
}


@dataclass(frozen=True)
class CoarticulationConfig:
    """Parameters of the look-ahead and Cohen-Massaro models (all proposal-grade defaults).

    Timing (both models)
    --------------------
    visual_lead_s : s
        Visual targets precede the acoustic segment centre by this much (published: articulation
        leads the audio by a few tens of ms; the value is a proposal).
    hold_fraction :
        Fraction of a segment's duration, centred on its key time, during which its target is
        held (the apex of each action).
    diphthong_split :
        Diphthongs are split into nucleus and glide at this fraction of their duration
        (published in Rhubarb Lip Sync's animation rules: 60 %).
    rest_pause_s : s
        Pauses at least this long at normal rate (duration x relative rate), and a pause that
        is the first or last segment, are rest positions (neutral tongue, relaxed closed lips)
        and phrase boundaries; shorter pauses are transparent.

    Lips (look-ahead)
    -----------------
    au_contraction_s, au_relaxation_s : {AU: s}
        Time each Action Unit needs to contract (onset) and to relax (offset); relaxation is
        1.5x contraction because mouths open fast and close slowly.
    popcorn_scale :
        Geometric constraint: an open vowel between two bilabial closures keeps this fraction
        of its opening AUs (:attr:`opening_aus`).
    opening_aus :
        AUs that open the mouth (lips part, jaw drop, mouth stretch, lower-lip depressor).
    tip_closure_jaw_scale :
        Geometric constraint: a vowel between two closures or fricative constrictions of the
        tongue tip and blade (T D N TH DH S Z SH ZH CH JH) keeps this fraction of its jaw AUs
        (26 jaw drop, 27 mouth stretch), since the jaw must stay high enough for the tip to
        reach the teeth or the ridge again ("tot").  The jaw is highest for coronals of all
        consonants (Lee, Beckman & Jackson 1994), hence the stronger of the two tongue
        reductions; the value is a proposal.
    body_closure_jaw_scale :
        The same for a vowel between two tongue-body (velar) closures K G NG ("kick").  Weaker:
        the jaw is lowest for velars among the stops, the dorsum being the articulator nearest
        the jaw's hinge (Jun, Lee, Beckman & de Jong 1991; Tabain 2009); the value is a
        proposal.
    mixed_closure_weight :
        A vowel between closures of two different articulators (lips, tip, body: "took",
        "pot") scales its jaw AUs by ``1 - w (1 - s)``, with ``s`` the weaker of the two
        articulators' own scales (the lips': :attr:`popcorn_scale`); 0 turns it off
        (proposal).
    labiodental_rounding_scale :
        A lip target that holds the labiodental contact (AU 28, the lower lip drawn in under
        the upper teeth, as for F V) keeps this fraction of its protrusion (AU 18 lip pucker,
        AU 22 funneler): lips cannot be pushed forward and drawn in at once, and the contact
        is the part that may not yield (proposal).

    Tongue (look-ahead)
    -------------------
    tongue_lead_s : s
        A tongue gesture starts this long before the hold of its target (or earlier, at the
        start of a run of segments without a tongue target: /be/).
    tongue_group_s : {group: s}
        Movement time of each group of shape parameters (:data:`TONGUE_GROUPS`, the groups of
        :data:`jtongue.model.FIELD_INFO`) other than the median chain (laterals, elevations,
        charge, z0).
    tongue_point_s : (4,) s
        Movement time of each median point vl0..vl3 (tip to root): each median segment has its
        own velocity, so the points arrive one after the other, tip first when the times
        increase.  All movement times of a gesture are scaled down together when its window
        is shorter than the longest of them, so the order of arrival is kept.
    tongue_undershoot_tau_s : s
        Time constant of the pose undershoot: a gesture of duration ``T`` s (or less: the time
        since the previous target's hold ended, if shorter) moves its pose (centroid and mean
        direction of the median chain) ``1 - exp(-T / tau)`` of the way to its target; the
        exponential law in the segment's own duration follows Lindblom 1963, the value is a
        proposal.  At 30 ms a vowel of
        normal duration (90-150 ms at the reference rate) covers 95-99 % of the way, at double
        rate (45-75 ms) 78-92 %.  The form (lengths, turning angles) is always reached.
        Speaker targets (:class:`~jtongue.coarticulation.SpeakerTargets`): up to
        ``fast_rate`` a vowel reaches the speaker's pose; at a relative rate ``r`` above it a
        vowel of duration ``T`` covers ``L(T) / L(T r / fast_rate)`` of the way in its
        placement (tip and orientation), ``L(T) = 1 - exp(-T / tau)``: Lindblom's law
        relative to the same vowel at the fast-rate threshold.  At ``tau`` = 30 ms and double
        rate (``r / fast_rate`` = 1.43), vowels of 30-75 ms cover 83-94 % (proposal).

    Speech rate and prosody
    -----------------------
    reference_rate : phones/s
        Normal speech rate; a timeline's rate divided by it is the *relative* rate.
    fast_rate, slow_rate :
        Relative rates above/below which the fast/slow lip clusters apply.
    fast_vowel_reduction :
        In fast speech, unstressed vowels move this fraction of the way towards their context
        (lips: all AUs; tongue: the pose only, so curvature is kept).
    accent_jaw_boost :
        AU 26 (jaw drop) added on vowels with primary stress.
    jaw_tongue_mm : mm
        Downward shift of the tongue attachment per unit of accent jaw boost (the jaw carries
        the tongue).
    loudness_curvature_exponent, loudness_jaw_exponent :
        Loudness ``L`` multiplies the median turning angles a2, a3 by ``L**e_c`` (accentuated
        curvature) and AU 26 on vowels by ``L**e_j``.
    loud_threshold :
        Loudness from which /ɑ/ gets the mouth stretch (AU 27) of the slow cluster.

    Tongue targets (see :mod:`jtongue.coarticulation`)
    ---------------------------------------------------------
    compression_strength :
        1: median lengths follow the §4.1 compression model; 0: keep the lengths of the source
        shape (presets / vowel space); in between: blend.
    vowel_compression_base, vowel_compression_high, vowel_compression_low : (3,)
        Compression of (l1, l2, l3) relative to the neutral tongue for a vowel of height
        ``h``: ``base + high*h + low*(1-h)``.  The middle segment is the most compressed,
        high vowels compress the anterior segment, open vowels the middle and dorsal ones.
    consonant_compression : (3,)
        Compression of consonants (smaller: the tongue extends to reach the palate).
    contact_depth_mm : {manner: mm}
        How far the tongue surface is aimed beyond the contact point (positive: firm contact
        that penetration avoidance flattens; negative: a gap, for fricative channels and
        approximants).
    contacts : {place: ContactSite}
        Contact sites by place (plus ``"R"`` for /r/).
    lateral_lowering_rad : rad
        /l/ lowers the front lateral edges (c4, c5) by this much for lateral airflow.
    tongue_deformability : {place: 0..1}
        How much a consonant's tongue body takes the shape of its vowel context (0: own neutral
        body; 1: the vowel's body), the contact being imposed on top.
    contact_weights : (surface, part, root, angles, tip)
        Weights of the contact solve: the surface through the aimed point (per mm of signed
        distance), the named part of the median under it (per mm), root position (per mm),
        median angles (mm per rad) and, for dorsal contacts, tip position (per mm), each of the
        last three relative to the body reference.

    Cohen-Massaro
    -------------
    cm_alpha_vowel, cm_alpha_consonant, cm_alpha_closure, cm_alpha_rest :
        Dominance magnitudes (closure: the aperture AUs of P B M and F V).
    cm_theta_vowel, cm_theta_consonant : (anticipatory, carry-over) 1/s
        Dominance rates; anticipation reaches further (smaller rate).
    cm_shape : the exponent ``c`` of ``exp(-theta |tau|**c)``.
    cm_tongue_theta_scale : {group: factor}
        Per-group rate factors (larger: narrower dominance, faster segment).
    cm_closure_ramp_s : s
        Width of the raised-cosine edge of the closure constraint (P B M reach closure).
    """

    visual_lead_s: float = 0.02
    hold_fraction: float = 0.3
    diphthong_split: float = 0.6
    rest_pause_s: float = 0.15
    au_contraction_s: Mapping[int, float] = field(default_factory=lambda: _frozen({
        10: 0.10, 12: 0.10, 16: 0.10, 17: 0.10, 18: 0.12, 20: 0.10, 22: 0.12,
        23: 0.08, 24: 0.08, 25: 0.08, 26: 0.15, 27: 0.15, 28: 0.10}))
    au_relaxation_s: Mapping[int, float] = field(default_factory=lambda: _frozen({
        10: 0.15, 12: 0.15, 16: 0.15, 17: 0.15, 18: 0.18, 20: 0.15, 22: 0.18,
        23: 0.12, 24: 0.12, 25: 0.12, 26: 0.22, 27: 0.22, 28: 0.15}))
    popcorn_scale: float = 0.7
    opening_aus: tuple[int, ...] = (16, 25, 26, 27)
    tip_closure_jaw_scale: float = 0.8
    body_closure_jaw_scale: float = 0.9
    mixed_closure_weight: float = 0.5
    labiodental_rounding_scale: float = 0.5
    tongue_lead_s: float = 0.15
    tongue_group_s: Mapping[str, float] = field(default_factory=lambda: _frozen({
        "position": 0.10, "orientation": 0.12, "anterior": 0.07, "middle": 0.10,
        "dorsal": 0.13, "charge": 0.10}))
    tongue_point_s: tuple[float, float, float, float] = (0.07, 0.09, 0.11, 0.13)
    tongue_undershoot_tau_s: float = 0.03
    reference_rate: float = 11.0
    fast_rate: float = 1.4
    slow_rate: float = 0.75
    fast_vowel_reduction: float = 0.5
    accent_jaw_boost: float = 0.15
    jaw_tongue_mm: float = 8.0
    loudness_curvature_exponent: float = 0.3
    loudness_jaw_exponent: float = 0.5
    loud_threshold: float = 1.3
    compression_strength: float = 1.0
    vowel_compression_base: tuple[float, float, float] = (0.02, 0.12, 0.02)
    vowel_compression_high: tuple[float, float, float] = (0.08, 0.0, 0.0)
    vowel_compression_low: tuple[float, float, float] = (0.0, 0.06, 0.06)
    consonant_compression: tuple[float, float, float] = (0.0, 0.04, 0.0)
    contact_depth_mm: Mapping[str, float] = field(default_factory=lambda: _frozen({
        "stop": 1.0, "nasal": 1.0, "affricate": 1.0, "lateral": 1.0, "fricative": -0.5,
        "approximant": -3.0}))
    contacts: Mapping[str, ContactSite] = field(default_factory=lambda: _frozen(_CONTACTS))
    lateral_lowering_rad: float = 0.35
    tongue_deformability: Mapping[str, float] = field(default_factory=lambda: _frozen({
        "dental": 0.6, "alveolar": 0.6, "postalveolar": 0.4, "palatal": 0.3, "velar": 0.8,
        "labiovelar": 0.5, "R": 0.4}))
    contact_weights: tuple[float, float, float, float, float] = (30.0, 2.0, 3.0, 4.0, 1.5)
    cm_alpha_vowel: float = 1.0
    cm_alpha_consonant: float = 1.0
    cm_alpha_closure: float = 5.0
    cm_alpha_rest: float = 1.0
    cm_theta_vowel: tuple[float, float] = (8.0, 12.0)
    cm_theta_consonant: tuple[float, float] = (25.0, 35.0)
    cm_shape: float = 1.0
    cm_tongue_theta_scale: Mapping[str, float] = field(default_factory=lambda: _frozen({
        "position": 1.0, "orientation": 1.0, "anterior": 1.4, "middle": 1.0, "dorsal": 0.8,
        "charge": 1.0}))
    cm_closure_ramp_s: float = 0.04

    def __post_init__(self) -> None:
        for name in ("visual_lead_s", "rest_pause_s", "tongue_lead_s", "reference_rate",
                     "jaw_tongue_mm", "cm_closure_ramp_s", "tongue_undershoot_tau_s"):
            _check(name, getattr(self, name), lo=0.0,
                   strict=name in ("reference_rate", "tongue_undershoot_tau_s"))
        for name in ("hold_fraction", "diphthong_split", "popcorn_scale",
                     "fast_vowel_reduction", "compression_strength"):
            _check(name, getattr(self, name), lo=0.0, hi=1.0)
        if not 0 < self.hold_fraction < 1:
            raise InputError(f"CoarticulationConfig.hold_fraction must be in (0, 1), got "
                             f"{self.hold_fraction}")
        for name, keys, what in (("au_contraction_s", AUS, "AU(s)"),
                                 ("au_relaxation_s", AUS, "AU(s)"),
                                 ("tongue_group_s", GROUPS, "group(s)"),
                                 ("cm_tongue_theta_scale", GROUPS, "group(s)")):
            table = getattr(self, name)
            missing = sorted(set(keys) - set(table))
            if missing:
                raise InputError(f"CoarticulationConfig.{name} lacks {what} {missing}")
            for key, v in table.items():
                _check(f"{name}[{key}]", v, lo=0.0, strict=True)
        if len(self.tongue_point_s) != 4:
            raise InputError("CoarticulationConfig.tongue_point_s must hold 4 times (vl0..vl3), "
                             f"got {self.tongue_point_s!r}")
        for i, v in enumerate(self.tongue_point_s):
            _check(f"tongue_point_s[{i}]", v, lo=0.0, strict=True)
        for name in ("tip_closure_jaw_scale", "body_closure_jaw_scale", "mixed_closure_weight",
                     "labiodental_rounding_scale"):
            _check(name, getattr(self, name), lo=0.0, hi=1.0)
        if self.slow_rate >= self.fast_rate:
            raise InputError("CoarticulationConfig.slow_rate must be below fast_rate")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict of every parameter."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, Mapping):
                v = {str(a): (asdict(b) if isinstance(b, ContactSite) else b)
                     for a, b in v.items()}
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out


def _check(name: str, value: float, *, lo: float | None = None, hi: float | None = None,
           strict: bool = False) -> None:
    ok = isinstance(value, int | float) and value == value
    if ok and lo is not None:
        ok = value > lo if strict else value >= lo
    if ok and hi is not None:
        ok = value <= hi
    if not ok:
        bound = f"{'>' if strict else '>='} {lo}" + (f" and <= {hi}" if hi is not None else "")
        raise InputError(f"CoarticulationConfig.{name} must be {bound}, got {value!r}")
