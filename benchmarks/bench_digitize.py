"""Digitising one 1000 x 800 contour image (target <= 0.5 s), and published-style figures.

Baseline, measured in the same run: the naive first step every digitiser needs -- read the
image, Otsu-threshold its grey level and skeletonise it -- without path ordering, linking,
sub-pixel centring or calibration.  The table prints the median of 7 runs after a warm-up and
the ratio of each case to that baseline and to the 0.5 s target.

Figures (``--figures N``, default 20; ``--figures 0`` skips them): ``make_figure(seed)`` for
seeds 0..N-1 (frame, ticks, tick labels, axis labels, caption or title, legend, 2-7 overlaid
vowel outlines in colours and/or line styles or all black, palate in one of two, scanned in
one of two), each digitised with :func:`digitize_all` twice: calibrated from its tick labels
(nothing else given) and from two known points (the true pixel positions of (-80, -40) and
(20, 30) mm).  Each drawn curve is matched to the nearest trace; per figure the table gives
the worst per-curve two-sided mean and max distance (mm), the curves within the targets
(mean <= 0.25, max <= 0.8 mm), whether the styles were read right, and the time per image.
All-black figures (``--black N``, default 0): ``make_figure(1000 + i, black=True,
n_curves=3 + i % 5, scanned=i % 2 == 1)`` for i in 0..N-1, i.e. 3-7 black curves told apart
by line style only (with 5-7 the styles repeat), clean and scanned, calibrated from the tick
labels.  The table counts the curves within the targets per line style.  ``--figures 0
--black 20 --no-timing`` runs that set alone.
"""

from __future__ import annotations

import argparse
import time

import imageio.v3 as iio
import numpy as np
from skimage.filters import threshold_otsu
from skimage.morphology import skeletonize

from _common import table, timeit
from data_synthetic import Calibration, curve_distance, dataset_path, digitize, digitize_all
from data_synthetic.figures import make_figure

TARGET_S = 0.5


def naive(path) -> np.ndarray:
    grey = np.asarray(iio.imread(path), dtype=np.float64)
    if grey.ndim == 3:
        grey = grey[..., :3].mean(axis=2)
    return skeletonize(grey < threshold_otsu(grey))


def _score(fig, traces) -> tuple[float, float, int, int]:
    """(worst mean, worst max, curves within target, styles read right) of one figure."""
    worst_mean = worst_max = 0.0
    ok = styles = 0
    for curve in fig.curves:
        dists = [curve_distance(t.points_mm, curve.points_mm) for t in traces]
        k = int(np.argmin([d.mean for d in dists])) if dists else -1
        d = dists[k] if dists else None
        mean, mx = (d.mean, d.max) if d else (np.inf, np.inf)
        worst_mean, worst_max = max(worst_mean, mean), max(worst_max, mx)
        ok += int(mean <= 0.25 and mx <= 0.8)
        styles += int(d is not None and traces[k].style == curve.style)
    return worst_mean, worst_max, ok, styles


def figures(n: int) -> None:
    rows = []
    totals = {"ticks": [0, 0], "2 points": [0, 0]}
    times = []
    for seed in range(n):
        fig = make_figure(seed)
        o = fig.options
        kind = ("black" if o["black"] else "colour") + (" scan" if o["scanned"] else "")
        mm = np.array([[-80.0, -40.0], [20.0, 30.0]])
        two = Calibration.from_points(np.column_stack([fig.mm_to_px(mm), mm]))
        cells = []
        for label, cal in (("ticks", None), ("2 points", two)):
            t0 = time.perf_counter()
            try:
                traces = digitize_all(fig.image, cal)
            except ValueError as exc:  # reported, not fatal: the table shows the failure
                print(f"seed {seed} ({label}): {exc}")
                traces = []
            times.append(time.perf_counter() - t0)
            wm, wx, ok, st = _score(fig, traces)
            totals[label][0] += ok
            totals[label][1] += len(fig.curves)
            cells += [f"{wm:.3f}", f"{wx:.2f}", f"{ok}/{len(fig.curves)}"]
        rows.append((seed, kind, len(fig.curves), *cells, f"{st}/{len(fig.curves)}",
                     f"{times[-2]:.2f}"))
    print(f"\nfigures: {n} published-style figures (make_figure seeds 0..{n - 1}); worst "
          f"curve per figure, mm")
    print(table(rows, ("seed", "kind", "curves", "ticks mean", "ticks max", "ticks ok",
                       "2pt mean", "2pt max", "2pt ok", "styles", "s/image")))
    for label, (ok, total) in totals.items():
        print(f"{label}: {ok}/{total} curves within mean <= 0.25 mm and max <= 0.8 mm")
    print(f"time per image: median {np.median(times):.2f} s, max {np.max(times):.2f} s")


