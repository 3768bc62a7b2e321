"""The one glTF convention: static, per-frame and morph-target GLBs, read by real consumers
(pygltflib, trimesh, and the Khronos validator when node and its npm package are there)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pygltflib
import pytest
import trimesh
from gltf_check import accessor as _accessor, needs_validator, validate

import jtongue
from jtongue.cli import main
from jtongue.tessellate import (
    TONGUE_RGBA,
    Mesh,
    MorphTargets,
    frame_morph,
    glb_bytes,
    write_glb,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def mesh() -> Mesh:
    return jtongue.tessellate(jtongue.ShapeParams.default(), spacing_mm=2.0)


def _load(data: bytes) -> pygltflib.GLTF2:
    return pygltflib.GLTF2.load_from_bytes(data)


def _morph_of(mesh: Mesh, k: int = 3) -> MorphTargets:
    """Stand-in targets of the mesh's own topology: smooth, different displacements."""
    v = mesh.vertices
    x = (v[:, 0] - v[:, 0].min()) / np.ptp(v[:, 0])
    moves = [np.outer(x**2, [4.0, 1.0, 0.0]), np.outer(1 - x, [0.0, -3.0, 0.0]),
             np.outer(np.sin(np.pi * x), [0.0, 2.0, 1.0])]
    return MorphTargets(np.stack([v + m for m in moves[:k]]), names=["up", "down", "bulge"][:k],
                        times=np.array([0.0, 0.5, 1.0]),
                        weights=np.array([[0, 0, 0], [1.0, 0, 0.5], [0, 1.0, 0]])[:, :k])


# ---------------------------------------------------------------------- static
def test_static_glb_is_metres_with_glTF_axes_normals_and_a_material(mesh, tmp_path):
    path = mesh.save(tmp_path / "t.glb")
    g = pygltflib.GLTF2().load(str(path))
    prim = g.meshes[0].primitives[0]
    pos = _accessor(g, prim.attributes.POSITION)
    nrm = _accessor(g, prim.attributes.NORMAL)
    idx = _accessor(g, prim.indices).reshape(-1, 3)
    extent = pos.max(axis=0) - pos.min(axis=0)
    # metres: the default tongue is about 5-6 cm in each direction, not 50 000 mm
    assert 0.04 < extent.max() < 0.09 and extent.min() > 0.03
    # glTF axes: +Y is the model's superior y, +Z its anterior x, +X its left z
    mm = mesh.vertices
    np.testing.assert_allclose(pos[:, 1], mm[:, 1] * 1e-3, atol=1e-7)
    np.testing.assert_allclose(pos[:, 2], mm[:, 0] * 1e-3, atol=1e-7)
    np.testing.assert_allclose(pos[:, 0], mm[:, 2] * 1e-3, atol=1e-7)
    # accessor bounds are the data's own
    assert g.accessors[prim.attributes.POSITION].max == pytest.approx(pos.max(axis=0).tolist())
    # unit normals pointing outward: the mapped faces' own normals, and away from the centre
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-5)
    tri = trimesh.Trimesh(pos, idx, process=False)
    assert tri.volume > 0  # counter-clockwise from outside after the reflection
    face_n = np.asarray(tri.face_normals)
    mean_corner_n = nrm[idx].mean(axis=1)
    assert np.mean(np.sum(face_n * mean_corner_n, axis=1) > 0.5) > 0.99
    outward = np.sum((pos - pos.mean(axis=0)) * nrm, axis=1)
    assert np.mean(outward > 0) > 0.9
    mat = g.materials[prim.material]
    assert mat.pbrMetallicRoughness.baseColorFactor == pytest.approx(
        list(TONGUE_RGBA))
    # a second consumer: trimesh reads the same metres and volume
    scene = trimesh.load(path)
    assert scene.extents.max() == pytest.approx(extent.max(), rel=1e-4)
    back = trimesh.load(path, force="mesh")
    assert back.volume == pytest.approx(mesh.volume * 1e-9, rel=1e-3)


def test_cli_mesh_glb_and_obj_normals(mesh, tmp_path, capsys):
    glb, obj = tmp_path / "t.glb", tmp_path / "t.obj"
    assert main(["mesh", "--out", str(glb), "--spacing", "2"]) == 0
    assert main(["mesh", "--out", str(obj), "--spacing", "2"]) == 0
    capsys.readouterr()
    g = pygltflib.GLTF2().load(str(glb))
    acc = g.accessors[g.meshes[0].primitives[0].attributes.POSITION]
    assert max(b - a for a, b in zip(acc.min, acc.max, strict=True)) < 0.1  # metres
    text = obj.read_text()
    n_v = sum(1 for line in text.splitlines() if line.startswith("v "))
    vn = np.array([[float(x) for x in line.split()[1:]] for line in text.splitlines()
                   if line.startswith("vn ")])
    assert len(vn) == n_v > 1000
    np.testing.assert_allclose(np.linalg.norm(vn, axis=1), 1.0, atol=1e-5)
    assert "f 1//1 " in text or any(line.startswith("f ") and "//" in line
                                    for line in text.splitlines())
    back = trimesh.load(obj, force="mesh", process=False)
    assert 0.04 < back.extents.max() / 1000 < 0.09  # OBJ stays in mm
    # trimesh keeps one vertex per v/vn pair, closed; the normals are the mesh's own
    assert len(back.vertices) == n_v and back.is_watertight
    np.testing.assert_allclose(vn, mesh.vertex_normals, atol=1e-5)


