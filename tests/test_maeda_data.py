"""The committed Maeda set (data_synthetic/maeda): a real speaker's tongues and wall."""

import numpy as np
import pytest

import fitting
from data_synthetic import maeda
from fitting.io import read_contour_csv
from jtongue import InputError

#: How far a contour point may lie outside the wall (mm): maedeep clips the tongue to the wall
#: on every grid line, so only the 0.01 mm rounding of the CSVs remains (README).
WALL_TOLERANCE_MM = 0.05


def _arc(points):
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def _outside_wall_mm(points, wall):
    """Signed distance of each point from the wall polyline, positive beyond it.  The region
    inside is the wall closed in front of the incisor and below the pharynx; an even-odd test
    tells the side, the nearest segment the distance."""
    poly = np.vstack([wall, [wall[-1, 0] + 20.0, wall[-1, 1]],
                      [wall[-1, 0] + 20.0, wall[0, 1] - 100.0], [wall[0, 0], wall[0, 1] - 100.0]])
    x, y = points[:, :1], points[:, 1:]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        hits = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / (y1 - y0) + x0)
    inside = np.sum(hits, axis=1) % 2 == 1
    a, d = wall[:-1], np.diff(wall, axis=0)
    t = np.clip(np.einsum("pij,ij->pi", points[:, None] - a, d) / np.sum(d * d, axis=1), 0, 1)
    dist = np.min(np.linalg.norm(points[:, None] - (a + t[..., None] * d), axis=2), axis=1)
    return np.where(inside, -dist, dist)


def test_every_shape_has_a_contour_and_a_parameter_vector():
    names = maeda.names()
    assert names == [f"shape_{k:02d}" for k in range(40)] + ["neutral"]
    files = {p.stem for p in maeda.maeda_dir().glob("*.csv")} - {"wall", "params"}
    assert files == set(names)
    p = maeda.params()
    assert all(v.shape == (7,) for v in p.values())
    P = np.array([p[n] for n in names[:-1]])
    # jaw and the three tongue parameters uniform within +-2 std, lips and larynx at 0
    assert np.all(np.abs(P[:, :4]) <= 2.0) and np.all(P[:, 4:] == 0.0)
    assert np.all(P[:, :4].min(axis=0) < -1.5) and np.all(P[:, :4].max(axis=0) > 1.5)
    assert np.all(p["neutral"] == 0.0)


def test_contours_are_tongue_surfaces_in_mm_root_to_tip():
    for name, c in maeda.contours().items():
        assert c.ndim == 2 and c.shape[1] == 2 and len(c) >= 20, name
        assert np.all(np.isfinite(c)), name
        assert 60.0 <= _arc(c) <= 140.0, (name, _arc(c))
        root, tip = c[0], c[-1]
        assert tip[0] > root[0] + 30.0, name  # the tip is anterior
        assert root[1] < -20.0 < tip[1], name  # the root lies low in the pharynx
        assert -15.0 < tip[0] < 0.0, name  # the tip lies behind the upper incisor
        # one point per grid line: 5 mm apart along the parallel lines of the pharynx and the
        # front, closer on the polar lines in the mouth when the tongue nears their centre (1.8
        # mm at least); no gaps, no repeats
        step = np.linalg.norm(np.diff(c, axis=0), axis=1)
        assert np.all((step > 1.5) & (step < 7.5)), (name, step.min(), step.max())


def test_fitting_reads_the_csvs_as_the_loader_does():
    d = maeda.maeda_dir()
    for name in ("shape_00", "neutral"):
        np.testing.assert_array_equal(read_contour_csv(d / f"{name}.csv")[None],
                                      maeda.contour(name))
    np.testing.assert_array_equal(read_contour_csv(d / "wall.csv")[None], maeda.wall())


def test_wall_runs_from_the_pharynx_to_the_incisal_edge_at_the_origin():
    w = maeda.wall()
    assert len(w) >= 20 and np.all(np.isfinite(w))
    assert np.linalg.norm(w[-1]) < 0.5  # the upper incisal edge is the origin
    assert w[0, 0] < -50.0 and w[0, 1] == w[:, 1].min()  # posterior-inferior first
    assert w[-1, 0] == w[:, 0].max()  # nothing of the wall in front of the incisor
    top = w[np.argmax(w[:, 1])]
    assert -50.0 < top[0] < -20.0 and 15.0 < top[1] < 35.0  # the hard palate's vault


def test_contours_stay_inside_the_wall_and_some_touch_it():
    w = maeda.wall()
    out = {name: float(np.max(_outside_wall_mm(c, w))) for name, c in maeda.contours().items()}
    assert max(out.values()) <= WALL_TOLERANCE_MM, max(out.items(), key=lambda kv: kv[1])
    # maedeep clips the tongue to the wall: the configurations that push it through touch it
    touching = [n for n, v in out.items() if v > -WALL_TOLERANCE_MM]
    assert 1 <= len(touching) < len(out) // 2, touching
    assert out["neutral"] < -2.0


def test_wall_check_finds_a_point_beyond_the_palate():
    w = maeda.wall()
    c = maeda.contour("neutral").copy()
    assert np.max(_outside_wall_mm(c, w)) < 0
    top = np.argmax(w[:, 1])
    c[len(c) // 2] = w[top] + [0.0, 1.0]  # 1 mm above the vault
    assert _outside_wall_mm(c, w)[len(c) // 2] == pytest.approx(1.0, abs=0.05)
    behind = np.array([[w[5, 0] - 2.0, w[5, 1]]])  # behind the pharyngeal wall
    assert _outside_wall_mm(behind, w)[0] > 1.0


@pytest.mark.parametrize("name", ["neutral", "shape_05", "shape_28"])
def test_the_model_fits_real_tongues(name):
    """Neutral, a low jaw, and a tongue pressed against the palate (clipped there)."""
    r = fitting.fit_contour(maeda.contour(name))
    assert r.converged, r.message
    assert r.rms_mm < 1.0, r.rms_mm


def test_bad_names_and_files_raise_input_errors(tmp_path):
    with pytest.raises(InputError, match="no Maeda shape 'shape_99'"):
        maeda.contour("shape_99")
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n")
    with pytest.raises(InputError, match="x_mm,y_mm"):
        maeda.read_xy(bad)
    bad.write_text("x_mm,y_mm\n1,nan\n")
    with pytest.raises(InputError, match="finite"):
        maeda.read_xy(bad)
    bad.write_text("x_mm,y_mm\n1,a\n")
    with pytest.raises(InputError, match="not a number"):
        maeda.read_xy(bad)
    with pytest.raises(InputError, match="cannot read"):
        maeda.read_xy(tmp_path / "missing.csv")
