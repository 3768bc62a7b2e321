"""The adaptive shrink-wrap tessellator (paper §3.3): surface, closure, acceptability,
adaptivity, topology guard."""

import math

import numpy as np
import pytest
from scipy.stats import spearmanr

import jtongue
from jtongue import presets
from jtongue.tessellate import DEFAULT_ALPHA, DEFAULT_LMAX, deviation_bound, safe_lmax

#: A tongue curled into a ring (tip 9.5 mm from the root): its surface has a tunnel (genus 1),
#: which a sphere shrinking onto it cannot open.
CURLED = {"a2": math.radians(110.0), "a3": math.radians(110.0), "l1": 30.0, "l2": 30.0,
          "l3": 30.0, "V0": 0.3}


def _normals(params, pts):
    _, g = jtongue.field_and_gradient(params, pts)
    g = np.asarray(g)
    return -g / np.linalg.norm(g, axis=1, keepdims=True)


def _surface_distance(params, pts, iters=8):
    """Distance from points to f = V0 along the gradient line (>= the true distance)."""
    x = np.array(pts, dtype=np.float64)
    V0 = float(params.V0)
    for _ in range(iters):
        f, g = jtongue.field_and_gradient(params, x)
        f, g = np.asarray(f), np.asarray(g)
        x = x - ((f - V0) / np.sum(g * g, axis=1))[:, None] * g
    return np.linalg.norm(x - pts, axis=1)


def _first_order_error(params, mesh):
    f, g = jtongue.field_and_gradient(params, mesh.vertices)
    return np.abs(np.asarray(f) - float(params.V0)) / np.linalg.norm(np.asarray(g), axis=1)


def _edge_measures(params, mesh):
    e = mesh.edges_unique
    V = mesh.vertices
    n = _normals(params, V)
    length = np.linalg.norm(V[e[:, 1]] - V[e[:, 0]], axis=1)
    angle = np.arccos(np.clip(np.sum(n[e[:, 0]] * n[e[:, 1]], axis=1), -1.0, 1.0))
    return e, length, angle


def _vertex_edge_length(mesh):
    e = mesh.edges_unique
    length = np.linalg.norm(mesh.vertices[e[:, 1]] - mesh.vertices[e[:, 0]], axis=1)
    n = len(mesh.vertices)
    total = np.bincount(e.ravel(), weights=np.repeat(length, 2), minlength=n)
    return total / np.bincount(e.ravel(), minlength=n)


def _probe_curvature(params, V, radius=1.0):
    """Largest normal turning per mm towards 12 tangent probes at ``radius`` mm (rad/mm)."""
    n = _normals(params, V)
    t1 = np.cross(n, [0.3, 0.5, 0.8])
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    turn = []
    for phi in np.linspace(0.0, 2 * np.pi, 12, endpoint=False):
        nq = _normals(params, V + radius * (np.cos(phi) * t1 + np.sin(phi) * t2))
        turn.append(np.arccos(np.clip(np.sum(nq * n, axis=1), -1.0, 1.0)) / radius)
    return np.max(turn, axis=0)


@pytest.fixture(scope="module")
def default_params():
    return jtongue.ShapeParams.default()


@pytest.fixture(scope="module")
def default_mesh(default_params):
    return jtongue.tessellate(default_params, method="shrinkwrap")


def test_vertices_lie_on_the_surface(default_params, default_mesh):
    assert _first_order_error(default_params, default_mesh).max() <= 1e-4
    assert default_mesh.info["max_vertex_error_mm"] <= 1e-4


def test_mesh_is_a_closed_outward_sphere(default_params, default_mesh):
    m = default_mesh
    assert m.is_watertight
    assert m.euler_number == 2
    assert m.n_components == 1
    assert m.volume > 0
    # every face points the way the surface does (no fold)
    centroids = m.vertices[m.faces].mean(axis=1)
    assert np.all(np.sum(m.face_normals * _normals(default_params, centroids), axis=1) > 0.5)


def test_every_edge_is_acceptable(default_params, default_mesh):
    _, length, angle = _edge_measures(default_params, default_mesh)
    assert length.max() <= DEFAULT_LMAX * (1 + 1e-9)
    assert angle.max() <= DEFAULT_ALPHA * (1 + 1e-6)
    assert default_mesh.info["max_edge_badness"] <= 1.0


def test_triangles_are_smaller_where_the_surface_is_more_curved(default_params, default_mesh):
    # Spearman correlation between the mean edge length at a vertex and the curvature there,
    # measured by probing the field 1 mm around the vertex (independent of the mesh): about
    # -0.6 for shrink-wrap; marching cubes (uniform by construction) is about -0.07.
    curv = _probe_curvature(default_params, default_mesh.vertices)
    rho_sw = spearmanr(_vertex_edge_length(default_mesh), curv)[0]
    mc = jtongue.tessellate(default_params, spacing_mm=2.0)
    rho_mc = spearmanr(_vertex_edge_length(mc), _probe_curvature(default_params, mc.vertices))[0]
    assert rho_sw < -0.45
    assert rho_mc > -0.2


def test_mesh_is_much_leaner_than_marching_cubes_and_well_shaped(default_mesh):
    from jtongue.tessellate import radius_ratio

    q = radius_ratio(default_mesh.vertices, default_mesh.faces)
    assert q.min() > 0.2
    assert np.median(q) > 0.8
    # marching cubes at 2 mm has about 7000 triangles and a similar error
    assert len(default_mesh.faces) < 2500