def black_figures(n: int) -> None:
    """The all-black set (see the module docstring): per-figure rows and a per-style table."""
    rows = []
    per_style: dict[str, list[int]] = {}
    per_kind: dict[str, list[int]] = {}
    times = []
    for i in range(n):
        fig = make_figure(1000 + i, black=True, n_curves=3 + i % 5, scanned=i % 2 == 1)
        kind = "scan" if fig.scanned else "clean"
        t0 = time.perf_counter()
        try:
            traces = digitize_all(fig.image)
        except ValueError as exc:
            print(f"black figure {i}: {exc}")
            traces = []
        times.append(time.perf_counter() - t0)
        oks, cells = 0, []
        for curve in fig.curves:
            dists = [curve_distance(t.points_mm, curve.points_mm) for t in traces]
            k = int(np.argmin([d.mean for d in dists])) if dists else -1
            mean, mx = (dists[k].mean, dists[k].max) if dists else (np.inf, np.inf)
            ok = int(mean <= 0.25 and mx <= 0.8)
            style_ok = dists and traces[k].style == curve.style
            oks += ok
            for table_, key in ((per_style, curve.style), (per_kind, kind)):
                table_.setdefault(key, [0, 0, 0])
                table_[key][0] += ok
                table_[key][1] += 1
                table_[key][2] += int(bool(style_ok))
            short = {"solid": "sol", "dashed": "das", "dotted": "dot", "dashdot": "d-d"}
            cells.append(f"{short[curve.style]} {mean:.2f}/{mx:.1f}{'' if ok else '!'}")
        rows.append((1000 + i, kind, len(fig.curves), len(traces), f"{oks}/{len(fig.curves)}",
                     f"{times[-1]:.2f}", " ".join(cells)))
    print(f"\nall-black figures: {n} (make_figure seeds 1000..{999 + n}, 3-7 curves); per curve "
          f"style mean/max mm, '!' outside the target")
    print(table(rows, ("seed", "kind", "curves", "traces", "ok", "s/image", "curves")))
    summary = [(key, f"{ok}/{total}", f"{st}/{total}")
               for key, (ok, total, st) in [*sorted(per_style.items()),
                                            *sorted(per_kind.items())]]
    ok_all = sum(v[0] for v in per_style.values())
    total_all = sum(v[1] for v in per_style.values())
    summary.append(("all", f"{ok_all}/{total_all}",
                    f"{sum(v[2] for v in per_style.values())}/{total_all}"))
    print(table(summary, ("style / kind", "within mean <= 0.25, max <= 0.8 mm",
                          "style read right")))
    print(f"time per image: median {np.median(times):.2f} s, max {np.max(times):.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", type=int, default=20, help="number of figures (0: none)")
    parser.add_argument("--black", type=int, default=0,
                        help="number of all-black figures with 3-7 curves (0: none)")
    parser.add_argument("--no-timing", action="store_true",
                        help="skip the single-image timing table")
    args = parser.parse_args()
    if args.no_timing:
        if args.figures > 0:
            figures(args.figures)
        if args.black > 0:
            black_figures(args.black)
        return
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
    if args.figures > 0:
        figures(args.figures)
    if args.black > 0:
        black_figures(args.black)


if __name__ == "__main__":
    main()
