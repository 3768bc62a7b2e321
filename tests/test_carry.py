"""Fixed-topology animation meshes: a template carried onto every frame's surface."""

from __future__ import annotations

import logging

import numpy as np
import pytest

import jtongue
from jtongue.animation import animate
from jtongue.coarticulation import SpeakerTargets, coarticulate
from jtongue.model import FIELDS, ShapeParams
from jtongue.speech import Timeline
from jtongue.tessellate import carry_template, template_mesh, tessellate
from jtongue.tessellate._carry import _MIN_ROUNDS, MIN_ANGLE_DEG, TOLERANCE_MM, exact_distance

#: A coarse template keeps the compile and the template quick; the checks do not depend on it.
SPACING = 4.0
N_FRAMES = 24


@pytest.fixture(scope="module")
def rest() -> np.ndarray:
    return np.asarray(ShapeParams.default().as_vector(), np.float64)


@pytest.fixture(scope="module")
def template(rest):
    return template_mesh(ShapeParams.from_vector(rest), spacing_mm=SPACING)


def _rows(rest, **ramps) -> np.ndarray:
    rows = np.repeat(rest[None], N_FRAMES, axis=0)
    for name, (lo, hi) in ramps.items():
        rows[:, FIELDS.index(name)] = np.linspace(lo, hi, N_FRAMES)
    return rows


@pytest.fixture(scope="module")
def motion(rest):
    """A smooth motion: the blade raised and lengthened, the surface thinned a little."""
    a3, l3, v0 = (float(rest[FIELDS.index(k)]) for k in ("a3", "l3", "V0"))
    return _rows(rest, a3=(a3, a3 + 0.3), l3=(l3, l3 + 5.0), V0=(v0, 1.3 * v0))


@pytest.fixture(scope="module")
def carried(template, motion):
    return carry_template(template, motion)


def test_template_is_a_good_closed_mesh(template):
    assert template.is_watertight and template.euler_number == 2
    assert template.info["min_angle_deg"] >= 25.0


def test_same_vertices_in_the_same_order_every_frame(carried, template):
    meshes = carried.meshes()
    assert carried.vertices.shape == (N_FRAMES, len(template.vertices), 3)
    assert carried.fallback_frames == ()
    for m in meshes:
        assert m.vertices.shape == template.vertices.shape
        np.testing.assert_array_equal(m.faces, template.faces)
        assert m.is_watertight
    # the vertices move with the surface, continuously (no reordering between frames)
    step = np.linalg.norm(np.diff(carried.vertices, axis=0), axis=2)
    assert step.max() < 3.0


def test_every_vertex_on_the_surface(carried, motion):
    assert carried.max_residual_mm.max() <= TOLERANCE_MM
    # float64 check of every vertex of a few frames: the Newton path onto the surface
    for k in (0, N_FRAMES // 2, N_FRAMES - 1):
        d = exact_distance(ShapeParams.from_vector(motion[k]), carried.vertices[k])
        assert d.max() <= TOLERANCE_MM
        assert d.max() <= carried.max_residual_mm[k] + 1e-4


def test_quality_every_frame(carried):
    assert carried.min_angle_deg.min() >= MIN_ANGLE_DEG
    assert not carried.flipped_faces.any()
    assert not carried.crossings.any()
    assert (carried.separation > 1.0).all()
    # the recorded angles are the meshes' own
    m = carried.mesh(N_FRAMES - 1)
    t = m.vertices[m.faces]
    worst = 180.0
    for i in range(3):
        u, w = t[:, (i + 1) % 3] - t[:, i], t[:, (i + 2) % 3] - t[:, i]
        c = np.sum(u * w, 1) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1)
        worst = min(worst, float(np.degrees(np.arccos(np.clip(c, -1, 1))).min()))
    assert worst == pytest.approx(carried.min_angle_deg[-1], abs=0.01)
    # outward normals: the face normals agree with the carried vertex normals
    fn = m.face_normals
    assert np.all(np.sum(fn * carried.normals[-1][m.faces].sum(axis=1), axis=1) > 0)


