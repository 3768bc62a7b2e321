"""Animation: per-frame skeletons, penetration passes, meshes, video, GLB, `jtongue animate`."""

from __future__ import annotations

import dataclasses
import json
import os
import struct

import numpy as np
import pytest

import jtongue
from jtongue import speech
from jtongue.animation import (
    FrameRenderer,
    animate,
    export,
    interpolate_params,
    mesh_section,
    probe_video,
)
from jtongue.cli import main
from jtongue.coarticulation import AUS, Tracks, coarticulate
from jtongue.model import skeleton
from jtongue.speech import Timeline

needs_espeak = pytest.mark.skipif(not speech.espeak_available(),
                                  reason="libespeak-ng is not installed")

#: Contacts at the teeth (T, S, L) and the dome (K), a high and an open vowel.  The stops' targets
#: press the surface 1 mm into the palate (their contact depth), so the passes have work whatever
#: the presets are; T and K last long enough for frames to fall in their holds.
_PHONES = [("PAU", 0.06), ("T", 0.30), ("AA", 0.14), ("K", 0.24), ("S", 0.08), ("IY", 0.12),
           ("L", 0.08), ("PAU", 0.10)]
DURATION = 1.12
FPS = 15.0


def _timeline() -> Timeline:
    return Timeline.from_durations(_PHONES)


@pytest.fixture(scope="module")
def tracks() -> Tracks:
    return coarticulate(_timeline(), fps=FPS)


@pytest.fixture(scope="module")
def anim(tracks):
    return animate(tracks)


@pytest.fixture(scope="module")
def frames(anim):
    return list(anim.frames(workers=2))


def _phoneme_file(tmp_path, rows=_PHONES, name="utt.tsv"):
    path = tmp_path / name
    t, lines = 0.0, []
    for p, d in rows:
        lines.append(f"{p}\t{t:.3f}\t{t + d:.3f}")
        t += d
    path.write_text("\n".join(lines) + "\n")
    return path


# ---------------------------------------------------------------------- frames and skeletons
@pytest.mark.parametrize("fps", [10.0, 24.0, 30.0])
def test_frame_count_is_duration_times_fps(tracks, fps):
    a = animate(tracks, fps=fps)  # resampled from the 15 fps tracks except at 15
    assert a.n_frames == round(DURATION * fps)
    np.testing.assert_allclose(a.times, np.arange(a.n_frames) / fps)
    assert a.params.shape == (a.n_frames, len(jtongue.FIELDS))


def test_frames_at_the_tracks_rate_take_the_model_values_unchanged(tracks, anim):
    assert not anim.info["resampled"]
    np.testing.assert_array_equal(anim.coarticulated, tracks.params)
    still = ~anim.pass1.changed  # neither pass 1 nor the palate clearing moved them
    still[anim.info["cleared_frames"]] = False
    assert still.any() and not still.all()
    np.testing.assert_array_equal(anim.params[still], tracks.params[still])
    np.testing.assert_array_equal(anim.au_matrix, tracks.au_matrix)  # the lips as modelled


def test_animation_aus_are_views_of_its_matrix_at_the_frame_times(tracks, frames):
    a = animate(tracks, fps=24.0)  # resampled: the AUs are interpolated once, linearly
    np.testing.assert_array_equal(a.au_matrix, tracks.au_matrix_at(a.times))
    for i, au in enumerate(AUS):
        np.testing.assert_array_equal(a.aus[au], a.au_matrix[:, i])
    np.testing.assert_array_equal(a.to_tracks().au_matrix, a.au_matrix)
    for f in frames[::7]:
        row = tracks.au_matrix[f.index]
        assert f.aus == {au: float(row[i]) for i, au in enumerate(AUS)}


