import ast
from pathlib import Path

import numpy as np
import pytest
import trimesh

import jtongue
from jtongue.animation import mesh_section
from jtongue.tessellate import MAX_GRID_NODES


@pytest.fixture(scope="module")
def default_mesh():
    return jtongue.tessellate(jtongue.ShapeParams.default())


def test_mesh_is_watertight_single_component_sphere_like(default_mesh):
    m = default_mesh
    assert m.is_watertight
    assert m.n_components == 1
    assert m.euler_number == 2
    t = m.to_trimesh()
    assert t.is_watertight and t.is_winding_consistent


def test_mesh_faces_point_outward_and_volume_is_positive(default_mesh):
    m = default_mesh
    assert m.volume > 0
    p = jtongue.ShapeParams.default()
    _, g = jtongue.field_and_gradient(p, m.vertices)
    outward = -np.asarray(g) / np.linalg.norm(np.asarray(g), axis=1, keepdims=True)
    cos = np.sum(outward * m.vertex_normals, axis=1)
    assert np.mean(cos > 0.9) > 0.99


def test_vertices_lie_on_the_surface_within_1e_3_mm(default_mesh):
    m = default_mesh
    p = jtongue.ShapeParams.default()
    f, g = jtongue.field_and_gradient(p, m.vertices)
    err = np.abs(np.asarray(f) - float(p.V0)) / np.linalg.norm(np.asarray(g), axis=1)
    assert err.max() <= 1e-3
    assert m.info["max_vertex_error_mm"] <= 1e-3


def test_mesh_of_symmetric_params_is_mirror_symmetric(default_mesh):
    m = default_mesh
    p = jtongue.ShapeParams.default()
    mirrored = m.vertices * np.array([1, 1, -1])
    f, g = jtongue.field_and_gradient(p, mirrored)
    err = np.abs(np.asarray(f) - float(p.V0)) / np.linalg.norm(np.asarray(g), axis=1)
    assert err.max() <= 1e-3
    assert abs(m.vertices[:, 2].max() + m.vertices[:, 2].min()) < 1e-3


def test_narrow_band_gives_the_same_mesh_as_the_full_grid(default_mesh):
    full = jtongue.tessellate(jtongue.ShapeParams.default(), narrow_band=False)
    assert full.info["field_evaluations"] > default_mesh.info["field_evaluations"]
    assert len(full.faces) == len(default_mesh.faces)
    np.testing.assert_allclose(full.vertices, default_mesh.vertices, atol=1e-6)


def test_default_tongue_sits_inside_the_default_palate(default_mesh):
    pal = jtongue.Palate.default()
    assert bool(np.all(np.asarray(pal.contains(default_mesh.vertices))))


def test_volume_kept_from_the_orientation_test_is_trimeshs_volume(default_mesh):
    # tessellate keeps the signed volume its orientation test computed; a fresh Mesh of the
    # same arrays asks trimesh
    fresh = jtongue.Mesh(default_mesh.vertices, default_mesh.faces)
    assert default_mesh.volume == pytest.approx(fresh.volume, rel=1e-12)
    assert fresh.volume == pytest.approx(default_mesh.to_trimesh().volume, rel=1e-12)


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".glb"])
def test_save_writes_each_format_readable_back(tmp_path, default_mesh, suffix):
    path = default_mesh.save(tmp_path / f"t{suffix}")
    back = trimesh.load(path, force="mesh", process=True)
    unit = 1e-9 if suffix == ".glb" else 1.0  # m^3 per mm^3: GLB is in metres, the rest in mm
    assert abs(back.volume - unit * default_mesh.volume) < 1e-3 * unit * default_mesh.volume
    assert [p.name for p in tmp_path.iterdir()] == [f"t{suffix}"]  # no temp file left


def test_bad_output_and_grid_requests_are_clear_errors(tmp_path, default_mesh):
    with pytest.raises(ValueError, match="unknown mesh format"):
        default_mesh.save(tmp_path / "t.xyz")
    with pytest.raises(ValueError, match="does not exist"):
        default_mesh.save(tmp_path / "missing" / "t.obj")
    with pytest.raises(ValueError, match="spacing_mm"):
        jtongue.tessellate(jtongue.ShapeParams.default(), spacing_mm=0.0)
    with pytest.raises(ValueError, match=f"{MAX_GRID_NODES:,}"):
        jtongue.tessellate(jtongue.ShapeParams.default(), spacing_mm=0.02)
    with pytest.raises(ValueError, match="unknown tessellation method"):
        jtongue.tessellate(jtongue.ShapeParams.default(), method="voxels")
    assert list(tmp_path.iterdir()) == []


def test_asymmetric_and_thin_tongues_mesh_cleanly():
    p = jtongue.ShapeParams.default().replace(c4=0.5, c5=-0.4, z0=2.0, V0=0.16, a2=1.0)
    m = jtongue.tessellate(p, spacing_mm=1.0)
    assert m.is_watertight and m.euler_number == 2 and m.n_components == 1


