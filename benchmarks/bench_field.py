"""Field throughput on the 1 mm grid of the default tongue's box: JAX vs the NumPy reference.

Prints one table with the median times and the ratio of every variant to the NumPy baseline
measured in the same run, and the FLOP bound of the dense grid.
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np

import jtongue
from _common import table, timeit
from jtongue.model import DEFAULT_TOPOLOGY, field_from_skeleton, field_from_skeleton_compact

import numpy_reference as ref


def main() -> None:
    p = jtongue.ShapeParams.default()
    P = np.asarray(jtongue.skeleton(p))
    pad = 1.6 * float(p.rho / p.V0)
    lo, hi = P.min(0) - pad, P.max(0) + pad
    axes = [np.arange(lo[i], hi[i], 1.0) for i in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    n = len(X)
    f64 = jax.jit(field_from_skeleton)
    X64, P64 = jnp.asarray(X), jnp.asarray(P)
    X32, P32 = X64.astype(jnp.float32), P64.astype(jnp.float32)
    compact = jax.jit(field_from_skeleton_compact)
    t_np = timeit(lambda: ref.field(P, 1.0, X), repeat=3)
    t64 = timeit(lambda: f64(P64, 1.0, X64).block_until_ready())
    t32 = timeit(lambda: f64(P32, 1.0, X32).block_until_ready())
    tc = timeit(lambda: compact(P32, 1.0, X32).block_until_ready(), repeat=3)
    # FLOP bound: ~60 flop per point and primitive (triangles, shared edges, vertices)
    prims = (len(DEFAULT_TOPOLOGY.triangles) + int((DEFAULT_TOPOLOGY.edge_weights != 0).sum())
             + int((DEFAULT_TOPOLOGY.vertex_weights != 0).sum()))
    flops = 60.0 * prims * n
    peak = float(os.environ.get("PEAK_GFLOPS", 2 * 2 * 8 * 2 * 3.0))  # 2 cores AVX2 FMA 3 GHz
    bound = flops / (peak * 1e9)
    rows = [
        ("numpy reference (float64)", f"{t_np * 1e3:.0f} ms", "1.0x"),
        ("jax array-wise (float32)", f"{tc * 1e3:.1f} ms", f"{t_np / tc:.1f}x"),
        ("jax fused (float64)", f"{t64 * 1e3:.1f} ms", f"{t_np / t64:.1f}x"),
        ("jax fused (float32)", f"{t32 * 1e3:.1f} ms", f"{t_np / t32:.1f}x"),
        (f"FLOP bound ({prims} primitives x 60 flop, {peak:.0f} GFLOP/s)",
         f"{bound * 1e3:.1f} ms", f"{t_np / bound:.0f}x"),
    ]
    print(f"field on {n:,} points (1 mm grid of the default tongue's box), {jax.device_count()} "
          f"device(s), {os.cpu_count()} CPUs")
    print(table(rows, ("variant", "median", "vs numpy")))


if __name__ == "__main__":
    main()
