"""A speaker's own palate: Palate.from_contour, its excess, landmarks, penetration, CLI."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jtongue
from jtongue import InputError, Palate, ShapeParams
from jtongue.cli import main
from jtongue.geometry import (
    LANDMARKS,
    OUTLINE_POINTS,
    correct_skeleton,
    lateral_drop,
    penetration_penalty,
    penetration_residuals,
    project_into,
    project_points,
    read_palate_csv,
)

PAL = Palate.default()


def sphere_trace(pal: Palate = PAL, n_arc: int = 300) -> np.ndarray:
    """The default palate's midsagittal boundary as a tracing would give it: the dome's arc
    from its back rim over the top to the point above the teeth strip's gum end, then down the
    strip's lingual face to the incisal edge."""
    c = np.asarray(pal.center)[:2]
    r = float(pal.radius)
    o = np.asarray(pal.teeth_origin)[:2]
    top = o + float(pal.teeth_height) * np.asarray(pal.teeth_up)[:2]
    ang = np.linspace(np.pi, np.arctan2(top[1] - c[1], top[0] - c[0]), n_arc)
    arc = c + r * np.stack([np.cos(ang), np.sin(ang)], 1)
    strip = top + np.linspace(0.0, 1.0, 20)[:, None] * (o - top)
    return np.concatenate([arc, strip])


def realistic_trace() -> np.ndarray:
    """An adult upper outline, posterior -> anterior: the posterior pharyngeal wall from below,
    across the velopharyngeal port to the uvula, the velum's oral face up to the hard palate,
    the vault, the alveolar ridge and the lingual face of the incisor down to its edge."""
    wall = np.stack([np.linspace(-70.0, -72.0, 8), np.linspace(-55.0, -8.0, 8)], 1)
    uvula = np.array([[-64.0, -9.0], [-60.0, -6.0]])
    t = np.linspace(0.0, 1.0, 10)[1:]
    velum = np.stack([-60.0 + 15.0 * t, -6.0 + 19.0 * t**0.8], 1)
    hard = np.array([[-42.0, 15.0], [-36.0, 18.0], [-30.0, 19.5], [-24.0, 19.0], [-18.0, 17.5],
                     [-13.0, 15.0], [-10.0, 13.0], [-7.5, 10.5], [-5.0, 7.0], [-3.0, 4.0],
                     [-1.5, 1.5], [0.0, 0.0]])
    return np.concatenate([wall, uvula, velum, hard])


SPHERE_TRACE = sphere_trace()
FROM_SPHERE = Palate.from_contour(SPHERE_TRACE, lateral_radius_mm=float(PAL.radius),
                                  margin=float(PAL.margin))
REAL = Palate.from_contour(realistic_trace())


