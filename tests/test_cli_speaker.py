"""``jtongue speaker fit`` / ``jtongue speaker show`` on Maeda's speaker.

Every joint fit here has 4 shapes (a single contour is padded to 4) and the wall as palate, so
one compiled program serves all of them.
"""

import json

import numpy as np
import pytest

from data_synthetic import maeda
from jtongue.cli import main
from jtongue.speaker import Speaker

NAMES = ("shape_00", "shape_01", "shape_02", "shape_03")


def _write_csv(path, xy):
    np.savetxt(path, np.asarray(xy), delimiter=",", header="x_mm,y_mm", comments="", fmt="%.4f")
    return path


@pytest.fixture(scope="module")
def maeda_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("maeda")
    folder = root / "contours"
    folder.mkdir()
    for n in NAMES:
        _write_csv(folder / f"{n}.csv", maeda.contour(n))
    palate = _write_csv(root / "wall.csv", maeda.wall())
    return folder, palate


@pytest.fixture(scope="module")
def fitted(maeda_files, tmp_path_factory):
    folder, palate = maeda_files
    out = tmp_path_factory.mktemp("fit") / "maeda.json"
    plot = out.with_name("grid.png")
    capsys_free = main(["speaker", "fit", str(folder), "--palate", str(palate), "--out",
                        str(out), "--plot", str(plot)])
    return capsys_free, out, plot


def test_fit_of_a_folder_writes_the_speaker_its_summary_and_a_grid(fitted):
    rc, out, plot = fitted
    assert rc == 0
    speaker = Speaker.load(out)
    assert speaker.names == list(NAMES)  # a folder: its CSVs sorted, named by stem
    assert speaker.palate.kind == "outline"
    summary = json.loads(out.with_name("maeda.fit.json").read_text())
    assert summary["format"] == "jtongue.SpeakerFit" and summary["converged"]
    assert sorted(summary["targets_mm"]) == sorted(NAMES)
    np.testing.assert_allclose(summary["targets_mm"]["shape_02"], maeda.contour("shape_02"),
                               atol=1e-4)
    assert max(summary["rms_mm"].values()) < 1.5
    assert summary["volume_spread"] < 0.02
    assert not any(summary["violations"].values())
    assert plot.read_bytes()[:4] == b"\x89PNG"


def test_show_prints_anatomy_poses_and_the_rms_table_and_draws_the_grid(fitted, capsys,
                                                                        tmp_path):
    _, out, _ = fitted
    capsys.readouterr()
    grid = tmp_path / "show.png"
    assert main(["speaker", "show", str(out), "--plot", str(grid)]) == 0
    text = capsys.readouterr().out
    summary = json.loads(out.with_name("maeda.fit.json").read_text())
    assert "palate outline" in text and "thickness" in text and "rest lengths" in text
    for n in NAMES:
        rows = [line for line in text.splitlines() if line.startswith(n)]
        assert len(rows) == 2  # its pose, and its row of the RMS table
        assert f"{summary['rms_mm'][n]:.3f}" in rows[1]
    assert grid.read_bytes()[:4] == b"\x89PNG"
    # without the summary next to it: no RMS table
    alone = tmp_path / "alone.json"
    alone.write_text(out.read_text())
    assert main(["speaker", "show", str(alone)]) == 0
    text = capsys.readouterr().out
    assert "RMS" not in text and all(n in text for n in NAMES)


def test_an_unknown_speaker_version_exits_2(fitted, capsys, tmp_path):
    _, out, _ = fitted
    doc = json.loads(out.read_text())
    doc["version"] = 99
    bad = tmp_path / "future.json"
    bad.write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["speaker", "show", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown" in err[0] and "version 99" in err[0]


def test_a_single_contour_is_fitted_with_one_warning_line(maeda_files, capsys, tmp_path):
    folder, palate = maeda_files
    out = tmp_path / "one.json"
    rc = main(["speaker", "fit", str(folder / "shape_01.csv"), "--palate", str(palate),
               "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jtongue speaker fit: warning: ")
    assert "single contour" in err[0]
    assert Speaker.load(out).names == ["shape_01"]
    summary = json.loads(out.with_name("one.fit.json").read_text())
    assert summary["rms_mm"]["shape_01"] < 0.6
    # the exit code says whether the joint solve converged, as `jtongue fit`'s does
    assert rc == (0 if summary["converged"] else 1)


def _bad_inputs(folder, palate, tmp):
    """(arguments, expected text of the one error line) per kind of bad input."""
    other = tmp / "other"
    other.mkdir()
    _write_csv(other / "shape_00.csv", maeda.contour("shape_00") + [1.0, 0.0])
    cm = tmp / "cm"
    cm.mkdir()
    for n in NAMES[:3]:
        _write_csv(cm / f"{n}.csv", maeda.contour(n))
    _write_csv(cm / "in_cm.csv", maeda.contour("shape_03") / 10.0)
    wall = maeda.wall()
    # back to an earlier point and on: the outline loops over itself
    crossing = _write_csv(tmp / "crossing.csv", np.concatenate([wall[:15], wall[8:9],
                                                                wall[15:]]))
    below = _write_csv(tmp / "below.csv", wall - [0.0, 45.0])
    files = [str(folder / f"{n}.csv") for n in NAMES]
    return [
        ([str(folder), str(other)], "two contours are named 'shape_00'"),
        ([str(cm)], "very different scale"),
        ([*files, "--palate", str(crossing)], "crosses itself"),
        ([*files, "--palate", str(below)], "outside the palate"),
        ([str(tmp / "missing")], "does not exist"),
    ]


def test_bad_input_exits_2_with_one_line_and_writes_nothing(maeda_files, capsys, tmp_path):
    folder, palate = maeda_files
    out = tmp_path / "s.json"
    for args, message in _bad_inputs(folder, palate, tmp_path):
        capsys.readouterr()
        assert main(["speaker", "fit", *args, "--out", str(out)]) == 2, message
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("jtongue speaker: error: "), err
        assert message in err[0], err[0]
        assert not out.exists() and not out.with_name("s.fit.json").exists()
