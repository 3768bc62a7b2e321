"""Triangles needed for a given Hausdorff error: shrink-wrap against marching cubes.

The error of a mesh is its symmetric Hausdorff distance to the surface ``f = V0``:

* forward, the largest distance from samples of every triangle (corners, edge midpoints,
  centroid, and an order-6 barycentric grid on triangles wider than 1 mm) to the exact
  surface, by a closest-point iteration on the field;
* backward, the largest distance from the vertices of a dense reference mesh (marching cubes
  at 0.25 mm, Newton-refined onto the surface) to the mesh, by exact point-to-triangle
  distances with a nearest-neighbour certificate.

Both searches are checked in the run (against brute force, and against the reference mesh).
Marching cubes (Newton-refined, the library default) runs over a range of spacings; shrink-wrap
over a range of the paper's (alpha, lmax) and over a range of deviation tolerances.  For each
shrink-wrap mesh the marching-cubes triangle count at the same error is interpolated log-log
from the marching-cubes curve.  Times are the wall time of one call after a warm-up call.

Run: ``python benchmarks/bench_shrinkwrap.py`` (about 8 minutes on 2 cores; ``--quick`` for
fewer settings, ``--json PATH`` to save the numbers ``docs/figures/make_tessellation.py``
plots).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

import _common  # noqa: F401  (jtongue.configure(): float64, as the tests run)
import jtongue
from jtongue._io import write_text_atomic
from jtongue.tessellate._kernels import eval_field_and_gradient as _eval_grad

REFERENCE_SPACING_MM = 0.25
MC_SPACINGS_MM = (4.0, 3.0, 2.0, 1.5, 1.0, 0.7, 0.5)
#: The paper's criteria, (alpha in degrees, lmax in mm), both scaled together.
PAPER_SETTINGS = ((40, 12.0), (30, 9.0), (20, 6.0), (14, 4.2), (10, 3.0))
#: With a deviation tolerance (mm); alpha = 40 deg and lmax = 15 mm only cap the edges.
TOLERANCES_MM = (0.5, 0.3, 0.2, 0.1, 0.05, 0.03)
QUICK_MC = (3.0, 2.0, 1.0, 0.7)
QUICK_PAPER = ((30, 9.0), (14, 4.2))
QUICK_TOL = (0.3, 0.1, 0.05)


# ---------------------------------------------------------------------- distances
def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray,
                            c: np.ndarray) -> np.ndarray:
    """Euclidean distance from points to triangles, row by row (Ericson, RTCD §5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("...i,...i", ab, ap)
    d2 = np.einsum("...i,...i", ac, ap)
    bp = p - b
    d3 = np.einsum("...i,...i", ab, bp)
    d4 = np.einsum("...i,...i", ac, bp)
    cp = p - c
    d5 = np.einsum("...i,...i", ab, cp)
    d6 = np.einsum("...i,...i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        q = a + v[..., None] * ab + w[..., None] * ac  # face region
        t_ab = np.where(d1 - d3 != 0, d1 / (d1 - d3), 0.0)
        t_ac = np.where(d2 - d6 != 0, d2 / (d2 - d6), 0.0)
        e_bc = (d4 - d3) + (d5 - d6)
        t_bc = np.where(e_bc != 0, (d4 - d3) / e_bc, 0.0)
    regions = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + t_bc[..., None] * (c - b)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + t_ac[..., None] * ac),
        ((d6 >= 0) & (d5 <= d6), c),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + t_ab[..., None] * ab),
        ((d3 >= 0) & (d4 <= d3), b),
        ((d1 <= 0) & (d2 <= 0), a),
    ]
    # later entries take precedence, in the order Ericson tests them
    for mask, point in regions:
        q = np.where(mask[..., None], point, q)
    return np.linalg.norm(p - q, axis=-1)


