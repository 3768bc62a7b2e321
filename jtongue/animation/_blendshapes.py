"""A blend-shape rig of one speaker's tongue: one mesh, a morph target per viseme, for engines.

The base is the speaker's rest shape; every target is the speaker's tongue target of a
representative phoneme of one Oculus viseme (:data:`VISEME_PHONEMES`), plus ARKit's
``tongueOut`` (:func:`tongue_out_row`).  All targets share the base's vertices and faces: the
template mesh of the rest shape is carried onto each target surface
(:func:`jtongue.tessellate.carry_template`) along a straight path in shape parameters, out
and back, in one compiled scan.  The rig is written as one glTF mesh with morph targets
(:func:`jtongue.tessellate.glb_bytes`), optionally with the weights animation of an utterance
(:func:`jtongue.animation.viseme_weights`).

Names (``names=``):

* ``oculus``: ``sil PP FF ... ou`` and ``tongueOut``;
* ``rpm``: Ready Player Me / TalkingHead ``viseme_sil ... viseme_U`` and ``tongueOut``;
* ``arkit``: ARKit has no visemes.  The targets are the ARKit blend shapes of
  :data:`jtongue.animation.ARKIT_SHAPES`, each viseme being the combination of them in
  :data:`jtongue.animation.ARKIT_OF_VISEME` (matrix ``M``, 15 x 20).  ``tongueOut`` is the
  protruded shape; the other ARKit targets' deltas ``D`` are the minimum-norm least-squares
  solution of ``M[:, :-1] D = D_visemes - M[:, -1] d_tongueOut``, so that driving the rig with
  a viseme's ARKit coefficients gives its tongue as nearly as a linear rig with those names
  can; the residual per viseme is reported (``Rig.arkit_residual_mm``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._errors import InputError, check_positive
from ..coarticulation import SpeakerTargets
from ..tessellate import Mesh, MorphTargets, glb_bytes
from ._lipsync import (
    ARKIT_SHAPES,
    VISEMES,
    VisemeTrack,
    arkit_matrix,
    check_viseme_style,
    viseme_names,
)

#: The phoneme whose tongue target stands for each viseme (``None``: the rest shape, for the
#: silence and the lip visemes, whose tongue the phoneme leaves free).
VISEME_PHONEMES: dict[str, str | None] = {
    "sil": None, "PP": None, "FF": None, "TH": "TH", "DD": "T", "kk": "K", "CH": "SH",
    "SS": "S", "nn": "N", "RR": "R", "aa": "AA", "E": "EH", "ih": "IH", "oh": "AO",
    "ou": "UW",
}
#: ``tongueOut`` (weight 1): the tip this far in front of and below the upper incisal edge,
#: mm (model x, y): past the incisors, between them.
TONGUE_OUT_TIP_MM = (5.0, -5.0)
#: Steps of the straight parameter path from the rest shape to each target (and back).
PATH_STEPS = 6
#: Marching-cubes spacing of the path frames the carry re-tessellates (unused by the rig), mm.
_FALLBACK_MM = 8.0
#: Newton steps onto the surface of a target whose carry failed a check, and their longest
#: move, mm.
_NEWTON_STEPS = 8
_MAX_STEP_MM = 3.0


def tongue_out_row(targets: SpeakerTargets) -> np.ndarray:
    """Pose row (tip, angles, stretches, width scale) of ``tongueOut`` for a speaker.

    The rest pose with its tip moved to :data:`TONGUE_OUT_TIP_MM` and every median segment
    stretched to the model's limit (:data:`jtongue.speaker._anatomy.MAX_STRETCH`), the angles
    kept; :meth:`SpeakerTargets.flat` then gives it the speaker's volume through the widths, so
    the protruded tongue is long and thin, and its root comes forward with it.
    """
    from ..speaker._anatomy import MAX_STRETCH

    row = np.array(targets.neutral_row, dtype=float)
    row[0:2] = TONGUE_OUT_TIP_MM
    row[5:8] = MAX_STRETCH
    return row


#: Target names of the Oculus rig: the 15 visemes, then ``tongueOut``.
OCULUS_TARGETS: tuple[str, ...] = (*VISEMES, "tongueOut")


@dataclass(frozen=True)
class Rig:
    """A speaker's tongue rig: base mesh and morph targets of one topology.

    Attributes
    ----------
    base : Mesh
        The rest shape (mm, model frame).
    shapes : (16, N, 3) array, mm
        Vertex positions of the 15 viseme targets and ``tongueOut`` (:data:`OCULUS_TARGETS`),
        whatever the naming style.
    params : (16, 23) array
        Their shape parameters.
    style : str
        ``"oculus"``, ``"rpm"`` or ``"arkit"``: the names and targets written
        (:attr:`names`, :attr:`positions`).
    names : tuple of str
    positions : (K, N, 3) array, mm
        The targets written: :attr:`shapes` (oculus, rpm) or the ARKit least-squares targets.
    fallbacks : tuple of str
        Targets (Oculus names) whose carried mesh failed a check of the carry; their vertices
        are the carry's attempt, still of the base's topology, moved onto the target surface
        by Newton steps along the field gradient (``info["max_residual_mm"]``).
    arkit_residual_mm : dict
        ``{viseme: RMS vertex error, mm}`` of the ARKit rig driven by the viseme's ARKit
        coefficients (``arkit`` only).
    info : dict
    """

    base: Mesh
    shapes: np.ndarray
    params: np.ndarray
    style: str
    names: tuple[str, ...]
    positions: np.ndarray
    fallbacks: tuple[str, ...] = ()
    arkit_residual_mm: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    def renamed(self, style: str) -> Rig:
        """The same rig under another naming style (no new carry)."""
        style = check_viseme_style(style)
        residual: dict[str, float] = {}
        if style == "arkit":
            positions, residual = _arkit_targets(self.base.vertices, self.shapes)
            names = ARKIT_SHAPES
        else:
            positions, names = self.shapes, (*viseme_names(style), "tongueOut")
        return replace(self, style=style, names=tuple(names), positions=positions,
                       arkit_residual_mm=residual)

    def track_weights(self, track: VisemeTrack) -> np.ndarray:
        """(T, K) weights of this rig's targets for an Oculus viseme track."""
        if track.style != "oculus":
            raise InputError("the rig is driven by an Oculus viseme track (viseme_weights)")
        w = track.weights
        if self.style == "arkit":
            return w @ arkit_matrix()
        return np.column_stack([w, np.zeros(len(w))])  # tongueOut: not a viseme

    def morph(self, track: VisemeTrack | None = None) -> MorphTargets:
        """The rig as :class:`MorphTargets`, with ``track``'s weights animation if given."""
        if track is None:
            return MorphTargets(self.positions, self.names)
        return MorphTargets(self.positions, self.names, times=np.asarray(track.times),
                            weights=self.track_weights(track))

    def glb(self, track: VisemeTrack | None = None, *, name: str = "tongue_rig") -> bytes:
        """GLB bytes: one mesh with the rig's morph targets (and ``track``'s animation)."""
        return glb_bytes(self.base, morph=self.morph(track), name=name)

    def save(self, path: str | os.PathLike, track: VisemeTrack | None = None) -> Path:
        """Write :meth:`glb` atomically to a ``.glb`` file."""
        from .._io import write_bytes_atomic

        path = Path(path)
        if path.suffix.lower() != ".glb":
            raise InputError(f"cannot write the rig to {path}: use a .glb file")
        write_bytes_atomic(path, self.glb(track, name=path.stem))
        return path


