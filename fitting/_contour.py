"""Contour input: validation, orientation and resampling of measured sagittal outlines."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from jtongue import InputError

#: Fewest points a contour may have.
MIN_POINTS = 10
#: Extents (mm) outside which a tongue contour in millimetres is implausible.
PLAUSIBLE_EXTENT_MM = (20.0, 250.0)


def _second_derivatives(h: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """Second derivatives (n, d) of the natural cubic spline with knot gaps ``h`` (n - 1,) and
    chord slopes ``slope`` (n - 1, d); zero at both ends."""
    n = len(h) + 1
    M = np.zeros((n, slope.shape[1]))
    if n > 2:
        # h[i-1] M[i-1] + 2 (h[i-1] + h[i]) M[i] + h[i] M[i+1] = 6 (slope[i] - slope[i-1])
        # The recurrence is sequential, so it runs on Python floats (a tenth of the time of
        # NumPy scalar operations), one list per coordinate; the same IEEE operations.
        diag = (2.0 * (h[:-1] + h[1:])).tolist()
        rhs = (6.0 * (slope[1:] - slope[:-1])).T.tolist()
        off = h[1:-1].tolist()
        hl = h.tolist()
        cp = [0.0] * (n - 2)
        cp[0] = off[0] / diag[0] if n > 3 else 0.0
        dens = [diag[0]] + [0.0] * (n - 3)
        for i in range(1, n - 2):
            dens[i] = diag[i] - hl[i] * cp[i - 1]
            cp[i] = off[i] / dens[i] if i < n - 3 else 0.0
        for d, r in enumerate(rhs):
            dp = [0.0] * (n - 2)
            dp[0] = r[0] / diag[0]
            for i in range(1, n - 2):
                dp[i] = (r[i] - hl[i] * dp[i - 1]) / dens[i]
            m = [0.0] * n
            m[n - 2] = dp[-1]
            for i in range(n - 4, -1, -1):
                m[i + 1] = dp[i] - cp[i] * m[i + 2]
            M[:, d] = m
    return M


def _second_derivatives_batch(hs: list, slopes: list) -> list:
    """:func:`_second_derivatives` of several splines, the recurrences of all of them stepped
    together as NumPy arrays over the splines (the same IEEE operations per spline, so the
    same values).  A shorter spline's system is padded with identity rows, uncoupled from its
    own."""
    B = len(hs)
    n = np.array([len(h) + 1 for h in hs])
    d = slopes[0].shape[1]
    m = int(max(n.max() - 2, 1))  # unknowns per spline: its interior knots, padded
    diag = np.ones((m, B))
    sub = np.zeros((m, B))  # h[i] at row i >= 1: the coefficient of the row above
    off = np.zeros((m, B))  # h[i + 1] at row i < last: the coefficient of the row below
    rhs = np.zeros((m, B, d))
    for b, (h, slope) in enumerate(zip(hs, slopes, strict=True)):
        k = len(h) - 1  # interior knots
        if k < 1:
            continue
        diag[:k, b] = 2.0 * (h[:-1] + h[1:])
        rhs[:k, b] = 6.0 * (slope[1:] - slope[:-1])
        sub[1:k, b] = h[1:-1]
        off[:k - 1, b] = h[1:-1]
    cp = np.zeros((m, B))
    dens = np.empty((m, B))
    dp = np.empty((m, B, d))
    dens[0] = diag[0]
    cp[0] = off[0] / diag[0]
    dp[0] = rhs[0] / diag[0][:, None]
    for i in range(1, m):
        dens[i] = diag[i] - sub[i] * cp[i - 1]
        cp[i] = off[i] / dens[i]
        dp[i] = (rhs[i] - sub[i][:, None] * dp[i - 1]) / dens[i][:, None]
    x = np.empty((m, B, d))
    x[m - 1] = dp[m - 1]
    for i in range(m - 2, -1, -1):
        x[i] = dp[i] - cp[i][:, None] * x[i + 1]
    out = []
    for b in range(B):
        M = np.zeros((n[b], d))
        M[1:n[b] - 1] = x[:n[b] - 2, b]
        out.append(M)
    return out


def _interval_coefficients(P0, P1, M0, M1, h):
    """Per interval (knot values ``P0``, ``P1``, second derivatives ``M0``, ``M1``, width
    ``h`` (k, 1)): the coefficients (k, 4 d) of b^3, a^3, b and a, where a and b are the
    distances to the interval's two knots."""
    return np.concatenate([M0 / (6.0 * h), M1 / (6.0 * h), P0 / h - M0 * h / 6.0,
                           P1 / h - M1 * h / 6.0], axis=1)


