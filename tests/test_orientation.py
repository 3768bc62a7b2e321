"""Orientation and frame checks: mirrored contours refused, orient_contour, palate-frame notes."""

from __future__ import annotations

import argparse
import warnings

import numpy as np
import pytest

import fitting
from data_synthetic import maeda, model, outlines
from fitting._orient import mirrored, orient_contour, palate_frame_notes
from fitting._points_cli import add_orientation_options, apply_orientation
from jtongue import InputError, Palate


@pytest.fixture(scope="module")
def figure4():
    return outlines.vowel_outlines(spacing_mm=1.0)


def _real_contours(figure4):
    out = {f"figure4 {k}": v for k, v in figure4.items()}
    out.update({f"maeda {k}": v for k, v in maeda.contours().items()})
    out.update({f"random {s}": model.model_contour(model.random_params(s), spacing_mm=1.0)
                for s in range(12)})
    return out


def test_mirror_detection_on_real_contours(figure4):
    contours = _real_contours(figure4)
    for name, c in contours.items():
        assert not mirrored(c), name
        assert not mirrored(c[::-1]), name  # either order
        assert mirrored(c * [-1.0, 1.0]), name
        assert mirrored((c * [-1.0, 1.0])[::-1]), name
    # a contour cut short at both ends does not say which end is the root: never refused
    flat = np.column_stack([np.linspace(-40, 0, 30), 5 * np.sin(np.linspace(0, np.pi, 30))])
    assert not mirrored(flat) and not mirrored(flat * [-1.0, 1.0])


def test_mirrored_contour_refused_and_flipped_back(figure4):
    c = figure4["IY"]
    bad = c * [-1.0, 1.0]
    with pytest.raises(InputError, match="--flip-x"):
        fitting.fit_contour(bad)
    with pytest.raises(InputError, match="contour 1: .*--flip-x"):
        fitting.fit_contours([c, bad])
    ref = fitting.fit_contour(c)
    back = fitting.fit_contour(orient_contour(bad, flip_x=True))
    assert back.converged
    assert abs(back.rms_mm - ref.rms_mm) < 1e-6
    # the opt-out fits it as given (the backwards tongue of the issue)
    fitting.fit_contour(bad, check_orientation=False)


def test_rotate_and_occlusal_round_trip(figure4):
    c = figure4["AA"]
    r = orient_contour(orient_contour(c, rotate_deg=23.0), rotate_deg=-23.0)
    np.testing.assert_allclose(r, c, atol=1e-12)
    np.testing.assert_allclose(orient_contour(orient_contour(c, flip_x=True), flip_x=True), c)
    # data in a probe frame: rotated by 30 degrees and shifted; the occlusal plane's two
    # points (model frame: (-40, 0) and the incisal edge (0, 0)) move with them
    angle, shift = 30.0, np.array([12.0, -7.0])
    occ_model = np.array([[-40.0, 0.0], [0.0, 0.0]])
    probe = orient_contour(c, rotate_deg=angle) + shift
    occ_probe = orient_contour(occ_model, rotate_deg=angle) + shift
    np.testing.assert_allclose(orient_contour(probe, occlusal=occ_probe), c, atol=1e-9)
    # mirrored probe data: flip, then the occlusal plane given in the data's own frame
    probe_m = probe * [-1.0, 1.0]
    occ_m = occ_probe * [-1.0, 1.0]
    np.testing.assert_allclose(orient_contour(probe_m, flip_x=True, occlusal=occ_m), c,
                               atol=1e-9)
    three = np.column_stack([c, np.arange(len(c))])
    np.testing.assert_array_equal(orient_contour(three, rotate_deg=10.0)[:, 2], three[:, 2])
    with pytest.raises(InputError, match="occlusal"):
        orient_contour(c, occlusal=[[1.0, 2.0], [1.0, 2.0]])
    with pytest.raises(InputError, match="rotate_deg"):
        orient_contour(c, rotate_deg=float("nan"))
    parser = argparse.ArgumentParser()
    add_orientation_options(parser)
    args = parser.parse_args(["--flip-x", "--occlusal", "40,0,0,0"])
    got = apply_orientation(args, {"a": c * [-1.0, 1.0]})["a"]
    np.testing.assert_allclose(got, c, atol=1e-12)
    with pytest.raises(InputError, match="--occlusal"):
        apply_orientation(parser.parse_args(["--occlusal", "1,2,3"]), {"a": c})


def test_palate_frame_warning_only_when_out_of_frame(figure4):
    palate = Palate.default()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no note on the data in the palate's frame
        results = fitting.fit_contours(list(figure4.values()), palate=palate)
    assert all(not r.notes for r in results)
    # the rotated and shifted case: the contour crosses the palate, the fit is held inside
    moved = orient_contour(figure4["AA"], rotate_deg=-20.0) + np.array([10.0, 5.0])
    with pytest.warns(UserWarning, match="outside the palate"):
        r = fitting.fit_contour(moved, palate=palate)
    assert r.notes and "one frame" in r.notes[0]
    # a tongue well in front of the incisors
    ahead = figure4["IH"] + np.array([15.0, -12.0])
    assert any("in front of the incisal edge" in n
               for n in palate_frame_notes(ahead, palate))
