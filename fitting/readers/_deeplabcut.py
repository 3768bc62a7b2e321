"""DeepLabCut pose estimates: the CSV and the HDF5 (``.h5``) outputs.

CSV: three header rows ``scorer`` / ``bodyparts`` / ``coords`` (a fourth, ``individuals``,
in multi-animal projects, placed after ``scorer``), then one row per video frame: the frame
index and ``x, y, likelihood`` for every body part (pixels, ``[col, row]``, rows downwards).
Labelled-data files have ``x, y`` only and an image path as the index.

HDF5: the same table as pandas writes it (``df.to_hdf(..., key="df_with_missing")``), in
either of pandas' layouts: "fixed" (``axis0_level*`` / ``axis0_label*`` / ``block0_values``)
or "table" (a ``table`` dataset with ``index`` and ``values_block_0``).  It is read with
h5py; the column names of the "table" layout are kept in a pickled attribute, which is read
with an unpickler that builds only plain lists, tuples and strings.

Every frame is one contour: the body parts in the order of the file's columns (label them
along the tongue), points below ``min_likelihood`` dropped.  Keys: the frame index.  The
order is left to the tip rule of the fit.  The file gives no times: an integer index is the
video frame number from 0, which ``fps`` turns into a time (``index / fps``).
"""

from __future__ import annotations

import io
import pickle
import re
from pathlib import Path

import numpy as np

from jtongue import InputError

from ._common import Raw, body_after, data_lines, decode_text, frame_key, read_bytes, table

HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"


def is_dlc_csv(lines: list[tuple[int, str]]) -> bool:
    """Whether CSV text starts with DeepLabCut's ``scorer`` header row."""
    return bool(lines) and lines[0][1].split(",")[0].strip().lower() == "scorer"


def _assemble(path: Path, index: list[str], parts: list[str], coords: list[str],
              values: np.ndarray, linenos, min_likelihood: float,
              individuals: list[str] | None = None) -> Raw:
    """Frames from the flat column description (one entry per column)."""
    coords = [c.strip().lower() for c in coords]
    groups: dict[tuple[str, str], dict[str, int]] = {}
    for j, (part, coord) in enumerate(zip(parts, coords, strict=True)):
        who = individuals[j] if individuals else ""
        groups.setdefault((who, part), {})[coord] = j
    missing = [p for p, g in groups.items() if not {"x", "y"} <= set(g)]
    if missing or not groups:
        raise InputError(f"{path}: the coords row must give x and y for every body part "
                         f"(missing for {[p for _, p in missing] or 'all'})")
    if len(groups) < 2:
        raise InputError(f"{path}: only one body part; a contour needs one per point")
    xi = np.array([g["x"] for g in groups.values()])
    yi = np.array([g["y"] for g in groups.values()])
    li = [g.get("likelihood") for g in groups.values()]
    x, y = values[:, xi], values[:, yi]
    if np.isinf(x).any() or np.isinf(y).any():
        r = int(np.argmax(np.isinf(x).any(axis=1) | np.isinf(y).any(axis=1)))
        where = f"line {linenos[r]}" if linenos else f"frame {index[r]}"
        raise InputError(f"{path}, {where}: a coordinate is infinite")
    keep = np.isfinite(x) & np.isfinite(y)
    if all(i is not None for i in li):
        lik = values[:, np.array(li)]
        keep &= np.nan_to_num(lik, nan=-1.0) >= min_likelihood
    who_all = sorted({w for w, _ in groups})
    mine = {who: np.array([w == who for w, _ in groups]) for who in who_all}
    out, numbers = {}, {}
    for r, name in enumerate(index):
        frame = frame_key(name)
        for who in who_all:
            sel = mine[who] & keep[r]
            key = frame if len(who_all) == 1 else f"{frame}/{who}"
            out[key] = np.column_stack([x[r, sel], y[r, sel]])
            if re.fullmatch(r"\d+", frame):  # a video frame number (not an image path)
                numbers[key] = int(frame)
    return Raw(out, units="px", numbers=numbers)


