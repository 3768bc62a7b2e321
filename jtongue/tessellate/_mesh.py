"""Triangle meshes of the tongue surface ``f = V0``.

:func:`tessellate` turns shape parameters into a :class:`Mesh`.  The default method samples the
field on a regular grid and runs :func:`skimage.measure.marching_cubes`, then moves every vertex
onto the exact iso-surface with Newton steps.  The grid is evaluated narrow-band: a coarse grid
locates the surface, and the fine grid is evaluated only in coarse cells the surface may cross.
"""

from __future__ import annotations

import math
import os
from functools import cached_property
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from skimage import measure

from .._errors import InputError
from .._io import write_bytes_atomic
from .._padding import bucket
from ..model import ShapeParams, field_and_gradient_from_skeleton, field_from_skeleton, skeleton

#: Mesh file formats :meth:`Mesh.save` writes, by suffix.
MESH_FORMATS = ("obj", "ply", "stl", "glb")
#: Largest grid (nodes) tessellate will allocate.
MAX_GRID_NODES = 60_000_000
#: Coarse-to-fine factor of the narrow-band evaluation.
_COARSE = 4
#: Half-width of the evaluated band, in coarse-cell diagonals of effective distance rho/f.
BAND_FACTOR = 0.6


class Mesh:
    """A closed triangle mesh in mm, with plain cached properties (trimesh style).

    Parameters
    ----------
    vertices : (V, 3) array_like, mm
    faces : (F, 3) array_like of int
        Counter-clockwise seen from outside (outward normals).
    info : dict, optional
        Provenance: method, spacing, number of field evaluations, ...
    """

    def __init__(self, vertices: Any, faces: Any, info: dict | None = None):
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise InputError(f"Mesh.vertices must be (V, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise InputError(f"Mesh.faces must be (F, 3), got {self.faces.shape}")
        self.info = dict(info or {})

    def __repr__(self) -> str:
        return f"Mesh({len(self.vertices)} vertices, {len(self.faces)} faces)"

    @cached_property
    def _tri(self) -> np.ndarray:
        return self.vertices[self.faces]

    @cached_property
    def face_normals(self) -> np.ndarray:
        """Unit normals of the faces."""
        t = self._tri
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

    @cached_property
    def area(self) -> float:
        """Surface area, mm^2."""
        t = self._tri
        cross = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        return float(0.5 * np.linalg.norm(cross, axis=1).sum())

    @cached_property
    def volume(self) -> float:
        """Enclosed volume, mm^3 (positive for outward-facing faces)."""
        t = self._tri
        return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)

    @cached_property
    def edges_unique(self) -> np.ndarray:
        """(E, 2) unique undirected edges."""
        e = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        return np.unique(e, axis=0)

    @cached_property
    def is_watertight(self) -> bool:
        """Every edge is shared by exactly two faces, with opposite orientation."""
        directed = self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        und = np.sort(directed, axis=1)
        _, counts = np.unique(und, axis=0, return_counts=True)
        if len(counts) == 0 or np.any(counts != 2):
            return False
        # consistent winding: each directed edge appears once
        _, dcounts = np.unique(directed, axis=0, return_counts=True)
        return bool(np.all(dcounts == 1))

    @cached_property
    def euler_number(self) -> int:
        """V - E + F over the referenced vertices (2 for a sphere-like surface)."""
        used = np.unique(self.faces)
        return int(len(used) - len(self.edges_unique) + len(self.faces))

    @cached_property
    def n_components(self) -> int:
        """Number of connected components of the face graph."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        n = len(self.vertices)
        e = self.edges_unique
        graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
        _, labels = connected_components(graph, directed=False)
        return int(len(np.unique(labels[np.unique(self.faces)])))

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        """Area-weighted unit vertex normals."""
        t = self._tri
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        vn = np.zeros_like(self.vertices)
        for k in range(3):
            np.add.at(vn, self.faces[:, k], n)
        return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)

    @cached_property
    def bounds(self) -> np.ndarray:
        """(2, 3) min and max corner, mm."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def to_trimesh(self):
        """The same mesh as a :class:`trimesh.Trimesh` (no processing)."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the mesh; the format follows the suffix (obj, ply, stl, glb).

        The file is written to a temporary name in the same folder and renamed, so a failed
        write leaves nothing behind.
        """
        path = Path(path)
        fmt = path.suffix.lower().lstrip(".")
        if fmt not in MESH_FORMATS:
            raise InputError(
                f"cannot write {path}: unknown mesh format {path.suffix!r}; "
                f"use one of {', '.join('.' + f for f in MESH_FORMATS)}"
            )
        data = self.to_trimesh().export(file_type=fmt)
        if isinstance(data, str):
            data = data.encode()
        write_bytes_atomic(path, data)
        return path


# ---------------------------------------------------------------------- field evaluation
@jax.jit
def _field_points(P, rho, pts):
    return field_from_skeleton(P, rho, pts)


@jax.jit
def _field_grad_points(P, rho, pts):
    return field_and_gradient_from_skeleton(P, rho, pts)


