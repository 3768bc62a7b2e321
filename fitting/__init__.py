"""Fitting tongue shape parameters to measured sagittal contours.

Flow: contour (CSV / image) -> :func:`prepare_contour` -> two-sided loss -> optimistix solver
-> :class:`FitResult` -> presets.  The stages live in private modules: settings
(``_settings``), the problem and its residuals (``_problem``), the solver programs
(``_programs``) and their compile cache (``_cache``), the restart and tip-hypothesis policy
(``_policy``), the batch scheduler (``_batch``), results (``_result``) and these functions
(``_api``).
"""

from ._api import (
    fit_contour as fit_contour,
    fit_contours as fit_contours,
    initial_pose as initial_pose,
)
from ._contour import (
    Contour as Contour,
    ContourWarning as ContourWarning,
    prepare_contour as prepare_contour,
)
from ._corpus import CorpusSummary as CorpusSummary, fit_corpus as fit_corpus
from ._formants import FormantFit as FormantFit, fit_formants as fit_formants
from ._orient import orient_contour as orient_contour
from ._points import (
    ATTACHMENTS_MM as ATTACHMENTS_MM,
    fit_points as fit_points,
    fit_points_sequence as fit_points_sequence,
)
from ._result import FitResult as FitResult
from ._settings import DEFAULT_FREE as DEFAULT_FREE, SOLVERS as SOLVERS
from ._speaker import (
    SpeakerFit as SpeakerFit,
    fit_speaker as fit_speaker,
    section_distances as section_distances,
    two_sided as two_sided,
)
from ._workers import close_workers as close_workers
from .readers import (
    Frames as Frames,
    SensorRecording as SensorRecording,
    read_contours as read_contours,
    read_frames as read_frames,
    read_sensors as read_sensors,
)

__all__ = [
    "ATTACHMENTS_MM",
    "fit_points",
    "fit_points_sequence",
    "orient_contour",
    "Frames",
    "SensorRecording",
    "read_frames",
    "read_contours",
    "read_sensors",
    "DEFAULT_FREE",
    "SOLVERS",
    "Contour",
    "close_workers",
    "ContourWarning",
    "FitResult",
    "fit_contour",
    "fit_contours",
    "fit_speaker",
    "SpeakerFit",
    "section_distances",
    "two_sided",
    "initial_pose",
    "prepare_contour",
]
