"""Penetration avoidance (paper §5): pass 1 on the skeleton, pass 2 on the mesh, the penalty."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest
from hypothesis import assume, given, strategies as st

import jtongue
from jtongue import Palate, ShapeParams, presets
from jtongue.geometry import (
    SEGMENT_LATERALS,
    avoid_penetration,
    correct_skeleton,
    params_from_skeleton,
    penetration_penalty,
    penetration_residuals,
    project_into,
    project_points,
    surface_margin,
)
from jtongue.geometry._penetration import _median_sphere_turn
from jtongue.model import TRIANGLES

PAL = Palate.default()
VIRT = PAL.virtual()
BASE = ShapeParams.default()
LENGTHS = [f"l{i}" for i in range(1, 10)]
#: Triangles of each median segment: those closed by the segment's lateral pair.
SEGMENT_TRIANGLES = {1: [0, 1], 2: [3, 5], 3: [7, 9]}


def _areas(P):
    t = np.asarray(P)[TRIANGLES]
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


def _virtual_excess(P):
    P = np.asarray(P)
    return np.maximum(np.asarray(VIRT.sphere_excess(P)), np.asarray(VIRT.teeth_excess(P)))


def _root_inside(p):
    try:
        PAL.check_tongue(p, margin=None)  # the root inside the virtual palate
    except ValueError:
        return False
    return True


@st.composite
def pushed(draw):
    """Default tongue raised / pushed forward / lengthened into the palate."""
    p = BASE.replace(
        y0=float(BASE.y0) + draw(st.floats(0.0, 10.0)),
        x0=float(BASE.x0) + draw(st.floats(-2.0, 12.0)),
        a1=float(BASE.a1) + draw(st.floats(-0.1, 0.3)),
        l1=18.0 * draw(st.floats(1.0, 1.2)),
        l2=22.0 * draw(st.floats(1.0, 1.2)),
        c6=draw(st.floats(-0.4, 0.3)),
        c7=draw(st.floats(-0.4, 0.3)),
    )
    assume(_root_inside(p))
    return p


@st.composite
def raised(draw):
    """Tongue raised into the dome, tip well behind the teeth (sphere penetration only)."""
    p = BASE.replace(
        y0=float(BASE.y0) + draw(st.floats(2.0, 10.0)),
        x0=float(BASE.x0) - draw(st.floats(2.0, 8.0)),
        a1=float(BASE.a1) + draw(st.floats(0.0, 0.3)),
        l2=22.0 * draw(st.floats(1.0, 1.2)),
    )
    assume(_root_inside(p))
    P = np.asarray(jtongue.skeleton(p))
    assume(np.all(np.asarray(VIRT.teeth_excess(P)) <= 0))
    return p


# ---------------------------------------------------------------------- inverse kinematics
def test_params_from_skeleton_inverts_the_kinematics_of_every_preset():
    for name in ["default", *presets.names()]:
        p = BASE if name == "default" else presets.load(name)
        q = params_from_skeleton(jtongue.skeleton(p), like=p)
        np.testing.assert_allclose(np.asarray(q.as_vector()), np.asarray(p.as_vector()),
                                   atol=1e-10, err_msg=name)


@given(pushed())
def test_params_from_skeleton_round_trips_random_params(p):
    like = BASE  # a different parameter set only supplies the angle branches
    q = params_from_skeleton(jtongue.skeleton(p), like=like)
    np.testing.assert_allclose(np.asarray(jtongue.skeleton(q)), np.asarray(jtongue.skeleton(p)),
                               atol=1e-9)
    np.testing.assert_allclose(np.asarray(q.as_vector()[:-2]), np.asarray(p.as_vector()[:-2]),
                               atol=1e-9)


def test_params_from_skeleton_keeps_the_angle_branch_of_like():
    p = BASE.replace(a1=float(BASE.a1) + 2 * np.pi)
    q = params_from_skeleton(jtongue.skeleton(p), like=p)
    assert float(q.a1) == pytest.approx(float(p.a1), abs=1e-10)


# ---------------------------------------------------------------------- pass 1
def test_tongue_inside_is_returned_unchanged():
    out = avoid_penetration(BASE, PAL)
    assert np.array_equal(np.asarray(out.as_vector()), np.asarray(BASE.as_vector()))


@given(pushed())
def test_pass1_puts_every_skeleton_vertex_inside_the_virtual_palate(p):
    res = correct_skeleton(p, PAL)
    assert bool(res.ok)
    assert _virtual_excess(jtongue.skeleton(res.params)).max() <= 1e-9


@given(raised())
def test_sphere_turns_keep_every_segment_length(p):
    res = correct_skeleton(p, PAL)
    assert bool(res.ok)
    turned, stepped = np.asarray(res.turned), np.asarray(res.stepped)
    assert turned.any()
    P0, P1 = np.asarray(jtongue.skeleton(p)), np.asarray(res.points)
    # (segment, its median ends): a lateral edge at vl[m] takes the compensation of the
    # median segment m, so it may change only when that segment has a teeth-stepped end.
    edges = [((0, 1), (0, 1)), ((1, 2), (1, 2)), ((2, 3), (2, 3)), ((1, 4), (0, 1)),
             ((1, 5), (0, 1)), ((2, 6), (1, 2)), ((2, 7), (1, 2)), ((3, 8), (2, 3)),
             ((3, 9), (2, 3))]
    for (a, b), ends in edges:
        if stepped[list(ends)].any():
            continue  # the turn carried the tip into the teeth; that step changes lengths
        assert abs(np.linalg.norm(P1[a] - P1[b]) - np.linalg.norm(P0[a] - P0[b])) <= 1e-9
    if not stepped.any():
        for name in LENGTHS:
            assert abs(float(getattr(res.params, name)) - float(getattr(p, name))) <= 1e-9


@given(pushed())
def test_lateral_lengths_change_only_by_the_compensation_of_their_segment(p):
    res = correct_skeleton(p, PAL)
    assert abs(float(res.params.l3) - float(p.l3)) <= 1e-9  # the root segment never steps
    for s, (i, j) in SEGMENT_LATERALS.items():
        fi = float(getattr(res.params, f"l{i}")) / float(getattr(p, f"l{i}"))
        fj = float(getattr(res.params, f"l{j}")) / float(getattr(p, f"l{j}"))
        assert fi == pytest.approx(fj, abs=1e-12)
        if abs(float(getattr(res.params, f"l{s}")) - float(getattr(p, f"l{s}"))) <= 1e-12:
            assert fi == pytest.approx(1.0, abs=1e-12)


@given(pushed())
def test_compensation_keeps_the_areas_of_changed_segments_within_5_percent(p):
    # Measured over 200 such pushes: at most 2.3 % for the triangles of a segment whose length
    # changed (docs/penetration.md also gives the other triangles, which the paper's rule does
    # not address).
    res = correct_skeleton(p, PAL)
    a0, a1 = _areas(jtongue.skeleton(p)), _areas(res.points)
    for s, tris in SEGMENT_TRIANGLES.items():
        if abs(float(getattr(res.params, f"l{s}")) - float(getattr(p, f"l{s}"))) > 1e-9:
            assert np.all(np.abs(a1[tris] / a0[tris] - 1) <= 0.05), (s, a1 / a0)


def test_tip_in_the_teeth_steps_back_along_the_normal_with_the_paper_ratio():
    p = BASE.replace(x0=-9.0)  # tip 3.4 mm through the virtual teeth plane, inside the dome
    P0 = np.asarray(jtongue.skeleton(p))
    assert float(VIRT.teeth_excess(P0[0])) > 3.0
    assert float(VIRT.sphere_excess(P0[0])) < 0
    res = correct_skeleton(p, PAL, teeth_step_mm=0.25)
    P1 = np.asarray(res.points)
    move = P1[0] - P0[0]
    n = np.asarray(PAL.teeth_normal)
    # Along the normal only, by whole steps, ending behind the plane by less than one step.
    np.testing.assert_allclose(np.cross(move, n), 0.0, atol=1e-9)
    depth = float(move @ n)
    assert depth / 0.25 == pytest.approx(round(depth / 0.25), abs=1e-9)
    assert -0.25 <= float(VIRT.teeth_excess(P1[0])) < 0
    np.testing.assert_allclose(P1[1:4], P0[1:4], atol=1e-9)  # the rest of the median stays
    # The blade shortened; its lateral sides grew so that l1 * l4 is kept to 1e-3.
    shrink = float(res.params.l1) / float(p.l1)
    assert shrink < 0.9
    grow = float(res.params.l4) / float(p.l4)
    # The paper's ratio applied at each step keeps l1 * l4 to second order in the step:
    # |product - 1| <= (number of steps) * (step / l1)^2.
    n_steps = round(depth / 0.25)
    assert abs(shrink * grow - 1) <= n_steps * (0.25 / float(res.params.l1)) ** 2
    a0, a1 = _areas(P0), _areas(P1)
    assert np.all(np.abs(a1[[0, 1]] / a0[[0, 1]] - 1) <= 0.05)


def _candidates(p, q, palate):
    """Both landing points of the segment q->p on the dome (brute force over angles)."""
    l = np.linalg.norm(p - q)
    ang = np.linspace(-np.pi, np.pi, 200001)
    pts = q[:2] + l * np.stack([np.cos(ang), np.sin(ang)], 1)
    d = np.linalg.norm(pts - np.asarray(palate.center)[:2], axis=1) - float(palate.radius)
    roots = np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0]
    return [np.array([*pts[i], 0.0]) for i in roots]


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_sphere_turn_lands_on_the_dome_by_the_smaller_of_both_rotations(side):
    ball = Palate(center=[0.0, 0.0, 0.0], radius=10.0, teeth_origin=[5.0, 1.0, 0.0],
                  teeth_up=[0.0, 1.0, 0.0], teeth_height=2.0, teeth_half_width=1.0)
    q = np.array([0.0, 5.0, 0.0])
    p = np.array([8.0 * side, 8.0, 0.0])
    l = float(np.linalg.norm(p - q))
    turn, ok = _median_sphere_turn(jnp.asarray(p), jnp.asarray(q), l, ball)
    assert bool(ok)
    alpha = np.arctan2(p[1] - q[1], p[0] - q[0]) - float(turn)
    new = q + l * np.array([np.cos(alpha), np.sin(alpha), 0.0])
    assert np.linalg.norm(new) == pytest.approx(10.0, abs=1e-9)
    assert np.linalg.norm(new - q) == pytest.approx(l, abs=1e-12)
    both = _candidates(p, q, ball)
    assert len(both) == 2
    nearest = min(both, key=lambda c: np.linalg.norm(c - p))
    np.testing.assert_allclose(new, nearest, atol=1e-3)
    # The mirrored configuration turns the other way (positive: clockwise, like a1).
    assert np.sign(float(turn)) == side


def test_pass1_works_under_jit_vmap_and_matches_eager():
    batch = [BASE.replace(y0=4.0), BASE.replace(x0=-6.0), BASE]
    eager = [avoid_penetration(p, PAL) for p in batch]
    stacked = jax.tree.map(lambda *x: jnp.stack(x), *batch)
    jitted = jax.jit(avoid_penetration)(stacked, PAL)
    for k, e in enumerate(eager):
        np.testing.assert_allclose(np.asarray(jitted.as_vector()[k]), np.asarray(e.as_vector()),
                                   atol=1e-12)


def test_root_outside_the_palate_is_a_value_error():
    p = BASE.replace(x0=-35.0, y0=25.0)
    with pytest.raises(ValueError, match="root vl3"):
        avoid_penetration(p, PAL)
    res = correct_skeleton(p, PAL)  # the jittable form reports it as a value
    assert not bool(res.ok)
    assert not bool(res.root_inside)


def test_root_outside_only_the_virtual_palate_gives_a_best_effort_correction():
    # Root inside the true dome but in the eroded band of the virtual one.
    p = BASE.replace(x0=-24.0, y0=10.0)
    PAL.check_tongue(p)
    with pytest.raises(ValueError, match="virtual palate"):
        PAL.check_tongue(p, margin=None)
    res = correct_skeleton(p, PAL)
    assert not bool(res.root_inside) and not bool(res.ok)
    out = avoid_penetration(p, PAL)  # no error: the movable points are brought inside
    assert _virtual_excess(jtongue.skeleton(out))[[0, 1, 2, 4, 5, 6, 7]].max() <= 1e-9


def test_bad_teeth_step_is_a_value_error():
    with pytest.raises(ValueError, match="teeth_step_mm"):
        avoid_penetration(BASE, PAL, teeth_step_mm=0.0)


def test_surface_margin_scales_with_the_offset():
    assert float(surface_margin(BASE)) == pytest.approx(float(PAL.margin))
    thick = BASE.replace(V0=0.08)
    assert float(surface_margin(thick)) == pytest.approx(1.15 * 12.5)


# ---------------------------------------------------------------------- pass 2 and the margin
SHAPES = {
    "raised": BASE.replace(y0=6.0, l2=25.0),
    "forward": BASE.replace(x0=-4.0, y0=1.0),
    "bent_up": BASE.replace(y0=2.0, a1=float(BASE.a1) + 0.12, l1=21.0, l2=25.0),
}


@pytest.fixture(scope="module")
def corrected_meshes():
    out = {}
    for name, p in SHAPES.items():
        q = avoid_penetration(p, PAL)
        out[name] = (p, q, jtongue.tessellate(q))
    return out


def test_raised_shapes_penetrate_before_pass1(corrected_meshes):
    for name, (p, _, _) in corrected_meshes.items():
        assert _virtual_excess(jtongue.skeleton(p)).max() > 1.0, name


def test_margin_keeps_the_surface_inside_the_dome_and_teeth(corrected_meshes):
    cy = float(PAL.center[1])
    for name, (_, q, mesh) in corrected_meshes.items():
        v = mesh.vertices
        offset = float(q.rho / q.V0)
        dome = v[:, 1] > cy + offset  # away from the dome's rim, where the region is convex
        assert np.asarray(PAL.sphere_excess(v[dome])).max() <= 0, name
        assert np.asarray(PAL.teeth_excess(v)).max() <= 0, name


def test_pass2_leaves_no_mesh_vertex_outside_the_true_palate(corrected_meshes):
    for name, (_, _, mesh) in corrected_meshes.items():
        out = project_into(mesh, PAL)
        assert np.all(np.asarray(PAL.contains(out.vertices, tol=1e-9))), name
        assert np.array_equal(out.faces, mesh.faces)
        moved = np.any(out.vertices != mesh.vertices, axis=1)
        assert moved.sum() == out.info["projected_vertices"]
        assert out.info["projected_vertices"] <= 0.05 * len(mesh.vertices), name


def test_pass2_on_an_uncorrected_tongue_projects_onto_the_boundary():
    p = BASE.replace(y0=12.0, l2=25.0)
    mesh = jtongue.tessellate(p)
    out = project_into(mesh, PAL)
    assert out.info["max_penetration_mm"] > 5.0
    assert np.all(np.asarray(PAL.contains(out.vertices, tol=1e-9)))
    moved = np.any(out.vertices != mesh.vertices, axis=1)
    # Moved vertices lie on the dome or on the teeth plane.
    v = out.vertices[moved]
    on_dome = np.abs(np.linalg.norm(v - np.asarray(PAL.center), axis=1) - float(PAL.radius))
    on_teeth = np.abs(np.asarray(PAL.teeth_excess(v)))
    assert np.all(np.minimum(on_dome, on_teeth) <= 1e-9)


def test_project_points_leaves_inside_points_untouched():
    pts = np.array([[-30.0, 0.0, 0.0], [-30.0, 40.0, 0.0], [3.0, 5.0, 0.0], [-90.0, -40.0, 0.0]])
    out = np.asarray(project_points(pts, PAL))
    np.testing.assert_array_equal(out[[0, 3]], pts[[0, 3]])
    assert np.linalg.norm(out[1] - np.asarray(PAL.center)) == pytest.approx(37.0, abs=1e-9)
    assert np.all(np.asarray(PAL.contains(out, tol=1e-9)))


# ---------------------------------------------------------------------- smooth penalty
def test_penalty_vanishes_inside_and_measures_depth_outside():
    assert float(penetration_penalty(BASE, PAL)) == 0.0
    p = SHAPES["raised"]
    r = np.asarray(penetration_residuals(p, PAL))
    assert r.shape == (20,)
    ex = _virtual_excess(jtongue.skeleton(p))
    deep = ex > 3.0
    assert deep.any()
    # Deep outside, the dome residual is the penetration depth less half the hinge width.
    np.testing.assert_allclose(r[:10][deep], ex[deep] - 0.25, atol=1e-9)
    assert np.all(r[:10][ex <= 0] == 0.0)


def test_penalty_gradient_is_finite_on_the_gates():
    rim = float(VIRT.center[1] - VIRT.floor_drop)
    cases = [
        BASE.replace(y0=rim),  # tip exactly at the virtual dome's rim height
        BASE.replace(x0=-8.0),  # tip through the teeth plane
        BASE.replace(y0=4.0, z0=0.0),  # |z| = 0 for the teeth strip's width gate
    ]
    grad = jax.grad(lambda q: penetration_penalty(q, PAL))
    for p in cases:
        assert np.all(np.isfinite(np.asarray(grad(p).as_vector())))
    g = grad(SHAPES["raised"])
    assert float(g.y0) > 0  # raising the tip further increases the penalty


def test_penetration_residuals_drive_a_least_squares_fit_inside():
    target = SHAPES["raised"]
    v0 = jnp.stack([target.y0, target.a1])

    def residuals(v, _):
        q = eqx.tree_at(lambda p: (p.y0, p.a1), target, (v[0], v[1]))
        anchor = 0.02 * (v - v0) * jnp.array([1.0, 20.0])  # stay near the requested shape
        return jnp.concatenate([penetration_residuals(q, PAL), anchor])

    sol = optx.least_squares(residuals, optx.LevenbergMarquardt(rtol=1e-6, atol=1e-6), v0,
                             max_steps=200, throw=False)
    assert sol.result == optx.RESULTS.successful
    fitted = target.replace(y0=float(sol.value[0]), a1=float(sol.value[1]))
    before = float(penetration_penalty(target, PAL))
    after = float(penetration_penalty(fitted, PAL))
    assert after < 1e-3 * before
    assert _virtual_excess(jtongue.skeleton(fitted)).max() <= 0.5
