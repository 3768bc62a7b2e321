"""Figure for docs/penetration.md: a speaker's own palate (``Palate.from_contour``).

Writes ``docs/figures/palate_outline.png``: a traced upper outline (pharyngeal wall, velum,
hard palate, alveolar ridge, incisor) with its estimated landmarks and inward normals and the
virtual palate; a tongue raised into it, before and after pass 1 and pass 2; and the coronal
section of the vault at the palatal landmark.

Run: ``.venv/bin/python docs/figures/make_palate_outline.py``
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import jtongue
from jtongue import Palate, ShapeParams
from jtongue.geometry import LATERAL_KNEE, correct_skeleton, lateral_drop, project_into
from jtongue.render import PALATE_COLOR, TONGUE_EDGE, TONGUE_FACE, draw_palate, save_figure

OUT = Path(__file__).with_name("palate_outline.png")
RAISED = ShapeParams.default().replace(y0=8.0, l2=25.0, c6=0.1, c7=0.1)


def trace() -> np.ndarray:
    """An adult upper outline (mm, project frame), posterior -> anterior."""
    wall = np.stack([np.linspace(-70.0, -72.0, 8), np.linspace(-55.0, -8.0, 8)], 1)
    uvula = np.array([[-64.0, -9.0], [-60.0, -6.0]])
    t = np.linspace(0.0, 1.0, 10)[1:]
    velum = np.stack([-60.0 + 15.0 * t, -6.0 + 19.0 * t**0.8], 1)
    hard = np.array([[-42.0, 15.0], [-36.0, 18.0], [-30.0, 19.5], [-24.0, 19.0], [-18.0, 17.5],
                     [-13.0, 15.0], [-10.0, 13.0], [-7.5, 10.5], [-5.0, 7.0], [-3.0, 4.0],
                     [-1.5, 1.5], [0.0, 0.0]])
    return np.concatenate([wall, uvula, velum, hard])


def _virtual(ax, palate: Palate) -> None:
    out = palate.virtual().sagittal_outline()["dome"]
    ax.plot(*out.T, color=PALATE_COLOR, lw=1.0, ls="--", label="virtual palate")


def _section(mesh, origin, normal, axes_idx) -> list[np.ndarray]:
    cut = mesh.to_trimesh().section(plane_origin=origin, plane_normal=normal)
    return [] if cut is None else [np.asarray(d)[:, axes_idx] for d in cut.discrete]


def _frame(ax, title: str) -> None:
    ax.set_aspect("equal")
    ax.grid(alpha=0.25)
    ax.set_title(title, fontsize=10)


def main() -> Path:
    jtongue.configure()
    palate = Palate.from_contour(trace()[::-1])  # given anterior -> posterior: reversed
    corrected = correct_skeleton(RAISED, palate)
    before = jtongue.tessellate(RAISED)
    after = project_into(jtongue.tessellate(corrected.params), palate)

    fig, axes = plt.subplots(1, 3, figsize=(16, 5.4), gridspec_kw={"width_ratios": [1, 1, 0.7]})
    ax = axes[0]
    draw_palate(ax, palate)
    _virtual(ax, palate)
    ax.plot(*trace().T, "o", ms=2.5, color="0.2", label="traced points")
    for name, p in palate.landmarks.items():
        n = palate.landmark_normal(name)
        ax.annotate("", xy=p + 6.0 * n, xytext=p, arrowprops=dict(arrowstyle="->", color="C0"))
        ax.plot(*p, "o", color="C0", ms=5)
        ax.annotate(name, p - 4.0 * n, fontsize=8, color="C0", rotation=0,
                    ha="right" if n[0] > 0.3 else "left" if n[0] < -0.3 else "center",
                    va="bottom" if n[1] < 0 else "top")
    _frame(ax, "traced outline, estimated landmarks\nand inward normals")
    ax.legend(loc="lower right", fontsize=7)

    ax = axes[1]
    for k, line in enumerate(_section(before, [0, 0, 0], [0, 0, 1], [0, 1])):
        ax.plot(*line.T, color=TONGUE_EDGE, lw=1.0, ls=":",
                label="raised tongue (z = 0)" if k == 0 else None)
    for k, line in enumerate(_section(after, [0, 0, 0], [0, 0, 1], [0, 1])):
        ax.fill(*line.T, facecolor=TONGUE_FACE, edgecolor=TONGUE_EDGE, lw=1.5, alpha=0.9,
                label="after pass 1 and pass 2" if k == 0 else None)
    P = np.asarray(corrected.points)
    ax.plot(*P[:4, :2].T, "o-", color="k", ms=4, lw=1.2, label="corrected median skeleton")
    P0 = np.asarray(jtongue.skeleton(RAISED))
    ax.plot(*P0[:4, :2].T, "o--", color="0.5", ms=3, lw=0.8, label="raised skeleton")
    draw_palate(ax, palate)
    _virtual(ax, palate)
    mid = np.concatenate(_section(before, [0, 0, 0], [0, 0, 1], [0, 1]))
    depth = float(np.max(np.asarray(palate.midsagittal_excess(mid))))
    moved = after.info["projected_vertices"]
    _frame(ax, f"raised tongue, its section {depth:.1f} mm through the palate;\n"
               f"pass 1 turns (lengths kept), pass 2 projected {moved} vertices")
    ax.legend(loc="lower left", fontsize=7)
    for a in axes[:2]:
        a.set_xlim(-95, 20)
        a.set_ylim(-62, 32)
        a.set_xlabel("x (mm, anterior)")
    axes[0].set_ylabel("y (mm, superior)")

    ax = axes[2]
    p, n = palate.landmarks["palatal"], palate.landmark_normal("palatal")
    for shape, style, label in ((palate, "-", "vault (R = 18 mm)"),
                                (palate.virtual(), "--", "virtual vault")):
        R = float(shape.lateral_radius)
        z = np.linspace(-LATERAL_KNEE * R, LATERAL_KNEE * R, 101)
        drop = np.asarray(lateral_drop(z, R)) + float(shape.floor_drop)
        ax.plot(z, p[1] + drop * n[1], style, color=PALATE_COLOR, lw=2.0 if style == "-" else 1,
                label=label)
    for k, line in enumerate(_section(after, [p[0], 0, 0], [1, 0, 0], [2, 1])):
        ax.fill(*line.T, facecolor=TONGUE_FACE, edgecolor=TONGUE_EDGE, lw=1.5, alpha=0.9,
                label="tongue" if k == 0 else None)
    ax.set_xlabel("z (mm, lateral)")
    _frame(ax, f"coronal section at the palatal landmark\n(x = {p[0]:.1f} mm)")
    ax.legend(loc="lower center", fontsize=7)
    fig.tight_layout()
    return save_figure(fig, OUT)


if __name__ == "__main__":
    print(main())