def _offset_points(trace: np.ndarray, keep, offsets=(-4.0, -1.5, -0.3, 0.3, 1.5, 4.0)):
    """Points at signed offsets along the trace's outward normals (the trace runs posterior ->
    anterior, the outward side on its left), at the trace vertices where ``keep`` holds."""
    e = np.gradient(trace, axis=0)
    n = np.stack([-e[:, 1], e[:, 0]], 1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    idx = np.flatnonzero(keep)
    return np.concatenate([trace[idx] + d * n[idx] for d in offsets]), len(offsets)


# ---------------------------------------------------------------------- construction
def test_outline_palate_kind_fields_and_one_structure():
    assert PAL.kind == "sphere" and FROM_SPHERE.kind == "outline"
    assert FROM_SPHERE.outline.shape == (OUTLINE_POINTS, 2)
    steps = np.linalg.norm(np.diff(np.asarray(REAL.outline), axis=0), axis=1)
    # evenly spaced in the trace's arc length: equal chords but where a chord cuts a corner
    assert np.mean(np.abs(steps / np.median(steps) - 1.0) < 1e-3) > 0.8
    assert steps.min() > 0.9 * np.median(steps)
    # every outline palate has one pytree structure: one compile serves them all
    assert (jax.tree_util.tree_structure(REAL)
            == jax.tree_util.tree_structure(FROM_SPHERE)
            == jax.tree_util.tree_structure(REAL.virtual()))


def test_outline_from_the_sphere_gives_the_sphere_excess_away_from_the_corners():
    # Keep off the back rim, the dome-strip join and the incisal edge by 8 mm of arc.
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(SPHERE_TRACE, axis=0),
                                                        axis=1))])
    join = s[299]
    keep = (s > 8.0) & (np.abs(s - join) > 8.0) & (s < s[-1] - 8.0)
    pts2, _ = _offset_points(SPHERE_TRACE, keep, offsets=(-3.0, -1.0, -0.2, 0.2, 1.0, 3.0))
    want = np.asarray(PAL.midsagittal_excess(pts2))
    got = np.asarray(FROM_SPHERE.midsagittal_excess(pts2))
    assert np.max(np.abs(got - want)) < 0.05
    pts3 = np.column_stack([pts2, np.zeros(len(pts2))])
    assert np.max(np.abs(np.asarray(FROM_SPHERE.excess(pts3)) - want)) < 0.05
    # Off the midsagittal plane: with R = the sphere's radius the boundary is the sphere's.
    c = np.asarray(PAL.center)
    r = float(PAL.radius)
    th, ph = np.meshgrid(np.radians(np.linspace(100, 160, 7)), np.radians(np.linspace(-50, 50, 9)))
    on_sphere = c + r * np.stack([np.cos(th) * np.cos(ph), np.sin(th) * np.cos(ph),
                                  np.sin(ph)], -1).reshape(-1, 3)
    assert np.max(np.abs(np.asarray(FROM_SPHERE.excess(on_sphere)))) < 0.05


def test_reversed_input_gives_the_same_palate():
    fwd = Palate.from_contour(realistic_trace())
    rev = Palate.from_contour(realistic_trace()[::-1])
    for a, b in zip(jax.tree.leaves(fwd), jax.tree.leaves(rev), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-12)
    assert np.asarray(fwd.outline)[0, 0] < np.asarray(fwd.outline)[-1, 0]  # posterior first


def test_uneven_sampling_gives_the_same_palate():
    dense = realistic_trace()
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    fine = np.linspace(0.0, s[-1], 2000)
    curve = np.stack([np.interp(fine, s, dense[:, 0]), np.interp(fine, s, dense[:, 1])], 1)
    rng = np.random.default_rng(3)
    # irregular picks, clustered in places, with a double click; the original corners kept
    picks = np.unique(np.concatenate([rng.choice(2000, 150, replace=False) ** 1,
                                      np.searchsorted(fine, s), [0, 1999]]))
    picks = np.clip(picks, 0, 1999)
    uneven = np.concatenate([curve[picks[:40]], curve[picks[39:40]], curve[picks[40:]]])
    a = REAL
    b = Palate.from_contour(uneven)
    pts = np.column_stack([np.linspace(-60, -5, 30), np.linspace(-5, 15, 30), np.zeros(30)])
    np.testing.assert_allclose(np.asarray(b.excess(pts)), np.asarray(a.excess(pts)), atol=0.05)
    for k in LANDMARKS:
        assert np.linalg.norm(b.landmarks[k] - a.landmarks[k]) < 1.0, k


@pytest.mark.parametrize(
    ("outline", "needle"),
    [
        (np.zeros((5, 3)), r"\(N, 2\)"),
        ([[0.0, 0.0], [1.0, np.nan], [2.0, 0.0], [3.0, 0.0]], "not finite"),
        ([[0.0, 0.0], [10.0, 5.0], [0.0, 0.0], [10.0, 5.0]], "at least 4 distinct"),
        (realistic_trace() / 10.0, "give it in mm, not cm"),
        (realistic_trace() * 10.0, "too long"),
        (realistic_trace() * [1.0, -1.0], "flip y"),
    ],
)
def test_bad_outlines_are_rejected(outline, needle):
    with pytest.raises(InputError, match=needle):
        Palate.from_contour(outline)


def test_self_intersection_names_the_two_segments():
    bad = realistic_trace().copy()
    bad[21] = [-80.0, 0.0]  # a vault point pulled back behind the velum
    with pytest.raises(InputError, match=r"crosses itself: segments points \d+-\d+ and "
                                         r"points \d+-\d+ cross near"):
        Palate.from_contour(bad)
    t = realistic_trace()
    back = t[24] + 0.5 * (t[25] - t[24])  # from t[25] straight back along the last segment
    spike = np.concatenate([t[:26], [back], t[26:]])
    with pytest.raises(InputError, match="turns back on itself"):
        Palate.from_contour(spike)