@pytest.mark.parametrize("name", ["default", *presets.names()])
def test_same_topology_as_marching_cubes(name):
    params = jtongue.ShapeParams.default() if name == "default" else presets.load(name)
    sw = jtongue.tessellate(params, method="shrinkwrap", alpha=math.radians(30), lmax=10.0,
                            check_topology=False)
    mc = jtongue.tessellate(params, spacing_mm=1.0)
    assert (sw.euler_number, sw.n_components) == (mc.euler_number, mc.n_components) == (2, 1)
    assert sw.is_watertight
    assert not sw.info["topology_change_detected"]
    assert not sw.info["seeded_from_marching_cubes"]
    # same solid: the volumes differ by no more than the area times the deviation bound
    assert abs(sw.volume - mc.volume) <= sw.area * sw.info["deviation_bound_mm"]


def test_tunnel_is_detected_and_seeded_from_marching_cubes():
    params = jtongue.ShapeParams.default().replace(**CURLED)
    mc = jtongue.tessellate(params, spacing_mm=1.0)
    assert mc.euler_number == 0  # the ring has a tunnel
    sw = jtongue.tessellate(params, method="shrinkwrap")
    assert sw.info["topology_change_detected"]
    assert sw.info["topology_problem"]
    assert sw.info["seeded_from_marching_cubes"]
    assert (sw.euler_number, sw.n_components) == (mc.euler_number, mc.n_components)
    assert sw.is_watertight
    assert _first_order_error(params, sw).max() <= 1e-4
    _, length, angle = _edge_measures(params, sw)
    assert length.max() <= DEFAULT_LMAX * (1 + 1e-9)
    assert angle.max() <= DEFAULT_ALPHA * (1 + 1e-6)


def test_sphere_only_seed_refuses_a_topology_change():
    params = jtongue.ShapeParams.default().replace(**CURLED)
    with pytest.raises(ValueError, match="shrink-wrap from a sphere failed"):
        jtongue.tessellate(params, method="shrinkwrap", seed="sphere", check_topology=False)


def test_marching_cubes_seed_gives_an_acceptable_mesh(default_params):
    m = jtongue.tessellate(default_params, method="shrinkwrap", seed="marching_cubes",
                           alpha=math.radians(30), lmax=10.0)
    assert m.info["seeded_from_marching_cubes"]
    assert not m.info["topology_change_detected"]
    assert m.is_watertight and m.euler_number == 2
    _, length, angle = _edge_measures(default_params, m)
    assert length.max() <= 10.0 * (1 + 1e-9)
    assert angle.max() <= math.radians(30) * (1 + 1e-6)
    assert _first_order_error(default_params, m).max() <= 1e-4


def test_tolerance_bounds_the_distance_to_the_surface(default_params):
    tol = 0.3
    m = jtongue.tessellate(default_params, method="shrinkwrap", alpha=math.radians(40),
                           lmax=15.0, tolerance_mm=tol)
    w = np.array([(i, j, 6 - i - j) for i in range(7) for j in range(7 - i)], float) / 6
    samples = np.einsum("sk,fkd->fsd", w, m.vertices[m.faces]).reshape(-1, 3)
    err = _surface_distance(default_params, samples)
    assert err.max() <= tol
    assert err.max() > 0.4 * tol  # and the tolerance is used, not wasted
    assert m.info["deviation_bound_mm"] == tol


def test_remeshing_saves_triangles_over_split_only(default_params, default_mesh):
    paper = jtongue.tessellate(default_params, method="shrinkwrap", remesh=False)
    assert paper.is_watertight and paper.euler_number == 2
    assert paper.info["collapses"] == 0 and paper.info["flips"] == 0
    _, length, angle = _edge_measures(default_params, paper)
    assert length.max() <= DEFAULT_LMAX * (1 + 1e-9)
    assert angle.max() <= DEFAULT_ALPHA * (1 + 1e-6)
    assert len(default_mesh.faces) < 0.85 * len(paper.faces)


def test_deviation_bound_is_the_sagitta_of_an_arc():
    # an arc of radius R subtending theta: chord L = 2R sin(theta/2), sagitta R(1 - cos(theta/2))
    R, theta = 7.0, math.radians(24.0)
    L = 2 * R * math.sin(theta / 2)
    assert deviation_bound(L, theta) == pytest.approx(4 / 3 * R * (1 - math.cos(theta / 2)))
    assert safe_lmax(math.radians(20.0), 0.1) == pytest.approx(math.radians(20.0) / 0.1)


@pytest.mark.parametrize("options, field", [
    ({"alpha": 0.0}, "alpha"),
    ({"alpha": 2.0}, "alpha"),
    ({"lmax": -1.0}, "lmax"),
    ({"lmax": float("nan")}, "lmax"),
    ({"tolerance_mm": 0.0}, "tolerance_mm"),
    ({"growth": 0.0}, "growth"),
    ({"seed": "cube"}, "seed"),
    ({"reference_spacing_mm": 0.0}, "reference_spacing_mm"),
])
def test_bad_options_raise_value_error_naming_the_option(default_params, options, field):
    with pytest.raises(ValueError, match=field):
        jtongue.tessellate(default_params, method="shrinkwrap", **options)