def _cubic(c, u, lo, hi):
    """The cubic pieces with coefficients ``c`` (k, 4 d) at ``u`` in their intervals
    [``lo``, ``hi``]."""
    a = (u - lo)[:, None]
    b = (hi - u)[:, None]
    d = c.shape[1] // 4
    return (c[:, :d] * (b * b * b) + c[:, d:2 * d] * (a * a * a) + c[:, 2 * d:3 * d] * b
            + c[:, 3 * d:] * a)


def _evaluate_spline(s: np.ndarray, P: np.ndarray, M: np.ndarray, s_new: np.ndarray):
    """The spline with knots ``s``, values ``P`` and second derivatives ``M`` at ``s_new``
    (``s_new >= s[0]``)."""
    k = np.minimum(np.searchsorted(s, s_new, side="right") - 1, len(s) - 2)
    coef = _interval_coefficients(P[:-1], P[1:], M[:-1], M[1:], np.diff(s)[:, None])
    return _cubic(coef[k], s_new, s[k], s[k + 1])


def natural_cubic_spline(s: np.ndarray, P: np.ndarray, s_new: np.ndarray) -> np.ndarray:
    """Natural cubic spline through ``P`` (n, d) at increasing knots ``s``, evaluated at ``s_new``.

    The same interpolant as ``scipy.interpolate.CubicSpline(s, P, bc_type="natural")``, solved
    here with the tridiagonal (Thomas) recurrence so that reading a contour does not import
    SciPy.
    """
    s = np.asarray(s, dtype=float)
    P = np.asarray(P, dtype=float)
    s_new = np.asarray(s_new, dtype=float)
    M = _second_derivatives(*_knot_gaps_and_slopes(P, s))
    k = np.clip(np.searchsorted(s, s_new, side="right") - 1, 0, len(s) - 2)
    coef = _interval_coefficients(P[:-1], P[1:], M[:-1], M[1:], np.diff(s)[:, None])
    return _cubic(coef[k], s_new, s[k], s[k + 1])


#: Contours from which :func:`prepare_contours` solves the splines' recurrences together.
_BATCH_SPLINES = 4


class ContourWarning(UserWarning):
    """A contour that fits, but looks suspicious (units, duplicates)."""


@dataclass(frozen=True)
class Contour:
    """A validated midsagittal contour ordered root -> tip.

    Attributes
    ----------
    points : (N, 2) mm
        The measured points, root first (duplicates removed).
    weights : (N,)
        Arc-length share of every point, normalised to mean 1 (uneven spacing does not bias).
    dense : (M, 2) mm
        A cubic-spline interpolation of the points at about 0.5 mm spacing, used to measure
        model -> target distances between sparse points.
    reversed : bool
        Whether the input ran tip -> root and was reversed.
    """

    points: np.ndarray
    weights: np.ndarray
    dense: np.ndarray
    reversed: bool

    @property
    def arc_length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.points, axis=0), axis=1)))


def _turns_once_around(P: np.ndarray, c: np.ndarray) -> bool:
    """Whether polyline ``P`` winds round the point ``c`` strictly one way, by less than one
    turn in all: every vertex's angle about ``c`` lies further round than the one before, each
    segment by less than half a turn.  Such a polyline cannot cross itself (every ray from
    ``c`` meets it at most once), so it needs no pairwise test; a tongue contour, running from
    the root over the dorsum to the tip, winds so round the middle of its end-to-end chord."""
    v = P - c
    cross = v[:-1, 0] * v[1:, 1] - v[:-1, 1] * v[1:, 0]
    if not (np.all(cross > 0) or np.all(cross < 0)):  # one way round, each step under pi
        return False
    turn = np.arctan2(cross, v[:-1, 0] * v[1:, 0] + v[:-1, 1] * v[1:, 1])
    return bool(abs(np.sum(turn)) < 2 * np.pi - 1e-9)


