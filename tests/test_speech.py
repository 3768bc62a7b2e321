"""Speech input: inventory, timelines, timing-file readers, text -> timeline, `jtongue speech`."""

from __future__ import annotations

import json
import wave

import pytest

from jtongue import speech
from jtongue.cli import main
from jtongue.speech import (
    INVENTORY,
    PAUSE,
    DurationTable,
    Segment,
    Timeline,
    _espeak as espeak_mod,
    _text as text_mod,
    from_text,
    parse_label,
    read_pho,
    read_table,
    read_textgrid,
    read_timeline,
)

needs_espeak = pytest.mark.skipif(not speech.espeak_available(),
                                  reason="libespeak-ng is not installed")


# ---------------------------------------------------------------------- inventory
def test_every_arpabet_symbol_round_trips_through_its_ipa():
    for arpa, p in INVENTORY.items():
        if p.is_pause:
            continue
        assert parse_label(p.ipa, alphabet="ipa") == [(arpa, 0)], arpa
        assert parse_label(arpa + ("1" if p.is_vowel else "")) == [(arpa, 1 if p.is_vowel else 0)]


def test_ipa_marks_and_rhotic_combinations_split_into_arpabet():
    assert parse_label("ˈɔːɹ") == [("AO", 1), ("R", 0)]
    assert parse_label("tʃ") == [("CH", 0)]
    assert parse_label("ɑː") == [("AA", 0)]
    assert speech.ipa_to_arpabet("aɪɚ") == ("AY", "ER")


def test_sampa_is_read_only_when_asked_because_it_clashes_with_arpabet():
    assert parse_label("D") == [("D", 0)]
    assert parse_label("D", alphabet="sampa") == [("DH", 0)]
    assert parse_label("@U", alphabet="sampa") == [("OW", 0)]


def test_pause_labels_of_aligners_are_pauses():
    for label in ("sil", "sp", "SIL", "", "_", "spn"):
        assert parse_label(label) == [(PAUSE, 0)]


def test_unknown_phoneme_message_lists_the_inventory():
    with pytest.raises(ValueError, match=r"unknown phoneme 'QQ'.*AA \(ɑ\).*ZH \(ʒ\)"):
        parse_label("QQ", where="f.tsv line 3")


def test_vowel_features_place_the_seven_figure4_vowels_on_the_chart():
    iy, uw, aa = INVENTORY["IY"], INVENTORY["UW"], INVENTORY["AA"]
    assert (iy.height, iy.backness) == (1.0, 0.0)
    assert (uw.height, uw.backness) == (1.0, 1.0)
    assert (aa.height, aa.backness) == (0.0, 1.0)
    assert INVENTORY["AY"].glide == "IH"
    assert INVENTORY["T"].place == "alveolar" and INVENTORY["K"].place == "velar"


# ---------------------------------------------------------------------- timeline
def test_timeline_fills_gaps_with_pauses_and_measures_speech_rate():
    tl = Timeline([Segment("P", 0.0, 0.1), Segment("AA", 0.2, 0.4, 1)])
    assert [s.phoneme for s in tl] == ["P", PAUSE, "AA"]
    assert tl.duration == pytest.approx(0.4)
    assert tl.speech_rate == pytest.approx(2 / 0.3)


def test_overlapping_segments_are_rejected_with_their_names():
    with pytest.raises(ValueError, match=r"segment 1 \(AA.*overlaps the previous segment"):
        Timeline([Segment("P", 0.0, 0.2), Segment("AA", 0.1, 0.4)])


@pytest.mark.parametrize("start,end", [(0.3, 0.2), (0.2, 0.2)])
def test_segment_without_positive_length_is_rejected(start, end):
    with pytest.raises(ValueError, match="non-positive length"):
        Timeline([Segment("AA", start, end)])


def test_negative_start_and_empty_timeline_are_rejected():
    with pytest.raises(ValueError, match="start must be >= 0"):
        Timeline([Segment("AA", -0.1, 0.2)])
    with pytest.raises(ValueError, match="no segments"):
        Timeline([])


def test_scaling_a_timeline_scales_every_time():
    tl = Timeline.from_durations([("P", 0.1), ("AA1", 0.2)])
    fast = tl.scaled(0.5)
    assert [s.end for s in fast] == pytest.approx([0.05, 0.15])
    assert fast[1].stress == 1


