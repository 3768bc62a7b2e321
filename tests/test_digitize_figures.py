"""Digitising published-style figures: frame, ticks, labels, caption, legend, overlaid curves."""

import numpy as np
import pytest

from data_synthetic import (
    Calibration,
    calibration_from_cli,
    calibration_from_ticks,
    curve_distance,
    digitize,
    digitize_all,
    make_figure,
)
from data_synthetic.figures import FIGURE_STYLES
from jtongue.cli import main

MEAN_MM, MAX_MM = 0.25, 0.8

#: Seeds of make_figure: a clean 7-curve colour figure; a scanned (rotated, tinted, JPEG)
#: colour figure with solid, dashed, dotted and dash-dot curves and the palate; an all-black
#: figure (solid, dashed, dotted; palate); a scanned all-black one (solid, dashed; palate).
CASES = {
    "clean7": (4, {}),
    "scanned": (16, {}),
    "black": (53, {}),
    "black_scan": (44, {}),
}


@pytest.fixture(scope="module")
def figures():
    return {name: make_figure(seed, **kw) for name, (seed, kw) in CASES.items()}


@pytest.fixture(scope="module")
def traced(figures):
    """Every figure digitised once, calibrated from its tick labels only."""
    return {name: digitize_all(f.image) for name, f in figures.items()}


def _match(traces, curve):
    """The trace nearest to a drawn curve, and the two-sided distance."""
    dists = [curve_distance(t.points_mm, curve.points_mm) for t in traces]
    k = int(np.argmin([d.mean for d in dists]))
    return traces[k], dists[k]


def test_the_generator_draws_what_it_reports(figures):
    f = figures["clean7"]
    assert len(f.curves) == 7 and not f.scanned
    assert len({c.color for c in f.curves}) == 7
    assert figures["scanned"].scanned and figures["black_scan"].scanned
    g = figures["black"]
    assert {c.color for c in g.curves} == {"#000000"}
    assert len({c.style for c in g.curves}) == len(g.curves)
    assert {c.style for c in g.curves} <= set(FIGURE_STYLES)
    # the true map puts the drawn root on inked pixels (the image is dark there)
    for fig in figures.values():
        root = np.round(fig.mm_to_px(fig.curves[0].points_mm[:1])[0]).astype(int)
        patch = fig.image[root[1] - 2:root[1] + 3, root[0] - 2:root[0] + 3].astype(float)
        assert patch.min() < 0.7 * np.median(fig.image)


@pytest.mark.parametrize("name", list(CASES))
def test_tick_labels_give_the_calibration(figures, name):
    f = figures[name]
    cal = calibration_from_ticks(f.image / 255.0)
    grid = np.array([[x, y] for x in (-80.0, -40.0, 0.0, 20.0) for y in (-40.0, 0.0, 30.0)])
    err_px = np.linalg.norm(cal.mm_to_px(grid) - f.mm_to_px(grid), axis=1)
    assert err_px.max() * cal.mm_per_px < 0.15
    values = cal.document["ticks"]
    assert -80.0 in values["x"][0] and 20.0 in values["x"][0] and -40.0 in values["y"][0]


@pytest.mark.parametrize("name", list(CASES))
def test_every_curve_is_found_root_to_tip_with_tick_calibration(figures, traced, name):
    f, traces = figures[name], traced[name]
    assert len(traces) == len(f.curves)
    for curve in f.curves:
        got, d = _match(traces, curve)
        assert d.mean <= MEAN_MM and d.max <= MAX_MM, (curve.label, d)
        pts = got.points_mm
        assert np.linalg.norm(pts[0] - curve.points_mm[0]) < 1.0  # root first
        assert np.linalg.norm(pts[-1] - curve.points_mm[-1]) < 1.0
        assert got.style == curve.style, curve.label
        assert got.length_mm == pytest.approx(np.sum(np.linalg.norm(np.diff(pts, axis=0),
                                                                    axis=1)))


def test_two_known_points_calibrate_a_rotated_scan(figures):
    f = figures["scanned"]
    mm = np.array([[-80.0, -40.0], [20.0, 30.0]])
    px = f.mm_to_px(mm)  # where a reader finds these two tick crossings
    cal = Calibration.from_points(np.column_stack([px, mm]))
    assert np.allclose(cal.px_from_mm, f.px_from_mm, atol=1e-6)
    traces = digitize_all(f.image, cal)
    for curve in f.curves:
        _, d = _match(traces, curve)
        assert d.mean <= MEAN_MM and d.max <= MAX_MM, (curve.label, d)


def test_three_or_more_points_give_the_least_squares_affine_map():
    m = np.array([[6.0, 0.2, 500.0], [0.3, -4.0, 300.0]])  # unequal scales, shear
    mm = np.array([[-80.0, -40.0], [20.0, 30.0], [0.0, -40.0], [-30.0, 10.0]])
    px = mm @ m[:, :2].T + m[:, 2]
    px[0] += 0.01  # slightly inconsistent points: least squares
    cal = Calibration.from_points(np.column_stack([px, mm]))
    assert np.allclose(cal.px_from_mm, m, atol=0.01)


