"""Speech animation: coarticulated tracks -> per-frame skeletons -> meshes -> video and files.

The pipeline of paper §4 and §5, one frame at a time:

1. **Skeleton parameters per frame.**  The coarticulation model gives shape parameters at
   its frames and at every key-frame (:class:`~jtongue.coarticulation.Tracks`).  Frames of
   the animation take them directly when the frame times agree, otherwise from a monotone
   cubic (PCHIP) interpolation through the tracks' frames *and* key-frames, so every key-frame
   is met exactly and holds stay flat.  Skeleton parameters are interpolated, **never meshes**:
   the mesh of each frame has its own vertex count (paper §4).
2. **Penetration pass 1** (:func:`jtongue.geometry.correct_skeleton`), all frames at once:
   skeleton points outside the virtual palate are turned back inside.
3. Optional **volume keeping** (:func:`jtongue.geometry.solve_volume`): the iso-value ``V0`` of
   each frame is chosen so that the surface encloses the volume of frame 0 (off by default;
   the paper keeps only the skeleton triangle areas).
4. **Tessellation** (:func:`jtongue.tessellate`, marching cubes, 1.5 mm by default; or
   ``mesher="fixed"``: one template carried onto every frame, the same vertices every frame,
   :func:`jtongue.tessellate.carry_template`).
5. **Penetration pass 2** (:func:`jtongue.geometry.project_into`): mesh vertices still
   outside the true palate are projected onto it.

:func:`animate` does steps 1-2 for the whole utterance and returns an :class:`Animation`;
:meth:`Animation.frames` runs steps 3-5 on a small thread pool and yields
:class:`AnimationFrame` objects in order.  :func:`export` writes everything in one pass
(video, per-frame meshes or one GLB, tracks JSON, Rhubarb cues, Oculus visemes), each file
through a temporary name and a rename, so a failure leaves no half-written output.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
import threading
import time
from collections import deque
from collections.abc import Iterable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from .._errors import InputError, check_positive
from .._io import write_bytes_atomic
from .._padding import bucket
from ..coarticulation import Tracks, au_columns, au_dict, coarticulate, frame_times
from ..geometry import Palate, correct_skeleton, project_into
from ..model import FIELDS, ShapeParams, host_params, skeleton
from ..speech import Timeline
from ..tessellate import (
    MESH_FORMATS,
    CarriedMeshes,
    Mesh,
    carry_template,
    template_mesh,
    tessellate,
)
from ._frame import AnimationFrame

#: Default marching-cubes spacing of animation frames, mm (1 mm costs about twice as much).
DEFAULT_SPACING_MM = 1.5
#: Frames tessellated ahead of the one being consumed, per worker thread.
_PREFETCH_PER_WORKER = 2
#: Mesh formats written one file per frame (GLB holds all frames in one file).
FRAME_MESH_FORMATS = tuple(f for f in MESH_FORMATS if f != "glb")


# ---------------------------------------------------------------------- step 1: interpolation
def interpolate_params(tracks: Tracks, times: Any) -> np.ndarray:
    """Shape parameters of ``tracks`` at ``times`` (s), interpolated in parameter space.

    The knots are the tracks' frames plus their key-frames; a monotone cubic (PCHIP) runs
    through them per parameter, so the result equals every key-frame's parameters at its key
    time, never overshoots between knots and is flat where the model holds a target.  Times
    outside the knots take the first or last knot.

    Returns
    -------
    (N, 23) array in :data:`jtongue.FIELDS` order.
    """
    from scipy.interpolate import PchipInterpolator

    t = np.atleast_1d(np.asarray(times, dtype=float))
    kt = np.array([k.time for k in tracks.keyframes], dtype=float)
    kv = (np.stack([k.params for k in tracks.keyframes]) if len(kt)
          else np.zeros((0, len(FIELDS))))
    knots = np.concatenate([tracks.times, kt])
    values = np.concatenate([tracks.params, kv])
    order = np.argsort(knots, kind="stable")
    knots, values = knots[order], values[order]
    # Knots closer than 1 ns are one knot; the later (the key-frame) wins.
    keep = np.append(np.diff(knots) > 1e-9, True)
    knots, values = knots[keep], values[keep]
    if knots.size == 1:
        return np.repeat(values, t.size, axis=0)
    spline = PchipInterpolator(knots, values, axis=0, extrapolate=False)
    return spline(np.clip(t, knots[0], knots[-1]))


# ---------------------------------------------------------------------- step 2: pass 1
#: Padded frame batches are powers of two from 64: one compile serves every short utterance,
#: and the padding costs little (90 frames padded to 128 take about 30 ms).
FRAME_BUCKET = 64


@dataclass(frozen=True)
class Pass1:
    """Pass 1 over a batch of frames: corrected parameters and what happened."""

    params: np.ndarray     #: (N, 23) corrected parameters
    moved: np.ndarray      #: (N, 10) bool, points outside the virtual palate before
    ok: np.ndarray         #: (N,) bool, every point inside afterwards
    excess_mm: np.ndarray  #: (N, 10) mm outside the virtual palate afterwards (<= 0 inside)
    changed: np.ndarray    #: (N,) bool, some parameter changed by more than 1e-9


def pass1(params: np.ndarray, palate: Palate, *, margin: float | None = None,
          lateral_margin: float | None = None) -> Pass1:
    """Penetration pass 1 on (N, 23) parameter rows, batched and padded to a bucket size."""
    p = np.atleast_2d(np.asarray(params, dtype=float))
    n = p.shape[0]
    padded = np.concatenate([p, np.repeat(p[-1:], bucket(n, FRAME_BUCKET) - n, axis=0)])
    res = correct_skeleton(ShapeParams.from_vector(jnp.asarray(padded)), palate, margin=margin,
                           lateral_margin=lateral_margin)
    out = np.asarray(res.params.as_vector())[:n]
    # A point left exactly on the virtual boundary by an earlier pass may test as outside by
    # a rounding error; "changed" counts only frames whose parameters really moved.
    changed = np.any(np.abs(out - p) > 1e-9, axis=1)
    return Pass1(out, np.asarray(res.moved)[:n], np.asarray(res.ok)[:n],
                 np.asarray(res.excess_mm)[:n], changed)


# ---------------------------------------------------------------------- the animation
@dataclass(frozen=True)
class Animation:
    """Per-frame skeletons of an utterance, ready to be tessellated (see :func:`animate`).

    Attributes
    ----------
    tracks : Tracks
        The coarticulated tracks the animation was made from.
    times : (N,) array, s
        Frame times ``k / fps``.
    coarticulated : (N, 23) array
        Shape parameters of the coarticulation model at the frame times (before pass 1).
    params : (N, 23) array
        The same after penetration pass 1 and the speaker's volume (what is tessellated).
    au_matrix : (N, 13) array
        AU intensities per frame, columns in :data:`jtongue.coarticulation.AUS` order;
        :attr:`aus` is the same per AU.
    pass1 : Pass1
        Per-frame diagnostics of pass 1.
    palate : Palate
    fps : float
    spacing_mm : float
        Marching-cubes spacing, mm.
    margin : float or None
        Virtual-palate margin of pass 1, mm (``None``: the palate's own).
    rest_volume_mm3 : float or None
        Volume every frame is given by volume keeping; ``None`` when it is off
        (``info["volume_mode"]``: ``"widths"`` for a speaker, ``"V0"`` otherwise).
    mesher : str
        ``"marching-cubes"``, ``"shrinkwrap"`` or ``"fixed"`` (:attr:`carried`).
    segments : (N,) int array
        Timeline segment sounding at each frame.
    info : dict
    """

    tracks: Tracks
    times: np.ndarray
    coarticulated: np.ndarray
    params: np.ndarray
    au_matrix: np.ndarray
    pass1: Pass1
    palate: Palate
    fps: float
    spacing_mm: float
    margin: float | None
    rest_volume_mm3: float | None
    segments: np.ndarray
    info: dict = field(default_factory=dict)
    mesher: str = "marching-cubes"

    @property
    def n_frames(self) -> int:
        return int(self.times.size)

    @property
    def timeline(self) -> Timeline:
        return self.tracks.timeline

    @property
    def aus(self) -> Mapping[int, np.ndarray]:
        """``{AU: (N,) intensities}``: read-only column views of :attr:`au_matrix`."""
        return au_columns(self.au_matrix)

    @property
    def duration(self) -> float:
        """Length of the utterance, s (``n_frames / fps`` up to half a frame)."""
        return self.tracks.duration

    # ------------------------------------------------------------------ skeletons
    def params_at(self, times: Any) -> np.ndarray:
        """(M, 23) parameters at any ``times`` (s): interpolation, pass 1 and the speaker's
        volume (as :attr:`params`)."""
        raw = interpolate_params(self.tracks, times)
        estimate = None
        if self.info.get("volume_mode") == "widths":
            estimate = float(self.tracks.info["speaker"]["volume_estimate_mm3"])
        return _correct_rows(raw, self.palate, margin=self.margin,
                             lateral_margin=self.info.get("lateral_margin_mm"),
                             volume_estimate=estimate,
                             clear=_speaker_info(self.tracks) is not None)[1]

    def skeleton_at(self, times: Any) -> np.ndarray:
        """(M, 10, 3) skeleton points (mm) at any ``times`` (s), after pass 1."""
        p = self.params_at(times)
        return np.asarray(skeleton(ShapeParams.from_vector(jnp.asarray(p))))

    def extent(self) -> np.ndarray:
        """(2, 3) box (mm) holding every frame's surface: the skeletons' bounds grown by
        1.3 surface offsets ``rho / V0`` (the surface lies about one offset out)."""
        sk = np.asarray(skeleton(ShapeParams.from_vector(jnp.asarray(self.params))))
        rho, v0 = self.params[:, FIELDS.index("rho")], self.params[:, FIELDS.index("V0")]
        offset = 1.3 * float(np.max(rho / v0))
        return np.stack([sk.min(axis=(0, 1)) - offset, sk.max(axis=(0, 1)) + offset])

    def frame_params(self, k: int) -> ShapeParams:
        """Parameters of frame ``k`` after pass 1 (before volume keeping)."""
        if self.mesher == "fixed":
            # NumPy leaves: 23 device slices cost about 5 ms, more than a carried frame
            return host_params(self.params[k], validate=False)
        return ShapeParams.from_vector(jnp.asarray(self.params[k]))

    # ------------------------------------------------------------------ frames
    def frame(self, k: int) -> AnimationFrame:
        """Frame ``k``: volume keeping (if on), tessellation and pass 2."""
        if not 0 <= k < self.n_frames:
            raise InputError(f"frame index {k} out of range 0..{self.n_frames - 1}")
        p = self.frame_params(k)
        volume_error = None
        if self.rest_volume_mm3 is not None and self.info.get("volume_mode") != "widths" \
                and self.mesher == "marching-cubes":
            from ..geometry import solve_volume

            res = solve_volume(p, self.rest_volume_mm3, spacing_mm=self.spacing_mm)
            p, mesh, volume_error = res.params, res.mesh, res.relative_error
        else:
            mesh = self.carried.mesh(k) if self.mesher == "fixed" else self.tessellate(p)
            if self.rest_volume_mm3 is not None:
                volume_error = float(mesh.volume / self.rest_volume_mm3 - 1.0)
        mesh = project_into(mesh, self.palate)
        seg = int(self.segments[k])
        return AnimationFrame(
            index=k, time=float(self.times[k]), params=p, mesh=mesh,
            aus=au_dict(self.au_matrix[k]), segment=seg,
            phoneme=self.timeline[seg].phoneme,
            pass1_moved=bool(self.pass1.changed[k]),
            projected_vertices=int(mesh.info.get("projected_vertices", 0)),
            volume_error=volume_error)

    def tessellate(self, params: ShapeParams) -> Mesh:
        """The mesh of one frame's parameters with the animation's mesher."""
        if self.mesher == "shrinkwrap":
            return tessellate(params, "shrinkwrap")
        if self.mesher == "fixed":
            return carry_template(self.template, [params]).mesh(0)
        return tessellate(params, spacing_mm=self.spacing_mm)

    @property
    def template(self) -> Mesh:
        """The fixed-topology template: :func:`jtongue.tessellate.template_mesh` of frame 0
        (after pass 1, the utterance's rest pose), made once per shape."""
        return _template(tuple(float(v) for v in self.params[0]))

    @property
    def carried(self) -> CarriedMeshes:
        """Every frame's fixed-topology mesh (``mesher="fixed"``): the template carried
        through the frames in one compiled pass; ``info["fallback_frames"]`` lists the frames
        re-tessellated instead (their reasons are logged)."""
        with _CARRY_LOCK:
            done = self.__dict__.get("_carried")
            if done is None:
                done = carry_template(self.template, self.params,
                                      fallback_spacing_mm=self.spacing_mm)
                self.__dict__["_carried"] = done
                self.info["fallback_frames"] = list(done.fallback_frames)
                self.info["fallback_reasons"] = {int(k): v for k, v in
                                                 done.fallback_reasons.items()}
        return done

    def frames(self, *, workers: int = 2, start: int = 0,
               stop: int | None = None) -> Iterator[AnimationFrame]:
        """Frames ``start .. stop - 1`` in order, tessellated ``workers`` at a time.

        The tessellation releases the interpreter lock in its JAX kernels, so two threads on
        two cores give nearly twice the frame rate; a few frames are computed ahead.
        """
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        if self.mesher == "fixed":
            self.carried  # noqa: B018  (all frames in one pass, before the pool starts)
        if workers <= 1:
            for k in range(start, stop):
                yield self.frame(k)
            return
        pool = ThreadPoolExecutor(max_workers=workers)
        pending: deque = deque()
        nxt = start
        try:
            while nxt < stop or pending:
                while nxt < stop and len(pending) < workers * _PREFETCH_PER_WORKER:
                    pending.append(pool.submit(self.frame, nxt))
                    nxt += 1
                yield pending.popleft().result()
        finally:
            # A consumer that stops early (an error, a closed generator) does not wait for
            # frames nobody will use.
            pool.shutdown(wait=True, cancel_futures=True)

    def to_tracks(self) -> Tracks:
        """The tracks with the per-frame parameters that are tessellated (after pass 1).

        Key-frames keep the coarticulated values; ``info["animation"]`` records the palate
        correction, the spacing and the volume option.  Readable with
        :meth:`Tracks.from_json`; animating it again changes nothing (pass 1 is idempotent).
        """
        info = dict(self.tracks.info)
        info["animation"] = {
            "pass1_moved_frames": [int(k) for k in np.flatnonzero(self.pass1.changed)],
            "pass1_ok": bool(self.pass1.ok.all()),
            "spacing_mm": self.spacing_mm,
            "margin_mm": None if self.margin is None else float(self.margin),
            "rest_volume_mm3": self.rest_volume_mm3,
            "volume_mode": self.info.get("volume_mode"),
            "mesher": self.mesher,
        }
        return replace(self.tracks, times=self.times.copy(), params=self.params.copy(),
                       au_matrix=self.au_matrix.copy(),
                       fps=float(self.fps), info=info)


#: Fixed-topology templates by shape (frame 0 of an animation): a template costs seconds.
_TEMPLATES: dict[tuple[float, ...], Mesh] = {}
_CARRY_LOCK = threading.Lock()


def _template(row: tuple[float, ...]) -> Mesh:
    if row not in _TEMPLATES:
        if len(_TEMPLATES) >= 4:
            _TEMPLATES.pop(next(iter(_TEMPLATES)))
        _TEMPLATES[row] = template_mesh(ShapeParams.from_vector(jnp.asarray(row)))
    return _TEMPLATES[row]


#: Tessellators of the frames (``--mesher``).
MESHERS = ("marching-cubes", "shrinkwrap", "fixed")
#: Pass-1 margin of a speaker's tracks per mm of its thickness ``rho / V0``: the surface lies
#: at least one offset beyond every skeleton point, so a skeleton kept one offset inside the
#: palate has its surface at the palate where the tongue touches it, and pass 2 flattens only
#: the points in contact (the margin of :meth:`Palate.default`, 1.15 offsets, keeps a contact
#: target about 1.5 mm short of its place).
SPEAKER_MARGIN_PER_OFFSET = 1.0
#: A speaker's frame whose midsagittal section crosses the palate by more than this (mm)
#: after pass 1 is moved rigidly out of it (:func:`jtongue.speaker._rows.clear_palate`):
#: contact is a section within this of the palate.
CONTACT_TOLERANCE_MM = 0.1
#: Rounds of pass 1, volume and clearing (they settle in one or two).
_SETTLE_ROUNDS = 3


def _speaker_info(tracks: Tracks) -> dict | None:
    info = tracks.info.get("speaker")
    return dict(info) if isinstance(info, Mapping) else None


def _correct_rows(rows: np.ndarray, palate: Palate, *, margin: float | None,
                  lateral_margin: float | None, volume_estimate: float | None,
                  clear: bool) -> tuple[Pass1, np.ndarray, list[int]]:
    """Pass 1, then the speaker's volume (``volume_estimate``, by the lateral widths), then,
    for a speaker's tracks (``clear``), palate clearing, repeated until they settle.

    Returns the first pass 1 (its diagnostics), the corrected rows and the frames the
    clearing moved.  :func:`animate` and :meth:`Animation.params_at` both use it.
    """
    from ..speaker._rows import clear_palate, keep_volume

    first = pass1(rows, palate, margin=margin, lateral_margin=lateral_margin)
    params = first.params
    if volume_estimate is not None:
        params = keep_volume(params, volume_estimate)[0]
    cleared: list[int] = []
    if clear:
        # The clearing moves a frame rigidly, which pass 1 may then see closer to the palate
        # elsewhere: the three run again on the frames that moved, until none does (a fixed
        # point, so that animating the written tracks again changes nothing).
        for _ in range(_SETTLE_ROUNDS):
            params, shift, _ = clear_palate(params, palate, CONTACT_TOLERANCE_MM)
            moved = np.any(np.abs(shift) > 0, axis=1)
            cleared = sorted(set(cleared) | {int(k) for k in np.flatnonzero(moved)})
            again = pass1(params, palate, margin=margin, lateral_margin=lateral_margin)
            if not again.changed.any():
                break
            params = again.params
            if volume_estimate is not None:
                params = keep_volume(params, volume_estimate)[0]
    return first, params, cleared


def animate(source: Tracks | Timeline, *, fps: float | None = None, model: str = "lookahead",
            loudness: float = 1.0, palate: Palate | None = None,
            spacing_mm: float = DEFAULT_SPACING_MM, margin: float | None = None,
            keep_volume: bool | None = None, rest_volume_mm3: float | None = None,
            speaker=None, mesher: str = "marching-cubes") -> Animation:
    """Per-frame skeletons of an utterance, corrected by penetration pass 1, with the
    speaker's volume.

    Parameters
    ----------
    source : Tracks or Timeline
        Coarticulated tracks, or a timeline (coarticulated here with ``model``, ``loudness``
        and ``speaker`` at ``fps``).
    fps : float, optional
        Frames per second (default: the tracks' rate, or 30 for a timeline).  An utterance of
        ``duration`` s has ``round(duration * fps)`` frames, frame ``k`` at ``k / fps``.
    model : {"lookahead", "cohen-massaro"}
        Coarticulation model for a timeline.
    loudness : float
        Loudness for a timeline (1 = normal).
    palate : Palate, optional
        Default: the speaker's palate (recorded in the tracks), else :meth:`Palate.default`.
    spacing_mm : float
        Marching-cubes spacing of the frames, mm.
    margin : float, optional
        Virtual-palate margin of pass 1, mm (default: :data:`SPEAKER_MARGIN_PER_OFFSET` times
        the speaker's thickness for a speaker's tracks, else ``palate.margin``).
    keep_volume : bool, optional
        Default (``None``): on for a speaker's tracks, whose volume every frame is given by
        one factor of its lateral lengths after pass 1 (the widths carry the volume, as in
        the speaker fit); off for other tracks.  ``True`` for tracks without a speaker: every
        frame gets the volume of frame 0 (or ``rest_volume_mm3``) by choosing its ``V0``
        (:func:`jtongue.geometry.solve_volume`).
    rest_volume_mm3 : float, optional
        The volume to keep, mm^3 (implies ``keep_volume``).
    speaker : Speaker, optional
        The speaker of a timeline's tongue targets (default: the bundled speaker).
    mesher : {"marching-cubes", "shrinkwrap", "fixed"}
        Tessellator of the frames: marching cubes at ``spacing_mm``, the paper's adaptive
        shrink-wrap (:func:`jtongue.tessellate.shrinkwrap`), or ``"fixed"``: one template of
        frame 0 carried onto every frame, the same vertices in the same order
        (:func:`jtongue.tessellate.carry_template`; a frame that fails its checks is made by
        marching cubes at ``spacing_mm`` and listed in ``info["fallback_frames"]``).

    Returns
    -------
    Animation
        Tessellate with :meth:`Animation.frames`; write with :func:`export`.
    """
    if mesher not in MESHERS:
        raise InputError(f"unknown mesher {mesher!r}; use one of {', '.join(MESHERS)}")
    if palate is not None and not isinstance(palate, Palate):
        raise InputError(f"palate must be a jtongue.Palate, got {type(palate).__name__}")
    spacing = check_positive("spacing_mm", spacing_mm)
    if margin is not None:
        margin = check_positive("margin", margin)
    if isinstance(source, Timeline):
        rate = 30.0 if fps is None else check_positive("fps", fps)
        from ..coarticulation import SpeakerTargets

        targets = None
        if speaker is not None or palate is not None:
            targets = SpeakerTargets(speaker, palate=palate)
        tracks = coarticulate(source, model=model, fps=rate, loudness=loudness,
                              targets=targets)
    elif isinstance(source, Tracks):
        tracks = source
    else:
        raise InputError(f"animate needs Tracks or a Timeline, got {type(source).__name__}")
    who = _speaker_info(tracks)
    if palate is None:
        if who is not None and who.get("palate") is not None:
            from ..speaker._speaker import palate_from_dict

            palate = palate_from_dict(who["palate"], "tracks info.speaker.palate")
        else:
            palate = Palate.default()
    lateral_margin = None
    if margin is None and who is not None:
        median, lateral = who.get("clearance_mm", (math.inf, math.inf))
        margin = max(min(SPEAKER_MARGIN_PER_OFFSET * float(who["thickness_mm"]), median), 0.0)
        lateral_margin = max(min(margin, lateral), 0.0)
    rate = tracks.fps if fps is None else check_positive("fps", fps)
    times = frame_times(tracks.duration, rate)
    same = tracks.times.shape == times.shape and np.allclose(tracks.times, times, atol=1e-12)
    coart = tracks.params.copy() if same else interpolate_params(tracks, times)
    aus = tracks.au_matrix_at(times)
    rest = None
    volume_mode = None
    estimate = None
    if keep_volume is None:
        keep_volume = who is not None
    if who is not None and keep_volume and rest_volume_mm3 is None:
        estimate = float(who["volume_estimate_mm3"])
        rest, volume_mode = float(who["volume_mm3"]), "widths"
    elif keep_volume or rest_volume_mm3 is not None:
        volume_mode = "V0"
    corrected, params, cleared = _correct_rows(coart, palate, margin=margin,
                                               lateral_margin=lateral_margin,
                                               volume_estimate=estimate, clear=who is not None)
    if volume_mode == "V0":
        if rest_volume_mm3 is None:
            p0 = ShapeParams.from_vector(jnp.asarray(corrected.params[0]))
            rest = tessellate(p0, spacing_mm=spacing).volume
        else:
            rest = check_positive("rest_volume_mm3", rest_volume_mm3)
    ends = np.array([s.end for s in tracks.timeline])
    segments = np.minimum(np.searchsorted(ends, times, side="right"), len(ends) - 1)
    info = {"resampled": not same,
            "pass1_moved_frames": int(corrected.changed.sum()),
            "pass1_failed_frames": int((~corrected.ok).sum()),
            "volume_mode": volume_mode, "lateral_margin_mm": lateral_margin,
            "cleared_frames": cleared}
    return Animation(tracks=tracks, times=times, coarticulated=coart, params=params,
                     au_matrix=aus, pass1=corrected, palate=palate, fps=float(rate),
                     spacing_mm=spacing, margin=margin, rest_volume_mm3=rest,
                     segments=segments, info=info, mesher=mesher)


# ---------------------------------------------------------------------- outputs
@dataclass(frozen=True)
class ExportResult:
    """What :func:`export` wrote and measured.

    Attributes
    ----------
    paths : {str: Path}
        ``video``, ``meshes``, ``tracks``, ``rhubarb``, ``visemes`` (those asked for).
    n_frames : int
    seconds : {str: float}
        Wall time of ``frames`` (pass 2, tessellation; overlapped with rendering),
        ``render`` (matplotlib), ``encode`` (ffmpeg, including the final flush) and
        ``total``.
    stats : dict
        ``watertight_frames``, ``pass1_moved_frames``, ``projected_vertices`` (total and
        per-frame maximum), ``audio`` (whether the video has a sound track).
    """

    paths: dict[str, Path]
    n_frames: int
    seconds: dict[str, float]
    stats: dict


def _closing_iter(it: Iterator) -> Iterator:
    """``it`` as a generator, so that it can be closed whatever it is."""
    try:
        yield from it
    finally:
        close = getattr(it, "close", None)
        if close is not None:
            close()


def check_output(path: str | os.PathLike | None, suffixes: tuple[str, ...], what: str) -> None:
    """Raise ``ValueError`` unless ``path`` has one of ``suffixes`` and a writable folder."""
    if path is None:
        return
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        shown = p.suffix or "no suffix"
        raise InputError(f"cannot write {what} {p}: unknown format {shown!r}; use "
                         f"{' or '.join(suffixes)}")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"cannot write {what} {p}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"cannot write {what} {p}: folder {folder} is not writable")
    if p.is_dir():
        raise InputError(f"cannot write {what} {p}: it is a folder")


def _mesh_target(meshes: str | os.PathLike | None, mesh_format: str) -> tuple[Path | None, str]:
    """Resolve ``meshes`` into (path, format): a ``.glb`` file, or a folder of frame files."""
    if meshes is None:
        return None, mesh_format
    fmt = str(mesh_format).lower().lstrip(".")
    if fmt not in MESH_FORMATS:
        raise InputError(f"unknown mesh format {mesh_format!r}; use one of "
                         f"{', '.join(MESH_FORMATS)}")
    p = Path(meshes)
    if p.suffix.lower() == ".glb":
        check_output(p, (".glb",), "meshes")
        return p, "glb"
    if p.suffix.lower().lstrip(".") in FRAME_MESH_FORMATS:
        raise InputError(f"cannot write meshes to {p}: one {p.suffix} file cannot hold every "
                         "frame; give a folder (one file per frame) or a .glb file")
    if p.exists() and not p.is_dir():
        raise InputError(f"cannot write meshes to {p}: it exists and is not a folder")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"cannot write meshes to {p}: folder {parent} does not exist")
    if not os.access(p if p.is_dir() else parent, os.W_OK | os.X_OK):
        raise InputError(f"cannot write meshes to {p}: folder is not writable")
    if fmt == "glb":
        return p / "animation.glb", "glb"
    return p, fmt


class _MeshSink:
    """Per-frame mesh files in a hidden staging folder, moved in place when all are done."""

    def __init__(self, target: Path, fmt: str, morph: bool = False):
        self.target, self.fmt = target, fmt
        self.glb = fmt == "glb"
        self.morph = morph  # one GLB mesh with a morph target per frame (fixed topology)
        self.collected: list[Mesh] = []
        self.times: list[float] = []
        self.stage: Path | None = None
        if not self.glb:
            parent = target.parent if str(target.parent) else Path(".")
            self.stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial",
                                               dir=parent))

    def add(self, frame: AnimationFrame) -> None:
        if self.glb:
            self.collected.append(frame.mesh)
            self.times.append(frame.time)
        else:
            assert self.stage is not None
            frame.mesh.save(self.stage / f"frame_{frame.index:04d}.{self.fmt}")

    def commit(self) -> Path:
        if self.glb:
            from ._gltf import animated_glb, morph_glb

            write = morph_glb if self.morph else animated_glb
            write_bytes_atomic(self.target, write(self.collected, self.times,
                                                  name=self.target.stem))
            return self.target
        assert self.stage is not None
        self.target.mkdir(exist_ok=True)
        for f in sorted(self.stage.iterdir()):
            os.replace(f, self.target / f.name)
        self.stage.rmdir()
        self.stage = None
        return self.target

    def abort(self) -> None:
        if self.stage is not None:
            shutil.rmtree(self.stage, ignore_errors=True)
            self.stage = None


