"""``jtongue fit`` on what labs have: an EMA recording (``--sensors``), a contour in another
frame (``--flip-x``, ``--rotate``) and an image without a sidecar (``--calibrate``)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from reader_samples import write_pos

from data_synthetic import vowel_outline
from fitting import ATTACHMENTS_MM, two_sided
from fitting._points import sensor_points_on
from jtongue import ShapeParams, presets
from jtongue.cli import main
from jtongue.geometry import dorsal_outline

SENSORS = ("TT", "TB", "TD")


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A Carstens AG501 recording of 4 known poses of the bundled speaker: TT, TB and TD on
    channels 3-5, in the device's axes (z vertical), other channels at rest."""
    speaker = presets.speaker()
    names = ["IY", "AA", "UW", "EH"]
    arcs = [ATTACHMENTS_MM[n] for n in SENSORS]
    pos = np.zeros((len(names), 8, 3))
    pos[:, :, 1] = 20.0  # the lateral axis: ignored
    for t, name in enumerate(names):
        pts = sensor_points_on(speaker.params(name), arcs)
        pos[t, 2:5, 0] = pts[:, 0]
        pos[t, 2:5, 2] = pts[:, 1]
    path = write_pos(tmp_path_factory.mktemp("ema") / "rec.pos", pos, rate_hz=200.0)
    return path, [speaker.params(n) for n in names]


def test_fit_reads_a_carstens_recording_and_fits_the_whole_tongue_to_three_sensors(
        recording, capsys):
    path, truth = recording
    assert main(["fit", str(path), "--sensors", "TT=ch3,TB=ch4,TD=ch5", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["frame"] for r in rows] == [0, 1, 2, 3]
    assert np.allclose([r["time_s"] for r in rows], np.arange(4) / 200.0)
    full = []
    for row, params in zip(rows, truth, strict=True):
        assert row["converged"] and row["rms_mm"] < 0.5  # the sensors themselves
        assert len(row["outline_std_mm"]) == len(row["model_contour_mm"])
        # the whole upper contour, which the sensors see only at three points
        fitted = ShapeParams.from_dict(row["params"])
        full.append(two_sided(fitted, dorsal_outline(params))[0])
    assert np.median(full) < 1.5, full


def test_sensor_options_are_checked(recording, capsys):
    path, _ = recording
    assert main(["fit", str(path), "--sensors", "TT=ch3"]) == 2
    assert "--sensors" in capsys.readouterr().err
    assert main(["fit", str(path), "--sensors", "TT=ch3,TB=ch99"]) == 2
    assert "ch99" in capsys.readouterr().err
    assert main(["fit", str(path), "--sensors", "TT=ch3,TB=ch4", "--sensor-axes", "x,w"]) == 2
    assert "--sensor-axes" in capsys.readouterr().err
    assert main(["fit", str(path)]) == 2  # an EMA file without --sensors
    assert "--sensors" in capsys.readouterr().err


def test_a_mirrored_contour_is_refused_naming_flip_x_and_fits_with_it(tmp_path, capsys):
    pts = vowel_outline("AA", spacing_mm=1.0)
    mirrored = pts * np.array([-1.0, 1.0])
    path = tmp_path / "mirrored.csv"
    np.savetxt(path, mirrored, delimiter=",", header="x_mm,y_mm", comments="")
    assert main(["fit", str(path)]) == 2
    assert "--flip-x" in capsys.readouterr().err
    assert main(["fit", str(path), "--flip-x", "--json"]) in (0, 1)
    row = json.loads(capsys.readouterr().out)
    assert row["converged"] and row["rms_mm"] < 0.5


def test_rotate_undoes_a_rotated_contour(tmp_path, capsys):
    pts = vowel_outline("IY", spacing_mm=1.0)
    a = np.radians(-12.0)  # the data were recorded 12 degrees rotated clockwise
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    path = tmp_path / "rotated.tsv"
    np.savetxt(path, pts @ rot.T, delimiter="\t", header="x_mm\ty_mm", comments="")
    assert main(["fit", str(path), "--rotate", "12", "--palate", "--json"]) == 0
    captured = capsys.readouterr()
    row = json.loads(captured.out)
    assert row["converged"] and row["rms_mm"] < 0.5
    assert "outside the palate" not in captured.err  # turned back, it is in the frame
