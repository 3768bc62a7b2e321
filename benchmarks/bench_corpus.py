"""Corpus fits: ``jtongue corpus fit`` (Dask) against ``fit_contours(workers=N)`` (the
process pool of ``fitting._workers``) on the same frames, reading and writing included.

* a corpus of ``--frames`` frames (default 2048) in files of 256 frames, alternately our CSV
  (``x_mm,y_mm,frame``) and GetContours long exports, each frame a shape through the vowels
  with its own 0.3 mm noise;
* ``jtongue corpus fit DIR --out ... --workers N`` as a command (a fresh process: cluster start
  and the workers' warm-up included), and its own throughput (the summary's frames/s, from
  the first chunk submitted to the last partition written);
* ``fit_corpus`` on a LocalCluster started and warmed beforehand, and ``fit_contours(...,
  workers=N)`` on warm workers, each reading every file (``read_contours``) and writing one
  Parquet file: the two engines' throughputs, alternating, and their ratio;
* the share of the workers' time spent inside fits (``CorpusSummary.busy``): what scheduling,
  transfers, reading and writing leave;
* peak memory: the client's peak RSS, and the largest worker RSS seen (sampled every 0.2 s).

``--memory 1000,10000,30000``: the flat-memory check instead.  For each corpus size, the
command ``jtongue corpus fit`` runs (real fits, nothing left out) while a thread samples with
psutil, every 0.2 s, the RSS of the client (the command's process) and of each of its
descendants (the LocalCluster's worker processes), and counts the partitions written so far.
Per size: the client's and the largest worker's peak RSS, the client's peak over the first
and the second half of the frames (a client that held every frame would grow between the
halves, and from size to size), and ``peak_in_flight`` / ``peak_frames_held`` of the
summary (chunks and frames the client held at once).

Run ``python benchmarks/bench_corpus.py [--frames N] [--workers N] [--repeat K]`` or
``python benchmarks/bench_corpus.py --memory 1000,10000 [--workers N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import data_synthetic
import fitting
from _common import ROOT, table
from fitting import _corpus
from fitting.readers import read_contours, write_contours_csv

PER_FILE = 256


def make_corpus(folder: Path, n: int) -> list[Path]:
    from reader_samples import write_getcontours  # with the tests (on the path via _common)

    shapes = data_synthetic.vowel_sequence(32, noise_mm=0.0, seed=7)[0]
    rng = np.random.default_rng(7)
    files = []
    for f, start in enumerate(range(0, n, PER_FILE)):
        frames = {str(i): shapes[(start + i) % len(shapes)]
                  + rng.normal(0.0, 0.3, shapes[(start + i) % len(shapes)].shape)
                  for i in range(min(PER_FILE, n - start))}
        if f % 2 == 0:
            path = folder / f"take{f:04d}.csv"
            write_contours_csv(frames, path)
        else:
            path = write_getcontours(folder / f"take{f:04d}.txt", frames)
        files.append(path)
    return files


class _Sampler:
    """Calls ``sample()`` every ``period`` s in a thread while the ``with`` block runs (a
    process that has ended between two samples is skipped)."""

    period = 0.2

    def __init__(self):
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def sample(self) -> None:
        raise NotImplementedError

    def _run(self):
        import psutil

        while not self._stop.is_set():
            try:
                self.sample()
            except psutil.Error:
                pass  # the process has ended
            self._stop.wait(self.period)

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()


class RssSampler(_Sampler):
    """Largest RSS of the processes below this one (the workers), sampled in a thread."""

    def __init__(self, pid: int | None = None):
        import psutil

        super().__init__()
        self.proc = psutil.Process(pid or os.getpid())
        self.peak_children = 0
        self.peak_self = 0

    def sample(self) -> None:
        self.peak_self = max(self.peak_self, self.proc.memory_info().rss)
        for c in self.proc.children(recursive=True):
            self.peak_children = max(self.peak_children, c.memory_info().rss)


class TreeSampler(_Sampler):
    """RSS of one process (the client) and of each of its descendants (the workers), and the
    partitions written to ``out``, sampled every ``period`` s in a thread."""

    def __init__(self, pid: int, out: Path, period: float = 0.2):
        import psutil

        super().__init__()
        self.proc = psutil.Process(pid)
        self.out, self.period = out, period
        self.samples: list[tuple[float, int, int, int]] = []  # (t, parts, client, max worker)
        self.peak_worker: dict[int, int] = {}
        self._t0 = time.perf_counter()

    def sample(self) -> None:
        import psutil

        client = self.proc.memory_info().rss
        workers = 0
        for c in self.proc.children(recursive=True):
            try:
                rss = c.memory_info().rss
            except psutil.Error:
                continue
            self.peak_worker[c.pid] = max(self.peak_worker.get(c.pid, 0), rss)
            workers = max(workers, rss)
        parts = len(list(self.out.glob("part-*.parquet"))) if self.out.exists() else 0
        self.samples.append((time.perf_counter() - self._t0, parts, client, workers))

    def halves(self, parts: int) -> tuple[int, int]:
        """The client's peak RSS while the first half of the partitions was written, and
        while the second half was."""
        first = [c for _, p, c, _ in self.samples if 0 < p <= parts // 2]
        second = [c for _, p, c, _ in self.samples if p > parts // 2]
        return max(first, default=0), max(second, default=0)


def memory_run(sizes: list[int], workers: int) -> None:
    """The flat-memory check (see the module docstring)."""
    rows = []
    for n in sizes:
        tmp = Path(tempfile.mkdtemp(prefix="bench_corpus_mem"))
        try:
            folder = tmp / "corpus"
            folder.mkdir()
            make_corpus(folder, n)
            out = tmp / "out.parquet"
            # the summary's counters, printed by the command's own process
            code = ("import json, sys; import fitting; "
                    "s = fitting.fit_corpus(sys.argv[1], sys.argv[2], workers=int(sys.argv[3]));"
                    " print(json.dumps({'fitted': s.fitted, 'seconds': s.seconds, "
                    "'in_flight': s.peak_in_flight, 'held': s.peak_frames_held, "
                    "'failures': len(s.failures)}))")
            env = dict(os.environ, PYTHONPATH=str(ROOT))
            t0 = time.perf_counter()
            proc = subprocess.Popen([sys.executable, "-c", code, str(folder), str(out),
                                     str(workers)], env=env, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True)
            with TreeSampler(proc.pid, out) as rss:
                stdout, stderr = proc.communicate()
            wall = time.perf_counter() - t0
            if proc.returncode != 0:
                raise SystemExit(f"fit_corpus failed:\n{stderr}")
            summary = json.loads(stdout.strip().splitlines()[-1])
            if summary["fitted"] != n or summary["failures"]:
                raise SystemExit(f"fit_corpus fitted {summary['fitted']} of {n} frames")
            parts = len(list(out.glob("part-*.parquet")))
            client = max(c for _, _, c, _ in rss.samples)
            first, second = rss.halves(parts)
            worker = max(rss.peak_worker.values(), default=0)
            mib = 2.0 ** 20
            rows.append((n, f"{wall:.0f}", f"{n / summary['seconds']:.0f}",
                         f"{client / mib:.0f}", f"{first / mib:.0f} / {second / mib:.0f}",
                         f"{worker / mib:.0f}", len(rss.peak_worker),
                         f"{summary['in_flight']} chunks, {summary['held']} frames"))
            print(f"{n} frames done in {wall:.0f} s", file=sys.stderr, flush=True)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    print(table(rows, ("frames", "wall s", "frames/s", "client peak MiB",
                       "client peak 1st / 2nd half MiB", "largest worker peak MiB",
                       "processes below client", "client held at most")))


def pool_run(files: list[Path], out: Path, workers: int) -> float:
    """``fit_contours(workers=N)`` over the corpus, reading and writing included: frames/s."""
    import pandas as pd

    t0 = time.perf_counter()
    rows, n = [], 0
    for path in files:
        frames = read_contours(path)
        results = fitting.fit_contours(list(frames.values()), workers=workers)
        rows.append(pd.DataFrame({
            "source": str(path), "frame": list(frames),
            "rms_mm": [r.rms_mm for r in results], "max_mm": [r.max_mm for r in results],
            "converged": [r.converged for r in results],
            "message": [r.message for r in results]}))
        n += len(results)
    pd.concat(rows).to_parquet(out)
    return n / (time.perf_counter() - t0)


def corpus_run(folder: Path, out: Path, client) -> _corpus.CorpusSummary:
    shutil.rmtree(out, ignore_errors=True)
    return fitting.fit_corpus(folder, out, client=client)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=2048)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--repeat", type=int, default=2, help="alternating engine pairs")
    ap.add_argument("--memory", metavar="N,N,...",
                    help="the flat-memory check at these corpus sizes instead")
    args = ap.parse_args()
    n, w = args.frames, args.workers
    if args.memory:
        memory_run([int(v) for v in args.memory.split(",")], w)
        return
    tmp = Path(tempfile.mkdtemp(prefix="bench_corpus"))
    try:
        folder = tmp / "corpus"
        folder.mkdir()
        files = make_corpus(folder, n)
        rows = []
        # 1. the command, in a fresh process
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        with RssSampler() as rss:
            t0 = time.perf_counter()
            done = subprocess.run(
                [sys.executable, "-c", "import sys; from jtongue.cli import main; sys.exit(main())",
                 "corpus", "fit", str(folder), "--out",
                 str(tmp / "cmd.parquet"), "--workers", str(w), "--quiet"],
                env=env, capture_output=True, text=True)
            t_cmd = time.perf_counter() - t0
        if done.returncode != 0:
            raise SystemExit(f"jtongue corpus fit failed:\n{done.stderr}")
        own = done.stdout.strip().splitlines()[0]
        rows.append((f"jtongue corpus fit, {n} frames, --workers {w} (whole command)",
                     f"{t_cmd:.1f} s", f"{n / t_cmd:.0f} frames/s"))
        rows.append(("  its summary (first chunk to last partition)", "", own))
        rows.append(("  peak RSS of its largest process (client or worker)",
                     f"{rss.peak_children / 2**20:.0f} MiB", ""))
        if args.repeat > 0:
            from distributed import Client

            cluster = _corpus.local_cluster(w)
            client = Client(cluster)
            # warm both engines (worker start, compiled programs loaded)
            corpus_run(folder, tmp / "warm.parquet", client)
            pool_run(files[:w], tmp / "warm_pool.parquet", w)
            dask_rates, pool_rates, busy = [], [], []
            for _ in range(args.repeat):
                s = corpus_run(folder, tmp / "dask.parquet", client)
                dask_rates.append(s.frames_per_second)
                busy.append(s.busy)
                pool_rates.append(pool_run(files, tmp / "pool.parquet", w))
            client.close()
            cluster.close()
            fitting.close_workers()
            d, p = np.median(dask_rates), np.median(pool_rates)
            rows.append((f"fit_corpus, LocalCluster of {w} (warm)",
                         ", ".join(f"{r:.0f}" for r in dask_rates), f"median {d:.0f} frames/s"))
            rows.append((f"fit_contours(workers={w}) per file + Parquet (warm)",
                         ", ".join(f"{r:.0f}" for r in pool_rates), f"median {p:.0f} frames/s"))
            rows.append(("ratio Dask / pool", "", f"{d / p:.2f}"))
            rows.append(("workers' time inside fits (busy)",
                         ", ".join(f"{b:.3f}" for b in busy), ""))
        peak_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        rows.append(("peak RSS of this process (client)", f"{peak_self:.0f} MiB", ""))
        print(table(rows, ("what", "time / values", "rate")))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
