"""Speed of the tube acoustics and of the whole chain (shape -> formants).

* ``tube_formants`` of one area function (40 tubes), warm: targets <= 5 ms;
* 1000 area functions vmapped in one call, warm: target <= 0.5 s;
* ``area_function`` + ``tube_formants`` of one tongue shape, warm.

Area functions: maedeep's committed reference set (``data_synthetic/maeda/acoustics.json``),
tiled to 1000.

Run: ``.venv/bin/python benchmarks/bench_acoustics.py [--repeat N]``
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import numpy as np

import _common  # noqa: F401  (jtongue.configure(): float64, as the tests run)
from data_synthetic import maeda
from jtongue import acoustics as ac, presets


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    doc = json.loads((maeda.maeda_dir() / "acoustics.json").read_text())
    A = np.array([c["area_mm2"] for c in doc["random"]])
    L = np.array([c["length_mm"] for c in doc["random"]])
    one_a, one_l = A[0], L[0]
    reps = -(-1000 // len(A))
    AA, LL = np.tile(A, (reps, 1))[:1000], np.tile(L, (reps, 1))[:1000]
    jax.block_until_ready(ac.tube_formants(one_a, one_l))
    jax.block_until_ready(ac.tube_formants(AA, LL))
    t1 = best(lambda: ac.tube_formants(one_a, one_l), args.repeat)
    t1000 = best(lambda: ac.tube_formants(AA, LL), max(1, args.repeat // 2))
    tract = ac.tract()
    p = presets.load("AA")

    def chain():
        af = ac.area_function(p, tract_=tract)
        return ac.tube_formants(af.area_mm2, af.length_mm)

    jax.block_until_ready(chain())
    tc = best(chain, args.repeat)
    print(f"device: {jax.devices()[0].platform}")
    print(f"tube_formants, one shape:        {1e3 * t1:8.2f} ms   (target <= 5 ms)")
    print(f"tube_formants, 1000 vmapped:     {t1000:8.3f} s    (target <= 0.5 s)")
    print(f"area_function + formants, one:   {1e3 * tc:8.2f} ms")


if __name__ == "__main__":
    main()