def test_landmarks_given_off_the_outline_or_unknown_are_rejected():
    with pytest.raises(InputError, match="'velar'.*off the outline"):
        Palate.from_contour(realistic_trace(), {"velar": [-50.0, 0.0]})
    with pytest.raises(InputError, match="unknown palate landmark 'dental'"):
        Palate.from_contour(realistic_trace(), {"dental": [0.0, 0.0]})
    with pytest.raises(InputError, match="out of order"):
        Palate.from_contour(realistic_trace(), {"palatal": [-5.0, 7.0], "alveolar": [-30.0, 19.5]})


def test_given_landmarks_are_snapped_onto_the_outline():
    pal = Palate.from_contour(realistic_trace(), {"velar": [-51.0, 6.0], "palatal": [-30.0, 19.8]})
    lm = pal.landmarks
    assert np.linalg.norm(lm["palatal"] - [-30.0, 19.5]) < 0.35
    assert abs(float(pal.midsagittal_excess(lm["velar"][None])[0])) < 1e-6  # on the outline


def test_estimated_landmarks_are_in_anatomical_order():
    lm = REAL.landmarks
    s = np.asarray(REAL.landmark_s)
    assert np.all(np.diff(s) < 0)  # front to back: strictly decreasing arc length
    assert float(REAL.incisal) == 1.0
    np.testing.assert_allclose(lm["incisor"], [0.0, 0.0], atol=1e-9)
    assert lm["palatal"][1] == pytest.approx(19.5, abs=0.3)  # the vault
    assert -16.0 < lm["alveolar"][0] < -7.0 and lm["alveolar"][1] > 10.0  # the ridge
    assert lm["palatal"][0] < lm["postalveolar"][0] < lm["alveolar"][0]
    assert lm["velar"][0] < -42.0  # behind the hard palate, on the velum
    assert lm["uvular"][1] < lm["velar"][1] < lm["palatal"][1]
    for k in LANDMARKS:  # on the outline, with inward normals into the mouth
        assert abs(float(REAL.midsagittal_excess(lm[k][None])[0])) < 1e-6 or k == "incisor"
        n = REAL.landmark_normal(k)
        assert abs(np.linalg.norm(n) - 1.0) < 1e-12
        assert float(REAL.midsagittal_excess((lm[k] + 1.0 * n)[None])[0]) < 0
    assert REAL.landmark_normal("palatal")[1] < -0.9  # down from the vault
    assert REAL.landmark_normal("incisor")[0] < -0.5  # back from the incisor's lingual face


def test_hard_palate_only_trace():
    hard = realistic_trace()[18:-5]  # from the back of the velum to the alveolar ridge
    pal = Palate.from_contour(hard)
    assert float(pal.incisal) == 0.0
    assert pal.sagittal_outline()["teeth"].shape == (0, 2)
    s = np.asarray(pal.landmark_s)
    assert np.all(np.diff(s) <= 0)
    lm = pal.landmarks
    np.testing.assert_allclose(lm["incisor"], hard[-1], atol=1e-9)
    np.testing.assert_allclose(lm["alveolar"], hard[-1], atol=1e-9)
    assert s[-1] >= 0.0


def test_sphere_landmarks_follow_its_geometry():
    lm = PAL.landmarks
    assert list(lm) == list(LANDMARKS)
    np.testing.assert_allclose(lm["incisor"], np.asarray(PAL.teeth_origin)[:2])
    c, r = np.asarray(PAL.center)[:2], float(PAL.radius)
    for k in ("postalveolar", "palatal", "velar", "uvular"):
        assert np.linalg.norm(lm[k] - c) == pytest.approx(r)
        np.testing.assert_allclose(PAL.landmark_normal(k), (c - lm[k]) / r, atol=1e-12)
    np.testing.assert_allclose(PAL.landmark_normal("alveolar"), np.asarray(PAL.teeth_normal)[:2])


