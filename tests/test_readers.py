"""The lab-format readers: detection by content, keys, units, order, EMA, CLI convert / fit."""

import json

import numpy as np
import pytest
import reader_samples as rs

import fitting
import jtongue
from fitting.readers import FORMATS, detect, read_contours, read_sensors, write_contours_csv
from jtongue import InputError
from jtongue.cli import main

PX = {"mm_per_px": 0.2, "origin_px": (300.0, 200.0)}
FR = rs.frames(3)


def _close(out, truth, atol):
    assert list(out) == list(truth)
    for k in truth:
        np.testing.assert_allclose(out[k], truth[k], atol=atol)


# name, writer, reader keywords, expected keys, tolerance (mm: the writers' decimals)
CASES = {
    "table": (lambda p: rs.write_table(p, FR), {}, None, 1e-12),
    "getcontours": (lambda p: rs.write_getcontours(p, FR), {}, None, 1e-12),
    "edgetrak": (lambda p: rs.write_edgetrak(p, FR), PX, None, 2e-4),
    "aaa": (lambda p: rs.write_aaa(p, FR), {}, "aaa", 1e-4),
    "aaa-polar": (lambda p: rs.write_aaa(p, FR, polar=True),
                  {"probe_origin_mm": (0.0, -60.0)}, "aaa", 1e-2),
    "deeplabcut": (lambda p: rs.write_dlc_csv(p, FR), PX, "index", 1e-12),
    "deeplabcut-h5": (lambda p: rs.write_dlc_h5(p, FR), PX, "index", 1e-12),
}


@pytest.mark.parametrize("fmt", list(CASES))
def test_every_contour_format_is_told_by_its_content_and_read_in_mm(tmp_path, fmt):
    write, kw, keys, atol = CASES[fmt]
    path = write(tmp_path / "recording.dat")  # the suffix says nothing
    assert detect(path, path.read_bytes()) == fmt
    for how in ("auto", fmt):
        out = read_contours(path, how, **kw)
        if keys == "aaa":  # speaker/prompt/time metadata columns joined
            truth = {f"Smith/word {k}/{int(k) * 0.01:.3f}": v for k, v in FR.items()}
        elif keys == "index":  # DeepLabCut: the frame index
            truth = {str(i): v for i, v in enumerate(FR.values())}
        else:
            truth = FR
        _close(out, truth, atol)
        assert all(v.dtype == np.float64 and v.flags.c_contiguous for v in out.values())


def test_the_formats_table_describes_every_format():
    assert set(FORMATS) == {"table", "getcontours", "edgetrak", "aaa", "aaa-polar",
                            "deeplabcut", "deeplabcut-h5", "image", "dicom", "carstens-pos",
                            "est-ema", "hprc-mat"}
    assert all(len(d) > 20 for d in FORMATS.values())
    with pytest.raises(InputError, match="unknown format 'xls'.*getcontours"):
        read_contours("whatever.csv", "xls")


C = rs.tongue(12)
CL = [(float(x), float(y)) for x, y in C]


@pytest.mark.parametrize("text, units, scale", [
    ("x_mm,y_mm\n{rows}", None, 1.0),
    ("x\ty\n{rows_tab}", None, 1.0),
    ("X;Y\n{rows_semi}", None, 1.0),
    ("mmX mmY\n{rows_space}", None, 1.0),
    ("{rows_space}", None, 1.0),
    ("# a comment\n\n{rows}", None, 1.0),
    ("x_cm,y_cm\n{rows}", None, 10.0),
    ("x,y\n{rows}", "cm", 10.0),
    ("x,y\n{rows}", "m", 1000.0),
])
def test_plain_tables_in_every_delimiter_and_header_variant(tmp_path, text, units, scale):
    rows = {"rows": "\n".join(f"{x!r},{y!r}" for x, y in CL),
            "rows_tab": "\n".join(f"{x!r}\t{y!r}" for x, y in CL),
            "rows_semi": "\n".join(f"{x!r};{y!r}" for x, y in CL),
            "rows_space": "\n".join(f"{x!r}   {y!r}" for x, y in CL)}
    path = tmp_path / "c.txt"
    path.write_text(text.format(**rows) + "\n")
    out = read_contours(path, units=units)
    assert list(out) == ["0"]  # one contour: key "0"
    np.testing.assert_allclose(out["0"], C * scale, rtol=1e-15)


