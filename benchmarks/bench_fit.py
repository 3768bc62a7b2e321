"""Contour fitting: warm and cold-process time, SciPy baseline, batched throughput.

* one fit of ~100 points with the 9 default free fields (warm, in-process);
* the same fit in a fresh process (persistent compilation cache warm), whole process;
* SciPy ``least_squares`` (finite-difference Jacobian, trust-region reflective) on the same
  two-sided residuals computed with the plain NumPy reference model, from the same start;
* ``fit_contours`` on a batch of 64 contours (warm), contours per second;
* ``fit_contours`` on a 64-frame vowel sequence (the presets interpolated, 0.3 mm noise): how
  a realistic batch runs, with fits of very different lengths (median 9 steps, slowest 48);
* both batches again with ``workers=os.cpu_count()`` (worker processes), and the first such
  call, which starts the workers.
Ratios are against the SciPy baseline measured in the same run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

import data_synthetic
import fitting
import jtongue
from _common import ROOT, table, timeit
from fitting._contour import prepare_contour
from fitting._problem import fit_polyline, tip_is_visible
from fitting._settings import (
    _PRIOR_SIGMA,
    _SCALE,
    DEFAULT_FREE,
    END_ZONE_MM,
    EXTENT_SOFTNESS_MM,
    PRIOR_WEIGHT,
)
from jtongue.geometry._outline import RAY_COUNTS
from jtongue.model import FIELDS, POSITIVE_FIELDS

import numpy_reference as ref


def _numpy_outline(P, rho, V0):
    """The dorsal outline rays of fitting._outline, in NumPy, on the reference field."""
    v = P[:4, :2]
    d = np.diff(v, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    n = np.column_stack([d[:, 1], -d[:, 0]])

    def fan(a, b, k, e0, e1):
        a0, a1 = np.arctan2(a[1], a[0]), np.arctan2(b[1], b[0])
        delta = (a1 - a0 + np.pi) % (2 * np.pi) - np.pi
        u = np.linspace(0.0 if e0 else 1 / (k + 1), 1.0 if e1 else k / (k + 1), k)
        ang = a0 + u * delta
        return np.column_stack([np.cos(ang), np.sin(ang)])

    kr, k3, kb2, k2, kb1, k1, kt = RAY_COUNTS
    O, D = [np.repeat(v[3:4], kr, 0)], [fan(d[2], n[2], kr, True, False)]
    for ke, kb, a, b, ni, nj in ((k3, kb2, 3, 2, n[2], n[1]), (k2, kb1, 2, 1, n[1], n[0])):
        u = np.linspace(0, 1, ke)[:, None]
        O += [v[a] + u * (v[b] - v[a]), np.repeat(v[b:b + 1], kb, 0)]
        D += [np.repeat(ni[None], ke, 0), fan(ni, nj, kb, False, False)]
    u = np.linspace(0, 1, k1)[:, None]
    O += [v[1] + u * (v[0] - v[1]), np.repeat(v[0:1], kt, 0)]
    D += [np.repeat(n[0][None], k1, 0), fan(n[0], -d[0], kt, False, True)]
    O, D = np.concatenate(O), np.concatenate(D)
    t = rho / V0
    s = np.full(len(O), t)
    for _ in range(6):
        h = 1e-4
        pts = lambda s: np.column_stack([O + s[:, None] * D, np.zeros(len(O))])  # noqa: E731
        g = rho / ref.field(P, rho, pts(s)) - t
        gs = (rho / ref.field(P, rho, pts(s + h)) - rho / ref.field(P, rho, pts(s - h))) / (2 * h)
        s = np.clip(s - g / np.where(np.abs(gs) > 1e-3, gs, 1e-3), 0.05 * t, 6 * t)
    return O + s[:, None] * D


def _dist(q, line):
    a, ab = line[:-1], np.diff(line, axis=0)
    t = np.clip(np.einsum("nsk,sk->ns", q[:, None] - a[None], ab) / (ab * ab).sum(1), 0, 1)
    foot = a[None] + t[..., None] * ab[None]
    d2 = ((q[:, None] - foot) ** 2).sum(-1)
    k = d2.argmin(1)
    return np.sqrt(d2[np.arange(len(q)), k]), k + t[np.arange(len(q)), k]


def _surface_distance(P, rho, V0, pts2, steps=8, h=1e-5):
    """Distance of midsagittal points to the surface f = V0 (Newton, central differences)."""
    def f(x):
        return ref.field(P, rho, np.column_stack([x, np.zeros(len(x))]))

    x = pts2.copy()
    for _ in range(steps):
        g = np.column_stack([(f(x + [h, 0]) - f(x - [h, 0])) / (2 * h),
                             (f(x + [0, h]) - f(x - [0, h])) / (2 * h)])
        x = x - ((f(x) - V0) / np.maximum((g * g).sum(1), 1e-300))[:, None] * g
    return np.linalg.norm(x - pts2, axis=1)


def scipy_fit(contour, init):
    from scipy.optimize import least_squares

    c = prepare_contour(contour)
    C, D = fit_polyline(c)
    idx = [FIELDS.index(k) for k in DEFAULT_FREE]
    logs = np.array([k in POSITIVE_FIELDS for k in DEFAULT_FREE])
    base = np.asarray(init.as_vector())
    tip_missing = not tip_is_visible(c)

    def transform(vec):
        return np.where(logs, np.log(np.where(logs, vec[idx], 1.0)), vec[idx])

    z0 = transform(base)
    z_neutral = transform(np.asarray(jtongue.ShapeParams.default().as_vector()))
    scale = np.array([_SCALE[k] for k in DEFAULT_FREE])
    prior = np.array([0.0 if np.isinf(_PRIOR_SIGMA[k]) else 1.0 / _PRIOR_SIGMA[k]
                      for k in DEFAULT_FREE])
    seg = np.mean(np.linalg.norm(np.diff(C, axis=0), axis=1))
    head = (len(D) - len(C)) // 2
    zone = END_ZONE_MM / seg
    rt = C[1] - C[0]
    tt = C[-1] - C[-2]
    rt, tt = rt / np.linalg.norm(rt), tt / np.linalg.norm(tt)

    def params_of(z):
        vec = base.copy()
        vec[idx] = np.where(logs, np.exp(z), z)
        return {k: vec[i] for i, k in enumerate(FIELDS)}

    def residuals(z):
        p = params_of(z)
        P = ref.skeleton(p)
        rho, V0 = p["rho"], p["V0"]
        pts = np.column_stack([c.points, np.zeros(len(c.points))])
        d_t = rho / ref.field(P, rho, pts) - rho / V0
        out = _numpy_outline(P, rho, V0)
        d_m, foot = _dist(out, D)
        over_r = -((out - C[0]) @ rt)
        over_t = (out - C[-1]) @ tt
        sig = lambda x: 1 / (1 + np.exp(-x))  # noqa: E731
        # beyond the tip only counts when the tip is missing from the target (as fitting does)
        beyond_tip = np.where(foot > head + len(C) - 1 - zone,
                              sig(-over_t / EXTENT_SOFTNESS_MM), 1.0)
        w = (np.where(foot < head + zone, sig(-over_r / EXTENT_SOFTNESS_MM), 1.0)
             * (beyond_tip if tip_missing else 1.0))
        wt = c.weights / c.weights.sum()
        r_prior = PRIOR_WEIGHT * prior * (z - z_neutral) / scale * 0.3  # as fitting's prior
        r = np.concatenate([d_t * np.sqrt(wt), d_m * np.sqrt(w / max(w.sum(), 1.0)), r_prior])
        return r, d_t, d_m, w

    sol = least_squares(lambda z: residuals(z)[0], z0, method="trf")
    _, _, d_m, w = residuals(sol.x)
    # reported as fit_contour reports: target -> surface by Newton projection in z = 0
    p = params_of(sol.x)
    d_t = _surface_distance(ref.skeleton(p), p["rho"], p["V0"], c.points)
    both = np.concatenate([d_t, d_m[w > 0.5]])
    return float(np.sqrt(np.mean(both ** 2))), sol.nfev


def main() -> None:
    truth = jtongue.ShapeParams.default().replace(a2=0.95, l2=24.0, x0=-12.0)
    contour = data_synthetic.model_contour(truth)[::3][:100]
    contour = contour + np.random.default_rng(0).normal(0, 0.2, contour.shape)
    init = fitting.initial_pose(contour)
    t0 = time.perf_counter()
    first = fitting.fit_contour(contour)
    t_first = time.perf_counter() - t0
    t_warm = timeit(lambda: fitting.fit_contour(contour), repeat=7)
    code = ("import numpy as np, fitting; c = np.loadtxt('{}', delimiter=','); "
            "fitting.fit_contour(c)")
    path = ROOT / ".jax_cache" / "bench_contour.csv"
    path.parent.mkdir(exist_ok=True)
    np.savetxt(path, contour, delimiter=",")
    cold = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code.format(path)], check=True, cwd=ROOT)
        cold.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    rms_scipy, nfev = scipy_fit(contour, init)
    t_scipy = time.perf_counter() - t0
    batch = [contour + [dx, 0.0] for dx in np.linspace(-3, 3, 64)]
    fitting.fit_contours(batch)
    t_batch = timeit(lambda: fitting.fit_contours(batch), repeat=3)
    seq = data_synthetic.vowel_sequence(64)[0]
    seq_results = fitting.fit_contours(seq)
    t_seq = timeit(lambda: fitting.fit_contours(seq), repeat=3)
    # the same batches in worker processes, one per core (the first call starts them)
    n_workers = os.cpu_count() or 1
    t0 = time.perf_counter()
    fitting.fit_contours(batch, workers=n_workers)
    t_start = time.perf_counter() - t0
    t_batch_w = timeit(lambda: fitting.fit_contours(batch, workers=n_workers), repeat=5)
    t_seq_w = timeit(lambda: fitting.fit_contours(seq, workers=n_workers), repeat=3)
    fitting.close_workers()
    seq_steps = np.array([r.steps for r in seq_results])
    seq_rms = np.array([r.rms_mm for r in seq_results])
    n_conv = sum(r.converged for r in seq_results)
    rows = [
        ("scipy least_squares, FD Jacobian, numpy model", f"{t_scipy:.2f} s",
         f"{rms_scipy:.3f} mm", f"{nfev} evals", "1.0x"),
        ("fit_contour, first call in process", f"{t_first:.2f} s", f"{first.rms_mm:.3f} mm",
         f"{first.steps} steps", f"{t_scipy / t_first:.1f}x"),
        ("fit_contour, warm", f"{t_warm * 1e3:.0f} ms", f"{first.rms_mm:.3f} mm",
         f"{first.steps} steps", f"{t_scipy / t_warm:.1f}x"),
        ("fit_contour, cold process (whole, cached compile)", f"{np.median(cold):.2f} s", "", "",
         f"{t_scipy / np.median(cold):.1f}x"),
        ("fit_contours, 64 contours, warm", f"{t_batch:.2f} s",
         f"{64 / t_batch:.0f} contours/s", "", ""),
        ("fit_contours, 64-frame vowel sequence, warm", f"{t_seq:.2f} s",
         f"{64 / t_seq:.0f} contours/s",
         f"steps {np.median(seq_steps):.0f}/{seq_steps.max()}", ""),
        (f"fit_contours, workers={n_workers}: first call (starts them), 64 contours",
         f"{t_start:.2f} s", "", "", ""),
        (f"fit_contours, 64 contours, warm, workers={n_workers}", f"{t_batch_w:.2f} s",
         f"{64 / t_batch_w:.0f} contours/s", "", ""),
        (f"fit_contours, 64-frame vowel sequence, warm, workers={n_workers}",
         f"{t_seq_w:.2f} s", f"{64 / t_seq_w:.0f} contours/s", "", ""),
    ]
    print(f"one contour of {len(contour)} points, {len(DEFAULT_FREE)} free fields; "
          "ratios vs scipy")
    print(table(rows, ("variant", "time", "final RMS / rate", "work", "vs scipy")))
    print(f"vowel sequence: median/max steps {np.median(seq_steps):.0f}/{seq_steps.max()}, "
          f"two-sided RMS median {np.median(seq_rms):.3f} mm, max {seq_rms.max():.3f} mm "
          f"(noise 0.3 mm), {n_conv}/64 converged")


if __name__ == "__main__":
    main()
