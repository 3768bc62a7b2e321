"""Digitise a tongue contour from an image: pixels -> an ordered polyline in mm.

Pipeline (scikit-image / scipy):

1. **Ink weight.**  The paper colour ``w`` is the median pixel; every pixel's "ink" is
   ``a = w - pixel``.  For the target colour ``c`` the weight is ``alpha = a . t / |t|^2`` with
   ``t = w - c`` (1 on a pure stroke, falling to 0 at its anti-aliased edge), kept only where
   the direction of ``a`` is within 35 degrees of ``t`` and closer to it than to any other
   listed ink (the other curves of an overlay, black text).  Mixing with the paper -- blur,
   anti-aliasing, JPEG -- changes ``|a|`` but not its direction, which is why colours are told
   apart by direction.  Without a colour the target is black: ``alpha`` is the darkness.
   When the sidecar gives the image's ``plot_area_px``, the work is done on that part only.
2. **Mask.**  Hysteresis on ``alpha``: pixels above half the seed level are grown by 2 px (so
   the dots and dashes of broken line styles join) and a grown stroke is kept if it holds a
   seed pixel (60 % of the strong-ink level; above the weight of a grey palate named in the
   sidecar's ``palate_color``, so a light palate outline is never a seed).  Ink outside the
   plot area is dropped; without a plot area, long horizontal and vertical lines (frames, grid
   lines) are removed.
3. **Skeleton and path order.**  The mask is thinned (Lee's method, which keeps the ends of
   thick diagonal strokes); each skeleton component becomes its longest geodesic path (two
   Dijkstra sweeps), which ignores side spurs such as a letter crossing the stroke.
4. **Linking.**  Path ends are trimmed by 5 px and by 1.5 mm where they hook aside (a skeleton
   tends to hook onto a touching stroke).  Starting from the longest path, paths whose ends lie
   within ``max_gap_mm`` and continue its direction (within 45-60 degrees) are joined by cubic
   Hermite bridges: gaps in the stroke, dashes, labels written across it and crossings with
   other curves are bridged.  When the curve's colour is known (sidecar ``curves``), every
   piece of 3 mm and more is that curve, so pieces are joined across up to 4 x ``max_gap_mm``
   if they continue its direction closely (within 37 degrees).
5. **Choice.**  The candidates are the joined chains with at least ``min_length_mm`` of traced
   stroke.  One candidate is the curve.  With several, ``curve=K`` picks the K-th (longest
   first) when the sidecar gives no colours; otherwise ``InputError`` lists them (length and
   extent in mm).  So a black palate drawn beside a black tongue is reported, not guessed.
6. **Sub-pixel centre line.**  Along the path the stroke's weight profile across its normal
   gives the centroid of the ink (a text label or another stroke crossing makes the profile too
   heavy, an occlusion too light: those samples are dropped); a smoothing spline through the
   centroids bridges the dropped parts and the bridges, and each end is continued along a
   quadratic to where the stroke really ends (skeletons stop short; the last dash may be a
   separate piece).
7. **mm, order, spacing.**  Pixels -> mm through the calibration; the end furthest along the
   sidecar's ``tip_direction`` (default anterior, +x) is the tip and comes last; the polyline
   is resampled at ``spacing_mm``.

Published-style figures (:func:`digitize_all`; :func:`digitize` goes this way for every image
whose calibration does not give curve colours or a plot area):

* **Axes.**  The frame is the set of long, unbroken straight dark lines near 0 and 90 degrees
  (Hough transform, refined by a line fit); ink outside it and near its spines -- ticks, tick
  labels, axis labels, title, caption -- is dropped, and so are closed rectangles inside it
  (legend boxes; grid lines that span the plot do not make boxes).
* **Inks.**  The peaks of the hue of the ink direction (about the paper colour, so tinted
  paper does not matter) that form long strokes are the colours; a "colour" lying only
  where two inks touch is their mixture and is dropped.  Black ink is traced above 30 % of
  its darkest level (light-grey palate, grid and legend frames stay out) and split into
  unbroken and broken (dashed, dotted) strokes, each skeleton cut at its junctions, next to
  the unbroken strokes and at corners where one line style turns into another; the pieces
  are joined by a matching of their ends over the whole figure (cheapest continuation first,
  each end once, never two styles), so at a crossing each curve goes straight through.  The
  centre line of a black curve keeps to the ink of its own stroke (neighbours of the same
  ink beyond a gap of paper are cut off each profile).
* **Choice.**  Every chain of ``min_length_mm`` or more of one ink is a curve, traced as in
  steps 6-7, with its line style read from the on/off pattern of its ink.  :func:`digitize`
  selects by ``color``, ``style`` and ``curve``, else takes the only or the dominant one
  (>= 3 x the next by traced length), else lists the candidates.
* **Calibration.**  Explicit, else the sidecar, else the labelled axis ticks
  (:func:`data_synthetic.calibration.calibration_from_ticks`).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jtongue import InputError

from .axes import AxesFrame, _paper_colour, calibration_from_ticks, find_axes_frame
from .calibration import Calibration, resolve_calibration, sidecar_path
from .outlines import arc_length, resample_polyline

#: Colour that text, frames and tick labels are assumed to have (a reference direction).
BLACK = (0.0, 0.0, 0.0)

#: Line styles told apart by :func:`digitize_all` (``Trace.style``).
LINE_STYLES = ("solid", "dashed", "dotted", "dashdot")


@dataclass(frozen=True)
class Trace:
    """A digitised curve and how it was found.

    Attributes
    ----------
    points_mm : (N, 2) array
        The curve, root -> tip, resampled at the requested spacing (mm).
    points_px : (M, 2) array
        The sub-pixel centre line, ``[col, row]``, root -> tip, before resampling.
    curve : int or None
        The curve index that was selected (sidecar index or candidate number).
    color : str
        The ink colour that was traced.
    n_paths : int
        Number of skeleton paths joined into the curve.
    gaps_mm : tuple of float
        Lengths of the bridged gaps, mm.
    candidates : tuple of str
        Description of every candidate curve that was found.
    calibration : Calibration
    style : str
        Line style read from the stroke's on/off pattern (``solid``, ``dashed``, ``dotted``,
        ``dashdot``; empty when not classified).
    length_mm : float
        Arc length of the digitised curve, mm.
    """

    points_mm: np.ndarray
    points_px: np.ndarray
    curve: int | None
    color: str
    n_paths: int
    gaps_mm: tuple[float, ...]
    candidates: tuple[str, ...]
    calibration: Calibration
    style: str = ""
    length_mm: float = 0.0


# ---------------------------------------------------------------------------- image input
def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image as float RGB in [0, 1], (H, W, 3); transparency is composited on white."""
    import imageio.v3 as iio

    path = Path(path)
    if not path.is_file():
        raise InputError(f"image {path} does not exist or is not a file")
    try:
        with warnings.catch_warnings():  # imageio's plugin probing warns about legacy plugins
            warnings.simplefilter("ignore", DeprecationWarning)
            img = np.asarray(iio.imread(path))
    except Exception as exc:  # imageio raises many types for undecodable files
        raise InputError(f"cannot read image {path}: {exc}") from exc
    if img.size == 0 or img.ndim not in (2, 3) or min(img.shape[:2]) < 8:
        raise InputError(f"image {path} is empty or not a single 2-D image (shape {img.shape})")
    if img.dtype == bool:
        img = img.astype(np.float64)
    elif np.issubdtype(img.dtype, np.integer):
        img = img.astype(np.float64) / np.iinfo(img.dtype).max
    else:
        img = img.astype(np.float64)
        if np.nanmax(img) > 1.0:
            img = img / 255.0
    if not np.all(np.isfinite(img)):
        raise InputError(f"image {path} contains non-finite values")
    if img.ndim == 2:
        img = img[..., None]
    channels = img.shape[2]
    if channels in (2, 4):  # grey+alpha / RGBA: composite over white paper
        alpha = img[..., -1:]
        img = img[..., :-1] * alpha + (1.0 - alpha)
        channels -= 1
    if channels == 1:
        img = np.repeat(img, 3, axis=2)
    elif channels != 3:
        raise InputError(f"image {path} has {img.shape[2]} channels; expected 1-4")
    return np.clip(img, 0.0, 1.0)


def _hex_to_rgb(color: Any, where: str) -> np.ndarray:
    import matplotlib.colors as mcolors

    try:
        return np.asarray(mcolors.to_rgb(color), dtype=np.float64)
    except (ValueError, TypeError) as exc:
        raise InputError(f"{where}: {color!r} is not a colour") from exc


# ---------------------------------------------------------------------------- ink weights
def ink_weight(rgb: np.ndarray, target: np.ndarray, others: list[np.ndarray]) -> np.ndarray:
    """Per-pixel weight of the ``target`` ink (see the module docstring, step 1).

    Parameters
    ----------
    rgb : (H, W, 3) float array in [0, 1]
    target : (3,) RGB of the curve
    others : list of (3,) RGB
        Other inks of the image (other curves, text); a pixel whose ink direction is closer to
        one of them than to ``target`` gets weight 0.

    Returns
    -------
    (H, W) float array, 0 (paper) .. ~1 (pure target ink)
    """
    paper = np.median(rgb[::4, ::4].reshape(-1, 3), axis=0)
    if paper.mean() < 0.5:
        raise InputError("the image background is dark; expected a dark curve on light paper")
    t = paper - target
    if np.linalg.norm(t) < 0.15:
        raise InputError(f"the curve colour {target.round(3).tolist()} is too close to the paper "
                         f"colour {paper.round(3).tolist()} to be traced")
    a = paper.astype(np.float32) - rgb.astype(np.float32)
    sq = np.einsum("ijk,ijk->ij", a, a)
    weight = np.zeros(rgb.shape[:2])
    ink = sq > 0.05**2
    if not ink.any():
        return weight
    av = a[ink].astype(np.float64)
    norm_ink = np.sqrt(sq[ink].astype(np.float64))
    alpha = av @ t / (t @ t)
    unit_t = t / np.linalg.norm(t)
    refs = []
    for c in others:
        r = paper - c
        if np.linalg.norm(r) > 1e-6:
            u = r / np.linalg.norm(r)
            if u @ unit_t < np.cos(np.radians(5.0)):  # same direction as the target: no help
                refs.append(u)
    cos_t = (av @ unit_t) / norm_ink
    keep = cos_t > np.cos(np.radians(35.0))
    if refs:
        cos_o = (av @ np.array(refs).T) / norm_ink[:, None]
        keep &= cos_t >= cos_o.max(axis=1)
    weight[ink] = np.where(keep, np.clip(alpha, 0.0, 1.5), 0.0)
    return weight


# ---------------------------------------------------------------------------- mask
def _plot_area_mask(shape: tuple[int, int], corners: np.ndarray, margin_px: float) -> np.ndarray:
    """Pixels inside the plot-area polygon and at least ``margin_px`` from its edges."""
    from matplotlib.path import Path as MplPath
    from scipy import ndimage

    rows = np.arange(shape[0], dtype=np.float32)[:, None]
    cols = np.arange(shape[1], dtype=np.float32)[None, :]
    edges = np.roll(corners, -1, axis=0) - corners
    cross = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    if np.all(cross > 0) or np.all(cross < 0):
        # Convex: intersection of half-planes, each shrunk by the margin (fast).
        sign = 1.0 if cross[0] > 0 else -1.0
        mask = np.ones(shape, bool)
        for p, e in zip(corners, edges, strict=True):
            n = sign * np.array([-e[1], e[0]]) / np.linalg.norm(e)  # inward normal
            mask &= (cols - p[0]) * n[0] + (rows - p[1]) * n[1] >= margin_px
        return mask
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]]
    inside = MplPath(corners).contains_points(np.column_stack([cc.ravel(), rr.ravel()]))
    mask = inside.reshape(shape)
    return ndimage.binary_erosion(mask, iterations=int(np.ceil(margin_px))) if margin_px else mask


def _remove_straight_lines(mask: np.ndarray) -> np.ndarray:
    """Remove long horizontal and vertical runs (axis frames, grid lines)."""
    from scipy import ndimage

    length = max(50, min(mask.shape) // 4)
    lines = ndimage.binary_opening(mask, structure=np.ones((1, length), bool))
    lines |= ndimage.binary_opening(mask, structure=np.ones((length, 1), bool))
    if lines.any():
        mask = mask & ~ndimage.binary_dilation(lines, iterations=2)
    return mask


def ink_mask(weight: np.ndarray, *, plot_area: np.ndarray | None = None,
             floor: float = 0.0, region: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Binary mask of the strokes of ``weight`` (step 2) and the strong-ink level used.

    ``region`` (a boolean mask: the found plot area less legend boxes) replaces ``plot_area``.
    """
    from scipy import ndimage

    if plot_area is not None:
        weight = np.where(_plot_area_mask(weight.shape, plot_area, 3), weight, 0.0)
    if region is not None:
        weight = np.where(region, weight, 0.0)
    values = weight[weight > 0.1]
    if values.size < 20:
        raise InputError("no curve found: the image has no ink of the curve's colour")
    strong = float(np.percentile(values, 99.0))
    high = float(np.clip(0.6 * strong, 0.2, 0.75))
    high = max(high, floor + 0.15)
    low = max(0.5 * high, floor + 0.05)
    # Hysteresis on the grown mask: the dots and dashes of broken line styles are joined
    # first (dilation by 2 px), then a joined stroke is kept if any pixel is strong ink.
    mask = _grow(weight > low, radius=2)
    if plot_area is None and region is None:
        mask = _remove_straight_lines(mask)
    labels, _ = ndimage.label(mask, structure=np.ones((3, 3), bool))
    seeded = np.zeros(labels.max() + 1, bool)
    seeded[np.unique(labels[mask & (weight > high)])] = True
    sizes = np.bincount(labels.ravel())
    seeded &= sizes >= 10  # specks of noise
    seeded[0] = False
    mask = seeded[labels]
    if not mask.any():
        raise InputError("no curve found: no stroke is dark enough")
    return mask, strong


def _grow(mask: np.ndarray, radius: int) -> np.ndarray:
    """Binary dilation with a disk, computed on the bounding box of the ink only.

    A dilation, not a closing: a closing cannot join the dots of a thin dotted line (the gap
    between two dots is never as tall as the closing disk).  The skeleton of the grown stroke
    is still its centre line.
    """
    from scipy import ndimage
    from skimage.morphology import disk

    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        return mask
    pad = 2 * radius + 1
    r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, mask.shape[0])
    c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, mask.shape[1])
    out = mask.copy()
    out[r0:r1, c0:c1] |= ndimage.binary_dilation(mask[r0:r1, c0:c1], structure=disk(radius))
    return out


# ---------------------------------------------------------------------------- paths
def _skeleton_paths(mask: np.ndarray, min_px: int, split_junctions: bool = False,
                    cut: np.ndarray | None = None) -> list[np.ndarray]:
    """Longest geodesic path of every skeleton component with >= ``min_px`` pixels.

    With ``split_junctions`` the skeleton is first cut at its junctions (pixels with three or
    more neighbours, and 2 px around them): strokes of one ink that cross become separate
    branches, which the linking joins again by direction.  Skeleton pixels in ``cut`` (a
    boolean image) are removed too.
    """
    from scipy import ndimage, sparse
    from scipy.sparse import csgraph
    from skimage.morphology import skeletonize

    rows, cols = np.nonzero(mask)
    r0, r1 = max(rows.min() - 1, 0), min(rows.max() + 2, mask.shape[0])
    c0, c1 = max(cols.min() - 1, 0), min(cols.max() + 2, mask.shape[1])
    # Lee's thinning keeps the ends of thick diagonal strokes (Zhang-Suen eats them away).
    sub = mask[r0:r1, c0:c1]
    if split_junctions:
        from skimage.morphology import remove_small_holes

        # A pinhole between two grown dashes would leave a loop, i.e. two false junctions.
        sub = remove_small_holes(sub, max_size=40)
    skel = skeletonize(sub, method="lee") > 0
    if split_junctions:
        skel = _prune_spurs(skel, 8)
        junction = skel & (_crossings(skel) >= 3)
        if junction.any():
            skel &= ~ndimage.binary_dilation(junction, structure=np.ones((5, 5), bool))
    if cut is not None:
        skel &= ~cut[r0:r1, c0:c1]
    labels, n = ndimage.label(skel, structure=np.ones((3, 3), bool))
    if n == 0:
        return []
    sizes = np.bincount(labels.ravel())
    good = np.nonzero(sizes >= min_px)[0]
    good = good[good > 0]
    keep = np.isin(labels, good)
    pr, pc = np.nonzero(keep)
    index = -np.ones(skel.shape, dtype=np.int64)
    index[pr, pc] = np.arange(len(pr))
    lab = labels[pr, pc]
    # 8-neighbour graph of the skeleton pixels (each undirected edge once).
    src, dst, wts = [], [], []
    h, w = skel.shape
    for dr, dc in ((0, 1), (1, -1), (1, 0), (1, 1)):
        rr, cc = pr + dr, pc + dc
        ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        nb = np.full(len(pr), -1)
        nb[ok] = index[rr[ok], cc[ok]]
        hit = nb >= 0
        src.append(np.nonzero(hit)[0])
        dst.append(nb[hit])
        wts.append(np.full(hit.sum(), np.hypot(dr, dc)))
    n_nodes = len(pr)
    graph = sparse.coo_matrix((np.concatenate(wts), (np.concatenate(src), np.concatenate(dst))),
                              shape=(n_nodes, n_nodes)).tocsr()
    # One source per component -> farthest node -> farthest from that: the diameter path.
    first = np.unique(lab, return_index=True)[1]
    d1 = csgraph.dijkstra(graph, directed=False, indices=first, min_only=True)
    far = _argmax_per_label(d1, lab)
    d2, pred, _ = csgraph.dijkstra(graph, directed=False, indices=far, min_only=True,
                                   return_predecessors=True)
    ends = _argmax_per_label(d2, lab)
    paths = []
    for end in ends:
        chain = [end]
        while pred[chain[-1]] >= 0:
            chain.append(pred[chain[-1]])
        chain = np.array(chain)
        paths.append(np.column_stack([pc[chain] + c0, pr[chain] + r0]).astype(np.float64))
    return paths


def _crossings(skel: np.ndarray) -> np.ndarray:
    """Number of branches leaving each pixel: 0 -> 1 steps around its 8 neighbours.

    Unlike the neighbour count, this is 2 on the staircase steps of a thin diagonal line and
    3 or more only where branches really meet.
    """
    p = np.pad(skel, 1).astype(np.int8)
    h, w = skel.shape
    ring = [(0, 1), (0, 2), (1, 2), (2, 2), (2, 1), (2, 0), (1, 0), (0, 0)]  # clockwise
    nb = [p[r:r + h, c:c + w] for r, c in ring]
    out = np.zeros(skel.shape, np.int8)
    for i in range(8):
        out += (nb[i] == 0) & (nb[(i + 1) % 8] == 1)
    return np.where(skel, out, 0)


def _prune_spurs(skel: np.ndarray, max_px: int) -> np.ndarray:
    """Remove side branches of up to ``max_px`` pixels that end freely.

    The grown mask of a dashed line is knobbly, and each knob leaves a short spur on the
    skeleton; cutting the skeleton at every junction would cut such a line into crumbs.
    """
    from scipy import ndimage

    branches_at = _crossings(skel)
    junction = skel & (branches_at >= 3)
    if not junction.any():
        return skel
    branches = skel & ~ndimage.binary_dilation(junction, structure=np.ones((3, 3), bool))
    labels, n = ndimage.label(branches, structure=np.ones((3, 3), bool))
    if n == 0:
        return skel
    size = np.bincount(labels.ravel(), minlength=n + 1)
    free = np.zeros(n + 1, bool)
    free[np.unique(labels[skel & (branches_at <= 1)])] = True  # holds a free end
    spur = free & (size <= max_px)
    spur[0] = False
    return skel & ~spur[labels]


def _argmax_per_label(values: np.ndarray, labels: np.ndarray) -> np.ndarray:
    v = np.where(np.isfinite(values), values, -1.0)
    order = np.lexsort((v, labels))
    last = np.r_[np.nonzero(np.diff(labels[order]))[0], len(order) - 1]
    return order[last]


def _end_tangent(path: np.ndarray, at_tail: bool, k: int = 16) -> np.ndarray:
    """Unit vector pointing out of the path at its tail (last point) or head (first point)."""
    k = int(min(k, max(len(path) - 1, 1)))
    if at_tail:
        v = path[-1] - path[-1 - k]
    else:
        v = path[0] - path[k]
    n = math.hypot(v[0], v[1])
    return v / n if n > 0 else v


def _hermite(p0, t0, p1, t1, step: float = 1.0) -> np.ndarray:
    """Points strictly between p0 and p1 on a cubic Hermite curve with unit tangents t0, t1."""
    d = float(np.linalg.norm(p1 - p0))
    n = int(d // step)
    if n < 1:
        return np.empty((0, 2))
    s = np.linspace(0, 1, n + 2)[1:-1, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * p0 + h10 * d * t0 + h01 * p1 + h11 * d * t1


@dataclass
class _Chain:
    points: np.ndarray
    is_data: np.ndarray  # False on the bridged (interpolated) points
    n_paths: int
    gaps: list
    style: str | None = None  # line style of the piece when it can be read (one-ink figures)

    @property
    def length(self) -> float:
        """Arc length, px, bridges included."""
        return arc_length(self.points)

    @property
    def data_length(self) -> float:
        """Arc length, px, of the traced pieces only (bridges left out)."""
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        return float(seg[self.is_data[1:] & self.is_data[:-1]].sum())


def _best_link(chain: np.ndarray, at_tail: bool, paths: list[np.ndarray], used: set[int],
               max_gap: float, lengths: list[float], full_px: float = 40.0,
               strict_beyond: float = np.inf, styles: list | None = None,
               style: str | None = None):
    """The best continuation of ``chain`` at one end: (score, index, at its tail, gap px).

    A candidate must continue the chain's direction (its own end direction within 60 degrees,
    the gap within 45 degrees of the chain's end direction; for gaps longer than
    ``strict_beyond``, 37 degrees for both).  The score grows with the gap and the turning, and
    favours substantial pieces over crumbs: a piece shorter than ``full_px`` scores worse by
    ``sqrt(full_px / length)``.
    """
    end = chain[-1] if at_tail else chain[0]
    t = _end_tangent(chain, at_tail)
    best = None
    for i, p in enumerate(paths):
        if i in used:
            continue
        if style is not None and styles is not None and styles[i] not in (None, style):
            continue  # a dashed piece does not continue a dotted curve
        weight = np.sqrt(full_px / min(max(lengths[i], 1.0), full_px))
        for p_tail in (False, True):
            q = p[-1] if p_tail else p[0]
            v = q - end
            d = float(np.linalg.norm(v))
            if d > max_gap:
                continue
            tq = _end_tangent(p, p_tail)  # points out of p at q
            cont = float(-tq @ t)  # p continues the chain's direction
            along = float(v @ t) / d if d > 0 else 1.0
            if cont < 0.5 or (d > 3.0 and along < 0.7):
                continue
            if d > strict_beyond and (cont < 0.8 or along < 0.8):
                continue
            score = (d + 4.0) * (3.0 - cont - along) * weight
            if best is None or score < best[0]:
                best = (score, i, p_tail, d)
    return best


def _trim(path: np.ndarray, trim_px: float) -> np.ndarray:
    """Drop ``trim_px`` of arc length at both ends (skeleton ends hook into blobs)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if s[-1] <= 4.0 * trim_px:
        return path
    return path[(s >= trim_px) & (s <= s[-1] - trim_px)]


def _link_chains(pieces: list[_Chain], max_gap_px: float,
                 strict_beyond: float = np.inf) -> list[_Chain]:
    """Join chains end-to-end (step 4), longest first; bridges are cubic Hermite curves."""
    usable = sorted(pieces, key=lambda c: -c.data_length)
    styles = [c.style for c in usable]
    ends = [c.points for c in usable]
    lengths = [c.data_length for c in usable]
    used: set[int] = set()
    chains = []
    for seed in range(len(usable)):
        if seed in used:
            continue
        used.add(seed)
        pts, data = usable[seed].points, usable[seed].is_data
        n_paths, gaps = usable[seed].n_paths, list(usable[seed].gaps)
        style = usable[seed].style
        for at_tail in (True, False):
            while True:
                best = _best_link(pts, at_tail, ends, used, max_gap_px, lengths,
                                  strict_beyond=strict_beyond, styles=styles, style=style)
                if best is None:
                    break
                _, i, p_tail, d = best
                used.add(i)
                style = style or usable[i].style
                p, pd = usable[i].points, usable[i].is_data
                # orient p so that it continues away from the chain end
                if (at_tail and p_tail) or (not at_tail and not p_tail):
                    p, pd = p[::-1], pd[::-1]
                if at_tail:
                    bridge = _hermite(pts[-1], _end_tangent(pts, True), p[0],
                                      -_end_tangent(p, False))
                    pts = np.concatenate([pts, bridge, p])
                    data = np.concatenate([data, np.zeros(len(bridge), bool), pd])
                else:
                    bridge = _hermite(p[-1], _end_tangent(p, True), pts[0],
                                      -_end_tangent(pts, False))
                    pts = np.concatenate([p, bridge, pts])
                    data = np.concatenate([pd, np.zeros(len(bridge), bool), data])
                n_paths += usable[i].n_paths
                gaps += [d, *usable[i].gaps]
        chains.append(_Chain(pts, data, n_paths, gaps, style))
    return chains


def _match_chains(pieces: list[_Chain], max_gap_px: float, strict_beyond: float = np.inf,
                  full_px: float = 40.0) -> list[_Chain]:
    """Join chains end-to-end by a matching of their ends over the whole image.

    Curves of one ink that cross or run together leave junctions where several piece ends
    meet.  :func:`_link_chains` grows one chain at a time, so the first chain takes the branch
    it likes best even when that branch continues another chain more smoothly.  Here every
    admissible pair of ends (the tests of :func:`_best_link`, applied from both sides) is
    scored by gap and turning, and the pairs are accepted cheapest first, each end at most
    once, never closing a loop and never joining two line styles: at a crossing the branches
    pair up by the smallest turning, so each curve goes straight through.
    """
    from scipy.spatial import cKDTree

    n = len(pieces)
    if n < 2:
        return [_Chain(c.points, c.is_data, c.n_paths, list(c.gaps), c.style) for c in pieces]
    # End k = 2 * piece + (1 at the tail, 0 at the head).
    pos = np.array([c.points[-1] if e else c.points[0] for c in pieces for e in (0, 1)])
    out = np.array([_end_tangent(c.points, bool(e)) for c in pieces for e in (0, 1)])
    length = np.repeat([c.data_length for c in pieces], 2)
    weight = np.sqrt(full_px / np.clip(length, 1.0, full_px))
    pairs = np.array(sorted(cKDTree(pos).query_pairs(max_gap_px)), dtype=np.int64)
    if len(pairs) == 0:
        return [_Chain(c.points, c.is_data, c.n_paths, list(c.gaps), c.style) for c in pieces]
    a, b = pairs[:, 0], pairs[:, 1]
    keep = a // 2 != b // 2
    a, b = a[keep], b[keep]
    v = pos[b] - pos[a]
    d = np.linalg.norm(v, axis=1)
    u = v / np.maximum(d, 1e-9)[:, None]
    cont = -np.einsum("ij,ij->i", out[a], out[b])
    along = np.minimum(np.einsum("ij,ij->i", u, out[a]), -np.einsum("ij,ij->i", u, out[b]))
    along = np.where(d > 0, along, 1.0)
    ok = (cont >= 0.5) & ((d <= 3.0) | (along >= 0.7))
    ok &= (d <= strict_beyond) | ((cont >= 0.8) & (along >= 0.8))
    score = (d + 4.0) * (3.0 - cont - along) * np.maximum(weight[a], weight[b])
    a, b, d, score = a[ok], b[ok], d[ok], score[ok]
    parent = list(range(n))
    style = [c.style for c in pieces]

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    partner = -np.ones(2 * n, dtype=np.int64)
    gap_at = np.zeros(2 * n)
    for k in np.argsort(score, kind="stable"):
        ea, eb = int(a[k]), int(b[k])
        if partner[ea] >= 0 or partner[eb] >= 0:
            continue
        ra, rb = root(ea // 2), root(eb // 2)
        if ra == rb:
            continue  # a loop
        if style[ra] is not None and style[rb] is not None and style[ra] != style[rb]:
            continue  # a dashed piece does not continue a dotted curve
        partner[ea], partner[eb] = eb, ea
        gap_at[ea] = gap_at[eb] = d[k]
        parent[rb] = ra
        style[ra] = style[ra] or style[rb]
    chains, done = [], np.zeros(n, bool)
    for start in range(n):
        if done[start] or (partner[2 * start] >= 0 and partner[2 * start + 1] >= 0):
            continue  # walk from a piece with a free end (no loops were made)
        # Leave by the linked end (or the tail of a lone piece).
        piece, enter = start, 0 if partner[2 * start] < 0 else 1
        pts, data, n_paths, gaps = None, None, 0, []
        while True:
            c = pieces[piece]
            done[piece] = True
            p, pd = (c.points, c.is_data) if enter == 0 else (c.points[::-1], c.is_data[::-1])
            if pts is None:
                pts, data = p, pd
            else:
                bridge = _hermite(pts[-1], _end_tangent(pts, True), p[0], -_end_tangent(p, False))
                pts = np.concatenate([pts, bridge, p])
                data = np.concatenate([data, np.zeros(len(bridge), bool), pd])
            n_paths += c.n_paths
            gaps += list(c.gaps)
            leave = 2 * piece + (1 - enter)  # the other end of this piece
            nxt = int(partner[leave])
            if nxt < 0:
                break
            gaps.append(float(gap_at[leave]))
            piece, enter = nxt // 2, nxt % 2
        chains.append(_Chain(pts, data, n_paths, gaps, style[root(start)]))
    return chains


def _cut_hooks(path: np.ndarray, px_per_mm: float) -> np.ndarray:
    """Cut the last 1.5 mm of an end that leaves the direction of the 2 mm before it.

    Where two strokes touch (a crossing, a bundle of curves), a skeleton path tends to end in
    a hook onto the other stroke; a hook would send the linking the wrong way.
    """
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    cut, ref_len = 1.5 * px_per_mm, 2.0 * px_per_mm
    if s[-1] < 4.0 * (cut + ref_len):
        return path
    keep = np.ones(len(path), bool)
    for dist in (s, s[-1] - s):  # arc distance from the head, from the tail
        inner = path[np.argmin(np.abs(dist - (cut + ref_len)))]
        joint = path[np.argmin(np.abs(dist - cut))]
        ref = (joint - inner) / max(np.linalg.norm(joint - inner), 1e-9)
        end = dist < cut
        rel = path[end] - joint
        off = np.abs(rel[:, 0] * ref[1] - rel[:, 1] * ref[0])  # distance from the ref line
        if off.size and off.max() > 0.25 * px_per_mm:
            keep &= ~end
    return path[keep]


def _split_corners(path: np.ndarray, px_per_mm: float, style_of, min_turn_deg: float = 12.0,
                   max_turn_deg: float = 30.0, side_mm: float = 8.0) -> list[np.ndarray]:
    """Cut a skeleton path at corners where one line style turns into another.

    Where a curve crosses another of the same ink at a shallow angle next to a third one
    (which hides the other two branches), the skeleton runs from one stroke into the other
    without a junction.  The curves are smooth: tongue outlines turn by at most about 11
    degrees between the chords 0.4-1.5 mm before and after a point, measured here on the path
    smoothed over 0.3 mm.  A path is cut at a turn above ``max_turn_deg``, and at a turn above
    ``min_turn_deg`` when the ``side_mm`` before and after it read as two line styles
    (``style_of(points)``).  The pieces are matched again by direction and style.
    """
    from scipy import ndimage

    near, far = 0.4 * px_per_mm, 1.5 * px_per_mm
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if s[-1] < 4.0 * far:
        return [path]
    p = ndimage.gaussian_filter1d(path, 0.3 * px_per_mm, axis=0, mode="nearest")
    last = len(path) - 1
    b1, b0 = np.searchsorted(s, s - far), np.searchsorted(s, s - near)
    f0 = np.minimum(np.searchsorted(s, s + near), last)
    f1 = np.minimum(np.searchsorted(s, s + far), last)
    u, v = p[b0] - p[b1], p[f1] - p[f0]
    cos = np.einsum("ij,ij->i", u, v) / np.maximum(
        np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-9)
    turn = np.where((s >= far) & (s <= s[-1] - far),
                    np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))), 0.0)
    side = side_mm * px_per_mm
    cuts = []
    peaks = np.flatnonzero((turn[1:-1] >= turn[:-2]) & (turn[1:-1] > turn[2:])
                           & (turn[1:-1] > min_turn_deg)) + 1
    for c in peaks[np.argsort(-turn[peaks])]:
        if any(abs(s[c] - s[k]) < side for k in cuts):
            continue  # one corner per stretch
        if turn[c] > max_turn_deg:
            cuts.append(int(c))
            continue
        if s[c] < 0.6 * side or s[-1] - s[c] < 0.6 * side:
            continue  # too little of one side to read its style
        before = path[(s >= s[c] - side) & (s <= s[c] - 2.0)]
        after = path[(s >= s[c] + 2.0) & (s <= s[c] + side)]
        if style_of(before) != style_of(after):
            cuts.append(int(c))
    out, start = [], 0
    for c in sorted(cuts):
        lo = int(np.searchsorted(s, s[c] - 2.0))
        out.append(path[start:max(lo, start + 1)])
        start = int(np.searchsorted(s, s[c] + 2.0))
    out.append(path[start:])
    return [q for q in out if len(q) >= 2]


