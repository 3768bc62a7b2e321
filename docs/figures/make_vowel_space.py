"""Vowel space of the presets: F1-F2 of each preset's tract against Hillenbrand et al. (1995).

Each preset's shape (``jtongue.presets``) with the default palate and pharyngeal wall, its lips
from its lip Action Units (``jtongue.coarticulation.lip_target`` -> ``acoustics.lips_from_aus``),
through ``acoustics.area_function`` and ``acoustics.tube_formants``.  Writes
``docs/figures/vowel_space.png`` and prints each preset's nearest Hillenbrand mean::

    python docs/figures/make_vowel_space.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import jtongue
from jtongue import acoustics as ac, presets
from jtongue.acoustics._vowels import HILLENBRAND_MEN, HILLENBRAND_WOMEN, nearest_vowel
from jtongue.coarticulation._lips import au_dict, lip_target

OUT = Path(__file__).resolve().parent / "vowel_space.png"


def preset_formants() -> dict[str, np.ndarray]:
    tract = ac.tract()
    out = {}
    for name in presets.names():
        lips = ac.lips_from_aus(au_dict(lip_target(name)))
        af = ac.area_function(presets.load(name), lips=lips, tract_=tract)
        out[name] = np.asarray(ac.tube_formants(af.area_mm2, af.length_mm, 3))
    return out


def main() -> None:
    jtongue.configure()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    F = preset_formants()
    fig, ax = plt.subplots(figsize=(6.4, 5.2), dpi=100)
    for table, colour, label in ((HILLENBRAND_MEN, "tab:blue", "Hillenbrand 1995, men"),
                                 (HILLENBRAND_WOMEN, "tab:red", "Hillenbrand 1995, women")):
        f = np.array([v[:2] for v in table.values()])
        ax.scatter(f[:, 1], f[:, 0], s=14, color=colour, alpha=0.6, label=label)
        for name, v in table.items():
            ax.annotate(name, (v[1], v[0]), fontsize=6, color=colour, alpha=0.8,
                        xytext=(2, 2), textcoords="offset points")
    for name, f in F.items():
        ax.scatter(f[1], f[0], s=40, marker="s", color="k")
        ax.annotate(name, (f[1], f[0]), fontsize=9, weight="bold", xytext=(3, -9),
                    textcoords="offset points")
        near, d = nearest_vowel(f[0], f[1])
        print(f"{name}: F1 {f[0]:.0f} F2 {f[1]:.0f} F3 {f[2]:.0f} Hz; nearest mean {near} "
              f"(log distance {d:.3f}){'' if near == name else '  <- not its own vowel'}")
    ax.scatter([], [], s=40, marker="s", color="k", label="presets (jtongue tract)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.invert_xaxis()
    ax.invert_yaxis()
    ax.set_xlabel("F2 (Hz)")
    ax.set_ylabel("F1 (Hz)")
    ax.set_title("Vowel presets in the F1-F2 plane", fontsize=10)
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(lw=0.3, which="both")
    fig.tight_layout()
    fig.savefig(OUT)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
