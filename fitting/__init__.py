"""Fitting tongue shape parameters to measured sagittal contours.

Flow: contour (CSV / image) -> :func:`prepare_contour` -> two-sided loss -> optimistix solver
-> :class:`FitResult` -> presets.
"""

from ._contour import Contour, ContourWarning, prepare_contour
from ._fit import DEFAULT_FREE, SOLVERS, FitResult, fit_contour, fit_contours, initial_pose
from ._workers import close_workers

__all__ = [
    "DEFAULT_FREE",
    "SOLVERS",
    "Contour",
    "close_workers",
    "ContourWarning",
    "FitResult",
    "fit_contour",
    "fit_contours",
    "initial_pose",
    "prepare_contour",
]