def _pieces(paths: list[np.ndarray], min_px: float, px_per_mm: float,
            trim_px: float = 5.0) -> list[_Chain]:
    """Skeleton paths as one-piece chains: paths shorter than ``min_px`` are noise; both ends
    are trimmed by ``trim_px`` and hooked ends are cut (:func:`_cut_hooks`)."""
    cut = [_cut_hooks(_trim(p, trim_px), px_per_mm) for p in paths if arc_length(p) >= min_px]
    return [_Chain(p, np.ones(len(p), bool), 1, []) for p in cut if len(p) >= 2]


# ---------------------------------------------------------------------------- centre line
def _smooth_spline(points: np.ndarray, valid: np.ndarray, lam: float) -> np.ndarray:
    """Smoothing spline through the valid points, at the arc positions between the first and
    the last valid point (points beyond them are dropped)."""
    from scipy.interpolate import make_smoothing_spline

    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    sv = s[valid]
    keep = np.r_[True, np.diff(sv) > 1e-6]
    sv, pv = sv[keep], points[valid][keep]
    if len(sv) < 5:
        return points
    # Only the span between the first and the last valid sample: beyond it there is no
    # evidence (the end continuation takes over from there).
    inside = (s >= sv[0]) & (s <= sv[-1])
    out = np.empty((int(inside.sum()), 2))
    for k in range(2):
        out[:, k] = make_smoothing_spline(sv, pv[:, k], lam=lam)(s[inside])
    return out


def _own_run(prof: np.ndarray, offsets: np.ndarray, reach: float = 2.0) -> np.ndarray:
    """Each profile (rows of ``prof``) cut to the run of ink around its own stroke.

    The run is the unbroken stretch of positive weight around the strongest sample within
    ``reach`` px of the centre; ink beyond a zero -- a neighbouring stroke of the same ink --
    is set to 0, so it pulls neither the centroid nor the mass.  A profile without ink near the
    centre becomes all 0.
    """
    pos = prof > 0
    near = np.abs(offsets) <= reach
    cols = np.nonzero(near)[0]
    peak = cols[np.argmax(prof[:, near], axis=1)]
    rows = np.arange(len(prof))
    segment = np.cumsum(~pos, axis=1)  # constant along each run of positive samples
    own = pos & (segment == segment[rows, peak][:, None]) & pos[rows, peak][:, None]
    return np.where(own, prof, 0.0)


