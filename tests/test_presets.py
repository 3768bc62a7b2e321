import json

import numpy as np
import pytest

import jtongue
from fitting.presets import preset_dir
from jtongue import ShapeParams
from jtongue.cli import main
from jtongue.presets import PRESET_FILE, VOWELS


def test_every_clean_figure4_vowel_fits_within_half_a_millimetre():
    for name in VOWELS:
        e = jtongue.presets.info(name)
        assert e["converged"] and e["rms_mm"] <= 0.5, (name, e["rms_mm"])


def test_presets_load_by_arpabet_and_ipa_and_unknown_names_fail():
    assert jtongue.presets.names() == list(VOWELS)
    assert jtongue.presets.load("IY").to_dict() == jtongue.presets.load("i").to_dict()
    try:
        jtongue.presets.load("XX")
    except ValueError as exc:
        assert "available" in str(exc)
    else:  # pragma: no cover
        raise AssertionError("unknown preset accepted")


def test_presets_list_prints_the_seven_vowels_with_their_rms(capsys):
    assert main(["presets", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    consonants = jtongue.presets.consonants()
    assert len(lines) == len(VOWELS) + len(consonants) and len(VOWELS) == 7
    for line, name in zip(lines[len(VOWELS):], consonants, strict=True):
        place, gap = jtongue.speaker.CONSONANT_PLACES[name]
        assert line.split() == [name, place, "constriction,", "gap", f"{gap:g}", "mm"], line
    for line, (name, (ipa, word)) in zip(lines[:len(VOWELS)], VOWELS.items(), strict=True):
        rms = jtongue.presets.info(name)["rms_mm"]
        assert line.split() == [name, f"/{ipa}/", word, "rms", f"{rms:.3f}", "mm"], line


def test_presets_build_rebuilds_the_committed_presets_from_the_images(tmp_path, capsys):
    # `jtongue presets build --out DIR`: the seven figure-4 fits, as a document that loads back
    # and matches the committed presets.
    committed = (preset_dir() / PRESET_FILE).read_bytes()
    assert main(["presets", "build", "--out", str(tmp_path), "--no-context-table"]) == 0
    printed = capsys.readouterr().out
    doc = json.loads((tmp_path / PRESET_FILE).read_text())
    assert (doc["format"], doc["version"]) == ("jtongue.presets", 1)
    assert list(doc["presets"]) == list(VOWELS)
    for name, entry in doc["presets"].items():
        assert (entry["ipa"], entry["word"]) == VOWELS[name] and entry["converged"]
        params = ShapeParams.from_dict(entry["params"])  # what jtongue.presets.load does
        assert np.all(np.isfinite(np.asarray(params.as_vector()))), name
        assert 0 < entry["rms_mm"] <= 0.5, (name, entry["rms_mm"])
        assert f"{name}: two-sided RMS {entry['rms_mm']:.3f} mm" in printed
        kept = jtongue.presets.info(name)
        a = np.array(list(kept["params"].values()))
        b = np.array(list(entry["params"].values()))
        np.testing.assert_allclose(b, a, rtol=1e-4, atol=1e-4)
        assert abs(kept["rms_mm"] - entry["rms_mm"]) < 1e-3
    assert (tmp_path / "vowels.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (preset_dir() / PRESET_FILE).read_bytes() == committed  # --out leaves them alone
    # the one speaker: the vowels fitted jointly and the consonants by contact, as committed
    built = jtongue.Speaker.load(tmp_path / "speaker.json")
    kept = jtongue.presets.speaker()
    # the committed speaker also holds its context table (every place on every vowel)
    table = [n for n in kept.names if "@" in n]
    assert len(table) >= 40
    assert built.names == [n for n in kept.names if "@" not in n]
    assert "K" in built.names and "rest" in built.names
    assert built.anatomy.thickness_mm == pytest.approx(kept.anatomy.thickness_mm, rel=1e-3)
    for name in built.names:
        a = np.array(list(built.params(name).to_dict().values()))
        b = np.array(list(kept.params(name).to_dict().values()))
        np.testing.assert_allclose(a, b, rtol=1e-3, atol=1e-3, err_msg=name)
    assert "one speaker (joint fit)" in printed


def test_presets_build_into_a_missing_folder_exits_2(tmp_path, capsys):
    missing = tmp_path / "none"
    assert main(["presets", "build", "--out", str(missing)]) == 2
    err = capsys.readouterr().err
    assert f"preset folder {missing} does not exist" in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []
