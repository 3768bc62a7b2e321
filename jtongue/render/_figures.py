"""Matplotlib pictures of the tongue: midsagittal clipping view and a 3-D view."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .._errors import InputError
from .._io import write_bytes_atomic
from ..geometry import Palate, sagittal_section
from ..model import ShapeParams, skeleton
from ..tessellate import Mesh

TONGUE_FACE = "#e8868f"
TONGUE_EDGE = "#a2384a"
PALATE_COLOR = "#7a7a7a"
TEETH_COLOR = "#f2efe4"


def draw_palate(ax, palate: Palate) -> None:
    """Draw the palate (dome or traced outline) and the upper incisor (sagittal view) on ``ax``.

    An outline palate that stops short of the incisal edge has no incisor to draw.
    """
    out = palate.sagittal_outline()
    ax.plot(*out["dome"].T, color=PALATE_COLOR, lw=2.0, label="palate")
    if len(out["teeth"]):
        ax.fill(*out["teeth"].T, facecolor=TEETH_COLOR, edgecolor=PALATE_COLOR, lw=1.2,
                label="upper incisor")


def draw_sagittal(ax, params: ShapeParams, palate: Palate | None = None, *,
                  section: np.ndarray | None = None, show_skeleton: bool = True) -> None:
    """Midsagittal clipping view: tongue section, skeleton and palate (paper figure 5)."""
    sec = sagittal_section(params) if section is None else section
    ax.fill(*sec.T, facecolor=TONGUE_FACE, edgecolor=TONGUE_EDGE, lw=1.5, alpha=0.9,
            label="tongue (z = 0)")
    if show_skeleton:
        P = np.asarray(skeleton(params))
        ax.plot(*P[:4, :2].T, "o-", color="k", ms=4, lw=1.2, label="median skeleton")
        for i, j in ((1, 4), (1, 5), (2, 6), (2, 7), (3, 8), (3, 9)):
            ax.plot(*P[[i, j], :2].T, color="0.35", lw=0.8, ls=":")
    if palate is not None:
        draw_palate(ax, palate)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm, anterior)")
    ax.set_ylabel("y (mm, superior)")
    ax.grid(alpha=0.25)


def draw_3d(ax, mesh: Mesh, palate: Palate | None = None) -> None:
    """Shaded 3-D view of the mesh (and the palate dome as a wireframe)."""
    v, f = mesh.vertices, mesh.faces
    # x, z, y so that "up" is up on the screen
    ax.plot_trisurf(v[:, 0], v[:, 2], v[:, 1], triangles=f, color=TONGUE_FACE,
                    edgecolor="none", shade=True, antialiased=False)
    if palate is not None:
        xs, ys, zs = palate.wireframe()  # the dome, or a traced palate's vault
        ax.plot_wireframe(xs, zs, ys, color=PALATE_COLOR, lw=0.3, alpha=0.5)
    lo, hi = mesh.bounds
    span = (hi - lo).max() / 2 + 2
    mid = (hi + lo) / 2
    ax.set_xlim(mid[0] - span, mid[0] + span)
    ax.set_ylim(mid[2] - span, mid[2] + span)
    ax.set_zlim(mid[1] - span, mid[1] + span)
    ax.set_xlabel("x")
    ax.set_ylabel("z")
    ax.set_zlabel("y")
    ax.view_init(elev=20, azim=-60)


def figure_views(params: ShapeParams, mesh: Mesh, palate: Palate | None = None,
                 title: str | None = None):
    """A figure with the midsagittal view and the 3-D view side by side."""
    # a bare Figure, not pyplot: no backend is chosen or needed to draw and save it
    fig = Figure(figsize=(11, 5))
    ax1 = fig.add_subplot(1, 2, 1)
    draw_sagittal(ax1, params, palate)
    ax1.legend(loc="lower left", fontsize=7)
    ax1.set_title("midsagittal section")
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    draw_3d(ax2, mesh, palate)
    ax2.set_title(f"surface: {len(mesh.faces)} triangles, {mesh.volume / 1000:.1f} cm³")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def new_figure(**kwargs) -> Figure:
    """A matplotlib :class:`~matplotlib.figure.Figure` drawn and saved without pyplot.

    No backend is chosen: the picture renders with Agg whatever the session uses.
    """
    return Figure(**kwargs)


def _close(fig) -> None:
    """Close ``fig`` when pyplot manages it (a bare Figure needs nothing)."""
    import sys

    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None and fig.canvas.manager is not None:
        plt.close(fig)


def save_figure(fig, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG atomically and close it."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        _close(fig)
        raise InputError(f"cannot write {path}: pictures are written as .png")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    _close(fig)
    write_bytes_atomic(path, buf.getvalue())
    return path


def render_views(params: ShapeParams, mesh: Mesh, path: str | os.PathLike,
                 palate: Palate | None = None, title: str | None = None) -> Path:
    """Write the midsagittal + 3-D picture of ``params`` / ``mesh`` to ``path`` (PNG)."""
    return save_figure(figure_views(params, mesh, palate, title), path)