def test_midsagittal_excess_matches_the_sphere_fields_and_has_finite_gradients():
    rng = np.random.default_rng(0)
    pts2 = np.column_stack([rng.uniform(-80, 20, 400), rng.uniform(-60, 40, 400)])
    for pal in (PAL, PAL.virtual(), REAL, REAL.virtual()):
        ex = np.asarray(pal.midsagittal_excess(pts2))
        assert np.all(np.isfinite(ex))
        grad = np.asarray(jax.grad(lambda p, q=pal: jnp.sum(q.midsagittal_excess(p)))(
            jnp.asarray(pts2)))
        assert np.all(np.isfinite(grad))
    # the outline's gradient is the unit outward normal where it is bounded
    grad = np.asarray(jax.grad(lambda p: jnp.sum(REAL.midsagittal_excess(p)))(jnp.asarray(pts2)))
    bounded = np.asarray(REAL.midsagittal_excess(pts2)) > -999
    assert bounded.sum() > 100
    np.testing.assert_allclose(np.linalg.norm(grad[bounded], axis=1), 1.0, atol=1e-9)
    # jit, 3-D excess with its lateral vault
    mid = np.array([-33.0, 18.75])  # on the vault segment (-36, 18) - (-30, 19.5)
    n = np.array([-1.5, 6.0]) / np.hypot(1.5, 6.0)
    ex3 = jax.jit(lambda p, q: q.excess(p))(jnp.asarray([[*mid, 0.0], [*(mid - 3.0 * n), 10.0]]),
                                            REAL)
    assert float(ex3[0]) == pytest.approx(0.0, abs=0.05)
    assert float(ex3[1]) == pytest.approx(-3.0 + float(lateral_drop(10.0, 18.0)), abs=0.1)
    assert float(REAL.excess(jnp.asarray([-30.0, 0.0, 30.0]))) > 0  # beside the vault


def test_virtual_outline_palate_shrinks_by_the_margin():
    virt = REAL.virtual(4.0)
    pts = np.column_stack([np.linspace(-60, -5, 30), np.linspace(-5, 15, 30), np.zeros(30)])
    a, b = np.asarray(REAL.excess(pts)), np.asarray(virt.excess(pts))
    bounded = a > -999
    np.testing.assert_allclose(b[bounded], a[bounded] + 4.0, atol=1e-12)  # in z = 0
    assert float(virt.margin) == 0.0 and float(virt.floor_drop) == 4.0
    assert float(virt.lateral_radius) == pytest.approx(18.0 - 4.0)
    assert float(REAL.margin) == pytest.approx(11.5)
    for m in (-1.0, 18.0):
        with pytest.raises(InputError, match="margin"):
            REAL.virtual(m)
    # The outline traced from the sphere, shrunk, is the shrunk sphere (its vault included).
    m = float(PAL.margin)
    c, r = np.asarray(PAL.center), float(PAL.radius) - m
    th, ph = np.meshgrid(np.radians(np.linspace(100, 150, 6)), np.radians(np.linspace(-45, 45, 7)))
    on = c + r * np.stack([np.cos(th) * np.cos(ph), np.sin(th) * np.cos(ph),
                           np.sin(ph)], -1).reshape(-1, 3)
    assert np.max(np.abs(np.asarray(FROM_SPHERE.virtual().excess(on)))) < 0.05
    # and a ball of the margin around a virtual-palate point stays inside the true palate
    rng = np.random.default_rng(1)
    inner = on - (c - on) / np.linalg.norm(c - on, axis=1, keepdims=True) * -0.01
    dirs = rng.normal(size=(len(inner), 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    assert np.all(np.asarray(FROM_SPHERE.excess(inner + 0.99 * m * dirs)) < 0.05)
    # drawn on the boundary (but near sharp corners, where the drawing cuts across)
    drawn = virt.sagittal_outline()["dome"]
    off = np.abs(np.asarray(virt.midsagittal_excess(drawn)))
    assert np.mean(off < 0.01) > 0.85 and np.median(off) < 1e-9


def test_check_tongue_on_an_outline_palate():
    REAL.check_tongue(ShapeParams.default())
    low = Palate.from_contour(realistic_trace() - [0.0, 45.0])
    with pytest.raises(InputError, match="root vl3"):
        low.check_tongue(ShapeParams.default())


def test_read_palate_csv(tmp_path):
    pts = realistic_trace()
    lines = ["# a speaker's palate", "x_mm,y_mm,landmark"]
    for i, (x, y) in enumerate(pts):
        lines.append(f"{x},{y}," + ("velar" if i == 15 else ""))
    path = tmp_path / "p.csv"
    path.write_text("\n".join(lines) + "\n")
    pal = read_palate_csv(path)
    np.testing.assert_allclose(pal.landmarks["velar"], pts[15], atol=0.2)
    short = tmp_path / "xy.csv"
    short.write_text("x,y\n" + "\n".join(f"{x},{y}" for x, y in pts) + "\n")
    np.testing.assert_allclose(np.asarray(read_palate_csv(short).outline),
                               np.asarray(REAL.outline), atol=1e-9)
    assert jtongue.read_palate_csv is read_palate_csv


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("a,b\n1,2\n", "no x_mm"),
        ("x_mm,y_mm\n1,2\n3,oops\n", "line 3: y_mm 'oops' is not a number"),
        ("x_mm,y_mm,landmark\n0,0,dental\n", "line 2: unknown landmark 'dental'"),
        ("x_mm,y_mm\n", "no points"),
        ("x_mm,y_mm\n0,0\n1,1\n2,0\n3,1\n", "too short"),
    ],
)
def test_bad_palate_csv_names_the_file_and_line(tmp_path, text, needle):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=needle) as info:
        read_palate_csv(path)
    assert str(path) in str(info.value)
    with pytest.raises(InputError, match="does not exist"):
        read_palate_csv(tmp_path / "missing.csv")


