"""Speech -> tracks: time a 3 s utterance at 30 fps through both coarticulation models.

Baseline: per-channel linear interpolation of precomputed key-frame targets (``np.interp``),
the cheapest possible tracks (no rules, no targets to compute).  The look-ahead model is timed
cold (first call in the process: tongue-target solves and JIT compiles included) and both models
warm (median of repeats, targets cached).

Run: ``.venv/bin/python benchmarks/bench_speech.py``
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import _common  # noqa: F401  (jtongue.configure(): float64, as the tests run)
from jtongue.coarticulation import coarticulate, default_speaker_targets, frame_times, plan
from jtongue.speech import espeak_available, from_text

TEXT = "The tongue moves quickly behind the teeth, then throws popcorn around the palate."
FPS = 30.0
REPEATS = 20


def _utterance(seconds: float = 3.0):
    """The fallback timeline rescaled to exactly ``seconds``."""
    tl = from_text(TEXT, backend="cmudict").timeline
    return tl.scaled(seconds / tl.duration)


def _baseline_keys(tl):
    """Key times and targets (tongue vector + AUs) of the look-ahead gestures with a tongue."""
    p = plan(tl, frame_times=frame_times(tl.duration, FPS))
    keys = [(g.key_time, np.concatenate([g.tongue, g.lips])) for g in p.gestures
            if g.tongue is not None]
    return np.array([k[0] for k in keys]), np.stack([k[1] for k in keys])


def _baseline(t: np.ndarray, key_times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Per-channel linear interpolation of the key-frame targets."""
    return np.column_stack([np.interp(t, key_times, values[:, c])
                            for c in range(values.shape[1])])


def _time(fn, repeats: int = REPEATS) -> float:
    fn()  # warm-up
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t0)
    return statistics.median(runs)


def main() -> None:
    t0 = time.perf_counter()
    tl = _utterance()
    t_timeline = time.perf_counter() - t0
    t0 = time.perf_counter()
    first = coarticulate(tl, fps=FPS)
    t_cold = time.perf_counter() - t0
    n_frames = first.n_frames
    # consonant targets of the bundled speaker made on the cold call (each a table look-up,
    # an interpolation or a constriction solve; the fallbacks are solves that missed)
    targets = default_speaker_targets()
    consonant_solves = sum(1 for k in targets._cache if k[0] == "C")
    fallbacks = len(targets.fallbacks)

    key_times, values = _baseline_keys(tl)
    frames = frame_times(tl.duration, FPS)
    t_base = _time(lambda: _baseline(frames, key_times, values))
    t_la = _time(lambda: coarticulate(tl, model="lookahead", fps=FPS))
    t_cm = _time(lambda: coarticulate(tl, model="cohen-massaro", fps=FPS))
    t_fallback = _time(lambda: from_text(TEXT, backend="cmudict"), repeats=5)
    rows = [
        ("linear interpolation (baseline)", t_base),
        ("look-ahead, warm", t_la),
        ("Cohen-Massaro, warm", t_cm),
        ("look-ahead, cold (targets + compile)", t_cold),
        ("text -> timeline, cmudict fallback", t_fallback),
    ]
    if espeak_available():
        rows.append(("text -> timeline + audio, espeak-ng",
                     _time(lambda: from_text(TEXT, backend="espeak"), repeats=5)))
    print(f"utterance: {tl.duration:.2f} s, {len(tl)} segments, {n_frames} frames at "
          f"{FPS:g} fps; {consonant_solves} consonant targets made on the cold call "
          f"({fallbacks} fallbacks); first "
          f"dictionary load {t_timeline * 1e3:.0f} ms")
    print(f"{'step':<40} {'time (ms)':>10} {'x baseline':>11} {'x real time':>12}")
    for name, t in rows:
        print(f"{name:<40} {t * 1e3:>10.2f} {t / t_base:>11.1f} {t / tl.duration:>12.4f}")


if __name__ == "__main__":
    main()