def test_skeleton_at_keyframe_times_equals_the_coarticulated_targets(tracks, anim):
    """The speaker's targets lie inside the palate (contacts within the clearing tolerance),
    so pass 1 (with the speaker's margins) and the clearing leave every key-frame as the
    model made it: the interpolation runs through every key-frame."""
    times = np.array([k.time for k in tracks.keyframes])
    got = anim.skeleton_at(times)
    want = np.stack([np.asarray(skeleton(k.shape_params)) for k in tracks.keyframes])
    np.testing.assert_allclose(got, want, atol=1e-9, rtol=0)
    # pass 1 keeps the speaker's median points one thickness inside, not the default 11.5 mm
    thickness = tracks.info["speaker"]["thickness_mm"]
    assert anim.margin <= thickness + 1e-9 and anim.margin != anim.palate.margin


def test_resampling_passes_through_every_keyframe_and_holds_without_overshoot(tracks):
    times = np.array([k.time for k in tracks.keyframes])
    want = np.stack([k.params for k in tracks.keyframes])
    np.testing.assert_allclose(interpolate_params(tracks, times), want, atol=1e-12, rtol=0)
    fine = np.linspace(0.0, tracks.duration, 500)
    dense = interpolate_params(tracks, fine)
    knots = np.vstack([tracks.params, want])
    assert np.all(dense >= knots.min(axis=0) - 1e-12)
    assert np.all(dense <= knots.max(axis=0) + 1e-12)


def test_every_frame_mesh_is_watertight_and_inside_the_palate(anim, frames):
    pal = anim.palate
    assert len(frames) == anim.n_frames
    for f in frames:
        assert f.mesh.is_watertight, f.index
        assert f.mesh.n_components == 1, f.index
    # One containment call over all vertices (one array shape, one compile).
    inside = np.asarray(pal.contains(np.vstack([f.mesh.vertices for f in frames]), tol=1e-6))
    assert bool(inside.all())
    # In the hold of /t/ the tongue touches the palate before pass 2: its surface reaches it
    # (within the contact tolerance), and pass 2 flattens only a few points of the contact.
    hold = [kf for kf in anim.tracks.keyframes if kf.phoneme == "T"][0]
    k = int(np.argmin(np.abs(anim.times - hold.time)))
    raw = jtongue.tessellate(jtongue.ShapeParams.from_vector(anim.params[k]),
                             spacing_mm=anim.spacing_mm)
    excess = np.asarray(pal.excess(raw.vertices))
    assert -0.5 < excess.max() < 0.3
    assert frames[k].projected_vertices < 0.01 * len(raw.vertices)


def test_round_trip_through_tracks_json_changes_nothing(anim, tmp_path):
    path = tmp_path / "t.json"
    anim.to_tracks().save(path)
    again = animate(Tracks.from_json(path))
    # Pass 1, the volume and the clearing are idempotent: the frames come back unchanged.
    np.testing.assert_allclose(again.params, anim.params, atol=1e-9, rtol=0)
    assert not again.pass1.changed.any() and not again.info["cleared_frames"]


def test_every_frame_has_the_speakers_volume_by_default(tracks, anim, frames):
    speaker = tracks.info["speaker"]
    assert anim.info["volume_mode"] == "widths"
    assert anim.rest_volume_mm3 == pytest.approx(speaker["volume_mm3"])
    volumes = np.array([f.mesh.volume for f in frames]) / speaker["volume_mm3"]
    assert np.all(np.abs(volumes - 1.0) <= 0.02), volumes
    # the widths carry the volume: the thickness is the speaker's in every frame
    np.testing.assert_allclose(anim.params[:, -1], anim.params[0, -1], rtol=0, atol=0)


def test_keep_volume_gives_frames_of_free_presets_the_first_frames_volume():
    from jtongue.coarticulation import default_targets

    free = coarticulate(_timeline(), fps=FPS, targets=default_targets())
    assert "speaker" not in free.info
    a = animate(free, keep_volume=True)
    assert a.info["volume_mode"] == "V0"
    for k in (3, 6):
        f = a.frame(k)
        assert f.volume_error is not None and abs(f.volume_error) <= 0.005
        assert f.params.V0 != pytest.approx(float(a.params[k][-1]))
        # Pass 2 may flatten a few vertices afterwards; the volume stays within 1 %.
        assert f.mesh.volume == pytest.approx(a.rest_volume_mm3, rel=0.01)


