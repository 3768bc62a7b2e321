"""``jtongue animate``: text or timed phonemes -> talking-tongue video, meshes, lip-sync files."""

from __future__ import annotations

import argparse
from pathlib import Path

from .._errors import InputError
from ._mesh import add_palate_option
from ._speech import (
    _positive,
    add_speaker_option,
    add_utterance_options,
    constriction_notes,
    read_utterance,
    speech_targets,
)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must be WIDTHxHEIGHT, got {text!r}") from None
    return w, h


def cmd_animate(args: argparse.Namespace) -> int:
    """Build the tracks, animate them and write every requested output."""
    # --voice tract: espeak-ng (default voice) still times the phonemes; the sound is the tract's
    tract_voice = getattr(args, "voice", None) == "tract"
    if tract_voice:
        args.voice = "en-us"
    from ..animation import (
        MOUTH_CUE_SUFFIXES,
        VIDEO_SUFFIXES,
        check_output,
        check_recording,
        check_size,
        read_recording,
    )
    from ..animation._animate import _mesh_target

    video = None if args.no_video else args.out
    if video is None and not args.no_video:
        raise InputError("--out is required (or --no-video with --meshes, --tracks, "
                         "--rhubarb or --visemes)")
    # Every output is checked before any work, so bad paths fail fast and write nothing.
    check_output(video, VIDEO_SUFFIXES, "video")
    check_output(args.tracks, (".json", ".csv"), "tracks")
    check_output(args.rhubarb, MOUTH_CUE_SUFFIXES, "mouth cues")
    if args.dat_fps is not None:
        from ..animation._lipsync import _check_dat_fps

        _check_dat_fps(args.dat_fps)
    check_output(args.visemes, (".json", ".csv"), "visemes")
    check_output(args.wav, (".wav",), "audio")
    _, mesh_fmt = _mesh_target(args.meshes, args.mesh_format)
    if args.morph and (args.meshes is None or mesh_fmt != "glb"):
        raise InputError("--morph needs --meshes FILE.glb (one mesh with a morph target per "
                         "frame)")
    size = check_size(args.size)
    if not any([video, args.meshes, args.tracks, args.rhubarb, args.visemes, args.wav]):
        raise InputError("nothing to write: --no-video needs --meshes, --tracks, --rhubarb, "
                         "--visemes or --wav")

    # The recording is read now so a missing or broken file fails before any work; its length
    # is checked once the tracks are known.
    recording = read_recording(args.audio) if args.audio is not None else None
    targets = speech_targets(args)  # a bad speaker or palate file fails before any work
    palate = None if targets is None else targets.palate
    from ..animation import animate, export
    from ..coarticulation import Tracks, coarticulate

    notes: list[str] = []
    utterance = None
    if args.from_tracks is not None:
        tracks = Tracks.from_json(args.from_tracks)
        source = str(args.from_tracks)
    else:
        timeline, utterance, notes, source = read_utterance(args)
        tracks = coarticulate(timeline, model=args.model, fps=args.fps, loudness=args.loudness,
                              targets=targets)
    audio = utterance.audio if utterance is not None else None
    if args.wav and audio is None:
        raise InputError("--wav needs --text with espeak-ng installed (apt-get install "
                         "espeak-ng); the dictionary fallback has no audio")
    if recording is not None:
        # The animation lasts as long as its tracks (Animation.duration), so the check needs
        # no frames yet.
        check_recording(recording, tracks.duration)
    anim = animate(tracks, fps=args.fps, spacing_mm=args.spacing, keep_volume=args.keep_volume,
                   palate=palate, mesher=args.mesher)
    if args.no_audio:
        wav = None
    elif recording is not None:  # the speaker's own recording wins over espeak-ng's speech
        # fitted to the video's n_frames / fps, so the sound ends with the last frame
        length = anim.n_frames / anim.fps
        wav = recording.fitted(length)
        if video is not None and abs(recording.duration - length) >= 0.0005:
            change = "padded with silence" if recording.duration < length else "trimmed"
            notes.append(f"{args.audio} ({recording.duration:.3f} s) {change} to the video's "
                         f"{length:.3f} s")
    else:
        wav = utterance.wav_bytes() if audio is not None else None
    if tract_voice and not args.no_audio and recording is None:
        from ._acoustics import tract_voice_wav

        wav = tract_voice_wav(anim)  # the tract's own sound instead of espeak-ng's
    sound = args.audio or args.wav  # the sound the mouth cues were made for
    result = export(anim, video=video, meshes=args.meshes, mesh_format=args.mesh_format,
                    tracks=args.tracks, rhubarb=args.rhubarb, visemes=args.visemes,
                    audio_wav=wav, size=size, title=args.text,
                    sound_file=str(Path(sound).resolve()) if sound else "",
                    extended_shapes=args.extended_shapes, workers=args.workers,
                    progress=not args.no_progress, morph=args.morph,
                    viseme_names=args.viseme_names, rhubarb_fps=args.dat_fps,
                    preston_blair=args.preston_blair)
    written = [str(p) for p in result.paths.values()]
    if args.wav:
        utterance.write_wav(args.wav)
        written.append(args.wav)
    for note in notes + constriction_notes(tracks):
        print(f"note: {note}")
    if video is not None and utterance is not None and wav is None and not args.no_audio:
        print("note: no audio track (espeak-ng not found; install it for speech)")
    sec, st = result.seconds, result.stats
    failed = anim.info["pass1_failed_frames"]
    if failed:
        print(f"note: pass 1 left {failed} frames partly outside the virtual palate (a tongue "
              "root outside it cannot move); pass 2 projected their surface onto the palate")
    timing = f"{sec['total']:.1f} s"
    if video is not None:
        timing += f" (render {sec['render']:.1f} s, encode {sec['encode']:.1f} s)"
    print(f"{source}: {anim.n_frames} frames at {anim.fps:g} fps ({anim.duration:.2f} s), "
          f"model {tracks.model}; pass 1 corrected {st['pass1_moved_frames']} frames, pass 2 "
          f"projected {st.get('projected_vertices', 0)} vertices; {timing}; "
          f"wrote {', '.join(written)}")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "animate", help="text or timed phonemes -> talking-tongue video, meshes, lip-sync",
        description="Animate the tongue for an utterance: coarticulated skeletons per frame, "
                    "penetration avoidance, one mesh per frame; writes a video (midsagittal "
                    "view, 3-D view, frontal lips, phoneme caption, espeak-ng speech), "
                    "per-frame meshes or one GLB, tracks JSON, Rhubarb mouth cues and Oculus "
                    "visemes.")
    src = add_utterance_options(p)
    src.add_argument("--from-tracks", metavar="FILE.json",
                     help="tracks written by 'jtongue speech' or --tracks")
    p.add_argument("--out", metavar="VIDEO", help="video file: .mp4, .mkv or .mov")
    add_palate_option(p, "for the contacts, penetration avoidance and the video",
                      "the speaker's palate")
    add_speaker_option(p)
    p.add_argument("--meshes", metavar="DIR|FILE.glb",
                   help="per-frame meshes: a folder (frame_NNNN.obj, ...) or one animated .glb")
    p.add_argument("--mesh-format", default="obj", choices=["obj", "ply", "stl", "glb"],
                   help="format of the files in the --meshes folder (default obj)")
    p.add_argument("--tracks", metavar="FILE.json",
                   help="per-frame parameters (as tessellated) and AU tracks: .json or .csv")
    p.add_argument("--morph", action="store_true",
                   help="with --meshes FILE.glb: one mesh with a morph target per frame and a "
                        "weights animation (needs frames of one topology: a fixed-topology "
                        "mesher)")
    p.add_argument("--rhubarb", metavar="FILE.tsv",
                   help="Rhubarb Lip Sync mouth cues: .tsv, .json, .xml or .dat (Moho switch "
                        "data)")
    p.add_argument("--dat-fps", type=_positive("--dat-fps"), default=None, metavar="FPS",
                   help="frame rate of a .dat mouth-cue file, 24..100 (default: the "
                        "animation's --fps when in that range, else 24)")
    p.add_argument("--preston-blair", action="store_true",
                   help="Preston Blair shape names (MBP, etc, E, AI, O, U, FV, L, rest) in a "
                        ".dat mouth-cue file")
    p.add_argument("--extended-shapes", default="GHX",
                   help="Rhubarb extended shapes to use, a subset of GHX (default GHX)")
    p.add_argument("--visemes", metavar="FILE.json",
                   help="viseme weights per frame: .json or .csv")
    p.add_argument("--viseme-names", default="oculus", choices=["oculus", "rpm", "arkit"],
                   help="names of the --visemes columns: Oculus (sil PP ... ou), Ready Player "
                        "Me / TalkingHead blend shapes (viseme_sil ... viseme_U) or ARKit "
                        "blend shapes (jawOpen ... tongueOut; see docs/engines.md)")
    p.add_argument("--wav", metavar="FILE.wav", help="also write espeak-ng's audio")
    p.add_argument("--audio", metavar="RECORDING.wav",
                   help="mux this recording (PCM or float WAV) into the video instead of "
                        "espeak-ng's speech; the timing (--phonemes, --textgrid or "
                        "--from-tracks) must be made from this same recording. Its length must "
                        "match the animation's within max(0.1 s, 2 %%); its tail is then padded "
                        "with silence or trimmed to the video's length")
    p.add_argument("--mesher", default="marching-cubes",
                   choices=["marching-cubes", "shrinkwrap", "fixed"],
                   help="tessellator of the frame meshes: marching cubes on a grid of --spacing, "
                        "the paper's adaptive shrink-wrap, or fixed: one template of the first "
                        "frame carried onto every frame (same vertices in the same order every "
                        "frame; a frame that cannot be carried is made by marching cubes and "
                        "reported) (default marching-cubes)")
    p.add_argument("--spacing", type=_positive("--spacing"), default=1.5,
                   help="marching-cubes spacing of the frame meshes, mm (default 1.5)")
    vol = p.add_mutually_exclusive_group()
    vol.add_argument("--keep-volume", dest="keep_volume", action="store_true", default=None,
                     help="keep the volume (the default for a speaker's tracks, by the "
                          "widths; for tracks of free presets: the first frame's, by V0)")
    vol.add_argument("--no-keep-volume", dest="keep_volume", action="store_false",
                     help="leave every frame's volume as the coarticulation made it")
    p.add_argument("--size", type=_size, default=(960, 540),
                   help="video size WIDTHxHEIGHT in pixels, even numbers (default 960x540)")
    p.add_argument("--workers", type=int, default=2, help="tessellation threads (default 2)")
    p.add_argument("--no-video", action="store_true", help="write only the other outputs")
    p.add_argument("--no-audio", action="store_true",
                   help="do not mux speech (espeak-ng's or --audio) into the video")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_animate)
