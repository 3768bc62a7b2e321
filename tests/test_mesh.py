import numpy as np
import pytest
import trimesh

import jtongue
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


def test_volume_and_area_agree_with_trimesh(default_mesh):
    t = default_mesh.to_trimesh()
    assert abs(t.volume - default_mesh.volume) < 1e-6 * t.volume
    assert abs(t.area - default_mesh.area) < 1e-6 * t.area


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".glb"])
def test_save_writes_each_format_readable_back(tmp_path, default_mesh, suffix):
    path = default_mesh.save(tmp_path / f"t{suffix}")
    back = trimesh.load(path, force="mesh", process=True)
    assert abs(back.volume - default_mesh.volume) < 1e-3 * default_mesh.volume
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