class SurfaceDistance:
    """Exact distance from points to a triangle mesh, with a nearest-neighbour certificate.

    The faces are grouped by their radius ``R`` (largest centroid-to-corner distance), in
    powers of four.  Within a group, a face whose centroid is ``d`` away is at least ``d - R``
    away, so the ``k`` nearest centroids of every group give an upper bound ``u`` on the
    distance and prove it exact wherever the ``k``-th centroid is farther than ``u + R``;
    the few points without that proof are checked against every face of the group within
    ``u + R``.  (Nearest centroids alone miss large adaptive triangles.)
    """

    def __init__(self, mesh: jtongue.Mesh, k: int = 8):
        tri = mesh.vertices[mesh.faces]
        cen = tri.mean(axis=1)
        radius = np.linalg.norm(tri - cen[:, None], axis=2).max(axis=1)
        # radius classes a factor 4 apart: few classes for a uniform mesh, and a large
        # adaptive triangle cannot hide behind many small ones of its class
        level = np.floor(np.log2(np.maximum(radius, 1e-6)) / 2).astype(int)
        self.groups = []
        for lv in np.unique(level):
            idx = np.nonzero(level == lv)[0]
            self.groups.append((tri[idx], cKDTree(cen[idx]), float(radius[idx].max())))
        self.k = k
        self.unproved = 0

    @staticmethod
    def _dist(p, t):
        return point_triangle_distance(p[:, None, :], t[..., 0, :], t[..., 1, :], t[..., 2, :])

    def __call__(self, pts: np.ndarray, chunk: int = 20_000) -> np.ndarray:
        out = np.empty(len(pts))
        for s in range(0, len(pts), chunk):
            p = pts[s:s + chunk]
            best = np.full(len(p), np.inf)
            todo = [np.arange(len(p)) for _ in self.groups]
            for k in (self.k, 8 * self.k, 64 * self.k):
                # an upper bound from every group, then the proof group by group
                proof = []
                for (tri, tree, rmax), rows in zip(self.groups, todo, strict=True):
                    kk = min(k, len(tri))
                    dc, idx = tree.query(p[rows], k=kk)
                    dc, idx = dc.reshape(len(rows), kk), idx.reshape(len(rows), kk)
                    d = self._dist(p[rows], tri[idx]).min(axis=1)
                    best[rows] = np.minimum(best[rows], d)
                    kth = dc[:, -1] if len(tri) > kk else np.full(len(rows), np.inf)
                    proof.append((rows, kth - rmax))
                todo = [rows[bound < best[rows]] for rows, bound in proof]
            for (tri, tree, rmax), rows in zip(self.groups, todo, strict=True):
                self.unproved += len(rows)
                for i in rows:
                    near = tree.query_ball_point(p[i], best[i] + rmax)
                    if near:
                        best[i] = min(best[i], self._dist(p[i:i + 1], tri[near][None])[0].min())
            out[s:s + chunk] = best
        return out

    def brute(self, pts: np.ndarray) -> np.ndarray:
        """Distances against every face (slow; a check of the certificate above)."""
        tri = np.concatenate([g[0] for g in self.groups])
        return np.array([self._dist(q[None], tri[None])[0].min() for q in pts])


def face_samples(mesh: jtongue.Mesh, spacing_mm: float = 1.0) -> np.ndarray:
    """Points on every face: corners, edge midpoints and centroid, plus a barycentric grid of
    order 6 on the faces wider than ``spacing_mm`` (where a chord error could sit elsewhere)."""
    tri = mesh.vertices[mesh.faces]
    base = np.array([(1, 0, 0), (0, 1, 0), (0, 0, 1), (0.5, 0.5, 0), (0, 0.5, 0.5),
                     (0.5, 0, 0.5), (1 / 3, 1 / 3, 1 / 3)])
    grid = np.array([(i, j, 6 - i - j) for i in range(7) for j in range(7 - i)], float) / 6
    width = np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2).max(axis=1)
    big = width > spacing_mm
    return np.concatenate([
        np.einsum("sk,fkd->fsd", base, tri[~big]).reshape(-1, 3),
        np.einsum("sk,fkd->fsd", grid, tri[big]).reshape(-1, 3),
    ])


def distance_to_surface(params: jtongue.ShapeParams, pts: np.ndarray, iters: int = 12,
                        chunk: int = 1 << 17) -> np.ndarray:
    """Distance from points to the exact surface ``f = V0``, mm (closest-point iteration).

    Alternates a Newton projection onto the surface with a tangential move towards the point,
    which converges to the foot point where ``x - y`` is normal to the surface.
    """
    P = np.asarray(jtongue.skeleton(params))
    rho, V0 = float(params.rho), float(params.V0)
    out = np.empty(len(pts))
    for s in range(0, len(pts), chunk):
        x = pts[s:s + chunk]
        y = x.copy()
        for it in range(iters + 1):
            for _ in range(2):
                f, g = _eval_grad(P, rho, y)
                y = y - ((f - V0) / np.sum(g * g, axis=1))[:, None] * g
            if it == iters:
                break
            n = g / np.linalg.norm(g, axis=1, keepdims=True)
            d = x - y
            y = y + d - np.sum(d * n, axis=1)[:, None] * n
        out[s:s + chunk] = np.linalg.norm(x - y, axis=1)
    return out


def hausdorff(params: jtongue.ShapeParams, mesh: jtongue.Mesh, ref: jtongue.Mesh) -> dict:
    """Symmetric Hausdorff distance between ``mesh`` and the surface, mm.

    ``forward``: largest distance from samples of every face to the exact surface;
    ``backward``: largest distance from the dense reference's vertices (on the surface to
    1e-6 mm) to the mesh.
    """
    forward = float(distance_to_surface(params, face_samples(mesh)).max())
    backward = float(SurfaceDistance(mesh)(ref.vertices).max())
    return {"error_mm": max(forward, backward), "forward_mm": forward, "backward_mm": backward}


# ---------------------------------------------------------------------- runs
def timed(fn, repeats: int = 1):
    """Result and best wall time of ``fn()`` after one warm-up call (compiles)."""
    result = fn()
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
    return result, best


