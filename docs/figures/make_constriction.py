"""Figure for docs/speaker.md: consonants from contact.

Writes ``docs/figures/speaker_constriction.png``: on Maeda's speaker (four shapes fitted
jointly inside its wall, as in tests/test_speaker.py) the velar closure solved from the shape
whose dorsum lies furthest forward and from the one whose dorsum lies furthest back (Öhman:
the first closes further forward); on the figure-4 speaker the alveolar closure /t/ and the
alveolar fricative /s/ (1 mm channel) from /a/.  Each over the speaker's palate, with the
point of the place where the tongue is closest.

Run: ``.venv/bin/python docs/figures/make_constriction.py``
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt

import jtongue
from data_synthetic import maeda
from fitting import fit_speaker
from jtongue import Palate, dorsal_outline, presets, sagittal_section
from jtongue.render import PALATE_COLOR, draw_palate, save_figure
from jtongue.speaker import solve_constriction

OUT = Path(__file__).with_name("speaker_constriction.png")


def main() -> None:
    jtongue.configure()
    shapes = ("neutral", "shape_03", "shape_05", "shape_28")
    contours = maeda.contours()
    real = fit_speaker({n: contours[n] for n in shapes},
                       palate=Palate.from_contour(maeda.wall())).speaker

    def dorsum_x(name):
        outline = dorsal_outline(real.params(name))
        return float(outline[outline[:, 1].argmax(), 0])

    back, front = sorted(shapes, key=dorsum_x)[::len(shapes) - 1]
    panels = [(real, "Maeda: velar closure after a front and a back shape",
               [("velar", front, 0.0, "tab:red"), ("velar", back, 0.0, "tab:blue")]),
              (presets.speaker(), "figure 4: /t/ and /s/ after /a/",
               [("alveolar", "AA", 0.0, "tab:red"), ("alveolar", "AA", 1.0, "tab:green")])]
    fig, axes = plt.subplots(1, 2, figsize=(9, 4), constrained_layout=True)
    for ax, (speaker, title, cases) in zip(axes, panels, strict=True):
        draw_palate(ax, speaker.palate)
        for place, ctx, gap, color in cases:
            vowel = sagittal_section(speaker.params(ctx))
            ax.plot(*vowel.T, color=color, lw=0.8, ls=":")
            r = solve_constriction(speaker, place, ctx, gap)
            sec = sagittal_section(r.params)
            ax.plot(*sec.T, color=color, lw=1.6,
                    label=f"{place} {gap:g} mm from {ctx}: gap {r.achieved_gap_mm:.2f} mm")
            ax.plot(*r.contact_mm, "o", color=color, ms=5, mec="k")
        ax.set_title(title, fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-80, 15)
        ax.set_ylim(-45, 30)
        ax.legend(fontsize=7, loc="lower left")
    axes[0].text(-78, 26, "dotted: the vowel; solid: the constriction", fontsize=7,
                 color=PALATE_COLOR)
    save_figure(fig, OUT, dpi=110)


if __name__ == "__main__":
    main()
