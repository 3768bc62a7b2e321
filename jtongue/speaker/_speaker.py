"""One speaker, one tongue: :class:`Speaker` (anatomy, palate, named poses, volume)."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._errors import InputError
from .._io import read_json_source, write_text_atomic
from ..geometry import Palate
from ..model import ShapeParams
from ._anatomy import Anatomy, Pose, host_pose_params, pose_from_params

#: Format name and version of :meth:`Speaker.to_json`.
FORMAT = "jtongue.Speaker"
#: Clearance (mm) of the rest pose's midsagittal section below the palate.
REST_CLEARANCE_MM = 2.0
VERSION = 1


class Speaker:
    """A speaker's tongue: one anatomy and one palate, with named poses.

    Parameters
    ----------
    anatomy : Anatomy
        What every shape shares (thickness, rest lengths and widths, volume).
    poses : mapping of str to Pose
        The named shapes (vowels from a joint fit, consonants from :meth:`constriction`).
    palate : Palate, optional
        The speaker's palate; default :meth:`Palate.default`.
    name : str
    volume_scale : float
        Mesh volume over the smooth volume estimate on this speaker's shapes (the calibration
        the volume condition of :meth:`constriction` uses).
    """

    def __init__(self, anatomy: Anatomy, poses: Mapping[str, Pose],
                 palate: Palate | None = None, *, name: str = "speaker",
                 volume_scale: float = 1.0):
        if not isinstance(anatomy, Anatomy):
            raise InputError(f"anatomy must be a jtongue.speaker.Anatomy, got "
                             f"{type(anatomy).__name__}")
        anatomy.check()
        for n, p in poses.items():
            if not isinstance(n, str) or not n:
                raise InputError(f"pose names must be non-empty strings, got {n!r}")
            if not isinstance(p, Pose):
                raise InputError(f"pose {n!r} must be a jtongue.speaker.Pose, got "
                                 f"{type(p).__name__}")
        if palate is not None and not isinstance(palate, Palate):
            raise InputError(f"palate must be a jtongue.Palate, got {type(palate).__name__}")
        if not (math.isfinite(volume_scale) and volume_scale > 0):
            raise InputError(f"volume_scale must be a positive number, got {volume_scale}")
        self.anatomy = anatomy
        self._poses = dict(poses)
        self.palate = palate if palate is not None else Palate.default()
        self.name = str(name)
        self.volume_scale = float(volume_scale)

    # ------------------------------------------------------------------ poses
    @property
    def names(self) -> list[str]:
        """The pose names, in the order they were added."""
        return list(self._poses)

    def __contains__(self, name: object) -> bool:
        return name in self._poses

    def pose(self, name: str) -> Pose:
        """The :class:`Pose` called ``name``."""
        if name not in self._poses:
            shown = [n for n in self._poses if "@" not in n]  # not the context table
            raise InputError(f"speaker {self.name!r} has no pose {name!r}; it has "
                             f"{', '.join(shown) or 'none'}")
        return self._poses[name]

    def params(self, name: str) -> ShapeParams:
        """The :class:`~jtongue.ShapeParams` of pose ``name``."""
        return host_pose_params(self.anatomy, self.pose(name))

    def pose_of(self, params: ShapeParams) -> Pose:
        """The pose of this anatomy closest to ``params`` (see
        :func:`jtongue.speaker.pose_from_params`)."""
        return pose_from_params(self.anatomy, params)

    def with_poses(self, poses: Mapping[str, Pose]) -> Speaker:
        """A copy with ``poses`` added (or replaced, by name)."""
        return Speaker(self.anatomy, {**self._poses, **poses}, self.palate, name=self.name,
                       volume_scale=self.volume_scale)

    @property
    def volume_mm3(self) -> float:
        """The tongue's volume (mm^3), kept by every pose."""
        return float(self.anatomy.volume_mm3)

    @property
    def volume_estimate_mm3(self) -> float:
        """The volume in the units of the smooth volume estimate that the solvers keep
        (:attr:`volume_mm3` over :attr:`volume_scale`)."""
        return self.volume_mm3 / self.volume_scale

    def keep_volume(self, params: Any) -> np.ndarray:
        """Rows of shape parameters (N, 23) of this speaker with the speaker's volume: the
        lateral lengths of each row scaled by one factor (the widths carry the volume, as in
        the joint fit and the constriction solve)."""
        from ._rows import keep_volume

        return keep_volume(params, self.volume_estimate_mm3)[0]

    def rest_pose(self) -> Pose:
        """The speaker's rest pose: every segment at its rest length, the tip and angles the
        median of the poses (a schwa-like shape), the width scale the one that gives it the
        speaker's volume, lowered where need be so that it clears the palate by
        :data:`REST_CLEARANCE_MM`."""
        if not self._poses:
            raise InputError(f"speaker {self.name!r} has no poses")
        tips = np.array([np.asarray(p.tip) for p in self._poses.values()])
        angles = np.array([np.asarray(p.angles) for p in self._poses.values()])
        width = float(np.exp(np.median([math.log(float(p.width_scale))
                                        for p in self._poses.values()])))
        pose = Pose(np.median(tips, axis=0), np.median(angles, axis=0), (0.0, 0.0, 0.0),
                    width)
        if math.isfinite(self.volume_mm3):  # the width that gives it the speaker's volume
            from ._rows import keep_volume

            vec = np.asarray(host_pose_params(self.anatomy, pose).as_vector(), dtype=float)
            factor = float(keep_volume(vec[None], self.volume_estimate_mm3)[1][0])
            pose = Pose(pose.tip, pose.angles, pose.stretch, width * factor)
        return self._below_palate(pose)

    def _below_palate(self, pose: Pose) -> Pose:
        """``pose`` moved straight down until its midsagittal section clears the palate by
        :data:`REST_CLEARANCE_MM` (a rest tongue touches nothing)."""
        from ..geometry import dorsal_outline
        from ._constriction import midsagittal_excess

        tip = np.asarray(pose.tip, dtype=float)
        for _ in range(4):
            moved = Pose(tip, pose.angles, pose.stretch, pose.width_scale)
            section = dorsal_outline(host_pose_params(self.anatomy, moved))
            ex = float(np.max(midsagittal_excess(self.palate, section)))
            if ex <= -REST_CLEARANCE_MM + 0.05:
                break
            tip = tip - np.array([0.0, ex + REST_CLEARANCE_MM])
        return Pose(tip, pose.angles, pose.stretch, pose.width_scale)

    def constriction(self, place: str, context: str | ShapeParams, gap_mm: float = 0.0,
                     **options: Any) -> ShapeParams:
        """The pose that makes a constriction at ``place`` of this speaker's palate, as a
        minimal change from the vowel ``context``; see
        :func:`jtongue.speaker.solve_constriction` (which also reports the contact)."""
        from ._constriction import solve_constriction

        return solve_constriction(self, place, context, gap_mm, **options).params

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """The JSON document of :meth:`to_json`."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "name": self.name,
            "units": {"length": "mm", "angle": "rad", "volume": "mm^3"},
            "anatomy": self.anatomy.to_dict(),
            "volume_scale": self.volume_scale,
            "palate": palate_to_dict(self.palate),
            "poses": {n: p.to_dict() for n, p in self._poses.items()},
        }

    def to_json(self, path: str | os.PathLike | None = None) -> str:
        """Serialise to JSON text; with ``path`` also write it atomically."""
        text = json.dumps(self.to_dict(), indent=1) + "\n"
        if path is not None:
            write_text_atomic(path, text)
        return text

    def save(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_json` to ``path`` (atomically)."""
        self.to_json(path)

    @classmethod
    def from_json(cls, source: str | os.PathLike | Mapping[str, Any]) -> Speaker:
        """Read a speaker from a JSON file path, JSON text or a parsed mapping."""
        doc, where = read_json_source(source, "speaker")
        if not isinstance(doc, Mapping):
            raise InputError(f"{where}: expected a JSON object")
        if doc.get("format") != FORMAT:
            raise InputError(f"{where}: not a {FORMAT} document (format "
                             f"{doc.get('format')!r})")
        version = doc.get("version")
        if version != VERSION:
            raise InputError(f"{where}: unknown {FORMAT} version {version!r}; this jtongue "
                             f"reads version {VERSION}")
        for key in ("anatomy", "poses"):
            if not isinstance(doc.get(key), Mapping):
                raise InputError(f"{where}: field {key!r} must be an object")
        anatomy = Anatomy.from_dict(doc["anatomy"], f"{where}: anatomy")
        poses = {str(n): Pose.from_dict(p, f"{where}: pose {n!r}")
                 for n, p in doc["poses"].items()}
        palate = palate_from_dict(doc.get("palate"), f"{where}: palate")
        scale = doc.get("volume_scale", 1.0)
        if not isinstance(scale, int | float):
            raise InputError(f"{where}: volume_scale must be a number")
        return cls(anatomy, poses, palate, name=str(doc.get("name", "speaker")),
                   volume_scale=float(scale))

    @classmethod
    def load(cls, path: str | os.PathLike) -> Speaker:
        """Read a speaker written by :meth:`save`."""
        return cls.from_json(os.fspath(path) if not isinstance(path, str) else path)

    def __repr__(self) -> str:
        return (f"Speaker({self.name!r}, {len(self._poses)} poses, thickness "
                f"{self.anatomy.thickness_mm:.1f} mm, volume {self.volume_mm3:.0f} mm^3, "
                f"palate {getattr(self.palate, 'kind', 'sphere')})")