# ---------------------------------------------------------------------- Mesh on small meshes
def _sphere(radius=10.0, subdivisions=2):
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(s.vertices), np.asarray(s.faces)


def test_properties_of_open_flipped_and_two_piece_meshes():
    V, F = _sphere()
    closed = jtongue.Mesh(V, F)
    assert closed.is_watertight and closed.euler_number == 2 and closed.n_components == 1
    assert len(closed.edges_unique) == 3 * len(F) // 2
    assert np.all(closed.edges_unique[:, 0] < closed.edges_unique[:, 1])
    # a hole: one boundary loop, V - E + F = 1
    opened = jtongue.Mesh(V, F[1:])
    assert not opened.is_watertight and opened.euler_number == 1
    # every edge still shared by two faces, but one face turned against its neighbours
    flipped = jtongue.Mesh(V, np.vstack([F[:1, ::-1], F[1:]]))
    assert not flipped.is_watertight and flipped.euler_number == 2
    # two spheres and a vertex no face uses: the stray vertex is neither a component nor
    # in the bounds
    stray = np.array([[500.0, 0.0, 0.0]])
    two = jtongue.Mesh(np.vstack([V, V + [100.0, 0.0, 0.0], stray]),
                       np.vstack([F, F + len(V)]))
    assert two.is_watertight and two.n_components == 2 and two.euler_number == 4
    np.testing.assert_array_equal(two.bounds, [V.min(axis=0), V.max(axis=0) + [100.0, 0, 0]])
    assert two.volume == pytest.approx(2 * closed.volume, rel=1e-12)
    np.testing.assert_array_equal(two.vertex_normals[-1], 0.0)


def test_vertex_normals_are_area_weighted_and_vertices_untouched():
    V, F = _sphere(subdivisions=1)
    V = V * [1.0, 0.6, 0.3]  # an ellipsoid: faces of different size and shape
    V[0] += [0.0, 0.0, 0.8]
    m = jtongue.Mesh(V, F)
    cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    want = np.zeros_like(V)
    for k in range(3):
        np.add.at(want, F[:, k], cross)
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    np.testing.assert_allclose(m.vertex_normals, want, rtol=0, atol=1e-14)
    np.testing.assert_allclose(m.face_normals,
                               cross / np.linalg.norm(cross, axis=1, keepdims=True),
                               rtol=0, atol=1e-14)
    assert m.area == pytest.approx(0.5 * np.linalg.norm(cross, axis=1).sum(), rel=1e-14)
    # duplicated vertices are not merged (trimesh's processing is off): the seam stays open
    Vd = np.vstack([V, V[:1]])
    Fd = F.copy()
    Fd[Fd == 0] = np.where(np.arange(np.sum(Fd == 0)) % 2 == 0, 0, len(V))
    seam = jtongue.Mesh(Vd, Fd)
    assert len(seam.vertices) == len(V) + 1 and not seam.is_watertight
    np.testing.assert_array_equal(seam.vertices, Vd)


def test_section_through_vertices_on_the_plane_is_one_clean_loop():
    # an icosphere has vertices exactly on z = 0: each must appear once in the loop
    r = 10.0
    V, F = _sphere(radius=r, subdivisions=3)
    assert np.sum(V[:, 2] == 0.0) > 0
    loops = mesh_section(jtongue.Mesh(V, F))
    assert len(loops) == 1
    loop = loops[0]
    assert loop.shape[1] == 2
    assert np.linalg.norm(np.diff(np.vstack([loop, loop[:1]]), axis=0), axis=1).min() > 1e-6
    radius = np.linalg.norm(loop, axis=1)
    assert radius.max() <= r * (1 + 1e-9) and radius.min() > 0.98 * r
    x, y = loop[:, 0], loop[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area == pytest.approx(np.pi * r * r, rel=0.01)
    assert mesh_section(jtongue.Mesh(V, F), z=2 * r) == []


def test_tessellate_modules_import_each_other_in_one_direction():
    """Sibling imports of jtongue/tessellate, at any depth (also inside functions), form no
    cycle: each module uses only modules above it in this order."""
    order = ["_gltf", "_mesh", "_kernels", "_marching", "_shrinkwrap", "_carry", "_tessellate"]
    folder = Path(jtongue.__file__).parent / "tessellate"
    assert sorted(p.stem for p in folder.glob("_*.py") if p.stem != "__init__") == sorted(order)
    for i, name in enumerate(order):
        tree = ast.parse((folder / f"{name}.py").read_text())
        used = {node.module for node in ast.walk(tree)
                if isinstance(node, ast.ImportFrom) and node.level == 1}
        assert used <= set(order[:i]), (name, used)
