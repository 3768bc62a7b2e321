"""Fitting a whole corpus on Dask, to a Parquet dataset: :func:`fit_corpus`.

The client (this process) streams the inputs one file at a time, cuts every file's frames into
chunks of a fixed size and submits each chunk as one task; the workers only fit (one
:func:`fitting._batch.fit_batch` per chunk) and send back a small table; the client writes
every chunk's table as one partition file.  So the workers need the project installed but no
shared file system, and the client holds at most a few chunks in flight per worker, never the
corpus.

Memory: the client holds one input file's frames (the one being cut into chunks) and the chunks
in flight, at most :data:`IN_FLIGHT` per worker thread; it reads the next file only when a
chunk of it can be sent (``CorpusSummary.peak_in_flight`` and ``peak_frames_held`` say how
many were held at most).  So the client's memory grows with the largest input file, not with
the corpus.

Output layout (a directory, readable with ``pandas.read_parquet(out)`` or ``pyarrow.dataset``
at any time, also while a run is going on or after it was interrupted):

* ``part-<path>-<content>-<start>-<stop>.parquet``: the rows of frames ``start..stop-1`` (in
  file order) of one input.  ``<path>`` is a digest of the input's absolute path, ``<content>``
  one of its path and contents, so a partition's name says exactly which frames of which
  version of which file it holds.  Each is written to a hidden temporary file and renamed into
  place (:func:`os.replace`), so a partition is there whole or not at all; a rerun fits only
  the partitions not yet there, and a task that Dask retries (its worker was lost) replaces
  nothing with anything else, so no row is ever written twice.
* An input whose contents changed (the same path, another ``<content>``) supersedes its old
  partitions: when its turn comes in a rerun, before any new partition of it is written, the
  old ones are removed (a warning on the ``fitting.corpus`` logger names the input and the
  frames).  So the dataset never holds two versions of a frame, also while the run goes on;
  a run stopped in between leaves the input's new frames partly fitted, and the rerun fits
  the rest.  Partitions of files that are not among the run's inputs, and of an input that
  can no longer be read (a failure), are left as they are.
* ``_corpus.json``: the format version, the chunk size, the fit options and the reading
  options (those that differ from the readers' defaults) of the dataset; a rerun with other
  options is refused (its rows would not belong to the same fit), and so is a dataset of
  another version.
* ``_failures.parquet``: the inputs that could not be read (and any chunk whose task failed)
  in the last run, one row each: ``source``, ``frames``, ``error``.

Names starting with ``_`` or ``.`` are not part of the dataset for pyarrow and pandas.
"""

from __future__ import annotations

import glob
import hashlib
import importlib.util
import json
import logging
import math
import os
import re
import signal
import sys
import threading
import time
import uuid
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from jtongue import InputError
from jtongue._config import float64

log = logging.getLogger("fitting.corpus")

# the one cluster helper, shared with ``fit_contours(..., workers=N)``

#: Frames per task: about a second of one worker's fitting (200-300 frames/s per core), so
#: that Dask's own cost per task (a few ms) stays well under 1 % of the fit time, and still
#: many tasks per worker on a corpus of a few thousand frames.
CHUNK = 256
#: Tasks in flight per worker thread: one running, one queued behind it, one being sent.
IN_FLIGHT = 3
#: Events kept by Dask's low-level logs on the embedded cluster (default 1000); see
#: :func:`local_cluster`.
LOG_LENGTH = 50
FORMAT = "jtongue.corpus"
#: 2: partition names carry the input's path digest (version 1's did not, so a changed input
#: could not be told from another file).
VERSION = 2
MANIFEST = "_corpus.json"
FAILURES = "_failures.parquet"
#: What a directory given as input contributes: the files the readers can take.
SUFFIXES = (".csv", ".tsv", ".txt", ".h5", ".hdf5", ".dcm", ".png", ".jpg", ".jpeg", ".tif",
            ".tiff", ".bmp", ".gif")


