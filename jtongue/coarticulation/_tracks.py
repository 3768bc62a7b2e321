"""Key-frames and per-frame tracks: the output of the coarticulation models.

Frame convention: an utterance of ``duration`` s at ``fps`` frames per second has
``n = round(duration * fps)`` frames (at least 1), frame ``k`` showing time ``k / fps``; the
final instant ``duration`` itself is not a frame (it starts the frame after the utterance).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from .._io import read_json_source, write_text_atomic
from ..model import FIELDS, ShapeParams
from ..speech import Segment, Timeline
from ._config import CoarticulationConfig
from ._lips import AUS, au_columns, au_dict, au_row
from ._models import Plan, plan

FORMAT = "jtongue.tracks"
VERSION = 1


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Frame times ``k / fps`` for ``k < round(duration * fps)`` (at least one frame), s."""
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number, got {fps!r}")
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be > 0 s, got {duration!r}")
    n = max(1, round(duration * fps))
    return np.arange(n, dtype=float) / float(fps)


@dataclass(frozen=True)
class Keyframe:
    """One key-frame per phonemic item (a diphthong has two: nucleus and glide).

    Attributes
    ----------
    segment : int
        Timeline segment index.
    phoneme : str
        ARPAbet.
    part : str
        ``""``, ``"nucleus"`` or ``"glide"``.
    time : float
        Key time, s.
    params : (23,) array
        Shape parameters the model shows at ``time`` (FIELDS order).
    au_values : (13,) array
        AU intensities shown at ``time`` (:data:`AUS` order); :attr:`aus` is the same as a
        dict.
    tongue_target : (23,) array or None
        The coarticulated tongue target; ``None`` when the phoneme has no tongue target.
    au_target_values : (13,) array
        The coarticulated lip target (:data:`AUS` order); :attr:`au_targets` as a dict.
    """

    segment: int
    phoneme: str
    part: str
    time: float
    params: np.ndarray
    au_values: np.ndarray
    tongue_target: np.ndarray | None
    au_target_values: np.ndarray

    @property
    def shape_params(self) -> ShapeParams:
        return ShapeParams.from_vector(jnp.asarray(self.params))

    @property
    def aus(self) -> dict[int, float]:
        """``{AU: intensity}`` shown at :attr:`time`."""
        return au_dict(self.au_values)

    @property
    def au_targets(self) -> dict[int, float]:
        """``{AU: intensity}`` of the coarticulated lip target."""
        return au_dict(self.au_target_values)

    def to_dict(self) -> dict[str, Any]:
        return {
            "segment": self.segment, "phoneme": self.phoneme, "part": self.part,
            "time": self.time,
            "params": dict(zip(FIELDS, map(float, self.params), strict=True)),
            "aus": {str(a): v for a, v in self.aus.items()},
            "tongue_target": None if self.tongue_target is None else
            dict(zip(FIELDS, map(float, self.tongue_target), strict=True)),
            "au_targets": {str(a): v for a, v in self.au_targets.items()},
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Keyframe:
        tt = d.get("tongue_target")
        return cls(int(d["segment"]), str(d["phoneme"]), str(d.get("part", "")),
                   float(d["time"]), np.array([float(d["params"][k]) for k in FIELDS]),
                   au_row({int(a): float(v) for a, v in d["aus"].items()}),
                   None if tt is None else np.array([float(tt[k]) for k in FIELDS]),
                   au_row({int(a): float(v) for a, v in d["au_targets"].items()}))


@dataclass(frozen=True)
class Tracks:
    """Per-frame shape parameters and AU intensities, with the key-frames.

    Attributes
    ----------
    times : (N,) array, s
        ``k / fps``.
    params : (N, 23) array
        Shape parameters per frame, columns in :data:`jtongue.FIELDS` order (mm, rad, ...).
    au_matrix : (N, 13) array
        AU intensities per frame, 0..1, columns in :data:`~jtongue.coarticulation.AUS` order;
        :attr:`aus` is the same per AU.
    keyframes : tuple of Keyframe
    fps : float
    duration : float, s
    model : str
    timeline : Timeline
    info : dict
        Relative speech rate, loudness, the configuration used, diagnostics.
    """

    times: np.ndarray
    params: np.ndarray
    au_matrix: np.ndarray
    keyframes: tuple[Keyframe, ...]
    fps: float
    duration: float
    model: str
    timeline: Timeline
    info: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.times.size)

    @property
    def shape_params(self) -> ShapeParams:
        """All frames as one batched :class:`ShapeParams` (leading axis = frames)."""
        return ShapeParams.from_vector(jnp.asarray(self.params))

    def frame(self, k: int) -> ShapeParams:
        """Shape parameters of frame ``k``."""
        return ShapeParams.from_vector(jnp.asarray(self.params[k]))

    @property
    def aus(self) -> Mapping[int, np.ndarray]:
        """``{AU: (N,) intensities}``: read-only column views of :attr:`au_matrix`."""
        return au_columns(self.au_matrix)

    def au_matrix_at(self, times: Any) -> np.ndarray:
        """(M, 13) AU intensities at ``times`` (s), linear between frames (:data:`AUS` order).

        Times before the first or after the last frame take that frame's values; at the frame
        times themselves the result is a copy of :attr:`au_matrix`.
        """
        t = np.atleast_1d(np.asarray(times, dtype=float))
        if t.shape == self.times.shape and np.allclose(self.times, t, atol=1e-12):
            return self.au_matrix.copy()
        return np.column_stack([np.interp(t, self.times, self.au_matrix[:, i])
                                for i in range(len(AUS))])

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT, "version": VERSION, "model": self.model, "fps": self.fps,
            "duration": self.duration, "n_frames": self.n_frames,
            "frame_convention": "frame k shows time k/fps, k < round(duration*fps)",
            "fields": list(FIELDS), "aus": list(AUS),
            "timeline": self.timeline.to_rows(),
            "keyframes": [k.to_dict() for k in self.keyframes],
            "frames": {
                "time": self.times.tolist(),
                "params": self.params.tolist(),
                "aus": self.au_matrix.tolist(),
            },
            "info": _jsonable(self.info),
        }

    def to_json(self, path: str | os.PathLike | None = None) -> str:
        """JSON text (timeline, key-frames, frames, info); with ``path`` written atomically."""
        text = json.dumps(self.to_dict(), indent=1) + "\n"
        if path is not None:
            write_text_atomic(path, text)
        return text

    def to_csv(self, path: str | os.PathLike | None = None) -> str:
        """One row per frame: ``time``, the 23 fields, ``AU10`` ... ``AU28``; atomic with
        ``path``."""
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(["time", *FIELDS, *(f"AU{a}" for a in AUS)])
        aus = self.au_matrix
        for k in range(self.n_frames):
            writer.writerow([f"{self.times[k]:.6f}", *(f"{v:.9g}" for v in self.params[k]),
                             *(f"{v:.6g}" for v in aus[k])])
        text = out.getvalue()
        if path is not None:
            write_text_atomic(path, text)
        return text

    def save(self, path: str | os.PathLike) -> None:
        """Write JSON or CSV by suffix (``.json`` / ``.csv``), atomically."""
        suffix = Path(path).suffix.lower()
        if suffix == ".json":
            self.to_json(path)
        elif suffix == ".csv":
            self.to_csv(path)
        else:
            raise InputError(f"cannot write tracks to {path}: use a .json or .csv file")

    @classmethod
    def from_json(cls, source: str | os.PathLike | Mapping[str, Any]) -> Tracks:
        """Read what :meth:`to_json` wrote (a path, JSON text or a parsed mapping)."""
        doc, where = read_json_source(source, "tracks")
        if not isinstance(doc, Mapping) or doc.get("format") != FORMAT:
            raise InputError(f"{where}: not a {FORMAT} document")
        if list(doc["fields"]) != list(FIELDS) or [int(a) for a in doc["aus"]] != list(AUS):
            raise InputError(f"{where}: fields or AUs differ from this version of jtongue")
        frames = doc["frames"]
        au = np.asarray(frames["aus"], dtype=float).reshape(-1, len(AUS))
        segments = [Segment(r["phoneme"], float(r["start"]), float(r["end"]), int(r["stress"]))
                    for r in doc["timeline"]]
        return cls(
            times=np.asarray(frames["time"], dtype=float),
            params=np.asarray(frames["params"], dtype=float).reshape(-1, len(FIELDS)),
            au_matrix=au,
            keyframes=tuple(Keyframe.from_dict(k) for k in doc["keyframes"]),
            fps=float(doc["fps"]), duration=float(doc["duration"]), model=str(doc["model"]),
            timeline=Timeline(segments, source=where), info=dict(doc.get("info", {})),
        )


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def keyframes_of(p: Plan) -> tuple[Keyframe, ...]:
    """Key-frames of a plan: the model's values and targets at every gesture's key time."""
    times = np.array([g.key_time for g in p.gestures])
    params, aus = p.evaluate(times)
    out = []
    for k, g in enumerate(p.gestures):
        out.append(Keyframe(
            g.segment, g.phoneme, g.part, float(times[k]), params[k], aus[k].copy(),
            None if g.tongue is None or g.role == "pause" else np.array(g.tongue),
            np.array(g.lips, dtype=float),
        ))
    return tuple(out)


