"""Synthetic tongue contours: figure-4 vowel outlines, their images, and a digitiser.

* Model side: :func:`model_contour` (the dorsal outline of a model tongue) and
  :func:`random_params` (random plausible shape parameters), :func:`vowel_sequence` (an
  ultrasound-like sequence through the vowel presets, with noise).
* Figure 4: :func:`vowel_outline` / :func:`vowel_outlines`, seven vowel tracings drawn
  independently of the model; :func:`write_dataset` renders them as clean and degraded images
  with sidecar JSONs; :func:`dataset_path` finds the committed copy.
* Digitising: :func:`digitize` (image -> (N, 2) mm, root -> tip) and :func:`trace` (the same
  with details), :func:`digitize_all` (every curve of a published-style figure: frame, ticks,
  labels, caption and legend ignored); :class:`Calibration` (sidecar, known points
  :meth:`Calibration.from_points`, axis ticks :func:`calibration_from_ticks`, found with
  :func:`find_axes_frame`);
  :func:`curve_distance` compares a contour with its ground truth.
* Figures: :func:`make_figure` draws published-style test figures (clean or scanned) with
  their truth.
"""

from . import maeda as maeda
from .axes import AxesFrame, calibration_from_ticks, find_axes_frame
from .calibration import Calibration, calibration_from_cli, sidecar_path
from .dataset import IMAGE_NAMES, dataset_path, load_truth, write_dataset
from .degrade import Degradation, random_degradation
from .digitize import Trace, digitize, digitize_all, trace
from .figures import Figure, FigureCurve, make_figure
from .metrics import CurveDistance, curve_distance, point_to_polyline
from .model import model_contour, random_params, vowel_sequence
from .outlines import CONTROL_POINTS, FIGURE4_VOWELS, VOWEL_ORDER, vowel_outline, vowel_outlines

__all__ = [
    "AxesFrame",
    "CONTROL_POINTS",
    "Calibration",
    "CurveDistance",
    "Degradation",
    "Figure",
    "FigureCurve",
    "FIGURE4_VOWELS",
    "IMAGE_NAMES",
    "Trace",
    "VOWEL_ORDER",
    "calibration_from_cli",
    "calibration_from_ticks",
    "curve_distance",
    "dataset_path",
    "digitize",
    "digitize_all",
    "find_axes_frame",
    "load_truth",
    "maeda",
    "make_figure",
    "model_contour",
    "point_to_polyline",
    "random_degradation",
    "random_params",
    "sidecar_path",
    "trace",
    "vowel_outline",
    "vowel_outlines",
    "vowel_sequence",
    "write_dataset",
]