@dataclass
class CorpusSummary:
    """Outcome of :func:`fit_corpus`.

    Attributes
    ----------
    out : pathlib.Path
        The dataset directory.
    sources : int
        Input files found.
    frames : int
        Frames in the inputs that could be read.
    fitted : int
        Frames fitted (and written) by this run.
    skipped : int
        Frames already in ``out`` from an earlier run (not fitted again).
    not_converged : int
        Frames of this run whose fit did not converge (rows with ``converged=False``).
    failures : list of (source, frames, error)
        Inputs that could not be read, and chunks whose task failed; also in
        ``out/_failures.parquet``.
    seconds : float
        Wall time of the run once the cluster is up (reading, fitting and writing).
    fit_seconds : float
        Time the workers spent inside the fits (sum over tasks).
    workers : int
        Worker threads of the cluster.
    dashboard : str or None
        Address of the Dask dashboard, when one runs.
    superseded : int
        Frames of earlier versions of changed inputs whose partitions this run removed.
    changed : list of str
        The inputs whose contents changed since their partitions were written.
    peak_in_flight : int
        The most chunks the client had sent and not yet written at once (at most
        :data:`IN_FLIGHT` per worker thread).
    peak_frames_held : int
        The most frames the client held at once: those of the input being cut into chunks and
        of the chunks in flight.
    """

    out: Path
    sources: int = 0
    frames: int = 0
    fitted: int = 0
    skipped: int = 0
    not_converged: int = 0
    failures: list[tuple[str, str, str]] = field(default_factory=list)
    seconds: float = 0.0
    fit_seconds: float = 0.0
    workers: int = 0
    dashboard: str | None = None
    superseded: int = 0
    changed: list[str] = field(default_factory=list)
    peak_in_flight: int = 0
    peak_frames_held: int = 0

    @property
    def frames_per_second(self) -> float:
        """Frames fitted per second of wall time (reading and writing included)."""
        return self.fitted / self.seconds if self.seconds > 0 else math.nan

    @property
    def busy(self) -> float:
        """Share of the workers' wall time spent fitting (1 - scheduling, transfer and idle
        time): ``fit_seconds / (seconds * workers)``."""
        if self.seconds <= 0 or self.workers <= 0:
            return math.nan
        return self.fit_seconds / (self.seconds * self.workers)

    def text(self) -> str:
        """The summary as a few lines for a terminal."""
        lines = [f"{self.fitted} frames fitted in {self.seconds:.1f} s "
                 f"({self.frames_per_second:.3g} frames/s on {self.workers} workers), "
                 f"{self.skipped} already in {self.out}, {self.frames} in {self.sources} "
                 f"inputs"]
        if self.changed:
            lines.append(f"{len(self.changed)} inputs changed since they were fitted: "
                         f"{self.superseded} frames of their old versions removed")
        if self.not_converged:
            lines.append(f"{self.not_converged} frames did not converge (converged=False)")
        for source, frames, error in self.failures:
            what = f" frames {frames}" if frames else ""
            lines.append(f"failed: {source}{what}: {error}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------- inputs
def _expand(inputs) -> list[Path]:
    """The input files: paths as given, every readable file under a directory (sorted), and
    the matches of glob patterns (sorted); each file once, in the order found."""
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    found: list[Path] = []
    for item in inputs:
        text = os.fspath(item)
        if any(c in text for c in "*?["):
            matches = sorted(glob.glob(text, recursive=True))
            if not matches:
                raise InputError(f"input pattern {text!r} matches no file")
            found += [Path(m) for m in matches if Path(m).is_file()]
        elif Path(text).is_dir():
            found += sorted(p for p in Path(text).rglob("*") if p.is_file()
                            and p.suffix.lower() in SUFFIXES
                            and not any(part.startswith(".") for part in p.parts))
        elif Path(text).exists():
            found.append(Path(text))
        else:
            raise InputError(f"input {text} does not exist")
    seen: set[str] = set()
    unique = []
    for p in found:
        key = os.path.abspath(p)
        if key not in seen:
            seen.add(key)
            unique.append(p)
    if not unique:
        raise InputError("inputs: no contour files found")
    return unique


def _read_source(path: Path, read: dict | None = None
                 ) -> Iterator[tuple[str, float | None, np.ndarray]]:
    """The frames of one input file as ``(frame key, time s or None, (N, 2) points)``, in
    file order: :func:`fitting.readers.read_frames` with the reading options ``read``, the one
    place that reads inputs."""
    from .readers import read_frames

    yield from read_frames(path, **(read or {}))


def _read_options(format: str, units: str | None, mm_per_px, origin_px, fps) -> dict:
    """The reading options that differ from the readers' defaults, checked, as JSON values
    (what the manifest keeps: they change the rows)."""
    from jtongue._errors import check_positive

    from .readers._api import _pair
    from .readers._common import UNITS
    from .readers._detect import check_format

    read: dict[str, Any] = {}
    if check_format(format) != "auto":
        read["format"] = format
    if units is not None:
        if units not in UNITS:
            raise InputError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
        read["units"] = units
    if mm_per_px is not None:
        read["mm_per_px"] = check_positive("mm_per_px", mm_per_px)
    if origin_px is not None:
        read["origin_px"] = list(_pair(origin_px, "origin_px"))
    if fps is not None:
        read["fps"] = check_positive("fps", fps)
    return read


def _digest(path: Path) -> str:
    """Digest of a file's absolute path and contents: the id of its partitions."""
    h = hashlib.sha256(os.path.abspath(path).encode())
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def _path_id(path: Path) -> str:
    """Digest of a file's absolute path: what its partitions of every version share."""
    return hashlib.sha256(os.path.abspath(path).encode()).hexdigest()[:12]


def _part_name(path_id: str, digest: str, start: int, stop: int) -> str:
    return f"part-{path_id}-{digest}-{start:09d}-{stop:09d}.parquet"


_PART = re.compile(r"^part-([0-9a-f]{12})-([0-9a-f]{16})-(\d{9})-(\d{9})\.parquet$")


def _by_path(names) -> dict[str, dict[str, list[str]]]:
    """The partition names by path id, then content digest."""
    out: dict[str, dict[str, list[str]]] = {}
    for name in names:
        m = _PART.match(name)
        if m:
            out.setdefault(m.group(1), {}).setdefault(m.group(2), []).append(name)
    return out


def _supersede(out: Path, path: Path, path_id: str, digest: str, index: dict, done: set,
               summary: CorpusSummary) -> None:
    """Remove the partitions of earlier versions of ``path`` (before any of the current
    version is written, so the dataset never holds two versions of a frame)."""
    old = {d: names for d, names in index.get(path_id, {}).items() if d != digest}
    if not old:
        return
    frames = 0
    for names in old.values():
        for name in names:
            m = _PART.match(name)
            assert m is not None
            frames += int(m.group(4)) - int(m.group(3))
            try:
                (out / name).unlink()
            except FileNotFoundError:
                pass
            done.discard(name)
        names.clear()
    index[path_id] = {d: n for d, n in index[path_id].items() if n}
    summary.superseded += frames
    summary.changed.append(str(path))
    log.warning("%s changed since it was fitted: removed the %d frames of its old version "
                "from %s; fitting the new one", path, frames, out)


# ----------------------------------------------------------------------------- workers
def _columns(free: tuple[str, ...]) -> list[str]:
    """The result columns a worker fills, in the dataset's order (after source, frame,
    frame_index and time)."""
    from jtongue.model import FIELDS

    return (["rms_mm", "max_mm", "converged", "message", "steps", "starts", "tip_visible",
             "noise_mm"] + list(FIELDS) + [f"std_{k}" for k in free])


def _table(results: list, free: tuple[str, ...]) -> dict[str, np.ndarray]:
    """One column per result field, parameter and standard deviation (``None``: a frame that
    could not be fitted, given as its error message)."""
    from jtongue.model import FIELDS, host_vector

    n = len(results)
    cols: dict[str, Any] = {k: np.full(n, np.nan) for k in _columns(free)}
    cols["converged"] = np.zeros(n, dtype=bool)
    cols["tip_visible"] = np.zeros(n, dtype=bool)
    cols["steps"] = np.zeros(n, dtype=np.int64)
    cols["starts"] = np.zeros(n, dtype=np.int64)
    cols["message"] = np.empty(n, dtype=object)
    for i, r in enumerate(results):
        if isinstance(r, str):
            cols["message"][i] = r
            continue
        cols["rms_mm"][i], cols["max_mm"][i], cols["noise_mm"][i] = r.rms_mm, r.max_mm, r.noise_mm
        cols["converged"][i], cols["tip_visible"][i] = r.converged, r.tip_visible
        cols["steps"][i], cols["starts"][i], cols["message"][i] = r.steps, r.starts, r.message
        vec = np.asarray(host_vector(r.params), dtype=float)
        for j, k in enumerate(FIELDS):
            cols[k][i] = vec[j]
        for k in free:
            cols[f"std_{k}"][i] = r.std.get(k, np.nan)
    return cols


@float64
def _fit_chunk(contours: list[np.ndarray], options: dict) -> tuple[dict, float]:
    """A worker's task: fit one chunk, return its columns and the seconds spent fitting.

    A frame that is not a valid contour (too few points, NaN, a self-crossing polyline) gets a
    row with its error as the message; the others are fitted together."""
    import jtongue

    jtongue.configure()  # float64 and the compile cache, also where no plugin was registered
    from ._batch import fit_batch
    from ._contour import prepare_contour

    t0 = time.perf_counter()
    results: list[Any] = [None] * len(contours)
    good = list(range(len(contours)))
    with warnings.catch_warnings():
        # what a frame's preparation notes (dropped repeated points) is not an error
        warnings.simplefilter("ignore")
        try:
            fits = fit_batch(contours, 0, **options)
        except InputError:
            good = []
            for i, c in enumerate(contours):
                try:
                    prepare_contour(c, name="frame")
                    good.append(i)
                except InputError as e:
                    results[i] = f"not fitted: {e}"
            fits = fit_batch([contours[i] for i in good], 0, **options) if good else []
    for i, r in zip(good, fits, strict=True):
        results[i] = r
    return _table(results, options["free"]), time.perf_counter() - t0


# ----------------------------------------------------------------------------- output
def _write_parquet(table, path: Path) -> None:
    """Write ``table`` (a pyarrow table) to a hidden temporary file and rename it to ``path``:
    the file is there whole or not at all."""
    import pyarrow.parquet as pq

    tmp = path.with_name(f".{path.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _partition(source: str, keys: list[str], times: list, start: int, cols: dict,
               free: tuple[str, ...]):
    import pyarrow as pa

    n = len(keys)
    data: dict[str, Any] = {
        "source": pa.array([source] * n, pa.string()),
        "frame": pa.array(keys, pa.string()),
        "frame_index": pa.array(np.arange(start, start + n), pa.int64()),
        "time": pa.array([math.nan if t is None else float(t) for t in times], pa.float64()),
    }
    for k in _columns(free):
        data[k] = pa.array(list(cols[k]) if k == "message" else cols[k],
                           pa.string() if k == "message" else None)
    return pa.table(data)


def _write_failures(out: Path, failures: list[tuple[str, str, str]]) -> None:
    import pyarrow as pa

    src, frames, err = zip(*failures, strict=True) if failures else ((), (), ())
    _write_parquet(pa.table({"source": pa.array(src, pa.string()),
                             "frames": pa.array(frames, pa.string()),
                             "error": pa.array(err, pa.string())}), out / FAILURES)


def _manifest(out: Path, chunk: int | None, options: dict) -> int:
    """The dataset's chunk size: the one it was started with (checked against ``chunk`` and
    ``options``), or ``chunk`` for a new dataset (written to its manifest)."""
    from jtongue._io import write_text_atomic

    path = out / MANIFEST
    if path.exists():
        try:
            doc = json.loads(path.read_text())
            old_chunk, old_options = int(doc["chunk"]), doc["options"]
            version = int(doc.get("version", 1))
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise InputError(f"{path}: not a corpus manifest ({e})") from e
        if version != VERSION:
            raise InputError(f"{out} is a corpus dataset of format version {version}, not "
                             f"{VERSION} (partition names without the input's path digest, "
                             "so changed inputs could not be told); write to another --out")
        if old_options != options:
            changed = sorted(k for k in set(options) | set(old_options)
                             if options.get(k) != old_options.get(k))
            raise InputError(f"{out} holds a fit with other options ({', '.join(changed)} "
                             f"differ); write to another --out")
        if chunk is not None and chunk != old_chunk:
            raise InputError(f"{out} was written in chunks of {old_chunk} frames, not {chunk}")
        return old_chunk
    chunk = CHUNK if chunk is None else chunk
    write_text_atomic(path, json.dumps({"format": FORMAT, "version": VERSION, "chunk": chunk,
                                        "options": options}, indent=2) + "\n")
    return chunk


def _options_record(options: dict, speaker_name: str | None) -> dict:
    """The fit options as JSON values (what the manifest compares)."""
    from jtongue.model import host_vector

    palate = options["palate"]
    digest = None
    if palate is not None:
        import jax

        h = hashlib.sha256()
        for leaf in jax.tree_util.tree_leaves(palate):
            h.update(np.ascontiguousarray(np.asarray(leaf, dtype=float)).tobytes())
        digest = h.hexdigest()[:16]
    init = options["init"]
    return {"free": list(options["free"]), "solver": options["solver"], "tip": options["tip"],
            "max_steps": options["max_steps"], "palate": digest, "speaker": speaker_name,
            "init": None if init is None else [float(v) for v in host_vector(init)]}


# ----------------------------------------------------------------------------- the run
def _start_client(client, workers: int | None):
    """``(client, cluster, ours)``: the given client, a client of the scheduler at the given
    address, or one of an embedded LocalCluster of worker processes (``cluster``, else
    None); ``ours``: the client is to be closed at the end."""
    from distributed import Client

    if client is not None:
        if isinstance(client, str):
            return Client(client), None, True
        return client, None, False
    cluster = local_cluster(workers)
    return Client(cluster), cluster, True


def local_cluster(workers: int | None = None):
    """A ``distributed.LocalCluster`` of ``workers`` processes (default one per core), one
    thread and one XLA thread each, on the CPU: the embedded cluster of
    :func:`fitting.fit_corpus`.  The caller closes it."""
    import dask
    from distributed import LocalCluster

    n = workers if workers is not None else (os.cpu_count() or 1)
    # Dask's low-level logs keep the last 1000 events of every worker, and a task's event
    # holds its arguments: up to some 300 chunks of contours per worker, memory that grew
    # with the corpus for its first 10^5 frames.  A short log keeps the workers (and the
    # scheduler, in this process) flat.  The scheduler is made inside this block; every
    # nanny (also one that replaces a lost worker later) hands its ``config`` to its worker.
    short = {"distributed": {"admin": {"low-level-log-length": LOG_LENGTH}}}
    with dask.config.set({"distributed.admin.low-level-log-length": LOG_LENGTH}):
        # a free port for the scheduler's web server (the dashboard, when bokeh is
        # installed): another cluster on this machine may hold the default one
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                            dashboard_address=":0", silence_logs=logging.ERROR,
                            # one XLA thread per worker: the other cores are the others'
                            env={"NPROC": "1", "JAX_PLATFORMS": "cpu"},
                            # a nanny's config replaces the worker's whole tree: give all
                            config=dask.config.merge(dask.config.config, short))