def coarticulate(timeline: Timeline, *, model: str = "lookahead", fps: float = 30.0,
                 loudness: float = 1.0, relative_rate: float | None = None,
                 config: CoarticulationConfig | None = None, targets=None) -> Tracks:
    """Tongue and lip tracks of a timed phoneme sequence.

    Parameters
    ----------
    timeline : Timeline
        Timed phonemes (from :mod:`jtongue.speech`); time 0 is the first frame.
    model : {"lookahead", "cohen-massaro"}
        The paper's look-ahead model, or Cohen-Massaro dominance blending.
    fps : float
        Frames per second; the tracks have ``round(timeline.duration * fps)`` frames.
    loudness : float
        1 = normal; larger accentuates the tongue's curvature and the jaw opening.
    relative_rate : float, optional
        Speech rate relative to normal; by default measured from the timeline (phones per
        second / ``config.reference_rate``).  Selects the lip clusters and vowel reduction.
    config : CoarticulationConfig, optional
        Every tunable number (all proposal-grade defaults).
    targets : TongueTargets, optional
        Tongue targets (palate, presets); default: the default palate and presets.

    Returns
    -------
    Tracks
    """
    if not isinstance(timeline, Timeline):
        raise InputError(f"expected a jtongue.speech.Timeline, got {type(timeline).__name__}")
    times = frame_times(timeline.duration, fps)
    p = plan(timeline, model=model, config=config, targets=targets, loudness=loudness,
             relative_rate=relative_rate, frame_times=times)
    params, aus = p.evaluate(times)
    cfg = p.config
    info = {"relative_rate": p.relative_rate, "speech_rate": timeline.speech_rate,
            "loudness": loudness, "config": cfg.to_dict(), **p.info}
    return Tracks(times=times, params=params, au_matrix=aus,
                  keyframes=keyframes_of(p), fps=float(fps), duration=timeline.duration,
                  model=p.model, timeline=timeline, info=info)
