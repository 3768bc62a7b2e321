"""A first run, whole processes: ``jtongue --help``, ``--version``, the first-ever ``jtongue fit``
(an empty compile cache) and a second one (the cache warm).

* ``--help``: median of 5 runs (target <= 0.5 s);
* ``--version``: median of 5 runs;
* first fit: ``jtongue fit`` of the Maeda neutral contour with ``JTONGUE_CACHE_DIR`` pointing at
  a new empty folder, so every program is traced and compiled (target <= 10 s on an idle
  2-core machine); the CPU time of the process is printed too (on a loaded machine it is the
  steadier number);
* second fit: the same command again, which loads the exported program and the compiled code.

It also says whether the first fit traced the solver (it does not while the export shipped in
``fitting/programs/`` matches the sources: ``python -m fitting._ship`` renews it), and where a
first fit's time goes: one more fresh process on an empty cache runs the steps of
``jtongue fit CONTOUR`` (one contour) itself and times each (wall and CPU seconds of the
process, all threads): the imports, reading the contour, the initial poses up to the fit
program, loading its export, lowering it, XLA's compile, and the solves with the results.

Usage: ``python benchmarks/bench_start.py [--repeat N] [--breakdown-only]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

from _common import ROOT, table

CONTOUR = ROOT / "data_synthetic" / "maeda" / "neutral.csv"
TARGETS = {"--help": 0.5, "first fit": 10.0}


def run(args: list[str], env: dict | None = None) -> tuple[float, float, str]:
    """Wall and CPU seconds of ``python -m jtongue ARGS`` (a fresh process), and its stderr."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "jtongue", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"jtongue {' '.join(args)} failed:\n{proc.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stderr


def median_of(args: list[str], repeat: int) -> tuple[float, float]:
    runs = [run(args)[:2] for _ in range(repeat)]
    return statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)


#: The steps of a first one-contour fit, timed in a fresh process (see the module docstring):
#: the export's deserialization and XLA's compile are found by wrapping the two jax calls.
_BREAKDOWN = r"""
import json, sys, time
marks = [(time.perf_counter(), time.process_time())]
rows = []
def mark(name):
    now = (time.perf_counter(), time.process_time())
    rows.append((name, now[0] - marks[-1][0], now[1] - marks[-1][1]))
    marks.append(now)
import jtongue
jtongue.configure()
import jax
mark("import jtongue and jax")
from fitting import fit_contour
from fitting._cache import quick_compile
from fitting.readers._api import _read
mark("import fitting")
frames, _, _ = _read(sys.argv[1], "auto", units=None, mm_per_px=None, origin_px=None)
(points,) = frames.values()
mark("read the contour")
deserialize, compile_ = jax.export.deserialize, jax.stages.Lowered.compile
def deserialize_timed(blob):
    mark("initial poses, the problem")
    out = deserialize(blob)
    mark("load the export")
    return out
def compile_timed(self, *args, **kwargs):
    mark("lower the program")
    out = compile_(self, *args, **kwargs)
    mark("XLA compile")
    return out
jax.export.deserialize = deserialize_timed
jax.stages.Lowered.compile = compile_timed
with quick_compile():
    result = fit_contour(points, name=sys.argv[1])
json.dumps(result.to_dict())
mark("solves and results")
print(json.dumps(rows))
"""


def breakdown() -> list[tuple]:
    """Wall and CPU seconds of the steps of a first one-contour fit (an empty cache)."""
    with tempfile.TemporaryDirectory(prefix="jtongue-cache-") as cache:
        env = {**os.environ, "JTONGUE_CACHE_DIR": cache}
        env.pop("JAX_COMPILATION_CACHE_DIR", None)
        proc = subprocess.run([sys.executable, "-c", _BREAKDOWN, str(CONTOUR)], cwd=ROOT,
                              env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"the breakdown failed:\n{proc.stderr[-3000:]}")
    steps = json.loads(proc.stdout.strip().splitlines()[-1])
    rows = [(name, f"{wall:.2f}", f"{cpu:.2f}") for name, wall, cpu in steps]
    rows.append(("total", f"{sum(s[1] for s in steps):.2f}", f"{sum(s[2] for s in steps):.2f}"))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of --help and --version")
    parser.add_argument("--breakdown-only", action="store_true",
                        help="only the steps of a first fit")
    opts = parser.parse_args()
    steps = breakdown()
    if opts.breakdown_only:
        print(table(steps, ("first fit, step", "wall s", "cpu s")))
        return
    rows = []
    for name in ("--help", "--version"):
        wall, cpu = median_of([name], opts.repeat)
        target = TARGETS.get(name)
        rows.append((name, f"{wall:.3f}", f"{cpu:.3f}",
                     f"{wall / target:.2f}" if target else "-"))
    with tempfile.TemporaryDirectory(prefix="jtongue-cache-") as cache:
        env = {**os.environ, "JTONGUE_CACHE_DIR": cache, "JAX_LOG_COMPILES": "1"}
        env.pop("JAX_COMPILATION_CACHE_DIR", None)
        fit = ["fit", str(CONTOUR), "--json"]
        wall, cpu, err = run(fit, env)
        notice = next((line for line in err.splitlines() if "jtongue: compiling" in line),
                      "(none)")
        # with a current shipped export (fitting/programs) the fit program is not traced
        traced = "Finished tracing flat" in err
        rows.append(("first fit (empty cache)", f"{wall:.2f}", f"{cpu:.2f}",
                     f"{wall / TARGETS['first fit']:.2f}"))
        wall2, cpu2, _ = run(fit, env)
        rows.append(("second fit (warm cache)", f"{wall2:.2f}", f"{cpu2:.2f}", "-"))
    print(f"jtongue first run ({os.cpu_count()} cores; load average "
          f"{os.getloadavg()[0]:.1f})")
    print(table(rows, ("run", "wall s", "cpu s", "ratio to target")))
    print(f"first fit's notice: {notice}")
    print("first fit traced the solver: " + ("yes (the shipped export is stale: run "
                                              "python -m fitting._ship)" if traced else "no"))
    print(table(steps, ("first fit, step", "wall s", "cpu s")))


if __name__ == "__main__":
    main()
