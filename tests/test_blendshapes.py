"""The blend-shape rig: one mesh, a morph target per viseme and tongueOut, of one topology,
read back by pygltflib, trimesh and the Khronos validator; `jtongue blendshapes` and
`jtongue animate --morph`."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest
import trimesh
from gltf_check import accessor as _accessor, needs_validator, validate

import jtongue
from jtongue.animation import (
    ARKIT_SHAPES,
    RPM_VISEMES,
    VISEMES,
    _blendshapes as bs,
    arkit_matrix,
    export,
    viseme_weights,
)
from jtongue.cli import main
from jtongue.speech import Timeline

#: A coarse template keeps the carry of the 16 targets short (about 760 vertices).
SPACING_MM = 6.0


@pytest.fixture(scope="module")
def rig() -> bs.Rig:
    return bs.build_rig(spacing_mm=SPACING_MM)


def _timeline() -> Timeline:
    return Timeline.from_durations([("PAU", 0.1), ("T", 0.1), ("AA", 0.2), ("K", 0.1),
                                    ("UW", 0.2), ("PAU", 0.1)])


def test_rig_targets_share_the_base_topology_and_move_where_the_phonemes_do(rig):
    n = len(rig.base.vertices)
    assert rig.names == (*VISEMES, "tongueOut")
    assert rig.shapes.shape == rig.positions.shape == (16, n, 3)
    assert rig.base.is_watertight
    move = np.linalg.norm(rig.shapes - rig.base.vertices, axis=2)
    idx = {v: i for i, v in enumerate(rig.names)}
    # the lip visemes and the silence keep the rest tongue exactly
    for v in ("sil", "PP", "FF"):
        assert not move[idx[v]].any(), v
    # every target lies on its own surface
    assert max(rig.info["max_residual_mm"].values()) < 0.05
    # the tongue visemes move it by centimetres; tongueOut puts the tip past the incisors
    for v in ("DD", "kk", "aa", "ih", "ou"):
        assert move[idx[v]].max() > 5.0, v
    tip_out = rig.shapes[idx["tongueOut"]][:, 0].max()
    assert tip_out > 0.0 > rig.base.vertices[:, 0].max()  # x: anterior of the incisal edge
    # /k/ raises the back of the tongue, /t/ its front, relative to the rest
    back = rig.base.vertices[:, 0] < np.percentile(rig.base.vertices[:, 0], 30)
    front = rig.base.vertices[:, 0] > np.percentile(rig.base.vertices[:, 0], 80)
    dy = rig.shapes[:, :, 1] - rig.base.vertices[:, 1]
    assert dy[idx["kk"], back].mean() > dy[idx["DD"], back].mean()
    assert dy[idx["DD"], front].mean() > dy[idx["kk"], front].mean()


def test_rig_glb_is_one_mesh_with_named_targets_and_a_weights_track(rig, tmp_path):
    tl = _timeline()
    track = viseme_weights(tl, np.arange(0, tl.duration, 1 / 30))
    path = rig.save(tmp_path / "rig.glb", track)
    g = pygltflib.GLTF2().load(str(path))
    assert len(g.meshes) == 1
    prim = g.meshes[0].primitives[0]
    n = len(rig.base.vertices)
    assert g.accessors[prim.attributes.POSITION].count == n
    assert len(prim.targets) == 16
    assert all(g.accessors[t["POSITION"]].count == n for t in prim.targets)
    assert g.meshes[0].extras["targetNames"] == [*VISEMES, "tongueOut"]
    sampler = g.animations[0].samplers[0]
    w = _accessor(g, sampler.output).reshape(len(track.times), 16)
    np.testing.assert_allclose(w[:, :15], track.weights, atol=1e-6)
    assert not w[:, 15].any()
    back = trimesh.load(path, force="mesh", process=False)
    assert len(back.vertices) == n and 0.03 < back.extents.max() < 0.1  # metres


def test_rpm_and_arkit_names_of_the_same_rig(rig):
    rpm = rig.renamed("rpm")
    assert rpm.names == (*RPM_VISEMES, "tongueOut")
    np.testing.assert_array_equal(rpm.positions, rig.shapes)
    ark = rig.renamed("arkit")
    assert ark.names == ARKIT_SHAPES and ark.positions.shape[0] == 20
    # driving the ARKit rig with a viseme's coefficients gives (nearly) that viseme's tongue
    m = arkit_matrix()
    deltas = ark.positions - rig.base.vertices
    for i, v in enumerate(VISEMES):
        shape = rig.base.vertices + np.tensordot(m[i], deltas, axes=1)
        rms = np.sqrt(np.mean(np.sum((shape - rig.shapes[i]) ** 2, axis=1)))
        assert rms == pytest.approx(ark.arkit_residual_mm[v], abs=1e-9)
    np.testing.assert_array_equal(ark.positions[-1], rig.shapes[-1])  # tongueOut itself
    assert ark.arkit_residual_mm["sil"] < 1e-9
    w = ark.track_weights(viseme_weights(_timeline(), np.array([0.25])))
    assert w.shape == (1, 20)


@needs_validator
def test_rig_glbs_are_validator_clean(rig, tmp_path):
    tl = _timeline()
    track = viseme_weights(tl, np.arange(0, tl.duration, 1 / 30))
    a = rig.save(tmp_path / "oculus.glb", track)
    b = rig.renamed("arkit").save(tmp_path / "arkit.glb", track)
    for r in validate(a, b):
        assert (r["errors"], r["warnings"]) == (0, 0), r["messages"]


def test_cli_blendshapes_builds_and_writes_the_rig(rig, tmp_path, monkeypatch, capsys):
    timing = tmp_path / "t.tsv"
    timing.write_text("phoneme\tstart\tend\nPAU\t0\t0.1\nAA\t0.1\t0.3\nPAU\t0.3\t0.4\n")
    seen = {}

    def built(targets, *, names, spacing_mm):  # the rig of the fixture: no second carry
        seen.update(names=names, spacing_mm=spacing_mm, speaker=targets.speaker.name)
        return rig.renamed(names)

    monkeypatch.setattr(bs, "build_rig", built)
    out = tmp_path / "rig.glb"
    assert main(["blendshapes", "--out", str(out), "--timing", str(timing), "--fps", "25",
                 "--viseme-names", "rpm", "--spacing", str(SPACING_MM)]) == 0
    assert "16 morph targets" in capsys.readouterr().out
    assert seen["names"] == "rpm" and seen["spacing_mm"] == SPACING_MM
    g = pygltflib.GLTF2().load(str(out))
    assert g.meshes[0].extras["targetNames"][-4:] == ["viseme_I", "viseme_O", "viseme_U",
                                                      "tongueOut"]
    times = _accessor(g, g.animations[0].samplers[0].input)
    np.testing.assert_allclose(times, np.arange(10) / 25, atol=1e-6)
    assert main(["blendshapes", "--out", str(tmp_path / "r.obj")]) == 2
    assert main(["blendshapes", "--out", str(out), "--timing", str(tmp_path / "no.tsv")]) == 2
    err = capsys.readouterr().err
    assert "unknown format '.obj'" in err and "no.tsv does not exist" in err


def test_animate_morph_writes_one_mesh_with_a_target_per_frame(rig, tmp_path):
    # frames of one topology (the rig's shapes standing for a fixed-topology mesher's frames)
    tl = _timeline()
    anim = jtongue.animation.animate(tl, fps=10.0)
    frames = []
    for k in range(anim.n_frames):
        mesh = jtongue.Mesh(rig.shapes[k % 16], rig.base.faces)
        frames.append(jtongue.animation.AnimationFrame(
            index=k, time=float(anim.times[k]), params=anim.frame_params(k), mesh=mesh, aus={},
            segment=0, phoneme="PAU", pass1_moved=False, projected_vertices=0,
            volume_error=None))
    path = tmp_path / "talk.glb"
    export(anim, meshes=path, morph=True, progress=False, frames=frames)
    g = pygltflib.GLTF2().load(str(path))
    assert len(g.meshes) == 1 and len(g.meshes[0].primitives[0].targets) == anim.n_frames - 1
    w = _accessor(g, g.animations[0].samplers[0].output).reshape(anim.n_frames, -1)
    np.testing.assert_array_equal(w[1:], np.eye(anim.n_frames - 1))
    with pytest.raises(ValueError, match="morph targets need a .glb"):
        export(anim, meshes=tmp_path / "dir", mesh_format="obj", morph=True, progress=False,
               frames=frames)
