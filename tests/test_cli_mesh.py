import json

import pytest

import jtongue
from jtongue.cli import main


def test_mesh_command_writes_mesh_and_picture(tmp_path, capsys):
    params = tmp_path / "p.json"
    jtongue.ShapeParams.default().replace(a2=0.9).to_json(params)
    out = tmp_path / "t.ply"
    png = tmp_path / "v.png"
    rc = main(["mesh", "--params", str(params), "--out", str(out), "--png", str(png)])
    assert rc == 0
    assert out.stat().st_size > 1000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "faces" in capsys.readouterr().out


@pytest.mark.parametrize(
    "doc, message",
    [({"params": {"l2": -3.0}}, "ShapeParams.l2"), ({"params": {"a1": "NaN"}}, "a1"),
     ("{broken", "not valid JSON")],
)
def test_bad_params_file_exits_2_and_writes_nothing(tmp_path, capsys, doc, message):
    params = tmp_path / "p.json"
    params.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    out = tmp_path / "t.obj"
    rc = main(["mesh", "--params", str(params), "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_unknown_format_and_unwritable_folder_exit_2(tmp_path, capsys):
    assert main(["mesh", "--out", str(tmp_path / "t.xyz")]) == 2
    assert "unknown mesh format" in capsys.readouterr().err
    assert main(["mesh", "--out", str(tmp_path / "no" / "t.obj")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["mesh", "--params", str(tmp_path / "none.json"), "--out",
                 str(tmp_path / "t.obj")]) == 2
    assert list(tmp_path.iterdir()) == []


def test_demo_writes_a_tongue_and_an_animation_that_load_back(tmp_path, capsys):
    # The whole demo (about 30 s): the neutral tongue, then the animated sentence.
    import trimesh

    from jtongue.animation import probe_video, read_mouth_cues
    from jtongue.coarticulation import Tracks

    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    mesh = trimesh.load(out / "tongue.obj", process=False)
    assert mesh.is_watertight and mesh.euler_number == 2
    assert f"{out / 'tongue.obj'} ({len(mesh.faces)} faces)" in printed
    assert 60e3 < mesh.volume < 70e3  # mm^3: the neutral tongue's 65 cm^3
    assert jtongue.ShapeParams.from_json(out / "tongue_params.json").to_dict() == (
        jtongue.ShapeParams.default().to_dict())
    assert (out / "tongue.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    anim = out / "animation"
    tracks = Tracks.from_json(anim / "talk_tracks.json")
    assert tracks.n_frames == round(tracks.timeline.duration * tracks.fps) > 10
    frames = sorted((anim / "meshes").glob("frame_*.obj"))
    assert len(frames) == tracks.n_frames
    assert trimesh.load(frames[len(frames) // 2], process=False).is_watertight
    video = probe_video(anim / "talk.mp4")
    assert video["video"] and video["frames"] == tracks.n_frames
    assert video["audio"] == (anim / "talk.wav").exists()  # sound only with espeak-ng
    for cues_file in ("talk_mouth.tsv", "talk_mouth.json"):
        cues = read_mouth_cues(anim / cues_file)
        assert cues[0].start == 0 and cues[-1].end == pytest.approx(tracks.timeline.duration,
                                                                    abs=0.01)
    visemes = json.loads((anim / "talk_visemes.json").read_text())
    assert visemes["format"] == "jtongue.visemes"
    assert len(visemes["frames"]["time"]) == tracks.n_frames
    # it ends with what it wrote, each with its size and how to open it
    summary = printed.split("The demo wrote (path, size, how to open it):\n")[1].splitlines()
    assert f"  {anim / 'talk.mp4'}  (" in summary[3] and "video player" in summary[3]
    assert summary[4].startswith(f"  {anim / 'meshes'}/  ({len(frames)} files, ")
    assert len(summary) == 9 + (anim / "talk.wav").exists(), summary


def test_demo_into_a_file_exits_2(tmp_path, capsys):
    blocker = tmp_path / "out"
    blocker.write_text("x")
    assert main(["demo", "--out", str(blocker), "--no-animation"]) == 2
    err = capsys.readouterr().err
    assert f"{blocker} is a file, not a folder" in err and err.count("\n") == 1
    assert blocker.read_text() == "x" and list(tmp_path.iterdir()) == [blocker]
