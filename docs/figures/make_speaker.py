"""Figure for docs/speaker.md: a joint fit of Maeda's speaker.

Writes ``docs/figures/speaker_maeda.png``: the first eight Maeda shapes
(``data_synthetic.maeda``) fitted jointly with the speaker's wall as palate
(:func:`fitting._speaker.fit_speaker`), drawn by :func:`fitting.plot.plot_speaker`: per shape
the target contour (blue), the model's midsagittal section and the palate.

Run: ``.venv/bin/python docs/figures/make_speaker.py``
"""

from __future__ import annotations

from pathlib import Path

import jtongue
from data_synthetic import maeda
from fitting._speaker import fit_speaker
from fitting.plot import plot_speaker
from jtongue.render import save_figure

OUT = Path(__file__).with_name("speaker_maeda.png")
SHAPES = 8


def main() -> Path:
    jtongue.configure()
    contours = dict(list(maeda.contours().items())[:SHAPES])
    fit = fit_speaker(contours, jtongue.Palate.from_contour(maeda.wall()), name="Maeda")
    fig = plot_speaker(fit.speaker, contours, rms=fit.rms_mm, cols=4, panel_size=2.2)
    return save_figure(fig, OUT, dpi=90)


if __name__ == "__main__":
    print(main())
