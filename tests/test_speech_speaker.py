"""Speech animation that stays one tongue of one speaker: key-frames from the speaker's poses,
kept volume, kept contact, lengths between their key-frame values, timing both ways."""

from __future__ import annotations

import numpy as np
import pytest

import jtongue
from jtongue import presets
from jtongue.animation import animate
from jtongue.coarticulation import (
    AU_INDEX,
    CoarticulationConfig,
    SpeakerTargets,
    coarticulate,
    lookahead_plan,
)
from jtongue.geometry import dorsal_outline
from jtongue.geometry._outline import nearest_on_polyline
from jtongue.model import ShapeParams
from jtongue.speaker import CONSONANT_PLACES, place_points
from jtongue.speaker._constriction import midsagittal_excess
from jtongue.speech import Timeline, from_text

TEXT = "popcorn, strew, construe"
STOPS = ("T", "D", "N", "L", "K", "G", "NG", "CH", "JH")


def timeline(spec: str) -> Timeline:
    return Timeline.from_durations([(s.split(":")[0], float(s.split(":")[1]))
                                    for s in spec.split()])


@pytest.fixture(scope="module")
def anim():
    tl = from_text(TEXT, backend="cmudict").timeline
    return animate(coarticulate(tl, fps=30.0))


@pytest.fixture(scope="module")
def frames(anim):
    return list(anim.frames(workers=2))


def _section(vector) -> np.ndarray:
    return dorsal_outline(ShapeParams.from_vector(np.asarray(vector, dtype=float)))


def _section_distance(a, b) -> float:
    """Largest distance (mm) of section ``a``'s points from section ``b``."""
    return float(np.max(nearest_on_polyline(a, b)[0]))


def test_vowel_holds_are_the_speakers_poses(anim):
    speaker = presets.speaker()
    checked = 0
    for kf in anim.tracks.keyframes:
        if kf.tongue_target is None or not jtongue.speech.INVENTORY[kf.phoneme].is_vowel:
            continue
        got = _section(anim.params_at([kf.time])[0])
        # an anchor vowel is the speaker's pose; any other one its vowel-space target
        want = (_section(speaker.params(kf.phoneme).as_vector()) if kf.phoneme in speaker
                else _section(kf.tongue_target))
        assert _section_distance(got, want) <= 0.3, kf.phoneme
        checked += 1
    assert checked >= 4


def test_every_frame_keeps_the_speakers_volume(anim, frames):
    volume = anim.tracks.info["speaker"]["volume_mm3"]
    v = np.array([f.mesh.volume for f in frames]) / volume
    assert np.all(np.abs(v - 1.0) <= 0.02), (v.min(), v.max())
    assert v.max() - v.min() <= 0.04
    # pass 2 flattens a few points of a contact, not the tongue
    projected = np.array([f.projected_vertices for f in frames])
    assert np.median(projected) <= 10
    assert projected.max() < 0.02 * min(len(f.mesh.vertices) for f in frames)


def test_stops_and_laterals_touch_their_place_at_their_holds_after_both_passes(anim, frames):
    palate = anim.palate
    checked = 0
    for kf in anim.tracks.keyframes:
        if kf.phoneme not in STOPS:
            continue
        place, _ = CONSONANT_PLACES[kf.phoneme]
        section = _section(anim.params_at([kf.time])[0])
        gap = float(np.min(nearest_on_polyline(place_points(palate, place), section)[0]))
        assert gap <= 0.3, (kf.phoneme, gap)
        assert float(np.max(midsagittal_excess(palate, section))) <= 0.3, kf.phoneme
        # after pass 2 nothing is outside the palate
        k = int(np.argmin(np.abs(anim.times - kf.time)))
        assert float(np.max(np.asarray(palate.excess(frames[k].mesh.vertices)))) <= 0.3
        checked += 1
    assert checked >= 5