def _segments_intersect(P: np.ndarray, min_gap_mm: float = 5.0) -> tuple[int, int] | None:
    """First pair of crossing segments of polyline P more than ``min_gap_mm`` apart."""
    a, b = P[:-1], P[1:]
    n = len(a)
    if n < 3:
        return None
    if _turns_once_around(P, 0.5 * (P[0] + P[-1])):
        return None
    d = b - a

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    # pairs i < j - 1 whose bounding boxes overlap (the exact test only runs on those)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    overlap = ((lo[:, None, 0] <= hi[None, :, 0]) & (lo[None, :, 0] <= hi[:, None, 0])
               & (lo[:, None, 1] <= hi[None, :, 1]) & (lo[None, :, 1] <= hi[:, None, 1]))
    i, j = np.nonzero(np.triu(overlap, k=2))
    if len(i) == 0:
        return None
    r, s = d[i], d[j]
    qp = a[j] - a[i]
    den = cross(r, s)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross(qp, s) / den
        u = cross(qp, r) / den
    hit = (np.abs(den) > 1e-12) & (t > 1e-9) & (t < 1 - 1e-9) & (u > 1e-9) & (u < 1 - 1e-9)
    # Measurement noise on densely sampled tracings makes tiny local zigzags cross; only a
    # crossing between parts of the contour that are far apart along it means disorder.
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(d, axis=1))])
    hit &= (s[j] - s[i + 1]) > min_gap_mm
    if not np.any(hit):
        return None
    k = int(np.argmax(hit))
    return int(i[k]), int(j[k])


def prepare_contour(contour_mm, *, name: str = "contour") -> Contour:
    """Validate a measured contour and order it root -> tip.

    Parameters
    ----------
    contour_mm : (N, 2) array_like
        Midsagittal points in mm, in any placement, ordered along the tongue (either way).
        The tip is taken to be the anterior end (larger x, the frame's x points to the lips).
    name : str
        How error messages refer to the input (a file name, say).

    Raises
    ------
    ValueError
        Fewer than 10 points, NaN/inf, wrong shape, a polyline that crosses itself (which is
        also what unordered points look like), or non-consecutive repeated points.
    """
    return _contour(*_checked(contour_mm, name))


