"""Figure-4 style images of tongue outlines with an exactly known pixel calibration.

The page layout is fixed in pixels (:class:`Canvas`): the plot area is an integer pixel
rectangle and its axis limits are chosen so that one pixel is exactly ``mm_per_px`` mm in
both directions.  Matplotlib's Agg renderer puts a pixel's centre at display coordinate
``i + 0.5``, so the map from mm to pixel indices (pixel centres at integer ``(col, row)``, row 0
at the top) is the affine map :meth:`Canvas.px_from_mm`; rendering a thin line at x = 0 puts
its intensity centroid on ``origin_px[0]`` to within 0.01 px (see the tests).

Images are returned as ``uint8`` RGB arrays together with their sidecar document (a dict):
:func:`data_synthetic.dataset.write_image` writes both.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from jtongue import InputError

from .outlines import FIGURE4_VOWELS, VOWEL_ORDER, arc_length, vowel_outline

#: Sidecar format name and version.
SIDECAR_FORMAT = "jtongue.contour-image"
SIDECAR_VERSION = 1

#: Colour of the palate and teeth outline (a light grey: lighter than any curve ink).
PALATE_COLOR = "#a0a0a0"

#: Colours of the overlay curves 1-7.  Their "ink directions" ``white - colour`` are at least
#: 20 degrees apart from each other and from black, which keeps them apart after blur and JPEG
#: compression (mixing with white paper does not change the direction).  Which vowel gets which
#: colour is chosen so that curves running close together do not blur into the colour of a
#: third curve (blue + magenta looks violet, blue + green looks teal) and that close neighbours
#: get well separated colours (the assignment minimises both over all 5040 permutations).
OVERLAY_COLORS: tuple[str, ...] = (
    "#00a8c0", "#8a2be2", "#00a000", "#e00000", "#e000e0", "#0030ff", "#ff8c00",
)  # fmt: skip

#: Line styles of the overlay curves 1-7: (name, on/off pattern in multiples of the line width).
OVERLAY_STYLES: tuple[tuple[str, tuple[float, ...] | None], ...] = (
    ("solid", None),
    ("dashed", (5.0, 1.5)),
    ("dashdot", (5.0, 1.5, 1.2, 1.5)),
    ("dotted", (1.2, 1.2)),
    ("longdash", (9.0, 1.5)),
    ("dashdotdot", (5.0, 1.5, 1.2, 1.5, 1.2, 1.5)),
    ("shortdash", (2.5, 1.5)),
)


@dataclass(frozen=True)
class Canvas:
    """Pixel layout of an image and its exact mm <-> px map.

    Attributes
    ----------
    size_px : (width, height)
        Image size in pixels.
    plot_px : (left, top, width, height)
        Plot area in pixels (integers), measured from the top-left corner of the image.
    xlim, ylim : (min, max) mm
        Axis limits of the plot area; ``(xlim[1] - xlim[0]) / width`` must equal
        ``(ylim[1] - ylim[0]) / height`` (square pixels).
    dpi : float
        Resolution used to convert pixel sizes to matplotlib's points.
    """

    size_px: tuple[int, int] = (1000, 800)
    plot_px: tuple[int, int, int, int] = (110, 80, 800, 600)
    xlim: tuple[float, float] = (-85.0, 15.0)
    ylim: tuple[float, float] = (-45.0, 30.0)
    dpi: float = 100.0

    def __post_init__(self):
        left, top, width, height = self.plot_px
        if left < 0 or top < 0 or left + width > self.size_px[0] or top + height > self.size_px[1]:
            raise InputError(f"Canvas.plot_px {self.plot_px} does not fit the image {self.size_px}")
        sx = (self.xlim[1] - self.xlim[0]) / width
        sy = (self.ylim[1] - self.ylim[0]) / height
        if not (sx > 0 and abs(sx - sy) <= 1e-12 * sx):
            raise InputError(f"Canvas: pixels must be square, got {sx} x {sy} mm")

    @property
    def mm_per_px(self) -> float:
        """Size of one pixel, mm."""
        return (self.xlim[1] - self.xlim[0]) / self.plot_px[2]

    @property
    def px_from_mm(self) -> np.ndarray:
        """(2, 3) affine map ``[col, row] = M @ [x_mm, y_mm, 1]`` (pixel centres at integers)."""
        left, top, _, _ = self.plot_px
        s = 1.0 / self.mm_per_px
        col0 = left + (0.0 - self.xlim[0]) * s - 0.5
        row0 = top + (self.ylim[1] - 0.0) * s - 0.5
        return np.array([[s, 0.0, col0], [0.0, -s, row0]])

    @property
    def plot_area_corners_px(self) -> np.ndarray:
        """(4, 2) [col, row] corners of the plot area's pixel block (outer pixel edges)."""
        left, top, width, height = self.plot_px
        c0, r0 = left - 0.5, top - 0.5
        return np.array([[c0, r0], [c0 + width, r0], [c0 + width, r0 + height],
                         [c0, r0 + height]])


