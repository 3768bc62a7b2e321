"""Figure of docs/data_synthetic.md ("Figures"): two published-style figures and their traces.

Run: ``python docs/figures/make_digitize_figures.py`` (writes digitize_figures.png beside it).
Left column: the input images (a scanned colour figure and a clean all-black one), as the
digitiser gets them.  Right column: the traces of :func:`digitize_all`, calibrated from the
tick labels alone, drawn in mm over the drawn truth (grey).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from data_synthetic import digitize_all, make_figure  # noqa: E402

OUT = Path(__file__).with_name("digitize_figures.png")
SEEDS = (16, 53)


def main() -> None:
    fig, axes = plt.subplots(len(SEEDS), 2, figsize=(12, 5.2 * len(SEEDS)),
                             gridspec_kw={"width_ratios": [1.15, 1]})
    for row, seed in zip(axes, SEEDS, strict=True):
        f = make_figure(seed)
        traces = digitize_all(f.image)
        row[0].imshow(f.image)
        row[0].set_axis_off()
        kind = ("scanned" if f.scanned else "clean") + (", all black" if f.options["black"]
                                                         else ", colour")
        row[0].set_title(f"input: make_figure({seed}) ({kind}, {len(f.curves)} curves)",
                         fontsize=10)
        for c in f.curves:
            row[1].plot(*c.points_mm.T, color="0.75", lw=4.0, solid_capstyle="round")
        for k, t in enumerate(traces):
            colour = f"C{k}" if t.color == "#000000" else t.color  # black: tell them apart
            row[1].plot(*t.points_mm.T, color=colour, lw=1.2,
                        label=f"{t.curve}: {t.style}, {t.length_mm:.0f} mm")
            row[1].plot(*t.points_mm[0], "o", color=colour, ms=4)
        cal = traces[0].calibration
        row[1].set_title(f"digitize_all: {len(traces)} curves, root (dot) -> tip; calibrated "
                         f"from the ticks ({cal.mm_per_px:.3f} mm/px)", fontsize=10)
        row[1].set_aspect("equal")
        row[1].set_xlim(-90, 20)
        row[1].set_ylim(-50, 35)
        row[1].grid(True, color="0.92")
        row[1].set_xlabel("x (mm)")
        row[1].set_ylabel("y (mm)")
        row[1].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(OUT, dpi=80)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
