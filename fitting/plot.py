"""Pictures of fits: target, fitted outline, skeleton and palate, with per-point error; a
speaker's poses in one grid."""

from __future__ import annotations

import os

import numpy as np

from jtongue import InputError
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


def plot_speaker(speaker, contours=None, *, rms=None, cols: int | None = None,
                 panel_size: float = 2.6, title: str | None = None):
    """One small panel per pose of a speaker: the palate's sagittal outline (dome and incisor),
    the model's midsagittal section and, where given, the target contour.

    Parameters
    ----------
    speaker : jtongue.speaker.Speaker
    contours : mapping of str to (N, 2) array_like, optional
        Target contour (mm) per pose name; poses without one are drawn alone.
    rms : mapping of str to float, optional
        Two-sided RMS (mm) per pose for the panel titles; default: measured here
        (:func:`fitting._speaker.two_sided`) for the poses with a target.
    cols : int, optional
        Panels per row (default: up to 5).
    panel_size : float
        Width of one panel, inches.
    title : str, optional
        Figure title (default: the speaker's name, thickness and volume).

    Returns
    -------
    matplotlib.figure.Figure
        A bare figure (no pyplot); write it with :func:`jtongue.render.save_figure`.
    """
    from jtongue.geometry import sagittal_section
    from jtongue.render import TONGUE_EDGE, TONGUE_FACE

    from ._speaker import two_sided

    names = speaker.names
    if not names:
        raise InputError(f"speaker {speaker.name!r} has no poses to draw")
    contours = {} if contours is None else {str(k): np.asarray(v, dtype=float)
                                            for k, v in contours.items()}
    unknown = sorted(set(contours) - set(names))
    if unknown:
        raise InputError(f"contours for unknown pose(s) {unknown}; the speaker has "
                         f"{', '.join(names)}")
    n = len(names)
    cols = min(5, n) if cols is None else max(1, min(int(cols), n))
    rows = int(np.ceil(n / cols))
    fig = new_figure(figsize=(panel_size * cols, 0.9 * panel_size * rows + 0.4))
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    outline = speaker.palate.sagittal_outline()
    boxes = [outline["dome"]]
    for ax, name in zip(axes.ravel(), names, strict=False):
        params = speaker.params(name)
        sec = np.asarray(sagittal_section(params))
        boxes.append(sec)
        ax.fill(*sec.T, facecolor=TONGUE_FACE, edgecolor=TONGUE_EDGE, lw=1.0, alpha=0.9)
        draw_palate(ax, speaker.palate)
        label = name
        if name in contours:
            target = contours[name]
            ax.plot(*target.T, ".-", color="tab:blue", ms=2.5, lw=0.8)
            value = rms.get(name) if rms is not None else two_sided(params, target)[0]
            if value is not None:
                label = f"{name}: RMS {float(value):.2f} mm"
        elif rms is not None and name in rms:
            label = f"{name}: RMS {float(rms[name]):.2f} mm"
        ax.set_title(label, fontsize=7)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
        ax.grid(alpha=0.25)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    # one frame for every panel: the tongues and the palate's part above the lowest tongue
    # point (a traced wall runs far down the pharynx)
    pts = np.concatenate(boxes[1:] + [c for c in contours.values()])
    lo, hi = pts.min(axis=0) - 3.0, pts.max(axis=0) + 3.0
    dome = boxes[0]
    dome = dome[(dome[:, 1] >= lo[1]) & (dome[:, 0] >= lo[0] - 10.0)]
    if len(dome):
        lo, hi = np.minimum(lo, dome.min(axis=0) - 2.0), np.maximum(hi, dome.max(axis=0) + 2.0)
    hi[0] = max(hi[0], 3.0)  # the incisal edge, at the origin
    axes[0, 0].set_xlim(lo[0], hi[0])
    axes[0, 0].set_ylim(lo[1], hi[1])
    fig.suptitle(title or f"{speaker.name}: thickness {speaker.anatomy.thickness_mm:.1f} mm, "
                          f"volume {speaker.volume_mm3 / 1000:.1f} cm^3", fontsize=9)
    fig.tight_layout()
    return fig