def _frame_pass(anim: Animation, source: Iterator[AnimationFrame], sink: _MeshSink | None,
                renderer, writer, progress: bool) -> tuple[dict, dict]:
    """Consume the frames once: mesh files, rendered and encoded video frames, counts."""
    seconds = {"frames": 0.0, "render": 0.0, "encode": 0.0}
    counts = {"watertight_frames": 0, "projected_vertices": 0, "max_projected_vertices": 0}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=anim.n_frames, unit="frame", desc="animate", leave=False)
    done = 0
    try:
        with contextlib.closing(_closing_iter(source)) as it:
            t0 = time.perf_counter()
            for frame in it:
                if frame.index != done:
                    raise InputError(f"frames must come in order: expected frame {done}, "
                                     f"got {frame.index}")
                done += 1
                seconds["frames"] += time.perf_counter() - t0
                counts["watertight_frames"] += int(frame.mesh.is_watertight)
                counts["projected_vertices"] += frame.projected_vertices
                counts["max_projected_vertices"] = max(counts["max_projected_vertices"],
                                                       frame.projected_vertices)
                if sink is not None:
                    sink.add(frame)
                if writer is not None:
                    t1 = time.perf_counter()
                    image = renderer.render(frame)
                    t2 = time.perf_counter()
                    writer.append(image)
                    seconds["render"] += t2 - t1
                    seconds["encode"] += time.perf_counter() - t2
                if bar is not None:
                    bar.update(1)
                t0 = time.perf_counter()
    finally:
        if bar is not None:
            bar.close()
    if done != anim.n_frames:
        raise InputError(f"got {done} frames, the animation has {anim.n_frames}")
    return seconds, counts


