"""Figure for docs/speech.md: look-ahead vs Cohen-Massaro tracks of one utterance.

Run: ``.venv/bin/python docs/figures/make_speech.py`` -> ``docs/figures/speech_tracks.png``.
Uses the dictionary fallback so the picture does not depend on espeak-ng being installed.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from jtongue.coarticulation.lips import AU_INDEX  # noqa: E402

from jtongue.coarticulation import measures, plan  # noqa: E402
from jtongue.render import save_figure  # noqa: E402
from jtongue.speech import from_text  # noqa: E402

TEXT = "popcorn, strew"
OUT = Path(__file__).with_name("speech_tracks.png")


def main() -> Path:
    tl = from_text(TEXT, backend="cmudict").timeline
    t = np.arange(0.0, tl.duration, 0.002)
    curves = {}
    for model in ("lookahead", "cohen-massaro"):
        params, aus = plan(tl, model=model).evaluate(t)
        curves[model] = {
            "AU26 jaw drop": aus[:, AU_INDEX[26]],
            "AU25 lips part": aus[:, AU_INDEX[25]],
            "AU18 lip pucker": aus[:, AU_INDEX[18]],
            "tongue tip height y0 (mm)": params[:, 1],
            "curvature at vl1 (rad/mm)": measures.curvature(params)[:, 0],
        }
    names = list(curves["lookahead"])
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 10), sharex=True)
    for ax, name in zip(axes, names, strict=True):
        ax.plot(t, curves["lookahead"][name], color="C0", lw=1.8, label="look-ahead")
        ax.plot(t, curves["cohen-massaro"][name], color="C3", lw=1.2, ls="--",
                label="Cohen-Massaro")
        ax.set_ylabel(name, fontsize=8)
        for seg in tl:
            ax.axvline(seg.start, color="0.85", lw=0.6, zorder=0)
        ax.grid(False)
    for seg in tl:
        if not seg.is_pause:
            axes[0].text(seg.mid, 1.04, seg.phoneme, ha="center", va="bottom", fontsize=8,
                         transform=axes[0].get_xaxis_transform())
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f'"{TEXT}" (CMU dictionary timing): look-ahead vs Cohen-Massaro', y=0.995)
    fig.tight_layout()
    return save_figure(fig, OUT)


if __name__ == "__main__":
    print(main())