def test_fricatives_keep_their_channel(anim):
    for kf in anim.tracks.keyframes:
        if kf.phoneme not in ("S", "Z", "SH", "ZH", "TH", "DH"):
            continue
        place, gap = CONSONANT_PLACES[kf.phoneme]
        section = _section(anim.params_at([kf.time])[0])
        got = float(np.min(nearest_on_polyline(place_points(anim.palate, place), section)[0]))
        assert abs(got - gap) <= 0.3, (kf.phoneme, got)


def test_median_lengths_stay_between_their_key_frame_values(anim):
    keys = [kf for kf in anim.tracks.keyframes if kf.tongue_target is not None]
    lengths = anim.params[:, 3:6]
    for a, b in zip(keys[:-1], keys[1:], strict=True):
        inside = (anim.times > a.time) & (anim.times < b.time)
        if not inside.any():
            continue
        ends = np.stack([a.params[3:6], b.params[3:6]])
        assert np.all(lengths[inside] >= ends.min(axis=0) - 1e-9), (a.phoneme, b.phoneme)
        assert np.all(lengths[inside] <= ends.max(axis=0) + 1e-9), (a.phoneme, b.phoneme)
    total = lengths.sum(axis=1)
    key_total = np.array([k.params[3:6].sum() for k in keys])
    assert total.min() >= key_total.min() - 1e-9 and total.max() <= key_total.max() + 1e-9


def test_the_tongue_for_e_starts_with_b():
    tl = timeline("PAU:0.3 B:0.08 EY1:0.2 PAU:0.3")
    plan = lookahead_plan(tl)
    b_start = tl[1].start
    t = np.arange(0.0, tl.duration, 0.0005)
    v, _ = plan.evaluate(t)
    moved = np.flatnonzero(np.abs(v - v[0]).max(axis=1) > 1e-6)
    assert abs(t[moved[0]] - b_start) <= 0.005


@pytest.mark.parametrize("word, cluster", [("strew", ("S", "T", "R")),
                                           ("construe", ("N", "S", "T", "R"))])
def test_rounding_for_u_starts_with_the_first_consonant_of_its_cluster(word, cluster):
    """Look-ahead window: the rounding (AU 18) of /u/ starts rising within the contraction
    time before the hold of the cluster's first consonant, and is present (half way up)
    by the last consonant's hold."""
    tl = from_text(word, backend="cmudict").timeline
    plan = lookahead_plan(tl)
    cfg = plan.config
    first = [g for g in plan.gestures if g.phoneme == cluster[0]][-1]
    last = [g for g in plan.gestures if g.phoneme == cluster[-1]][-1]
    t = np.arange(0.0, tl.duration, 0.001)
    au18 = plan.evaluate(t)[1][:, AU_INDEX[18]]
    onset = t[np.flatnonzero(au18 > 1e-3)[0]]
    assert first.hold[0] - cfg.au_contraction_s[18] - 0.002 <= onset <= first.hold[0]
    target = [g for g in plan.gestures if g.phoneme == "UW"][-1].lips[AU_INDEX[18]]
    assert plan.evaluate([last.hold[0]])[1][0, AU_INDEX[18]] >= 0.5 * target


def test_relaxation_carries_over_into_the_next_segment():
    # /u/ of 100 ms before /i/: the rounding peaks within /u/, not before it
    tl = timeline("PAU:0.3 UW1:0.1 IY1:0.2 PAU:0.3")
    plan = lookahead_plan(tl)
    t = np.arange(0.0, tl.duration, 0.001)
    au18 = plan.evaluate(t)[1][:, AU_INDEX[18]]
    peak = t[int(np.argmax(au18))]
    assert tl[1].start <= peak <= tl[1].end
    # T AA T with a 150 ms vowel: the jaw is (nearly) open at the vowel's key time
    tl = timeline("PAU:0.3 T:0.08 AA1:0.15 T:0.08 PAU:0.3")
    plan = lookahead_plan(tl)
    aa = [g for g in plan.gestures if g.phoneme == "AA"][0]
    jaw = plan.evaluate([aa.key_time])[1][0, AU_INDEX[26]]
    assert jaw >= 0.9 * aa.lips[AU_INDEX[26]]


