"""Animation benchmark: a 3 s utterance at 30 fps, tracks -> meshes, then video.

Target: tracks -> 90 meshes (pass 1, tessellation, pass 2) in <= 10 s on 2 cores; with the
fixed-topology mesher (one template carried onto every frame) >= 60 frames/s.  The
baseline is plain tessellation of the same 90 coarticulated parameter sets, one after the other,
without penetration passes; the table gives the pipeline's ratios against it.  Video rendering
(matplotlib) and encoding (ffmpeg) are reported separately.

Run: ``.venv/bin/python benchmarks/bench_animate.py``
"""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np

import _common  # noqa: F401  (jtongue.configure(): float64, as the tests run)
import jtongue
from jtongue.animation import DEFAULT_SPACING_MM, FrameRenderer, VideoWriter, animate, pass1
from jtongue.coarticulation import coarticulate
from jtongue.speech import Timeline

# A 3.0 s utterance: 30 segments of 0.1 s through vowels and consonants of every place.
_PHONES = ["PAU", "DH", "AH", "T", "AH", "NG", "M", "UW", "V", "Z", "IY", "K", "W", "IH", "K",
           "L", "IY", "AE", "N", "D", "S", "L", "OW", "L", "IY", "AA", "T", "EH", "S", "PAU"]


REPEATS = 2


def utterance() -> Timeline:
    return Timeline.from_durations([(p, 0.1) for p in _PHONES])


def main() -> None:
    fps = 30.0
    spacing = DEFAULT_SPACING_MM
    tracks = coarticulate(utterance(), fps=fps)
    n = tracks.n_frames
    palate = jtongue.Palate.default()
    # Warm-up: compile pass 1 for this bucket, tessellation and pass 2.
    anim = animate(tracks, spacing_mm=spacing)
    list(anim.frames(workers=2, stop=4))

    # Every time is the best of REPEATS runs: the machine is shared, and the best run is the
    # one least disturbed by other work.
    def best(fn) -> float:
        times = []
        for _ in range(REPEATS):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
        return min(times)

    # Baseline: plain tessellation of the coarticulated parameters, one thread.
    base = best(lambda: [jtongue.tessellate(tracks.frame(k), spacing_mm=spacing)
                         for k in range(n)])
    t_pass1 = best(lambda: pass1(tracks.params, palate))
    rows = []
    frames: list = []
    for workers in (1, 2):
        def run(workers=workers):
            frames[:] = list(animate(tracks, spacing_mm=spacing).frames(workers=workers))

        dt = best(run)
        assert len(frames) == n and all(f.mesh.is_watertight for f in frames)
        rows.append((f"pipeline, {workers} thread{'s' if workers > 1 else ''}", dt))
    # Fixed topology: one template (of frame 0) carried onto every frame, in the same
    # pipeline (pass 1, carry, pass 2).  The template is made once per shape and cached, as
    # for a speaker, so its cost is timed on its own; the warm-up compiles the carry.
    t0 = time.perf_counter()
    fixed = animate(tracks, mesher="fixed")
    fixed.template  # noqa: B018
    t_template = time.perf_counter() - t0
    list(fixed.frames(workers=2))
    fixed_frames: list = []

    def run_fixed():
        fixed_frames[:] = list(animate(tracks, mesher="fixed").frames(workers=2))

    t_fixed = best(run_fixed)
    carried = animate(tracks, mesher="fixed").carried
    t_carry = best(lambda: animate(tracks, mesher="fixed").carried)
    assert len(fixed_frames) == n
    # The same at 1 mm (finer meshes), after its own warm-up.
    fine = animate(tracks, spacing_mm=1.0)
    list(fine.frames(workers=2, stop=4))
    t_fine = best(lambda: list(fine.frames(workers=2)))

    # Video: render + encode the frames already made (H.264, 960 x 540).
    renderer = FrameRenderer(palate, tracks.timeline, title="benchmark")
    renderer.render(frames[0])
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bench.mp4")
        t_render = t_encode = 0.0
        with VideoWriter(path, fps=fps, size=(960, 540)) as writer:
            for f in frames:
                t0 = time.perf_counter()
                img = renderer.render(f)
                t1 = time.perf_counter()
                writer.append(img)
                t_render += t1 - t0
                t_encode += time.perf_counter() - t1
            t1 = time.perf_counter()
        t_encode += time.perf_counter() - t1

    print(f"animation benchmark: {tracks.duration:.1f} s utterance, {n} frames at {fps:g} fps, "
          f"marching cubes {spacing} mm, {os.cpu_count()} cores")
    print(f"{'step':34s} {'time (s)':>9s} {'frames/s':>9s} {'vs baseline':>12s}")
    print(f"{'baseline: tessellate only, 1 thread':34s} {base:9.2f} {n / base:9.1f} {1.0:12.2f}")
    print(f"{'pass 1, all frames (batched)':34s} {t_pass1:9.3f} {n / t_pass1:9.0f} "
          f"{t_pass1 / base:12.3f}")
    for name, dt in rows:
        print(f"{name:34s} {dt:9.2f} {n / dt:9.1f} {dt / base:12.2f}")
    print(f"{'pipeline at 1.0 mm, 2 threads':34s} {t_fine:9.2f} {n / t_fine:9.1f} "
          f"{t_fine / base:12.2f}")
    print(f"{'video render (matplotlib)':34s} {t_render:9.2f} {n / t_render:9.1f} "
          f"{t_render / base:12.2f}")
    print(f"{'video encode (ffmpeg, H.264)':34s} {t_encode:9.2f} {n / t_encode:9.1f} "
          f"{t_encode / base:12.2f}")
    print(f"{'fixed topology, 2 threads':34s} {t_fixed:9.2f} {n / t_fixed:9.1f} "
          f"{t_fixed / base:12.2f}")
    print(f"{'  of which the carry (1 program)':34s} {t_carry:9.2f} {n / t_carry:9.1f} "
          f"{t_carry / base:12.2f}")
    fast = "meets" if n / t_fixed >= 60.0 else "MISSES"
    print(f"fixed topology: {n / t_fixed:.1f} frames/s tracks -> meshes ({fast} the 60 frames/s "
          f"target); {len(carried.vertices[0])} vertices every frame, worst vertex residual "
          f"{carried.max_residual_mm.max():.2e} mm, smallest angle "
          f"{carried.min_angle_deg.min():.1f} deg, fallback frames "
          f"{list(carried.fallback_frames)}; template (once per shape) {t_template:.1f} s")
    best = min(dt for _, dt in rows)
    verdict = "meets" if best <= 10.0 else "MISSES"
    print(f"tracks -> meshes: {best:.2f} s for {n} frames ({verdict} the 10 s target); "
          f"vertices per mesh {np.mean([len(f.mesh.vertices) for f in frames]):.0f}")


if __name__ == "__main__":
    main()
