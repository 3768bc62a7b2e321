"""Geometric constraints of the look-ahead model (paper §7.1), measured on the gestures.

Every rule is compared with the same gestures with the rule switched off through its own
config value (a scale of 1, a weight of 0); the rest of the pipeline is the one ``plan`` runs
(look-ahead rules, prosody), so the numbers are those the tracks are built from.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jtongue.coarticulation import (
    AU_INDEX,
    SHAPE_AUS,
    CoarticulationConfig,
    apply_geometric_constraints,
    apply_lookahead_rules,
    apply_popcorn,
    apply_prosody,
    default_targets,
    lookahead_plan,
    make_gestures,
    raw_targets,
)
from jtongue.speech import INVENTORY, Timeline, from_text

A = AU_INDEX
JAW = [A[26], A[27]]
PROTRUSION = [A[18], A[22]]
DEFAULT = CoarticulationConfig()
#: Every geometric rule switched off through its own value.
OFF = dataclasses.replace(DEFAULT, popcorn_scale=1.0, tip_closure_jaw_scale=1.0,
                          body_closure_jaw_scale=1.0, mixed_closure_weight=0.0,
                          labiodental_rounding_scale=1.0)


@pytest.fixture(scope="module")
def targets():
    return default_targets()


def timeline(phonemes: str) -> Timeline:
    """``"T AA1 T"`` -> pause, the phonemes (consonants 70 ms, vowels 150 ms), pause."""
    def duration(p: str) -> float:
        return 0.15 if INVENTORY[p.rstrip("012")].is_vowel else 0.07
    return Timeline.from_durations([("PAU", 0.3)] + [(p, duration(p)) for p in phonemes.split()]
                                   + [("PAU", 0.3)])


def gestures(tl: Timeline, targets, config: CoarticulationConfig | None = None, *,
             rate: float = 1.0, constrained: bool = True, free_labiodentals: bool = False):
    """The look-ahead front end of ``plan``: gestures, raw targets, look-ahead rules, prosody,
    then (``constrained``) the geometric constraints under ``config``.

    ``free_labiodentals``: a lip table in which F V take their rounding from the context, as
    the tongue consonants do, instead of holding their own.
    """
    config = config or DEFAULT
    gs = make_gestures(tl, config, relative_rate=rate)
    raw_targets(gs, targets)
    if free_labiodentals:
        for g in gs:
            if g.phoneme in ("F", "V"):
                g.lip_mask = g.lip_mask.copy()
                g.lip_mask[[A[au] for au in SHAPE_AUS]] = False
    apply_lookahead_rules(gs, targets, relative_rate=rate, config=config)
    apply_prosody(gs, relative_rate=rate, loudness=1.0, config=config)
    if constrained:
        apply_geometric_constraints(gs, tl, config)
    return gs


def vowels(gs):
    return [g for g in gs if g.is_vowel]


def lips(gs) -> np.ndarray:
    return np.stack([g.lips for g in gs])


# ---------------------------------------------------------------------- switched off
def test_switched_off_rules_leave_every_gesture_as_the_lookahead_rules_made_it(targets):
    tl = from_text("popcorn, tot, kick, took, sauce, food, to five, the tongue moves quickly "
                   "between teeth and palate", backend="cmudict").timeline
    for rate in (0.6, 1.0, 2.0):  # slow (AU 27), normal, fast (reduced vowels)
        free = gestures(tl, targets, OFF, rate=rate, constrained=False)
        off = gestures(tl, targets, OFF, rate=rate)
        np.testing.assert_array_equal(lips(off), lips(free))
        on = gestures(tl, targets, DEFAULT, rate=rate)
        assert np.abs(lips(on) - lips(free)).max() > 0.05  # the same words, rules on
        for a, b in zip(on, free, strict=True):  # tongue targets are never touched
            assert (a.tongue is None) == (b.tongue is None)
            if a.tongue is not None:
                np.testing.assert_array_equal(a.tongue, b.tongue)


# ---------------------------------------------------------------------- 1. bilabial
def test_bilabial_rule_scales_the_opening_aus_of_a_vowel_between_two_closures(targets):
    tl = timeline("P AA1 P")
    on, off = gestures(tl, targets), gestures(tl, targets, OFF)
    opening = [A[au] for au in DEFAULT.opening_aus]
    (v_on,), (v_off,) = vowels(on), vowels(off)
    assert v_off.lips[A[26]] > 0.5
    np.testing.assert_allclose(v_on.lips[opening], DEFAULT.popcorn_scale * v_off.lips[opening])
    others = np.setdiff1d(np.arange(v_on.lips.size), opening)
    np.testing.assert_array_equal(v_on.lips[others], v_off.lips[others])
    np.testing.assert_array_equal(lips([g for g in on if not g.is_vowel]),
                                  lips([g for g in off if not g.is_vowel]))
    # the tongue rule does not stack on the bilabial one: apply_popcorn alone gives the same
    alone = gestures(tl, targets, constrained=False)
    apply_popcorn(alone, tl, DEFAULT)
    np.testing.assert_array_equal(lips(on), lips(alone))


# ---------------------------------------------------------------------- 1. tongue tip / body
@pytest.mark.parametrize("phonemes,factor", [
    ("T AA1 T", "tip_closure_jaw_scale"),
    ("D AE1 N", "tip_closure_jaw_scale"),
    ("TH AA1 DH", "tip_closure_jaw_scale"),
    ("S AO1 S", "tip_closure_jaw_scale"),
    ("SH AA1 CH", "tip_closure_jaw_scale"),
    ("K IH1 K", "body_closure_jaw_scale"),
    ("G AA1 NG", "body_closure_jaw_scale"),
])
def test_vowel_between_two_closures_of_one_tongue_articulator_keeps_less_jaw(
        targets, phonemes, factor):
    tl = timeline(phonemes)
    for rate in (0.6, 1.0):  # at the slow rate /ɑ/ also has the mouth stretch AU 27
        on = gestures(tl, targets, rate=rate)
        off = gestures(tl, targets, dataclasses.replace(DEFAULT, **{factor: 1.0}), rate=rate)
        (v_on,), (v_off,) = vowels(on), vowels(off)
        assert v_on.lips[A[26]] < v_off.lips[A[26]]
        np.testing.assert_allclose(v_on.lips[JAW], getattr(DEFAULT, factor) * v_off.lips[JAW])
        others = np.setdiff1d(np.arange(v_on.lips.size), JAW)  # lips part, rounding: kept
        np.testing.assert_array_equal(v_on.lips[others], v_off.lips[others])
        np.testing.assert_array_equal(lips([g for g in on if not g.is_vowel]),
                                      lips([g for g in off if not g.is_vowel]))
    slow = vowels(gestures(tl, targets, OFF, rate=0.6))[0]
    if phonemes.split()[1] == "AA1":
        assert slow.lips[A[27]] > 0  # the AU 27 case was exercised


def test_tongue_tip_keeps_the_jaw_higher_than_the_tongue_body(targets):
    """Coronals need the highest jaw, velars the lowest of the stops (the factors' order)."""
    jaw = {c: vowels(gestures(timeline(f"{c} AA1 {c}"), targets))[0].lips[A[26]]
           for c in ("T", "K")}
    free = vowels(gestures(timeline("T AA1 T"), targets, OFF))[0].lips[A[26]]
    assert jaw["T"] < jaw["K"] < free


def test_a_diphthong_between_two_tip_closures_keeps_less_jaw_in_both_parts(targets):
    tl = timeline("T AY1 T")
    on, off = vowels(gestures(tl, targets)), vowels(gestures(tl, targets, OFF))
    assert [g.part for g in on] == ["nucleus", "glide"]
    for g_on, g_off in zip(on, off, strict=True):
        assert g_on.lips[A[26]] == pytest.approx(DEFAULT.tip_closure_jaw_scale
                                                 * g_off.lips[A[26]])


@pytest.mark.parametrize("phonemes", ["T AA1 K", "K AA1 T", "T UH1 K", "P AA1 T", "K AA1 B"])
def test_mixed_articulators_reduce_the_jaw_less_than_either_articulator_alone(
        targets, phonemes):
    tl = timeline(phonemes)
    a, b = phonemes.split()[0], phonemes.split()[2]
    v_on = vowels(gestures(tl, targets))[0]
    v_off = vowels(gestures(tl, targets, dataclasses.replace(DEFAULT, mixed_closure_weight=0.0)))[0]
    ratio = v_on.lips[A[26]] / v_off.lips[A[26]]
    # the same vowel between two closures of either articulator alone
    same = [vowels(gestures(timeline(f"{c} {phonemes.split()[1]} {c}"), targets))[0].lips[A[26]]
            / vowels(gestures(timeline(f"{c} {phonemes.split()[1]} {c}"), targets, OFF))[0]
            .lips[A[26]] for c in (a, b)]
    assert max(same) < ratio < 1.0
    np.testing.assert_array_equal(np.delete(v_on.lips, JAW), np.delete(v_off.lips, JAW))


@pytest.mark.parametrize("phonemes", [
    "L AA1 L",    # lateral: wants a low jaw
    "R AA1 R", "Y AA1 Y", "W AA1 W", "HH AA1 HH",  # approximants, glottal: no closure
    "F AA1 V",    # labiodental: not a closure
    "T AA1", "AA1 K", "T AA1 HH K",  # one side only, or not adjacent
])
def test_no_constraint_without_two_adjacent_closures(targets, phonemes):
    tl = timeline(phonemes)
    np.testing.assert_array_equal(lips(gestures(tl, targets)),
                                  lips(gestures(tl, targets, constrained=False)))


def test_words_tot_kick_and_popcorn(targets):
    def vowel_lips(word, config):
        return [g.lips for g in vowels(gestures(from_text(word, backend="cmudict").timeline,
                                                targets, config))]
    for word in ("tot", "kick"):
        (on,), (off,) = vowel_lips(word, DEFAULT), vowel_lips(word, OFF)
        assert on[A[26]] < off[A[26]] and on[A[25]] == off[A[25]]
    (aa_on, ao_on), (aa_off, ao_off) = vowel_lips("popcorn", DEFAULT), vowel_lips("popcorn", OFF)
    assert aa_on[A[25]] < aa_off[A[25]] and aa_on[A[26]] < aa_off[A[26]]  # P_P
    np.testing.assert_array_equal(ao_on, ao_off)  # K_R: /r/ closes nothing


# ---------------------------------------------------------------------- 3. rounding spread
@pytest.mark.parametrize("word,cluster", [("strew", ["S", "T", "R"]),
                                          ("construe", ["N", "S", "T", "R"])])
def test_rounding_spread_over_the_cluster_comes_from_lookahead_not_from_a_constraint(
        targets, word, cluster):
    tl = from_text(word, backend="cmudict").timeline
    on, free = gestures(tl, targets), gestures(tl, targets, constrained=False)
    # no geometric rule touches protrusion here (nothing closes with the lips or sucks them)
    np.testing.assert_array_equal(lips(on)[:, PROTRUSION], lips(free)[:, PROTRUSION])
    uw = next(g for g in on if g.phoneme == "UW")
    before = [g for g in on if g.end <= uw.start and g.role != "rest"]
    assert [g.phoneme for g in before[-len(cluster):]] == cluster
    for g in before[-len(cluster):]:  # rounding from the first consonant of the cluster on
        np.testing.assert_array_equal(g.lips[PROTRUSION], uw.lips[PROTRUSION])
        assert g.lips[A[18]] > 0.5
    for g in before[:-len(cluster)]:  # "con": unrounded
        assert g.lips[A[18]] == 0.0
    plan = lookahead_plan(tl)
    first = [g for g in plan.gestures if g.phoneme == cluster[0]][-1]
    _, aus = plan.evaluate([first.key_time])
    assert aus[0, A[18]] >= 0.95 * uw.lips[A[18]]


# ---------------------------------------------------------------------- 4. labiodental
def test_fast_reduced_rounded_vowel_before_f_keeps_less_protrusion(targets):
    tl = timeline("T UW0 F AY1")
    on = gestures(tl, targets, rate=2.0)
    off = gestures(tl, targets, dataclasses.replace(DEFAULT, labiodental_rounding_scale=1.0),
                   rate=2.0)
    (uw_on, *_), (uw_off, *_) = vowels(on), vowels(off)
    assert uw_off.lips[A[28]] > 0 and uw_off.lips[A[18]] > 0  # both in one target
    np.testing.assert_allclose(uw_on.lips[PROTRUSION],
                               DEFAULT.labiodental_rounding_scale * uw_off.lips[PROTRUSION])
    assert uw_on.lips[A[28]] == uw_off.lips[A[28]]  # the contact does not yield
    f_on, f_off = (next(g for g in gs if g.phoneme == "F") for gs in (on, off))
    np.testing.assert_array_equal(f_on.lips, f_off.lips)


@pytest.mark.parametrize("phonemes", ["F UW1", "V OW1", "UW1 F", "HH UW1 V"])
def test_labiodental_taking_rounding_from_its_vowel_keeps_less_of_it(targets, phonemes):
    tl = timeline(phonemes)
    on = gestures(tl, targets, free_labiodentals=True)
    off = gestures(tl, targets, dataclasses.replace(DEFAULT, labiodental_rounding_scale=1.0),
                   free_labiodentals=True)
    fv_on, fv_off = (next(g for g in gs if g.phoneme in ("F", "V")) for gs in (on, off))
    vowel = vowels(off)[0]
    np.testing.assert_array_equal(fv_off.lips[PROTRUSION], vowel.lips[PROTRUSION])
    np.testing.assert_allclose(fv_on.lips[PROTRUSION],
                               DEFAULT.labiodental_rounding_scale * fv_off.lips[PROTRUSION])
    assert fv_on.lips[A[28]] == fv_off.lips[A[28]] > 0
    np.testing.assert_array_equal(vowels(on)[0].lips, vowel.lips)  # the vowel keeps its pucker


@pytest.mark.parametrize("phonemes", ["F UW1", "UW1 F", "V OW1 T", "F HH UW1"])
def test_default_lip_table_never_puts_rounding_into_a_labiodental(targets, phonemes):
    """F V hold their own shape (no protrusion) and stressed vowels no AU 28: no conflict."""
    tl = timeline(phonemes)
    np.testing.assert_array_equal(lips(gestures(tl, targets)),
                                  lips(gestures(tl, targets, constrained=False)))


# ---------------------------------------------------------------------- config
@pytest.mark.parametrize("name", ["tip_closure_jaw_scale", "body_closure_jaw_scale",
                                  "mixed_closure_weight", "labiodental_rounding_scale"])
@pytest.mark.parametrize("value", [-0.1, 1.5, float("nan")])
def test_config_rejects_factors_outside_zero_one(name, value):
    with pytest.raises(ValueError, match=f"CoarticulationConfig.{name} must be"):
        CoarticulationConfig(**{name: value})