def test_frames_are_keyed_by_name_in_numeric_order_and_header_less_third_column(tmp_path):
    path = tmp_path / "seq.csv"
    rs.write_table(path, {"10": C, "2": C + 1, "9": C + 2})
    assert list(read_contours(path)) == ["2", "9", "10"]
    named = rs.write_table(tmp_path / "named.csv", {"oo": C, "ah": C + 1})
    assert list(read_contours(named)) == ["oo", "ah"]  # order of appearance
    bare = tmp_path / "bare.txt"
    bare.write_text("".join(f"{x} {y} {k}\n" for k in (1, 0) for x, y in C))
    assert list(read_contours(bare)) == ["0", "1"]


def test_pixels_need_mm_per_px_and_flip_rows_upwards(tmp_path):
    path = rs.write_edgetrak(tmp_path / "e.txt", FR)
    with pytest.raises(InputError, match=r"e.txt is in pixels: give mm_per_px \(--mm-per-px\)"):
        read_contours(path)
    px = tmp_path / "px.csv"
    px.write_text("x_px,y_px\n100,50\n110,40\n")
    np.testing.assert_allclose(read_contours(px, mm_per_px=0.5, origin_px=(100, 100))["0"],
                               [[0.0, 25.0], [5.0, 30.0]])
    np.testing.assert_allclose(read_contours(px, mm_per_px=0.5)["0"], [[50, -25], [55, -20]])
    mm = rs.write_table(tmp_path / "mm.csv", {"1": C})
    with pytest.raises(InputError, match="in mm, not pixels: mm_per_px does not apply"):
        read_contours(mm, mm_per_px=0.2)
    np.testing.assert_allclose(read_contours(mm, units="px", mm_per_px=2.0)["1"],
                               C * [2, -2])
    for bad in ({"units": "inch"}, {"units": "px", "mm_per_px": -1},
                {"units": "px", "mm_per_px": 1, "origin_px": (1, "a")}):
        with pytest.raises(InputError):
            read_contours(mm, **bad)


def test_getcontours_long_pixels_points_order_and_missing_values(tmp_path):
    px_only = rs.write_getcontours(tmp_path / "g.txt", FR, mm_columns=False)
    _close(read_contours(px_only, **PX), FR, 2e-4)
    # rows out of POINT order and a frame's missing mm values
    lines = rs.write_getcontours(tmp_path / "h.txt", {"3": C}).read_text().splitlines()
    body = lines[1:]
    body[4] = "\t".join(body[4].split("\t")[:6] + ["", ""])
    path = tmp_path / "shuffled.txt"
    path.write_text("\n".join([lines[0], *body[::-1]]) + "\n")
    np.testing.assert_allclose(read_contours(path)["3"], np.delete(C, 4, axis=0))


def test_aaa_missing_values_header_less_rows_and_tip_to_root_order(tmp_path):
    path = rs.write_aaa(tmp_path / "a.txt", FR, missing=(0, 7), header=False)
    out = read_contours(path)
    keep = np.delete(np.arange(40), [39, 32])  # fan lines 0 and 7 counted from the tip
    np.testing.assert_allclose(out["Smith/word 2/0.020"], FR["2"][keep], atol=1e-4)
    root_first = rs.write_aaa(tmp_path / "b.txt", FR, tip_first=False)
    assert read_contours(root_first)["Smith/word 1/0.010"][0, 0] < -40  # root stays first
    polar = rs.write_aaa(tmp_path / "p.txt", FR, polar=True, header=False)
    assert detect(polar, polar.read_bytes()) == "aaa"  # no header: cannot tell polar
    out = read_contours(polar, "aaa-polar", probe_origin_mm=(0.0, -60.0))
    np.testing.assert_allclose(out["Smith/word 1/0.010"], FR["1"], atol=1e-2)
    dup = tmp_path / "dup.txt"
    dup.write_text("\n".join(["s\tw\t" + "\t".join(f"{x:.3f}\t{y:.3f}" for x, y in C)] * 2))
    assert list(read_contours(dup)) == ["s/w", "s/w #2"]


