"""The restart and tip-hypothesis policy of a fit, written once for one contour and a batch.

A contour's fit goes through up to five stages.  Each is solved from a pose and with a tip
hypothesis, and its result either becomes its hypothesis's result or is merged with it (the
better of the two, see :func:`better`):

============== ============== ========================================= ==================
stage          tip hypothesis starts from                               result
============== ============== ========================================= ==================
FIRST          as read        the lower-loss of the two candidate poses  the hypothesis's
RESTART        as read        the other candidate pose                   the better
RETRY          the other one  its two candidate poses, as FIRST          the hypothesis's
RETRY_RESTART  the other one  its other candidate pose                   the better
HELD           as read        the other hypothesis's result              the better
============== ============== ========================================= ==================

(With ``init`` given there is one pose per hypothesis, ``init``, and no restarts.)  The rule
that picks the next stages from the results (:meth:`Track.next`):

* a restart when the hypothesis's fit ended badly (:func:`needs_restart`: not converged, or its
  RMS above :data:`RESTART_FACTOR` times its noise) and the other candidate pose differs;
* with ``tip="auto"``, the retry with the other hypothesis when the fit as read (after its
  restart) asks for it (:func:`wants_tip_retry`);
* after the retry (and its restart), HELD when the retry converged.

At the end the result as read is kept unless the other hypothesis explains the contour
clearly better (:func:`tip_choice`).  A batch solves the stages of many contours in rounds; a
first fit that needs a restart and may need the retry has both in the next round (``together``:
the retry does not depend on the restart, only whether it is used does).  One contour takes
them one by one, so it solves no retry that the restart makes unnecessary.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from jtongue.model import ShapeParams, host_vector

from ._contour import Contour
from ._init import initial_candidates_batch
from ._problem import fits_thickness, tip_visible
from ._result import FitResult
from ._settings import (
    RESTART_FACTOR,
    RESTART_FLOOR_MM,
    SPARSE_SPACING_MM,
    TIP_RETRY_FACTOR,
    TIP_SWITCH_FACTOR,
)


class Stage(enum.IntEnum):
    """The stages of a contour's fit, in the order a round solves them."""

    FIRST = 0
    RESTART = 1
    RETRY = 2
    RETRY_RESTART = 3
    HELD = 4


@dataclass(frozen=True)
class StageRule:
    """How a stage is solved and what its result becomes.

    Attributes
    ----------
    other_tip : bool
        Solved with the other tip hypothesis than the contour reads as.
    start : str
        ``"candidates"``: the hypothesis's two candidate poses (the program starts from the
        lower loss; ``init`` when given); ``"other pose"``: the candidate pose the
        hypothesis's fit did not start from; ``"retry result"``: the other hypothesis's fit.
    merge : bool
        The result is merged with the hypothesis's result so far (the better is kept);
        otherwise it becomes that result.
    """

    other_tip: bool
    start: str
    merge: bool


#: The policy's stages (see the module's table).
STAGES: dict[Stage, StageRule] = {
    Stage.FIRST: StageRule(other_tip=False, start="candidates", merge=False),
    Stage.RESTART: StageRule(other_tip=False, start="other pose", merge=True),
    Stage.RETRY: StageRule(other_tip=True, start="candidates", merge=False),
    Stage.RETRY_RESTART: StageRule(other_tip=True, start="other pose", merge=True),
    Stage.HELD: StageRule(other_tip=False, start="retry result", merge=True),
}


def needs_restart(r: FitResult, factor: float = RESTART_FACTOR) -> bool:
    """Whether the fit ``r`` ended badly: not converged, or its two-sided RMS above ``factor``
    times its noise estimate (and :data:`RESTART_FLOOR_MM`)."""
    noise = r.noise_mm if math.isfinite(r.noise_mm) else 0.0
    return not r.converged or r.rms_mm > max(factor * noise, RESTART_FLOOR_MM)


def other_pose(r: FitResult, alt: ShapeParams, ref: ShapeParams) -> ShapeParams | None:
    """The candidate pose ``r`` did not start from (None when both are the same)."""
    a, b = host_vector(alt), host_vector(ref)
    if np.array_equal(a, b):
        return None
    return ref if np.array_equal(host_vector(r.initial_params), a) else alt


def better(a: FitResult, b: FitResult) -> FitResult:
    """The better of two fits of one contour (converged first, then the lower RMS), with the
    solves of both counted."""
    return _counted(a if (a.converged, -a.rms_mm) >= (b.converged, -b.rms_mm) else b, a, b)


def wants_tip_retry(r: FitResult, contour: Contour, seen: bool = True) -> bool:
    """Whether ``tip="auto"`` tries the other tip hypothesis after the fit ``r`` of the one the
    contour reads as (``seen``: reaching the tip).

    Read as reaching the tip: when the fit ends above :data:`TIP_RETRY_FACTOR` times its noise
    estimate, and always for a sparse contour (whose noise estimate cannot tell a misfit from
    noise).  Read as stopping short of it: when the fit ends above that factor and the contour
    is not sparse (a noisy contour that does reach the tip can read as stopping short, and a
    fit without the tip can end in a wrong minimum that the fit with it avoids).
    """
    n = len(contour.points)
    sparse = contour.arc_length / max(n - 1, 1) > SPARSE_SPACING_MM
    if seen:
        return sparse or needs_restart(r, TIP_RETRY_FACTOR)
    return not sparse and needs_restart(r, TIP_RETRY_FACTOR)