# ---------------------------------------------------------------------- per-frame
def test_per_frame_glb_shows_each_node_only_in_its_frame(mesh):
    other = Mesh(mesh.vertices[:, :] * [1.0, 1.05, 1.0], mesh.faces)
    data = glb_bytes([mesh, other, mesh], times=[0.0, 0.1, 0.2], name="talk")
    g = _load(data)
    assert [n.name for n in g.nodes] == ["talk", "frame_0000", "frame_0001", "frame_0002"]
    samplers = g.animations[0].samplers
    assert {s.interpolation for s in samplers} == {"STEP"}
    keys = [(_accessor(g, s.input).tolist(), _accessor(g, s.output)[:, 0].tolist())
            for s in samplers]
    assert keys[1] == ([0.0, pytest.approx(0.1), pytest.approx(0.2)], [0.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="increase"):
        glb_bytes([mesh, mesh], times=[0.1, 0.1])
    with pytest.raises(ValueError, match="one time per mesh"):
        glb_bytes([mesh, mesh], times=[0.0])


# ---------------------------------------------------------------------- morph
def test_morph_glb_has_one_mesh_fixed_vertices_and_named_targets(mesh, tmp_path):
    morph = _morph_of(mesh)
    path = write_glb(tmp_path / "m.glb", mesh, morph=morph)
    g = pygltflib.GLTF2().load(str(path))
    assert len(g.meshes) == 1 and len(g.nodes) == 1
    prim = g.meshes[0].primitives[0]
    n = len(mesh.vertices)
    base = _accessor(g, prim.attributes.POSITION)
    assert len(prim.targets) == 3
    assert g.meshes[0].extras["targetNames"] == ["up", "down", "bulge"]
    for k, t in enumerate(prim.targets):  # pygltflib reads targets as plain dicts
        delta = _accessor(g, t["POSITION"])
        assert delta.shape == (n, 3)
        # base + delta is the target, mapped to metres and glTF axes
        np.testing.assert_allclose(base + delta, morph.positions[k] @ np.array(
            [[0, 0, 1], [0, 1, 0], [1, 0, 0]]).T * 1e-3, atol=2e-7)
        nd = _accessor(g, t["NORMAL"])
        assert np.allclose(np.linalg.norm(_accessor(g, prim.attributes.NORMAL) + nd, axis=1),
                           1.0, atol=1e-5)
        assert g.accessors[t["POSITION"]].min is not None
    (anim,) = g.animations
    (ch,) = anim.channels
    assert (ch.target.path, ch.target.node) == ("weights", 0)
    sampler = anim.samplers[ch.sampler]
    assert sampler.interpolation == "LINEAR"
    np.testing.assert_allclose(_accessor(g, sampler.output).reshape(3, 3), morph.weights)
    assert g.meshes[0].weights == [0.0, 0.0, 0.0]
    # trimesh reads the base mesh of the same topology
    back = trimesh.load(path, force="mesh", process=False)
    assert len(back.vertices) == n


def test_frames_of_one_topology_become_morph_targets_and_others_are_refused(mesh):
    frames = [Mesh(mesh.vertices + [0.0, 0.5 * k, 0.0], mesh.faces) for k in range(4)]
    base, morph = frame_morph(frames, [0.0, 1 / 30, 2 / 30, 3 / 30])
    assert base is frames[0] and morph.positions.shape == (3, len(mesh.vertices), 3)
    np.testing.assert_array_equal(morph.weights, [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    g = _load(glb_bytes(base, morph=morph))
    assert len(g.meshes[0].primitives[0].targets) == 3
    other = jtongue.tessellate(jtongue.ShapeParams.default(), spacing_mm=3.0)
    with pytest.raises(ValueError, match="frame 1 has another topology"):
        frame_morph([mesh, other], [0.0, 0.1])
    with pytest.raises(ValueError, match="distinct names"):
        glb_bytes(mesh, morph=MorphTargets(morph.positions, ["a", "a", "b"]))
    with pytest.raises(ValueError, match=r"\(K, "):
        glb_bytes(mesh, morph=MorphTargets(morph.positions[:, :10], ["a", "b", "c"]))


def test_glb_output_suffix_and_mesh_type_are_checked(mesh, tmp_path):
    with pytest.raises(ValueError, match=r"\.glb suffix"):
        write_glb(tmp_path / "m.gltf", mesh)
    with pytest.raises(ValueError, match="jtongue Mesh"):
        glb_bytes(np.zeros((3, 3)))
    assert list(tmp_path.iterdir()) == []


@needs_validator
def test_khronos_validator_finds_no_issue_in_any_kind_of_glb(mesh, tmp_path):
    static = mesh.save(tmp_path / "static.glb")
    frames = write_glb(tmp_path / "frames.glb", [mesh, mesh, mesh], times=[0.0, 0.1, 0.2])
    morph = write_glb(tmp_path / "morph.glb", mesh, morph=_morph_of(mesh))
    reports = validate(static, frames, morph)
    for r in reports:
        assert (r["errors"], r["warnings"]) == (0, 0), r["messages"]
    # the reader is really there: a broken file is reported
    bad = tmp_path / "bad.glb"
    data = bytearray(static.read_bytes())
    data[12:16] = (10**6).to_bytes(4, "little")  # JSON chunk longer than the file
    bad.write_bytes(bytes(data))
    assert validate(bad)[0]["errors"] > 0


def test_npm_manifest_pins_the_validator():
    manifest = json.loads((ROOT / "package.json").read_text())
    assert "gltf-validator" in manifest["devDependencies"]
    lock = json.load(open(ROOT / "package-lock.json"))
    assert "node_modules/gltf-validator" in lock["packages"]
