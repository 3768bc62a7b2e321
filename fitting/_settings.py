"""The fit's settings: its constants (scales, weights, tolerances, the policy's factors) and the
checks of its options.

Every other stage module reads its numbers from here, so a setting has one home.
"""

from __future__ import annotations

import math

import numpy as np

from jtongue import InputError
from jtongue.model import FIELD_INFO, FIELDS

#: Fields a fit moves by default: tip position, median lengths and angles, thickness.
#: Those are what a midsagittal contour determines (see docs/fitting.md: identifiability).
DEFAULT_FREE: tuple[str, ...] = ("x0", "y0", "l1", "l2", "l3", "a1", "a2", "a3", "V0")

#: Typical scale of each field in solver units (log-units for positive fields), and the width
#: of the prior: columns of the one field table, :data:`jtongue.model.FIELD_INFO`.
_SCALE = {k: f.fit_scale for k, f in FIELD_INFO.items()}
#: Prior: weight per unit of (scaled) deviation from the neutral tongue; none on the position.
PRIOR_WEIGHT = 0.01
_PRIOR_SIGMA = {k: f.prior_sigma for k, f in FIELD_INFO.items()}
#: Softness (mm) of the target-extent mask and of the palate penalty.
EXTENT_SOFTNESS_MM = 1.0
#: Length (mm) of the zone at each end of the target where the extent test applies.
END_ZONE_MM = 5.0
PALATE_WEIGHT = 10.0
PALATE_SOFTNESS_MM = 0.3

#: Newton steps of the target -> surface projection, and its convergence threshold (mm).
_PROJECTION_STEPS = 10
PROJECTION_TOL_MM = 1e-6
#: |h| (mm) below which, at every point, the projection stops before its last step.
_PROJECTION_EXIT_MM = 1e-10

SOLVERS = ("levenberg-marquardt", "gauss-newton", "bfgs")
#: Solver tolerances (optimistix's Cauchy criterion on the scaled variables and the loss).
RTOL = 1e-5
ATOL = RTOL
#: Initial trust-region step size of the Levenberg-Marquardt solver (its damping is the
#: inverse: 0.1 in the units of the scaled residuals and variables), and the ratios of actual
#: to predicted reduction below which the trust region shrinks and above which it grows
#: (Moré's classical 0.25 and 0.75).  With optimistix's defaults (1; 0.01 and 0.99) the damping
#: stays so high that fits creep along the contour's weakly determined directions: on 81 noisy
#: contours 34 % more steps, the slowest fit capped at 256 steps instead of 70, and the same or
#: higher RMS (docs/fitting.md, Solvers).
LM_INITIAL_STEP = 10.0
LM_CUTOFFS = (0.25, 0.75)

#: Contours per device solved together by :func:`fitting.fit_contours` (one vmapped program).
BATCH_CHUNK = 16
#: Fits that :func:`fitting.fit_contours` solves side by side (the vmapped lanes of one
#: program; fewer in a shorter queue), and the padded lengths of its queues (one compiled
#: program each, so few of them).  A step of 4 lanes costs about 40 % of a step of 16, so a
#: queue of a few fits (restarts, small batches) runs on 4.
QUEUE_LANES = BATCH_CHUNK
QUEUE_SIZES = (4, 32, 64)

#: A fit from the automatic initial pose is solved again from the other candidate pose when
#: its two-sided RMS exceeds this many times its :attr:`FitResult.noise_mm` (and
#: :data:`RESTART_FLOOR_MM`), or when it did not converge.
RESTART_FACTOR = 1.5
RESTART_FLOOR_MM = 0.05
#: With ``tip="auto"``, a fit that took the contour to reach the tip and ends above this many
#: times its noise estimate (a good fit ends at 0.8-1.0 times) is solved again as a contour
#: without the tip: a contour cut where the blade already curls down reads as reaching the
#: tip, and the fit then closes the model's tip at the cut.
TIP_RETRY_FACTOR = 1.2
#: Mean point spacing (mm) above which the noise estimate cannot tell a misfit from noise
#: (successive points are too far apart for a smooth misfit to cancel in their differences), so
#: ``tip="auto"`` tries a contour read as reaching the tip without it as well, whatever its RMS.
SPARSE_SPACING_MM = 2.5
#: The contour is then solved once more as it reads, from the other hypothesis's result (that
#: fit may only have found the way out of a wrong minimum); the other hypothesis is kept when
#: its fit converged and its two-sided RMS is at least this factor lower than the better fit
#: of the contour as it reads.  (Not only when it reaches the noise: a drawn outline is all but
#: noiseless, and its misfit is the model's.)
TIP_SWITCH_FACTOR = 1.25

TIP_MODES = ("auto", "visible", "missing")


def check_solver(solver: str) -> None:
    """Raise :class:`~jtongue.InputError` unless ``solver`` is one of :data:`SOLVERS`."""
    if solver not in SOLVERS:
        raise InputError(f"unknown solver {solver!r}; use one of {', '.join(SOLVERS)}")


def check_tip(tip: str) -> None:
    """Raise :class:`~jtongue.InputError` unless ``tip`` is one of :data:`TIP_MODES`."""
    if tip not in TIP_MODES:
        raise InputError(f"tip must be one of {TIP_MODES}, got {tip!r}")


def check_max_steps(max_steps: object) -> None:
    """Raise :class:`~jtongue.InputError` unless ``max_steps`` is a positive integer."""
    # at least one step: the results are read from the solver state after its first step
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise InputError(f"max_steps must be a positive integer, got {max_steps!r}")


def check_prior_weight(prior_weight: object) -> None:
    """Raise :class:`~jtongue.InputError` unless ``prior_weight`` is a finite number >= 0."""
    try:
        w = float(prior_weight)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        w = math.nan
    if isinstance(prior_weight, bool) or not (math.isfinite(w) and w >= 0):
        raise InputError(f"prior_weight must be a finite number >= 0, got {prior_weight!r}")


def check_free(free: object) -> tuple[str, ...]:
    """The free fields named by ``free`` (None: :data:`DEFAULT_FREE`; a sequence or a
    comma-separated string) in canonical order, or :class:`~jtongue.InputError`."""
    if free is None:
        return DEFAULT_FREE
    if isinstance(free, str):
        free = [f.strip() for f in free.split(",") if f.strip()]
    free = tuple(free)  # type: ignore[arg-type]
    unknown = [k for k in free if k not in FIELDS]
    if unknown:
        raise InputError(f"free: unknown ShapeParams field(s) {unknown}; valid: {list(FIELDS)}")
    if not free:
        raise InputError("free: name at least one ShapeParams field to fit")
    if len(set(free)) != len(free):
        raise InputError(f"free: fields repeated in {list(free)}")
    return tuple(k for k in FIELDS if k in free)  # canonical order: one compile per set