@dataclass(frozen=True)
class CurveSpec:
    """One curve to draw.

    Attributes
    ----------
    points_mm : (N, 2) array
        The curve, root -> tip.
    color : str
        Matplotlib colour (hex recommended: it is written to the sidecar).
    style : str
        Line style name (a key of :data:`OVERLAY_STYLES`).
    linewidth_px : float
        Stroke width, pixels.
    gaps_mm : sequence of (start, length)
        Arc-length intervals (mm from the root end) left undrawn.
    meta : dict
        Extra sidecar entries for this curve (index, vowel, ipa, word).
    """

    points_mm: np.ndarray
    color: str = "#000000"
    style: str = "solid"
    linewidth_px: float = 2.5
    gaps_mm: tuple[tuple[float, float], ...] = ()
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TextSpec:
    """A text label drawn inside the plot (mm position, pixel font size, degrees rotation)."""

    text: str
    x_mm: float
    y_mm: float
    size_px: float = 14.0
    rotation_deg: float = 0.0
    color: str = "#000000"


def _dash_pattern(style: str) -> tuple[float, ...] | None:
    styles = dict(OVERLAY_STYLES)
    if style not in styles:
        raise InputError(f"unknown line style {style!r}; valid: {sorted(styles)}")
    return styles[style]


def _split_at_gaps(points: np.ndarray, gaps: Sequence[tuple[float, float]]) -> list[np.ndarray]:
    """The pieces of ``points`` outside the arc-length intervals ``gaps``."""
    if not gaps:
        return [points]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    keep = np.ones(len(points), dtype=bool)
    for start, length in gaps:
        keep &= ~((s >= start) & (s <= start + length))
    pieces, current = [], []
    for i, k in enumerate(keep):
        if k:
            current.append(i)
        elif current:
            pieces.append(points[current])
            current = []
    if current:
        pieces.append(points[current])
    return [p for p in pieces if len(p) >= 2]


def _draw_curve(ax, spec: CurveSpec, pt_per_px: float) -> None:
    pattern = _dash_pattern(spec.style)
    lw = spec.linewidth_px * pt_per_px
    kwargs = dict(color=spec.color, lw=lw, solid_capstyle="butt", dash_capstyle="butt",
                  solid_joinstyle="round", snap=False, antialiased=True)
    for piece in _split_at_gaps(np.asarray(spec.points_mm, dtype=float), spec.gaps_mm):
        if pattern is None:
            ax.plot(piece[:, 0], piece[:, 1], linestyle="-", **kwargs)
            continue
        # Dash from both ends towards the middle, so that both ends of the curve are inked.
        mid = len(piece) // 2
        for half in (piece[: mid + 1], piece[mid:][::-1]):
            ax.plot(half[:, 0], half[:, 1], linestyle=(0, pattern), **kwargs)


def _draw_palate(ax, palate, pt_per_px: float) -> None:
    outline = palate.sagittal_outline()
    for key in ("dome", "teeth"):
        pts = outline[key]
        ax.plot(pts[:, 0], pts[:, 1], color=PALATE_COLOR, lw=2.0 * pt_per_px,
                solid_capstyle="butt", snap=False)


