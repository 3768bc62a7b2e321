"""Contour input: validation, orientation and resampling of measured sagittal outlines."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

#: Fewest points a contour may have.
MIN_POINTS = 10
#: Extents (mm) outside which a tongue contour in millimetres is implausible.
PLAUSIBLE_EXTENT_MM = (20.0, 250.0)


def natural_cubic_spline(s: np.ndarray, P: np.ndarray, s_new: np.ndarray) -> np.ndarray:
    """Natural cubic spline through ``P`` (n, d) at increasing knots ``s``, evaluated at ``s_new``.

    The same interpolant as ``scipy.interpolate.CubicSpline(s, P, bc_type="natural")``, solved
    here with the tridiagonal (Thomas) recurrence so that reading a contour does not import
    SciPy.
    """
    s = np.asarray(s, dtype=float)
    P = np.asarray(P, dtype=float)
    n = len(s)
    h = np.diff(s)
    slope = np.diff(P, axis=0) / h[:, None]
    M = np.zeros_like(P)  # second derivatives; zero at both ends (natural)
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
    k = np.clip(np.searchsorted(s, s_new, side="right") - 1, 0, n - 2)
    a = s_new - s[k]
    b = s[k + 1] - s_new
    hk = h[k][:, None]
    a, b = a[:, None], b[:, None]
    return ((M[k] * b ** 3 + M[k + 1] * a ** 3) / (6.0 * hk)
            + (P[k] / hk - M[k] * hk / 6.0) * b + (P[k + 1] / hk - M[k + 1] * hk / 6.0) * a)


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


def _segments_intersect(P: np.ndarray, min_gap_mm: float = 5.0) -> tuple[int, int] | None:
    """First pair of crossing segments of polyline P more than ``min_gap_mm`` apart."""
    a, b = P[:-1], P[1:]
    n = len(a)
    if n < 3:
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
    P = np.asarray(contour_mm, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2:
        raise ValueError(f"{name}: expected an (N, 2) array of x_mm, y_mm, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        bad = int(np.argmax(~np.all(np.isfinite(P), axis=1)))
        raise ValueError(f"{name}: point {bad} is not finite ({P[bad].tolist()})")
    step = np.linalg.norm(np.diff(P, axis=0), axis=1)
    if np.any(step == 0):
        n_dup = int(np.sum(step == 0))
        warnings.warn(f"{name}: dropped {n_dup} repeated consecutive point(s)", ContourWarning,
                      stacklevel=2)
        P = P[np.concatenate([[True], step > 0])]
    if len(P) < MIN_POINTS:
        raise ValueError(f"{name}: needs at least {MIN_POINTS} distinct points, got {len(P)}")
    order = np.lexsort((P[:, 1], P[:, 0]))
    if np.any(np.all(P[order[1:]] == P[order[:-1]], axis=1)):
        raise ValueError(f"{name}: a point occurs twice along the contour; points must be "
                         "ordered from one end to the other without revisiting")
    cross = _segments_intersect(P)
    if cross is not None:
        i, j = cross
        raise ValueError(
            f"{name}: the polyline crosses itself (segments {i}-{i + 1} and {j}-{j + 1}); "
            "points must be ordered along the contour"
        )
    extent = float(np.max(np.ptp(P, axis=0)))
    lo, hi = PLAUSIBLE_EXTENT_MM
    if not lo <= extent <= hi:
        hint = " (is it in cm?)" if extent < lo else " (is it in pixels or um?)"
        warnings.warn(
            f"{name}: extent {extent:.3g} is implausible for a tongue contour in mm{hint}",
            ContourWarning, stacklevel=2,
        )
    rev = bool(P[0, 0] > P[-1, 0])
    if rev:
        P = P[::-1].copy()
    step = np.linalg.norm(np.diff(P, axis=0), axis=1)
    share = np.concatenate([[step[0] / 2], (step[:-1] + step[1:]) / 2, [step[-1] / 2]])
    weights = share / share.mean()
    s = np.concatenate([[0.0], np.cumsum(step)])
    m = max(int(np.ceil(s[-1] / 0.5)) + 1, 2 * len(P))
    dense = natural_cubic_spline(s, P, np.linspace(0.0, s[-1], m))
    return Contour(points=P, weights=weights, dense=dense, reversed=rev)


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