def export(anim: Animation, *, video: str | os.PathLike | None = None,
           meshes: str | os.PathLike | None = None, mesh_format: str = "obj",
           tracks: str | os.PathLike | None = None, rhubarb: str | os.PathLike | None = None,
           visemes: str | os.PathLike | None = None, audio_wav: bytes | None = None,
           size: tuple[int, int] | None = None, title: str | None = None,
           sound_file: str = "", extended_shapes: str = "GHX", workers: int = 2,
           progress: bool = True,
           frames: Iterable[AnimationFrame] | None = None, morph: bool = False,
           viseme_names: str = "oculus", rhubarb_fps: float | None = None,
           preston_blair: bool = False) -> ExportResult:
    """Write the animation's outputs in one pass over the frames.

    Parameters
    ----------
    anim : Animation
    video : path, optional
        ``.mp4`` / ``.mkv`` / ``.mov``: midsagittal clipping view with palate and teeth, 3-D
        view, frontal lips driven by the AUs, phoneme caption (:mod:`jtongue.animation`).
    meshes : path, optional
        A folder (one ``frame_NNNN.<mesh_format>`` per frame; created if missing), or a
        ``.glb`` file: one animated GLB with a node per frame (``morph``: one mesh).
    mesh_format : {"obj", "ply", "stl", "glb"}
        Format of the frame files in a folder (``glb``: ``animation.glb`` in the folder).
    tracks : path, optional
        ``.json`` / ``.csv``: per-frame parameters (as tessellated) and AUs
        (:meth:`Animation.to_tracks`).
    rhubarb : path, optional
        ``.tsv`` / ``.json`` / ``.xml`` / ``.dat`` (Moho switch data): Rhubarb Lip Sync mouth
        cues (:func:`jtongue.animation.mouth_cues`).
    visemes : path, optional
        ``.json`` / ``.csv``: viseme weights per frame (Oculus 15, or ``viseme_names``).
    audio_wav : bytes, optional
        A WAV file's bytes to mux into the video (espeak-ng's speech).
    size : (width, height), optional
        Video size in pixels (even numbers; default 960 x 540).
    title : str, optional
        Title line of the video (e.g. the text spoken).
    sound_file : str
        Sound file named in the Rhubarb JSON metadata.
    extended_shapes : str
        Rhubarb extended shapes to use (subset of ``"GHX"``).
    workers : int
        Tessellation threads.
    progress : bool
        Show a progress bar (tqdm) while the frames are made.
    frames : iterable of AnimationFrame, optional
        Frames already made by :meth:`Animation.frames` (all of them, in order), to write
        without tessellating again.
    morph : bool
        With a ``.glb`` ``meshes``: one mesh, frame 0 the base and a morph target per later
        frame, played by a LINEAR weights animation; the frames must share one topology (a
        fixed-topology mesher).
    viseme_names : {"oculus", "rpm", "arkit"}
        Column names of ``visemes`` (:func:`jtongue.animation.viseme_names`).
    rhubarb_fps : float, optional
        Frame rate of a ``.dat`` mouth-cue file (default: the animation's, within Rhubarb's
        24 .. 100 fps, else 24).
    preston_blair : bool
        Preston Blair shape names in a ``.dat`` file.

    Returns
    -------
    ExportResult

    Raises
    ------
    ValueError
        Before anything is written: an unknown suffix, a missing or unwritable folder, an
        odd video size.  On any failure during the pass, every temporary file is removed.
    """
    from . import _lipsync as lipsync
    from ._video import VIDEO_SUFFIXES, FrameRenderer, VideoWriter, check_size

    check_output(video, VIDEO_SUFFIXES, "video")
    check_output(tracks, (".json", ".csv"), "tracks")
    check_output(rhubarb, lipsync.MOUTH_CUE_SUFFIXES, "mouth cues")
    check_output(visemes, (".json", ".csv"), "visemes")
    lipsync._check_extended(extended_shapes)
    viseme_names = lipsync.check_viseme_style(viseme_names)
    dat_fps = lipsync.dat_fps_for(anim.fps) if rhubarb_fps is None else rhubarb_fps
    if rhubarb is not None and Path(rhubarb).suffix.lower() == ".dat":
        lipsync._check_dat_fps(dat_fps)
    mesh_path, fmt = _mesh_target(meshes, mesh_format)
    if morph and mesh_path is not None and fmt != "glb":
        raise InputError("morph targets need a .glb meshes file (or mesh_format='glb')")
    wanted = [video, mesh_path, tracks, rhubarb, visemes]
    if all(p is None for p in wanted):
        raise InputError("nothing to write: give a video, meshes, tracks, mouth cues or "
                         "visemes output")
    size = check_size(size)
    t_start = time.perf_counter()
    paths: dict[str, Path] = {}
    sink = _MeshSink(mesh_path, fmt, morph=morph) if mesh_path is not None else None
    writer = renderer = None
    seconds = {"frames": 0.0, "render": 0.0, "encode": 0.0}
    stats: dict[str, Any] = {"pass1_moved_frames": anim.info["pass1_moved_frames"],
                             "audio": False}
    try:
        if video is not None:
            renderer = FrameRenderer(anim.palate, anim.timeline, size=size, title=title,
                                     extent=anim.extent())
            writer = VideoWriter(video, fps=anim.fps, size=size, audio_wav=audio_wav)
            stats["audio"] = writer.has_audio
        if sink is not None or writer is not None:
            source = anim.frames(workers=workers) if frames is None else iter(frames)
            timing, counts = _frame_pass(anim, source, sink, renderer, writer, progress)
            seconds.update(timing)
            stats.update(counts)
        if writer is not None:
            t1 = time.perf_counter()
            paths["video"] = writer.close()
            seconds["encode"] += time.perf_counter() - t1
        if sink is not None:
            paths["meshes"] = sink.commit()
    except BaseException:
        if writer is not None:
            writer.abort()
        if sink is not None:
            sink.abort()
        raise
    finally:
        if renderer is not None:
            renderer.close()
    if tracks is not None:
        anim.to_tracks().save(tracks)
        paths["tracks"] = Path(tracks)
    if rhubarb is not None:
        cues = lipsync.mouth_cues(anim.tracks, extended_shapes=extended_shapes)
        paths["rhubarb"] = lipsync.write_mouth_cues(rhubarb, cues, sound_file=sound_file,
                                                    extended_shapes=extended_shapes,
                                                    fps=dat_fps, preston_blair=preston_blair)
    if visemes is not None:
        track = lipsync.viseme_weights(anim.tracks, anim.times)
        if viseme_names != "oculus":
            track = track.renamed(viseme_names)
        paths["visemes"] = track.save(visemes)
    seconds["total"] = time.perf_counter() - t_start
    return ExportResult(paths=paths, n_frames=anim.n_frames, seconds=seconds, stats=stats)


