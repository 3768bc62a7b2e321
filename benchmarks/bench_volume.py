"""Cost per frame of keeping the tongue volume, against plain tessellation (the paper method).

Frames: the vowel presets and an interpolation from /i/ to /ɑ/ in flat-vector space.  The rest
volume is the mesh volume of ``ShapeParams.default()``.  Prints the volume of every frame with
the paper method and with the volume option, then the time per frame of each step and its ratio
to the baseline (one marching-cubes tessellation at 1 mm), all measured in this run after a
warm-up.

Run: ``.venv/bin/python benchmarks/bench_volume.py [--frames N] [--spacing MM]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import _common  # noqa: F401  (jtongue.configure(): float64, as the tests run)
import jtongue
from jtongue import Palate, ShapeParams, presets
from jtongue.geometry import (
    ESTIMATE_SCALE,
    correct_skeleton,
    mesh_volume,
    project_into,
    solve_volume,
)
from jtongue.geometry._volume import _grid_field, _grid_for, _solve_log_v0


def frames(n: int) -> dict[str, ShapeParams]:
    out = {name: presets.load(name) for name in presets.names()}
    iy, aa = presets.load("IY").as_vector(), presets.load("AA").as_vector()
    for t in np.linspace(0.0, 1.0, n):
        out[f"IY->AA {t:.2f}"] = ShapeParams.from_vector((1 - t) * iy + t * aa)
    return out


def per_frame(fn, items) -> float:
    """Mean seconds per call over ``items`` (after one warm-up call)."""
    fn(items[0])
    t0 = time.perf_counter()
    for it in items:
        fn(it)
    return (time.perf_counter() - t0) / len(items)


def estimate_and_root(p: ShapeParams, rest: float) -> float:
    """The smooth part alone: coarse field, Newton root find (no verifying mesh)."""
    import jax.numpy as jnp

    P = np.asarray(jtongue.skeleton(p))
    rho, V0 = float(p.rho), float(p.V0)
    lo, h = _grid_for(P, rho / V0)
    f = _grid_field(jnp.asarray(P), rho, jnp.asarray(lo), jnp.asarray(h))
    V0_new, _, _, _ = _solve_log_v0(f, rho, float(np.prod(h)), float(h.max()),
                                    rest / ESTIMATE_SCALE, np.log(V0))
    return float(V0_new)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=9, help="interpolation frames IY -> AA")
    ap.add_argument("--spacing", type=float, default=1.0, help="tessellation spacing, mm")
    args = ap.parse_args()
    h = args.spacing
    shapes = frames(args.frames)
    items = list(shapes.values())
    rest = mesh_volume(ShapeParams.default(), spacing_mm=h)

    print(f"rest volume (default shape, {h} mm marching cubes): {rest:.0f} mm^3\n")
    print(f"{'frame':14s} {'paper mm^3':>11s} {'paper err':>10s} {'kept mm^3':>10s} "
          f"{'kept err':>9s} {'V0':>7s} {'meshes':>6s}")
    paper, kept = [], []
    scale = None
    for name, p in shapes.items():
        v = mesh_volume(p, spacing_mm=h)
        res = solve_volume(p, rest, spacing_mm=h, scale=scale)
        scale = res.scale
        paper.append(v / rest - 1)
        kept.append(res.relative_error)
        print(f"{name:14s} {v:11.0f} {100 * paper[-1]:+9.2f}% {res.volume_mm3:10.0f} "
              f"{100 * kept[-1]:+8.3f}% {float(res.params.V0):7.4f} {res.iterations:6d}")
    paper, kept = np.array(paper), np.array(kept)
    print(f"\npaper method: volume {100 * paper.min():+.2f}% .. {100 * paper.max():+.2f}% of rest "
          f"(range {100 * (paper.max() - paper.min()):.2f}%)")
    print(f"volume kept : volume {100 * kept.min():+.3f}% .. {100 * kept.max():+.3f}% of rest "
          f"(max |error| {100 * np.abs(kept).max():.3f}%)\n")

    palate = Palate.default()
    base = per_frame(lambda p: jtongue.tessellate(p, spacing_mm=h), items)
    cold = per_frame(lambda p: solve_volume(p, rest, spacing_mm=h), items)
    warm_scale = solve_volume(items[0], rest, spacing_mm=h).scale
    warm = per_frame(lambda p: solve_volume(p, rest, spacing_mm=h, scale=warm_scale), items)
    smooth = per_frame(lambda p: estimate_and_root(p, rest), items)
    pass1 = per_frame(lambda p: correct_skeleton(p, palate).params.V0.block_until_ready(), items)
    meshes = [jtongue.tessellate(p, spacing_mm=h) for p in items]
    pass2 = per_frame(lambda m: project_into(m, palate), meshes)
    rows = [
        ("tessellate (baseline, paper method)", base),
        ("solve_volume, default first scale", cold),
        ("solve_volume, previous frame's scale", warm),
        ("  of which: estimate + root find", smooth),
        ("pass 1 correct_skeleton (jitted)", pass1),
        ("pass 2 project_into", pass2),
    ]
    print(f"{'step per frame':40s} {'ms':>9s} {'x baseline':>11s}")
    for label, t in rows:
        print(f"{label:40s} {1e3 * t:9.2f} {t / base:11.3f}")


if __name__ == "__main__":
    main()