def _eval(P, rho, pts: np.ndarray, dtype=np.float32) -> np.ndarray:
    n = len(pts)
    m = bucket(n, 4096)
    buf = np.zeros((m, 3), dtype=dtype)
    buf[:n] = pts
    buf[n:] = pts[0] if n else 0.0
    return np.asarray(_field_points(jnp.asarray(P, dtype), jnp.asarray(rho, dtype), buf))[:n]


def _eval_grad(P, rho, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = len(pts)
    m = bucket(n, 4096)
    buf = np.zeros((m, 3))
    buf[:n] = pts
    buf[n:] = pts[0] if n else 0.0
    f, g = _field_grad_points(jnp.asarray(P), jnp.asarray(rho), buf)
    return np.asarray(f)[:n], np.asarray(g)[:n]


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
    nx, ny, nz = counts
    k = _COARSE
    if not narrow_band:
        axes = [origin[i] + h * np.arange(counts[i]) for i in range(3)]
        X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        return np.array(_eval(P, rho, X).reshape(counts)), None, len(X)
    mc = [(c - 1) // k + 1 for c in counts]
    caxes = [origin[i] + k * h * np.arange(mc[i]) for i in range(3)]
    C = np.stack(np.meshgrid(*caxes, indexing="ij"), axis=-1).reshape(-1, 3)
    fc = _eval(P, rho, C).reshape(mc)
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
    values[idx] = _eval(P, rho, pts)
    mask = np.zeros(values.shape, dtype=bool)
    mask[:cx, :cy, :cz] = cell_mask
    return values, mask, len(C) + len(pts)


def _newton_refine(P, rho, V0, verts: np.ndarray, steps: int = 4, tol: float = 1e-4):
    """Move vertices onto f = V0 along the gradient; returns vertices and final error (mm)."""
    v = verts.astype(np.float64)
    err = np.full(len(v), np.inf)
    for _ in range(steps):
        f, g = _eval_grad(P, rho, v)
        g2 = np.maximum(np.sum(g * g, axis=1), 1e-300)
        delta = (f - V0)[:, None] * g / g2[:, None]
        err = np.abs(f - V0) / np.sqrt(g2)
        if err.max() <= tol:
            return v, err
        # damp very large steps (a vertex far from the surface would overshoot)
        norm = np.linalg.norm(delta, axis=1, keepdims=True)
        delta = np.where(norm > 2.0, delta * (2.0 / np.maximum(norm, 1e-300)), delta)
        v = v - delta
    f, g = _eval_grad(P, rho, v)
    err = np.abs(f - V0) / np.sqrt(np.maximum(np.sum(g * g, axis=1), 1e-300))
    return v, err


def surface_offset(params: ShapeParams) -> float:
    """Rough distance (mm) of the surface from the skeleton, ``rho / V0``."""
    return float(params.rho) / float(params.V0)


def tessellate(params: ShapeParams, method: str = "marching_cubes", spacing_mm: float = 1.0,
               *, refine: bool = True, narrow_band: bool = True, **options: Any) -> Mesh:
    """Triangle mesh of the tongue surface ``f = V0`` of ``params``.

    Parameters
    ----------
    params : ShapeParams
        Shape parameters (scalar fields).
    method : {"marching_cubes", "shrinkwrap"}
        ``"marching_cubes"`` samples the field on a grid of ``spacing_mm``;
        ``"shrinkwrap"`` is the paper's adaptive tessellator (options ``alpha``, ``lmax``).
    spacing_mm : float
        Grid spacing of marching cubes, mm.
    refine : bool
        Move vertices onto the exact surface with Newton steps
        (``|f - V0| / |grad f| <= 1e-3`` mm).
    narrow_band : bool
        Evaluate the fine grid only near the surface (same mesh, fewer evaluations).

    Returns
    -------
    Mesh
        Closed, outward-facing mesh in mm; ``mesh.info`` holds the grid, the number of field
        evaluations and the largest vertex error.
    """
    if method == "shrinkwrap":
        from ._shrinkwrap import shrinkwrap

        if spacing_mm != 1.0 or not refine or not narrow_band:
            raise InputError("spacing_mm, refine and narrow_band are marching-cubes options; "
                            "shrinkwrap takes alpha, lmax and tolerance_mm")

        return shrinkwrap(params, **options)
    if method != "marching_cubes":
        raise InputError(
            f"unknown tessellation method {method!r}; use 'marching_cubes' or 'shrinkwrap'"
        )
    if options:
        raise TypeError(f"unexpected options for marching_cubes: {sorted(options)}")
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
    mesh = Mesh(verts, faces)
    if mesh.volume < 0:
        mesh = Mesh(verts, faces[:, ::-1])
    mesh.info.update(
        method="marching_cubes",
        spacing_mm=h,
        grid=tuple(counts),
        field_evaluations=int(n_eval),
        max_vertex_error_mm=None if err is None else float(err.max()),
    )
    return mesh