def test_deeplabcut_likelihood_threshold_and_labelled_data(tmp_path):
    path = rs.write_dlc_csv(tmp_path / "d.csv", FR, low=((0, 3), (0, 5)), **PX)
    out = read_contours(path, **PX)
    np.testing.assert_allclose(out["0"], np.delete(FR["1"], [3, 5], axis=0), atol=1e-12)
    assert len(read_contours(path, min_likelihood=0.0, **PX)["0"]) == 40
    for layout in ("fixed", "table"):
        h5 = rs.write_dlc_h5(tmp_path / f"d_{layout}.h5", FR, layout=layout, low=((1, 0),), **PX)
        assert len(read_contours(h5, **PX)["1"]) == 39
    # labelled data: x, y only, image paths as the index (three index columns)
    cols = rs.dlc_columns(12)[::3]
    lab = tmp_path / "CollectedData_me.csv"
    px = rs.to_px(C, 0.2, (300, 200))
    lab.write_text("\n".join([
        ",".join(["scorer", "", ""] + ["me"] * 24),
        ",".join(["bodyparts", "", ""] + [c[1] for c in cols for _ in "xy"]),
        ",".join(["coords", "", ""] + ["x", "y"] * 12),
        ",".join(["labeled-data", "vid", "img001.png"] + [repr(float(v)) for v in px.ravel()])]))
    out = read_contours(lab, **PX)
    assert list(out) == ["labeled-data/vid/img001.png"]
    np.testing.assert_allclose(out["labeled-data/vid/img001.png"], C, atol=1e-12)
    with pytest.raises(InputError, match=r"empty\.csv: no points in any frame"):
        read_contours(rs.write_dlc_csv(tmp_path / "empty.csv", {"1": C}, low=tuple(
            (0, k) for k in range(12))), **PX)


POS = np.random.default_rng(0).normal(scale=20.0, size=(30, 5, 3))


@pytest.mark.parametrize("version", [1, 2, 3])
def test_carstens_pos_versions_and_the_header_less_ag500(tmp_path, version):
    path = rs.write_pos(tmp_path / f"v{version}.dat", POS, version=version, rate_hz=250)
    rec = read_sensors(path)
    assert (rec.format, rec.names, rec.sample_rate_hz) == ("carstens-pos",
                                                            ("ch1", "ch2", "ch3", "ch4", "ch5"),
                                                            250.0)
    np.testing.assert_allclose(rec.positions_mm, POS, atol=1e-5)
    np.testing.assert_allclose(rec.times_s, np.arange(30) / 250)
    np.testing.assert_allclose(rec.sensor("ch2"), POS[:, 1], atol=1e-5)
    ag500 = np.random.default_rng(1).normal(size=(20, 12, 3))
    raw = rs.write_pos(tmp_path / "old.pos", ag500, header=False)
    rec = read_sensors(raw)
    assert (rec.sample_rate_hz, len(rec.names)) == (200.0, 12)
    np.testing.assert_allclose(rec.positions_mm, ag500, atol=1e-6)
    other = tmp_path / "old.bin"
    other.write_bytes(raw.read_bytes())
    assert read_sensors(other, "carstens-pos").positions_mm.shape == (20, 12, 3)
    with pytest.raises(InputError, match="binary data of no known format"):
        read_sensors(other)


