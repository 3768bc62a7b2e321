"""The triangle mesh both tessellators return, with its geometry from :mod:`trimesh`."""

from __future__ import annotations

import os
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._errors import InputError
from .._io import write_bytes_atomic

if TYPE_CHECKING:
    import trimesh

#: Mesh file formats :meth:`Mesh.save` writes, by suffix.
MESH_FORMATS = ("obj", "ply", "stl", "glb")


class Mesh:
    """A closed triangle mesh in mm, with plain cached properties computed by trimesh.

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
    def _trimesh(self) -> trimesh.Trimesh:
        """The one trimesh view every property reads; ``process=False`` keeps the vertices and
        faces exactly as given (no merging, no reordering)."""
        # imported here: trimesh costs more to import than the rest of jtongue's mesh code,
        # and a program that never asks a mesh property (fitting) should not pay for it
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False, validate=False)

    @cached_property
    def face_normals(self) -> np.ndarray:
        """Unit normals of the faces (zero for a degenerate face)."""
        return np.asarray(self._trimesh.face_normals)

    @cached_property
    def area(self) -> float:
        """Surface area, mm^2."""
        return float(self._trimesh.area)

    @cached_property
    def volume(self) -> float:
        """Enclosed volume, mm^3 (positive for outward-facing faces)."""
        return float(self._trimesh.volume)

    @cached_property
    def edges_unique(self) -> np.ndarray:
        """(E, 2) unique undirected edges, each as (smaller, larger) vertex index."""
        return np.asarray(self._trimesh.edges_unique)

    @cached_property
    def is_watertight(self) -> bool:
        """Every edge is shared by exactly two faces, with opposite orientation."""
        t = self._trimesh
        return bool(t.is_watertight and t.is_winding_consistent)

    @cached_property
    def euler_number(self) -> int:
        """V - E + F over the referenced vertices (2 for a sphere-like surface)."""
        return int(self._trimesh.euler_number)

    @cached_property
    def n_components(self) -> int:
        """Number of connected components of the mesh (vertices joined by edges)."""
        t = self._trimesh
        # trimesh counts every vertex no face uses as a component of its own
        return int(t.body_count - np.count_nonzero(~t.referenced_vertices))

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        """Area-weighted unit vertex normals (zero for a vertex no face uses)."""
        import trimesh

        t = self._trimesh
        # the sum of the faces' cross products (twice their area times their unit normal);
        # trimesh's own vertex_normals weight by corner angle instead
        return trimesh.geometry.mean_vertex_normals(len(self.vertices), self.faces,
                                                    t.triangles_cross, sparse=t.faces_sparse)

    @cached_property
    def bounds(self) -> np.ndarray:
        """(2, 3) min and max corner of the vertices the faces use, mm."""
        b = self._trimesh.bounds
        if b is None:
            raise InputError("a mesh without faces has no bounds")
        return np.asarray(b)

    def to_trimesh(self) -> trimesh.Trimesh:
        """The same mesh as a new :class:`trimesh.Trimesh` (no processing; changing it leaves
        this mesh as it is)."""
        import trimesh

        return trimesh.Trimesh(self.vertices.copy(), self.faces.copy(), process=False)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the mesh; the format follows the suffix (obj, ply, stl, glb).

        OBJ, PLY and STL are in mm in the model frame (x anterior, y superior, z left); OBJ
        carries the vertex normals (``vn``).  GLB follows glTF: metres, +Y up, +Z forward,
        with normals and a material (:func:`jtongue.tessellate.glb_bytes`).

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
        if fmt == "glb":
            # the one glTF convention (metres, glTF axes, normals, a material): _gltf
            from ._gltf import glb_bytes

            data = glb_bytes(self, name=path.stem)
        elif fmt == "obj":
            data = self.obj_text().encode()
        else:
            data = self.to_trimesh().export(file_type=fmt)
        if isinstance(data, str):
            data = data.encode()
        write_bytes_atomic(path, data)
        return path

    def obj_text(self) -> str:
        """Wavefront OBJ: ``v`` (mm, model frame), ``vn`` (the unit vertex normals) and
        ``f a//a b//b c//c`` (1-based, counter-clockwise seen from outside)."""
        import io

        out = io.StringIO()
        out.write("# jtongue mesh: mm; x anterior, y superior, z left (model frame)\n")
        normals = self.vertex_normals.copy()
        length = np.linalg.norm(normals, axis=1)
        normals[length <= 1e-12] = (0.0, 1.0, 0.0)  # a vertex no face uses: any unit vector
        np.savetxt(out, self.vertices, fmt="v %.6f %.6f %.6f")
        np.savetxt(out, normals, fmt="vn %.6f %.6f %.6f")
        f = self.faces + 1
        np.savetxt(out, np.repeat(f, 2, axis=1), fmt="f %d//%d %d//%d %d//%d")
        return out.getvalue()
