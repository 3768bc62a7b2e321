"""Distances between polylines, for judging a digitised contour against its ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jtongue import InputError


def point_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (same unit as the input) from each point to the nearest segment of a polyline.

    Parameters
    ----------
    points : (N, 2) array
    polyline : (M, 2) array, M >= 2

    Returns
    -------
    (N,) array
    """
    p = np.asarray(points, dtype=float)
    a = np.asarray(polyline, dtype=float)[:-1]
    b = np.asarray(polyline, dtype=float)[1:]
    if len(a) == 0:
        raise InputError("polyline needs at least 2 points")
    ab = b - a
    best = np.full(len(p), np.inf)
    # chunk over points so that the (N, M) temporaries stay small
    for start in range(0, len(p), 512):
        q = p[start:start + 512, None, :]
        t = np.clip(((q - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0.0, 1.0)
        d = np.linalg.norm(q - (a + t[..., None] * ab), axis=-1)
        best[start:start + 512] = d.min(axis=1)
    return best


@dataclass(frozen=True)
class CurveDistance:
    """Two-sided distance between a digitised curve and the truth (mm).

    ``mean_to_truth`` / ``max_to_truth``: from the digitised points to the true polyline;
    ``mean_from_truth`` / ``max_from_truth``: from the true points to the digitised polyline
    (this side sees missing pieces and short ends).
    """

    mean_to_truth: float
    max_to_truth: float
    mean_from_truth: float
    max_from_truth: float

    @property
    def mean(self) -> float:
        """The larger of the two mean distances."""
        return max(self.mean_to_truth, self.mean_from_truth)

    @property
    def max(self) -> float:
        """The larger of the two maximum distances."""
        return max(self.max_to_truth, self.max_from_truth)


def curve_distance(digitised: np.ndarray, truth: np.ndarray) -> CurveDistance:
    """Both one-sided point-to-polyline distances between two curves."""
    d1 = point_to_polyline(digitised, truth)
    d2 = point_to_polyline(truth, digitised)
    return CurveDistance(float(d1.mean()), float(d1.max()), float(d2.mean()), float(d2.max()))
