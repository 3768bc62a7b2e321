"""Sparse sensors (EMA) -> the whole tongue: accuracy against the number of sensors, and speed.

Two held-out tests, each measuring the two-sided RMS (``fitting.two_sided``) between the tongue
fitted to the sensors and the whole held-out contour:

* **bundled speaker**: every 10th of its 193 poses (19) is taken out; the rest is the speaker
  (anatomy and pose prior); sensors are read off each held-out pose's dorsal outline (root to
  tip, about 115 mm) at their attachment distances behind the tip.
* **Maeda**: a speaker fitted jointly (``fitting.fit_speaker``, the tip taken as visible, the
  traced wall as palate) on shapes 0-19; sensors read off shapes 20-39 (vallecula to tip,
  85-108 mm) at their distances behind the contour's anterior end.

For the Maeda speaker, also its floor: the two-sided RMS of its own 20 fitted poses against
their contours (no held-out shape can be placed closer than the model reaches), and how far
each fitted pose's dorsal outline runs past its contour's anterior end (the sensors' arc
lengths are read from that end, the model's from its outline's tip end: a difference that
varies from shape to shape slides the sensors along the tongue).

Then the batched speed: frames per second of a 1000-frame sequence (warm: compiled once).

Run: ``python benchmarks/bench_points.py``.
"""

from __future__ import annotations

import time

import numpy as np

import _common  # float64, persistent cache; table
import fitting
from data_synthetic import maeda
from fitting import two_sided
from fitting._points import contour_points_at
from jtongue import Palate, presets
from jtongue.geometry import dorsal_outline
from jtongue.geometry._outline import nearest_on_polyline
from jtongue.speaker import Speaker

SETS = {
    2: {"TT": 10.0, "TD": 45.0},
    3: {"TT": 10.0, "TB": 30.0, "TD": 45.0},
    4: {"TT": 10.0, "TB": 25.0, "TD": 40.0, "TR": 55.0},
    6: {"S1": 5.0, "S2": 15.0, "S3": 25.0, "S4": 35.0, "S5": 45.0, "S6": 55.0},
}


def evaluate(label: str, speaker: Speaker, contours: list[np.ndarray]) -> list[tuple]:
    rows = []
    for k, att in SETS.items():
        pts = np.array([contour_points_at(c, list(att.values())) for c in contours])
        fits = fitting.fit_points_sequence(pts, list(att), speaker=speaker, attachments=att)
        rms = np.array([two_sided(r.params, c)[0] for r, c in zip(fits, contours, strict=True)])
        rows.append((label, k, len(contours), f"{np.median(rms):.2f}", f"{rms.mean():.2f}",
                     f"{rms.max():.2f}", f"{np.median([r.rms_mm for r in fits]):.2f}",
                     f"{np.median([r.outline_std_mm.mean() for r in fits]):.2f}",
                     f"{sum(r.converged for r in fits)}/{len(fits)}"))
        print(*rows[-1], flush=True)
    return rows


def bundled() -> tuple[Speaker, list[np.ndarray]]:
    sp = presets.speaker()
    held = sp.names[3::10]
    keep = {n: sp.pose(n) for n in sp.names if n not in held}
    sub = Speaker(sp.anatomy, keep, sp.palate, name="held-out", volume_scale=sp.volume_scale)
    return sub, [dorsal_outline(sp.params(n)) for n in held]


def maeda_split() -> tuple[Speaker, list[np.ndarray], dict[str, np.ndarray]]:
    contours = maeda.contours()
    names = sorted(n for n in contours if n.startswith("shape_"))
    t0 = time.perf_counter()
    fit = fitting.fit_speaker({n: contours[n] for n in names[:20]},
                              Palate.from_contour(maeda.wall()), tip="visible", name="maeda-20")
    print(f"Maeda speaker (shapes 0-19): {fit.message}, {time.perf_counter() - t0:.0f} s",
          flush=True)
    return fit.speaker, [contours[n] for n in names[20:]], {n: contours[n] for n in names[:20]}


def floor(speaker: Speaker, fitted: dict[str, np.ndarray]) -> None:
    """The speaker's own fit of its shapes (the floor) and the tip-end offsets of its poses."""
    rms = np.array([two_sided(speaker.params(n), c)[0] for n, c in fitted.items()])
    past = []
    for n, c in fitted.items():
        back = np.asarray(dorsal_outline(speaker.params(n)))[::-1]  # tip -> root
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(back, axis=0), axis=1))])
        _, _, k, t = nearest_on_polyline(np.asarray(c, dtype=float)[-1:], back)
        k1 = np.minimum(k + 1, len(s) - 1)
        past.append(float((s[k] + t * (s[k1] - s[k]))[0]))
    past = np.array(past)
    print(f"Maeda floor: fitted shapes' two-sided RMS median {np.median(rms):.2f} mean "
          f"{rms.mean():.2f} worst {rms.max():.2f} mm; model outline past the contour's "
          f"anterior end: median {np.median(past):.1f}, range {past.min():.1f}-{past.max():.1f}"
          " mm", flush=True)


def speed(speaker: Speaker, contours: list[np.ndarray], n: int = 1000) -> float:
    att = SETS[3]
    base = np.array([contour_points_at(c, list(att.values())) for c in contours])
    rng = np.random.default_rng(0)
    frames = base[np.arange(n) % len(base)] + rng.normal(0.0, 0.3, (n, 3, 2))
    fitting.fit_points_sequence(frames, list(att), speaker=speaker)  # compile
    t0 = time.perf_counter()
    fitting.fit_points_sequence(frames, list(att), speaker=speaker)
    return n / (time.perf_counter() - t0)


def main() -> None:
    header = ("speaker", "sensors", "shapes", "RMS median", "RMS mean", "RMS worst",
              "sensor RMS", "outline std", "converged")
    print(*header)
    sub, held = bundled()
    rows = evaluate("bundled (held out)", sub, held)
    sp, maeda_held, fitted = maeda_split()
    floor(sp, fitted)
    rows += evaluate("Maeda 20/20", sp, maeda_held)
    print()
    print(_common.table(rows, header))
    fps = speed(sub, held)
    print(f"\nbatched: {fps:.0f} frames/s (1000 frames, 3 sensors, warm)")


if __name__ == "__main__":
    main()
