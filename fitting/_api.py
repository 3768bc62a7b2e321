"""The public fitting functions: :func:`fit_contour`, :func:`fit_contours`,
:func:`initial_pose`.

Each runs in float64 (a scoped ``jax.enable_x64``, see :func:`jtongue._config.float64`),
whatever the process's own setting.
"""

from __future__ import annotations

import time

import jax
import numpy as np

from jtongue import InputError
from jtongue._config import float64
from jtongue.geometry import Palate
from jtongue.model import ShapeParams

from . import _policy
from ._batch import fit_batch
from ._cache import run
from ._contour import MIN_POINTS, prepare_contour
from ._init import initial_params
from ._policy import Stage, Track
from ._problem import (
    _problem,
    _spec,
    fit_polyline,
    host_palate,
    is_symmetric,
    padded_length,
    tip_visible,
)
from ._result import FitResult, finish
from ._settings import (
    PRIOR_WEIGHT,
    check_free,
    check_max_steps,
    check_prior_weight,
    check_solver,
    check_tip,
)


def _checked_options(init: ShapeParams | None, free, palate: Palate | None, solver: str,
                     tip: str, max_steps: int) -> tuple[tuple[str, ...], Palate | None]:
    """The options :func:`fit_contour` and :func:`fit_contours` share, checked: the free
    fields as a tuple and the palate with float64 NumPy leaves."""
    check_solver(solver)
    check_max_steps(max_steps)
    check_tip(tip)
    free = check_free(free)
    if init is not None:
        init.validate()
    return free, host_palate(palate)


@float64
def initial_pose(contour_mm, *, base: ShapeParams | None = None,
                 fit_thickness: bool = True, tip: str = "auto") -> ShapeParams:
    """The refined starting pose :func:`fit_contour` builds from a contour's own geometry.

    ``base`` supplies the fields the contour does not determine (lateral lengths, coronal
    angles, rho) and the thickness the breakpoint search starts from; default
    :meth:`ShapeParams.default`.  With ``fit_thickness=False`` the pose keeps ``base``'s
    thickness (``V0``), as a fit that holds ``V0`` fixed needs.  ``tip`` as in
    :func:`fit_contour`: for a contour that does not reach the tip, the tip segment reaches
    past its end.  :func:`fit_contour` without ``init`` also tries the unrefined grid-search
    pose and starts from the one with the lower loss.
    """
    contour = prepare_contour(contour_mm)
    return initial_params(contour.dense, base=base, fit_thickness=fit_thickness,
                          tip=tip_visible(contour, tip))


