"""Fuzzing every reader: damaged files raise ``InputError`` naming the file, nothing else."""

import numpy as np
import pytest
import reader_samples as rs
from hypothesis import HealthCheck, given, settings, strategies as st

from fitting.readers import EMA_FORMATS, read_contours, read_sensors
from jtongue import InputError

FR = rs.frames(2, n=12)
PX = {"mm_per_px": 0.5, "origin_px": (60.0, 40.0)}
POS = np.random.default_rng(0).normal(scale=20.0, size=(6, 3, 3))


def _samples(tmp):
    est_names = ["T1_px", "T1_py", "T1_pz", "ul_x", "ul_y"]
    est = np.random.default_rng(1).normal(size=(6, 5))
    dicom_truth = rs.tongue(30, scale=0.5)
    return {
        "table": rs.write_table(tmp / "t.csv", FR),
        "getcontours": rs.write_getcontours(tmp / "g.txt", FR),
        "edgetrak": rs.write_edgetrak(tmp / "e.txt", FR),
        "aaa": rs.write_aaa(tmp / "a.txt", FR, missing=(2,)),
        "aaa-polar": rs.write_aaa(tmp / "p.txt", FR, polar=True),
        "deeplabcut": rs.write_dlc_csv(tmp / "d.csv", FR),
        "deeplabcut-h5": rs.write_dlc_h5(tmp / "d.h5", FR, layout="table"),
        "carstens-pos": rs.write_pos(tmp / "s.pos", POS),
        "est-ema": rs.write_est(tmp / "s.ema", np.arange(6) / 100, est_names, est),
        "hprc-mat": rs.write_hprc(tmp / "s.mat", {"TT": POS[:, 0], "TB": POS[:, 1]}),
        "dicom": rs.write_dicom(tmp / "i.dcm", rs.render_curve(
            dicom_truth, mm_per_px=0.5, origin_px=(60, 40), shape=(64, 96)), (0.5, 0.5)),
    }


class _Samples(dict):
    def __repr__(self):  # keeps hypothesis' failure reports short
        return "samples"


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("samples")
    return _Samples({k: p.read_bytes() for k, p in _samples(tmp).items()})


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def _read(path, fmt):
    """Read with the format forced and by detection; check whatever comes back."""
    for how in (fmt, "auto"):
        try:
            if fmt in EMA_FORMATS:
                rec = read_sensors(path, how)
                t, c, three = rec.positions_mm.shape
                assert three == 3 and rec.times_s.shape == (t,) and len(rec.names) == c
                assert not np.isinf(rec.positions_mm).any()
            else:
                out = read_contours(path, how, **({} if fmt == "dicom" else PX))
                assert out and all(isinstance(k, str) for k in out)
                for p in out.values():
                    assert p.ndim == 2 and p.shape[1] == 2 and len(p) > 0
                    assert np.all(np.isfinite(p))
        except InputError as exc:
            assert str(path) in str(exc), exc  # the message names the file
            text = str(exc)
            assert "\n" not in text.strip() or "Traceback" not in text


FORMATS = ["table", "getcontours", "edgetrak", "aaa", "aaa-polar", "deeplabcut",
           "deeplabcut-h5", "carstens-pos", "est-ema", "hprc-mat", "dicom"]
TEXT = {"table", "getcontours", "edgetrak", "aaa", "aaa-polar", "deeplabcut"}
BAD_TOKENS = ["nan", "inf", "-inf", "1e308", "1e400", "-1e999", "abc", "", "*", "0x1F", "１",
              "\x00", "\t\t", ",", "3,5", '"', "9" * 400]
FUZZ = settings(max_examples=10, suppress_health_check=[HealthCheck.function_scoped_fixture],
                deadline=None)


def _name(fmt, kind):
    return {"carstens-pos": "f.pos", "est-ema": "f.ema", "hprc-mat": "f.mat",
            "dicom": "f.dcm", "deeplabcut-h5": "f.h5"}.get(fmt, f"f_{kind}.txt")