def test_drawing_an_outline_palate():
    out = REAL.sagittal_outline()
    assert out["dome"].shape == (OUTLINE_POINTS, 2)
    crown = out["teeth"]
    assert crown.shape[1] == 2 and len(crown) >= 4
    np.testing.assert_allclose(crown[0], [0.0, 0.0], atol=1e-9)  # drawn at the incisal edge
    X, Y, Z = REAL.wireframe()
    assert X.shape == Y.shape == Z.shape == (13, 19)
    for pal in (PAL, REAL):
        lo, hi = pal.view_box()
        assert np.all(hi > lo)


# ---------------------------------------------------------------------- penetration
RAISED = ShapeParams.default().replace(y0=8.0, l2=25.0, c6=0.1, c7=0.1)


def test_pass1_keeps_the_skeleton_inside_an_outline_palate_with_lengths_unchanged():
    virt = REAL.virtual()
    assert np.any(np.asarray(virt.excess(jtongue.skeleton(RAISED)))[:3] > 3.0)  # pushed in
    res = correct_skeleton(RAISED, REAL)
    assert bool(res.ok) and bool(res.root_inside)
    assert np.all(np.asarray(virt.excess(res.points)) <= 1e-9)
    assert np.all(np.asarray(res.excess_mm) <= 1e-9)
    assert not np.any(np.asarray(res.stepped))  # no teeth pass: the incisor is in the outline
    for k in ("l1", "l2", "l3", "l4", "l5", "l6", "l7", "l8", "l9"):  # turns only
        assert float(getattr(res.params, k)) == pytest.approx(float(getattr(RAISED, k)),
                                                              abs=1e-12), k
    P0, P = np.asarray(jtongue.skeleton(RAISED)), np.asarray(res.points)
    np.testing.assert_allclose(P[3], P0[3], atol=1e-12)  # the root stays
    # the turned vertices end on the boundary, not deep inside
    turned = np.asarray(res.turned)
    assert np.all(np.asarray(virt.excess(P))[turned] > -1e-6)
    # batched (vmap) = one by one; nothing to do = bit-for-bit the input
    batch = jax.tree.map(lambda a, b: jnp.stack([a, b]), RAISED, res.params)
    out = correct_skeleton(batch, REAL)
    np.testing.assert_allclose(np.asarray(out.points[0]), P, atol=1e-12)
    assert np.array_equal(np.asarray(out.points[1]), np.asarray(jtongue.skeleton(res.params)))
    again = jtongue.avoid_penetration(res.params, REAL)
    assert np.array_equal(np.asarray(again.as_vector()), np.asarray(res.params.as_vector()))