@float64
def fit_contour(contour_mm, init: ShapeParams | None = None, free=None,
                palate: Palate | None = None, solver: str = "levenberg-marquardt", *,
                tip: str = "auto", prior_weight: float = PRIOR_WEIGHT, max_steps: int = 256,
                name: str = "contour", check_orientation: bool = True) -> FitResult:
    """Fit :class:`~jtongue.ShapeParams` to a midsagittal tongue contour.

    Parameters
    ----------
    contour_mm : (N, 2) array_like
        The measured dorsal outline in mm, in any placement (another speaker's frame), ordered
        along the tongue from root to tip or tip to root (the anterior end is the tip).  At least
        10 points; the tip may be missing; uneven spacing is fine.
    init : ShapeParams, optional
        Starting pose.  Default: built from the contour's own geometry (the median chain is the
        contour offset inwards by the surface thickness, split into three segments).
    free : sequence of str or comma-separated str, optional
        The fields the fit may move; default :data:`DEFAULT_FREE`.  Positive fields (lengths,
        rho, V0) are fitted in log space, so they stay positive.
    palate : Palate, optional
        Penalise model outline points outside this palate (in the contour's frame).
    solver : {"levenberg-marquardt", "gauss-newton", "bfgs"}
    tip : {"auto", "visible", "missing"}
        Whether the contour reaches the tip.  When it does, the model's tip must end where the
        contour ends; when it does not (ultrasound), model points past the contour's anterior
        end are not pulled on.  ``"auto"`` decides from the contour's end (see
        :func:`tip_is_visible`).
    prior_weight : float
        Weight of the prior towards the neutral tongue (per scaled unit of deviation).  The
        default is weak enough not to bias what the contour determines (noiseless fits recover
        parameters to 1e-4); larger values keep poorly determined shapes closer to neutral.
    check_orientation : bool
        Refuse a contour that looks mirrored (tip to the left, :func:`fitting.orient_contour`
        flips it); with a palate, warn (and add to ``notes``) when the fitted tongue leaves
        the palate's frame (:func:`fitting._orient.palate_frame_notes`).

    Returns
    -------
    FitResult
        Failure is a value: ``converged=False`` with a ``message``; params are never NaN.
        Without ``init`` there are two candidate poses (grid search and its refinement); the
        fit starts from the one with the lower loss and, when it ends above
        :data:`RESTART_FACTOR` times its own noise estimate (or does not converge), is solved
        again from the other; the better of the two is returned (``starts == 2``).  With
        ``tip="auto"``, a fit that took the tip as visible and ends above
        :data:`TIP_RETRY_FACTOR` times its noise (or whose points lie more than
        :data:`SPARSE_SPACING_MM` apart on average) is also solved as a contour without the
        tip, and a fit that took it as missing and ends above that factor (points no more
        than that apart) is also solved with the tip held (see :data:`TIP_SWITCH_FACTOR`);
        ``tip_visible`` says which the result holds.

    Raises
    ------
    jtongue.InputError
        (a ``ValueError``) For bad input (too few points, NaN/inf, a self-crossing polyline,
        unknown fields, solver or tip mode, a bad step limit, prior weight or palate), with a
        message naming what is wrong.
    """
    free, palate = _checked_options(init, free, palate, solver, tip, max_steps)
    check_prior_weight(prior_weight)
    if check_orientation:
        _check_orientation(contour_mm, name)
    contour = prepare_contour(contour_mm, name=name)
    track = Track(contour, tip, init)
    # initial poses from the contour keep the default (symmetric) lateral fields
    spec = _spec(free, init is None or is_symmetric(init), palate is not None)
    polyline = fit_polyline(contour)
    n_target, n_dense = padded_length(len(contour.points)), padded_length(len(polyline[1]))

    def solve(stage: Stage, pose: ShapeParams, alt: ShapeParams | None) -> FitResult:
        mode = track.mode(stage)
        prob = _problem(contour, pose, spec, palate, n_target, n_dense, mode, prior_weight,
                        alt, polyline)
        t0 = time.perf_counter()
        out = run("one", spec, prob, solver, max_steps)
        jax.block_until_ready(out)
        return finish(contour, pose, spec, free, out, time.perf_counter() - t0,
                      mode == "visible")

    # the stages one by one (see fitting._policy), each from the results before it
    todo = [Stage.FIRST]
    while todo:
        for stage, (pose, alt) in zip(todo, _policy.starts([(track, st) for st in todo], free),
                                      strict=True):
            track.record(stage, solve(stage, pose, alt))
        todo = track.next(set(todo), together=False)
    result = track.result()
    if check_orientation and palate is not None:
        _frame_notes([result], palate, [name])
    return result


