"""Figure-style test images: what published phonetics figures of tongue outlines look like.

:func:`make_figure` draws one matplotlib axes with a frame, outward ticks and numeric tick
labels in mm, axis labels, a title over or a caption under the plot, a legend box (line samples
and vowel names), 1-7 overlaid vowel outlines (:mod:`data_synthetic.outlines`, each moved and
scaled a little so that no two figures are alike) in distinct colours and/or line styles --
also all-black figures told apart by style only -- and optionally the palate in light grey.
``scanned=True`` adds what a scanner does: grey or yellowish paper (multiplied onto the page,
as ink on paper), a 0.5-2 degree rotation, a slight blur, noise and JPEG compression.

The returned :class:`Figure` holds the image and the truth: every curve as drawn (root -> tip,
mm), its colour, style and label, and the exact pixel <-> mm map (``px_from_mm``, pixel
centres at integer ``[col, row]``, row 0 at the top; the scan's rotation included).  The
truth is for judging a digitiser; the digitiser never sees it.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field

import numpy as np

from jtongue import InputError

from .outlines import FIGURE4_VOWELS, VOWEL_ORDER, vowel_outline

#: Colours of coloured figures (the overlay colours of :mod:`data_synthetic.render`).
FIGURE_COLORS: tuple[str, ...] = (
    "#e00000", "#0030ff", "#00a000", "#e000e0", "#ff8c00", "#00a8c0", "#8a2be2",
)  # fmt: skip

#: Matplotlib dash patterns (in multiples of the line width) of the line styles.
FIGURE_STYLES: dict[str, tuple[float, ...] | None] = {
    "solid": None,
    "dashed": (4.0, 2.0),
    "dotted": (1.0, 1.6),
    "dashdot": (5.0, 1.8, 1.0, 1.8),
}

#: Light grey of the palate outline.
FIGURE_PALATE_COLOR = "#c0c0c0"


@dataclass(frozen=True)
class FigureCurve:
    """One drawn curve: ``points_mm`` root -> tip, its colour (hex), style and legend label."""

    points_mm: np.ndarray
    color: str
    style: str
    label: str


@dataclass(frozen=True)
class Figure:
    """A figure-style image and what was drawn in it.

    Attributes
    ----------
    image : (H, W, 3) uint8 array
    curves : tuple of FigureCurve
    px_from_mm : (2, 3) array
        ``[col, row] = px_from_mm @ [x_mm, y_mm, 1]`` (pixel centres at integers).
    scanned : bool
    jpeg : bytes or None
        The encoded image of a scanned figure (``image`` is its decoded pixels).
    options : dict
        The drawing choices (for reports).
    """

    image: np.ndarray
    curves: tuple[FigureCurve, ...]
    px_from_mm: np.ndarray
    scanned: bool = False
    jpeg: bytes | None = None
    options: dict = field(default_factory=dict)

    def mm_to_px(self, points_mm: np.ndarray) -> np.ndarray:
        """(N, 2) mm -> (N, 2) ``[col, row]`` through the true map."""
        p = np.asarray(points_mm, dtype=float)
        return p @ self.px_from_mm[:, :2].T + self.px_from_mm[:, 2]


def _vowel_label(key: str) -> str:
    for _, arpa, ipa, word in FIGURE4_VOWELS:
        if arpa == key:
            return f"/{ipa}/ {word}"
    raise InputError(f"unknown vowel {key!r}")


def _draw(ax, pts: np.ndarray, color: str, style: str, lw_pt: float, label: str) -> None:
    pattern = FIGURE_STYLES[style]
    kw = dict(color=color, lw=lw_pt, solid_capstyle="butt", dash_capstyle="butt")
    if pattern is None:
        ax.plot(pts[:, 0], pts[:, 1], linestyle="-", label=label, **kw)
        return
    # Dash from both ends towards the middle so that both ends of the curve are inked (the
    # truth is what was drawn: a curve ending in a gap would end earlier than its points).
    mid = len(pts) // 2
    ax.plot(pts[: mid + 1, 0], pts[: mid + 1, 1], linestyle=(0, pattern), label=label, **kw)
    ax.plot(pts[mid:, 0][::-1], pts[mid:, 1][::-1], linestyle=(0, pattern), **kw)


def make_figure(seed: int, *, n_curves: int | None = None, black: bool | None = None,
                scanned: bool | None = None, palate: bool | None = None) -> Figure:
    """Draw one figure-style image (see the module docstring).

    Parameters
    ----------
    seed : int
        Every random choice comes from ``numpy.random.default_rng(seed)``.
    n_curves : int, optional
        Number of vowel outlines, 1-7.  All-black figures give each curve its own line style
        up to 4 curves; with 5-7 the styles repeat (in the same order).  Default: drawn
        from 2-7 (2-4 for black figures).
    black : bool, optional
        All curves black, told apart by line style.  Default: one figure in four.
    scanned : bool, optional
        Apply the scan degradation.  Default: one figure in two.
    palate : bool, optional
        Draw the palate outline (light grey).  Default: one figure in two.

    Returns
    -------
    Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as MplFigure

    import jtongue

    rng = np.random.default_rng(int(seed))
    black = bool(rng.uniform() < 0.25) if black is None else bool(black)
    scanned = bool(rng.uniform() < 0.5) if scanned is None else bool(scanned)
    palate = bool(rng.uniform() < 0.5) if palate is None else bool(palate)
    # The default draw has at most one black curve per line style; more may be asked for.
    n = int(rng.integers(2, (4 if black else 7) + 1)) if n_curves is None else int(n_curves)
    if not 1 <= n <= 7:
        raise InputError(f"n_curves must be 1..7, got {n_curves}")
    keys = [VOWEL_ORDER[i] for i in sorted(rng.choice(len(VOWEL_ORDER), n, replace=False))]
    if black:
        order = [str(s) for s in rng.permutation(list(FIGURE_STYLES))]
        styles = [order[i % len(order)] for i in range(n)]  # 5-7 curves: styles repeat
        colors = ["#000000"] * n
    else:
        colors = [FIGURE_COLORS[i] for i in rng.permutation(len(FIGURE_COLORS))[:n]]
        mixed = rng.uniform() < 0.5  # colour and style, or colour only
        styles = [str(rng.choice(list(FIGURE_STYLES))) if mixed else "solid" for _ in keys]
    # 6-9 px per mm of the data: a journal figure scanned at about 300 dpi.
    dpi = float(rng.uniform(140.0, 190.0))
    size_in = (float(rng.uniform(6.0, 7.5)), float(rng.uniform(5.0, 6.0)))
    lw_px = float(rng.uniform(1.6, 2.4))
    lw_pt = lw_px * 72.0 / dpi
    font_pt = float(rng.uniform(9.0, 12.0))
    fig = MplFigure(figsize=size_in, dpi=dpi)
    FigureCanvasAgg(fig)
    fig.patch.set_facecolor("white")
    caption_below = bool(rng.uniform() < 0.5)
    ax = fig.add_axes((0.13, 0.2 if caption_below else 0.12, 0.82, 0.7 if caption_below else 0.74))
    curves = []
    for key, color, style in zip(keys, colors, styles, strict=True):
        pts = vowel_outline(key, spacing_mm=0.25)
        # Each figure's tracings differ a little: a small scale and shift about the dorsum.
        centre = np.array([-35.0, 0.0])
        pts = centre + (pts - centre) * rng.uniform(0.96, 1.04) + rng.uniform(-1.5, 1.5, 2)
        label = _vowel_label(key)
        _draw(ax, pts, color, style, lw_pt, label)
        curves.append(FigureCurve(pts, color, style, label))
    if palate:
        outline = jtongue.Palate.default().sagittal_outline()
        for part in ("dome", "teeth"):
            p = outline[part]
            ax.plot(p[:, 0], p[:, 1], color=FIGURE_PALATE_COLOR, lw=lw_pt * 0.8)
    ax.set_xlim(-90.0, 20.0)
    ax.set_ylim(-50.0, 35.0)
    ax.set_aspect("equal", adjustable="box")
    step = float(rng.choice([10.0, 20.0]))
    ax.set_xticks(np.arange(-80.0, 20.0 + 1e-9, step))
    ax.set_yticks(np.arange(-40.0, 30.0 + 1e-9, 10.0 if step == 10.0 else 20.0))
    ax.tick_params(labelsize=font_pt, direction="out")
    ax.set_xlabel("x (mm)", fontsize=font_pt)
    ax.set_ylabel("y (mm)", fontsize=font_pt)
    # Where outlines of this frame never run (a legend hiding a curve would hide the truth).
    loc = "upper left" if n <= 4 and rng.uniform() < 0.4 else "lower right"
    ax.legend(loc=loc, fontsize=font_pt * 0.9, handlelength=2.5, framealpha=1.0)
    words = f"Figure {int(rng.integers(1, 12))}. Midsagittal tongue outlines of {n} vowel" \
            f"{'s' if n > 1 else ''} (speaker {int(rng.integers(1, 9))})."
    if caption_below:
        fig.text(0.5, 0.03, words, ha="center", fontsize=font_pt)
    else:
        ax.set_title(words, fontsize=font_pt)
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    h = image.shape[0]
    # Display coordinates have their origin at the bottom-left pixel corner.
    t = ax.transData
    o, ex, ey = (np.asarray(t.transform(p)) for p in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)))
    m = np.array([[ex[0] - o[0], ey[0] - o[0], o[0] - 0.5],
                  [-(ex[1] - o[1]), -(ey[1] - o[1]), h - o[1] - 0.5]])
    options = dict(seed=int(seed), black=black, scanned=scanned, palate=palate, n_curves=n,
                   dpi=round(dpi, 2), linewidth_px=round(lw_px, 3), legend=loc,
                   caption="below" if caption_below else "title")
    if not scanned:
        return Figure(image, tuple(curves), m, False, None, options)
    image, jpeg, m3, scan = _scan(image, rng)
    options.update(scan)
    return Figure(image, tuple(curves), (m3 @ np.vstack([m, [0.0, 0.0, 1.0]]))[:2], True, jpeg,
                  options)