# ---------------------------------------------------------------------- rendering
def test_mesh_section_is_the_midsagittal_section_of_the_field(frames):
    f = frames[3]
    loops = mesh_section(f.mesh)
    assert len(loops) == 1
    ref = jtongue.sagittal_section(f.params)

    def area(p):
        x, y = p[:, 0], p[:, 1]
        return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))

    assert area(loops[0]) == pytest.approx(area(ref), rel=0.02)


def test_frontal_view_opens_with_the_jaw(anim, frames):
    r = FrameRenderer(anim.palate, anim.timeline, size=(320, 180))
    f = frames[3]
    skin, lips = np.array([243, 210, 189]), np.array([[192, 80, 90], [125, 42, 51]])

    def mouth_pixels(aus):
        img = r.render(dataclasses.replace(f, aus={a: 0.0 for a in f.aus} | aus))
        rows, cols = r.panel_box("frontal")
        panel = img[rows, cols].astype(float)
        panel = panel[: int(0.8 * len(panel))]  # above the AU read-out
        near = lambda c: np.linalg.norm(panel - c, axis=-1) < 40  # noqa: E731
        inside = ~(near(skin) | near(lips[0]) | near(lips[1]))  # mouth, tongue, teeth
        return int(inside.sum()), img

    n_closed, img = mouth_pixels({24: 1.0})
    n_half, _ = mouth_pixels({25: 1.0, 26: 0.3})
    n_wide, _ = mouth_pixels({25: 1.0, 26: 0.9})
    assert img.shape == (180, 320, 3) and img.dtype == np.uint8
    assert 4 * n_closed < n_half < n_wide
    r.close()


# ---------------------------------------------------------------------- outputs
def _glb_json(data: bytes) -> dict:
    magic, version, total = struct.unpack_from("<4sII", data, 0)
    assert (magic, version, total) == (b"glTF", 2, len(data))
    length, kind = struct.unpack_from("<I4s", data, 12)
    assert kind == b"JSON"
    return json.loads(data[20:20 + length])


def test_glb_holds_one_node_per_frame_shown_only_during_its_frame(anim, frames, tmp_path):
    from jtongue.animation import animated_glb

    data = animated_glb([f.mesh for f in frames[:4]], anim.times[:4])
    doc = _glb_json(data)
    assert len(doc["meshes"]) == 4 and doc["nodes"][0]["children"] == [1, 2, 3, 4]
    acc = doc["accessors"]
    for k, f in enumerate(frames[:4]):
        prim = doc["meshes"][k]["primitives"][0]
        assert acc[prim["attributes"]["POSITION"]]["count"] == len(f.mesh.vertices)
        assert acc[prim["indices"]]["count"] == 3 * len(f.mesh.faces)
    channels = doc["animations"][0]["channels"]
    assert sorted(c["target"]["node"] for c in channels) == [1, 2, 3, 4]
    assert {s["interpolation"] for s in doc["animations"][0]["samplers"]} == {"STEP"}
    path = tmp_path / "a.glb"
    export(anim, meshes=path, progress=False, frames=frames)
    import trimesh

    scene = trimesh.load(path)
    assert len(scene.geometry) == anim.n_frames
    # Metres in glTF: the tongue is a few centimetres long.
    assert 0.04 < scene.extents.max() < 0.12


def test_export_writes_meshes_tracks_and_lip_sync_files(anim, frames, tmp_path):
    out = tmp_path / "frames"
    res = export(anim, meshes=out, mesh_format="ply", tracks=tmp_path / "t.json",
                 rhubarb=tmp_path / "m.tsv", visemes=tmp_path / "v.csv", progress=False,
                 frames=frames)
    files = sorted(os.listdir(out))
    assert files == [f"frame_{k:04d}.ply" for k in range(anim.n_frames)]
    assert res.stats["watertight_frames"] == anim.n_frames
    assert Tracks.from_json(tmp_path / "t.json").n_frames == anim.n_frames
    assert (tmp_path / "m.tsv").read_text().startswith("0.00\t")
    assert len((tmp_path / "v.csv").read_text().splitlines()) == anim.n_frames + 1
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]  # no staging left