# ---------------------------------------------------------------------- readers
def test_tsv_and_csv_tables_with_and_without_header(tmp_path):
    tsv = tmp_path / "a.tsv"
    tsv.write_text("phoneme\tstart\tend\nP\t0.0\t0.08\nAA1\t0.08\t0.25\nsil\t0.25\t0.4\n")
    tl = read_table(tsv)
    assert [(s.phoneme, s.stress) for s in tl] == [("P", 0), ("AA", 1), (PAUSE, 0)]
    assert tl[1].start == pytest.approx(0.08) and tl[1].end == pytest.approx(0.25)
    csv_file = tmp_path / "b.csv"
    csv_file.write_text("# made by hand\np,0,0.08\nɑ,0.08,0.25\n")
    assert [s.phoneme for s in read_timeline(csv_file)] == ["P", "AA"]


def test_table_errors_name_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.tsv"
    bad.write_text("P\t0.0\t0.1\nAA\t0.1\tlate\n")
    with pytest.raises(ValueError, match=r"bad.tsv line 2: end 'late' is not a number"):
        read_table(bad)
    bad.write_text("P\t0.0\t0.1\nXX\t0.1\t0.2\n")
    with pytest.raises(ValueError, match=r"bad.tsv line 2: unknown phoneme 'XX'.*inventory"):
        read_table(bad)
    bad.write_text("P\t0.0\t0.1\nAA\t0.3\t0.2\n")
    with pytest.raises(ValueError, match=r"line 2: segment 'AA' has non-positive length"):
        read_table(bad)
    bad.write_text("P\t0.0\t0.2\nAA\t0.1\t0.3\n")
    with pytest.raises(ValueError, match="overlaps"):
        read_table(bad)


def test_mbrola_pho_durations_follow_each_other(tmp_path):
    pho = tmp_path / "a.pho"
    pho.write_text("; popcorn\n_ 100\np 80 50 120\nA: 150 0 130 100 110\np 70\n")
    tl = read_pho(pho)
    assert [s.phoneme for s in tl] == [PAUSE, "P", "AA", "P"]
    assert [round(s.end, 6) for s in tl] == [0.1, 0.18, 0.33, 0.4]
    pho.write_text("p 80\nA: -5\n")
    with pytest.raises(ValueError, match="line 2.*non-positive duration"):
        read_pho(pho)


def _write_textgrid(path, tiers):
    from praatio import textgrid as tgio

    grid = tgio.Textgrid()
    for name, entries in tiers.items():
        grid.addTier(tgio.IntervalTier(name, entries, 0.0, 1.0))
    grid.save(str(path), format="long_textgrid", includeBlankSpaces=True)


def test_textgrid_phone_tier_is_found_by_name(tmp_path):
    path = tmp_path / "a.TextGrid"
    _write_textgrid(path, {"words": [(0.1, 0.6, "pop")],
                           "speaker - phones": [(0.1, 0.2, "P"), (0.2, 0.45, "AA1"),
                                                (0.45, 0.6, "P")]})
    tl = read_textgrid(path)
    assert [s.phoneme for s in tl] == [PAUSE, "P", "AA", "P", PAUSE]  # spans xmin..xmax
    assert tl[2].stress == 1 and tl[2].start == pytest.approx(0.2)


def test_textgrid_without_a_phone_tier_names_its_tiers(tmp_path):
    path = tmp_path / "w.TextGrid"
    _write_textgrid(path, {"words": [(0.1, 0.6, "pop")]})
    with pytest.raises(ValueError, match=r"no phone tier.*tiers are \['words'\]"):
        read_textgrid(path)


# ---------------------------------------------------------------------- text
def test_dictionary_fallback_times_phonemes_from_the_duration_table():
    table = DurationTable()
    u = from_text("pop", backend="cmudict")
    assert u.backend == "cmudict" and u.audio is None
    labels = [(s.phoneme, s.stress) for s in u.timeline]
    assert labels == [(PAUSE, 0), ("P", 0), ("AA", 1), ("P", 0), (PAUSE, 0)]
    durations = [s.duration for s in u.timeline]
    assert durations[1] == pytest.approx(table.stop)
    assert durations[2] == pytest.approx(table.vowel_stressed * table.final_lengthening)


