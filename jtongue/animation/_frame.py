"""One animation frame: what the frame pipeline produces and the video renderer draws.

Its own module, so that the pipeline (``_animate``) and the renderer (``_video``) both import
it and neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model import ShapeParams
from ..tessellate import Mesh


@dataclass(frozen=True)
class AnimationFrame:
    """One rendered frame.

    Attributes
    ----------
    index : int
    time : float, s
        ``index / fps``.
    params : ShapeParams
        The parameters that were tessellated (after pass 1, and with the volume-keeping
        ``V0`` when that is on).
    mesh : Mesh
        The tongue surface after pass 2 (inside the true palate).
    aus : {AU: float}
        Lip Action Unit intensities, 0..1.
    segment : int
        Index of the timeline segment sounding at ``time``.
    phoneme : str
        Its ARPAbet label (``PAU`` for a pause).
    pass1_moved : bool
        Pass 1 changed the parameters of this frame.
    projected_vertices : int
        Mesh vertices pass 2 projected onto the palate.
    volume_error : float or None
        Relative volume error of the volume-keeping solve (``None`` when it is off).
    """

    index: int
    time: float
    params: ShapeParams
    mesh: Mesh
    aus: dict[int, float]
    segment: int
    phoneme: str
    pass1_moved: bool
    projected_vertices: int
    volume_error: float | None = None
