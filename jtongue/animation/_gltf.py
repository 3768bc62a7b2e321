"""One glTF 2.0 binary (GLB) holding every frame of an animation, for Blender and the web.

The frames' meshes have different vertex counts (the surface is re-tessellated every frame,
paper §4), so they cannot be morph targets of one mesh.  Each frame is its own node; a STEP
scale animation shows a node (scale 1) during its frame and hides it (scale 0) otherwise.
Blender's glTF importer plays this as an object per frame that switches on and off.

Axes are mapped by meaning: glTF's front (+Z), up (+Y) and the asset's left (+X) are the model's
anterior x, superior y and the speaker's left z; lengths go from mm to metres.  The map is a
reflection of the numbers, so the triangle order is reversed to keep the normals outward.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Sequence

import numpy as np

from .._errors import InputError
from ..tessellate import Mesh

#: Model (x, y, z) -> glTF (X, Y, Z), mm -> m.
_AXES = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
_SCALE = 1e-3
_FLOAT, _UINT = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
#: Tongue colour (linear RGBA) of the material.
TONGUE_RGBA = (0.80, 0.24, 0.28, 1.0)


class _Buffer:
    """Binary chunk under construction: views and accessors appended as they come."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, *, kind: str, component: int, target: int | None,
            bounds: bool = False) -> int:
        while len(self.data) % 4:
            self.data.append(0)
        raw = np.ascontiguousarray(array).tobytes()
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.data += raw
        self.views.append(view)
        acc = {"bufferView": len(self.views) - 1, "componentType": component,
               "count": int(array.shape[0]), "type": kind}
        if bounds:
            flat = array.reshape(array.shape[0], -1)
            acc["min"] = flat.min(axis=0).astype(float).tolist()
            acc["max"] = flat.max(axis=0).astype(float).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _visibility_keys(k: int, times: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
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
    return (np.asarray(t, dtype=np.float32),
            np.repeat(np.asarray(s, dtype=np.float32)[:, None], 3, axis=1))


def animated_glb(meshes: Sequence[Mesh], times: Sequence[float], *,
                 name: str = "tongue") -> bytes:
    """GLB bytes with one node per frame and a STEP scale animation that plays them.

    Parameters
    ----------
    meshes : sequence of Mesh
        One mesh per frame, mm in the model frame.
    times : sequence of float, s
        Start time of each frame (increasing).
    name : str
        Name of the root node and the animation.
    """
    if len(meshes) == 0 or len(meshes) != len(times):
        raise InputError(f"animated_glb needs one time per mesh, got {len(meshes)} meshes and "
                         f"{len(times)} times")
    if np.any(np.diff(np.asarray(times, dtype=float)) <= 0):
        raise InputError("animated_glb: frame times must increase")
    flip = np.linalg.det(_AXES) < 0
    buf = _Buffer()
    gl_meshes, nodes, channels, samplers = [], [], [], []
    for k, mesh in enumerate(meshes):
        pos = (mesh.vertices @ _AXES.T * _SCALE).astype(np.float32)
        nrm = (mesh.vertex_normals @ _AXES.T).astype(np.float32)
        faces = mesh.faces[:, ::-1] if flip else mesh.faces
        a_pos = buf.add(pos, kind="VEC3", component=_FLOAT, target=_ARRAY_BUFFER, bounds=True)
        a_nrm = buf.add(nrm, kind="VEC3", component=_FLOAT, target=_ARRAY_BUFFER)
        a_idx = buf.add(faces.astype(np.uint32).reshape(-1), kind="SCALAR", component=_UINT,
                        target=_ELEMENT_ARRAY_BUFFER)
        gl_meshes.append({"name": f"frame_{k:04d}", "primitives": [
            {"attributes": {"POSITION": a_pos, "NORMAL": a_nrm}, "indices": a_idx,
             "material": 0}]})
        node = {"name": f"frame_{k:04d}", "mesh": k}
        if k > 0:
            node["scale"] = [0.0, 0.0, 0.0]
        nodes.append(node)
        if len(meshes) > 1:
            kt, ks = _visibility_keys(k, times)
            a_t = buf.add(kt, kind="SCALAR", component=_FLOAT, target=None, bounds=True)
            a_s = buf.add(ks, kind="VEC3", component=_FLOAT, target=None)
            samplers.append({"input": a_t, "output": a_s, "interpolation": "STEP"})
            channels.append({"sampler": len(samplers) - 1,
                             "target": {"node": k + 1, "path": "scale"}})
    root = {"name": name, "children": list(range(1, len(meshes) + 1))}
    doc = {
        "asset": {"version": "2.0", "generator": "jtongue"},
        "scene": 0,
        "scenes": [{"name": name, "nodes": [0]}],
        "nodes": [root, *nodes],
        "meshes": gl_meshes,
        "materials": [{"name": "tongue", "pbrMetallicRoughness": {
            "baseColorFactor": list(TONGUE_RGBA), "metallicFactor": 0.0,
            "roughnessFactor": 0.6}}],
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(buf.data)}],
    }
    if channels:
        doc["animations"] = [{"name": name, "channels": channels, "samplers": samplers}]
    return _pack(doc, bytes(buf.data))


def _pack(doc: dict, binary: bytes) -> bytes:
    """GLB container: 12-byte header, JSON chunk (space-padded), BIN chunk (zero-padded)."""
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return (struct.pack("<4sII", b"glTF", 2, total)
            + struct.pack("<I4s", len(text), b"JSON") + text
            + struct.pack("<I4s", len(binary), b"BIN\0") + binary)
