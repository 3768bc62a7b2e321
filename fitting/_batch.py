"""The batch path: the stages of many contours solved in queues (one device) or chunks
(several), round by round, pipelined with the host work of the next queue."""

from __future__ import annotations

import math

import jax
import numpy as np

from jtongue.geometry import Palate
from jtongue.model import ShapeParams

from . import _policy
from ._cache import run
from ._contour import prepare_contours
from ._policy import Stage, Track
from ._problem import _problems, _spec, fit_polyline, host_palate, is_symmetric, padded_length
from ._programs import SolveOutput
from ._result import FitResult, finish
from ._settings import BATCH_CHUNK, QUEUE_SIZES


def fit_batch(batch: list, first: int, init: ShapeParams | None, free: tuple[str, ...],
              palate: Palate | None, solver: str, tip: str, max_steps: int,
              progress: bool = False) -> list[FitResult]:
    """:func:`fitting.fit_contours` in this process on checked options; ``batch[k]`` is called
    contour ``first + k`` in messages (a worker's share)."""
    contours = prepare_contours(batch, [f"contour {first + i}" for i in range(len(batch))])
    palate = host_palate(palate)
    # initial poses from the contours keep the default (symmetric) lateral fields
    spec = _spec(free, init is None or is_symmetric(init), palate is not None)
    nt = padded_length(max(len(c.points) for c in contours))
    polylines = [fit_polyline(c) for c in contours]
    nd = padded_length(max(len(D) for _, D in polylines))
    n_dev = jax.device_count()
    n = len(contours)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, desc="fitting", unit="contour")
    # One device: queues of up to QUEUE_SIZES[-1] fits, whose lanes take the next fit as soon
    # as theirs has ended.  Several: fixed chunk sizes (powers of two up to BATCH_CHUNK per
    # device), each device solving its share.  Either way a few compiled programs serve every
    # batch length, and the progress bar moves queue by queue (chunk by chunk).
    queued = n_dev == 1
    if queued:
        # at least two queues, so that the host work of the next one runs while one is solved
        size = QUEUE_SIZES[-1] if n >= 2 * QUEUE_SIZES[-1] else QUEUE_SIZES[-2]
    else:
        size = n_dev * min(BATCH_CHUNK, 1 << math.ceil(math.log2(max(1, -(-n // n_dev)))))
    per = size // n_dev
    # XLA's CPU host devices were seen to stall when running these programs concurrently
    # (jax 0.10), so there each device's share is finished before the next one is started.
    serial = n_dev > 1 and jax.default_backend() == "cpu"
    tracks = [Track(c, tip, init) for c in contours]

    def dispatch(items):
        """Start solving ``items`` ((contour, stage) pairs, at most one chunk)."""
        idx = [i for i, _ in items]
        mode = [tracks[i].mode(st) for i, st in items]
        poses, alt_poses = zip(*_policy.starts([(tracks[i], st) for i, st in items], free),
                               strict=True)
        # padding rows repeat the last real one (never solved in a queue)
        q = len(items)
        if queued and q > 1:
            q = next(k for k in QUEUE_SIZES if k >= len(items))
        elif not queued:
            q = size
        stacked = _problems([contours[i] for i in idx], poses, spec, palate, nt, nd, mode,
                            alts=alt_poses, polylines=[polylines[i] for i in idx])
        if q > len(items):
            rows = np.minimum(np.arange(q), len(items) - 1)
            stacked = jax.tree_util.tree_map(lambda x: x[rows], stacked)
        if queued and len(items) == 1:  # the single-fit program: a quarter of the lanes
            one = jax.tree_util.tree_map(lambda x: x[0], stacked)
            return items, [run("one", spec, one, solver, max_steps)], (poses, mode, True)
        if queued:
            job = (stacked, np.asarray(len(idx)), np.asarray(max_steps))
            parts = [run("queue", spec, job, solver, None)]  # asynchronous
            return items, parts, (poses, mode, False)
        parts = []
        for d, dev in enumerate(jax.devices()):
            share = jax.tree_util.tree_map(lambda x, d=d: x[d * per:(d + 1) * per], stacked)
            if n_dev > 1:
                share = jax.device_put(share, dev)
            part = run("batch", spec, share, solver, max_steps)  # asynchronous
            if serial:
                jax.block_until_ready(part)
            parts.append(part)
        return items, parts, (poses, mode, False)

    def collect(items, parts: list[SolveOutput], how):
        poses, mode, single = how
        if single:
            out = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], parts[0])
        else:
            out = jax.tree_util.tree_map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]),
                                         *parts)
        # the Jacobians' SVDs in one call (their padding rows are zero, so the singular
        # values and vectors are those of the contours' own rows)
        J = out.jacobian[: len(items)]
        good = np.all(np.isfinite(J), axis=(1, 2))
        _, sv, vt = np.linalg.svd(np.where(good[:, None, None], J, 0.0), full_matrices=False)
        for lane, (i, st) in enumerate(items):
            r = finish(contours[i], poses[lane], spec, free, out, 0.0, mode[lane] == "visible",
                       svd=(sv[lane], vt[lane]) if good[lane] else None, lane=lane)
            tracks[i].record(st, r)
            if bar is not None and st == Stage.FIRST:
                bar.update(1)

    def advance(items):
        """The next stages after a round that solved ``items``."""
        stages: dict = {}
        for i, st in items:
            stages.setdefault(i, set()).add(st)
        return sorted((i, st) for i, done in stages.items()
                      for st in tracks[i].next(done, together=True))

    def run_all(items):
        # Pipelined: the next chunk's initial poses and problems are built, and the previous
        # chunk's results finished, while a chunk is being solved.
        pending = None
        for s in range(0, len(items), size):
            nxt = dispatch(items[s:s + size])
            if pending is not None:
                collect(*pending)
            pending = nxt
        if pending is not None:
            collect(*pending)

    todo = [(i, Stage.FIRST) for i in range(n)]
    while todo:
        run_all(todo)
        todo = advance(todo)
    if bar is not None:
        bar.close()
    return [t.result() for t in tracks]
