"""The animated GLB of an animation's frames, through the one glTF writer
(:func:`jtongue.tessellate.glb_bytes`: metres, glTF axes, normals, a material).

Marching-cubes frames have different vertex counts (the surface is re-tessellated every frame,
paper §4): each frame is its own node, shown by STEP scale keys.  Frames of one topology (a
fixed-topology mesher) can instead be one mesh with a morph target per frame
(:func:`morph_glb`).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..tessellate import TONGUE_RGBA as TONGUE_RGBA, Mesh, frame_morph, glb_bytes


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
    return glb_bytes(list(meshes), times=times, name=name)


def morph_glb(meshes: Sequence[Mesh], times: Sequence[float], *, name: str = "tongue") -> bytes:
    """GLB bytes of frames of one topology as one mesh: frame 0 the base, a morph target per
    later frame and a LINEAR weights animation (:func:`jtongue.tessellate.frame_morph`)."""
    base, morph = frame_morph(list(meshes), times)
    return glb_bytes(base, morph=morph, name=name)