def render_image(curves: Sequence[CurveSpec], *, canvas: Canvas | None = None, palate=None,
                 texts: Sequence[TextSpec] = (), title: str | None = None,
                 draw_palate: bool = True) -> tuple[np.ndarray, dict]:
    """Draw curves (and the palate, tick labels, texts) into an RGB image.

    Parameters
    ----------
    curves : sequence of CurveSpec
        Curves in drawing order (later ones on top).
    canvas : Canvas, optional
        Pixel layout; default :class:`Canvas`.
    palate : jtongue.Palate, optional
        Palate outline to draw; default :meth:`jtongue.Palate.default`.
    texts : sequence of TextSpec
        Labels inside the plot.
    title : str, optional
        Text above the plot area.
    draw_palate : bool
        Whether to draw the palate and teeth outline.

    Returns
    -------
    image : (H, W, 3) uint8 array
    sidecar : dict
        Calibration (``mm_per_px``, ``origin_px``, ``px_from_mm``), ``image_size_px``,
        ``plot_area_px``, the curves with their colour, style and ground-truth ``points_mm``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    import jtongue

    canvas = Canvas() if canvas is None else canvas
    palate = jtongue.Palate.default() if palate is None else palate
    width, height = canvas.size_px
    left, top, pw, ph = canvas.plot_px
    pt_per_px = 72.0 / canvas.dpi
    fig = Figure(figsize=(width / canvas.dpi, height / canvas.dpi), dpi=canvas.dpi)
    FigureCanvasAgg(fig)
    fig.patch.set_facecolor("white")
    ax = fig.add_axes((left / width, 1.0 - (top + ph) / height, pw / width, ph / height))
    ax.set_xlim(*canvas.xlim)
    ax.set_ylim(*canvas.ylim)
    ax.set_autoscale_on(False)
    ax.set_xticks(np.arange(np.ceil(canvas.xlim[0] / 10) * 10, canvas.xlim[1] + 1e-9, 10))
    ax.set_yticks(np.arange(np.ceil(canvas.ylim[0] / 10) * 10, canvas.ylim[1] + 1e-9, 10))
    ax.tick_params(labelsize=11 * pt_per_px, direction="out")
    ax.set_xlabel("x (mm, anterior)", fontsize=12 * pt_per_px)
    ax.set_ylabel("y (mm, superior)", fontsize=12 * pt_per_px)
    if title:
        ax.set_title(title, fontsize=14 * pt_per_px, loc="left")
    if draw_palate:
        _draw_palate(ax, palate, pt_per_px)
    for spec in curves:
        _draw_curve(ax, spec, pt_per_px)
    for t in texts:
        ax.text(t.x_mm, t.y_mm, t.text, fontsize=t.size_px * pt_per_px, color=t.color,
                rotation=t.rotation_deg, ha="center", va="center", rotation_mode="anchor")
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    sidecar = _sidecar(canvas, curves, texts)
    return image, sidecar


def _sidecar(canvas: Canvas, curves: Sequence[CurveSpec], texts: Sequence[TextSpec]) -> dict:
    m = canvas.px_from_mm
    return {
        "format": SIDECAR_FORMAT,
        "version": SIDECAR_VERSION,
        "image_size_px": list(canvas.size_px),
        "mm_per_px": canvas.mm_per_px,
        "origin_px": [float(m[0, 2]), float(m[1, 2])],
        "px_from_mm": m.tolist(),
        "pixel_convention": "pixel centres at integer [col, row]; row 0 is the top row",
        "plot_area_px": canvas.plot_area_corners_px.tolist(),
        "tip_direction": [1.0, 0.0],
        "palate_color": PALATE_COLOR,
        "curves": [
            {
                **spec.meta,
                "color": spec.color,
                "style": spec.style,
                "linewidth_px": round(float(spec.linewidth_px), 4),
                "gaps_mm": [[round(a, 3), round(b, 3)] for a, b in spec.gaps_mm],
                "arc_length_mm": round(arc_length(spec.points_mm), 3),
                "points_mm": np.round(np.asarray(spec.points_mm), 4).tolist(),
            }
            for spec in curves
        ],
        "texts": [t.text for t in texts],
    }


def vowel_meta(key: str) -> dict:
    """Sidecar description of a figure-4 vowel: index, ARPAbet, IPA, key word."""
    for index, arpa, ipa, word in FIGURE4_VOWELS:
        if arpa == key:
            return {"index": index, "vowel": arpa, "ipa": ipa, "word": word}
    raise InputError(f"unknown vowel {key!r}; valid: {list(VOWEL_ORDER)}")


def vowel_curve(key: str, *, color: str = "#000000", style: str = "solid",
                linewidth_px: float = 2.5, gaps_mm: Sequence[tuple[float, float]] = (),
                spacing_mm: float = 0.5) -> CurveSpec:
    """The :class:`CurveSpec` of a figure-4 vowel outline."""
    return CurveSpec(vowel_outline(key, spacing_mm=spacing_mm), color=color, style=style,
                     linewidth_px=linewidth_px, gaps_mm=tuple(gaps_mm), meta=vowel_meta(key))


def vowel_title(key: str) -> str:
    """Title of a single-vowel image, e.g. ``"1  /i/  heed"``."""
    meta = vowel_meta(key)
    return f"{meta['index']}  /{meta['ipa']}/  {meta['word']}"


def overlay_curves(*, linewidth_px: float = 2.2,
                   gaps_mm: dict[str, Sequence[tuple[float, float]]] | None = None
                   ) -> list[CurveSpec]:
    """The seven figure-4 curves with their overlay colours and line styles."""
    gaps_mm = gaps_mm or {}
    return [
        vowel_curve(key, color=OVERLAY_COLORS[i], style=OVERLAY_STYLES[i][0],
                    linewidth_px=linewidth_px, gaps_mm=gaps_mm.get(key, ()))
        for i, key in enumerate(VOWEL_ORDER)
    ]


def overlay_numbers(curves: Sequence[CurveSpec], *, offset_mm: float = 2.2) -> list[TextSpec]:
    """Black curve numbers 1-7 placed just above each curve's highest point."""
    texts = []
    for spec in curves:
        pts = np.asarray(spec.points_mm)
        top = pts[int(np.argmax(pts[:, 1]))]
        texts.append(TextSpec(str(spec.meta["index"]), float(top[0]),
                              float(top[1] + offset_mm), size_px=13.0))
    return texts
