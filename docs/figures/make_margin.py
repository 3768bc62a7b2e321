"""Measure the virtual-palate margin: how far the surface reaches beyond the corrected skeleton.

Random tongues are pushed into the palate (tip raised and moved forward, blade turned up,
lengths increased, dorsal laterals raised), corrected by pass 1 with the margin
``MARGIN_PER_OFFSET * rho / V0``, and tessellated at 1 mm.  For every mesh the script records how
far the surface reaches beyond the *virtual* dome and teeth (in units of the surface offset
``rho / V0``), away from the dome's rim, and how far it pokes through the true palate in the band
just above the rim, where the half-sphere region is not convex (pass 2 handles that band).

It also prints the change of the skeleton triangle areas made by pass 1 (no tessellation) over
tongues pushed forward into the teeth and over the general pushes.

Prints the tables and writes ``docs/figures/margin.png`` (histograms of the reach).
Run: ``.venv/bin/python docs/figures/make_margin.py [--samples N]`` (about 1 s per sample).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from jtongue.penetration import MARGIN_PER_OFFSET, correct_skeleton
from jtongue.topology import TRIANGLES

import jtongue
from jtongue import Palate, ShapeParams
from jtongue.render import save_figure

OUT = Path(__file__).with_name("margin.png")
OFFSETS_MM = (8.0, 10.0, 12.0)


def pushed_tongues(n: int, rng: np.random.Generator, palate: Palate) -> list[dict]:
    base = ShapeParams.default()
    out: list[dict] = []
    while len(out) < n:
        c4, c6 = rng.uniform(-0.4, 0.4, 2)
        change = dict(
            y0=float(base.y0) + rng.uniform(0, 12), x0=float(base.x0) + rng.uniform(-2, 14),
            a1=float(base.a1) + rng.uniform(-0.1, 0.5), a2=float(base.a2) + rng.uniform(-0.3, 0.2),
            l1=18 * rng.uniform(1, 1.3), l2=22 * rng.uniform(1, 1.3), c4=c4, c5=c4, c6=c6, c7=c6,
        )  # fmt: skip
        try:  # the root must be inside the virtual palate of the thickest tongue measured
            palate.check_tongue(base.replace(**change), margin=MARGIN_PER_OFFSET * 12.0)
        except ValueError:
            continue
        out.append(change)
    return out


def measure(changes: list[dict], offset: float, palate: Palate) -> np.ndarray:
    """Rows (dome reach, teeth reach, rim-band excess): reaches in offsets, excess in mm."""
    base = ShapeParams.default()
    margin = MARGIN_PER_OFFSET * offset
    rim = float(palate.center[1]) + offset
    rows = []
    for change in changes:
        p = base.replace(V0=1.0 / offset, **change)
        res = correct_skeleton(p, palate, margin=margin)
        if not bool(res.ok):
            raise RuntimeError(f"pass 1 failed for {change}")
        v = jtongue.tessellate(res.params).vertices
        sphere = np.asarray(palate.sphere_excess(v))
        teeth = np.asarray(palate.teeth_excess(v))
        dome = v[:, 1] > rim
        # Excess over the true palate + margin = reach beyond the virtual palate.
        rows.append(((sphere[dome].max(initial=-np.inf) + margin) / offset,
                     (teeth.max(initial=-np.inf) + margin) / offset,
                     sphere[~dome].max(initial=-np.inf)))
    return np.array(rows)


def _areas(P) -> np.ndarray:
    t = np.asarray(P)[TRIANGLES]
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


#: Triangles closed by the lateral pair of each median segment (the ones the compensation keeps).
SEGMENT_TRIANGLES = {1: [0, 1], 2: [3, 5], 3: [7, 9]}


def area_changes(changes: list[dict], palate: Palate) -> tuple[float, float, float, int]:
    """Largest |area ratio - 1| over pass 1: compensated triangles, all, total; and count."""
    base = ShapeParams.default()
    comp, every, total, n = 0.0, 0.0, 0.0, 0
    for change in changes:
        p = base.replace(**change)
        res = correct_skeleton(p, palate)
        a0, a1 = _areas(jtongue.skeleton(p)), _areas(res.points)
        rel = np.abs(a1 / a0 - 1)
        every = max(every, rel.max())
        total = max(total, abs(a1.sum() / a0.sum() - 1))
        for s, tris in SEGMENT_TRIANGLES.items():
            if abs(float(getattr(res.params, f"l{s}")) - float(getattr(p, f"l{s}"))) > 1e-9:
                comp = max(comp, rel[tris].max())
                n += 1
    return comp, every, total, n


def main() -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=60)
    args = ap.parse_args()
    palate = Palate.default()
    changes = pushed_tongues(args.samples, np.random.default_rng(7), palate)
    rng = np.random.default_rng(5)
    forward = [dict(x0=-14.0 + rng.uniform(0, 12), y0=-2.0 + rng.uniform(-3, 3))
               for _ in range(args.samples)]
    print("pass 1 triangle areas, largest |change|: compensated triangles / all / total")
    for label, group in (("pushed into the teeth", forward), ("general pushes", changes)):
        comp, every, total, n = area_changes(group, palate)
        print(f"  {label:22s} {100 * comp:6.2f} % / {100 * every:6.2f} % / {100 * total:6.2f} %"
              f"   ({n} compensated segments)")
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    print(f"margin = {MARGIN_PER_OFFSET} x offset; {args.samples} pushed tongues per offset")
    print(f"{'offset mm':>9s} {'dome reach':>11s} {'teeth reach':>12s} {'rim band':>9s} "
          f"{'rim n>0':>8s}")
    for offset in OFFSETS_MM:
        r = measure(changes, offset, palate)
        dome, teeth, band = r[:, 0], r[:, 1], r[:, 2]
        teeth = teeth[np.isfinite(teeth)]
        print(f"{offset:9.1f} {dome.max():10.3f}x {teeth.max():11.3f}x {band.max():8.2f}mm "
              f"{int(np.sum(band > 0)):8d}")
        axes[0].hist(dome[np.isfinite(dome)], bins=20, histtype="step", label=f"{offset:g} mm")
        axes[1].hist(teeth, bins=20, histtype="step", label=f"{offset:g} mm")
    for ax, what in zip(axes, ("dome", "teeth"), strict=True):
        ax.axvline(MARGIN_PER_OFFSET, color="k", ls="--", lw=1, label="margin")
        ax.set_xlabel(f"reach beyond the virtual {what} / (rho / V0)")
        ax.set_ylabel("tongues")
        ax.legend(fontsize=8, title="rho / V0")
    fig.tight_layout()
    return save_figure(fig, OUT)


if __name__ == "__main__":
    print(main())