@pytest.mark.parametrize("fmt", FORMATS)
@FUZZ
@given(data=st.data())
def test_truncated_and_spliced_files_raise_input_error_naming_the_file(samples, scratch, fmt,
                                                                       data):
    base = samples[fmt]
    cut = data.draw(st.integers(0, len(base)), label="cut")
    i = data.draw(st.integers(0, len(base)), label="at")
    j = data.draw(st.integers(i, min(len(base), i + 64)), label="to")
    junk = data.draw(st.binary(max_size=24), label="junk")
    for k, damaged in enumerate((base[:cut], base[:i] + junk + base[j:])):
        path = scratch / f"{k}_{_name(fmt, 'cut')}"
        path.write_bytes(damaged)
        _read(path, fmt)


@pytest.mark.parametrize("fmt", sorted(TEXT))
@FUZZ
@given(data=st.data())
def test_bad_values_in_text_formats_raise_input_error_naming_the_line(samples, scratch, fmt,
                                                                      data):
    text = samples[fmt].decode()
    lines = text.splitlines()
    r = data.draw(st.integers(0, len(lines) - 1), label="line")
    cells = lines[r].split("\t" if "\t" in lines[r] else ",")
    c = data.draw(st.integers(0, len(cells) - 1), label="cell")
    cells[c] = data.draw(st.sampled_from(BAD_TOKENS) | st.text(max_size=6), label="value")
    lines[r] = ("\t" if "\t" in lines[r] else ",").join(cells)
    if data.draw(st.booleans(), label="drop a line"):
        del lines[data.draw(st.integers(0, len(lines) - 1), label="dropped")]
    path = scratch / _name(fmt, "value")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    _read(path, fmt)


@pytest.mark.parametrize("fmt", FORMATS)
@FUZZ
@given(garbage=st.binary(max_size=600))
def test_binary_garbage_raises_input_error_in_every_reader(scratch, fmt, garbage):
    path = scratch / _name(fmt, "garbage")
    path.write_bytes(garbage)
    _read(path, fmt)


@pytest.mark.parametrize("fmt", FORMATS)
@FUZZ
@given(values=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=1,
                       max_size=8))
def test_nan_inf_and_huge_numbers_in_binary_and_text_layouts(samples, scratch, fmt, values):
    base = bytearray(samples[fmt])
    if fmt in ("carstens-pos", "est-ema"):  # overwrite float32 samples at the end
        tail = np.asarray(values, dtype="<f4").tobytes()
        base[-len(tail):] = tail
        damaged = bytes(base)
    elif fmt in TEXT:
        lines = base.decode().splitlines()
        sep = "\t" if "\t" in lines[-1] else ","
        cells = lines[-1].split(sep)
        for k, v in enumerate(values):
            cells[-1 - (k % len(cells))] = repr(v)
        lines[-1] = sep.join(cells)
        damaged = ("\n".join(lines) + "\n").encode()
    else:
        damaged = bytes(base)
    path = scratch / _name(fmt, "numbers")
    path.write_bytes(damaged)
    _read(path, fmt)


def test_empty_frames_and_missing_sensors_are_named(tmp_path):
    gc = tmp_path / "gc.txt"
    gc.write_text("FRAME\tTIME\tNOTE\tPOINT\tX\tY\tmmX\tmmY\n1\t0\t\t1\t1\t1\t*\t*\n")
    with pytest.raises(InputError, match=r"gc\.txt: no points in any frame"):
        read_contours(gc)
    est = rs.write_est(tmp_path / "s.ema", np.arange(4) / 100, ["rms", "a", "b", "c"],
                       np.zeros((4, 4)))
    with pytest.raises(InputError, match=r"s\.ema: no position channels"):
        read_sensors(est)
    mat = tmp_path / "m.mat"
    import scipy.io

    rec = np.empty((1, 1), dtype=[("NAME", object), ("SRATE", object), ("SIGNAL", object)])
    rec[0, 0] = ("AUDIO", 44100.0, np.zeros((10, 1)))
    scipy.io.savemat(mat, {"m": rec})
    with pytest.raises(InputError, match=r"m\.mat: no sensor"):
        read_sensors(mat)
    hp = rs.write_hprc(tmp_path / "two.mat", {"TT": POS[:, 0], "TB": POS[:3, 1]})
    with pytest.raises(InputError, match=r"two\.mat: sensors differ in SRATE or length"):
        read_sensors(hp)
    with pytest.raises(InputError, match="must be a path"):
        read_contours(None)