def test_pass1_outline_from_the_sphere_matches_the_sphere_dome_turns():
    # A tongue raised into the dome only (not the teeth): the numeric turn on the outline
    # traced from the sphere lands where the sphere's closed form does.
    p = ShapeParams.default().replace(y0=2.0, a2=0.2)
    a = correct_skeleton(p, PAL)
    b = correct_skeleton(p, FROM_SPHERE)
    assert not np.any(np.asarray(a.stepped)) and np.any(np.asarray(a.turned)[:3])
    np.testing.assert_allclose(np.asarray(b.points)[:4], np.asarray(a.points)[:4], atol=0.1)


def test_pass2_leaves_no_vertex_outside_an_outline_palate():
    mesh = jtongue.tessellate(RAISED)
    assert float(np.max(np.asarray(REAL.excess(mesh.vertices)))) > 5.0
    out = project_into(mesh, REAL)
    assert out.info["projected_vertices"] > 0
    assert float(np.max(np.asarray(REAL.excess(out.vertices)))) <= 1e-6
    inside = np.asarray(REAL.excess(mesh.vertices)) <= 0
    assert np.array_equal(out.vertices[inside], mesh.vertices[inside])  # untouched
    pts = np.array([[-30.0, 0.0, 0.0], [-30.0, 25.0, 0.0], [-30.0, 10.0, 22.0]])
    moved = np.asarray(project_points(pts, REAL))
    np.testing.assert_array_equal(moved[0], pts[0])
    assert np.all(np.abs(np.asarray(REAL.excess(moved[1:]))) <= 1e-6)


def test_penetration_residuals_on_an_outline_palate():
    assert float(penetration_penalty(ShapeParams.default().replace(y0=-12.0, x0=-18.0),
                                     REAL)) >= 0.0
    r = np.asarray(penetration_residuals(RAISED, REAL))
    assert r.shape == (20,) and np.all(r[10:] == 0.0)
    ex = np.asarray(REAL.virtual().excess(jtongue.skeleton(RAISED)))
    assert np.all(r[:10][ex <= 0] == 0.0) and np.all(r[:10][ex > 1.0] > 0.0)
    res = correct_skeleton(RAISED, REAL)
    assert float(penetration_penalty(res.params, REAL)) < 1e-12
    grad = jax.grad(lambda q: penetration_penalty(q, REAL))(RAISED)
    assert all(np.isfinite(float(v)) for v in jax.tree.leaves(grad))


# ---------------------------------------------------------------------- command line
def _write_csv(path, pts, landmarks=None):
    lines = ["x_mm,y_mm,landmark"]
    for i, (x, y) in enumerate(pts):
        lines.append(f"{x},{y},{(landmarks or {}).get(i, '')}")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_mesh_command_with_a_palate_file(tmp_path, capsys):
    csv_path = _write_csv(tmp_path / "p.csv", realistic_trace(), {14: "velar"})
    out, png = tmp_path / "t.obj", tmp_path / "v.png"
    assert main(["mesh", "--out", str(out), "--png", str(png), "--palate", str(csv_path)]) == 0
    assert out.stat().st_size > 1000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "faces" in capsys.readouterr().out


def test_bad_palate_file_exits_2_with_one_line(tmp_path, capsys):
    bad = realistic_trace().copy()
    bad[21] = [-80.0, 0.0]
    for path, needle in ((_write_csv(tmp_path / "cross.csv", bad), "crosses itself"),
                         (tmp_path / "missing.csv", "does not exist")):
        out = tmp_path / "t.obj"
        assert main(["mesh", "--out", str(out), "--palate", str(path)]) == 2
        err = capsys.readouterr().err
        assert needle in err and str(path) in err and err.count("\n") == 1
        assert not out.exists()


def test_edit_command_with_a_palate_file(tmp_path, capsys):
    csv_path = _write_csv(tmp_path / "p.csv", realistic_trace())
    png = tmp_path / "tool.png"
    assert main(["edit", "--png", str(png), "--palate", str(csv_path)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
