"""Lip-sync outputs: lip geometry from AUs, Rhubarb mouth cues (TSV/JSON), Oculus visemes."""

from __future__ import annotations

import functools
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
    with pytest.raises(ValueError, match=r"use a \.tsv, \.json, \.xml or \.dat"):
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


# ---------------------------------------------------------------------- Rhubarb .dat / .xml
@functools.lru_cache(maxsize=1)
def _some_cues() -> tuple[MouthCue, ...]:
    return tuple(_cues([("PAU", 0.1), ("M", 0.08), ("AA", 0.2), ("F", 0.1), ("UW", 0.17),
                  ("PAU", 0.3)]))


def test_moho_dat_has_rhubarbs_layout_and_reads_back(tmp_path):
    cues = _some_cues()
    text = lipsync.rhubarb_dat(cues, fps=100)
    lines = text.splitlines()
    assert lines[0] == "MohoSwitch1"
    # frames from 1 at 100 fps: a cue at t starts on frame 1 + 100 t; the end gets the rest
    assert lines[1] == f"1 {cues[0].shape}"
    assert lines[-1] == f"{1 + round(cues[-1].end * 100)} X"
    assert [int(x.split()[0]) for x in lines[1:-1]] == [1 + round(c.start * 100) for c in cues]
    back = read_mouth_cues(write_mouth_cues(tmp_path / "m.dat", cues, fps=100), fps=100)
    assert [(b.shape, round(b.start, 2), round(b.end, 2)) for b in back] == \
        [(c.shape, c.start, c.end) for c in cues]
    # Preston Blair names, and cues closer than a frame dropped as Rhubarb drops them
    pb = lipsync.rhubarb_dat(cues, fps=24, preston_blair=True).splitlines()
    assert pb[-1].endswith(" rest") and {x.split()[1] for x in pb[1:]} <= set(
        lipsync.PRESTON_BLAIR.values())
    frames = [int(x.split()[0]) for x in pb[1:]]
    assert frames == sorted(set(frames)) and len(frames) <= len(cues) + 1
    back24 = read_mouth_cues(write_mouth_cues(tmp_path / "p.dat", cues, fps=24,
                                              preston_blair=True), fps=24)
    assert all(b.shape in "ABCDEFGHX" for b in back24)
    # without the extended X the closing shape is A
    assert lipsync.rhubarb_dat(cues, fps=30, extended_shapes="GH").splitlines()[-1].endswith(
        " A")


def test_moho_dat_frame_rate_and_file_errors(tmp_path):
    cues = _some_cues()
    with pytest.raises(ValueError, match="between 24 and 100 fps"):
        lipsync.rhubarb_dat(cues, fps=10)
    path = write_mouth_cues(tmp_path / "m.dat", cues)
    with pytest.raises(ValueError, match="frame rate"):
        read_mouth_cues(path)
    bad = tmp_path / "bad.dat"
    bad.write_text("1 A\n5 X\n")
    with pytest.raises(ValueError, match="MohoSwitch1"):
        read_mouth_cues(bad, fps=24)
    bad.write_text("MohoSwitch1\n1 A\nfive X\n")
    with pytest.raises(ValueError, match="line 3"):
        read_mouth_cues(bad, fps=24)


def test_rhubarb_xml_has_rhubarbs_layout_and_reads_back(tmp_path):
    import xml.etree.ElementTree as ET

    cues = _some_cues()
    text = lipsync.rhubarb_xml(cues, sound_file="a&b.wav")
    assert text.startswith('<?xml version="1.0" encoding="utf-8"?>\n<rhubarbResult>\n'
                           '  <metadata>\n    <soundFile>a&amp;b.wav</soundFile>\n')
    root = ET.fromstring(text)
    assert root.find("metadata/duration").text == f"{cues[-1].end:.2f}"
    first = root.find("mouthCues/mouthCue")
    assert first.attrib == {"start": "0.00", "end": f"{cues[0].end:.2f}"}
    back = read_mouth_cues(write_mouth_cues(tmp_path / "m.xml", cues))
    assert [(b.shape, b.start, b.end) for b in back] == [(c.shape, c.start, c.end) for c in cues]
    bad = tmp_path / "bad.xml"
    bad.write_text("<notRhubarb/>")
    with pytest.raises(ValueError, match="not Rhubarb XML"):
        read_mouth_cues(bad)
    with pytest.raises(ValueError, match=r"\.tsv, \.json, \.xml or \.dat"):
        write_mouth_cues(tmp_path / "m.txt", cues)