def test_doubling_the_rate_halves_every_fallback_duration():
    slow = from_text("the tongue, popcorn.", backend="cmudict")
    fast = from_text("the tongue, popcorn.", backend="cmudict", rate=2.0)
    assert [s.phoneme for s in fast.timeline] == [s.phoneme for s in slow.timeline]
    assert [s.duration for s in fast.timeline] == \
        pytest.approx([s.duration / 2 for s in slow.timeline])
    assert PAUSE in [s.phoneme for s in slow.timeline[2:-1]]  # the comma


@pytest.mark.parametrize("text", ["", "   ", ",,. !"])
def test_empty_text_is_an_error(text):
    with pytest.raises(ValueError, match="text is empty"):
        from_text(text, backend="cmudict")


def test_word_missing_from_the_dictionary_is_named():
    with pytest.raises(ValueError, match=r"\['xqzzyv'\] are not in the CMU dictionary"):
        from_text("pop xqzzyv", backend="cmudict", oov="error")


def test_missing_espeak_falls_back_or_fails_as_documented(monkeypatch):
    monkeypatch.setattr(espeak_mod, "available", lambda: False)
    u = from_text("pop", backend="auto")
    assert u.backend == "cmudict" and "libespeak-ng not found" in u.notes[0]
    with pytest.raises(ValueError, match="libespeak-ng is not installed"):
        from_text("pop", backend="espeak")
    assert text_mod.espeak.available() is False


@needs_espeak
def test_espeak_events_give_real_durations_stress_and_audio(tmp_path):
    u = from_text("popcorn", backend="espeak")
    tl = u.timeline
    assert u.backend == "espeak" and u.sample_rate > 8000
    speech_only = [s.phoneme for s in tl if not s.is_pause]
    assert speech_only[:3] == ["P", "AA", "P"] and "K" in speech_only
    assert [s for s in tl if s.phoneme == "AA"][0].stress == 1
    assert tl.end == pytest.approx(len(u.audio) / u.sample_rate, abs=0.02)
    assert len({round(s.duration, 4) for s in tl}) > 3  # not a table: durations vary
    u.write_wav(tmp_path / "a.wav")
    with wave.open(str(tmp_path / "a.wav")) as w:
        assert w.getframerate() == u.sample_rate and w.getnframes() == len(u.audio)


@needs_espeak
def test_espeak_at_double_rate_is_shorter():
    slow = from_text("the tongue moves", backend="espeak").timeline
    fast = from_text("the tongue moves", backend="espeak", rate=2.0).timeline
    assert fast.end < 0.7 * slow.end
    with pytest.raises(ValueError, match="outside espeak-ng's range"):
        from_text("pop", backend="espeak", rate=5.0)


# ---------------------------------------------------------------------- CLI
def test_cli_writes_tracks_json_with_frames_and_keyframes(tmp_path, capsys):
    out = tmp_path / "t.json"
    rc = main(["speech", "--text", "pop", "--backend", "cmudict", "--out", str(out),
               "--fps", "25", "--timeline-out", str(tmp_path / "t.tsv")])
    assert rc == 0
    doc = json.loads(out.read_text())
    assert doc["n_frames"] == round(doc["duration"] * 25) == len(doc["frames"]["time"])
    assert [k["phoneme"] for k in doc["keyframes"]] == [PAUSE, "P", "AA", "P", PAUSE]
    again = read_table(tmp_path / "t.tsv")
    assert [s.phoneme for s in again] == [k["phoneme"] for k in doc["keyframes"]]


def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "t.json"
    bad = tmp_path / "bad.tsv"
    bad.write_text("P\t0\t0.1\nQQ\t0.1\t0.2\n")
    assert main(["speech", "--phonemes", str(bad), "--out", str(out)]) == 2
    assert "unknown phoneme 'QQ'" in capsys.readouterr().err
    grid = tmp_path / "w.TextGrid"
    _write_textgrid(grid, {"words": [(0.1, 0.6, "pop")]})
    assert main(["speech", "--textgrid", str(grid), "--out", str(out)]) == 2
    assert "no phone tier" in capsys.readouterr().err
    assert main(["speech", "--text", " ", "--backend", "cmudict", "--out", str(out)]) == 2
    assert main(["speech", "--text", "pop", "--backend", "cmudict",
                 "--out", str(tmp_path / "missing" / "t.json")]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.tsv", "w.TextGrid"]