def test_a_speaker_from_a_file_drives_the_animation(tmp_path):
    path = tmp_path / "s.json"
    presets.speaker().save(path)
    speaker = jtongue.Speaker.load(path)
    tl = timeline("PAU:0.2 T:0.08 IY1:0.15 PAU:0.2")
    a = animate(tl, speaker=speaker, fps=20.0)
    assert a.tracks.info["speaker"]["name"] == speaker.name
    assert a.info["volume_mode"] == "widths"
    iy = [kf for kf in a.tracks.keyframes if kf.phoneme == "IY"][0]
    got = _section(a.params_at([iy.time])[0])
    assert _section_distance(got, _section(speaker.params("IY").as_vector())) <= 0.3


def test_speaker_targets_need_vowels():
    speaker = presets.speaker()
    few = jtongue.Speaker(speaker.anatomy, {"IY": speaker.pose("IY")}, name="one vowel")
    with pytest.raises(jtongue.InputError, match="vowel poses"):
        SpeakerTargets(few, config=CoarticulationConfig())


def test_shrinkwrap_frames(anim):
    a = animate(anim.tracks, mesher="shrinkwrap")
    f = a.frame(10)
    assert f.mesh.info["method"] == "shrinkwrap"
    assert f.mesh.is_watertight
    assert abs(f.mesh.volume / anim.tracks.info["speaker"]["volume_mm3"] - 1.0) <= 0.05
    with pytest.raises(jtongue.InputError, match="mesher"):
        animate(anim.tracks, mesher="voxels")


def test_speech_cli_reads_an_htk_label_file_with_a_speaker(tmp_path, capsys):
    from jtongue.cli import main

    speaker = tmp_path / "speaker.json"
    presets.speaker().save(speaker)
    lab = tmp_path / "utt.lab"
    rows = [("sil", 0.0, 0.2), ("t", 0.2, 0.28), ("iy", 0.28, 0.45), ("sil", 0.45, 0.6)]
    lab.write_text("".join(f"{round(a * 1e7)} {round(b * 1e7)} {p}\n" for p, a, b in rows))
    out = tmp_path / "tracks.json"
    assert main(["speech", "--phonemes", str(lab), "--speaker", str(speaker),
                 "--out", str(out), "--fps", "20"]) == 0
    tracks = jtongue.coarticulation.Tracks.from_json(out)
    assert tracks.duration == pytest.approx(0.6)
    assert tracks.info["speaker"]["name"] == presets.speaker().name
    # a speaker file that is not one: one message, exit 2, nothing written
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    out2 = tmp_path / "t2.json"
    assert main(["speech", "--phonemes", str(lab), "--speaker", str(bad),
                 "--out", str(out2)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.json" in err
    assert not out2.exists()


def test_another_sentence_keeps_its_vowels_and_contacts():
    """A sentence at about the reference rate (relative rate 1.03): its vowel holds are its
    targets and its stops touch their places, as for the utterance above."""
    tl = from_text("The tongue moves quickly between the teeth and the palate, then it rests.",
                   backend="cmudict").timeline
    a = animate(coarticulate(tl, fps=30.0))
    stops = 0
    for kf in a.tracks.keyframes:
        if kf.tongue_target is None:
            continue
        section = _section(a.params_at([kf.time])[0])
        if jtongue.speech.INVENTORY[kf.phoneme].is_vowel:
            assert _section_distance(section, _section(kf.tongue_target)) <= 0.3, kf.phoneme
        elif kf.phoneme in STOPS:
            pts = place_points(a.palate, CONSONANT_PLACES[kf.phoneme][0])
            assert float(np.min(nearest_on_polyline(pts, section)[0])) <= 0.3, kf.phoneme
            assert float(np.max(midsagittal_excess(a.palate, section))) <= 0.3, kf.phoneme
            stops += 1
    assert stops >= 10