# ---------------------------------------------------------------------- viseme names
def test_viseme_names_map_to_rpm_and_arkit(tmp_path):
    v = viseme_weights(_timeline(), np.arange(0, 1.0, 1 / 30))
    rpm = v.renamed("rpm")
    assert rpm.names[:3] == ("viseme_sil", "viseme_PP", "viseme_FF")
    assert rpm.names[-3:] == ("viseme_I", "viseme_O", "viseme_U")
    np.testing.assert_array_equal(rpm.weights, v.weights)
    ark = v.renamed("arkit")
    assert ark.names == lipsync.ARKIT_SHAPES and ark.weights.shape == (len(v.times), 20)
    m = lipsync.arkit_matrix()
    np.testing.assert_allclose(ark.weights, v.weights @ m)
    col = {n: i for i, n in enumerate(ark.names)}
    aa, ou = VISEMES.index("aa"), VISEMES.index("ou")
    assert m[aa, col["jawOpen"]] == max(m[:, col["jawOpen"]])  # aa opens the jaw most
    assert m[ou, col["mouthPucker"]] == max(m[:, col["mouthPucker"]])
    assert m[VISEMES.index("TH"), col["tongueOut"]] > 0
    assert m[:, col["mouthStretchLeft"]].tolist() == m[:, col["mouthStretchRight"]].tolist()
    assert not m[VISEMES.index("sil")].any()
    header = ark.save(tmp_path / "a.csv").read_text().splitlines()[0]
    assert header == "time," + ",".join(lipsync.ARKIT_SHAPES)
    doc = json.loads(rpm.to_json())
    assert doc["names"] == "rpm" and doc["visemes"][-1] == "viseme_U"
    with pytest.raises(ValueError, match="unknown viseme names"):
        v.renamed("vrchat")
    with pytest.raises(ValueError, match="only an Oculus"):
        rpm.renamed("arkit")


def test_animate_writes_moho_dat_and_renamed_visemes(tmp_path, capsys):
    from jtongue.cli import main

    timing = tmp_path / "t.tsv"
    timing.write_text("phoneme\tstart\tend\nPAU\t0\t0.1\nM\t0.1\t0.2\nAA\t0.2\t0.4\n"
                      "PAU\t0.4\t0.5\n")
    dat, csv_path = tmp_path / "m.dat", tmp_path / "v.csv"
    assert main(["animate", "--phonemes", str(timing), "--no-video", "--fps", "25",
                 "--rhubarb", str(dat), "--preston-blair", "--visemes", str(csv_path),
                 "--viseme-names", "rpm", "--no-progress"]) == 0
    lines = dat.read_text().splitlines()
    assert lines[0] == "MohoSwitch1" and lines[-1].split()[1] == "rest"
    back = read_mouth_cues(dat, fps=25)  # the animation's 25 fps is the .dat's frame rate
    assert back[-1].end == pytest.approx(0.5, abs=0.04)
    assert csv_path.read_text().splitlines()[0].split(",")[1:3] == ["viseme_sil", "viseme_PP"]
    capsys.readouterr()
    assert main(["animate", "--phonemes", str(timing), "--no-video", "--rhubarb",
                 str(tmp_path / "x.dat"), "--dat-fps", "12"]) == 2
    assert "between 24 and 100 fps" in capsys.readouterr().err
    assert not (tmp_path / "x.dat").exists()
