"""Figure for docs/penetration.md: a tongue raised into the palate, before and after.

Writes ``docs/figures/penetration.png`` (three midsagittal views): the raised tongue as asked
for, after pass 1 (skeleton inside the virtual palate), and pass 2 alone applied to the raised
tongue's mesh (the vertices outside projected onto the palate).

Run: ``.venv/bin/python docs/figures/make_penetration.py``
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from jtongue.penetration import correct_skeleton, project_into

import jtongue
from jtongue import Palate, ShapeParams
from jtongue.render import (
    PALATE_COLOR,
    TONGUE_EDGE,
    TONGUE_FACE,
    draw_palate,
    draw_sagittal,
    save_figure,
)

OUT = Path(__file__).with_name("penetration.png")
RAISED = ShapeParams.default().replace(y0=8.0, l2=25.0, c6=0.1, c7=0.1)


def _draw_virtual(ax, palate: Palate) -> None:
    out = palate.virtual().sagittal_outline()
    ax.plot(*out["dome"].T, color=PALATE_COLOR, lw=1.0, ls="--", label="virtual palate")
    ax.plot(*out["teeth"][:2].T, color=PALATE_COLOR, lw=1.0, ls="--")


def _midsagittal_slice(mesh) -> list[np.ndarray]:
    section = mesh.to_trimesh().section(plane_origin=[0.0, 0.0, 0.0], plane_normal=[0, 0, 1])
    return [] if section is None else [np.asarray(d)[:, :2] for d in section.discrete]


def _excess_mm(palate: Palate, v: np.ndarray) -> float:
    ex = np.maximum(np.asarray(palate.sphere_excess(v)), np.asarray(palate.teeth_excess(v)))
    return float(max(ex.max(), 0.0))


def main() -> Path:
    palate = Palate.default()
    corrected = correct_skeleton(RAISED, palate)
    before_mesh = jtongue.tessellate(RAISED)
    after_mesh = jtongue.tessellate(corrected.params)
    projected = project_into(before_mesh, palate)

    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2), sharex=True, sharey=True)
    draw_sagittal(axes[0], RAISED, palate)
    depth = _excess_mm(palate, before_mesh.vertices)
    axes[0].set_title(f"raised into the palate:\nsurface {depth:.1f} mm through it")
    draw_sagittal(axes[1], corrected.params, palate)
    dl1 = float(corrected.params.l1 - RAISED.l1)
    axes[1].set_title(f"pass 1: skeleton inside the virtual palate, surface "
                      f"{_excess_mm(palate, after_mesh.vertices):.1f} mm outside\n"
                      f"(dorsum turned, tip stepped off the teeth: l1 {dl1:+.1f} mm)")
    for k, line in enumerate(_midsagittal_slice(projected)):
        axes[2].fill(*line.T, facecolor=TONGUE_FACE, edgecolor=TONGUE_EDGE, lw=1.5, alpha=0.9,
                     label="tongue (z = 0)" if k == 0 else None)
    draw_palate(axes[2], palate)
    axes[2].set_aspect("equal")
    axes[2].grid(alpha=0.25)
    axes[2].set_xlabel("x (mm, anterior)")
    axes[2].set_title(f"pass 2 alone on the raised mesh:\n"
                      f"{projected.info['projected_vertices']} vertices projected onto the palate")
    for ax in axes:
        _draw_virtual(ax, palate)
    axes[0].legend(loc="lower left", fontsize=7)
    axes[0].set_xlim(-95, 20)
    axes[0].set_ylim(-60, 30)
    fig.tight_layout()
    return save_figure(fig, OUT)


if __name__ == "__main__":
    print(main())
