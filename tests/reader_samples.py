"""Files in each lab format, written the way the format's own description lays them out.

Used by the reader tests, the fuzz tests and ``benchmarks/bench_readers.py``.  Sources of the
layouts:

* GetContours (M. Tiede, Haskins Laboratories): the long export's columns ``FRAME TIME NOTE
  POINT X Y mmX mmY`` and the EdgeTrak-compatible wide export (``FRAME<k>`` over ``X Y``
  column pairs), tab-separated.
* Articulate Assistant Advanced (Articulate Instruments) "export splines": metadata columns
  then ``X1 Y1 .. Xn Yn`` (or polar radius / angle) per fan line, ``*`` for missing values.
* DeepLabCut (Mathis et al. 2018): ``scorer`` / ``bodyparts`` / ``coords`` header rows,
  ``x, y, likelihood`` per body part; the ``.h5`` is the same pandas frame under the key
  ``df_with_missing`` (written here in pandas' "fixed" and "table" HDF5 layouts with h5py).
* Carstens AG50x ``.pos``: ``AG50xDATA_V00n``, the 8-digit header length,
  ``NumberOfChannels=``, ``SamplingFrequencyHz=``, then float32 little-endian
  ``x y z phi theta rms extra`` per channel and sample (as Praat's EMA reader reads them).
* Edinburgh Speech Tools Track files (``EST_File Track`` ... ``EST_Header_End``; per frame
  time, break flag and channels as float32), the format of mngu0's and MOCHA-TIMIT's ``.ema``.
* Haskins HPRC / mview ``.mat``: a struct array with ``NAME``, ``SRATE``, ``SIGNAL`` (audio
  first, then one entry per sensor).
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np


def tongue(n: int = 40, shift: float = 0.0, scale: float = 1.0) -> np.ndarray:
    """A dorsum-like arc, root (posterior, low x) -> tip (anterior), mm."""
    t = np.linspace(0.15 * np.pi, 0.95 * np.pi, n)
    return np.column_stack([-30 * np.cos(t) * scale - 20 + shift, 18 * np.sin(t) * scale - 5])


def frames(k: int, n: int = 40) -> dict[str, np.ndarray]:
    """``k`` tongue contours, frame names ``"1"`` .. ``"k"``."""
    return {str(i + 1): tongue(n, shift=0.1 * i) for i in range(k)}


def to_px(xy_mm: np.ndarray, mm_per_px: float, origin_px=(0.0, 0.0)) -> np.ndarray:
    """mm -> ``[col, row]`` (rows downwards)."""
    return np.column_stack([origin_px[0] + xy_mm[:, 0] / mm_per_px,
                            origin_px[1] - xy_mm[:, 1] / mm_per_px])


def write_table(path: Path, contours: dict[str, np.ndarray], *, sep: str = ",",
                header: tuple[str, ...] | None = ("x_mm", "y_mm", "frame"),
                frame_column: bool = True) -> Path:
    rows = []
    if header is not None:
        rows.append(sep.join(header[:3 if frame_column else 2]))
    for key, p in contours.items():
        for x, y in p:
            rows.append(sep.join([repr(float(x)), repr(float(y))] + ([key] if frame_column
                                                                      else [])))
    path.write_text("\n".join(rows) + "\n")
    return path


def write_getcontours(path: Path, contours: dict[str, np.ndarray], *, mm_per_px: float = 0.2,
                      origin_px=(300.0, 200.0), mm_columns: bool = True, fps: float = 60.0
                      ) -> Path:
    cols = ["FRAME", "TIME", "NOTE", "POINT", "X", "Y"] + (["mmX", "mmY"] if mm_columns else [])
    lines = ["\t".join(cols)]
    for key, p in contours.items():
        px = to_px(p, mm_per_px, origin_px)
        for i, ((x, y), (c, r)) in enumerate(zip(p, px, strict=True)):
            row = [key, f"{int(key) / fps:.4f}", "ah" if i == 0 else "", str(i + 1),
                   f"{c:.3f}", f"{r:.3f}"] + ([repr(float(x)), repr(float(y))]
                                              if mm_columns else [])
            lines.append("\t".join(row))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_edgetrak(path: Path, contours: dict[str, np.ndarray], *, mm_per_px: float = 0.2,
                   origin_px=(300.0, 200.0)) -> Path:
    keys = list(contours)
    px = [to_px(contours[k], mm_per_px, origin_px) for k in keys]
    n = max(len(p) for p in px)
    lines = ["\t".join(f"FRAME{k}\t" for k in keys).rstrip("\t"),
             "\t".join("X\tY" for _ in keys)]
    for i in range(n):
        cells = []
        for p in px:
            cells += [f"{p[i, 0]:.3f}", f"{p[i, 1]:.3f}"] if i < len(p) else ["", ""]
        lines.append("\t".join(cells))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_aaa(path: Path, contours: dict[str, np.ndarray], *, header: bool = True,
              polar: bool = False, tip_first: bool = True, missing: tuple[int, ...] = (),
              probe_origin_mm=(0.0, -60.0)) -> Path:
    """One row per frame: speaker, prompt, time, then the fan-line values (``*`` missing)."""
    n = len(next(iter(contours.values())))
    lines = []
    if header:
        names = [f"R{k}\tT{k}" if polar else f"X{k}\tY{k}" for k in range(1, n + 1)]
        lines.append("\t".join(["Client Surname", "Prompt", "Time of sample in recording",
                                *names]))
    for key, p in contours.items():
        q = p[::-1] if tip_first else p
        if polar:
            d = q - np.asarray(probe_origin_mm)
            q = np.column_stack([np.hypot(d[:, 0], d[:, 1]),
                                 np.degrees(np.arctan2(d[:, 1], d[:, 0]))])
        cells = []
        for k, (a, b) in enumerate(q):
            cells += ["*", "*"] if k in missing else [f"{a:.4f}", f"{b:.4f}"]
        lines.append("\t".join(["Smith", f"word {key}", f"{int(key) * 0.01:.3f}", *cells]))
    path.write_text("\n".join(lines) + "\n")
    return path


def dlc_columns(n_parts: int, scorer: str = "DLC_resnet50_tongueMar1shuffle1_100000"):
    parts = [f"tongue{k + 1}" for k in range(n_parts)]
    return [(scorer, p, c) for p in parts for c in ("x", "y", "likelihood")]


def dlc_values(contours: dict[str, np.ndarray], mm_per_px: float, origin_px,
               low: tuple[tuple[int, int], ...] = ()) -> np.ndarray:
    """(frames, 3 * parts) x, y, likelihood; ``low`` lists (frame row, part) with p = 0.1."""
    rows = []
    for p in contours.values():
        px = to_px(p, mm_per_px, origin_px)
        rows.append(np.column_stack([px, np.full(len(px), 0.99)]).ravel())
    v = np.asarray(rows)
    for r, part in low:
        v[r, 3 * part + 2] = 0.1
    return v


def write_dlc_csv(path: Path, contours: dict[str, np.ndarray], *, mm_per_px: float = 0.2,
                  origin_px=(300.0, 200.0), low: tuple[tuple[int, int], ...] = ()) -> Path:
    n = len(next(iter(contours.values())))
    cols = dlc_columns(n)
    v = dlc_values(contours, mm_per_px, origin_px, low)
    lines = [",".join(["scorer"] + [c[0] for c in cols]),
             ",".join(["bodyparts"] + [c[1] for c in cols]),
             ",".join(["coords"] + [c[2] for c in cols])]
    for i, row in enumerate(v):
        lines.append(",".join([str(i)] + [repr(float(x)) for x in row]))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_dlc_h5(path: Path, contours: dict[str, np.ndarray], *, layout: str = "fixed",
                 mm_per_px: float = 0.2, origin_px=(300.0, 200.0),
                 low: tuple[tuple[int, int], ...] = ()) -> Path:
    """The pandas HDF5 layouts of ``df.to_hdf(path, key="df_with_missing")``."""
    import h5py

    n = len(next(iter(contours.values())))
    cols = dlc_columns(n)
    v = dlc_values(contours, mm_per_px, origin_px, low)
    with h5py.File(path, "w") as f:
        g = f.create_group("df_with_missing")
        g.attrs["pandas_type"] = "frame" if layout == "fixed" else "frame_table"
        if layout == "fixed":
            for lev in range(3):
                names = list(dict.fromkeys(c[lev] for c in cols))
                g[f"axis0_level{lev}"] = np.array([s.encode() for s in names])
                g[f"axis0_label{lev}"] = np.array([names.index(c[lev]) for c in cols])
            g["axis1"] = np.arange(len(v))
            g["block0_values"] = v
        else:
            dt = np.dtype([("index", "<i8"), ("values_block_0", "<f8", (v.shape[1],))])
            t = np.empty(len(v), dtype=dt)
            t["index"], t["values_block_0"] = np.arange(len(v)), v
            ds = g.create_dataset("table", data=t)
            ds.attrs["non_index_axes"] = np.void(pickle.dumps([(1, cols)], protocol=0))
    return path


def write_pos(path: Path, positions: np.ndarray, *, rate_hz: float = 250.0, version: int = 3,
              header: bool = True) -> Path:
    """A Carstens ``.pos``: (T, C, 3) positions mm, angles and rms made up."""
    t, c, _ = positions.shape
    values = np.zeros((t, c, 7), dtype="<f4")
    values[:, :, :3] = positions
    values[:, :, 3:5] = 10.0
    values[:, :, 5] = 2.0
    if not header:
        path.write_bytes(values.tobytes())
        return path
    rest = f"NumberOfChannels={c}\nSamplingFrequencyHz={rate_hz:g}\nCalcPosVersion=1.0\n"
    size = 15 + 9 + len(rest)
    text = f"AG50xDATA_V00{version}\n{size:08d}\n{rest}"
    path.write_bytes(text.encode("ascii") + values.tobytes())
    return path


def write_est(path: Path, times: np.ndarray, names: list[str], values: np.ndarray, *,
              binary: bool = True, big_endian: bool = False) -> Path:
    """An EST Track file: ``values`` (T, channels)."""
    head = ["EST_File Track", f"DataType {'binary' if binary else 'ascii'}",
            f"NumFrames {len(times)}", f"ByteOrder {'10' if big_endian else '01'}",
            f"NumChannels {len(names)}", "NumAuxChannels 0", "EqualSpace 1",
            "BreaksPresent true", "CommentChar ;", ""]
    head += [f"Channel_{i} {n}" for i, n in enumerate(names)]
    head.append("EST_Header_End")
    frames = np.column_stack([times, np.ones(len(times)), values])
    if binary:
        body = frames.astype(">f4" if big_endian else "<f4").tobytes()
    else:
        body = "".join(" ".join(f"{v:.6g}" for v in row) + "\n" for row in frames).encode()
    path.write_bytes(("\n".join(head) + "\n").encode() + body)
    return path


def write_hprc(path: Path, sensors: dict[str, np.ndarray], *, rate_hz: float = 100.0) -> Path:
    """An mview/HPRC ``.mat``: audio first, then (T, 6) SIGNAL per sensor (x y z + angles)."""
    import scipy.io

    entries = [("AUDIO", 44100.0, np.zeros((441, 1)))]
    for name, p in sensors.items():
        entries.append((name, rate_hz, np.column_stack([p, np.zeros((len(p), 3))])))
    rec = np.empty((1, len(entries)), dtype=[("NAME", object), ("SRATE", object),
                                             ("SIGNAL", object), ("SOURCE", object)])
    for k, (n, r, s) in enumerate(entries):
        rec[0, k] = (n, r, s, "synthetic")
    scipy.io.savemat(path, {Path(path).stem: rec})
    return path


def write_dicom(path: Path, grey: np.ndarray, spacing_mm=(0.125, 0.125)) -> Path:
    """A secondary-capture DICOM of an 8-bit grey image with ``PixelSpacing``."""
    import pydicom
    from pydicom.dataset import FileDataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, SecondaryCaptureImageStorage, generate_uid

    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = SecondaryCaptureImageStorage
    meta.MediaStorageSOPInstanceUID = generate_uid()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = FileDataset(str(path), {}, file_meta=meta, preamble=b"\0" * 128)
    ds.SOPClassUID, ds.SOPInstanceUID = meta.MediaStorageSOPClassUID, generate_uid()
    ds.Modality = "OT"
    img = np.asarray(grey, dtype=np.uint8)
    ds.Rows, ds.Columns = img.shape
    ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
    ds.BitsAllocated = ds.BitsStored = 8
    ds.HighBit, ds.PixelRepresentation = 7, 0
    ds.PixelSpacing = [float(spacing_mm[0]), float(spacing_mm[1])]
    ds.PixelData = img.tobytes()
    pydicom.dcmwrite(str(path), ds, enforce_file_format=True)
    return path


def render_curve(points_mm: np.ndarray, *, mm_per_px: float = 0.25, origin_px=(200.0, 120.0),
                 shape=(240, 320), width_px: float = 2.5) -> np.ndarray:
    """An 8-bit grey image of a dark polyline on white (anti-aliased by distance)."""
    from scipy import ndimage

    px = to_px(np.asarray(points_mm, dtype=float), mm_per_px, origin_px)
    dense = []
    for a, b in zip(px[:-1], px[1:], strict=True):
        k = max(int(np.ceil(np.hypot(*(b - a)) * 4)), 1)
        dense.append(a + np.linspace(0, 1, k, endpoint=False)[:, None] * (b - a))
    dense = np.concatenate([*dense, px[-1:]])
    ink = np.zeros(shape, dtype=bool)
    r, c = np.round(dense[:, 1]).astype(int), np.round(dense[:, 0]).astype(int)
    ok = (r >= 0) & (r < shape[0]) & (c >= 0) & (c < shape[1])
    ink[r[ok], c[ok]] = True
    dist = ndimage.distance_transform_edt(~ink)
    alpha = np.clip(width_px / 2 + 0.5 - dist, 0.0, 1.0)
    return np.round(255 * (1 - alpha)).astype(np.uint8)
