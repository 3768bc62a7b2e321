"""``jtongue blendshapes``: a speaker's tongue as one GLB mesh with a morph target per viseme."""

from __future__ import annotations

import argparse
from pathlib import Path

from .._errors import InputError
from ._speech import _positive


def _timeline(args: argparse.Namespace):
    """The utterance of ``--text`` or ``--timing`` (``None`` without one)."""
    from ..speech import from_text, read_textgrid, read_timeline

    if args.text is not None:
        return from_text(args.text).timeline
    if args.timing is None:
        return None
    path = Path(args.timing)
    if not path.is_file():
        raise InputError(f"timing file {path} does not exist")
    if path.suffix.lower() == ".textgrid":
        return read_textgrid(path)
    return read_timeline(path)


def cmd_blendshapes(args: argparse.Namespace) -> int:
    """Build the rig (and the weights track of an utterance) and write the GLB."""
    from ..animation import check_output

    check_output(args.out, (".glb",), "rig")
    from ..animation._lipsync import check_viseme_style

    style = check_viseme_style(args.viseme_names)
    from ..coarticulation import SpeakerTargets

    speaker = None
    if args.speaker is not None:
        from ..speaker import Speaker

        if not Path(args.speaker).is_file():
            raise InputError(f"speaker file {args.speaker} does not exist")
        speaker = Speaker.load(args.speaker)
    timeline = _timeline(args)  # a bad timing file fails before the rig is built
    targets = SpeakerTargets(speaker)
    from ..animation import viseme_weights
    from ..animation._blendshapes import build_rig
    from ..coarticulation import frame_times

    rig = build_rig(targets, names=style, spacing_mm=args.spacing)
    track = None
    if timeline is not None:
        track = viseme_weights(timeline, frame_times(timeline.duration, args.fps))
    rig.save(args.out, track)
    what = f"{len(rig.names)} morph targets on {len(rig.base.vertices)} vertices"
    if track is not None:
        what += f", weights of {len(track.times)} frames at {args.fps:g} fps"
    print(f"wrote {args.out}: {what} ({style} names)")
    if rig.fallbacks:
        print(f"note: the carried mesh of {', '.join(rig.fallbacks)} failed a check of the "
              "fixed-topology carry; those targets are the carry's attempt")
    if rig.arkit_residual_mm:
        worst = max(rig.arkit_residual_mm, key=rig.arkit_residual_mm.get)
        print(f"note: ARKit names: the least-squares rig misses viseme {worst} by "
              f"{rig.arkit_residual_mm[worst]:.2f} mm RMS (the worst)")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "blendshapes", help="a speaker's tongue as a blend-shape rig (GLB morph targets)",
        description="Write one glTF mesh of the speaker's rest tongue with a morph target per "
                    "Oculus viseme (sil PP FF TH DD kk CH SS nn RR aa E ih oh ou) and ARKit's "
                    "tongueOut, all of one topology; with --text or --timing, also the "
                    "weights animation of that utterance.")
    p.add_argument("--speaker", metavar="SPEAKER.json",
                   help="the speaker ('jtongue speaker fit' writes one; default: the bundled "
                        "speaker)")
    p.add_argument("--out", required=True, metavar="RIG.glb", help="the rig, a .glb file")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--text", help="English text whose viseme weights animate the rig")
    src.add_argument("--timing", metavar="FILE",
                     help="timing file (TSV/CSV phonemes, .lab, .phn, or a Praat .TextGrid)")
    p.add_argument("--fps", type=_positive("--fps"), default=30.0,
                   help="frames per second of the weights animation (default 30)")
    p.add_argument("--viseme-names", default="oculus", choices=["oculus", "rpm", "arkit"],
                   help="target names: Oculus (sil ... ou), Ready Player Me / TalkingHead "
                        "(viseme_sil ... viseme_U), or ARKit blend shapes (jawOpen ... "
                        "tongueOut, a least-squares rig; see docs/engines.md)")
    p.add_argument("--spacing", type=_positive("--spacing"), default=None, metavar="MM",
                   help="longest edge of the rig's mesh, mm (default 3)")
    p.set_defaults(func=cmd_blendshapes)