def _checked(contour_mm, name: str) -> tuple[np.ndarray, bool]:
    """The checks of :func:`prepare_contour`: the points (root first, repeats dropped) and
    whether they were reversed."""
    P = np.asarray(contour_mm, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2:
        raise InputError(f"{name}: expected an (N, 2) array of x_mm, y_mm, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        bad = int(np.argmax(~np.all(np.isfinite(P), axis=1)))
        raise InputError(f"{name}: point {bad} is not finite ({P[bad].tolist()})")
    step = np.linalg.norm(np.diff(P, axis=0), axis=1)
    if np.any(step == 0):
        n_dup = int(np.sum(step == 0))
        warnings.warn(f"{name}: dropped {n_dup} repeated consecutive point(s)", ContourWarning,
                      stacklevel=3)
        P = P[np.concatenate([[True], step > 0])]
    if len(P) < MIN_POINTS:
        raise InputError(f"{name}: needs at least {MIN_POINTS} distinct points, got {len(P)}")
    order = np.lexsort((P[:, 1], P[:, 0]))
    if np.any(np.all(P[order[1:]] == P[order[:-1]], axis=1)):
        raise InputError(f"{name}: a point occurs twice along the contour; points must be "
                         "ordered from one end to the other without revisiting")
    cross = _segments_intersect(P)
    if cross is not None:
        i, j = cross
        raise InputError(
            f"{name}: the polyline crosses itself (segments {i}-{i + 1} and {j}-{j + 1}); "
            "points must be ordered along the contour"
        )
    extent = float(np.max(np.ptp(P, axis=0)))
    lo, hi = PLAUSIBLE_EXTENT_MM
    if not lo <= extent <= hi:
        hint = " (is it in cm?)" if extent < lo else " (is it in pixels or um?)"
        warnings.warn(
            f"{name}: extent {extent:.3g} is implausible for a tongue contour in mm{hint}",
            ContourWarning, stacklevel=3,
        )
    rev = bool(P[0, 0] > P[-1, 0])
    if rev:
        P = P[::-1].copy()
    return P, rev


def _spacing(P: np.ndarray):
    """Arc-length knots of ``P``, the points' weights and the number of dense samples."""
    step = np.linalg.norm(np.diff(P, axis=0), axis=1)
    share = np.concatenate([[step[0] / 2], (step[:-1] + step[1:]) / 2, [step[-1] / 2]])
    s = np.concatenate([[0.0], np.cumsum(step)])
    return s, share / share.mean(), max(int(np.ceil(s[-1] / 0.5)) + 1, 2 * len(P))


def _contour(P: np.ndarray, rev: bool) -> Contour:
    """The :class:`Contour` of checked points ``P`` (root first)."""
    s, weights, m = _spacing(P)
    M = _second_derivatives(*_knot_gaps_and_slopes(P, s))
    dense = _evaluate_spline(s, P, M, np.linspace(0.0, s[-1], m))
    return Contour(points=P, weights=weights, dense=dense, reversed=rev)


def _knot_gaps_and_slopes(P: np.ndarray, s: np.ndarray):
    """Knot gaps and chord slopes of the spline through ``P`` at knots ``s``."""
    h = np.diff(s)
    return h, np.diff(P, axis=0) / h[:, None]


def prepare_contours(contours, names) -> list[Contour]:
    """:func:`prepare_contour` of several contours (``names[i]`` names contour ``i`` in
    messages): the same values, with the splines of all of them solved and evaluated in one
    set of array operations."""
    checked = [_checked(c, name) for c, name in zip(contours, names, strict=True)]
    if len(checked) < _BATCH_SPLINES:
        return [_contour(P, rev) for P, rev in checked]
    Ps = [P for P, _ in checked]
    spacing = [_spacing(P) for P in Ps]
    gaps = [_knot_gaps_and_slopes(P, s) for P, (s, _, _) in zip(Ps, spacing, strict=True)]
    Ms = _second_derivatives_batch([h for h, _ in gaps], [k for _, k in gaps])
    # every contour's dense samples at once: the intervals of all splines in one table
    us = [np.linspace(0.0, s[-1], m) for s, _, m in spacing]
    first = np.cumsum([0] + [len(P) - 1 for P in Ps[:-1]])  # each spline's first interval
    k = np.concatenate([np.minimum(np.searchsorted(s, u, side="right") - 1, len(s) - 2) + f
                        for (s, _, _), u, f in zip(spacing, us, first, strict=True)])
    lo = np.concatenate([s[:-1] for s, _, _ in spacing])
    hi = np.concatenate([s[1:] for s, _, _ in spacing])
    coef = _interval_coefficients(np.concatenate([P[:-1] for P in Ps]),
                                  np.concatenate([P[1:] for P in Ps]),
                                  np.concatenate([M[:-1] for M in Ms]),
                                  np.concatenate([M[1:] for M in Ms]),
                                  np.concatenate([h for h, _ in gaps])[:, None])
    dense = _cubic(coef[k], np.concatenate(us), lo[k], hi[k])
    ends = np.cumsum([len(u) for u in us])[:-1]
    return [Contour(points=P, weights=w, dense=d, reversed=rev)
            for (P, rev), (_, w, _), d in zip(checked, spacing, np.split(dense, ends),
                                              strict=True)]


def extend_ends(dense: np.ndarray, length_mm: float) -> np.ndarray:
    """``dense`` with straight continuations of ``length_mm`` beyond both ends.

    Model points just past an end of the target are then measured against the target's own
    continuation (zero for a model that continues it smoothly) rather than against its end
    point, which would pull the model back from the end.
    """
    step = float(np.mean(np.linalg.norm(np.diff(dense, axis=0), axis=1)))
    k = max(1, int(np.ceil(length_mm / step)))
    t0 = dense[0] - dense[1]
    t1 = dense[-1] - dense[-2]
    t0 /= np.linalg.norm(t0)
    t1 /= np.linalg.norm(t1)
    u = step * np.arange(k, 0, -1)[:, None]
    head = dense[0] + u * t0
    tail = dense[-1] + u[::-1] * t1
    return np.concatenate([head, dense, tail])