@float64
def fit_contours(batch, init: ShapeParams | None = None, free=None,
                 palate: Palate | None = None, solver: str = "levenberg-marquardt", *,
                 tip: str = "auto", max_steps: int = 256, progress: bool = False,
                 workers: int = 1, check_orientation: bool = True) -> list[FitResult]:
    """Fit many contours at once (an ultrasound sequence) with ``jax.vmap``.

    Parameters
    ----------
    batch : sequence of (N_i, 2) arrays
        The contours; they may have different lengths (padded internally).
    init, free, palate, solver, tip, max_steps
        As :func:`fit_contour`; ``init`` applies to every contour when given.
    progress : bool
        Show a progress bar while the batch is prepared and solved.
    workers : int
        Number of CPU processes that solve the batch (default 1: this process).  With more,
        the batch is split into contiguous shares that the worker processes of an embedded
        Dask ``LocalCluster`` fit (the engine of :func:`fitting.fit_corpus`), each with one
        XLA thread, and the results are gathered in order; they equal those of one process to
        rounding.  A fit program gains little from a second core, so one worker per core is
        the fastest setting for long batches (on 2 cores: 1.3x one process on 64 contours,
        docs/fitting.md).  The cluster is started on first use (several seconds: each worker
        imports JAX and loads the compiled programs from the persistent cache), kept for
        later calls (scaled to another ``workers``) and closed when this process exits or
        :func:`close_workers` is called.  A worker that dies is restarted and its share
        fitted again elsewhere (:class:`fitting._workers.WorkerError` when Dask gives up on
        it).  The workers always run on the CPU.  As with ``multiprocessing``, a script must
        call this under ``if __name__ == "__main__":``.
    check_orientation : bool
        As :func:`fit_contour`, for every contour.

    Returns
    -------
    list of FitResult
        One per contour, in order.  ``seconds`` is the batch's wall time (initial poses,
        solves and results) divided evenly.  Every contour takes the stages of
        :func:`fit_contour` (a restart from the other candidate pose, the retry without the
        tip); the batch solves them in rounds, each round the next stages of every contour
        that has any.

    Notes
    -----
    On one device the batch is solved in queues of 32 contours (64 from 128 contours on), each
    one compiled program of :data:`QUEUE_LANES` vmapped fits whose lanes take the queue's next
    contour as soon as their fit has ended, so a slow fit holds up no others; the next queue's
    initial poses are built while one is solved.  The results equal those of separate solves.
    When several JAX devices exist, the batch is solved in chunks of up to :data:`BATCH_CHUNK`
    contours per device (the last one padded), each chunk split evenly over the devices and every
    device solving its share independently (its own solver loop, no cross-device reductions);
    accelerators run their shares at the same time.  CPU host devices
    (``XLA_FLAGS=--xla_force_host_platform_device_count=N``) run them one after another, as
    concurrent runs of these programs were seen to stall in XLA's CPU runtime (jax 0.10.2).
    """
    # the palate is checked here, and sent to workers as NumPy arrays
    free, palate = _checked_options(init, free, palate, solver, tip, max_steps)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    batch = list(batch)
    if not batch:
        raise InputError("batch: no contours given")
    if check_orientation:
        for i, c in enumerate(batch):
            _check_orientation(c, f"contour {i}")
    options = dict(init=init, free=free, palate=palate, solver=solver, tip=tip,
                   max_steps=max_steps)
    t0 = time.perf_counter()
    if workers > 1:
        from ._workers import fit_in_workers

        results = fit_in_workers(batch, int(workers), options, progress)
    else:
        results = fit_batch(batch, 0, progress=progress, **options)
    seconds = (time.perf_counter() - t0) / len(batch)
    for r in results:
        r.seconds = seconds
    if check_orientation and palate is not None:
        _frame_notes(results, palate, [f"contour {i}" for i in range(len(results))])
    return results


def _check_orientation(contour_mm, source: str) -> None:
    from ._orient import check_orientation

    try:
        points = np.asarray(contour_mm, dtype=float)
    except (TypeError, ValueError):
        return  # prepare_contour names what is wrong
    # a contour that cannot be fitted anyway (too short, not finite) is named by
    # prepare_contour for what is wrong with it, not for its direction
    if points.ndim == 2 and points.shape[1] == 2 and len(points) >= MIN_POINTS \
            and np.all(np.isfinite(points)):
        check_orientation(points, source)


def _frame_notes(results: list[FitResult], palate: Palate, names: list[str]) -> None:
    """Warn (and note on the result) where a fitted tongue left the palate's frame."""
    import warnings

    from ._orient import palate_frame_notes

    for r, n in zip(results, names, strict=True):
        for note in palate_frame_notes(r.model_contour_mm, palate, r.target_mm):
            r.notes.append(note)
            warnings.warn(f"{n}: {note}", UserWarning, stacklevel=3)