# ---------------------------------------------------------------------- demo
DEMO_TEXT = "Look at the tongue."


def demo(out_dir: str | os.PathLike, *, text: str = DEMO_TEXT, fps: float = 30.0,
         progress: bool = True) -> ExportResult:
    """Animate a short sentence into ``out_dir``: video, meshes and lip-sync files.

    Writes ``talk.mp4`` (with espeak-ng's speech, and ``talk.wav``, when the library is
    installed), ``meshes/frame_NNNN.obj``, ``talk_tracks.json``, ``talk_mouth.tsv``,
    ``talk_mouth.json`` (Rhubarb) and ``talk_visemes.json`` (Oculus).  The tongue targets come
    from the installed presets (:mod:`jtongue.presets`).
    """
    from ..speech import from_text
    from . import _lipsync as lipsync

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    utterance = from_text(text)
    anim = animate(utterance.timeline, fps=fps)
    wav = utterance.wav_bytes() if utterance.audio is not None else None
    sound = "talk.wav" if wav is not None else ""
    result = export(anim, video=out / "talk.mp4", meshes=out / "meshes",
                    tracks=out / "talk_tracks.json", rhubarb=out / "talk_mouth.tsv",
                    visemes=out / "talk_visemes.json", audio_wav=wav, title=text,
                    sound_file=sound, progress=progress)
    paths = dict(result.paths)
    paths["rhubarb_json"] = lipsync.write_mouth_cues(
        out / "talk_mouth.json", lipsync.mouth_cues(anim.tracks), sound_file=sound)
    if wav is not None:
        write_bytes_atomic(out / "talk.wav", wav)
        paths["wav"] = out / "talk.wav"
    return replace(result, paths=paths)
