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

from .calibration import Calibration, resolve_calibration
from .outlines import arc_length, resample_polyline

#: Colour that text, frames and tick labels are assumed to have (a reference direction).
BLACK = (0.0, 0.0, 0.0)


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
    """

    points_mm: np.ndarray
    points_px: np.ndarray
    curve: int | None
    color: str
    n_paths: int
    gaps_mm: tuple[float, ...]
    candidates: tuple[str, ...]
    calibration: Calibration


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
             floor: float = 0.0) -> tuple[np.ndarray, float]:
    """Binary mask of the strokes of ``weight`` (step 2) and the strong-ink level used."""
    from scipy import ndimage

    if plot_area is not None:
        weight = np.where(_plot_area_mask(weight.shape, plot_area, 3), weight, 0.0)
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
    if plot_area is None:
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
def _skeleton_paths(mask: np.ndarray, min_px: int) -> list[np.ndarray]:
    """Longest geodesic path of every skeleton component with >= ``min_px`` pixels."""
    from scipy import ndimage, sparse
    from scipy.sparse import csgraph
    from skimage.morphology import skeletonize

    rows, cols = np.nonzero(mask)
    r0, r1 = max(rows.min() - 1, 0), min(rows.max() + 2, mask.shape[0])
    c0, c1 = max(cols.min() - 1, 0), min(cols.max() + 2, mask.shape[1])
    # Lee's thinning keeps the ends of thick diagonal strokes (Zhang-Suen eats them away).
    skel = skeletonize(mask[r0:r1, c0:c1], method="lee") > 0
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
               strict_beyond: float = np.inf):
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
        for at_tail in (True, False):
            while True:
                best = _best_link(pts, at_tail, ends, used, max_gap_px, lengths,
                                  strict_beyond=strict_beyond)
                if best is None:
                    break
                _, i, p_tail, d = best
                used.add(i)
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
        chains.append(_Chain(pts, data, n_paths, gaps))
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


def _centre_line(path: np.ndarray, is_data: np.ndarray, weight: np.ndarray,
                 half_width: float, strong: float, px_per_mm: float) -> np.ndarray:
    """Sub-pixel centre line of the stroke along ``path`` (step 6)."""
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
    mass = prof.sum(axis=1)
    typical = np.median(mass[is_data]) if is_data.any() else np.median(mass)
    valid = is_data & (mass > 0.5 * typical) & (mass < 1.6 * typical)
    offset = (prof * offsets).sum(axis=1) / np.maximum(mass, 1e-12)
    # A centroid pulled far off centre means a neighbouring blob, not this stroke.
    valid &= np.abs(offset) < 0.6 * half_width
    centre = p + offset[:, None] * normal
    centre[~valid] = p[~valid]
    line = _smooth_spline(centre, valid, lam=3.0)
    return _extend_ends(line, weight, offsets, 0.1 * strong, float(typical), px_per_mm)


def _extend_ends(line: np.ndarray, weight: np.ndarray, offsets: np.ndarray, floor: float,
                 typical_mass: float, px_per_mm: float) -> np.ndarray:
    """Follow the stroke beyond both ends of ``line`` to where it really ends.

    Skeletons stop short of a stroke's end and the last dash of a dashed line may be a separate
    piece, so from each end the stroke is tracked in 1 px steps for up to 3 mm: each step is
    re-centred on the ink across the direction of travel (as in :func:`_centre_line`), and the
    direction follows the track.  The track ends where the ink has been weaker than 35 % of the
    stroke's typical profile mass for more than 1.2 mm (the gaps of a dash-dot line are
    shorter); it is cut back to its last inked step.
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
                      max_gap_mm: float, min_length_mm: float) -> list[_Chain]:
    """Steps 3-5: skeleton paths, linked chains, and the candidates, longest first."""
    paths = _skeleton_paths(mask, min_px=5)
    pieces = _pieces(paths, max(4.0, 0.4 * px_per_mm), px_per_mm)
    gap = (max_gap_mm + 1.25) * px_per_mm  # + the 2 x 5 px trimmed off the path ends
    chains = _link_chains(pieces, gap)
    if colour_known and sum(c.data_length >= 3.0 * px_per_mm for c in chains) > 1:
        # The colour names one curve: its pieces of 3 mm and more belong to it even across
        # gaps up to 4 x max_gap_mm (beyond max_gap_mm only if they continue its direction
        # closely); crumbs are left out so that a scrap of a neighbouring stroke cannot turn
        # the chain aside.
        big = [c for c in pieces if c.data_length >= 3.0 * px_per_mm]
        chains = _link_chains(big, 4.0 * gap, strict_beyond=gap)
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


def trace(image_path: str | os.PathLike, calibration: Any = None, curve: int | None = None, *,
          spacing_mm: float = 0.5, max_gap_mm: float = 5.0, min_length_mm: float = 15.0
          ) -> Trace:
    """Digitise one curve of a contour image and report how (see :func:`digitize`)."""
    where = str(image_path)
    if curve is not None and (isinstance(curve, bool) or not isinstance(curve, int | np.integer)):
        raise InputError(f"curve must be an integer index, got {curve!r}")
    for name, value in (("spacing_mm", spacing_mm), ("max_gap_mm", max_gap_mm),
                        ("min_length_mm", min_length_mm)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number of mm, got {value}")
    rgb = read_image(image_path)
    cal = resolve_calibration(image_path, calibration)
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
    return Trace(
        points_mm=resample_polyline(line_mm, spacing_mm),
        points_px=line_px,
        curve=chosen_index,
        color=str(color),
        n_paths=chosen.n_paths,
        gaps_mm=tuple(round(g * cal.mm_per_px, 3) for g in chosen.gaps),
        candidates=descriptions,
        calibration=cal,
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


def digitize(image_path: str | os.PathLike, calibration: Any = None, curve: int | None = None,
             *, spacing_mm: float = 0.5, max_gap_mm: float = 5.0,
             min_length_mm: float = 15.0) -> np.ndarray:
    """Digitise a tongue contour from an image, in mm, ordered root -> tip.

    Parameters
    ----------
    image_path : path
        PNG / JPEG (or any format imageio reads): a dark or coloured curve on light paper.
    calibration : dict, path or Calibration, optional
        Sidecar-style calibration (``mm_per_px``, ``origin_px``, optional ``px_from_mm``,
        ``plot_area_px``, ``tip_direction``, ``curves``; see :mod:`data_synthetic.calibration`).
        Default: the sidecar ``NAME.json`` beside the image.  An explicit calibration replaces
        the sidecar.
    curve : int, optional
        Which curve: the sidecar curve with this ``index`` (selected by its colour), or, when
        the sidecar gives no colours, the K-th candidate curve (longest first).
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
    return trace(image_path, calibration, curve, spacing_mm=spacing_mm, max_gap_mm=max_gap_mm,
                 min_length_mm=min_length_mm).points_mm
