"""``jtongue formants`` (a shape's formants, its vowel as a WAV) and ``jtongue invert`` (the
formants of a recording -> tongue tracks).

Formant tracking is a NumPy LPC tracker (autocorrelation method, Levinson-Durbin): it needs no
dependency, and the recordings it is meant for (one speaker's sustained vowels and slow
speech) are what LPC tracks well; praat's Burg tracker would add a compiled dependency for
little gain here.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from .._errors import InputError

#: Tracker settings: analysis rate, window, hop, LPC order, formant limits.
TRACK_RATE = 10000
TRACK_WINDOW_S = 0.025
TRACK_HOP_S = 0.010
LPC_ORDER = 12
MIN_FORMANT_HZ = 90.0
MAX_BANDWIDTH_HZ = 500.0
#: Frames quieter than this fraction of the loudest frame's energy are unvoiced.
VOICED_ENERGY = 0.02


def _lpc(frame: np.ndarray, order: int) -> np.ndarray:
    """LPC polynomial ``a`` (a[0] = 1) by the autocorrelation method (Levinson-Durbin)."""
    r = np.correlate(frame, frame, "full")[len(frame) - 1: len(frame) + order]
    a = np.zeros(order + 1)
    a[0] = 1.0
    err = r[0] * (1 + 1e-9) + 1e-12
    for i in range(1, order + 1):
        k = -(r[i] + a[1:i] @ r[i - 1:0:-1]) / err
        a[1:i + 1] = a[1:i + 1] + k * np.concatenate([a[i - 1:0:-1], [1.0]])
        err *= 1 - k * k
    return a


def track_formants(samples: np.ndarray, rate: int, n: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Formant track of a mono recording: ``(times_s (T,), formants_hz (T, n))``, NaN rows
    where a frame is unvoiced or shows fewer than ``n`` formants."""
    from scipy.signal import resample_poly

    x = np.asarray(samples, dtype=float)
    if x.ndim == 2:
        x = x.mean(axis=1)
    if len(x) < rate * TRACK_WINDOW_S:
        raise InputError("the recording is shorter than one analysis window (25 ms)")
    g = int(np.gcd(int(rate), TRACK_RATE))
    x = resample_poly(x, TRACK_RATE // g, int(rate) // g)
    x = np.append(x[0], x[1:] - 0.97 * x[:-1])  # pre-emphasis
    win = int(TRACK_WINDOW_S * TRACK_RATE)
    hop = int(TRACK_HOP_S * TRACK_RATE)
    starts = np.arange(0, len(x) - win + 1, hop)
    w = np.hamming(win)
    energy = np.array([np.sum((x[s:s + win] * w) ** 2) for s in starts])
    out = np.full((len(starts), n), np.nan)
    for i, s in enumerate(starts):
        if energy[i] < VOICED_ENERGY * energy.max():
            continue
        roots = np.roots(_lpc(x[s:s + win] * w, LPC_ORDER))
        roots = roots[np.imag(roots) > 0]
        f = np.angle(roots) * TRACK_RATE / (2 * np.pi)
        bw = -np.log(np.abs(roots)) * TRACK_RATE / np.pi
        f = np.sort(f[(f > MIN_FORMANT_HZ) & (bw < MAX_BANDWIDTH_HZ)])
        if len(f) >= n:
            out[i] = f[:n]
    return (starts + win / 2) / TRACK_RATE, out


def _shape_from_args(args):
    from ..model import ShapeParams

    if args.params:
        if not Path(args.params).is_file():
            raise InputError(f"params file {args.params} does not exist")
        return ShapeParams.from_json(Path(args.params))
    from .. import presets

    if args.speaker:
        from ..speaker import Speaker

        return Speaker.load(args.speaker).params(args.preset)
    return presets.load(args.preset)


def cmd_formants(args: argparse.Namespace) -> int:
    """Print a shape's formants and bandwidths; optionally write its vowel."""
    from .. import acoustics as ac
    from ._mesh import load_palate

    if args.wav and not Path(args.wav).parent.is_dir():
        raise InputError(f"cannot write {args.wav}: folder {Path(args.wav).parent} does not exist")
    params = _shape_from_args(args)
    palate = load_palate(args.palate)
    lips = ac.Lips(*args.lips) if args.lips else None
    af = ac.area_function(params, palate, lips=lips)
    F, B = (np.asarray(v) for v in ac.tube_resonances(af.area_mm2, af.length_mm, 4))
    doc = {"formants_hz": np.round(F, 1).tolist(), "bandwidths_hz": np.round(B, 1).tolist(),
           "tract_length_mm": round(float(af.total_length_mm), 2)}
    if args.wav:
        from scipy.io import wavfile

        y = ac.synthesize(af.area_mm2, af.length_mm, f0_hz=args.f0)
        wavfile.write(args.wav, ac._synth.SAMPLE_RATE, (y * 32767).astype(np.int16))
        doc["wav"] = args.wav
    if args.json:
        print(json.dumps(doc))
    else:
        pairs = enumerate(zip(F, B, strict=True))
        print("  ".join(f"F{k + 1} {f:.0f} Hz (B {b:.0f})" for k, (f, b) in pairs)
              + f"; tract {doc['tract_length_mm']:.1f} mm")
    return 0


def cmd_invert(args: argparse.Namespace) -> int:
    """Track the formants of a recording and invert each voiced frame to a tongue pose."""
    from fitting import fit_formants

    from ..animation._audio import read_recording
    from ..speaker import Speaker

    out = Path(args.out)
    if not out.parent.is_dir():
        raise InputError(f"cannot write {out}: folder {out.parent} does not exist")
    rec = read_recording(args.recording)
    speaker = Speaker.load(args.speaker) if args.speaker else None
    times, F = track_formants(np.asarray(rec.samples), int(rec.rate))
    keep = np.all(np.isfinite(F), axis=1)
    if not keep.any():
        raise InputError(f"{args.recording}: no voiced frame with three formants")
    idx = np.flatnonzero(keep)[:: max(1, int(args.every))]
    fits = fit_formants(F[idx], speaker=speaker)
    frames = [{"time_s": round(float(times[i]), 4),
               "formants_hz": np.round(F[i], 1).tolist(),
               "fitted_hz": np.round(r.formants_hz, 1).tolist(),
               "reference": r.reference,
               "params": r.params.to_dict()} for i, r in zip(idx, fits, strict=True)]
    out.write_text(json.dumps({"recording": str(args.recording), "frames": frames}, indent=1)
                   + "\n")
    print(f"wrote {len(frames)} frames to {out}")
    return 0


def register(sub) -> None:
    """Add ``formants`` and ``invert``."""
    from ._mesh import add_palate_option

    p = sub.add_parser("formants", help="formants of a tongue shape",
                       description="The formants (and bandwidths) of a tongue shape's vocal "
                                   "tract; optionally its vowel as a WAV.")
    p.add_argument("--preset", default="AA", help="a vowel preset or a speaker's pose name "
                                                  "(default AA)")
    p.add_argument("--params", metavar="P.json", help="a ShapeParams JSON instead")
    p.add_argument("--speaker", metavar="S.json", help="take the pose from this speaker")
    add_palate_option(p, "the tract's wall")
    p.add_argument("--lips", nargs=3, type=float, metavar=("H", "W", "P"),
                   help="lip opening height, width and protrusion, mm")
    p.add_argument("--wav", metavar="OUT.wav", help="write the synthesized vowel here")
    p.add_argument("--f0", type=float, default=120.0, help="pitch of the vowel, Hz")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_formants)

    q = sub.add_parser("invert", help="formants of a recording -> tongue animation",
                       description="Track the formants of a recording (LPC) and find, frame "
                                   "by frame, the speaker's tongue pose with those formants.")
    q.add_argument("recording", help="a WAV file")
    q.add_argument("--speaker", metavar="S.json", help="the speaker (default: the presets')")
    q.add_argument("--out", required=True, metavar="tracks.json",
                   help="write the frames (time, formants, params) here")
    q.add_argument("--every", type=int, default=1, metavar="K",
                   help="invert every K-th voiced frame (default 1)")
    q.set_defaults(func=cmd_invert)


def tract_voice_wav(anim) -> bytes:
    """The animation's own voice as a 16-bit mono WAV: each frame's tongue (and the palate),
    its lips from its lip AUs, through :func:`jtongue.acoustics.synthesize_frames`.  Frames
    with no lip AU active (pauses) are silent."""
    import io

    from scipy.io import wavfile

    from .. import acoustics as ac
    from ..coarticulation import AUS
    from ..model import ShapeParams

    tract = ac.tract(anim.palate)
    areas, lengths = [], []
    for vec, row in zip(np.asarray(anim.params), np.asarray(anim.au_matrix), strict=True):
        lips = ac.lips_from_aus(dict(zip(AUS, row, strict=True)))
        af = ac.area_function(ShapeParams.from_vector(vec), lips=lips, tract_=tract)
        areas.append(np.asarray(af.area_mm2))
        lengths.append(np.asarray(af.length_mm))
    voiced = np.asarray(anim.au_matrix).sum(axis=1) > 0.05
    y = ac.synthesize_frames(np.array(areas), np.array(lengths), float(anim.fps), voiced=voiced)
    buf = io.BytesIO()
    wavfile.write(buf, ac._synth.SAMPLE_RATE, (y * 32767).astype(np.int16))
    return buf.getvalue()