def _project(row: np.ndarray, x: np.ndarray, steps: int = _NEWTON_STEPS
             ) -> tuple[np.ndarray, float]:
    """``x`` (N, 3) moved by Newton steps along the field gradient onto the surface of the
    shape ``row`` (each step at most ``_MAX_STEP_MM``); the largest first-order distance
    ``|f - V0| / |grad f|`` left, mm."""
    import jax.numpy as jnp

    from ..model import FIELDS, ShapeParams, field_and_gradient_from_skeleton, skeleton

    P = skeleton(ShapeParams.from_vector(jnp.asarray(row)))
    rho, v0 = float(row[FIELDS.index("rho")]), float(row[FIELDS.index("V0")])
    x = np.array(x, dtype=float)
    for it in range(steps + 1):
        f, g = (np.asarray(a) for a in field_and_gradient_from_skeleton(P, rho, jnp.asarray(x)))
        g2 = np.maximum(np.sum(g * g, axis=1), 1e-12)
        step = ((f - v0) / g2)[:, None] * g
        dist = np.abs(f - v0) / np.sqrt(g2)
        if it == steps:
            break
        length = np.linalg.norm(step, axis=1, keepdims=True)
        x = x - step * np.minimum(1.0, _MAX_STEP_MM / np.maximum(length, 1e-12))
    return x, float(dist.max())


