"""Reading a sequence of 1000 frames in every contour format, and 1000 EMA samples (<= 1 s).

Each file is written in the format's documented layout (``tests/reader_samples.py``): 1000
frames of 40 points (AAA: 40 fan lines; DeepLabCut: 40 body parts), EMA recordings of 1000
samples x 8 sensors.  The table prints the median of 5 reads after a warm-up, the file size
and the ratio to the 1 s target.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from _common import ROOT, table, timeit
from fitting.readers import read_contours, read_sensors

assert (ROOT / "tests" / "reader_samples.py").is_file()  # _common put tests/ on the path
import reader_samples as rs  # noqa: E402

TARGET_S = 1.0
FRAMES, POINTS, SENSORS = 1000, 40, 8
PX = {"mm_per_px": 0.2, "origin_px": (300.0, 200.0)}


def main() -> None:
    frames = rs.frames(FRAMES, POINTS)
    rng = np.random.default_rng(0)
    pos = rng.normal(scale=20.0, size=(FRAMES, SENSORS, 3))
    est_names = [f"S{k}_p{a}" for k in range(SENSORS) for a in "xyz"]
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        cases = [
            ("table (x_mm,y_mm,frame)", rs.write_table(d / "t.csv", frames), {}, False),
            ("GetContours long", rs.write_getcontours(d / "g.txt", frames), {}, False),
            ("EdgeTrak wide", rs.write_edgetrak(d / "e.txt", frames), PX, False),
            ("AAA Cartesian", rs.write_aaa(d / "a.txt", frames, missing=(3,)), {}, False),
            ("AAA polar", rs.write_aaa(d / "p.txt", frames, polar=True), {}, False),
            ("DeepLabCut CSV", rs.write_dlc_csv(d / "d.csv", frames), PX, False),
            ("DeepLabCut H5 (fixed)", rs.write_dlc_h5(d / "d.h5", frames), PX, False),
            ("DeepLabCut H5 (table)", rs.write_dlc_h5(d / "t.h5", frames, layout="table"), PX,
             False),
            ("Carstens .pos", rs.write_pos(d / "s.pos", pos), {}, True),
            ("EST .ema (binary)", rs.write_est(d / "s.ema", np.arange(FRAMES) / 200, est_names,
                                               pos.reshape(FRAMES, -1)), {}, True),
            ("EST .ema (ascii)", rs.write_est(d / "a.ema", np.arange(FRAMES) / 200, est_names,
                                              pos.reshape(FRAMES, -1), binary=False), {}, True),
            ("HPRC .mat", rs.write_hprc(d / "s.mat", {f"S{k}": pos[:, k]
                                                      for k in range(SENSORS)}), {}, True),
        ]
        rows = []
        for name, path, kw, ema in cases:
            def read(p=path, kw=kw, ema=ema):
                return read_sensors(p).times_s if ema else read_contours(p, **kw)

            n = len(read())
            t = timeit(read, repeat=5)
            rows.append((name, n, f"{path.stat().st_size / 1e6:.2f} MB", f"{t * 1e3:.1f} ms",
                         f"{t / TARGET_S:.3f}"))
    print(table(rows, ("format", "frames", "file", "read", "ratio to 1 s")))


if __name__ == "__main__":
    main()
