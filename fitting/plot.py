"""Pictures of fits: target, fitted outline, skeleton and palate, with per-point error."""

from __future__ import annotations

import os

import numpy as np

from jtongue.geometry import Palate
from jtongue.render import draw_palate, draw_sagittal, new_figure, save_figure

from ._result import FitResult


def draw_fit(ax, result: FitResult, palate: Palate | None = None, *, title: str | None = None):
    """Draw one fit on ``ax``: model section and skeleton, target coloured by its error."""
    draw_sagittal(ax, result.params, None)
    if palate is not None:
        draw_palate(ax, palate)
    ax.plot(*result.model_contour_mm.T, color="tab:blue", lw=1.5, label="fitted outline")
    sc = ax.scatter(*result.target_mm.T, c=result.target_to_model_mm, cmap="viridis", s=14,
                    vmin=0.0, vmax=max(0.5, float(result.target_to_model_mm.max())),
                    zorder=5, label="target")
    ax.set_title(title or f"two-sided RMS {result.rms_mm:.3f} mm, max {result.max_mm:.2f} mm",
                 fontsize=9)
    return sc


def plot_fit(result: FitResult, path: str | os.PathLike, palate: Palate | None = None,
             title: str | None = None):
    """Write a PNG of one fit with a colour bar of the target-to-model error (mm)."""
    fig = new_figure(figsize=(7, 6))
    ax = fig.subplots()
    sc = draw_fit(ax, result, palate, title=title)
    fig.colorbar(sc, ax=ax, label="target -> model distance (mm)", shrink=0.8)
    ax.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_fits(results: dict[str, FitResult], path: str | os.PathLike,
              palate: Palate | None = None):
    """Overlay picture of several fits (one panel each) written as PNG."""
    n = len(results)
    cols = min(4, n)
    rows = int(np.ceil(n / cols))
    fig = new_figure(figsize=(4 * cols, 3.6 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, (name, r) in zip(axes.ravel(), results.items(), strict=False):
        draw_fit(ax, r, palate, title=f"{name}: RMS {r.rms_mm:.3f} mm")
        ax.set_xlabel("")
        ax.set_ylabel("")
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.tight_layout()
    return save_figure(fig, path)