def test_failed_render_leaves_no_half_written_video_or_meshes(anim, frames, tmp_path,
                                                             monkeypatch):
    from jtongue.animation import _video as render_video

    calls = {"n": 0}
    original = render_video.FrameRenderer.render

    def failing(self, frame):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("disk full")
        return original(self, frame)

    monkeypatch.setattr(render_video.FrameRenderer, "render", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        export(anim, video=tmp_path / "talk.mp4", meshes=tmp_path / "m", size=(160, 96),
               progress=False, frames=frames)
    assert os.listdir(tmp_path) == []


def test_cli_video_reads_back_with_frame_count_and_duration(tmp_path, capsys):
    src = _phoneme_file(tmp_path)
    out = tmp_path / "talk.mp4"
    rc = main(["animate", "--phonemes", str(src), "--out", str(out), "--fps", "8",
               "--size", "192x108", "--rhubarb", str(tmp_path / "c.json"), "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    info = probe_video(out)
    n = round(DURATION * 8)
    assert info["video"] and not info["audio"]  # timed phonemes have no sound
    assert info["frames"] == n
    assert info["seconds"] == pytest.approx(n / 8, abs=1 / 8)
    cues = json.loads((tmp_path / "c.json").read_text())["mouthCues"]
    assert cues[0]["start"] == 0 and cues[-1]["end"] == pytest.approx(DURATION)


@needs_espeak
def test_cli_video_from_text_carries_the_espeak_speech(tmp_path, capsys):
    out = tmp_path / "hi.mp4"
    rc = main(["animate", "--text", "Hi.", "--out", str(out), "--fps", "10", "--size",
               "160x96", "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    duration = speech.from_text("Hi.").timeline.duration
    info = probe_video(out)
    assert info["audio"] and info["frames"] == round(duration * 10)


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize("args, message", [
    (["--out", "{d}/talk.avi"], "unknown format '.avi'"),
    (["--out", "{d}/talk.mp4", "--rhubarb", "{d}/cues.txt"], "unknown format '.txt'"),
    (["--out", "{d}/talk.mp4", "--meshes", "{d}/one.obj"], "cannot hold every frame"),
    (["--out", "{d}/talk.mp4", "--size", "161x96"], "even numbers"),
    (["--out", "{d}/blocker/talk.mp4"], "does not exist"),
])
def test_cli_bad_output_exits_2_and_writes_nothing(tmp_path, capsys, args, message):
    src = _phoneme_file(tmp_path)
    (tmp_path / "blocker").write_text("a file where a folder should be")
    before = sorted(os.listdir(tmp_path))
    argv = ["animate", "--phonemes", str(src), "--no-progress",
            *[a.format(d=tmp_path) for a in args]]
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.parametrize("content", ["", "AA\t0.5\t0.5\n"])
def test_cli_zero_length_utterance_exits_2_and_writes_nothing(tmp_path, capsys, content):
    src = tmp_path / "empty.tsv"
    src.write_text(content)
    assert main(["animate", "--phonemes", str(src), "--out", str(tmp_path / "t.mp4"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "empty.tsv" in err and ("no phoneme rows" in err or "non-positive length" in err)
    assert os.listdir(tmp_path) == ["empty.tsv"]


def test_cli_empty_text_exits_2(tmp_path, capsys):
    assert main(["animate", "--text", "  ", "--backend", "cmudict", "--out",
                 str(tmp_path / "t.mp4")]) == 2
    assert "text is empty" in capsys.readouterr().err
    assert os.listdir(tmp_path) == []
