"""Digitising one 1000 x 800 contour image (target <= 0.5 s).

Baseline, measured in the same run: the naive first step every digitiser needs -- read the
image, Otsu-threshold its grey level and skeletonise it -- without path ordering, linking,
sub-pixel centring or calibration.  The table prints the median of 7 runs after a warm-up and
the ratio of each case to that baseline and to the 0.5 s target.
"""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
from skimage.filters import threshold_otsu
from skimage.morphology import skeletonize

from _common import table, timeit
from data_synthetic import dataset_path, digitize

TARGET_S = 0.5


def naive(path) -> np.ndarray:
    grey = np.asarray(iio.imread(path), dtype=np.float64)
    if grey.ndim == 3:
        grey = grey[..., :3].mean(axis=2)
    return skeletonize(grey < threshold_otsu(grey))


def main() -> None:
    cases = [
        ("clean vowel (PNG)", dataset_path("clean/IY.png"), None),
        ("degraded vowel (JPEG)", dataset_path("degraded/IY.jpg"), None),
        ("overlay curve 4 (PNG)", dataset_path("clean/overlay.png"), 4),
        ("degraded overlay curve 4 (JPEG)", dataset_path("degraded/overlay.jpg"), 4),
    ]
    shape = iio.imread(cases[0][1]).shape
    base = timeit(lambda: naive(cases[0][1]))
    rows = [("naive read+otsu+skeletonize (baseline)", f"{base:.3f}", "1.00",
             f"{base / TARGET_S:.2f}")]
    for name, path, curve in cases:
        t = timeit(lambda p=path, c=curve: digitize(p, curve=c))
        rows.append((name, f"{t:.3f}", f"{t / base:.2f}", f"{t / TARGET_S:.2f}"))
    print(f"digitize: one {shape[1]} x {shape[0]} px image, median of 7 runs")
    print(table(rows, ("case", "median s", "x baseline", "x target 0.5 s")))


if __name__ == "__main__":
    main()