# ---------------------------------------------------------------------- palate documents
_SPHERE_FIELDS = ("center", "radius", "teeth_origin", "teeth_up", "teeth_height",
                  "teeth_half_width", "margin", "floor_drop")
_OUTLINE_FIELDS = ("outline", "lateral_radius", "landmark_s", "incisal", "margin",
                   "floor_drop")


def palate_to_dict(palate: Palate) -> dict[str, Any]:
    """A JSON-ready description of ``palate`` (either kind): its fields, exactly."""
    kind = palate.kind
    fields = _OUTLINE_FIELDS if kind == "outline" else _SPHERE_FIELDS
    return {"kind": kind,
            **{k: np.asarray(getattr(palate, k), dtype=float).tolist() for k in fields}}


def palate_from_dict(doc: Any, where: str = "palate") -> Palate:
    """Inverse of :func:`palate_to_dict` (``None``: :meth:`Palate.default`)."""
    if doc is None:
        return Palate.default()
    if not isinstance(doc, Mapping):
        raise InputError(f"{where}: expected an object")
    kind = doc.get("kind", "sphere")
    if kind not in ("sphere", "outline"):
        raise InputError(f"{where}: unknown palate kind {kind!r} (sphere or outline)")
    fields = _OUTLINE_FIELDS if kind == "outline" else _SPHERE_FIELDS
    missing = [k for k in fields if k not in doc]
    if missing:
        raise InputError(f"{where}: missing field(s) {missing}")
    try:
        values = {k: np.asarray(doc[k], dtype=float) for k in fields}
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: palate fields must be numbers") from exc
    try:
        if kind == "outline":
            return Palate(**values)
        margin, floor = values.pop("margin"), values.pop("floor_drop")
        return Palate(**values, margin=margin, floor_drop=floor)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from exc
