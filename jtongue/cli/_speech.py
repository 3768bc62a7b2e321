"""``jtongue speech``: text or timed phonemes -> coarticulated tongue and lip tracks."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .._errors import InputError
from ._mesh import add_palate_option, load_palate

TRACK_SUFFIXES = (".json", ".csv")


def _positive(name: str):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(value) or value <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {text}")
        return value

    return parse


def _check_output(path: str | None, suffixes: tuple[str, ...], what: str) -> None:
    if path is None:
        return
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise InputError(f"cannot write {what} {path}: use a {' or '.join(suffixes)} file")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"cannot write {what} {path}: folder {folder} does not exist")


def read_utterance(args: argparse.Namespace):
    """(timeline, utterance or None, notes, source) from --text / --phonemes / --textgrid."""
    from ..speech import from_text, read_textgrid, read_timeline

    if args.text is not None:
        utterance = from_text(args.text, rate=args.rate, backend=args.backend, voice=args.voice)
        return utterance.timeline, utterance, list(utterance.notes), f"text via {utterance.backend}"
    path = args.phonemes or args.textgrid
    if not Path(path).is_file():
        raise InputError(f"phoneme file {path} does not exist")
    if args.textgrid:
        timeline = read_textgrid(path, tier=args.tier, alphabet=args.alphabet or "auto")
    else:
        timeline = read_timeline(path, alphabet=args.alphabet, units=args.units,
                                 sample_rate=args.sample_rate)
    if args.rate != 1.0:  # a timing file is spoken faster by compressing its times
        timeline = timeline.scaled(1.0 / args.rate)
    return timeline, None, [], str(path)


def speech_targets(args: argparse.Namespace):
    """Tongue targets of ``--speaker`` (default: the bundled speaker) with the palate of
    ``--palate`` (default: the speaker's); ``None`` for the cached default targets.  A bad
    file fails here, before any work."""
    speaker_path = getattr(args, "speaker", None)
    if speaker_path is None and args.palate is None:
        return None
    from ..coarticulation import SpeakerTargets

    speaker = None
    if speaker_path is not None:
        from ..speaker import Speaker

        if not Path(speaker_path).is_file():
            raise InputError(f"speaker file {speaker_path} does not exist")
        speaker = Speaker.load(speaker_path)
    palate = None if args.palate is None else load_palate(args.palate)
    return SpeakerTargets(speaker, palate=palate)


def add_speaker_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--speaker", metavar="SPEAKER.json",
                   help="the speaker whose poses and constrictions are the tongue targets "
                        "('jtongue speaker fit' writes one; default: the bundled speaker)")


def cmd_speech(args: argparse.Namespace) -> int:
    """Build the timeline, run the coarticulation model and write the tracks."""
    _check_output(args.out, TRACK_SUFFIXES, "tracks")
    _check_output(args.wav, (".wav",), "audio")
    _check_output(args.timeline_out, (".tsv",), "timeline")
    targets = speech_targets(args)  # a bad speaker or palate file fails before any work
    timeline, utterance, notes, source = read_utterance(args)
    if args.wav and (utterance is None or utterance.audio is None):
        raise InputError("--wav needs --text with espeak-ng installed (apt-get install "
                         "espeak-ng); the dictionary fallback has no audio")

    from ..coarticulation import coarticulate

    tracks = coarticulate(timeline, model=args.model, fps=args.fps, loudness=args.loudness,
                          targets=targets)
    tracks.save(args.out)
    written = [args.out]
    if args.wav:
        utterance.write_wav(args.wav)
        written.append(args.wav)
    if args.timeline_out:
        from .._io import write_text_atomic

        write_text_atomic(args.timeline_out, timeline.to_tsv())
        written.append(args.timeline_out)
    for note in notes + constriction_notes(tracks):
        print(f"note: {note}")
    print(f"{source}: {len([s for s in timeline if not s.is_pause])} phonemes, "
          f"{timeline.duration:.3f} s, model {tracks.model}, {tracks.n_frames} frames at "
          f"{tracks.fps:g} fps, {len(tracks.keyframes)} key-frames; wrote {', '.join(written)}")
    return 0


def constriction_notes(tracks) -> list[str]:
    """One note per consonant whose constriction in context missed (its context-free
    constriction was used)."""
    return [f"constriction in context missed, the rest pose's used: {m}"
            for m in tracks.info.get("constriction_fallbacks", [])]


def add_utterance_options(p: argparse.ArgumentParser):
    """The options shared by ``jtongue speech`` and ``jtongue animate``.

    Adds the required source group (``--text``, ``--phonemes``, ``--textgrid``) and the timing,
    model and phoneme-reading options; returns the source group so a command can add a source.
    """
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--text", help="English text")
    src.add_argument("--phonemes", metavar="FILE",
                     help="timing file: TSV/CSV 'phoneme,start,end' (s, aligner CSVs with word "
                          "rows too), HTK .lab, TIMIT .phn, xlabel, or MBROLA .pho")
    src.add_argument("--textgrid", metavar="FILE", help="Praat TextGrid with a phone tier")
    p.add_argument("--fps", type=_positive("--fps"), default=30.0,
                   help="frames per second (default 30)")
    p.add_argument("--rate", type=_positive("--rate"), default=1.0,
                   help="speech rate relative to normal (default 1); for a file, its times "
                        "are divided by it")
    p.add_argument("--loudness", type=_positive("--loudness"), default=1.0,
                   help="1 = normal; more accentuates tongue curvature and jaw opening")
    p.add_argument("--model", default="lookahead", choices=["lookahead", "cohen-massaro"])
    p.add_argument("--backend", default="auto", choices=["auto", "espeak", "cmudict"],
                   help="text to phonemes (default: espeak-ng if installed)")
    p.add_argument("--voice", default="en-us", help="espeak-ng voice (default en-us)")
    p.add_argument("--tier", help="TextGrid tier name (default: the phone tier)")
    p.add_argument("--alphabet", choices=["auto", "arpabet", "ipa", "sampa"],
                   help="phoneme labels of the file (default: auto; sampa for .pho)")
    p.add_argument("--units", default="auto", choices=["auto", "seconds", "htk", "samples"],
                   help="times of a 'start end label' file: seconds, HTK 100 ns units or "
                        "sample numbers (default: by suffix, .lab HTK, .phn samples)")
    p.add_argument("--sample-rate", type=_positive("--sample-rate"), default=16000.0,
                   help="sample rate of sample-number times (TIMIT .phn), Hz (default 16000)")
    return src


def register(sub) -> None:
    p = sub.add_parser(
        "speech", help="text or timed phonemes -> tongue and lip tracks",
        description="Coarticulated tongue shape parameters and FACS lip AUs, per key-frame "
                    "and per frame, from text (espeak-ng, or the CMU dictionary fallback), a "
                    "phoneme table/.pho file or a Praat TextGrid.")
    add_utterance_options(p)
    add_palate_option(p, "the consonants' contact geometry", "the speaker's palate")
    add_speaker_option(p)
    p.add_argument("--out", required=True, help="tracks file: .json (key-frames + frames) or "
                   ".csv (frames)")
    p.add_argument("--wav", metavar="FILE.wav", help="also write espeak-ng's audio")
    p.add_argument("--timeline-out", metavar="FILE.tsv", help="also write the timeline")
    p.set_defaults(func=cmd_speech)
