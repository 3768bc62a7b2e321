"""Figure for docs/animation.md: one tongue of one speaker through an utterance.

Per frame of "popcorn, strew, construe" (bundled speaker, 30 fps, 1.5 mm marching cubes,
after both penetration passes): the mesh volume relative to the speaker's, the median
lengths with their key-frame values, and the gap between the tongue and the place of every
stop and lateral at its hold.

Run: ``.venv/bin/python docs/figures/make_speech_speaker.py`` ->
``docs/figures/speech_speaker.png``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jtongue  # noqa: E402
from jtongue.animation import animate  # noqa: E402
from jtongue.coarticulation import coarticulate  # noqa: E402
from jtongue.geometry import dorsal_outline  # noqa: E402
from jtongue.geometry._outline import nearest_on_polyline  # noqa: E402
from jtongue.model import ShapeParams  # noqa: E402
from jtongue.render import save_figure  # noqa: E402
from jtongue.speaker import CONSONANT_PLACES, place_points  # noqa: E402
from jtongue.speech import from_text  # noqa: E402

TEXT = "popcorn, strew, construe"
OUT = Path(__file__).with_name("speech_speaker.png")
STOPS = ("T", "D", "N", "L", "K", "G", "NG", "CH", "JH")


def main() -> Path:
    jtongue.configure()
    tl = from_text(TEXT, backend="cmudict").timeline
    anim = animate(coarticulate(tl, fps=30.0))
    frames = list(anim.frames(workers=2))
    volume = anim.tracks.info["speaker"]["volume_mm3"]
    v = 100 * (np.array([f.mesh.volume for f in frames]) / volume - 1)
    keys = [k for k in anim.tracks.keyframes if k.tongue_target is not None]
    gaps = []
    for k in anim.tracks.keyframes:
        if k.phoneme in STOPS:
            section = dorsal_outline(ShapeParams.from_vector(anim.params_at([k.time])[0]))
            pts = place_points(anim.palate, CONSONANT_PLACES[k.phoneme][0])
            gaps.append((k.time, k.phoneme, float(np.min(nearest_on_polyline(pts, section)[0]))))

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(anim.times, v, color="C0")
    axes[0].axhspan(-2, 2, color="C0", alpha=0.08)
    axes[0].set_ylabel("volume − speaker's (%)")
    axes[0].set_ylim(-3, 3)
    for i, name in enumerate(("l1", "l2", "l3")):
        axes[1].plot(anim.times, anim.params[:, 3 + i], color=f"C{i}", label=name)
        axes[1].plot([k.time for k in keys], [k.params[3 + i] for k in keys], "o",
                     color=f"C{i}", ms=3)
    axes[1].set_ylabel("median length (mm)")
    axes[1].legend(loc="upper right", ncol=3, fontsize=8)
    axes[2].bar([g[0] for g in gaps], [g[2] for g in gaps], width=0.02, color="C3")
    for t, ph, g in gaps:
        axes[2].text(t, g + 0.02, ph, ha="center", fontsize=8)
    axes[2].axhline(0.3, color="0.5", lw=0.8, ls="--")
    axes[2].set_ylim(0, 0.5)
    axes[2].set_ylabel("gap at the place (mm)")
    axes[2].set_xlabel("time (s)")
    for s in tl:
        if not s.is_pause:
            axes[0].text(0.5 * (s.start + s.end), 2.4, s.phoneme, ha="center", fontsize=7)
    fig.suptitle(f'"{TEXT}": one tongue of the bundled speaker, per frame')
    fig.tight_layout()
    save_figure(fig, OUT)
    return OUT


if __name__ == "__main__":
    print(main())
