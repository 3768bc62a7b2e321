"""The one glTF 2.0 binary (GLB) writer: a static mesh, a per-frame animation, or one mesh
with morph targets and a weights animation, all in one convention.

Convention (every GLB jtongue writes):

* **Units**: metres (glTF's unit); the model's mm are scaled by 1e-3.
* **Axes** are mapped by meaning: glTF's front (+Z), up (+Y) and the asset's left (+X) are the
  model's anterior x, superior y and the speaker's left z.  The map is a reflection of the
  numbers (a swap of x and z), so the triangle order is reversed to keep the faces
  counter-clockwise seen from outside, and the normals outward.
* **Per-vertex normals** (area-weighted, unit length) on every primitive; a vertex that no face
  uses gets +Y so that every normal is a unit vector.
* **One PBR material** (:data:`TONGUE_RGBA`, not metallic, roughness 0.6).
* ``min``/``max`` on every POSITION accessor and every animation input; every buffer view
  starts on a 4-byte boundary.

Three kinds of file:

* **static** (:func:`glb_bytes` of one mesh): one node, one mesh;
* **per-frame** (``times=``, one mesh per frame): the frames may differ in vertex count, so
  each frame is its own node, and a STEP scale animation shows a node (scale 1) during its
  frame and hides it (scale 0) otherwise;
* **morph** (``morph=`` :class:`MorphTargets`): one mesh whose base is the given mesh and whose
  morph targets are other vertex positions of the same topology, stored as POSITION and
  NORMAL deltas; the target names are in ``mesh.extras.targetNames`` (what Blender's importer
  and three.js read for shape-key / morph names), and an optional LINEAR ``weights``
  animation drives them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .._errors import InputError
from .._io import write_bytes_atomic


@runtime_checkable
class MeshLike(Protocol):
    """What the writer reads of a mesh (a :class:`jtongue.Mesh`; ``_mesh`` imports this
    module, so the type is structural): vertices (V, 3) mm, outward faces (F, 3), unit
    vertex normals (V, 3)."""

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def vertex_normals(self) -> np.ndarray: ...


def area_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (the sum of the faces' cross products at each vertex,
    as :attr:`jtongue.Mesh.vertex_normals`); zero for a vertex no face uses."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], cross)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)

#: Model (x, y, z) -> glTF (X, Y, Z): anterior -> +Z (front), superior -> +Y, left -> +X.
AXES = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
#: Model mm -> glTF metres.
SCALE = 1e-3
#: Tongue colour (linear RGBA) of the material.
TONGUE_RGBA = (0.80, 0.24, 0.28, 1.0)
_FLOAT, _UINT = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_FLIP = bool(np.linalg.det(AXES) < 0)


def to_gltf_points(points_mm: Any) -> np.ndarray:
    """Model-frame points (mm) as glTF positions (m, glTF axes), float32."""
    return (np.asarray(points_mm, dtype=float) @ AXES.T * SCALE).astype(np.float32)


def to_gltf_vectors(vectors: Any) -> np.ndarray:
    """Model-frame directions (unit normals) in glTF axes, float32 (no scaling)."""
    return (np.asarray(vectors, dtype=float) @ AXES.T).astype(np.float32)


def _unit_normals(normals: np.ndarray) -> np.ndarray:
    """Normals with every zero (unused vertex) or non-finite row replaced by +Y (model y)."""
    n = np.array(normals, dtype=float)
    length = np.linalg.norm(n, axis=-1)
    bad = ~(np.isfinite(length) & (length > 1e-12))
    n[bad] = (0.0, 1.0, 0.0)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


@dataclass(frozen=True)
class MorphTargets:
    """Morph targets of one base mesh, and optionally the weights that animate them.

    Attributes
    ----------
    positions : (K, N, 3) array, mm
        Vertex positions of each target in the model frame (absolute; the file stores them as
        deltas from the base).  Same vertex order as the base mesh.
    names : sequence of str
        One name per target (``mesh.extras.targetNames``).
    normals : (K, N, 3) array, optional
        Unit vertex normals of each target (default: computed from ``positions`` and the base
        faces, area-weighted).
    times : (T,) array, s, optional
        Times of the weights animation (strictly increasing).
    weights : (T, K) array, optional
        Weight of each target at each time (LINEAR interpolation between times).
    default_weights : (K,) array, optional
        The mesh's weights when no animation plays (default: the first row of ``weights``,
        else zeros).
    """

    positions: np.ndarray
    names: Sequence[str]
    normals: np.ndarray | None = None
    times: np.ndarray | None = None
    weights: np.ndarray | None = None
    default_weights: np.ndarray | None = None

    def checked(self, n_vertices: int) -> MorphTargets:
        """The same targets as float arrays, validated against a base of ``n_vertices``."""
        pos = np.asarray(self.positions, dtype=float)
        if pos.ndim != 3 or pos.shape[1:] != (n_vertices, 3) or pos.shape[0] < 1:
            raise InputError(f"morph targets must be (K, {n_vertices}, 3) positions for a base "
                             f"of {n_vertices} vertices, got {pos.shape}")
        if not np.all(np.isfinite(pos)):
            raise InputError("morph target positions must be finite")
        k = pos.shape[0]
        names = tuple(str(s) for s in self.names)
        if len(names) != k or len(set(names)) != k:
            raise InputError(f"morph targets need {k} distinct names, got {len(names)} "
                             f"({len(set(names))} distinct)")
        nrm = None if self.normals is None else np.asarray(self.normals, dtype=float)
        if nrm is not None and nrm.shape != pos.shape:
            raise InputError(f"morph target normals must be {pos.shape}, got {nrm.shape}")
        times = weights = None
        if (self.times is None) != (self.weights is None):
            raise InputError("a morph weights animation needs both times and weights")
        if self.times is not None:
            times = np.atleast_1d(np.asarray(self.times, dtype=float))
            weights = np.asarray(self.weights, dtype=float)
            if weights.shape != (times.size, k):
                raise InputError(f"morph weights must be ({times.size}, {k}) for {times.size} "
                                 f"times and {k} targets, got {weights.shape}")
            if not (np.all(np.isfinite(times)) and np.all(np.isfinite(weights))):
                raise InputError("morph times and weights must be finite")
            if np.any(np.diff(times.astype(np.float32)) <= 0):
                raise InputError("morph animation times must increase (at float32 precision)")
        dflt = self.default_weights
        if dflt is None:
            dflt = weights[0] if weights is not None else np.zeros(k)
        dflt = np.asarray(dflt, dtype=float)
        if dflt.shape != (k,):
            raise InputError(f"morph default weights must be ({k},), got {dflt.shape}")
        return MorphTargets(pos, names, nrm, times, weights, dflt)


class _Builder:
    """A glTF document under construction on pygltflib: one binary buffer, views and accessors
    appended as they come (each view 4-byte aligned)."""

    def __init__(self) -> None:
        import pygltflib

        self.g = pygltflib
        self.doc = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0", generator="jtongue"))
        self.data = bytearray()
        self.doc.materials.append(pygltflib.Material(
            name="tongue", doubleSided=False,
            pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(
                baseColorFactor=list(TONGUE_RGBA), metallicFactor=0.0, roughnessFactor=0.6)))

    def add(self, array: np.ndarray, *, kind: str, component: int = _FLOAT,
            target: int | None = None, bounds: bool = False) -> int:
        g = self.g
        self.data += b"\0" * (-len(self.data) % 4)
        raw = np.ascontiguousarray(array).tobytes()
        self.doc.bufferViews.append(g.BufferView(buffer=0, byteOffset=len(self.data),
                                                 byteLength=len(raw), target=target))
        self.data += raw
        acc = g.Accessor(bufferView=len(self.doc.bufferViews) - 1, componentType=component,
                         count=int(array.shape[0]), type=kind)
        if bounds:
            # the float32 values themselves, so the validator's exact comparison holds
            flat = np.asarray(array).reshape(array.shape[0], -1)
            acc.min = [float(v) for v in flat.min(axis=0)]
            acc.max = [float(v) for v in flat.max(axis=0)]
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1

    def primitive(self, mesh: MeshLike, morph: MorphTargets | None = None):
        """A triangle primitive of ``mesh`` (and its morph targets' deltas)."""
        g = self.g
        base = mesh.vertices
        pos = to_gltf_points(base)
        base_n = _unit_normals(mesh.vertex_normals)
        nrm = to_gltf_vectors(base_n)
        faces = mesh.faces[:, ::-1] if _FLIP else mesh.faces
        attrs = g.Attributes(
            POSITION=self.add(pos, kind="VEC3", target=_ARRAY_BUFFER, bounds=True),
            NORMAL=self.add(nrm, kind="VEC3", target=_ARRAY_BUFFER))
        idx = self.add(faces.astype(np.uint32).reshape(-1), kind="SCALAR", component=_UINT,
                       target=_ELEMENT_ARRAY_BUFFER)
        targets = []
        if morph is not None:
            for k in range(morph.positions.shape[0]):
                tpos = morph.positions[k]
                tn = (area_normals(tpos, mesh.faces) if morph.normals is None
                      else morph.normals[k])
                # deltas of the mapped float32 values, so base + delta is the target exactly
                # as a float32 consumer adds them
                dpos = to_gltf_points(tpos) - pos
                dnrm = to_gltf_vectors(_unit_normals(tn)) - nrm
                targets.append(g.Attributes(
                    POSITION=self.add(dpos, kind="VEC3", target=_ARRAY_BUFFER, bounds=True),
                    NORMAL=self.add(dnrm, kind="VEC3", target=_ARRAY_BUFFER)))
        return g.Primitive(attributes=attrs, indices=idx, material=0, targets=targets or [])

    def finish(self, name: str, roots: list[int]) -> bytes:
        g = self.g
        self.doc.scenes.append(g.Scene(name=name, nodes=roots))
        self.doc.scene = 0
        self.data += b"\0" * (-len(self.data) % 4)
        self.doc.buffers.append(g.Buffer(byteLength=len(self.data)))
        self.doc.set_binary_blob(bytes(self.data))
        return b"".join(self.doc.save_to_bytes())


def _check_mesh(mesh: Any, what: str) -> MeshLike:
    if not isinstance(mesh, MeshLike):
        raise InputError(f"{what} must be a jtongue Mesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise InputError(f"{what} has no faces")
    return mesh


def _visibility_keys(k: int, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """STEP keys (times, scales) that show frame ``k`` from ``times[k]`` to the next frame."""
    n = len(times)
    t, s = [], []
    if k > 0:
        t.append(0.0)
        s.append(0.0)
    t.append(float(times[k]))
    s.append(1.0)
    if k + 1 < n:
        t.append(float(times[k + 1]))
        s.append(0.0)
    scale = np.repeat(np.asarray(s, dtype=np.float32)[:, None], 3, axis=1)
    return np.asarray(t, dtype=np.float32), scale


def glb_bytes(meshes: MeshLike | Sequence[MeshLike], *, times: Sequence[float] | None = None,
              morph: MorphTargets | None = None, name: str = "tongue") -> bytes:
    """GLB bytes of a static mesh, a per-frame animation or a mesh with morph targets.

    Parameters
    ----------
    meshes : Mesh or sequence of Mesh
        One mesh (static, or the base of ``morph``), or one mesh per frame (with ``times``);
        mm in the model frame.
    times : sequence of float, s, optional
        Start time of each frame (strictly increasing): a per-frame animation, one node per
        frame shown by STEP scale keys.
    morph : MorphTargets, optional
        Morph targets of the one mesh, and their weights animation.
    name : str
        Name of the root node, the scene, the mesh (static, morph) and the animation.

    Returns
    -------
    bytes
        A GLB in the convention of this module (metres, glTF axes, normals, a material).
    """
    b = _Builder()
    g = b.g
    name = str(name) or "tongue"
    if isinstance(meshes, MeshLike):
        meshes = [meshes]
    meshes = [_check_mesh(m, f"mesh {k}") for k, m in enumerate(meshes)]
    if not meshes:
        raise InputError("glb_bytes needs at least one mesh")
    if times is not None and morph is not None:
        raise InputError("a GLB is either per-frame (times=) or morph (morph=), not both")
    if times is None:
        if len(meshes) != 1:
            raise InputError(f"{len(meshes)} meshes need their frame times (times=)")
        mesh = meshes[0]
        m = None if morph is None else morph.checked(len(mesh.vertices))
        prim = b.primitive(mesh, m)
        gl_mesh = g.Mesh(name=name, primitives=[prim])
        if m is not None:
            gl_mesh.extras = {"targetNames": list(m.names)}
            gl_mesh.weights = [float(w) for w in m.default_weights]
        b.doc.meshes.append(gl_mesh)
        b.doc.nodes.append(g.Node(name=name, mesh=0))
        if m is not None and m.times is not None:
            a_t = b.add(m.times.astype(np.float32), kind="SCALAR", bounds=True)
            a_w = b.add(m.weights.astype(np.float32).reshape(-1), kind="SCALAR")
            b.doc.animations.append(g.Animation(
                name=name, samplers=[g.AnimationSampler(input=a_t, output=a_w,
                                                        interpolation="LINEAR")],
                channels=[g.AnimationChannel(
                    sampler=0, target=g.AnimationChannelTarget(node=0, path="weights"))]))
        return b.finish(name, [0])
    t = np.asarray(times, dtype=float)
    if t.shape != (len(meshes),):
        raise InputError(f"a per-frame GLB needs one time per mesh, got {len(meshes)} meshes "
                         f"and {t.size} times")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t.astype(np.float32)) <= 0) or t[0] < 0:
        raise InputError("per-frame GLB: frame times must be >= 0 and increase")
    b.doc.nodes.append(g.Node(name=name, children=list(range(1, len(meshes) + 1))))
    samplers, channels = [], []
    for k, mesh in enumerate(meshes):
        b.doc.meshes.append(g.Mesh(name=f"frame_{k:04d}", primitives=[b.primitive(mesh)]))
        b.doc.nodes.append(g.Node(name=f"frame_{k:04d}", mesh=k,
                                  scale=[0.0, 0.0, 0.0] if k > 0 else None))
        if len(meshes) > 1:
            kt, ks = _visibility_keys(k, t)
            samplers.append(g.AnimationSampler(
                input=b.add(kt, kind="SCALAR", bounds=True), output=b.add(ks, kind="VEC3"),
                interpolation="STEP"))
            channels.append(g.AnimationChannel(
                sampler=len(samplers) - 1,
                target=g.AnimationChannelTarget(node=k + 1, path="scale")))
    if channels:
        b.doc.animations.append(g.Animation(name=name, samplers=samplers, channels=channels))
    return b.finish(name, [0])


def write_glb(path: str | os.PathLike, meshes: MeshLike | Sequence[MeshLike], *,
              times: Sequence[float] | None = None, morph: MorphTargets | None = None,
              name: str | None = None) -> Path:
    """Write :func:`glb_bytes` atomically (a temporary name in the same folder, renamed).

    ``name`` defaults to the file's stem.
    """
    path = Path(path)
    if path.suffix.lower() != ".glb":
        raise InputError(f"cannot write {path}: a GLB file needs the .glb suffix")
    data = glb_bytes(meshes, times=times, morph=morph, name=path.stem if name is None else name)
    write_bytes_atomic(path, data)
    return path


def frame_morph(meshes: Sequence[MeshLike], times: Sequence[float]
                ) -> tuple[MeshLike, MorphTargets]:
    """Frames of one topology as a base mesh and one morph target per later frame.

    Frame 0 is the base; frame ``k >= 1`` is target ``frame_NNNN``.  The weights animation
    holds weight 1 on frame ``k``'s target at ``times[k]`` (all 0 at frame 0), so LINEAR
    interpolation between two keys blends the two frames' vertex positions linearly.
    """
    meshes = [_check_mesh(m, f"frame {k}") for k, m in enumerate(meshes)]
    t = np.asarray(times, dtype=float)
    if len(meshes) < 2 or t.shape != (len(meshes),):
        raise InputError(f"a morph animation needs at least 2 frames and one time each, got "
                         f"{len(meshes)} frames and {t.size} times")
    base = meshes[0]
    for k, m in enumerate(meshes[1:], 1):
        if m.vertices.shape != base.vertices.shape or not np.array_equal(m.faces, base.faces):
            raise InputError(f"frame {k} has another topology than frame 0 ({len(m.vertices)} "
                             f"vs {len(base.vertices)} vertices): morph targets need meshes of "
                             "one topology (a fixed-topology mesher)")
    n = len(meshes)
    weights = np.zeros((n, n - 1))
    weights[np.arange(1, n), np.arange(n - 1)] = 1.0
    morph = MorphTargets(positions=np.stack([m.vertices for m in meshes[1:]]),
                         names=[f"frame_{k:04d}" for k in range(1, n)],
                         normals=np.stack([m.vertex_normals for m in meshes[1:]]),
                         times=t, weights=weights)
    return base, morph
