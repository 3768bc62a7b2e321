"""Frame times: ``read_frames`` gives each frame's time where the file has one (GetContours
TIME, AAA time columns, our CSV's ``time_s``, a DeepLabCut index with ``fps``); our CSV and
``jtongue convert`` carry them; ``read_contours`` is unchanged."""

import numpy as np
import pytest
import reader_samples as rs

from fitting.readers import Frames, read_contours, read_frames, write_contours_csv
from jtongue import InputError
from jtongue.cli import main

PX = {"mm_per_px": 0.2, "origin_px": (300.0, 200.0)}
FR = {"2": rs.tongue(20), "5": rs.tongue(20, shift=1.0), "9": rs.tongue(20, shift=2.0)}


def _same(frames: Frames, path, **kw):
    """read_frames and read_contours give the same frames, in the same order."""
    plain = read_contours(path, **kw)
    assert list(plain) == list(frames.names) == [n for n, _, _ in frames]
    for p, q in zip(plain.values(), frames.points, strict=True):
        np.testing.assert_array_equal(p, q)


def test_getcontours_time_column_gives_each_frame_its_time(tmp_path):
    path = rs.write_getcontours(tmp_path / "g.txt", FR, fps=50.0)
    f = read_frames(path)
    assert f.format == "getcontours" and f.sequence and f.has_times
    assert f.times() == {"2": 0.04, "5": 0.1, "9": 0.18}  # TIME = frame / fps
    _same(f, path)
    # a frame whose TIME is not a number has no time; its points are read as before
    lines = path.read_text().splitlines()
    cells = [line.split("\t") for line in lines]
    for row in cells[1:]:
        if row[0] == "5":
            row[1] = "n/a"
    bad = tmp_path / "bad_time.txt"
    bad.write_text("\n".join("\t".join(r) for r in cells) + "\n")
    assert read_frames(bad).times() == {"2": 0.04, "5": None, "9": 0.18}
    # no TIME column at all: no times
    lines = [line.split("\t") for line in path.read_text().splitlines()]
    notime = tmp_path / "no_time.txt"
    notime.write_text("\n".join("\t".join(r[:1] + r[2:]) for r in lines) + "\n")
    assert read_frames(notime).times_s == (None, None, None)


def test_aaa_time_of_sample_and_other_time_headers(tmp_path):
    path = rs.write_aaa(tmp_path / "a.txt", FR)  # "Time of sample in recording": frame * 0.01
    f = read_frames(path)
    assert f.times_s == (0.02, 0.05, 0.09)
    _same(f, path)
    assert read_frames(rs.write_aaa(tmp_path / "h.txt", FR, header=False)).times_s == (
        None, None, None)  # without a header the metadata columns are not told apart
    text = path.read_text()
    for header, scale in [("Time (ms)", 1e-3), ("time_s", 1.0), ("Time", 1.0)]:
        other = tmp_path / "other.txt"
        other.write_text(text.replace("Time of sample in recording", header, 1))
        np.testing.assert_allclose(read_frames(other).times_s, np.array([2, 5, 9]) * 0.01
                                   * scale, rtol=1e-12)
    # a date is no time in the recording
    dated = tmp_path / "dated.txt"
    dated.write_text(text.replace("Time of sample in recording", "Date and time of recording"))
    assert read_frames(dated).times_s == (None, None, None)


def test_deeplabcut_frame_index_over_fps(tmp_path):
    for path in (rs.write_dlc_csv(tmp_path / "d.csv", FR, **PX),
                 rs.write_dlc_h5(tmp_path / "d.h5", FR, **PX)):
        assert read_frames(path, **PX).times_s == (None, None, None)
        f = read_frames(path, fps=50, **PX)
        assert f.names == ("0", "1", "2") and f.times_s == (0.0, 0.02, 0.04)
        _same(f, path, **PX)
    # a GetContours file has its own times: fps does not replace them
    gc = rs.write_getcontours(tmp_path / "g.txt", FR, fps=50.0)
    assert read_frames(gc, fps=10).times_s == (0.04, 0.1, 0.18)
    for fps in (0, -1, float("nan"), "fast"):
        with pytest.raises(InputError, match="fps must be"):
            read_frames(gc, fps=fps)


def test_our_csv_carries_times_both_ways(tmp_path):
    path = tmp_path / "t.csv"
    write_contours_csv(FR, path, times={"2": 0.5, "9": 1.25})
    assert path.read_text().splitlines()[0] == "x_mm,y_mm,frame,time_s"
    f = read_frames(path)
    assert f.times_s == (0.5, None, 1.25)
    _same(f, path)
    for k in FR:
        np.testing.assert_array_equal(f.as_dict()[k], FR[k])
    # a Frames object is written with its own times; without times no time_s column
    again = tmp_path / "again.csv"
    write_contours_csv(f, again)
    assert read_frames(again).times_s == (0.5, None, 1.25)
    write_contours_csv(FR, tmp_path / "plain.csv")
    assert (tmp_path / "plain.csv").read_text().startswith("x_mm,y_mm,frame\n")
    assert read_frames(tmp_path / "plain.csv").times_s == (None, None, None)
    one = tmp_path / "one.csv"  # a single contour with a time
    one.write_text("x_mm,y_mm,time_s\n" + "".join(f"{x},{y},3.5\n" for x, y in FR["2"]))
    assert read_frames(one).times() == {"0": 3.5}
    with pytest.raises(InputError, match="frame 2: time 'soon' is not a finite"):
        write_contours_csv(FR, tmp_path / "bad.csv", times={"2": "soon"})
    assert not (tmp_path / "bad.csv").exists()
    bad = tmp_path / "bad_time.csv"
    bad.write_text(path.read_text().replace(",0.5\n", ",soon\n", 1))
    with pytest.raises(InputError, match=r"bad_time\.csv, line 2: time_s is 'soon', not a "):
        read_frames(bad)


def test_convert_writes_the_times(tmp_path, capsys):
    src = rs.write_dlc_csv(tmp_path / "dlc.csv", FR, **PX)
    out = tmp_path / "c.csv"
    assert main(["convert", str(src), "--out", str(out), "--mm-per-px", "0.2",
                 "--origin-px", "300,200", "--fps", "25"]) == 0
    assert "3 contour(s), 60 points, 3 with times" in capsys.readouterr().out
    assert read_frames(out).times_s == (0.0, 0.04, 0.08)
    gc = rs.write_getcontours(tmp_path / "g.txt", FR, fps=50.0)
    assert main(["convert", str(gc), "--out", str(out)]) == 0
    assert read_frames(out).times() == {"2": 0.04, "5": 0.1, "9": 0.18}
    assert main(["convert", str(gc), "--out", str(out), "--fps", "0"]) == 2
    assert "fps must be" in capsys.readouterr().err