def test_bad_calibration_points_are_rejected():
    with pytest.raises(ValueError, match="at least 2 points"):
        Calibration.from_points([(1, 2, 3, 4)])
    with pytest.raises(ValueError, match="coincide"):
        Calibration.from_points([(1, 2, 3, 4), (1, 2, 3, 4)])
    with pytest.raises(ValueError, match="on one line"):
        Calibration.from_points([(0, 0, 0, 0), (10, 0, 1, 0), (20, 0, 2, 0)])
    with pytest.raises(ValueError, match="PX,PY=MMX,MMY"):
        calibration_from_cli(["100,200=-80"])
    with pytest.raises(ValueError, match="at least 2 points"):
        calibration_from_cli(["100,200=-80,-40"])
    cal = calibration_from_cli(["100,500=-80,-40", "900,100=20,30"])
    assert cal.px_to_mm(np.array([[900.0, 100.0]])) == pytest.approx(np.array([[20.0, 30.0]]))


def test_a_single_curve_figure_with_caption_and_legend_is_not_refused():
    f = make_figure(5, n_curves=1, scanned=False, palate=True)
    got = digitize(f.image)
    d = curve_distance(got, f.curves[0].points_mm)
    assert d.mean <= MEAN_MM and d.max <= MAX_MM, d


def test_one_curve_is_picked_by_colour_style_or_index_and_ambiguity_lists_them(figures):
    f = figures["black"]
    dashed = next(c for c in f.curves if c.style == "dashed")
    d = curve_distance(digitize(f.image, style="dashed"), dashed.points_mm)
    assert d.mean <= MEAN_MM, d
    with pytest.raises(ValueError, match="separate candidate curves") as err:
        digitize(f.image)
    text = str(err.value)
    assert "mm long" in text and "colour #" in text and " x " in text and "dotted" in text
    with pytest.raises(ValueError, match="curve 9 does not exist"):
        digitize(f.image, curve=9)
    g = make_figure(1, n_curves=2, black=False, scanned=False, palate=False)
    target = g.curves[1]
    d = curve_distance(digitize(g.image, color=target.color), target.points_mm)
    assert d.mean <= MEAN_MM, d
    with pytest.raises(ValueError, match="no curve of colour"):
        digitize(g.image, color="#ffff00")


def test_an_image_without_readable_ticks_asks_for_points(tmp_path):
    from PIL import Image

    img = np.full((300, 400, 3), 255, np.uint8)
    rr = np.arange(50, 250)
    img[rr, (100 + 0.002 * (rr - 150) ** 2).astype(int)] = 0  # a curve, no axes
    Image.fromarray(img).save(tmp_path / "bare.png")
    with pytest.raises(ValueError, match="--calibrate"):
        digitize(tmp_path / "bare.png")
    assert main(["digitize", str(tmp_path / "bare.png"), "--out", str(tmp_path / "c.csv")]) == 2


def test_cli_calibrate_and_colour(tmp_path, capsys):
    from PIL import Image

    f = make_figure(1, n_curves=2, black=False, scanned=False, palate=False)
    Image.fromarray(f.image).save(tmp_path / "fig.png")
    mm = np.array([[-80.0, -40.0], [20.0, 30.0]])
    px = f.mm_to_px(mm)
    args = [f"{p[0]:.4f},{p[1]:.4f}={m[0]:g},{m[1]:g}" for p, m in zip(px, mm, strict=True)]
    out = tmp_path / "c.csv"
    assert main(["digitize", str(tmp_path / "fig.png"), "--calibrate", args[0], "--calibrate",
                 args[1], "--color", f.curves[0].color, "--out", str(out)]) == 0
    pts = np.loadtxt(out, delimiter=",", skiprows=1)
    assert curve_distance(pts, f.curves[0].points_mm).mean <= MEAN_MM
    assert main(["digitize", str(tmp_path / "fig.png"), "--calibrate", "1,2", "--out",
                 str(out)]) == 2
    assert "PX,PY=MMX,MMY" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["clean/IY.png", "degraded/UW.jpg"])
def test_our_own_images_without_their_sidecar_calibrate_from_the_ticks(tmp_path, name):
    from data_synthetic import dataset_path, load_truth

    image = tmp_path / name.split("/")[1]
    image.write_bytes(dataset_path(name).read_bytes())  # the title, palate and labels remain
    d = curve_distance(digitize(image), load_truth(dataset_path(name)))
    assert d.mean <= MEAN_MM and d.max <= MAX_MM, d


# ---------------------------------------------------------------------------- all-black figures
def test_black_figures_may_hold_up_to_seven_curves_with_repeated_styles(figures):
    f = make_figure(3, black=True, n_curves=6, scanned=False, palate=False)
    styles = [c.style for c in f.curves]
    assert len(styles) == 6 and set(styles) == set(FIGURE_STYLES)
    assert styles[4:] == styles[:2]  # the style order starts again
    with pytest.raises(ValueError, match="n_curves must be 1..7"):
        make_figure(3, black=True, n_curves=8)
    # the default draw is unchanged: at most one black curve per style
    assert len({c.style for c in figures["black"].curves}) == len(figures["black"].curves)


