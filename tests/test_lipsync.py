"""Lip-sync outputs: lip geometry from AUs, Rhubarb mouth cues (TSV/JSON), Oculus visemes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from jtongue.animation import (
    SHAPES,
    VISEMES,
    MouthCue,
    _lipsync as lipsync,
    lip_shape,
    mouth_cues,
    read_mouth_cues,
    rhubarb_json,
    rhubarb_tsv,
    viseme_weights,
    write_mouth_cues,
)
from jtongue.coarticulation import coarticulate
from jtongue.speech import Timeline


def _cues(rows, **kw) -> list[MouthCue]:
    return mouth_cues(coarticulate(Timeline.from_durations(rows), fps=100), **kw)


def _shape_at(cues, t) -> str:
    return next(c.shape for c in cues if c.start <= t < c.end)


# ---------------------------------------------------------------------- lip geometry
def test_lips_part_only_with_au25_and_the_jaw_sets_the_gap():
    assert lip_shape({24: 1.0, 26: 0.5}).opening == 0.0  # pressed lips stay shut
    gaps = [lip_shape({25: 1.0, 26: j}).opening for j in (0.0, 0.3, 0.6, 0.9)]
    assert gaps[0] > 0 and np.all(np.diff(gaps) > 0)
    assert lip_shape({25: 1.0, 26: 0.5}).jaw_drop == pytest.approx(9.0)


def test_rounding_narrows_and_protrudes_spreading_widens():
    rest = lip_shape({})
    round_ = lip_shape({18: 1.0, 22: 0.5})
    spread = lip_shape({20: 1.0, 12: 0.5})
    assert round_.rounding == 1.0 and round_.protrusion > 5.0
    assert round_.half_width < 0.8 * rest.half_width < spread.half_width
    assert round_.inner_half_width < 0.5 * round_.half_width


def test_lip_outline_polygons_enclose_the_opening():
    shape = lip_shape({25: 1.0, 26: 0.6})
    out = lipsync.lip_outline(shape)
    up, low, hole = out["upper"], out["lower"], out["opening"]
    assert up[:, 1].min() >= shape.lower_y - 1e-9 and low[:, 1].max() <= shape.upper_y + 1e-9
    assert hole[:, 1].max() == pytest.approx(shape.upper_y)
    assert hole[:, 1].min() == pytest.approx(shape.lower_y)
    assert np.abs(hole[:, 0]).max() == pytest.approx(shape.half_width)


# ---------------------------------------------------------------------- Rhubarb cues
def test_rhubarb_tsv_parses_and_has_an_entry_at_zero(tmp_path):
    cues = _cues([("PAU", 0.2), ("HH", 0.08), ("EH", 0.12), ("L", 0.1), ("OW", 0.25),
                  ("PAU", 0.3)])
    path = write_mouth_cues(tmp_path / "m.tsv", cues)
    lines = path.read_text().splitlines()
    assert lines[0] == "0.00\tX"
    assert lines[-1] == f"{cues[-1].end:.2f}\tX" and cues[-1].end == pytest.approx(1.05)
    back = read_mouth_cues(path)
    assert [(c.start, c.shape) for c in back] == [(c.start, c.shape) for c in cues]
    assert all(c.shape in SHAPES for c in back)
    assert all(a.end == b.start for a, b in zip(back[:-1], back[1:], strict=True))
    assert all(a.shape != b.shape for a, b in zip(back[:-1], back[1:], strict=True))


def test_rhubarb_json_has_rhubarbs_layout(tmp_path):
    cues = _cues([("PAU", 0.15), ("M", 0.1), ("AA", 0.2), ("PAU", 0.2)])
    text = rhubarb_json(cues, sound_file="talk.wav")
    doc = json.loads(text)
    assert doc["metadata"] == {"soundFile": "talk.wav", "duration": 0.65}
    assert doc["mouthCues"][0] == {"start": 0.0, "end": 0.15, "value": "X"}
    assert '"start": 0.00, "end": 0.15' in text  # two decimals, as Rhubarb writes them
    path = write_mouth_cues(tmp_path / "m.json", cues)
    assert [c.shape for c in read_mouth_cues(path)] == [c.shape for c in cues]


def test_bilabial_closes_the_mouth_before_its_release():
    cues = _cues([("PAU", 0.2), ("P", 0.08), ("AA", 0.25), ("PAU", 0.3)])
    # Occlusion: clamp(previous / 2, 40 ms, 120 ms) = 100 ms before the /p/.
    a = next(c for c in cues if c.shape == "A")
    assert a.start == pytest.approx(0.10) and a.end == pytest.approx(0.28)
    assert _shape_at(cues, 0.4) == "D"


def test_lookahead_rounding_chooses_the_shape_of_a_consonant():
    # /k/ allows B C E F H; the coarticulated lips pick F before /u/ and B before /i/.
    assert _shape_at(_cues([("PAU", 0.2), ("K", 0.1), ("UW", 0.25), ("PAU", 0.2)]), 0.25) == "F"
    assert _shape_at(_cues([("PAU", 0.2), ("K", 0.1), ("IY", 0.25), ("PAU", 0.2)]), 0.25) == "B"


@pytest.mark.parametrize("pause, shape", [(0.08, "D"), (0.2, "C"), (0.5, "X")])
def test_pauses_hold_relax_or_rest_by_length(pause, shape):
    cues = _cues([("PAU", 0.2), ("AA", 0.3), ("PAU", pause), ("AA", 0.3), ("PAU", 0.3)])
    assert _shape_at(cues, 0.5 + 0.5 * pause) == shape


def test_wide_open_to_closed_gets_an_open_tween():
    cues = _cues([("PAU", 0.2), ("AA", 0.3), ("M", 0.15), ("PAU", 0.4)])
    shapes = [c.shape for c in cues]
    assert shapes == ["X", "D", "C", "A", "X"]
    tween = cues[2]
    assert tween.end == pytest.approx(0.5) and tween.end - tween.start == pytest.approx(0.08)


def test_labiodental_and_long_l_use_the_extended_shapes_or_their_basic_ones():
    rows = [("PAU", 0.2), ("F", 0.1), ("AA", 0.2), ("L", 0.25), ("AA", 0.2), ("PAU", 0.3)]
    full = _cues(rows)
    assert _shape_at(full, 0.25) == "G" and _shape_at(full, 0.6) == "H"
    basic = _cues(rows, extended_shapes="")
    assert _shape_at(basic, 0.25) == "A" and _shape_at(basic, 0.6) == "C"
    assert not {c.shape for c in basic} & set("GHX")
    assert rhubarb_tsv(basic, extended_shapes="").splitlines()[-1].endswith("\tA")
    with pytest.raises(ValueError, match="subset of 'GHX'"):
        _cues(rows, extended_shapes="Q")


def test_reading_bad_cues_names_the_file(tmp_path):
    bad = tmp_path / "bad.tsv"
    bad.write_text("0.00\tX\n0.10\tQ\n0.20\tX\n")
    with pytest.raises(ValueError, match=r"bad\.tsv: cue 1 has unknown shape 'Q'"):
        read_mouth_cues(bad)
    bad.write_text("0.00\tX\nzero\tA\n")
    with pytest.raises(ValueError, match="line 2"):
        read_mouth_cues(bad)
    with pytest.raises(ValueError, match="use a .tsv or .json"):
        write_mouth_cues(tmp_path / "m.txt", [MouthCue(0.0, 0.1, "X")])


# ---------------------------------------------------------------------- Oculus visemes
def _timeline():
    return Timeline.from_durations([("PAU", 0.2), ("HH", 0.1), ("AY", 0.3), ("P", 0.2),
                                    ("PAU", 0.2)])


def test_viseme_weights_sum_to_one_and_follow_the_phonemes():
    t = np.arange(0.0, 1.0, 0.01)
    v = viseme_weights(_timeline(), t)
    assert v.weights.shape == (len(t), len(VISEMES)) == (100, 15)
    np.testing.assert_allclose(v.weights.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(v.weights >= 0)

    def top(time):
        return VISEMES[int(np.argmax(v.weights[int(round(time * 100))]))]

    assert top(0.05) == "sil" and top(0.25) == "aa"  # HH takes the vowel that follows
    assert top(0.35) == "aa" and top(0.55) == "ih"  # /aɪ/ glides at 60 %
    assert top(0.70) == "PP" and top(0.95) == "sil"
    assert v.weights[70, VISEMES.index("PP")] == 1.0


def test_viseme_crossfade_is_centred_on_the_boundary_less_the_visual_lead():
    tl = Timeline.from_durations([("PAU", 0.3), ("M", 0.3), ("PAU", 0.3)])
    v = viseme_weights(tl, [0.28, 0.27, 0.29], lead_s=0.02, crossfade_s=0.06)
    pp = v.weights[:, VISEMES.index("PP")]
    assert pp[0] == pytest.approx(0.5)  # boundary 0.30 s moved 20 ms earlier
    assert pp[1] < 0.5 < pp[2]


def test_visemes_of_tracks_use_their_frames_and_write_json_and_csv(tmp_path):
    tracks = coarticulate(_timeline(), fps=25)
    v = viseme_weights(tracks)
    np.testing.assert_array_equal(v.times, tracks.times)
    doc = json.loads(v.to_json(tmp_path / "v.json"))
    assert doc["visemes"] == list(VISEMES) and doc["fps"] == 25
    assert len(doc["frames"]["weights"]) == tracks.n_frames
    rows = v.save(tmp_path / "v.csv").read_text().splitlines()
    assert rows[0].split(",") == ["time", *VISEMES] and len(rows) == tracks.n_frames + 1
    with pytest.raises(ValueError, match="use a .json or .csv"):
        v.save(tmp_path / "v.txt")