def test_a_topology_change_falls_back_and_is_listed(template, rest, caplog):
    """Thinning the tongue until it breaks into pieces (V0 x 15): the frames whose surface
    is no longer one sphere-like piece cannot be carried and are re-tessellated."""
    v0 = float(rest[FIELDS.index("V0")])
    rows = _rows(rest, V0=(v0, 15.0 * v0))
    with caplog.at_level(logging.WARNING, logger="jtongue.tessellate._carry"):
        out = carry_template(template, rows)
    changed = [k for k in range(N_FRAMES)
               if tessellate(ShapeParams.from_vector(rows[k]), spacing_mm=2.0).n_components > 1]
    assert changed, "the ramp should split the surface"
    assert set(changed) <= set(out.fallback_frames)
    assert 0 not in out.fallback_frames
    for k in out.fallback_frames:
        assert out.fallback_reasons[k]
        mesh = out.mesh(k)
        assert mesh.info["fixed_topology"] is False
        assert mesh.info["fallback_reason"] == out.fallback_reasons[k]
    assert "falls back to marching cubes" in caplog.text


@pytest.fixture(scope="module")
def velar(rest):
    """A velar closure and back: from the rest shape to the speaker's /k/ target (the root
    rises by centimetres, the dorsum to the palate) in ten frames, held, then back to the
    rest shape in one frame (frame 20), as an utterance's closing pause does."""
    k = np.asarray(SpeakerTargets().target("K"), np.float64)
    u = np.clip((np.arange(N_FRAMES) - 3) / 10.0, 0.0, 1.0)[:, None]
    rows = rest + u * (k - rest)
    rows[20:] = rest
    return rows


def test_a_velar_closure_and_a_jump_back_are_carried(template, velar):
    """The stretch of the closure is relaxed by more rounds, and the frame that jumps back
    (whose carry from the stretched previous frame folds) is carried again from the
    template: every frame keeps the template's topology."""
    out = carry_template(template, velar)
    assert out.fallback_frames == ()
    assert out.max_residual_mm.max() <= TOLERANCE_MM
    assert out.min_angle_deg.min() >= MIN_ANGLE_DEG
    assert not out.flipped_faces.any() and not out.crossings.any()
    assert out.info["recovered_frames"] == [20]
    rounds = out.info["relax_rounds"]
    assert rounds.min() == _MIN_ROUNDS and rounds[5:15].max() > _MIN_ROUNDS
    # back on the rest shape, the template's own triangles again (no stretch left over)
    assert out.min_angle_deg[20:].min() >= template.info["min_angle_deg"] - 3.0
    for k in (12, 20):
        d = exact_distance(ShapeParams.from_vector(velar[k]), out.vertices[k])
        assert d.max() <= TOLERANCE_MM


def test_bad_input(template):
    with pytest.raises(jtongue.InputError, match="params_sequence"):
        carry_template(template, np.zeros((2, 5)))
    with pytest.raises(jtongue.InputError, match="template"):
        carry_template("mesh", np.zeros((1, len(FIELDS))))


def test_animate_fixed_end_to_end():
    tl = Timeline.from_durations([("PAU", 0.1), ("T", 0.15), ("AA", 0.15), ("PAU", 0.1)])
    anim = animate(coarticulate(tl, fps=20.0), mesher="fixed")
    frames = list(anim.frames(workers=2))
    assert len(frames) == anim.n_frames
    carried = anim.carried
    n = len(anim.template.vertices)
    assert anim.info["fallback_frames"] == list(carried.fallback_frames)
    for f in frames:
        if f.index in carried.fallback_frames:
            continue
        # pass 2 moves vertices only: same count, same order, same faces
        assert f.mesh.vertices.shape == (n, 3)
        np.testing.assert_array_equal(f.mesh.faces, carried.faces)
        moved = np.linalg.norm(f.mesh.vertices - carried.vertices[f.index], axis=1) > 0
        assert moved.sum() == f.projected_vertices
    assert len(carried.fallback_frames) < anim.n_frames // 2
