"""Electromagnetic articulography (EMA): sensors are points in time, not contours.

* **Carstens AG500 / AG501** ``.pos`` (versions 1-3): an ASCII header -- ``AG50xDATA_V00n``,
  the header length in bytes as 8 digits (the whole header, these lines included),
  ``NumberOfChannels=C``, ``SamplingFrequencyHz=F`` and more ``key=value`` lines -- then
  float32 little-endian samples, per sample and channel ``x y z phi theta rms extra`` (mm,
  degrees).  The older AG500 files without a header (12 channels at 200 Hz, the same 7
  values) are read when they end in ``.pos`` or with ``format="carstens-pos"``.  Channels are
  named ``ch1`` .. ``chC`` (the file has no names).
* **EST Track** ``.ema`` (Edinburgh Speech Tools; mngu0, MOCHA-TIMIT): the header
  ``EST_File Track``, ``DataType binary|ascii``, ``ByteOrder 01|10`` (little / big endian),
  ``NumFrames``, ``NumChannels``, ``Channel_<i> <name>`` ..., ``EST_Header_End``; then per
  frame its time (s), a break flag and the channels (float32).  Position channels are the
  ones named ``<sensor>_[p]x|y|z`` (``T1_px``, ``ui_x``); orientation and other channels are
  left out.  A 2-D recording (MOCHA: ``x`` and ``y`` only) gets ``z = 0``.
* **Haskins HPRC** ``.mat`` (mview): a struct array with ``NAME``, ``SRATE`` and ``SIGNAL``
  per channel; the audio (one column) is left out and the first three columns of every
  sensor's ``SIGNAL`` are its position (mm).

Positions keep the file's own axes (each system has its own; mngu0's midsagittal plane is
``y``/``z``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jtongue import InputError

from ._common import read_bytes

POS_MAGIC = b"AG50xDATA_V00"
EST_MAGIC = b"EST_File Track"
MAT_MAGIC = b"MATLAB 5.0 MAT-file"
#: Values per channel and sample in a Carstens .pos file.
POS_VALUES = 7
#: The headerless AG500 layout.
AG500_CHANNELS, AG500_RATE_HZ = 12, 200.0


@dataclass(frozen=True)
class SensorRecording:
    """An EMA recording: sensor positions over time.

    Attributes
    ----------
    times_s : (T,) array
        Sample times, s.
    names : tuple of str
        Channel (sensor) names from the file, else ``"ch1"`` .. ``"chC"``.
    positions_mm : (T, C, 3) array
        Sensor positions, mm, in the file's own axes (NaN where the file marks a sample
        missing).
    sample_rate_hz : float
    source : str
        The file read.
    format : str
        The format name (see :data:`fitting.readers.FORMATS`).
    """

    times_s: np.ndarray
    names: tuple[str, ...]
    positions_mm: np.ndarray
    sample_rate_hz: float
    source: str
    format: str

    def sensor(self, name: str) -> np.ndarray:
        """The (T, 3) positions of one channel, by name."""
        if name not in self.names:
            raise InputError(f"{self.source}: no channel {name!r}; channels: "
                             f"{', '.join(self.names)}")
        return self.positions_mm[:, self.names.index(name)]


def _rate(path: Path, value, field: str) -> float:
    try:
        rate = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{path}: {field} is {value!r}, not a number") from None
    if not (np.isfinite(rate) and 0 < rate <= 1e6):
        raise InputError(f"{path}: {field} is {value!r}; expected a rate in Hz > 0")
    return rate


def read_pos(path: Path, data: bytes | None = None) -> SensorRecording:
    """Read a Carstens AG500/AG501 ``.pos`` file (see the module docstring)."""
    data = read_bytes(path) if data is None else data
    if data.startswith(POS_MAGIC):
        lines = data[:4096].split(b"\n")
        version = lines[0].strip().decode("ascii", "replace")
        if not re.fullmatch(r"AG50xDATA_V00[123]", version):
            raise InputError(f"{path}: unknown Carstens version line {version!r} "
                             "(expected AG50xDATA_V001..V003)")
        if len(lines) < 3 or not re.fullmatch(rb"\d{1,8}", lines[1].strip()):
            raise InputError(f"{path}, line 2: expected the header length (8 digits)")
        header_len = int(lines[1])
        if not 24 <= header_len <= len(data):
            raise InputError(f"{path}, line 2: header length {header_len} does not fit the "
                             f"file ({len(data)} bytes)")
        header = data[:header_len].decode("latin-1")
        fields = dict(m.groups() for m in re.finditer(r"^\s*(\w+)\s*=\s*(\S*)", header, re.M))
        for key in ("NumberOfChannels", "SamplingFrequencyHz"):
            if key not in fields:
                raise InputError(f"{path}: the header has no {key}=")
        try:
            channels = int(fields["NumberOfChannels"])
        except ValueError:
            channels = 0
        if not 1 <= channels <= 64:
            raise InputError(f"{path}: NumberOfChannels={fields['NumberOfChannels']!r}; "
                             "expected 1-64")
        rate = _rate(path, fields["SamplingFrequencyHz"], "SamplingFrequencyHz")
        body = data[header_len:]
    else:
        channels, rate, body = AG500_CHANNELS, AG500_RATE_HZ, data
    frame = channels * POS_VALUES * 4
    if len(body) == 0:
        raise InputError(f"{path}: no samples after the header")
    if len(body) % frame:
        raise InputError(f"{path}: {len(body)} data bytes are not whole samples of {channels} "
                         f"channels x {POS_VALUES} float32 values (truncated file?)")
    values = np.frombuffer(body, dtype="<f4").reshape(-1, channels, POS_VALUES)
    pos = values[:, :, :3].astype(np.float64)
    _check_positions(path, pos)
    t = np.arange(len(pos)) / rate
    return SensorRecording(t, tuple(f"ch{i + 1}" for i in range(channels)), pos, rate,
                           str(path), "carstens-pos")


def _check_positions(path: Path, pos: np.ndarray) -> None:
    """Refuse infinite or absurd positions (a wrong layout reads as huge numbers)."""
    finite = pos[np.isfinite(pos)]
    if np.isinf(pos).any():
        raise InputError(f"{path}: infinite sensor positions (wrong format or damaged file?)")
    if finite.size and np.abs(finite).max() > 1e5:
        raise InputError(f"{path}: sensor positions of {np.abs(finite).max():.3g} mm "
                         "(wrong format, byte order or units?)")


_POS_CHANNEL = re.compile(r"^(?P<sensor>.+?)_p?(?P<axis>[xyz])$", re.I)


def read_est(path: Path, data: bytes | None = None) -> SensorRecording:
    """Read an EST Track ``.ema`` file (see the module docstring)."""
    data = read_bytes(path) if data is None else data
    if not data.startswith(EST_MAGIC):
        raise InputError(f"{path}: an EST Track file starts with 'EST_File Track'")
    end = data.find(b"EST_Header_End")
    if end < 0:
        raise InputError(f"{path}: no EST_Header_End line")
    nl = data.find(b"\n", end)
    body = data[nl + 1:] if nl >= 0 else b""
    header = data[:end].decode("latin-1").splitlines()[1:]
    info: dict[str, str] = {}
    names: dict[int, str] = {}
    for line in header:
        parts = line.split(None, 1)
        if not parts:
            continue
        key, value = parts[0], parts[1].strip() if len(parts) > 1 else ""
        m = re.fullmatch(r"Channel_(\d+)", key)
        if m:
            names[int(m.group(1))] = value
        else:
            info[key] = value
    try:
        n_frames, n_ch = int(info["NumFrames"]), int(info["NumChannels"])
    except KeyError as exc:
        raise InputError(f"{path}: the header has no {exc.args[0]}") from None
    except ValueError:
        raise InputError(f"{path}: NumFrames {info.get('NumFrames')!r} / NumChannels "
                         f"{info.get('NumChannels')!r} are not whole numbers") from None
    if not (0 < n_frames <= 10**8 and 0 < n_ch <= 10**4):
        raise InputError(f"{path}: NumFrames={n_frames}, NumChannels={n_ch} out of range")
    width = n_ch + 2  # time, break flag, channels
    kind = info.get("DataType", "ascii").lower()
    if kind == "binary":
        order = info.get("ByteOrder", "10").lower()
        if order in ("01", "lsb", "littleendian"):
            dtype = "<f4"
        elif order in ("10", "msb", "bigendian"):
            dtype = ">f4"
        else:
            raise InputError(f"{path}: ByteOrder {order!r}; expected 01 or 10")
        need = n_frames * width * 4
        if len(body) < need:
            raise InputError(f"{path}: {len(body)} data bytes for {n_frames} frames of "
                             f"{n_ch} channels (need {need}; truncated file?)")
        values = np.frombuffer(body[:need], dtype=dtype).astype(np.float64)
        values = values.reshape(n_frames, width)
    elif kind == "ascii":
        from ._common import decode_text

        text = decode_text(path, body)
        rows = [line for line in text.splitlines() if line.strip()]
        try:
            values = np.asarray([[float(v) for v in line.split()] for line in rows[:n_frames]],
                                dtype=float) if rows else np.zeros((0, width))
        except ValueError:
            bad = next(i for i, line in enumerate(rows[:n_frames])
                       if not all(_is_float(v) for v in line.split()))
            raise InputError(f"{path}, data line {bad + 1}: not all numbers") from None
        if values.ndim != 2 or values.shape != (n_frames, width):
            raise InputError(f"{path}: expected {n_frames} frames of {width} values (time, "
                             f"break, {n_ch} channels), got {len(rows)} lines")
    else:
        raise InputError(f"{path}: DataType {kind!r}; expected binary or ascii")
    times = values[:, 0]
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) < 0):
        raise InputError(f"{path}: frame times are not finite and increasing")
    channel_names = [names.get(i, f"ch{i + 1}") for i in range(n_ch)]
    sensors: dict[str, dict[str, int]] = {}
    for i, name in enumerate(channel_names):
        m = _POS_CHANNEL.match(name)
        if m:
            sensors.setdefault(m.group("sensor"), {})[m.group("axis").lower()] = i
    if not sensors:
        if n_ch % 3:
            raise InputError(f"{path}: no position channels (<sensor>_x/_y/_z or _px/_py/_pz) "
                             f"among {channel_names}")
        sensors = {f"ch{k + 1}": {"x": 3 * k, "y": 3 * k + 1, "z": 3 * k + 2}
                   for k in range(n_ch // 3)}
    pos = np.zeros((n_frames, len(sensors), 3))
    for k, axes in enumerate(sensors.values()):
        for a, axis in enumerate("xyz"):
            if axis in axes:
                pos[:, k, a] = values[:, 2 + axes[axis]]
    _check_positions(path, pos)
    step = (times[-1] - times[0]) / (n_frames - 1) if n_frames > 1 else 0.0
    if "EqualSpace" in info and n_frames > 1 and not step > 0:
        raise InputError(f"{path}: frame times do not advance")
    rate = float(1.0 / step) if step > 0 else float("nan")
    return SensorRecording(times.copy(), tuple(sensors), pos, rate, str(path), "est-ema")


def _is_float(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def read_hprc(path: Path) -> SensorRecording:
    """Read a Haskins HPRC ``.mat`` file (see the module docstring)."""
    import scipy.io

    head = read_bytes(path)[:128]
    if head.startswith(b"MATLAB 7.3"):
        raise InputError(f"{path}: a MATLAB v7.3 (HDF5) file; save it with -v7 (scipy reads "
                         "v4-v7 .mat files)")
    try:
        doc = scipy.io.loadmat(str(path), squeeze_me=True, struct_as_record=True)
    except Exception as exc:  # scipy raises many types for damaged files
        raise InputError(f"{path}: not a readable .mat file ({type(exc).__name__}: "
                         f"{exc})") from None
    struct = None
    for key, value in doc.items():
        if key.startswith("__"):
            continue
        arr = np.atleast_1d(value)
        if arr.dtype.names and {"NAME", "SRATE", "SIGNAL"} <= set(arr.dtype.names):
            struct = arr
            break
    if struct is None:
        raise InputError(f"{path}: no struct array with NAME, SRATE and SIGNAL fields (the "
                         "HPRC/mview layout)")
    names, signals, rates = [], [], []
    for k, entry in enumerate(struct.ravel()):
        name = str(entry["NAME"]) if np.size(entry["NAME"]) else f"ch{k + 1}"
        try:
            sig = np.asarray(entry["SIGNAL"], dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{path}: SIGNAL of {name} is not numeric") from None
        if sig.ndim != 2 or sig.shape[1] < 3:
            continue  # the audio channel (or another 1-D signal)
        names.append(name)
        signals.append(sig[:, :3])
        rates.append(_rate(path, entry["SRATE"], f"SRATE of {name}"))
    if not signals:
        raise InputError(f"{path}: no sensor with a (T, >=3) SIGNAL")
    if len(set(rates)) > 1 or len({len(s) for s in signals}) > 1:
        raise InputError(f"{path}: sensors differ in SRATE or length "
                         f"({dict(zip(names, rates, strict=True))})")
    pos = np.stack(signals, axis=1)
    _check_positions(path, pos)
    rate = rates[0]
    return SensorRecording(np.arange(len(pos)) / rate, tuple(names), pos, rate, str(path),
                           "hprc-mat")