@pytest.mark.parametrize(("seed", "scanned", "styles"), [
    (1000, False, ("solid", "dashed", "dashdot")),  # three curves crossing at one point
    (1015, True, ("solid", "dotted")),  # a dotted curve crosses a dash-dot one beside a solid
])
def test_black_curves_are_followed_through_their_crossings(seed, scanned, styles):
    f = make_figure(seed, black=True, n_curves=3, scanned=scanned)
    traces = digitize_all(f.image)
    for curve in f.curves:
        if curve.style not in styles:
            continue
        got, d = _match(traces, curve)
        assert d.mean <= MEAN_MM and d.max <= MAX_MM, (curve.style, d)
        assert got.style == curve.style
        assert np.linalg.norm(got.points_mm[0] - curve.points_mm[0]) < 1.0
        assert np.linalg.norm(got.points_mm[-1] - curve.points_mm[-1]) < 1.0


def _line(start, angle_deg, length, step=1.0):
    t = np.arange(0.0, length, step)[:, None]
    return np.asarray(start, float) + t * np.array([np.cos(np.radians(angle_deg)),
                                                    np.sin(np.radians(angle_deg))])


def test_pieces_meeting_at_a_crossing_pair_up_by_the_smallest_turn():
    from data_synthetic.digitize import _Chain, _match_chains

    # Two straight strokes crossing at 30 degrees at the origin, each cut 6 px around the
    # crossing.  The branch of the other stroke is nearer to each end than its own
    # continuation, but it turns by 30 degrees.
    def piece(start, angle, length, style=None):
        p = _line(start, angle, length)
        return _Chain(p, np.ones(len(p), bool), 1, [], style)

    a_in = piece(-106.0 * np.array([1.0, 0.0]), 0.0, 100.0)
    a_out = piece(6.0 * np.array([1.0, 0.0]), 0.0, 100.0)
    u = np.array([np.cos(np.radians(30.0)), np.sin(np.radians(30.0))])
    b_in = piece(-106.0 * u, 30.0, 100.0)
    b_out = piece(6.0 * u, 30.0, 100.0)
    chains = _match_chains([a_in, b_out, b_in, a_out], max_gap_px=40.0)
    assert len(chains) == 2
    for c in chains:
        ends = c.points[[0, -1]]
        direction = (ends[1] - ends[0]) / np.linalg.norm(ends[1] - ends[0])
        # each chain is one straight stroke: every point on the line through its ends
        rel = c.points - ends[0]
        off = np.abs(rel[:, 0] * direction[1] - rel[:, 1] * direction[0])
        assert off.max() < 0.5
        assert np.count_nonzero(~c.is_data) > 5  # the bridged crossing
    # Two line styles are never joined, however well they line up.
    dashed, dotted = piece((0.0, 0.0), 0.0, 50.0, "dashed"), piece((60.0, 0.0), 0.0, 50.0,
                                                                    "dotted")
    assert len(_match_chains([dashed, dotted], max_gap_px=40.0)) == 2
    assert len(_match_chains([dashed, piece((60.0, 0.0), 0.0, 50.0)], max_gap_px=40.0)) == 1


def test_a_corner_between_two_line_styles_cuts_the_path():
    from data_synthetic.digitize import _split_corners

    px_per_mm = 8.0
    first = _line((0.0, 0.0), 0.0, 120.0)
    corner = first[-1] + 1.0
    bend = lambda turn: np.vstack([first, _line(corner, turn, 120.0)])  # noqa: E731

    def by_side(points):  # a stand-in for the style reading: left and right of the corner
        return "dotted" if points[:, 0].mean() < 100.0 else "dashdot"

    def one_style(points):
        return "dotted"

    assert len(_split_corners(bend(20.0), px_per_mm, by_side)) == 2
    assert len(_split_corners(bend(20.0), px_per_mm, one_style)) == 1  # a bend of one curve
    assert len(_split_corners(bend(45.0), px_per_mm, one_style)) == 2  # too sharp for one
    assert len(_split_corners(bend(5.0), px_per_mm, by_side)) == 1  # smooth: no corner
    parts = _split_corners(bend(45.0), px_per_mm, one_style)
    assert parts[0][:, 0].max() < corner[0] and parts[1][:, 0].min() > corner[0] - 3.0


def test_a_profile_keeps_only_the_ink_of_its_own_stroke():
    from data_synthetic.digitize import _own_run

    offsets = np.arange(-6.0, 6.01, 0.5)
    own = np.exp(-0.5 * ((offsets - 0.5) / 0.8) ** 2)
    other = np.exp(-0.5 * ((offsets - 5.0) / 0.8) ** 2)  # a neighbouring stroke of the same ink
    prof = np.clip(np.vstack([own + other, other]) - 0.1, 0.0, None)
    cut = _own_run(prof, offsets)
    assert np.all(cut[0][offsets > 3.0] == 0.0) and cut[0][offsets == 0.5][0] > 0.9
    assert np.all(cut[1] == 0.0)  # no ink near the centre: nothing of the other stroke
    centroid = (cut[0] * offsets).sum() / cut[0].sum()
    assert abs(centroid - 0.5) < 0.05