def _centre_line(path: np.ndarray, is_data: np.ndarray, weight: np.ndarray,
                 half_width: float, strong: float, px_per_mm: float,
                 isolate: bool = False) -> np.ndarray:
    """Sub-pixel centre line of the stroke along ``path`` (step 6).

    With ``isolate`` (curves of one ink, which run close together), each profile keeps only
    the run of ink around its own stroke (:func:`_own_run`), and a profile whose run is much
    wider than the stroke (another stroke touching or crossing it) is dropped.
    """
    from scipy import ndimage

    path = resample_polyline(path, 1.0) if len(path) > 2 else path
    is_data = np.interp(np.linspace(0, 1, len(path)), np.linspace(0, 1, len(is_data)),
                        is_data.astype(float)) > 0.5
    p = ndimage.gaussian_filter1d(path, 2.0, axis=0, mode="nearest")
    tangent = np.gradient(p, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    offsets = np.arange(-half_width, half_width + 1e-9, 0.5)
    q = p[:, None, :] + offsets[None, :, None] * normal[:, None, :]
    prof = ndimage.map_coordinates(weight, [q[..., 1].ravel(), q[..., 0].ravel()], order=1,
                                   mode="constant", cval=0.0).reshape(q.shape[:2])
    prof = np.clip(prof - 0.1 * strong, 0.0, None)
    if isolate:
        prof = _own_run(prof, offsets)
    mass = prof.sum(axis=1)
    typical = np.median(mass[is_data]) if is_data.any() else np.median(mass)
    valid = is_data & (mass > 0.5 * typical) & (mass < 1.6 * typical)
    if isolate:
        run = (prof > 0).sum(axis=1).astype(float)
        valid &= run < 1.4 * np.median(run[valid]) + 1.0 if valid.any() else False
    offset = (prof * offsets).sum(axis=1) / np.maximum(mass, 1e-12)
    # A centroid pulled far off centre means a neighbouring blob, not this stroke.
    valid &= np.abs(offset) < 0.6 * half_width
    centre = p + offset[:, None] * normal
    centre[~valid] = p[~valid]
    line = _smooth_spline(centre, valid, lam=3.0)
    return _extend_ends(line, weight, offsets, 0.1 * strong, float(typical), px_per_mm,
                        isolate=isolate)


def _extend_ends(line: np.ndarray, weight: np.ndarray, offsets: np.ndarray, floor: float,
                 typical_mass: float, px_per_mm: float, isolate: bool = False) -> np.ndarray:
    """Follow the stroke beyond both ends of ``line`` to where it really ends.

    Skeletons stop short of a stroke's end and the last dash of a dashed line may be a separate
    piece, so from each end the stroke is tracked in 1 px steps for up to 3 mm: each step is
    re-centred on the ink across the direction of travel (as in :func:`_centre_line`), and the
    direction follows the track.  The track ends where the ink has been weaker than 35 % of the
    stroke's typical profile mass for more than 1.2 mm (the gaps of a dash-dot line are
    shorter); it is cut back to its last inked step.  With ``isolate`` (curves of one ink) the
    profiles keep only their own run of ink (:func:`_own_run`).
    """
    from scipy import ndimage

    level = 0.35 * typical_mass
    reach, max_break = int(3.0 * px_per_mm), 1.2 * px_per_mm
    out = line
    for at_tail in (True, False):
        pts = out if at_tail else out[::-1]
        p = pts[-1].copy()
        d = _end_tangent(pts, True, k=8)
        if not np.linalg.norm(d) > 0.5:
            continue  # no direction to follow
        track, last, gap = [], -1, 0.0
        for _ in range(reach):
            q = p + d
            n = np.array([-d[1], d[0]])
            probe = q[None, :] + offsets[:, None] * n[None, :]
            prof = ndimage.map_coordinates(weight, [probe[:, 1], probe[:, 0]], order=1,
                                           mode="constant", cval=0.0)
            prof = np.clip(prof - floor, 0.0, None)
            if isolate:
                prof = _own_run(prof[None, :], offsets, reach=1.0)[0]
            mass = float(prof.sum())
            if mass >= level:
                q = q + float(np.clip((prof * offsets).sum() / mass, -1.0, 1.0)) * n
                last, gap = len(track), 0.0
            else:
                gap += 1.0
                if gap > max_break:
                    break
            step = (q - p) / max(np.linalg.norm(q - p), 1e-12)
            d = 0.7 * d + 0.3 * step
            d /= np.linalg.norm(d)
            track.append(q)
            p = q
        if last < 0:
            continue
        ext = np.array(track[: last + 1])
        out = np.concatenate([out, ext]) if at_tail else np.concatenate([ext[::-1], out])
    return out


# ---------------------------------------------------------------------------- driver
def _select_color(cal: Calibration, curve: int | None, where: str) -> tuple[str, list, int | None]:
    """(target colour, other inks, sidecar index or None) from the calibration and ``curve``."""
    described = [c for c in cal.curves if "color" in c]
    indices = [c.get("index") for c in described]
    others = [BLACK]
    if len(described) >= 1 and (curve is not None or len(described) == 1):
        if curve is None:
            entry = described[0]
        else:
            matches = [c for c in described if c.get("index") == curve]
            if not matches:
                raise InputError(
                    f"{where}: curve {curve} does not exist; the image's curves are {indices}"
                )
            entry = matches[0]
        target = entry["color"]
        others += [c["color"] for c in described if c is not entry]
        return target, others, entry.get("index")
    if len(described) > 1:
        names = ", ".join(f"{c.get('index')} {c.get('vowel', '')}".strip() for c in described)
        raise InputError(f"{where} holds {len(described)} curves ({names}); pass curve=K "
                         f"(--curve K) to choose one")
    return "#000000", [], None


def _crop_to_plot_area(rgb: np.ndarray, area: np.ndarray | None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The part of the image around the plot area, the [col, row] offset and the moved area."""
    if area is None:
        return rgb, np.zeros(2), None
    h, w = rgb.shape[:2]
    c0, r0 = (max(int(np.floor(v)) - 1, 0) for v in area.min(axis=0))
    c1, r1 = int(np.ceil(area[:, 0].max())) + 2, int(np.ceil(area[:, 1].max())) + 2
    c1, r1 = min(c1, w), min(r1, h)
    if c1 - c0 < 8 or r1 - r0 < 8:
        raise InputError(f"plot_area_px {area.round(1).tolist()} lies outside the image "
                         f"({w} x {h} px)")
    offset = np.array([c0, r0], dtype=np.float64)
    return rgb[r0:r1, c0:c1], offset, area - offset


def _describe(chain: _Chain, cal: Calibration, offset: np.ndarray) -> str:
    mm = cal.px_to_mm(chain.points + offset)
    return (f"{chain.data_length * cal.mm_per_px:.1f} mm long, x {mm[:, 0].min():.1f}.."
            f"{mm[:, 0].max():.1f} mm, y {mm[:, 1].min():.1f}..{mm[:, 1].max():.1f} mm")


def _palate_floor(cal: Calibration, target: np.ndarray, index: int | None) -> float:
    """Weight of the sidecar's grey palate under a black/grey target (0 for colours)."""
    if "palate_color" not in cal.document or index is None:
        return 0.0
    if not np.allclose(target, target.mean()):
        return 0.0  # a coloured curve: direction already rejects grey
    # A grey palate has the direction of black ink; keep its weight below the seed level.
    pal = _hex_to_rgb(cal.document["palate_color"], f"{cal.source}: palate_color")
    t = 1.0 - target
    return float((1.0 - pal) @ t / max(t @ t, 1e-9))


def _candidate_chains(mask: np.ndarray, px_per_mm: float, colour_known: bool,
                      max_gap_mm: float, min_length_mm: float,
                      split_junctions: bool = False, style_of=None,
                      attach_crumbs: bool = False,
                      cut: np.ndarray | None = None) -> list[_Chain]:
    """Steps 3-5: skeleton paths, linked chains, and the candidates, longest first.

    ``style_of(points) -> str`` reads the line style of a piece; pieces of 3 mm and more then
    link only to pieces of the same style (curves of one ink told apart by style), and across
    the long gaps allowed when the colour is known.
    """
    paths = _skeleton_paths(mask, min_px=5, split_junctions=split_junctions, cut=cut)
    if split_junctions and style_of is not None:
        paths = [q for p in paths for q in _split_corners(p, px_per_mm, style_of)]
    pieces = _pieces(paths, max(4.0, 0.4 * px_per_mm), px_per_mm)
    if style_of is not None:
        for c in pieces:
            if c.data_length >= 3.0 * px_per_mm:
                c.style = style_of(c.points)
    gap = (max_gap_mm + 1.25) * px_per_mm  # + the 2 x 5 px trimmed off the path ends
    link = _link_chains if style_of is None else _match_chains
    chains = link(pieces, gap)
    if style_of is not None:
        # Second pass on the joined chains, by style: a chain's style is read again on the
        # whole chain (more dashes, a surer reading), and chains of one style are joined
        # across the long gaps that crossings with other strokes of the same ink leave.
        big = [c for c in chains if c.data_length >= 3.0 * px_per_mm]
        for c in big:
            c.style = style_of(c.points)
        chains = _match_chains(big, 4.0 * gap, strict_beyond=gap)
    elif colour_known and sum(c.data_length >= 3.0 * px_per_mm for c in chains) > 1:
        # The colour names one curve: its pieces of 3 mm and more belong to it even across
        # gaps up to 4 x max_gap_mm (beyond max_gap_mm only if they continue its direction
        # closely); crumbs are left out so that a scrap of a neighbouring stroke cannot turn
        # the chain aside.
        big = [c for c in pieces if c.data_length >= 3.0 * px_per_mm]
        chains = _link_chains(big, 4.0 * gap, strict_beyond=gap)
        if attach_crumbs:
            # Then the crumbs, at the ends of the joined chains only (a short end piece cut
            # off by a crossing stroke of another colour is still part of the curve).
            crumbs = [c for c in pieces if c.data_length < 3.0 * px_per_mm]
            chains = _link_chains(chains + crumbs, gap)
            chains = [c for c in chains if c.data_length >= 3.0 * px_per_mm]
    if not any(c.data_length >= min_length_mm * px_per_mm for c in chains):
        longest = max((c.data_length for c in chains), default=0.0) / px_per_mm
        raise InputError(f"no curve found: the longest stroke is {longest:.1f} mm, shorter "
                         f"than min_length_mm={min_length_mm}")
    candidates = [c for c in chains if c.data_length >= min_length_mm * px_per_mm]
    return sorted(candidates, key=lambda c: -c.data_length)


def _choose(candidates: list[_Chain], descriptions: tuple[str, ...], curve: int | None,
            index: int | None, where: str) -> tuple[_Chain, int | None]:
    """The candidate to trace and its index (see the module docstring, step 5)."""
    if len(candidates) == 1 and (curve is None or index is not None):
        return candidates[0], index
    if curve is None and _dominates([c.data_length for c in candidates]):
        return candidates[0], index
    if index is None and curve is not None:
        if not 1 <= curve <= len(candidates):
            raise InputError(f"{where}: curve {curve} does not exist; found "
                             f"{len(candidates)} candidate curve(s) (1..{len(candidates)})")
        return candidates[curve - 1], int(curve)
    listing = "; ".join(f"{i + 1}: {d}" for i, d in enumerate(descriptions))
    hint = ("pass curve=K (--curve K) to pick one, or crop the image" if index is None else
            "the curve is broken into pieces further apart than max_gap_mm; raise it")
    raise InputError(f"{where}: found {len(candidates)} separate candidate curves "
                     f"({listing}); {hint}")


def _sidecar_mode(image: Any, calibration: Any) -> Calibration | None:
    """The calibration when it describes the image's layout (curve colours or plot area).

    Such an image (one of ours, or one described as carefully) is traced with the sidecar's
    hints; any other image goes through the figure analysis (:func:`digitize_all`).
    """
    if isinstance(image, np.ndarray):
        return None
    if calibration is None and not sidecar_path(image).is_file():
        return None
    cal = resolve_calibration(image, calibration)
    described = any("color" in c for c in cal.curves)
    return cal if described or cal.plot_area_px is not None else None


def _pick(traces: list[Trace], curve: int | None, color: Any, style: str | None,
          where: str) -> Trace:
    """The trace that ``curve`` / ``color`` / ``style`` name, or the dominant one."""
    pool = traces
    if color is not None:
        want = 1.0 - _hex_to_rgb(color, "color")
        if np.linalg.norm(want) < 1e-6:
            pool = [t for t in pool if _is_grey(t.color)]
        else:
            want = want / np.linalg.norm(want)
            pool = [t for t in pool if not _is_grey(t.color) and _angle(t.color, want) < 25.0]
    if style is not None:
        pool = [t for t in pool if t.style == style]
    listing = "; ".join(f"{i + 1}: {d}, {t.style}" for i, (t, d) in
                        enumerate(zip(traces, traces[0].candidates, strict=True)))
    if not pool:
        raise InputError(f"{where}: no curve of colour {color!r} and style {style!r}; the "
                         f"curves found are: {listing}")
    if curve is not None:
        if not 1 <= curve <= len(pool):
            raise InputError(f"{where}: curve {curve} does not exist; found {len(pool)} "
                             f"candidate curve(s) (1..{len(pool)}): {listing}")
        return pool[curve - 1]
    if len(pool) == 1 or _dominates([t.length_mm for t in pool]):
        return pool[0]
    hint = "pass curve=K (--curve K), color= (--color) or style= (--style) to pick one"
    raise InputError(f"{where}: found {len(pool)} separate candidate curves ({listing}); {hint}")


def _is_grey(colour: str) -> bool:
    rgb = _hex_to_rgb(colour, "colour")
    return float(np.ptp(rgb)) < 0.12


def _angle(colour: str, unit: np.ndarray) -> float:
    d = 1.0 - _hex_to_rgb(colour, "colour")
    n = np.linalg.norm(d)
    return 180.0 if n < 1e-6 else float(np.degrees(np.arccos(np.clip(d @ unit / n, -1, 1))))


def trace(image_path: Any, calibration: Any = None, curve: int | None = None, *,
          color: Any = None, style: str | None = None, spacing_mm: float = 0.5,
          max_gap_mm: float = 5.0, min_length_mm: float = 15.0) -> Trace:
    """Digitise one curve of a contour image and report how (see :func:`digitize`)."""
    where = "image array" if isinstance(image_path, np.ndarray) else str(image_path)
    if curve is not None and (isinstance(curve, bool) or not isinstance(curve, int | np.integer)):
        raise InputError(f"curve must be an integer index, got {curve!r}")
    if style is not None and style not in LINE_STYLES:
        raise InputError(f"style must be one of {list(LINE_STYLES)}, got {style!r}")
    for name, value in (("spacing_mm", spacing_mm), ("max_gap_mm", max_gap_mm),
                        ("min_length_mm", min_length_mm)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number of mm, got {value}")
    # An unreadable image is reported before its calibration.
    rgb = None if isinstance(image_path, np.ndarray) else read_image(image_path)
    cal = None if color is not None or style is not None else \
        _sidecar_mode(image_path, calibration)
    if cal is None:
        traces = digitize_all(image_path, calibration, spacing_mm=spacing_mm,
                              max_gap_mm=max_gap_mm, min_length_mm=min_length_mm)
        return _pick(traces, None if curve is None else int(curve), color, style, where)
    cal.check_image(rgb.shape[1], rgb.shape[0], where)
    color, others, index = _select_color(cal, None if curve is None else int(curve), where)
    target = _hex_to_rgb(color, f"{cal.source}: curve colour")
    other_rgb = [_hex_to_rgb(c, f"{cal.source}: curve colour") for c in others]
    rgb, offset, area = _crop_to_plot_area(rgb, cal.plot_area_px)
    weight = ink_weight(rgb, target, other_rgb)
    try:
        mask, strong = ink_mask(weight, plot_area=area, floor=_palate_floor(cal, target, index))
        px_per_mm = 1.0 / cal.mm_per_px
        candidates = _candidate_chains(mask, px_per_mm, index is not None, max_gap_mm,
                                       min_length_mm)
    except ValueError as exc:
        raise InputError(f"{where}: {exc}") from exc
    descriptions = tuple(_describe(c, cal, offset) for c in candidates)
    chosen, chosen_index = _choose(candidates, descriptions, curve, index, where)
    half_width = float(np.clip(2.0 * np.median(_distance_to_ink(mask, chosen.points)) + 2.5,
                               3.0, 8.0))
    line_px = _centre_line(chosen.points, chosen.is_data, weight, half_width, strong,
                           px_per_mm) + offset
    line_mm = cal.px_to_mm(line_px)
    tip = cal.tip_direction / np.linalg.norm(cal.tip_direction)
    if line_mm[0] @ tip > line_mm[-1] @ tip:
        line_mm, line_px = line_mm[::-1], line_px[::-1]
    pts = resample_polyline(line_mm, spacing_mm)
    return Trace(
        points_mm=pts,
        points_px=line_px,
        curve=chosen_index,
        color=str(color),
        n_paths=chosen.n_paths,
        gaps_mm=tuple(round(g * cal.mm_per_px, 3) for g in chosen.gaps),
        candidates=descriptions,
        calibration=cal,
        style=_line_style(weight, line_px - offset),
        length_mm=float(arc_length(pts)),
    )


def _distance_to_ink(mask: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Half stroke width estimate: distance to the paper at the path's pixels."""
    from scipy import ndimage

    r = np.clip(np.round(points[:, 1]).astype(int), 0, mask.shape[0] - 1)
    c = np.clip(np.round(points[:, 0]).astype(int), 0, mask.shape[1] - 1)
    r0, r1 = max(r.min() - 10, 0), min(r.max() + 11, mask.shape[0])
    c0, c1 = max(c.min() - 10, 0), min(c.max() + 11, mask.shape[1])
    edt = ndimage.distance_transform_edt(mask[r0:r1, c0:c1])
    d = edt[r - r0, c - c0]
    return d[d > 0] if np.any(d > 0) else np.array([1.0])


def digitize(image_path: Any, calibration: Any = None, curve: int | None = None,
             *, color: Any = None, style: str | None = None, spacing_mm: float = 0.5,
             max_gap_mm: float = 5.0, min_length_mm: float = 15.0) -> np.ndarray:
    """Digitise a tongue contour from an image, in mm, ordered root -> tip.

    Two ways in.  An image whose calibration describes its layout (the sidecar's curve
    colours or plot area, as our figure-4 images have) is traced with those hints.  Any other
    image -- a published figure with a frame, ticks, labels, a caption and a legend -- goes
    through :func:`digitize_all`, and one of its curves is chosen: the one that ``curve``,
    ``color`` and ``style`` name, else the only one, else the longest when it is at least
    3 x as long as the next; otherwise ``InputError`` lists the candidates (length, colour,
    position, style).

    Parameters
    ----------
    image_path : path or (H, W, 3) array
        PNG / JPEG (or any format imageio reads): dark or coloured curves on light paper.
    calibration : dict, path or Calibration, optional
        Sidecar-style calibration (``mm_per_px``, ``origin_px``, optional ``px_from_mm``,
        ``plot_area_px``, ``tip_direction``, ``curves``; see :mod:`data_synthetic.calibration`)
        or :meth:`Calibration.from_points`.  Default: the sidecar ``NAME.json`` beside the
        image, else the labelled axis ticks.  An explicit calibration replaces the sidecar.
    curve : int, optional
        Which curve: the sidecar curve with this ``index`` (selected by its colour), or
        otherwise the K-th candidate (longest first) among those of ``color`` / ``style``.
    color : colour, optional
        Matplotlib colour of the curve (``"red"``, ``"#0030ff"``, ``"k"``): candidates whose
        ink is within 25 degrees of it (as a direction from white); black picks grey inks.
    style : {"solid", "dashed", "dotted", "dashdot"}, optional
        Line style of the curve.
    spacing_mm : float
        Arc-length step of the result, mm.
    max_gap_mm : float
        Longest gap in the stroke that is bridged, mm.
    min_length_mm : float
        Shortest stroke that counts as a candidate curve, mm.

    Returns
    -------
    (N, 2) float64 array, mm
        The curve from the root end to the tip end (the end furthest along the sidecar's
        ``tip_direction``, by default the anterior end).

    Raises
    ------
    InputError
        Unreadable or empty image, no calibration (or an inconsistent one), no curve, several
        candidate curves and no ``curve``, or a ``curve`` index that does not exist.

    Examples
    --------
    >>> from data_synthetic import dataset_path, digitize
    >>> pts = digitize(dataset_path("clean/IY.png"))
    >>> pts.shape[1]
    2
    """
    return trace(image_path, calibration, curve, color=color, style=style,
                 spacing_mm=spacing_mm, max_gap_mm=max_gap_mm,
                 min_length_mm=min_length_mm).points_mm


# ---------------------------------------------------------------------------- figures
#: A candidate is "the" curve when its traced length is at least this times the next one's.
DOMINANCE = 3.0


def _dominates(lengths: list[float]) -> bool:
    """Whether the first (longest) of ``lengths`` clearly dominates the second."""
    return len(lengths) >= 2 and lengths[0] >= DOMINANCE * lengths[1]


def _image_rgb(image: Any) -> tuple[np.ndarray, str, Path | None]:
    """(float RGB, name for messages, path or None) of an image path or an array."""
    if isinstance(image, np.ndarray):
        img = image
        if img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        if img.ndim != 3 or img.shape[2] not in (3, 4) or min(img.shape[:2]) < 8:
            raise InputError(f"image array must be (H, W, 3) or (H, W, 4), got {image.shape}")
        img = img[..., :3]
        if np.issubdtype(img.dtype, np.integer):
            img = img.astype(np.float64) / np.iinfo(img.dtype).max
        img = np.asarray(img, dtype=np.float64)
        if not np.all(np.isfinite(img)):
            raise InputError("image array contains non-finite values")
        return np.clip(img, 0.0, 1.0), "image array", None
    return read_image(image), str(image), Path(image)


def _legend_boxes(rgb: np.ndarray, paper: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Boolean mask of closed boxes (legends, insets) drawn inside the plot area.

    A legend box is a rectangle of straight, possibly light lines (matplotlib draws it in light
    grey with rounded corners): straight horizontal and vertical runs of any ink are found by
    morphological opening, closed by a small dilation (rounded corners, rotation) and filled.
    """
    from scipy import ndimage

    ink = np.linalg.norm(paper - rgb, axis=2) > 0.08
    ink &= inside
    # 1 px of tolerance across the line for a slightly rotated scan.
    hl = ndimage.binary_opening(ndimage.binary_dilation(ink, np.ones((3, 1), bool)),
                                np.ones((1, 25), bool))
    vl = ndimage.binary_opening(ndimage.binary_dilation(ink, np.ones((1, 3), bool)),
                                np.ones((25, 1), bool))
    # Grid lines run across the whole plot and make boxes too: only shorter lines count.
    rows, cols = np.nonzero(inside)
    span_w, span_h = np.ptp(cols) + 1, np.ptp(rows) + 1
    for lines_mask, axis, span in ((hl, 1, span_w), (vl, 0, span_h)):
        lab, n = ndimage.label(lines_mask)
        for i, sl in enumerate(ndimage.find_objects(lab), start=1):
            if sl is not None and sl[axis].stop - sl[axis].start > 0.6 * span:
                lines_mask[sl][lab[sl] == i] = False
    lines = ndimage.binary_dilation(hl | vl, iterations=4)
    filled = ndimage.binary_fill_holes(lines)
    boxes = filled & ~lines
    labels, n = ndimage.label(boxes)
    if n == 0:
        return np.zeros_like(inside)
    sizes = np.bincount(labels.ravel())
    keep = np.zeros(n + 1, bool)
    for i, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        hh, ww = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        # A box, not the hole of a letter, and a rectangle, not a loop closed by crossing
        # curves: it fills its bounding box.
        keep[i] = sizes[i] >= 400 and min(hh, ww) >= 15 and sizes[i] >= 0.85 * hh * ww
    if not keep.any():
        return np.zeros_like(inside)
    return ndimage.binary_dilation(keep[labels], iterations=6)


def _plot_region(rgb: np.ndarray, frame: AxesFrame | None) -> np.ndarray:
    """Pixels that may hold curves: inside the frame (clear of spines and ticks), not legends."""
    h, w = rgb.shape[:2]
    paper = _paper_colour(rgb)
    if frame is None:
        inside = np.ones((h, w), bool)
        inside[:3], inside[-3:], inside[:, :3], inside[:, -3:] = False, False, False, False
    else:
        inside = _plot_area_mask((h, w), frame.corners_px, frame.spine_px / 2.0 + 3.0)
    return inside & ~_legend_boxes(rgb, paper, inside)


def _ink_colours(rgb: np.ndarray, paper: np.ndarray, region: np.ndarray,
                 min_pixels: int, min_span_px: float) -> list[np.ndarray]:
    """The inks of the curves: black, then every chromatic ink with enough strong pixels.

    Chromatic inks are found as peaks of the hue of the ink direction ``paper - pixel`` (about
    the achromatic direction, which is the paper colour itself); each peak's colour is the
    paper minus the ink vector at the 95th percentile of its strength.
    """
    from scipy import ndimage

    a = (paper - rgb)[region]
    where = np.argwhere(region)
    mag = np.linalg.norm(a, axis=1)
    strong = mag > 0.15 * np.linalg.norm(paper)  # light enough for blurred dots
    a, mag, where = a[strong], mag[strong], where[strong]
    u0 = paper / np.linalg.norm(paper)
    unit = a / mag[:, None]
    cos0 = unit @ u0
    chroma = cos0 < np.cos(np.radians(12.0))
    inks = [np.zeros(3)]
    if chroma.sum() < min_pixels:
        return inks
    e1 = np.cross(u0, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u0, e1)
    uc, ac, wc = unit[chroma], a[chroma], where[chroma]
    hue = np.degrees(np.arctan2(uc @ e2, uc @ e1)) % 360.0
    hist = np.bincount((hue // 2).astype(int) % 180, minlength=180).astype(float)
    hist = (np.roll(hist, 1) + hist + np.roll(hist, -1)) / 3.0
    # Peaks of the hue histogram that are separated from every stronger peak by a valley
    # (below half the smaller peak): one ink spread by blur, JPEG and a tinted paper is one
    # peak, however wide.
    maxima = [i for i in np.argsort(-hist) if hist[i] >= hist[i - 1]
              and hist[i] >= hist[(i + 1) % 180] and hist[i] >= min_pixels / 6.0]
    peaks: list[int] = []
    for i in maxima:
        ok = True
        for j in peaks:
            lo, hi = sorted((i, j))
            arc1, arc2 = hist[lo:hi + 1], np.r_[hist[hi:], hist[:lo + 1]]
            valley = min(arc1.min(), arc2.min()) if hi > lo else hist[i]
            if valley >= 0.5 * min(hist[i], hist[j]):
                ok = False
                break
        if ok:
            peaks.append(int(i))
    if not peaks:
        return inks
    pixels: list[np.ndarray] = []
    centres = np.array(peaks) * 2.0 + 1.0
    dist = np.abs((hue[:, None] - centres[None, :] + 180.0) % 360.0 - 180.0)
    nearest = np.argmin(dist, axis=1)
    for k in range(len(peaks)):
        members = (nearest == k) & (dist[:, k] <= 12.0)
        if members.sum() < min_pixels:
            continue
        # A curve's ink forms a long stroke; the mixed colour where two inks overlap (blue
        # over magenta looks violet) forms only short bits.
        pix = np.zeros(region.shape, bool)
        pix[wc[members, 0], wc[members, 1]] = True
        r0, c0 = wc[members].min(axis=0)
        r1, c1 = wc[members].max(axis=0) + 1
        labels, n = ndimage.label(ndimage.binary_dilation(pix[r0:r1, c0:c1], iterations=2))
        spans = [np.hypot(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start)
                 for sl in ndimage.find_objects(labels) if sl is not None]
        if not spans or max(spans) < min_span_px:
            continue
        direction = ac[members].sum(axis=0)
        direction /= np.linalg.norm(direction)
        strength = float(np.percentile(ac[members] @ direction, 95.0))
        inks.append(np.clip(paper - strength * direction, 0.0, 1.0))
        pixels.append(pix)
    if len(pixels) < 3:
        return inks
    # Where two strokes of different inks touch, their mixture looks like a third ink; its
    # pixels all lie next to those of the other inks, a real stroke's mostly do not.
    keep = [True]
    for k, pix in enumerate(pixels):
        others = np.zeros_like(pix)
        for j, q in enumerate(pixels):
            if j != k:
                others |= q
        near = ndimage.binary_dilation(others, iterations=3)
        keep.append(float(near[pix].mean()) < 0.6)
    return [c for c, k in zip(inks, keep, strict=True) if k]


def _hex(rgb: np.ndarray) -> str:
    return "#" + "".join(f"{int(round(float(v) * 255)):02x}" for v in np.clip(rgb, 0, 1))


def _line_style(weight: np.ndarray, line_px: np.ndarray) -> str:
    """Line style from the on/off pattern of the ink along a centre line.

    The ink along the line (the strongest of three samples across it) is "on" above 45 % of
    its 90th percentile; the on-runs are measured in stroke widths, the width being measured
    across the line at the same level (a blurred dot is about as long as it is wide).  Few or
    short gaps:
    ``solid``; on-runs both short (< 2.2 widths) and long: ``dashdot``; mostly short:
    ``dotted``; else ``dashed``.
    """
    from scipy import ndimage

    line = resample_polyline(line_px, 0.5)
    if len(line) < 20:
        return "solid"
    t = np.gradient(line, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    n = np.column_stack([-t[:, 1], t[:, 0]])
    offsets = np.arange(-4.0, 4.01, 0.5)
    q = line[:, None, :] + offsets[None, :, None] * n[:, None, :]
    prof = ndimage.map_coordinates(weight, [q[..., 1].ravel(), q[..., 0].ravel()], order=1,
                                   mode="constant").reshape(q.shape[:2])
    v = prof[:, 6:11:2].max(axis=1)  # offsets -1, 0, 1
    top = float(np.percentile(v, 90.0))
    if top <= 0:
        return "solid"
    on = v > 0.45 * top
    change = np.nonzero(np.diff(on.astype(int)))[0]
    if len(change) < 4:
        return "solid"
    # Width across at the same level as the runs along: a blurred dot is as long as it is wide.
    width = float(np.clip(np.median((prof[on] > 0.45 * top).sum(axis=1)) * 0.5, 1.0, 8.0))
    bounds = np.r_[0, change + 1, len(on)]
    runs = [(bool(on[a]), 0.5 * (b - a)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    runs = runs[1:-1]  # the end runs are cut by the line's ends
    offs = [r for k, r in runs if not k]
    ons = np.array([r for k, r in runs if k])
    if len(ons) < 3 or sum(offs) < 0.08 * 0.5 * len(on):
        return "solid"
    rel = ons / width
    short, long_ = np.mean(rel < 2.2), np.mean(rel >= 2.2)
    if short >= 0.25 and long_ >= 0.25:
        return "dashdot"
    return "dotted" if short > long_ else "dashed"


def _trace_chain(chain: _Chain, weight: np.ndarray, mask: np.ndarray, strong: float,
                 cal: Calibration, index: int | None, colour: str,
                 descriptions: tuple[str, ...], spacing_mm: float,
                 offset: np.ndarray, isolate: bool = False) -> Trace:
    """Steps 6-7 for one chosen chain: sub-pixel centre line, mm, order, spacing, style.

    ``offset`` is the ``[col, row]`` of the worked-on crop in the image."""
    px_per_mm = 1.0 / cal.mm_per_px
    width = 2.0 * float(np.median(_distance_to_ink(mask, chain.points)))
    half_width = float(np.clip(width + 2.5, 3.0, 8.0))
    line_px = _centre_line(chain.points, chain.is_data, weight, half_width, strong, px_per_mm,
                           isolate=isolate)
    style = _line_style(weight, line_px)
    line_px = line_px + offset
    line_mm = cal.px_to_mm(line_px)
    tip = cal.tip_direction / np.linalg.norm(cal.tip_direction)
    if line_mm[0] @ tip > line_mm[-1] @ tip:
        line_mm, line_px = line_mm[::-1], line_px[::-1]
    pts = resample_polyline(line_mm, spacing_mm)
    return Trace(points_mm=pts, points_px=line_px, curve=index, color=colour,
                 n_paths=chain.n_paths,
                 gaps_mm=tuple(round(g * cal.mm_per_px, 3) for g in chain.gaps),
                 candidates=descriptions, calibration=cal, style=style,
                 length_mm=float(arc_length(pts)))


def _figure_calibration(image: Any, path: Path | None, rgb: np.ndarray, calibration: Any,
                        frame: AxesFrame | None) -> Calibration:
    """Explicit calibration, else the sidecar beside the image, else the axis ticks."""
    if calibration is not None:
        return resolve_calibration(path if path is not None else "image", calibration)
    if path is not None and (path.with_suffix(".json")).is_file():
        return resolve_calibration(path, None)
    try:
        return calibration_from_ticks(rgb, frame=frame,
                                      where=str(path) if path is not None else "image array")
    except InputError as exc:
        if path is None:
            raise
        raise InputError(f"no calibration for {path}: expected the sidecar {sidecar_path(path)} "
                         f"(with mm_per_px and origin_px), an explicit calibration or readable "
                         f"axis ticks ({exc})") from None


def digitize_all(image: Any, calibration: Any = None, *, spacing_mm: float = 0.5,
                 max_gap_mm: float = 5.0, min_length_mm: float = 15.0) -> list[Trace]:
    """Digitise every curve of a figure: each root -> tip, with its colour, style and length.

    The figure may be a published-style plot: the axes frame is found (long straight lines)
    and everything outside it -- tick marks, tick labels, axis labels, title, caption -- is
    ignored, as are legend boxes inside it (closed rectangles), light-grey strokes (palate
    outlines, grid lines, legend frames: lighter than half the darkest ink) and strokes shorter
    than ``min_length_mm`` (text inside the plot, the legend's line samples).  Each ink of
    the figure (black, then every distinct hue) is traced separately; strokes of one ink that
    cross are cut at the crossing and joined again by direction.

    Parameters
    ----------
    image : path or (H, W, 3) array
        The figure (PNG/JPEG path, or RGB pixels: uint8 or float in [0, 1]).
    calibration : Calibration, dict or path, optional
        Pixel <-> mm map.  Default: the sidecar beside the image, else the labelled axis
        ticks (:func:`data_synthetic.calibration.calibration_from_ticks`).
    spacing_mm, max_gap_mm, min_length_mm : float
        As in :func:`digitize`.

    Returns
    -------
    list of Trace
        Longest first; ``Trace.color`` is the ink found (hex), ``Trace.style`` the line style,
        ``Trace.length_mm`` the arc length, ``Trace.curve`` the position in this list (1-based).

    Raises
    ------
    InputError
        Unreadable image, no calibration (no sidecar and unreadable ticks), no curve at all.
    """
    for name, value in (("spacing_mm", spacing_mm), ("max_gap_mm", max_gap_mm),
                        ("min_length_mm", min_length_mm)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number of mm, got {value}")
    rgb, where, path = _image_rgb(image)
    frame = find_axes_frame(rgb)
    cal = _figure_calibration(image, path, rgb, calibration, frame)
    cal.check_image(rgb.shape[1], rgb.shape[0], where)
    paper = _paper_colour(rgb)
    # Work on the frame's bounding box only (the margins hold text, never curves).
    offset = np.zeros(2)
    if frame is not None:
        h, w = rgb.shape[:2]
        c0, r0 = np.maximum(np.floor(frame.corners_px.min(axis=0)).astype(int) - 2, 0)
        c1, r1 = np.ceil(frame.corners_px.max(axis=0)).astype(int) + 3
        rgb = rgb[r0:min(r1, h), c0:min(c1, w)]
        offset = np.array([c0, r0], dtype=float)
        frame = AxesFrame(frame.corners_px - offset, frame.angle_deg, frame.sides,
                          frame.spine_px)
    region = _plot_region(rgb, frame)
    px_per_mm = 1.0 / cal.mm_per_px
    min_pixels = int(0.5 * min_length_mm * px_per_mm)
    inks = _ink_colours(rgb, paper, region, min_pixels, 0.5 * min_length_mm * px_per_mm)
    found: list[tuple[_Chain, np.ndarray, np.ndarray, float, str]] = []
    for k, ink in enumerate(inks):
        others = [c for j, c in enumerate(inks) if j != k]
        weight = ink_weight(rgb, ink, others) if k else _black_weight(rgb, others)
        floor, layers, cuts = 0.0, [region], [None]
        if k == 0:
            values = weight[region & (weight > 0.1)]
            if values.size < 20 or np.percentile(values, 99.0) < 0.5:
                continue  # no black stroke: at most light grey ones (palate, grid)
            # Light-grey strokes (palate, grid, legend frames) stay below the mask.
            top = float(np.percentile(values, 99.0))
            floor = 0.3 * top
            layers, cuts = _style_layers(weight, region, 0.5 * top, px_per_mm)
        for layer, cut in zip(layers, cuts, strict=True):
            try:
                mask, strong = ink_mask(weight, region=layer, floor=floor)
                style_of = None
                if k == 0:
                    def style_of(p, w=weight):
                        return _line_style(w, p)
                chains = _candidate_chains(mask, px_per_mm, k > 0, max_gap_mm,
                                           min_length_mm, split_junctions=k == 0, cut=cut,
                                           style_of=style_of, attach_crumbs=True)
            except InputError:
                continue  # this ink holds no curve (text, a legend sample)
            found += [(c, weight, mask, strong, _hex(ink)) for c in chains]
    if not found:
        raise InputError(f"{where}: no curve found (no stroke of {min_length_mm} mm or more "
                         f"inside the plot area)")
    found.sort(key=lambda f: -f[0].data_length)
    descriptions = tuple(_describe_found(f[0], f[4], cal, offset) for f in found)
    # Curves of one ink run close together: their centre lines keep to their own stroke.
    return [_trace_chain(c, weight, mask, strong, cal, i + 1, colour, descriptions, spacing_mm,
                         offset, isolate=_is_grey(colour))
            for i, (c, weight, mask, strong, colour) in enumerate(found)]


#: Skeletons of broken (dashed, dotted) strokes are cut within this many px of solid ones:
#: a broken curve may run under a solid one and another come out there.  (4 px cuts more
#: such false joins but leaves gaps too long to bridge where curves cross at shallow angles.)
CUT_PX = 3


def _style_layers(weight: np.ndarray, region: np.ndarray, level: float, px_per_mm: float
                  ) -> tuple[list[np.ndarray], list[np.ndarray | None]]:
    """Split one ink into a layer of unbroken strokes and one of broken (dashed, dotted) ones.

    Curves of one ink (an all-black figure) are told apart by their line style.  The strokes
    above ``level`` are cut into connected pieces without joining dashes: pieces longer than
    12 stroke widths (and 3 mm) are unbroken lines, the others dashes and dots.  Each layer is
    then traced on its own, so a solid curve crossing a dashed one does not absorb it.

    Returns the layers and, for each, the pixels where its skeleton is cut (or None): the
    broken layer is cut within ``CUT_PX`` of the unbroken strokes, where a broken curve may
    run under a solid one and another one come out (the pieces are then matched by direction
    and style instead of being joined by the skeleton).
    """
    from scipy import ndimage

    raw = region & (weight > level)
    if raw.sum() < 20:
        return [region], [None]
    labels, n = ndimage.label(raw, structure=np.ones((3, 3), bool))
    area = np.bincount(labels.ravel())
    edt = ndimage.distance_transform_edt(raw)
    width = float(np.clip(2.0 * np.percentile(edt[raw], 90.0), 1.0, 8.0))
    long_ = area / width >= max(12.0 * width, 3.0 * px_per_mm)
    long_[0] = False
    core = long_[labels]
    solid = ndimage.binary_dilation(core, iterations=2)
    cut = ndimage.binary_dilation(core, iterations=CUT_PX)
    return [region & solid, region & ~solid], [None, cut]


def _black_weight(rgb: np.ndarray, others: list[np.ndarray]) -> np.ndarray:
    """Weight of black ink: the darkness, kept where the ink is achromatic (not a colour)."""
    return ink_weight(rgb, np.zeros(3), others)


def _describe_found(chain: _Chain, colour: str, cal: Calibration, offset: np.ndarray) -> str:
    mm = cal.px_to_mm(chain.points + offset)
    return (f"{chain.data_length * cal.mm_per_px:.1f} mm long, colour {colour}, x "
            f"{mm[:, 0].min():.1f}..{mm[:, 0].max():.1f} mm, y {mm[:, 1].min():.1f}.."
            f"{mm[:, 1].max():.1f} mm")