@pytest.mark.parametrize("binary, big", [(True, False), (True, True), (False, False)])
def test_est_track_ema_binary_either_byte_order_and_ascii(tmp_path, binary, big):
    names = ["T1_px", "T1_py", "T1_pz", "T1_ox", "T1_oy", "ul_x", "ul_y"]
    values = np.random.default_rng(2).normal(scale=10.0, size=(25, len(names)))
    values[3, 1] = np.nan  # mngu0 marks lost samples NaN
    times = np.arange(25) / 200.0
    rec = read_sensors(rs.write_est(tmp_path / "utt.ema", times, names, values,
                                    binary=binary, big_endian=big))
    assert rec.names == ("T1", "ul") and rec.format == "est-ema"
    assert rec.sample_rate_hz == pytest.approx(200.0, rel=1e-6)
    np.testing.assert_allclose(rec.positions_mm[:, 0], values[:, :3], atol=1e-4)
    np.testing.assert_allclose(rec.positions_mm[:, 1, :2], values[:, 5:7], atol=1e-4)
    assert np.all(rec.positions_mm[:, 1, 2] == 0.0)  # 2-D sensor: z = 0
    assert np.isnan(rec.positions_mm[3, 0, 1])
    np.testing.assert_allclose(rec.times_s, times, atol=1e-6)
    cm = read_sensors(tmp_path / "utt.ema", units="cm")
    np.testing.assert_allclose(cm.positions_mm, rec.positions_mm * 10)


def test_hprc_mat_sensors_by_name_without_the_audio(tmp_path):
    path = rs.write_hprc(tmp_path / "F01_B01_S01_R01_N.mat", {"TT": POS[:, 0], "TB": POS[:, 1],
                                                              "UL": POS[:, 2]})
    rec = read_sensors(path)
    assert rec.names == ("TT", "TB", "UL") and rec.sample_rate_hz == 100.0
    np.testing.assert_allclose(rec.positions_mm, POS[:, :3])
    assert rec.times_s[-1] == pytest.approx(0.29)


def test_ema_files_are_refused_as_contours_and_contours_as_ema(tmp_path):
    path = rs.write_pos(tmp_path / "s.pos", POS)
    with pytest.raises(InputError, match=r"channels ch1, ch2, ch3, ch4, ch5; fit it with "
                                         r"fitting.fit_points or `jtongue fit FILE --sensors"):
        read_contours(path)
    with pytest.raises(InputError, match=r"not an EMA recording"):
        read_sensors(rs.write_table(tmp_path / "t.csv", FR))
    assert fitting.SensorRecording is type(read_sensors(path))


def test_dicom_image_is_digitised_with_its_pixel_spacing(tmp_path):
    import data_synthetic

    truth = rs.tongue(60)
    path = rs.write_dicom(tmp_path / "frame.dcm", rs.render_curve(truth), spacing_mm=(0.25, 0.25))
    out = read_contours(path, origin_px=(200, 120))
    assert list(out) == ["0"]
    d = data_synthetic.curve_distance(out["0"], truth)
    assert d.mean_to_truth < 0.05 and d.max_to_truth < 0.3
    assert out["0"][-1, 0] > out["0"][0, 0]  # root -> tip (anterior end last)


def test_write_contours_csv_round_trips_and_writes_nothing_on_failure(tmp_path):
    contours = {"ah, 1": C, "2": C + 1}
    out = tmp_path / "c.csv"
    write_contours_csv(contours, out)
    assert out.read_text().splitlines()[0] == "x_mm,y_mm,frame"
    back = read_contours(out)
    assert list(back) == list(contours)
    for k in contours:
        np.testing.assert_array_equal(back[k], contours[k])  # repr floats: exact
    with pytest.raises(InputError, match="does not exist"):
        write_contours_csv(contours, tmp_path / "no" / "c.csv")
    with pytest.raises(InputError, match="not finite"):
        write_contours_csv({"1": np.array([[np.nan, 1.0]])}, tmp_path / "d.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.csv"]


