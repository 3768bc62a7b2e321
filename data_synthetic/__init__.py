"""Synthetic tongue contours: figure-4 vowel outlines, their images, and a digitiser.

* Model side: :func:`model_contour` (the dorsal outline of a model tongue) and
  :func:`random_params` (random plausible shape parameters), :func:`vowel_sequence` (an
  ultrasound-like sequence through the vowel presets, with noise).
* Figure 4: :func:`vowel_outline` / :func:`vowel_outlines`, seven vowel tracings drawn
  independently of the model; :func:`write_dataset` renders them as clean and degraded images
  with sidecar JSONs; :func:`dataset_path` finds the committed copy.
* Digitising: :func:`digitize` (image -> (N, 2) mm, root -> tip) and :func:`trace` (the same
  with details); :func:`curve_distance` compares a contour with its ground truth.
"""

from . import maeda as maeda
from .calibration import Calibration, sidecar_path
from .dataset import IMAGE_NAMES, dataset_path, load_truth, write_dataset
from .degrade import Degradation, random_degradation
from .digitize import Trace, digitize, trace
from .metrics import CurveDistance, curve_distance, point_to_polyline
from .model import model_contour, random_params, vowel_sequence
from .outlines import CONTROL_POINTS, FIGURE4_VOWELS, VOWEL_ORDER, vowel_outline, vowel_outlines

__all__ = [
    "CONTROL_POINTS",
    "Calibration",
    "CurveDistance",
    "Degradation",
    "FIGURE4_VOWELS",
    "IMAGE_NAMES",
    "Trace",
    "VOWEL_ORDER",
    "curve_distance",
    "dataset_path",
    "digitize",
    "load_truth",
    "maeda",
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