def read_dlc_csv(path: Path, data: bytes | None = None, *, min_likelihood: float = 0.6) -> Raw:
    """Read a DeepLabCut CSV (see the module docstring)."""
    text = decode_text(path, read_bytes(path) if data is None else data)
    lines = data_lines(text, limit=5, comments=False)
    if not is_dlc_csv(lines):
        raise InputError(f"{path}: a DeepLabCut CSV starts with a 'scorer' row")
    heads = [[f.strip() for f in line.split(",")] for _, line in lines[:4]]
    labels = [h[0].lower() for h in heads]
    n_head = 4 if len(labels) > 3 and labels[1] == "individuals" else 3
    if len(heads) < n_head or labels[n_head - 2] != "bodyparts" \
            or labels[n_head - 1] != "coords":
        raise InputError(f"{path}: expected the header rows scorer, [individuals,] bodyparts, "
                         f"coords; got {labels[:n_head]}")
    width = len(heads[0])
    if any(len(h) != width for h in heads[:n_head]):
        raise InputError(f"{path}: the DeepLabCut header rows have different lengths")
    # labelled-data CSVs have extra index columns (folder, video, image) with empty headers
    n_index = 1
    while n_index < width and heads[n_head - 1][n_index] == "":
        n_index += 1
    body, start = body_after(text, lines[n_head - 1][0])
    if not body.strip():
        raise InputError(f"{path}: no frames after the DeepLabCut header")
    t = table(path, body, start, ",", width, what="frame", text_cols=tuple(range(n_index)))
    parts = heads[n_head - 2][n_index:]
    coords = heads[n_head - 1][n_index:]
    individuals = heads[1][n_index:] if n_head == 4 else None
    values = t.floats(list(range(n_index, width)),
                      [f"{p} {c}" for p, c in zip(parts, coords, strict=True)])
    index = ["/".join(r) for r in t.text(list(range(n_index))).tolist()]
    return _assemble(path, index, parts, coords, values, t.linenos, min_likelihood,
                     individuals)


class _PlainUnpickler(pickle.Unpickler):
    """Builds lists, tuples, dicts, numbers and strings only; any class is refused."""

    def find_class(self, module, name):  # noqa: D102 - refuses everything
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")


def _plain_unpickle(data) -> object:
    raw = bytes(np.asarray(data).tobytes()) if not isinstance(data, bytes) else data
    return _PlainUnpickler(io.BytesIO(raw)).load()


def _text(a) -> list[str]:
    return [v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)
            for v in np.asarray(a).ravel()]


def read_dlc_h5(path: Path, *, min_likelihood: float = 0.6) -> Raw:
    """Read a DeepLabCut ``.h5`` (see the module docstring)."""
    import h5py

    try:
        f = h5py.File(path, "r")
    except Exception as exc:  # h5py: OSError for most damage, others for some
        raise InputError(f"{path}: not a readable HDF5 file ({exc})") from None
    try:
        with f:
            keys = list(f.keys())
            if not keys:
                raise InputError(f"{path}: the HDF5 file holds no table")
            name = "df_with_missing" if "df_with_missing" in f else keys[0]
            g = f[name]
            if not isinstance(g, h5py.Group):
                raise InputError(f"{path}: {name} is not a pandas table group")
            if "block0_values" in g:  # pandas "fixed" layout
                values = np.asarray(g["block0_values"], dtype=float)
                levels = []
                for i in range(4):
                    if f"axis0_level{i}" not in g:
                        break
                    lev = _text(g[f"axis0_level{i}"])
                    lab = np.asarray(g[f"axis0_label{i}"], dtype=np.int64)
                    if lab.size != values.shape[1] or lab.min(initial=0) < 0 \
                            or lab.max(initial=0) >= len(lev):
                        raise InputError(f"{path}: {name}/axis0_label{i} does not match the "
                                         "values")
                    levels.append([lev[k] for k in lab])
                if len(levels) < 3:
                    raise InputError(f"{path}: {name} has {len(levels)} column levels; "
                                     "DeepLabCut writes scorer, bodyparts, coords")
                index = _text(g["axis1"]) if "axis1" in g else \
                    [str(i) for i in range(len(values))]
            elif "table" in g:  # pandas "table" layout
                t = g["table"][()]
                if t.dtype.names is None or "values_block_0" not in t.dtype.names:
                    raise InputError(f"{path}: {name}/table has no values_block_0")
                values = np.asarray(t["values_block_0"], dtype=float).reshape(len(t), -1)
                index = _text(t["index"]) if "index" in t.dtype.names else \
                    [str(i) for i in range(len(t))]
                try:
                    axes = _plain_unpickle(g["table"].attrs["non_index_axes"])
                    columns = list(axes[0][1])
                    levels = [list(map(str, c)) for c in zip(*columns, strict=True)]
                except (KeyError, IndexError, TypeError, ValueError, EOFError,
                        pickle.UnpicklingError) as exc:
                    raise InputError(f"{path}: cannot read the column names of {name}/table "
                                     f"({exc})") from None
                if len(levels) < 3 or len(levels[0]) != values.shape[1]:
                    raise InputError(f"{path}: the column names of {name}/table do not match "
                                     "its values")
            else:
                raise InputError(f"{path}: {name} is neither a pandas fixed nor table layout")
    except InputError:
        raise
    except Exception as exc:  # h5py raises OSError, KeyError, RuntimeError... for damage
        raise InputError(f"{path}: damaged DeepLabCut HDF5 file ({type(exc).__name__}: "
                         f"{exc})") from None
    if values.ndim != 2 or len(index) != len(values):
        raise InputError(f"{path}: the index and the values of {name} disagree")
    individuals = levels[1] if len(levels) == 4 else None
    return _assemble(path, index, levels[-2], levels[-1], values, None, min_likelihood,
                     individuals)
