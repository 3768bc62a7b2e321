"""Joint speaker fits against one-by-one fits of the same contours.

Two speakers:

* **Maeda** (``data_synthetic.maeda``): the first 20 of the 40 random shapes of one real
  speaker, with the speaker's traced wall as palate (:meth:`jtongue.Palate.from_contour`);
* **figure 4**: the seven clean vowel images of ``data_synthetic`` digitised (as the preset
  build does), with the default palate.

For each: the one-by-one fits (:func:`fitting.fit_contours`, the baseline) and the joint fit
(:func:`fitting._speaker.fit_speaker`), both measured the same way: two-sided RMS of every shape
against the model's own midsagittal section (:func:`fitting._speaker.two_sided`; median and
worst), plausibility violations (:func:`jtongue.speaker.plausibility_violations`, for the
one-by-one fits without rest lengths, which they do not have), the spread of the mesh volumes
(:func:`jtongue.mesh_volume` at 1 mm, ``(max - min) / mean``) and the warm time (each call once
to compile, then timed).  Then the warm time of the joint fit for 5, 10, 20 and 40 Maeda shapes.
Ratios are against the one-by-one fits of the same run.  The first call of each problem size
(shapes padded to 8, 16, 32, 64) compiles for a minute or more.

Run: ``.venv/bin/python benchmarks/bench_speaker.py [--sizes 5,10,20,40]``
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import _common  # noqa: F401  (jtongue.configure(): float64, as the tests run)
import fitting
import jtongue
from _common import table
from data_synthetic import maeda
from fitting._speaker import fit_speaker, two_sided
from jtongue.speaker import plausibility_violations


def maeda_speaker(n: int = 20):
    contours = maeda.contours()
    names = [k for k in contours if k != "neutral"][:n]
    return {k: contours[k] for k in names}, jtongue.Palate.from_contour(maeda.wall())


def figure4_speaker():
    from data_synthetic import dataset_path, digitize
    from jtongue.presets import VOWELS

    contours = {v: digitize(dataset_path(f"clean/{v}.png")) for v in VOWELS}
    return contours, jtongue.Palate.default()


def timed(fn):
    """``(result of a warm call, its wall time)``: one call to compile, then the timed one."""
    fn()
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def measure(params: dict, contours: dict, rest_lengths=None) -> dict:
    rms = np.array([two_sided(params[k], contours[k])[0] for k in contours])
    violations = sum(len(plausibility_violations(params[k], rest_lengths=rest_lengths))
                     for k in contours)
    volumes = np.array([jtongue.mesh_volume(params[k]) for k in contours])
    return {"median": float(np.median(rms)), "worst": float(rms.max()),
            "violations": violations,
            "spread": float((volumes.max() - volumes.min()) / volumes.mean())}


def compare(label: str, contours: dict, palate) -> list[tuple]:
    names = list(contours)
    singles, t_single = timed(lambda: fitting.fit_contours([contours[k] for k in names],
                                                           palate=palate))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ContourWarnings of digitised images are expected
        joint, t_joint = timed(lambda: fit_speaker(contours, palate, name=label))
    one = measure(dict(zip(names, (r.params for r in singles), strict=True)), contours)
    sp = joint.speaker
    both = measure({k: sp.params(k) for k in names}, contours,
                   rest_lengths=sp.anatomy.rest_lengths)
    state = "" if joint.converged else f" ({joint.message})"
    rows = []
    for what, m, t in (("one by one (fit_contours)", one, t_single),
                       (f"joint (fit_speaker){state}", both, t_joint)):
        rows.append((f"{label}, {len(names)} shapes", what, f"{m['median']:.3f} mm",
                     f"{m['worst']:.3f} mm", m["violations"], f"{100 * m['spread']:.2f} %",
                     f"{t:.2f} s", f"{t / t_single:.1f}x"))
    own = np.array([r.rms_mm for r in singles])
    # two_sided measures the dorsal outline of the model's section, which a folded chain can
    # reduce to a fragment; the one-by-one fits' own RMS (their outline rays) shows the misfit
    print(f"{label}: one-by-one fits' own RMS (FitResult.rms_mm) median {np.median(own):.3f} mm, "
          f"worst {own.max():.3f} mm", flush=True)
    print(f"{label}: joint anatomy thickness {sp.anatomy.thickness_mm:.2f} mm, rest lengths "
          f"{np.round(np.asarray(sp.anatomy.rest_lengths), 1).tolist()} mm, volume "
          f"{sp.volume_mm3:.0f} mm^3, {joint.steps} steps", flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="5,10,20,40",
                        help="Maeda shape counts for the scaling (comma-separated)")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    t_all = time.perf_counter()
    # the scaling first, so that its first calls are the compiles of each size
    scale_rows = []
    for n in sizes:
        contours, palate = maeda_speaker(n)
        t0 = time.perf_counter()
        fit_speaker(contours, palate)
        t_first = time.perf_counter() - t0
        fit, t_warm = timed(lambda c=contours, p=palate: fit_speaker(c, p))
        r = np.array(list(fit.rms_mm.values()))
        scale_rows.append((n, f"{t_first:.1f} s", f"{t_warm:.2f} s",
                           f"{1e3 * t_warm / n:.0f} ms", fit.steps, f"{np.median(r):.3f} mm",
                           f"{r.max():.3f} mm", f"{100 * fit.volume_spread:.2f} %",
                           "yes" if fit.converged else "no"))
        print(f"  {n} shapes: first call {t_first:.1f} s, warm {t_warm:.2f} s", flush=True)
    rows = compare("Maeda", *maeda_speaker(20))
    rows += compare("figure 4", *figure4_speaker())
    print(table(rows, ("speaker", "fit", "RMS median", "RMS worst", "violations",
                       "volume spread", "warm time", "vs one by one")))
    print(table(scale_rows, ("Maeda shapes", "first call in process", "warm", "per shape",
                             "steps", "RMS median", "RMS worst", "volume spread",
                             "converged")))
    print(f"whole run {time.perf_counter() - t_all:.0f} s")


if __name__ == "__main__":
    main()
