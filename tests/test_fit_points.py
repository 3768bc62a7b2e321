"""Sparse sensors (EMA) -> the whole tongue: fitting.fit_points / fit_points_sequence.

Held-out test: 8 poses of the bundled speaker are taken out of it; the rest is the speaker
the fit uses (its anatomy and its poses' prior); sensors are read off each held-out pose's
dorsal outline at their attachment distances, and the fitted tongue is compared with the
whole held-out outline (root to tip).  Every call uses 8 frames or fewer, so that one
compiled program serves the whole module.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import fitting
from fitting import two_sided
from fitting._points import contour_points_at
from fitting._points_cli import parse_sensors, sensor_points
from jtongue import InputError, presets
from jtongue.geometry import dorsal_outline
from jtongue.speaker import Speaker

THREE = {"TT": 10.0, "TB": 30.0, "TD": 45.0}
TWO = {"TT": 10.0, "TD": 45.0}


@pytest.fixture(scope="module")
def held_out():
    sp = presets.speaker()
    held = sp.names[3::24]
    assert len(held) == 8
    keep = {n: sp.pose(n) for n in sp.names if n not in held}
    sub = Speaker(sp.anatomy, keep, sp.palate, name="held-out", volume_scale=sp.volume_scale)
    contours = [dorsal_outline(sp.params(n)) for n in held]
    return SimpleNamespace(speaker=sub, names=held, contours=contours)


def _sensors(contours, att):
    return np.array([contour_points_at(c, list(att.values())) for c in contours])


@pytest.fixture(scope="module")
def fits3(held_out):
    pts = _sensors(held_out.contours, THREE)
    return pts, fitting.fit_points_sequence(pts, list(THREE), speaker=held_out.speaker)


@pytest.fixture(scope="module")
def fits2(held_out):
    pts = _sensors(held_out.contours, TWO)
    return fitting.fit_points_sequence(pts, list(TWO), speaker=held_out.speaker)


def _rms(fits, contours):
    return np.array([two_sided(r.params, c)[0] for r, c in zip(fits, contours, strict=True)])


def test_three_sensors_recover_held_out_shapes(held_out, fits3):
    _, fits = fits3
    rms = _rms(fits, held_out.contours)
    assert all(r.converged for r in fits), [r.message for r in fits]
    assert np.median(rms) <= 1.5, rms
    assert rms.max() < 5.0, rms
    for r in fits:  # the sensors themselves are met closely
        assert r.rms_mm < 0.5
        assert np.all(np.isfinite(r.outline_std_mm))
        assert set(r.std) == set(fitting._points.POSE_NAMES[:8])


def test_two_sensors_finite_and_less_certain(held_out, fits2, fits3):
    _, fits = fits3
    rms2, rms3 = _rms(fits2, held_out.contours), _rms(fits, held_out.contours)
    assert np.all(np.isfinite(rms2))
    assert np.mean(rms2) >= np.mean(rms3) - 0.05
    std2 = np.mean([r.outline_std_mm.mean() for r in fits2])
    std3 = np.mean([r.outline_std_mm.mean() for r in fits])
    assert std2 > std3


def test_std_larger_away_from_sensors(fits3):
    _, fits = fits3
    for r in fits:
        outline = r.model_contour_mm  # root -> tip
        back = outline[::-1]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(back, axis=0), axis=1))])
        std = r.outline_std_mm[::-1]
        near = std[(s > 8) & (s < 47)].mean()  # the dorsum between TT and TD
        far = std[s > s[-1] - 15].mean()  # the root, 50+ mm from the last sensor
        assert far > 2 * near, (near, far)


def test_batch_equals_one_by_one(held_out, fits3):
    pts, fits = fits3
    for k in (0, 5):
        one = fitting.fit_points(dict(zip(THREE, pts[k], strict=True)),
                                 speaker=held_out.speaker)
        a = np.array([float(v) for v in one.params.as_vector()])
        b = np.array([float(v) for v in fits[k].params.as_vector()])
        np.testing.assert_allclose(a, b, atol=1e-9, rtol=0)
        np.testing.assert_allclose(one.outline_std_mm, fits[k].outline_std_mm, atol=1e-9)


def test_bad_input_raises(held_out):
    sp = held_out.speaker
    with pytest.raises(InputError, match="at least 2"):
        fitting.fit_points({"TT": (0.0, 0.0)}, speaker=sp)
    with pytest.raises(InputError, match="unknown sensor"):
        fitting.fit_points({"TT": (-10.0, 0.0), "XX": (-30.0, 5.0)}, speaker=sp)
    with pytest.raises(InputError, match="finite"):
        fitting.fit_points({"TT": (np.nan, 0.0), "TD": (-30.0, 5.0)}, speaker=sp)
    with pytest.raises(InputError, match="attachments"):
        fitting.fit_points({"TT": (-10.0, 0.0), "XX": (-30.0, 5.0)}, speaker=sp,
                           attachments={"XX": -3})
    with pytest.raises(InputError, match="shape"):
        fitting.fit_points_sequence(np.zeros((4, 3, 2)), ["TT", "TD"], speaker=sp)
    with pytest.raises(InputError, match="sensor_std_mm"):
        fitting.fit_points({"TT": (-10.0, 0.0), "TD": (-30.0, 5.0)}, speaker=sp,
                           sensor_std_mm=0.0)


def test_degenerate_input_is_a_value(held_out, fits3):
    sp = held_out.speaker
    pts, _ = fits3
    frames = pts[:4].copy()
    frames[0, 1] = frames[0, 0]  # coincident sensors
    frames[1] = [[500.0, 500.0]] * 3  # far outside any tongue, all at one point
    frames[2, 2] = np.nan  # a dropped sample: that sensor is left out
    frames[3] = np.nan  # no sensor at all in this frame
    with pytest.warns(UserWarning, match=r"frame 1\): the fitted tongue lies .* outside"):
        rs = fitting.fit_points_sequence(frames, list(THREE), speaker=sp)
    assert rs[1].notes and not rs[0].notes
    for r in rs:
        assert np.all(np.isfinite(np.array([float(v) for v in r.params.as_vector()])))
        assert np.all(np.isfinite(r.model_contour_mm))
        assert np.all(np.isfinite(r.outline_std_mm))
    assert rs[2].converged and len(rs[2].target_to_model_mm) == 3
    assert not rs[3].converged and "sensors" in rs[3].message
    # a user-named sensor with its attachment fits like the built-in name
    r = fitting.fit_points({"TT": pts[0, 0], "blade": pts[0, 1], "TD": pts[0, 2]},
                           speaker=sp, attachments={"blade": 30.0})
    assert r.rms_mm < 0.5


def test_parse_sensors_and_sensor_points():
    assert parse_sensors("TT=ch3, TB=ch4,TD=ch5") == {"TT": "ch3", "TB": "ch4", "TD": "ch5"}
    for bad in ("", "TT", "TT=ch3", "TT=ch3,TT=ch4", "TT=ch3,TB=ch3", "TT=,TB=ch4",
                "1T=ch3,TB=ch4"):
        with pytest.raises(InputError, match="--sensors"):
            parse_sensors(bad)
    from fitting.readers import SensorRecording

    pos = np.arange(2 * 4 * 3, dtype=float).reshape(2, 4, 3)
    rec = SensorRecording(times_s=np.array([0.0, 0.01]), names=("ref", "tip", "mid", "back"),
                          positions_mm=pos, sample_rate_hz=100.0, source="rec.pos",
                          format="test")
    got = sensor_points(rec, parse_sensors("TT=tip,TD=ch4"))
    np.testing.assert_array_equal(got, pos[:, [1, 3]][:, :, :2])
    with pytest.raises(InputError, match="no channel"):
        sensor_points(rec, {"TT": "ch9", "TD": "back"})
