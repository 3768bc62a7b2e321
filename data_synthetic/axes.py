"""Axes of a published-style figure: its frame, and a calibration read from its tick labels.

:func:`find_axes_frame` finds the spines (long, unbroken straight dark lines near 0 and 90
degrees, rotation included); :func:`calibration_from_ticks` reads the tick marks and the
numeric tick labels of the bottom and left axes (digits matched against DejaVu Sans, the
default font of matplotlib) and fits mm per pixel on each axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from jtongue import InputError

from .calibration import Calibration


def _paper_colour(rgb: np.ndarray) -> np.ndarray:
    paper = np.median(rgb[::4, ::4].reshape(-1, 3), axis=0)
    if paper.mean() < 0.5:
        raise InputError("the image background is dark; expected dark curves on light paper")
    return paper


def _darkness(rgb: np.ndarray, paper: np.ndarray) -> np.ndarray:
    """Achromatic ink: 0 on the paper, 1 on black (any colour counts by its lightness loss)."""
    return np.clip(1.0 - (rgb @ paper) / float(paper @ paper), 0.0, 1.0)


@dataclass(frozen=True)
class AxesFrame:
    """The axes frame of a figure: its four sides as lines, in pixels.

    Attributes
    ----------
    corners_px : (4, 2) array
        ``[col, row]`` of the frame's corners (top-left, top-right, bottom-right, bottom-left),
        on the centre lines of the spines.
    angle_deg : float
        Rotation of the frame (counter-clockwise on screen), degrees.
    sides : tuple of str
        Which spines were found (``left``, ``right``, ``top``, ``bottom``); a missing side is
        taken at the image edge.
    spine_px : float
        Width of the spines, pixels.
    """

    corners_px: np.ndarray
    angle_deg: float
    sides: tuple[str, ...]
    spine_px: float


def _fit_line(dark: np.ndarray, theta: float, rho: float, band: float = 2.5
              ) -> tuple[float, float, int]:
    """Refine a Hough line ``col cos(theta) + row sin(theta) = rho`` on the dark pixels near it.

    Returns (theta, rho, number of pixels on the line).
    """
    rows, cols = np.nonzero(dark)
    d = cols * np.cos(theta) + rows * np.sin(theta) - rho
    near = np.abs(d) <= band
    if near.sum() < 10:
        return theta, rho, 0
    r, c = rows[near].astype(float), cols[near].astype(float)
    if abs(np.sin(theta)) > 0.7:  # near-horizontal: row = a col + b
        a, b = np.polyfit(c, r, 1)
        th = np.arctan2(1.0, -a)
        rho_new = b * np.sin(th)
    else:  # near-vertical: col = a row + b
        a, b = np.polyfit(r, c, 1)
        th = np.arctan2(-a, 1.0)
        rho_new = b * np.cos(th)
    return float(th), float(rho_new), int(near.sum())


def _longest_run(dark: np.ndarray, theta: float, rho: float, horizontal: bool,
                 max_gap: int = 2) -> int:
    """Longest stretch (px) of the line on which dark pixels lie within 2 px, gaps <= 2 px."""
    h, w = dark.shape
    if horizontal:
        cols = np.arange(w, dtype=float)
        rows = (rho - cols * np.cos(theta)) / np.sin(theta)
    else:
        rows = np.arange(h, dtype=float)
        cols = (rho - rows * np.sin(theta)) / np.cos(theta)
    hit = np.zeros(len(rows), bool)
    for off in (-2, -1, 0, 1, 2):
        r = np.round(rows + (off if horizontal else 0)).astype(int)
        c = np.round(cols + (0 if horizontal else off)).astype(int)
        ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        hit[ok] |= dark[r[ok], c[ok]]
    best = run = gap = 0
    for v in hit:
        if v:
            run, gap = run + 1 + gap, 0
        else:
            gap += 1
            if gap > max_gap:
                run, gap = 0, 0
        best = max(best, run)
    return best


def find_axes_frame(rgb: np.ndarray) -> AxesFrame | None:
    """Find the axes frame (spines) of a figure: long straight dark lines near 0 and 90 degrees.

    Parameters
    ----------
    rgb : (H, W, 3) float array

    Returns
    -------
    AxesFrame or None
        None when no two perpendicular spines are found (then the whole image is the plot).
    """
    from skimage.transform import hough_line, hough_line_peaks

    paper = _paper_colour(rgb)
    dark = _darkness(rgb, paper) > 0.45
    h, w = dark.shape
    found: dict[str, tuple[float, float]] = {}
    for kind, centre, size in (("h", np.pi / 2, w), ("v", 0.0, h)):
        thetas = centre + np.radians(np.linspace(-3.0, 3.0, 61))
        acc, angles, dists = hough_line(dark, theta=thetas)
        _, pa, pd = hough_line_peaks(acc, angles, dists, min_distance=9, num_peaks=6,
                                     threshold=0.3 * size)
        lines = []
        for th, rho in zip(pa, pd, strict=True):
            th2, rho2, count = _fit_line(dark, th, rho)
            # A spine is one unbroken run; a line of text has gaps between its letters.
            run = _longest_run(dark, th2, rho2, kind == "h")
            if count >= 0.3 * size and run >= 0.3 * size:
                lines.append((th2, rho2, run))
        if not lines:
            continue
        # The frame's sides are the outermost long lines of each direction.
        strongest = max(c for _, _, c in lines)
        lines = [ln for ln in lines if ln[2] >= 0.5 * strongest]
        pos = [rho / (np.sin(th) if kind == "h" else np.cos(th)) for th, rho, _ in lines]
        lo, hi = int(np.argmin(pos)), int(np.argmax(pos))
        names = ("top", "bottom") if kind == "h" else ("left", "right")
        found[names[0]] = lines[lo][:2]
        if hi != lo and abs(pos[hi] - pos[lo]) > 0.2 * size:
            found[names[1]] = lines[hi][:2]
        elif pos[lo] > 0.5 * size:  # the one line is the bottom / right side
            found[names[1]] = found.pop(names[0])
    if not ({"top", "bottom"} & set(found) and {"left", "right"} & set(found)):
        return None
    edge = {"top": (np.pi / 2, 0.0), "bottom": (np.pi / 2, h - 1.0), "left": (0.0, 0.0),
            "right": (0.0, w - 1.0)}
    side = {k: found.get(k, edge[k]) for k in edge}

    def meet(a, b):
        m = np.array([[np.cos(a[0]), np.sin(a[0])], [np.cos(b[0]), np.sin(b[0])]])
        return np.linalg.solve(m, [a[1], b[1]])

    corners = np.array([meet(side["top"], side["left"]), meet(side["top"], side["right"]),
                        meet(side["bottom"], side["right"]), meet(side["bottom"], side["left"])])
    angles = [np.degrees(th - np.pi / 2) if k in ("top", "bottom") else np.degrees(th)
              for k, (th, _) in found.items()]
    # Width of the spines: dark run across the first found side, at its middle.
    spine = 1.5
    k0 = next(iter(found))
    th, rho = found[k0]
    probe_t = np.linspace(0.3, 0.7, 25)
    if k0 in ("top", "bottom"):
        cols = probe_t * w
        rows = (rho - cols * np.cos(th)) / np.sin(th)
        spine = float(np.median([dark[max(int(r) - 4, 0):int(r) + 5, int(c)].sum()
                                 for r, c in zip(rows, cols, strict=True)]))
    else:
        rows = probe_t * h
        cols = (rho - rows * np.sin(th)) / np.cos(th)
        spine = float(np.median([dark[int(r), max(int(c) - 4, 0):int(c) + 5].sum()
                                 for r, c in zip(rows, cols, strict=True)]))
    return AxesFrame(corners, -float(np.mean(angles)), tuple(sorted(found)), max(spine, 1.0))


# ---------------------------------------------------------------------------- axis ticks
_GLYPHS: dict[str, np.ndarray] = {}


def _digit_templates() -> dict[str, np.ndarray]:
    """Binary images of the digits 0-9 in DejaVu Sans (matplotlib's default font), cropped."""
    if _GLYPHS:
        return _GLYPHS
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    for ch in "0123456789":
        fig = Figure(figsize=(1.0, 1.0), dpi=100)
        FigureCanvasAgg(fig)
        fig.text(0.5, 0.5, ch, fontsize=50, family="DejaVu Sans", ha="center", va="center")
        fig.canvas.draw()
        img = 1.0 - np.asarray(fig.canvas.buffer_rgba())[..., 0] / 255.0
        rows, cols = np.nonzero(img > 0.5)
        _GLYPHS[ch] = img[rows.min():rows.max() + 1, cols.min():cols.max() + 1]
    return _GLYPHS


def _read_glyph(crop: np.ndarray, digit_height: float) -> str | None:
    """One character of a tick label from its darkness crop: a digit, '-' or '.'."""
    from skimage.transform import resize

    h, w = crop.shape
    if h < 0.4 * digit_height:
        if w > 1.6 * h and w >= 0.25 * digit_height:
            return "-"
        return "." if w < 1.6 * h else None
    best, best_score = None, -np.inf
    blob = resize(crop, (20, 14), anti_aliasing=True)
    blob = (blob - blob.mean()) / max(blob.std(), 1e-9)
    for ch, tpl in _digit_templates().items():
        t = resize(tpl, (20, 14), anti_aliasing=True)
        t = (t - t.mean()) / max(t.std(), 1e-9)
        ncc = float((blob * t).mean())
        # The width of the glyph tells 1 from the rest: compare aspect ratios too.
        score = ncc - 1.5 * abs(np.log((w / h) / (tpl.shape[1] / tpl.shape[0])))
        if score > best_score:
            best, best_score = ch, score
    return best if best_score > 0.3 else None


def _label_value(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _tick_peaks(dark: np.ndarray, origin: np.ndarray, along: np.ndarray, out: np.ndarray,
                length: float, near: float) -> np.ndarray:
    """Positions (px along the axis) of tick marks just outside (or else inside) an axis."""
    from scipy import ndimage

    s = np.arange(0.0, length, 0.5)
    for side in (1.0, -1.0):
        d = side * (near + np.arange(1.5, 4.01, 0.5))
        pts = origin + s[:, None, None] * along + d[None, :, None] * out
        prof = ndimage.map_coordinates(dark, [pts[..., 1].ravel(), pts[..., 0].ravel()],
                                       order=1, mode="constant").reshape(pts.shape[:2])
        prof = prof.mean(axis=1)
        if prof.max() < 0.2:
            continue
        on = prof > 0.5 * prof.max()
        labels, n = ndimage.label(on)
        if n < 2:
            continue
        idx = np.arange(1, n + 1)
        centre = ndimage.sum(prof * s, labels, idx) / ndimage.sum(prof, labels, idx)
        width = ndimage.sum(on, labels, idx) * 0.5
        ticks = centre[(width <= 6.0) & (centre > 2.0) & (centre < length - 2.0)]
        if len(ticks) >= 2:
            return ticks
    return np.empty(0)


def _fit_axis(values: list[float], positions: list[float], where: str, axis: str
              ) -> tuple[float, float]:
    """Robust straight line ``position = a value + b`` through the read tick labels."""
    v, p = np.asarray(values, float), np.asarray(positions, float)
    best = None
    for i in range(len(v)):
        for j in range(i + 1, len(v)):
            if v[i] == v[j]:
                continue
            a = (p[j] - p[i]) / (v[j] - v[i])
            b = p[i] - a * v[i]
            inl = np.abs(a * v + b - p) < 2.0
            if best is None or inl.sum() > best.sum():
                best = inl
    need = 2 if len(v) <= 2 else 3
    if best is None or best.sum() < need:
        raise InputError(f"{where}: cannot read the axis ticks: the {axis} tick labels could "
                         f"not be read consistently ({len(v)} read); pass --calibrate "
                         f"PX,PY=MMX,MMY (two or more points) or a calibration file")
    a, b = np.polyfit(v[best], p[best], 1)
    return float(a), float(b)


def calibration_from_ticks(rgb: np.ndarray, *, frame: Any = None,
                           where: str = "image") -> Calibration:
    """Calibration read from a figure's axes: the frame, the tick marks and their labels.

    The axes frame is found as long straight lines (rotation included); tick marks are short
    dark lines just outside (or inside) the bottom and left spines; the tick labels are the
    row of small dark blobs below the bottom axis and the column left of the left axis, and
    each character is read by matching it against the digits of DejaVu Sans (matplotlib's
    default font), ``-`` / ``−`` and ``.`` by their shape.  Each label is put on its tick
    (or at its own centre where no tick mark is found), and each axis gets a robust straight
    line ``position = scale * value + offset``, so the x and y scales may differ and the frame
    may be rotated.  Labels are taken as mm.

    Parameters
    ----------
    rgb : (H, W, 3) float array
    frame : AxesFrame, optional
        A frame already found (default: :func:`find_axes_frame`).
    where : str
        Name of the image for messages.

    Returns
    -------
    Calibration

    Raises
    ------
    InputError
        No frame with a bottom and a left axis, or fewer than two (three when more were seen)
        consistent labels on an axis; the message asks for ``--calibrate``.
    """
    from scipy import ndimage

    if frame is None:
        frame = find_axes_frame(rgb)
    hint = "pass --calibrate PX,PY=MMX,MMY (two or more points) or a calibration file"
    if frame is None or not {"bottom", "left"} <= set(frame.sides):
        raise InputError(f"{where}: cannot read the axis ticks: no axes frame with a bottom "
                         f"and a left axis was found; {hint}")
    dark = _darkness(rgb, _paper_colour(rgb))
    tl, _, br, bl = np.asarray(frame.corners_px, float)
    ex = (br - bl) / np.linalg.norm(br - bl)
    ey = (tl - bl) / np.linalg.norm(tl - bl)
    nb = np.array([-ex[1], ex[0]]) if np.array([-ex[1], ex[0]]) @ (bl - tl) > 0 else \
        np.array([ex[1], -ex[0]])  # out of the frame, below the bottom axis
    nl = np.array([-ey[1], ey[0]]) if np.array([-ey[1], ey[0]]) @ (bl - br) > 0 else \
        np.array([ey[1], -ey[0]])  # out of the frame, left of the left axis
    len_x, len_y = np.linalg.norm(br - bl), np.linalg.norm(tl - bl)
    near = frame.spine_px / 2.0
    ticks_x = _tick_peaks(dark, bl, ex, nb, len_x, near)
    ticks_y = _tick_peaks(dark, bl, ey, nl, len_y, near)
    labels, n = ndimage.label(dark > 0.4, structure=np.ones((3, 3), bool))
    comps = []
    for i, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        rr, cc = np.nonzero(labels[sl] == i)
        if len(rr) < 2 or (sl[0].stop - sl[0].start) > 60 or (sl[1].stop - sl[1].start) > 60:
            continue
        pts = np.column_stack([cc + sl[1].start, rr + sl[0].start]).astype(float) - bl
        comps.append((sl, i, pts @ ex, pts @ ey, pts @ nb, pts @ nl))
    x_vals, x_pos = _axis_labels(comps, labels, dark, "x", near, len_x, ticks_x)
    y_vals, y_pos = _axis_labels(comps, labels, dark, "y", near, len_y, ticks_y)
    ax, bx = _fit_axis(x_vals, x_pos, where, "x-axis")
    ay, by = _fit_axis(y_vals, y_pos, where, "y-axis")
    if ax <= 0 or ay <= 0:
        raise InputError(f"{where}: cannot read the axis ticks: the tick labels do not grow "
                         f"to the right and upwards; {hint}")
    m = np.column_stack([ax * ex, ay * ey, bl + bx * ex + by * ey])
    doc = {"ticks": {"x": [x_vals, x_pos], "y": [y_vals, y_pos]}}
    return Calibration(m, source=f"{where} (axis ticks)", document=doc)


def _axis_labels(comps: list, labels: np.ndarray, dark: np.ndarray, axis: str, near: float,
                 length: float, ticks: np.ndarray) -> tuple[list[float], list[float]]:
    """Read the tick labels of one axis: (values, positions along the axis in px)."""
    if axis == "x":
        cand = [(c, c[2], c[4]) for c in comps]  # (comp, along, out)
    else:
        cand = [(c, c[3], c[5]) for c in comps]
    # The labels start within 40 px of the axis; a y label may reach far to the left.
    reach = 40.0 if axis == "x" else 200.0
    cand = [(c, a, o) for c, a, o in cand
            if o.min() > near and o.min() < near + reach and a.max() > -30.0
            and a.min() < length + 30.0]
    if not cand:
        return [], []
    sizes = np.array([(o.max() - o.min() + 1.0) if axis == "x" else (a.max() - a.min() + 1.0)
                      for _, a, o in cand])
    big = sizes[sizes >= 5.0]
    if len(big) == 0:
        return [], []
    digit_h = float(np.median(big))
    if axis == "x":
        top = min(o.min() for (_, a, o), s in zip(cand, sizes, strict=True) if s >= 0.7 * digit_h)
        row = [(c, a, o) for c, a, o in cand
               if top - 1.0 <= 0.5 * (o.min() + o.max()) <= top + digit_h + 1.0]
        row.sort(key=lambda t: t[1].min())
        groups, cur = [], []
        for item in row:
            if cur and item[1].min() - max(t[1].max() for t in cur) > 0.5 * digit_h:
                groups.append(cur)
                cur = []
            cur.append(item)
        if cur:
            groups.append(cur)
    else:
        # Right-aligned labels: the side next to the axis lines up; read towards the axis.
        close = min(o.min() for (_, a, o), s in zip(cand, sizes, strict=True) if s >= 0.7 * digit_h)
        col = [(c, a, o) for c, a, o in cand if o.min() < close + 4.0 * digit_h]
        col.sort(key=lambda t: 0.5 * (t[1].min() + t[1].max()))
        groups, cur = [], []
        for item in col:
            centre = 0.5 * (item[1].min() + item[1].max())
            if cur and abs(centre - np.mean([0.5 * (t[1].min() + t[1].max()) for t in cur])) \
                    > 0.5 * digit_h:
                groups.append(cur)
                cur = []
            cur.append(item)
        if cur:
            groups.append(cur)
        kept = []
        for g in groups:
            g.sort(key=lambda t: t[2].min())  # from the axis outwards
            chain = [g[0]]
            for item in g[1:]:
                if item[2].min() - chain[-1][2].max() > 0.6 * digit_h:
                    break  # a gap: the axis title, not this label
                chain.append(item)
            if chain[0][2].min() < close + 0.5 * digit_h:
                kept.append(chain[::-1])  # reading order: away from the axis first
        groups = kept
    values, positions = [], []
    for g in groups:
        text = ""
        for (sl, i, *_), _, _ in g:
            crop = np.where(labels[sl] == i, dark[sl], 0.0)
            ch = _read_glyph(crop, digit_h)
            if ch is None:
                text = ""
                break
            text += ch
        value = _label_value(text) if text else None
        if value is None:
            continue
        digits = [t for t in g if (t[2].max() - t[2].min() if axis == "x" else
                                   t[1].max() - t[1].min()) + 1.0 >= 0.7 * digit_h]
        if axis == "x":
            centre = 0.5 * (min(t[1].min() for t in g) + max(t[1].max() for t in g))
            width = max(t[1].max() for t in g) - min(t[1].min() for t in g)
        else:
            centre = 0.5 * (min(t[1].min() for t in digits) + max(t[1].max() for t in digits))
            width = digit_h
        if len(ticks):
            k = int(np.argmin(np.abs(ticks - centre)))
            if abs(ticks[k] - centre) <= 0.5 * width + 1.0:
                centre = float(ticks[k])
        values.append(value)
        positions.append(float(centre))
    return values, positions