def _configure_worker() -> None:
    """Run on every worker as it starts: float64 and the persistent compilation cache."""
    import jtongue

    jtongue.configure()


def _chunks(sources: list[Path], chunk: int, out: Path, done: set[str], summary: CorpusSummary,
            failures: list, read: dict, held: list[int]
            ) -> Iterator[tuple[str, str, list, list, int, list]]:
    """The chunks still to fit, one input file in memory at a time:
    ``(part name, source, keys, times, start, contours)``; ``held[0]`` is set to the frames of
    the file being cut (0 between files)."""
    index = _by_path(done)
    for path in sources:
        try:
            digest = _digest(path)
            frames = list(_read_source(path, read))
            if not frames:
                raise InputError(f"{path}: no frames")
        except (InputError, OSError, ValueError) as e:
            failures.append((str(path), "", str(e)))
            continue
        path_id = _path_id(path)
        _supersede(out, path, path_id, digest, index, done, summary)
        summary.frames += len(frames)
        held[0] = len(frames)
        for start in range(0, len(frames), chunk):
            part = frames[start:start + chunk]
            name = _part_name(path_id, digest, start, start + len(part))
            if name in done:
                summary.skipped += len(part)
                continue
            keys, times, contours = zip(*part, strict=True)
            yield name, str(path), list(keys), list(times), start, list(contours)
        held[0] = 0
        del frames