def tip_choice(as_read: FitResult, other: FitResult) -> FitResult:
    """The fit of the tip hypothesis the contour reads as, or that of the other when it explains
    the contour clearly better (see :data:`TIP_SWITCH_FACTOR`), with the solves of both
    counted."""
    switch = other.converged and TIP_SWITCH_FACTOR * other.rms_mm < as_read.rms_mm
    return _counted(other if switch else as_read, as_read, other)


def _counted(best: FitResult, a: FitResult, b: FitResult) -> FitResult:
    """``best`` (one of ``a``, ``b``) with the solves and time of both counted."""
    best.starts = a.starts + b.starts
    best.seconds = a.seconds + b.seconds
    return best


class Track:
    """One contour's way through the stages: its candidate poses, the results of both tip
    hypotheses (index 0: as the contour reads, 1: the other) and the rule for what comes next.

    Parameters
    ----------
    contour : Contour
    tip : {"auto", "visible", "missing"}
    init : ShapeParams or None
        The pose every stage starts from (None: the candidate poses and restarts).
    """

    __slots__ = ("contour", "seen", "auto", "init", "candidates", "results", "restart")

    def __init__(self, contour: Contour, tip: str, init: ShapeParams | None) -> None:
        self.contour = contour
        self.seen = tip_visible(contour, tip)  # the contour reads as reaching the tip
        self.auto = tip == "auto"
        self.init = init
        #: per hypothesis: the (grid-search, refined) candidate poses
        self.candidates: list = [None, None]
        self.results: list[FitResult | None] = [None, None]
        #: per hypothesis: the pose its restart starts from
        self.restart: list = [None, None]

    def visible(self, stage: Stage) -> bool:
        """Whether ``stage`` holds the model's tip at the contour's end."""
        return self.seen != STAGES[stage].other_tip

    def mode(self, stage: Stage) -> str:
        """The tip mode ``stage`` is solved with (``"visible"`` or ``"missing"``)."""
        return "visible" if self.visible(stage) else "missing"

    def needs_candidates(self, stage: Stage) -> bool:
        return self.init is None and STAGES[stage].start == "candidates"

    def start(self, stage: Stage) -> tuple[ShapeParams, ShapeParams | None]:
        """The pose ``stage`` starts from and the second pose the program may start from
        instead (None: none)."""
        rule = STAGES[stage]
        h = int(rule.other_tip)
        if rule.start == "candidates":
            if self.init is not None:
                return self.init, None
            alt, ref = self.candidates[h]
            return ref, alt
        if rule.start == "other pose":
            return self.restart[h], None
        return self.results[1].params, None  # the retry's result

    def record(self, stage: Stage, result: FitResult) -> None:
        """Keep the result of ``stage``."""
        rule = STAGES[stage]
        h = int(rule.other_tip)
        self.results[h] = better(self.results[h], result) if rule.merge else result

    def _restart_pose(self, h: int) -> ShapeParams | None:
        """The other candidate pose when the fit of hypothesis ``h`` ended badly, else None."""
        r = self.results[h]
        other = other_pose(r, *self.candidates[h]) if self.init is None else None
        if other is not None and needs_restart(r):
            self.restart[h] = other
            return other
        return None

    def _wants_retry(self) -> bool:
        return self.auto and wants_tip_retry(self.results[0], self.contour, self.seen)

    def _after_retry(self) -> list[Stage]:
        if self._restart_pose(1) is not None:
            return [Stage.RETRY_RESTART]
        return [Stage.HELD] if self.results[1].converged else []

    def next(self, done: set, together: bool) -> list[Stage]:
        """The next stages after the stages ``done`` have been recorded (``together``: a
        restart that may need the retry has the retry beside it)."""
        nxt = []
        if Stage.FIRST in done:
            if self._restart_pose(0) is not None:
                nxt.append(Stage.RESTART)
                if together and self._wants_retry():  # perhaps needed after the restart
                    nxt.append(Stage.RETRY)
            elif self._wants_retry():
                nxt.append(Stage.RETRY)
        if Stage.RESTART in done:
            if Stage.RETRY in done:  # solved beside the restart: kept if still wanted
                if self._wants_retry():
                    nxt += self._after_retry()
                else:
                    self.results[1] = None
            elif self._wants_retry():
                nxt.append(Stage.RETRY)
        elif Stage.RETRY in done:
            nxt += self._after_retry()
        if Stage.RETRY_RESTART in done and self.results[1].converged:
            nxt.append(Stage.HELD)
        return sorted(nxt)

    def result(self) -> FitResult:
        """The contour's fit once no stage is left."""
        if self.results[1] is None:
            return self.results[0]
        return tip_choice(self.results[0], self.results[1])


def starts(items: list[tuple[Track, Stage]],
           free: tuple[str, ...]) -> list[tuple[ShapeParams, ShapeParams | None]]:
    """The poses of ``items`` (see :meth:`Track.start`), the candidate poses of those that
    need them built together."""
    fresh = [(t, st) for t, st in items if t.needs_candidates(st)]
    if fresh:
        cands = initial_candidates_batch([t.contour.dense for t, _ in fresh],
                                         fit_thickness=fits_thickness(free),
                                         tips=[t.visible(st) for t, st in fresh])
        for (t, st), c in zip(fresh, cands, strict=True):
            t.candidates[int(STAGES[st].other_tip)] = c
    return [t.start(st) for t, st in items]
