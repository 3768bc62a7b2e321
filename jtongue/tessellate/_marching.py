"""Marching cubes with Newton refinement.

The field is sampled on a regular grid and :func:`skimage.measure.marching_cubes` extracts the
level ``V0``; every vertex is then moved onto the exact iso-surface with Newton steps.  The grid
is evaluated narrow-band: a coarse grid locates the surface, and the fine grid is evaluated only
in coarse cells the surface may cross.
"""

from __future__ import annotations

import math

import numpy as np
from skimage import measure

from .._errors import InputError
from ..model import ShapeParams, skeleton
from ._kernels import eval_field, eval_field_and_gradient
from ._mesh import Mesh

#: Largest grid (nodes) tessellate will allocate.
MAX_GRID_NODES = 60_000_000
#: Coarse-to-fine factor of the narrow-band evaluation.
_COARSE = 4
#: Half-width of the evaluated band, in coarse-cell diagonals of effective distance rho/f.
BAND_FACTOR = 0.6


def _upsample(coarse: np.ndarray, k: int) -> np.ndarray:
    """Trilinear upsampling by an integer factor (node-aligned grids)."""
    out = coarse
    for axis in range(3):
        m = out.shape[axis]
        idx = np.arange((m - 1) * k + 1)
        i0 = np.minimum(idx // k, m - 2)
        w = (idx - i0 * k) / k
        shape = [1, 1, 1]
        shape[axis] = -1
        w = w.reshape(shape).astype(out.dtype)
        out = np.take(out, i0, axis=axis) * (1 - w) + np.take(out, i0 + 1, axis=axis) * w
    return out


def _grid_values(P, rho, V0, origin, h, counts, narrow_band: bool):
    """Field on the fine grid; returns (values, mask of evaluated cells, evaluations)."""
    k = _COARSE
    if not narrow_band:
        axes = [origin[i] + h * np.arange(counts[i]) for i in range(3)]
        X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        return np.array(eval_field(P, rho, X).reshape(counts)), None, len(X)
    mc = [(c - 1) // k + 1 for c in counts]
    caxes = [origin[i] + k * h * np.arange(mc[i]) for i in range(3)]
    C = np.stack(np.meshgrid(*caxes, indexing="ij"), axis=-1).reshape(-1, 3)
    fc = eval_field(P, rho, C).reshape(mc)
    # A cell may hold the surface when its corners straddle V0, or when a corner's
    # effective distance rho / f is within the cell diagonal of the surface's rho / V0.
    deff = rho / np.maximum(fc, 1e-30)
    near = np.abs(deff - rho / V0) <= BAND_FACTOR * k * h * math.sqrt(3.0)
    above = fc >= V0
    cell_any = np.zeros([m - 1 for m in mc], dtype=bool)
    cell_all = np.ones_like(cell_any)
    cell_near = np.zeros_like(cell_any)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                sl = tuple(slice(d, m - 1 + d) for d, m in zip((dx, dy, dz), mc, strict=True))
                cell_any |= above[sl]
                cell_all &= above[sl]
                cell_near |= near[sl]
    active = (cell_any & ~cell_all) | cell_near
    values = _upsample(fc, k)
    # Fine cells of the active coarse cells, and the fine nodes at their corners.
    cell_mask = np.repeat(np.repeat(np.repeat(active, k, 0), k, 1), k, 2)
    node_mask = np.zeros(values.shape, dtype=bool)
    cx, cy, cz = cell_mask.shape
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                node_mask[dx : dx + cx, dy : dy + cy, dz : dz + cz] |= cell_mask
    idx = np.nonzero(node_mask)
    pts = np.stack([origin[i] + h * idx[i] for i in range(3)], axis=-1)
    values[idx] = eval_field(P, rho, pts)
    mask = np.zeros(values.shape, dtype=bool)
    mask[:cx, :cy, :cz] = cell_mask
    return values, mask, len(C) + len(pts)


def _newton_refine(P, rho, V0, verts: np.ndarray, steps: int = 4, tol: float = 1e-4):
    """Move vertices onto f = V0 along the gradient; returns vertices and final error (mm)."""
    v = verts.astype(np.float64)
    err = np.full(len(v), np.inf)
    for _ in range(steps):
        f, g = eval_field_and_gradient(P, rho, v)
        g2 = np.maximum(np.sum(g * g, axis=1), 1e-300)
        delta = (f - V0)[:, None] * g / g2[:, None]
        err = np.abs(f - V0) / np.sqrt(g2)
        if err.max() <= tol:
            return v, err
        # damp very large steps (a vertex far from the surface would overshoot)
        norm = np.linalg.norm(delta, axis=1, keepdims=True)
        delta = np.where(norm > 2.0, delta * (2.0 / np.maximum(norm, 1e-300)), delta)
        v = v - delta
    f, g = eval_field_and_gradient(P, rho, v)
    err = np.abs(f - V0) / np.sqrt(np.maximum(np.sum(g * g, axis=1), 1e-300))
    return v, err


def surface_offset(params: ShapeParams) -> float:
    """Rough distance (mm) of the surface from the skeleton, ``rho / V0``."""
    return float(params.rho) / float(params.V0)


def _signed_volume(verts: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume (mm^3), negative when the faces point inwards."""
    t = verts[faces]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def marching_cubes(params: ShapeParams, spacing_mm: float = 1.0, *, refine: bool = True,
                   narrow_band: bool = True) -> Mesh:
    """Marching-cubes mesh of the surface ``f = V0`` of ``params``.

    Parameters
    ----------
    params : ShapeParams
        Shape parameters (scalar fields).
    spacing_mm : float
        Grid spacing, mm.
    refine : bool
        Move vertices onto the exact surface with Newton steps (at most four, stopping once
        every vertex has ``|f - V0| / |grad f| <= 1e-4`` mm).
    narrow_band : bool
        Evaluate the fine grid only near the surface (same mesh, fewer evaluations).

    Returns
    -------
    Mesh
        Closed, outward-facing mesh in mm; ``mesh.info`` holds the grid, the number of field
        evaluations and the largest vertex error.
    """
    if not (np.isfinite(spacing_mm) and spacing_mm > 0):
        raise InputError(f"spacing_mm must be a positive number of mm, got {spacing_mm}")
    params.validate()
    P = np.asarray(skeleton(params), dtype=np.float64)
    rho, V0 = float(params.rho), float(params.V0)
    h = float(spacing_mm)
    pad = 1.6 * rho / V0 + 2 * h
    for _attempt in range(4):
        lo = P.min(axis=0) - pad
        hi = P.max(axis=0) + pad
        k = _COARSE
        counts = [int(math.ceil((hi[i] - lo[i]) / (k * h))) * k + 1 for i in range(3)]
        total = counts[0] * counts[1] * counts[2]
        if total > MAX_GRID_NODES:
            raise InputError(
                f"spacing_mm={spacing_mm} needs a grid of {total:,} nodes "
                f"({' x '.join(map(str, counts))}), more than the limit {MAX_GRID_NODES:,}; "
                "use a larger spacing"
            )
        values, mask, n_eval = _grid_values(P, rho, V0, lo, h, counts, narrow_band)
        shell = np.concatenate([
            values[[0, -1]].ravel(), values[:, [0, -1]].ravel(), values[:, :, [0, -1]].ravel()
        ])
        if np.all(shell < V0):
            break
        pad *= 1.5
    else:  # pragma: no cover - the far field decays like rho/|r|, so this cannot persist
        raise RuntimeError("the surface did not fit in the sampling box")
    verts, faces, _, _ = measure.marching_cubes(
        values, level=V0, spacing=(h, h, h), mask=mask, allow_degenerate=False
    )
    verts = verts + lo
    err = None
    if refine:
        verts, err = _newton_refine(P, rho, V0, verts)
    volume = _signed_volume(verts, faces)
    if volume < 0:
        faces, volume = faces[:, ::-1], -volume
    mesh = Mesh(verts, faces)
    # The orientation test has just computed the volume (the same surface integral trimesh
    # evaluates, equal to ~1e-15); caching it spares trimesh's slower mass properties
    # (~20 ms at 1 mm) on the common tessellate(...).volume.
    mesh.__dict__["volume"] = volume
    mesh.info.update(
        method="marching_cubes",
        spacing_mm=h,
        grid=tuple(counts),
        field_evaluations=int(n_eval),
        max_vertex_error_mm=None if err is None else float(err.max()),
    )
    return mesh
