"""``fit_contours(..., workers=N)``: batches fitted by worker processes."""

import numpy as np
import pytest

import data_synthetic
import fitting
from fitting import _workers
from jtongue.model import host_vector


def _batch():
    """Frames of the vowel sequence, one of them cut before the tip (a different pass)."""
    frames = list(data_synthetic.vowel_sequence(6, seed=3)[0])
    frames[4] = frames[4][: int(0.8 * len(frames[4]))]
    return frames


def _same(a, b):
    """The same fit, to rounding (XLA's vectorisation depends on the queue's size): as
    ``fit_contour`` and ``fit_contours`` agree."""
    assert (a.steps, a.starts, a.tip_visible, a.converged) == (
        b.steps, b.starts, b.tip_visible, b.converged)
    for x, y in ((host_vector(a.params), host_vector(b.params)), (a.rms_mm, b.rms_mm),
                 (a.max_mm, b.max_mm), (a.target_to_model_mm, b.target_to_model_mm),
                 (a.model_contour_mm, b.model_contour_mm)):
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-9)


def test_workers_give_the_results_of_one_process_in_order():
    batch = _batch()
    here = fitting.fit_contours(batch)
    there = fitting.fit_contours(batch, workers=2)
    assert len(there) == len(batch)
    for a, b in zip(here, there, strict=True):
        _same(a, b)
        assert b.seconds > 0 and b.free == a.free
    # the workers stay up for the next call, which gives the same again
    alive = [w.proc.pid for w in _workers._POOL]
    assert len(alive) == 2
    again = fitting.fit_contours(batch[:3], workers=2)
    assert [w.proc.pid for w in _workers._POOL] == alive
    for a, b in zip(here[:3], again, strict=True):
        _same(a, b)


def test_workers_name_a_bad_contour_by_its_place_in_the_batch_and_pass_warnings_on():
    batch = _batch() + _batch()[:2]  # 8 contours: shares 0-3 and 4-7
    bad = [np.array(c, dtype=float) for c in batch]
    bad[5][7] = np.nan
    with pytest.raises(ValueError, match=r"contour 5: point 7 is not finite"):
        fitting.fit_contours(bad, workers=2)
    repeated = [np.array(c, dtype=float) for c in batch[:4]]
    repeated[3] = np.insert(repeated[3], 10, repeated[3][10], axis=0)
    with pytest.warns(fitting.ContourWarning, match=r"contour 3: dropped 1 repeated"):
        results = fitting.fit_contours(repeated, workers=2)
    assert all(r.converged for r in results)


def test_a_worker_that_died_is_replaced_and_a_lost_answer_is_an_error():
    batch = _batch()[:2]
    fitting.fit_contours(batch, workers=2)
    victim = _workers._POOL[0]
    victim.proc.kill()
    victim.proc.wait()
    with pytest.raises(_workers.WorkerError, match="ended without answering"):
        victim.call((batch, 0, {}))
    results = fitting.fit_contours(batch, workers=2)  # a new worker takes its place
    assert victim not in _workers._POOL and len(_workers._POOL) == 2
    assert all(r.converged for r in results)
    procs = [w.proc for w in _workers._POOL]
    fitting.close_workers()
    assert _workers._POOL == [] and all(p.poll() is not None for p in procs)


@pytest.mark.parametrize("workers", [0, -2, 1.5, True, "2"])
def test_workers_must_be_a_positive_integer(workers):
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        fitting.fit_contours(_batch()[:1], workers=workers)


@pytest.mark.parametrize("n, workers", [(1, 2), (6, 2), (64, 2), (300, 2), (1000, 2),
                                        (1000, 7), (5, 16)])
def test_shares_cover_the_batch_in_order_and_balance_the_workers(n, workers):
    shares = _workers._shares(n, workers)
    assert shares[0][0] == 0 and shares[-1][1] == n
    assert all(a[1] == b[0] for a, b in zip(shares, shares[1:], strict=False))
    sizes = [b - a for a, b in shares]
    assert min(sizes) > 0 and max(sizes) - min(sizes) <= max(sizes) // 2 + 1
    # one share per worker for short batches; long ones in several rounds (up to four)
    assert len(shares) <= 4 * workers
    if n >= 128 * workers:
        assert len(shares) > workers