def _scan(image: np.ndarray, rng: np.random.Generator
          ) -> tuple[np.ndarray, bytes, np.ndarray, dict]:
    """Rotate, tint, blur, add noise and JPEG-encode: (pixels, jpeg, 3x3 px map, settings)."""
    from PIL import Image
    from scipy import ndimage
    from skimage.transform import AffineTransform, warp

    from .degrade import raster_transform

    h, w = image.shape[:2]
    angle = float(rng.uniform(0.5, 2.0) * rng.choice([-1.0, 1.0]))
    m = raster_transform((w, h), angle, 1.0)
    img = image.astype(np.float64) / 255.0
    img = warp(img, AffineTransform(matrix=np.linalg.inv(m)), order=1, mode="constant",
               cval=1.0, preserve_range=True)
    if rng.uniform() < 0.5:
        paper = np.full(3, rng.uniform(0.82, 0.93))  # grey
    else:
        paper = np.array([rng.uniform(0.93, 0.98), rng.uniform(0.88, 0.93),
                          rng.uniform(0.72, 0.82)])  # yellowish
    blur = float(rng.uniform(0.4, 0.9))
    noise = float(rng.uniform(0.01, 0.025))
    quality = int(rng.integers(70, 91))
    img = ndimage.gaussian_filter(img * paper, sigma=(blur, blur, 0.0))
    img = img + rng.normal(0.0, noise, img.shape)
    out = np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(out).save(buf, format="JPEG", quality=quality, subsampling=0)
    jpeg = buf.getvalue()
    decoded = np.asarray(Image.open(io.BytesIO(jpeg)).convert("RGB"))
    settings = dict(rotation_deg=round(angle, 3), paper=np.round(paper, 3).tolist(),
                    blur_px=round(blur, 3), noise=round(noise, 4), jpeg_quality=quality)
    return decoded, jpeg, m, settings
