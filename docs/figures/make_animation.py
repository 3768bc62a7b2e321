"""Figure for docs/animation.md: one video frame of ``jtongue animate``.

Run: ``.venv/bin/python docs/figures/make_animation.py`` -> ``docs/figures/animation_frame.png``.
Uses the dictionary fallback so the picture does not depend on espeak-ng being installed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from jtongue.animate import animate
from jtongue.render_video import FrameRenderer

from jtongue.speech import from_text

TEXT = "Look at the tongue."
#: The frame shown: the one nearest to the key time of this phoneme.
PHONEME = "AE"
OUT = Path(__file__).with_name("animation_frame.png")


def main() -> Path:
    timeline = from_text(TEXT, backend="cmudict").timeline
    anim = animate(timeline, fps=30)
    key = next(k for k in anim.tracks.keyframes if k.phoneme == PHONEME)
    index = int(np.argmin(np.abs(anim.times - key.time)))
    renderer = FrameRenderer(anim.palate, anim.timeline, title=TEXT, extent=anim.extent())
    path = renderer.save_png(anim.frame(index), OUT)
    renderer.close()
    return path


if __name__ == "__main__":
    print(main())