def _settings(mc_spacings, paper, tolerances):
    """(method, label, options) of every mesh to measure."""
    out = [("marching_cubes", f"h={h:g} mm", {"spacing_mm": h}) for h in mc_spacings]
    out += [("shrinkwrap", f"alpha={d} deg lmax={lm:g}",
             {"method": "shrinkwrap", "alpha": math.radians(d), "lmax": lm}) for d, lm in paper]
    out += [("shrinkwrap+tol", f"tolerance={t:g} mm",
             {"method": "shrinkwrap", "alpha": math.radians(40), "lmax": 15.0,
              "tolerance_mm": t}) for t in tolerances]
    return out


def measure(params: jtongue.ShapeParams, mc_spacings, paper, tolerances, *,
            verbose: bool = True):
    """Triangle counts, Hausdorff errors and times of both tessellators."""
    ref = jtongue.tessellate(params, spacing_mm=REFERENCE_SPACING_MM)
    ref_d = SurfaceDistance(ref)
    rows, check, surface_check = [], [], []
    rng = np.random.default_rng(0)
    for method, label, options in _settings(mc_spacings, paper, tolerances):
        mesh, sec = timed(lambda o=options: jtongue.tessellate(params, **o))
        row = {"method": method, "setting": label, "faces": len(mesh.faces), "seconds": sec,
               **hausdorff(params, mesh, ref)}
        if method != "marching_cubes":
            row.update(bound_mm=mesh.info["deviation_bound_mm"],
                       seeded_from_marching_cubes=mesh.info["seeded_from_marching_cubes"])
        rows.append(row)
        if len(check) < 2 and (method == "marching_cubes") == (len(check) == 0):
            # checks, on one mesh of each kind: the certified nearest-face search against
            # brute force, and the exact surface distance against the dense reference mesh
            sd = SurfaceDistance(mesh)
            pts = ref.vertices[rng.choice(len(ref.vertices), 300, replace=False)]
            check.append(float(np.abs(sd(pts) - sd.brute(pts)).max()))
            samples = face_samples(mesh)[rng.choice(len(face_samples(mesh)), 2000)]
            surface_check.append(float(np.abs(
                distance_to_surface(params, samples) - ref_d(samples)).max()))
        if verbose:
            print(f"  {row}", file=sys.stderr)
    return {"reference_faces": len(ref.faces), "rows": rows, "search_error_mm": max(check),
            "surface_vs_reference_mm": max(surface_check)}


def mc_faces_at(rows, error: float) -> float:
    """Marching-cubes triangle count at ``error``, interpolated log-log (nan outside)."""
    mc = sorted((r["error_mm"], r["faces"]) for r in rows if r["method"] == "marching_cubes")
    e = np.log([m[0] for m in mc])
    f = np.log([m[1] for m in mc])
    if not (e[0] <= math.log(error) <= e[-1]):
        return math.nan
    return float(np.exp(np.interp(math.log(error), e, f)))


def table(result) -> str:
    rows = result["rows"]
    lines = [
        f"reference: marching cubes {REFERENCE_SPACING_MM} mm + Newton, "
        f"{result['reference_faces']} triangles; nearest-face search vs brute force: "
        f"{result['search_error_mm']:.1e} mm; exact surface vs reference-mesh distance: "
        f"{result['surface_vs_reference_mm']:.1e} mm",
        f"{'method':<15} {'setting':<22} {'triangles':>9} {'Hausdorff mm':>12} "
        f"{'bound mm':>9} {'MC tris @ err':>13} {'ratio':>6} {'s/mesh':>7}",
    ]
    for r in rows:
        if r["method"] != "marching_cubes":
            mc = mc_faces_at(rows, r["error_mm"])
            if np.isfinite(mc):
                extra = f"{r['bound_mm']:>9.3f} {mc:>13.0f} {mc / r['faces']:>6.2f}"
            else:  # outside the measured marching-cubes range
                extra = f"{r['bound_mm']:>9.3f} {'-':>13} {'-':>6}"
        else:
            extra = f"{'':>9} {'':>13} {'':>6}"
        lines.append(f"{r['method']:<15} {r['setting']:<22} {r['faces']:>9d} "
                     f"{r['error_mm']:>12.4f} {extra} {r['seconds']:>7.3f}")
    for method in ("shrinkwrap", "shrinkwrap+tol"):
        ratios = [mc_faces_at(rows, r["error_mm"]) / r["faces"] for r in rows
                  if r["method"] == method]
        ratios = [x for x in ratios if np.isfinite(x)]
        if ratios:
            lines.append(f"{method}: marching cubes needs {np.median(ratios):.2f}x the triangles "
                         f"at equal error (median; range {min(ratios):.2f}-{max(ratios):.2f}x)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer settings")
    ap.add_argument("--json", type=Path, help="write the measured numbers here")
    args = ap.parse_args(argv)
    if args.quick:
        groups = (QUICK_MC, QUICK_PAPER, QUICK_TOL)
    else:
        groups = (MC_SPACINGS_MM, PAPER_SETTINGS, TOLERANCES_MM)
    result = measure(jtongue.ShapeParams.default(), *groups)
    print(table(result))
    if args.json:
        write_text_atomic(args.json, json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