def test_convert_command_normalises_any_format_and_refuses_bad_input(tmp_path, capsys):
    src = rs.write_dlc_csv(tmp_path / "dlc.csv", FR, **PX)
    out = tmp_path / "contours.csv"
    assert main(["convert", str(src), "--out", str(out), "--mm-per-px", "0.2",
                 "--origin-px", "300,200"]) == 0
    assert "(deeplabcut): 3 contour(s), 120 points" in capsys.readouterr().out
    _close(read_contours(out), {str(i): v for i, v in enumerate(FR.values())}, 1e-12)
    for args, message in [
        ([str(src)], "in pixels: give mm_per_px"),
        ([str(rs.write_pos(tmp_path / "s.pos", POS))], "EMA recording"),
        ([str(src), "--format", "aaa", "--mm-per-px", "1"], "no AAA header"),
        ([str(tmp_path / "missing.csv")], "does not exist"),
    ]:
        bad = tmp_path / "bad.csv"
        assert main(["convert", *args, "--out", str(bad)]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
        assert not bad.exists()
    assert main(["convert", str(src), "--out", str(tmp_path / "c.txt")]) == 2
    with pytest.raises(SystemExit):
        main(["convert", str(src), "--out", str(out), "--format", "xls"])


def test_fit_reads_a_getcontours_sequence_and_prints_a_json_list(tmp_path, capsys):
    import data_synthetic

    c = data_synthetic.model_contour(jtongue.ShapeParams.default().replace(a2=0.9))[::4]
    path = rs.write_getcontours(tmp_path / "gc.txt", {"4": c, "7": c + [1.0, 0.0]})
    assert main(["fit", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [d["frame"] for d in doc] == ["4", "7"]
    assert all(d["converged"] and d["rms_mm"] < 0.05 for d in doc)
    assert doc[1]["params"]["x0"] - doc[0]["params"]["x0"] == pytest.approx(1.0, abs=0.01)
    assert main(["fit", str(path), "--format", "deeplabcut"]) == 2
    assert "scorer" in capsys.readouterr().err


def test_rows_with_extra_fields_are_refused_unless_the_extras_are_empty(tmp_path):
    rows = [f"{x!r},{y!r}" for x, y in CL]
    rows[5] += ",7"
    path = tmp_path / "long.csv"
    path.write_text("x_mm,y_mm\n" + "\n".join(rows) + "\n")
    with pytest.raises(InputError, match=r"long\.csv, line 7: 3 fields where data rows have 2"):
        read_contours(path)
    aaa = rs.write_aaa(tmp_path / "a.txt", FR).read_text().splitlines()
    trailing = tmp_path / "trailing.txt"
    trailing.write_text("\n".join([aaa[0]] + [line + "\t" for line in aaa[1:]]) + "\n")
    assert len(read_contours(trailing)) == 3
    bad = aaa[:2] + [aaa[2].rsplit("\t", 1)[0] + "\tinf"] + aaa[3:]
    (tmp_path / "bad.txt").write_text("\n".join(bad) + "\n")
    with pytest.raises(InputError, match=r"bad\.txt, line 3: a spline value is infinite"):
        read_contours(tmp_path / "bad.txt")


def test_a_deeplabcut_csv_written_by_deeplabcut_itself(recwarn):
    # DeepLabCut's example output (tests/data/README.md gives the source)
    from pathlib import Path

    path = Path(__file__).parent / "data" / "deeplabcut_reachingvideo1short.csv"
    assert detect(path, path.read_bytes()) == "deeplabcut"
    every = read_contours(path, mm_per_px=0.1, min_likelihood=0.0)
    assert list(every) == [str(i) for i in range(12)]
    assert all(len(p) == 4 for p in every.values())  # bodypart1-3, objectA
    np.testing.assert_allclose(every["0"][0], [78.65689558982849, -1.198408342897892])
    likely = read_contours(path, mm_per_px=0.1)  # p >= 0.6: frame 1 has no such point
    assert "1" not in likely and len(likely["0"]) == 1 and len(likely["5"]) == 1
    assert "1 frame(s) without points left out (1)" in str(recwarn.pop().message)


def test_an_image_with_its_sidecar_is_digitised_under_key_0():
    import data_synthetic

    png = data_synthetic.dataset_path("clean/IY.png")
    out = read_contours(png)
    assert list(out) == ["0"] and detect(png, png.read_bytes()) == "image"
    assert data_synthetic.curve_distance(out["0"], data_synthetic.load_truth(png)
                                         ).mean_to_truth < 0.1
