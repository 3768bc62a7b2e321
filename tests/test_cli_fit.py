import json

import numpy as np
import pytest

import data_synthetic
import jtongue
from jtongue.cli import main


@pytest.fixture(scope="module")
def contour_csv(tmp_path_factory):
    c = data_synthetic.model_contour(jtongue.ShapeParams.default().replace(a2=0.9))[::4]
    path = tmp_path_factory.mktemp("c") / "contour.csv"
    np.savetxt(path, c, delimiter=",", header="x_mm,y_mm", comments="")
    return path


def test_fit_command_prints_json_and_writes_params_and_plot(tmp_path, capsys, contour_csv):
    out, plot = tmp_path / "p.json", tmp_path / "fit.png"
    rc = main(["fit", str(contour_csv), "--out", str(out), "--plot", str(plot), "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"rms_mm", "max_mm", "converged", "params", "std", "model_contour_mm"} <= set(doc)
    assert doc["converged"] and doc["rms_mm"] < 0.05
    assert abs(jtongue.ShapeParams.from_json(out).to_dict()["a2"] - 0.9) < 1e-3
    assert plot.read_bytes()[:4] == b"\x89PNG"


def test_fit_command_fits_a_sequence_with_a_frame_column(tmp_path, capsys, contour_csv):
    c = np.loadtxt(contour_csv, delimiter=",", skiprows=1)
    seq = np.concatenate([np.column_stack([c + [k, 0], np.full(len(c), k)]) for k in range(3)])
    path = tmp_path / "seq.csv"
    np.savetxt(path, seq, delimiter=",", header="x_mm,y_mm,frame", comments="")
    assert main(["fit", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert isinstance(doc, list) and [d["frame"] for d in doc] == ["0", "1", "2"]
    x0 = [d["params"]["x0"] for d in doc]
    np.testing.assert_allclose(np.diff(x0), 1.0, atol=0.01)
    # the same fits from two worker processes
    assert main(["fit", str(path), "--json", "--workers", "2"]) == 0
    doc2 = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose([d["params"]["x0"] for d in doc2], x0, rtol=1e-9)
    with pytest.raises(SystemExit) as e:
        main(["fit", str(path), "--workers", "0"])
    assert e.value.code == 2
    assert "--workers: must be a positive integer, got '0'" in capsys.readouterr().err


def test_fit_command_takes_the_tip_mode_and_says_when_the_tip_is_not_in_the_contour(
        tmp_path, capsys, contour_csv):
    c = np.loadtxt(contour_csv, delimiter=",", skiprows=1)
    path = tmp_path / "no_tip.csv"
    np.savetxt(path, c[:-5], delimiter=",", header="x_mm,y_mm", comments="")
    assert main(["fit", str(path), "--tip", "missing"]) == 0
    assert "tip not in the contour" in capsys.readouterr().out
    assert main(["fit", str(contour_csv), "--tip", "visible", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["tip_visible"] is True
    with pytest.raises(SystemExit) as e:
        main(["fit", str(contour_csv), "--tip", "sometimes"])
    assert e.value.code == 2


@pytest.mark.parametrize(
    "content, message",
    [("a,b\n1,2\n", "x_mm,y_mm"), ("x_mm,y_mm\n1,2\n3,4\n", "at least 10"),
     ("x_mm,y_mm\n1,abc\n", "line 2"), ("", "empty")],
)
def test_bad_contour_files_exit_2_and_write_nothing(tmp_path, capsys, content, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    out = tmp_path / "p.json"
    assert main(["fit", str(path), "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_fit_command_rejects_bad_outputs_and_fields(tmp_path, capsys, contour_csv):
    assert main(["fit", str(contour_csv), "--out", str(tmp_path / "p.txt")]) == 2
    assert main(["fit", str(contour_csv), "--plot", str(tmp_path / "no" / "f.png")]) == 2
    assert main(["fit", str(contour_csv), "--free", "l1,zz"]) == 2
    assert "unknown ShapeParams field" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