def _count_todo(sources: list[Path], chunk: int, done: set[str], read: dict) -> int:
    """Frames of the readable inputs not yet in the dataset."""
    todo = 0
    for path in sources:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the fitting pass reads it again, and warns
                digest, n = _digest(path), sum(1 for _ in _read_source(path, read))
        except (InputError, OSError, ValueError):
            continue
        path_id = _path_id(path)
        todo += sum(min(chunk, n - a) for a in range(0, n, chunk)
                    if _part_name(path_id, digest, a, min(n, a + chunk)) not in done)
    return todo


def fit_corpus(inputs, out: str | os.PathLike, *, client=None, workers: int | None = None,
               speaker=None, palate=None, free=None, solver: str = "levenberg-marquardt",
               tip: str = "auto", max_steps: int = 256, chunk: int | None = None,
               format: str = "auto", units: str | None = None, mm_per_px: float | None = None,
               origin_px=None, fps: float | None = None, progress: bool = False
               ) -> CorpusSummary:
    """Fit every frame of every input file on a Dask cluster and write one Parquet row each.

    Parameters
    ----------
    inputs : path, glob pattern or directory, or a sequence of them
        Contour files in any format the readers take; a directory stands for every such
        file under it, a pattern (``*``, ``?``, ``[``; ``**`` recursive) for its matches.
    out : path
        The dataset directory (created).  Rerunning with the same ``out`` fits only the frames
        not yet written; the options must be the same as those it was started with.
    client : distributed.Client or str, optional
        The cluster to run on: a client, or a scheduler address (``"tcp://host:8786"``).
        Default: an embedded ``LocalCluster`` of ``workers`` processes, closed at the end.
    workers : int, optional
        Worker processes of the embedded cluster (one thread each); default one per core.
    speaker : jtongue.Speaker or path, optional
        Fit in a speaker's anatomy: every fit starts from the speaker's rest pose (its
        thickness, widths and coronal angles are kept: ``V0`` is not free by default) and
        keeps inside the speaker's palate unless ``palate`` is given.
    palate : jtongue.Palate or path of a palate CSV, optional
        Penalise model outline points outside this palate (contours in its frame).
    free, solver, tip, max_steps
        As :func:`fitting.fit_contour`.
    chunk : int, optional
        Frames per task and per partition (default :data:`CHUNK`); fixed for a dataset when it
        is started.
    format, units, mm_per_px, origin_px
        How to read the inputs, as :func:`fitting.read_contours` (every input the same way;
        ``mm_per_px`` for the inputs in pixels: DeepLabCut, EdgeTrak, GetContours without
        mm columns).  Fixed for a dataset when it is started.
    fps : float, optional
        Video frame rate, for the ``time`` of inputs that number their frames without times
        (DeepLabCut: ``index / fps``); fixed for a dataset when it is started.
    progress : bool
        Show a progress bar (frames done of those to fit, frames per second, time left) and
        the dashboard's address on stderr.

    Returns
    -------
    CorpusSummary
        Counts of this run, the failures and the throughput.

    Notes
    -----
    Rows: ``source`` (the input path as given), ``frame`` (its key in the file),
    ``frame_index`` (its place in the file), ``time`` (s, as
    :func:`fitting.readers.read_frames` gives it: GetContours ``TIME``, an AAA time column, our
    CSV's ``time_s``, a DeepLabCut index with ``fps``; NaN when the input has none),
    two-sided ``rms_mm`` and ``max_mm``, ``converged``, ``message``, ``steps``, ``starts``,
    ``tip_visible``, ``noise_mm``, one column per :class:`~jtongue.ShapeParams` field and
    ``std_<field>`` per free field.  A frame that is not a valid contour has a row with
    ``converged=False``, its error as the message and NaN values; a fit that does not
    converge has its row as :class:`FitResult` gives it.  Every row equals that of
    :func:`fitting.fit_contours` on the frame's chunk, which equals fitting the frame alone to
    rounding (1e-13 in the parameters).  An input that cannot be read is listed in the
    summary and in ``out/_failures.parquet``; the rest is fitted.  When the client is
    interrupted (``KeyboardInterrupt``) the partitions written so far stay, and a rerun fits
    the rest.  An input whose contents changed since its partitions were written supersedes
    them: they are removed when its turn comes, before its new ones are written (logged on
    ``fitting.corpus``, counted in ``CorpusSummary.superseded``).

    Raises
    ------
    jtongue.InputError
        Bad options, an input that does not exist, or an ``out`` that holds a fit with other
        options.
    """
    from jtongue.geometry import Palate, read_palate_csv
    from jtongue.speaker import Speaker

    from ._api import _checked_options
    from ._settings import DEFAULT_FREE

    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer))
                              or chunk < 1):
        raise InputError(f"chunk must be a positive integer, got {chunk!r}")
    if workers is not None and (isinstance(workers, bool)
                                or not isinstance(workers, (int, np.integer)) or workers < 1):
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    read = _read_options(format, units, mm_per_px, origin_px, fps)
    init, speaker_name = None, None
    if speaker is not None:
        if not isinstance(speaker, Speaker):
            speaker = Speaker.load(speaker)
        init = speaker.with_poses({"rest": speaker.rest_pose()}).params("rest")
        speaker_name = speaker.name
        if free is None:  # the thickness is the speaker's
            free = tuple(k for k in DEFAULT_FREE if k != "V0")
        if palate is None:
            palate = speaker.palate
    if palate is not None and not isinstance(palate, Palate):
        palate = read_palate_csv(palate)
    free, palate = _checked_options(init, free, palate, solver, tip, max_steps)
    options = dict(init=init, free=free, palate=palate, solver=solver, tip=tip,
                   max_steps=max_steps)
    sources = _expand(inputs)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"cannot write {out}: it is a file (the output is a directory)")
    if not out.parent.is_dir():
        raise InputError(f"cannot write {out}: folder {out.parent} does not exist")
    out.mkdir(exist_ok=True)
    record = _options_record(options, speaker_name)
    if read:  # only when given: the manifests of datasets without them stay as they were
        record["read"] = read
    chunk = _manifest(out, None if chunk is None else int(chunk), record)
    done = {p.name for p in out.glob("part-*.parquet")}

    summary = CorpusSummary(out=out, sources=len(sources))
    failures: list[tuple[str, str, str]] = []
    client, cluster, ours = _start_client(client, workers)
    t0 = time.perf_counter()
    bar = None
    meta: dict = {}  # the chunks in flight, by task key
    # Ctrl-C sets a flag that this loop checks, instead of raising wherever the main thread
    # is: a KeyboardInterrupt raised inside distributed's or tornado's code (a submit, a
    # callback) is logged and swallowed there, and the run went on to the end
    stop = threading.Event()
    old_handler = None
    if threading.current_thread() is threading.main_thread() \
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        old_handler = signal.signal(signal.SIGINT, lambda signum, frame: stop.set())
    try:
        from distributed import as_completed

        client.register_worker_callbacks(_configure_worker)
        threads = sum(client.nthreads().values()) or 1
        summary.workers = threads
        # the dashboard runs where bokeh is installed (on the scheduler's machine)
        link = (client.dashboard_link if importlib.util.find_spec("bokeh") is not None
                or cluster is None else None)
        summary.dashboard = link
        if progress:
            from tqdm import tqdm

            if link:
                print(f"Dask dashboard: {link}", file=sys.stderr)
            # the frames still to fit, for the bar's total and time left (reading every
            # input once more, one at a time: seconds against the hours of a corpus fit)
            bar = tqdm(total=_count_todo(sources, chunk, done, read), desc="fitting",
                       unit="frame", file=sys.stderr, smoothing=0.05)
        limit = IN_FLIGHT * threads
        running = as_completed()
        held = [0]  # frames of the input being cut into chunks
        in_flight = [0]  # frames of the chunks sent and not yet written

        def take(fut) -> None:
            _, name, source, keys, times, start = meta.pop(fut.key)
            in_flight[0] -= len(keys)
            try:
                cols, seconds = fut.result()
            except Exception as e:  # noqa: BLE001 - a task that failed is reported, the rest goes on
                failures.append((source, f"{start}-{start + len(keys) - 1}",
                                 f"{type(e).__name__}: {e}"))
                return
            _write_parquet(_partition(source, keys, times, start, cols, free), out / name)
            summary.fitted += len(keys)
            summary.not_converged += int(np.sum(~cols["converged"]))
            summary.fit_seconds += seconds
            if bar is not None:
                bar.update(len(keys))

        def wait_some() -> None:
            """Write the chunks that are done (waiting for one), or raise on Ctrl-C."""
            while True:
                if stop.is_set():
                    raise KeyboardInterrupt
                batch = running.next_batch(block=False)
                if batch:
                    for fut in batch:
                        take(fut)
                    return
                time.sleep(0.02)

        for name, source, keys, times, start, contours in _chunks(
                sources, chunk, out, done, summary, failures, read, held):
            while running.count() >= limit:
                wait_some()
            if stop.is_set():
                raise KeyboardInterrupt
            fut = client.submit(_fit_chunk, contours, options, pure=False)
            meta[fut.key] = (fut, name, source, keys, times, start)
            running.add(fut)
            in_flight[0] += len(keys)
            summary.peak_in_flight = max(summary.peak_in_flight, len(meta))
            summary.peak_frames_held = max(summary.peak_frames_held, held[0] + in_flight[0])
        while running.count():
            wait_some()
    except KeyboardInterrupt:
        # the partitions written so far stay; what is in flight is dropped
        client.cancel([m[0] for m in meta.values()])
        raise
    finally:
        if old_handler is not None:
            signal.signal(signal.SIGINT, old_handler)
        if bar is not None:
            bar.close()
        summary.failures = failures
        summary.seconds = time.perf_counter() - t0
        _write_failures(out, failures)
        if ours:
            client.close()
        if cluster is not None:
            cluster.close()
    return summary


def read_corpus(out: str | os.PathLike):
    """The rows of a corpus dataset written by :func:`fit_corpus` as a ``pandas.DataFrame``,
    sorted by source and frame index (partitions written so far, also of a partial run)."""
    import pandas as pd

    parts = sorted(Path(out).glob("part-*.parquet"))
    if not parts:
        raise InputError(f"{out}: no partitions (not a corpus dataset, or nothing written yet)")
    df = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    return df.sort_values(["source", "frame_index"], ignore_index=True)
