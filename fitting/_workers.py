"""Worker processes for ``fit_contours(..., workers=N)``.

One process keeps about one core busy with the solve (XLA runs one fit program at a time, and
these small programs gain little from its thread pool), so a long batch is split into
contiguous shares that worker processes fit side by side.  Each worker is a plain Python
process running :func:`_serve` with one XLA thread
(``NPROC=1``) on the CPU; requests and results travel as pickles over its stdin and stdout.
Workers start on first use, are kept for later calls and stop when their stdin closes (this
process exits, or :func:`close_workers`).
"""

from __future__ import annotations

import atexit
import os
import pickle
import queue
import subprocess
import sys
import threading
import warnings
from pathlib import Path

import numpy as np

_ROOT = Path(__file__).resolve().parent.parent
_POOL: list[_Worker] = []
_LOCK = threading.Lock()
_SHARE = 64


class WorkerError(RuntimeError):
    """A worker process ended without answering (it crashed or was killed)."""


class _Worker:
    def __init__(self) -> None:
        env = dict(os.environ)
        env["NPROC"] = "1"  # one XLA thread: the other cores belong to the other workers
        env["JAX_PLATFORMS"] = "cpu"
        env["PYTHONPATH"] = os.pathsep.join(
            [str(_ROOT), *([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])])
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from fitting._workers import _serve; _serve()"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def call(self, request):
        try:
            pickle.dump(request, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.proc.stdin.flush()
            return pickle.load(self.proc.stdout)
        except (EOFError, OSError, pickle.UnpicklingError) as e:
            code = self.proc.wait()
            raise WorkerError(f"a fitting worker process ended without answering "
                              f"(exit code {code})") from e

    def close(self) -> None:
        try:
            self.proc.stdin.close()
            self.proc.wait(timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait()


def close_workers() -> None:
    """Stop the worker processes of :func:`fitting.fit_contours` (started with ``workers``).

    They are stopped anyway when this process exits; a later call with ``workers`` starts new
    ones.
    """
    with _LOCK:
        while _POOL:
            _POOL.pop().close()


atexit.register(close_workers)


def _shares(n: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous ``(start, stop)`` shares: one per worker for short batches, up to four per
    worker for long ones (a worker that is done early takes the next share)."""
    rounds = max(1, min(4, n // (_SHARE * workers)))
    size = -(-n // (workers * rounds))
    return [(s, min(n, s + size)) for s in range(0, n, size)]


def fit_in_workers(batch: list, workers: int, options: dict, progress: bool) -> list:
    """Fit ``batch`` with :func:`fitting._batch.fit_batch` in ``workers`` processes."""
    shares = _shares(len(batch), workers)
    with _LOCK:
        _POOL[:] = [w for w in _POOL if w.alive()]
        while len(_POOL) < min(workers, len(shares)):
            _POOL.append(_Worker())
        pool = _POOL[:min(workers, len(shares))]
        todo: queue.SimpleQueue = queue.SimpleQueue()
        for share in shares:
            todo.put(share)
        done: queue.SimpleQueue = queue.SimpleQueue()
        stop = threading.Event()

        def serve(worker: _Worker) -> None:
            try:
                while not stop.is_set():
                    try:
                        a, b = todo.get_nowait()
                    except queue.Empty:
                        return
                    try:
                        reply = worker.call((batch[a:b], a, options))
                    except WorkerError as e:
                        reply = ("error", e, [])
                    if reply[0] == "ok":  # here, while the other workers are still fitting
                        reply = ("ok", _unpack(reply[1]), reply[2])
                    done.put((a, b, *reply))
                    if reply[0] == "error":
                        stop.set()  # no new shares: the first error is raised
            finally:
                done.put(None)  # this worker is done

        threads = [threading.Thread(target=serve, args=(w,), daemon=True) for w in pool]
        for t in threads:
            t.start()
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(batch), desc="fitting", unit="contour")
        replies = {}
        running = len(threads)
        while running:
            item = done.get()
            if item is None:
                running -= 1
                continue
            a, b, kind, value, caught = item
            replies[a] = (kind, value, caught)
            if bar is not None and kind == "ok":
                bar.update(b - a)
        if bar is not None:
            bar.close()
        for t in threads:
            t.join()
    for a in sorted(replies):  # warnings as one process would give them, in contour order
        for message, category in replies[a][2]:
            warnings.warn(message, category, stacklevel=3)
    for a in sorted(replies):
        kind, value, _ = replies[a]
        if kind == "error":
            raise value
    results = []
    for a, _ in shares:
        results.extend(replies[a][1])
    return results


#: The parameter sets of a result, sent as vectors: pickling every 0-d leaf of a ShapeParams
#: took half the time of sending a share's results.
_PARAM_FIELDS = ("params", "initial_params")


def _pack(results: list) -> dict:
    """A share's results as one table: per field, the arrays of all results concatenated (and
    their lengths), or the list of values.  Pickling a few long arrays costs far less than
    pickling many short ones."""
    from jtongue.model import host_vector

    rows = [dict(vars(r)) for r in results]
    for row in rows:
        for k in _PARAM_FIELDS:
            row[k] = host_vector(row[k])
    table = {}
    for k in rows[0] if rows else ():
        vals = [row[k] for row in rows]
        if all(isinstance(v, np.ndarray) and v.ndim >= 1 for v in vals) and len(
                {(v.dtype, v.shape[1:]) for v in vals}) == 1:
            table[k] = ("arrays", np.concatenate(vals), [len(v) for v in vals])
        else:
            table[k] = ("values", vals)
    return {"n": len(rows), "fields": table}


def _unpack(packed: dict) -> list:
    """The results of :func:`_pack`'s table."""
    from jtongue.model import host_params

    from ._result import FitResult

    n = packed["n"]
    cols = {}
    for k, entry in packed["fields"].items():
        if entry[0] == "arrays":
            cols[k] = np.split(entry[1], np.cumsum(entry[2])[:-1]) if n else []
        else:
            cols[k] = entry[1]
    for k in _PARAM_FIELDS:
        if k in cols:
            cols[k] = [host_params(v, validate=False) for v in cols[k]]
    return [FitResult(**{k: cols[k][i] for k in cols}) for i in range(n)]


def _serve() -> None:
    """A worker's loop: read ``(contours, first, options)``, answer ``(kind, value, warnings)``
    with ``kind`` "ok" (the results) or "error" (the exception), until stdin closes."""
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed goes to stderr, not into the replies
    inp = sys.stdin.buffer
    import jtongue

    # a process the library owns: float64 and the persistent compilation cache for all of it
    jtongue.configure()
    from ._batch import fit_batch

    while True:
        try:
            batch, first, options = pickle.load(inp)
        except EOFError:
            return
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                reply = ("ok", _pack(fit_batch(batch, first, **options)))
            except Exception as e:  # noqa: BLE001 - handed to the caller, who raises it
                reply = ("error", e)
        notes = [(str(w.message), w.category) for w in caught]
        try:
            data = pickle.dumps((*reply, notes), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as e:  # noqa: BLE001 - something in the reply does not pickle
            what = reply[1] if reply[0] == "error" else e
            data = pickle.dumps(("error", RuntimeError(f"{type(what).__name__}: {what}"), []))
        out.write(data)
        out.flush()