def _arkit_targets(base: np.ndarray, shapes: np.ndarray) -> tuple[np.ndarray, dict]:
    """ARKit targets (20, N, 3) from the Oculus rig's shapes, and the residual per viseme."""
    m = arkit_matrix()
    n = base.shape[0]
    d_vis = (shapes[:15] - base).reshape(15, -1)
    d_out = (shapes[15] - base).reshape(-1)
    rhs = d_vis - m[:, -1:] * d_out[None]
    d, *_ = np.linalg.lstsq(m[:, :-1], rhs, rcond=None)
    err = (m[:, :-1] @ d + m[:, -1:] * d_out[None] - d_vis).reshape(15, n, 3)
    residual = {v: float(math.sqrt(np.mean(np.sum(err[i] ** 2, axis=1))))
                for i, v in enumerate(VISEMES)}
    return np.concatenate([base + d.reshape(-1, n, 3), shapes[15:16]]), residual


def build_rig(targets: SpeakerTargets | None = None, *, names: str = "oculus",
              spacing_mm: float | None = None) -> Rig:
    """The blend-shape rig of a speaker (see the module notes).

    Parameters
    ----------
    targets : SpeakerTargets, optional
        The speaker's tongue targets (default: the bundled speaker's).
    names : {"oculus", "rpm", "arkit"}
        Target names.
    spacing_mm : float, optional
        Longest edge of the template mesh, mm (default: the carry's template spacing).

    Returns
    -------
    Rig
    """
    import jax.numpy as jnp

    from ..model import ShapeParams
    from ..tessellate._carry import carry_template, template_mesh

    style = check_viseme_style(names)
    targets = SpeakerTargets() if targets is None else targets
    if not isinstance(targets, SpeakerTargets):
        raise InputError(f"targets must be SpeakerTargets, got {type(targets).__name__}")
    base_row = np.asarray(targets.neutral, dtype=float)
    rows = []
    for v in VISEMES:
        ph = VISEME_PHONEMES[v]
        t = None if ph is None else targets.target(ph)
        rows.append(base_row if t is None else np.asarray(t, dtype=float))
    rows.append(targets.flat(tongue_out_row(targets)[None])[0])
    params = np.stack(rows)
    kwargs = {} if spacing_mm is None else {"spacing_mm": check_positive("spacing_mm",
                                                                         spacing_mm)}
    template = template_mesh(ShapeParams.from_vector(jnp.asarray(base_row)), **kwargs)
    # one path: rest -> target -> rest for every target, so each target is reached by small
    # steps from the same rest mesh
    u = np.linspace(0.0, 1.0, PATH_STEPS + 1)[1:, None]
    path, ends = [base_row[None]], []
    for row in params:
        out = base_row + u * (row - base_row)
        path += [out, out[-2::-1], base_row[None]]
        ends.append(sum(len(p) for p in path[:-2]) - 1)
    # a frame that fails a check is re-tessellated by marching cubes, which the rig cannot use
    # (another topology): a coarse grid keeps that cheap
    carried = carry_template(template, np.concatenate(path), fallback_spacing_mm=_FALLBACK_MM)
    failed = set(carried.fallback_frames)
    base = Mesh(carried.vertices[0], carried.faces, {"method": "fixed", "rig": "base"})
    shapes = np.stack([carried.vertices[k] for k in ends])
    fallbacks = tuple(OCULUS_TARGETS[i] for i, k in enumerate(ends) if k in failed)
    residual = {OCULUS_TARGETS[i]: float(carried.max_residual_mm[k]) for i, k in enumerate(ends)}
    for i, k in enumerate(ends):
        if np.array_equal(params[i], base_row):
            # the rest shape itself (sil, the lip visemes): exactly the base, not the
            # tangentially drifted vertices of a path that came back to it
            shapes[i], residual[OCULUS_TARGETS[i]] = base.vertices, 0.0
        elif k in failed:
            # the carry's attempt of a target that failed a check: at least put it on the
            # target surface (the triangles are not checked again)
            shapes[i], residual[OCULUS_TARGETS[i]] = _project(params[i], shapes[i])
    info = {"template_vertices": len(template.vertices), "path_frames": carried.n_frames,
            "path_fallback_frames": len(failed), "carry_seconds": carried.info.get("seconds"),
            "max_residual_mm": residual,
            "min_angle_deg": float(np.min(carried.min_angle_deg[ends])),
            "phonemes": dict(VISEME_PHONEMES)}
    rig = Rig(base=base, shapes=shapes, params=params, style="oculus", names=OCULUS_TARGETS,
              positions=shapes, fallbacks=fallbacks, info=info)
    return rig if style == "oculus" else rig.renamed(style)
