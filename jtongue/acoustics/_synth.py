"""The tongue's own voice: a glottal source through the tract's transfer function.

The source is a train of Rosenberg (1971) glottal flow pulses ("Effect of glottal pulse shape
on the quality of natural vowels", JASA 49, 583): in each period ``T0`` the flow rises as
``(1 - cos(pi t / Tp)) / 2`` for ``Tp = 0.40 T0``, falls as ``cos(pi (t - Tp) / (2 Tn))`` for
``Tn = 0.16 T0`` and is zero in the closed phase.  It is filtered by the tract's
volume-velocity transfer function :func:`~jtongue.acoustics.transfer_function` and by the lip
radiation's differentiation (the radiated pressure is proportional to ``j w U_lips``), in the
frequency domain.

:func:`synthesize` makes a steady vowel of one area function; :func:`synthesize_frames` makes
time-varying speech from one area function per frame (an animation's): each frame's filter is
applied to the source by overlap-add with Hann windows two frames long.
"""

from __future__ import annotations

import numpy as np

from .._errors import InputError, check_positive
from ._tube import MAEDA, TubeConstants, transfer_function

#: Open and closing phases of the Rosenberg pulse, fractions of the period.
ROSENBERG_OPEN = 0.40
ROSENBERG_CLOSE = 0.16
#: Default sample rate, Hz.
SAMPLE_RATE = 16000


def rosenberg(n_samples: int, f0_hz, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """Glottal flow (0-1) of ``n_samples`` samples: Rosenberg pulses at ``f0_hz`` (a number or
    an (n_samples,) contour)."""
    f0 = np.broadcast_to(np.asarray(f0_hz, dtype=float), (n_samples,))
    if not (np.all(np.isfinite(f0)) and np.all(f0 > 0)):
        raise InputError("f0_hz must be positive frequencies")
    phase = np.cumsum(f0) / sample_rate
    t = phase - np.floor(phase)  # position in the period, 0-1
    tp, tn = ROSENBERG_OPEN, ROSENBERG_CLOSE
    rise = 0.5 * (1 - np.cos(np.pi * t / tp))
    fall = np.cos(np.pi * (t - tp) / (2 * tn))
    return np.where(t < tp, rise, np.where(t < tp + tn, fall, 0.0))


def _filter_response(area_mm2, length_mm, n_fft: int, sample_rate: int,
                     constants: TubeConstants) -> np.ndarray:
    """Tract transfer function times the radiation's j w on the rfft bins (DC set to 0)."""
    f = np.fft.rfftfreq(n_fft, 1.0 / sample_rate)
    f1 = np.maximum(f, f[1])
    H = np.asarray(transfer_function(area_mm2, length_mm, f1, constants=constants))
    R = 1j * 2 * np.pi * f1 / sample_rate  # the lip radiation differentiates
    out = H * R
    out[0] = 0.0
    return out


def _normalise(x: np.ndarray, peak: float = 0.9) -> np.ndarray:
    m = float(np.max(np.abs(x)))
    return (x * (peak / m) if m > 0 else x).astype(np.float32)


def synthesize(area_mm2, length_mm, *, duration_s: float = 0.6, f0_hz: float = 120.0,
               sample_rate: int = SAMPLE_RATE,
               constants: TubeConstants = MAEDA) -> np.ndarray:
    """A steady vowel: Rosenberg pulses through one area function.

    Parameters
    ----------
    area_mm2, length_mm : (N,) arrays
        The tract, glottis -> lips (e.g. :func:`~jtongue.acoustics.area_function`'s).
    duration_s, f0_hz : float
        Length of the sound and its pitch (a 10 % fall over the duration, and 25 ms fades).
    sample_rate : int
    constants : TubeConstants

    Returns
    -------
    (duration_s * sample_rate,) float32 array, peak 0.9
    """
    check_positive("duration_s", duration_s)
    check_positive("f0_hz", f0_hz)
    n = int(round(duration_s * sample_rate))
    f0 = f0_hz * np.linspace(1.0, 0.9, n)
    src = rosenberg(n, f0, sample_rate)
    n_fft = 1 << int(np.ceil(np.log2(n + 1024)))
    y = np.fft.irfft(np.fft.rfft(src, n_fft) * _filter_response(area_mm2, length_mm, n_fft,
                                                                 sample_rate, constants), n_fft)
    y = y[:n]
    fade = min(int(0.025 * sample_rate), n // 4)
    if fade > 0:
        ramp = np.linspace(0.0, 1.0, fade)
        y[:fade] *= ramp
        y[-fade:] *= ramp[::-1]
    return _normalise(y)


def synthesize_frames(area_mm2, length_mm, fps: float, *, f0_hz: float = 120.0,
                      sample_rate: int = SAMPLE_RATE, voiced=None,
                      constants: TubeConstants = MAEDA) -> np.ndarray:
    """Time-varying speech from one area function per frame.

    Parameters
    ----------
    area_mm2, length_mm : (T, N) arrays
        Frame ``t``'s tract, glottis -> lips.
    fps : float
        Frames per second.
    f0_hz : float
        Mean pitch (it falls 10 % over the sound).
    voiced : (T,) bool array, optional
        Frames with voicing (default all); silent frames are muted smoothly.
    sample_rate : int
    constants : TubeConstants

    Returns
    -------
    (T * sample_rate / fps,) float32 array, peak 0.9
    """
    A = np.asarray(area_mm2, dtype=float)
    L = np.asarray(length_mm, dtype=float)
    if A.ndim != 2 or A.shape != L.shape or A.shape[0] < 1:
        raise InputError(f"area_mm2 and length_mm must be (frames, sections) arrays of one "
                         f"shape, got {A.shape} and {L.shape}")
    check_positive("fps", fps)
    T = A.shape[0]
    hop = sample_rate / fps
    n = int(round(T * hop))
    f0 = f0_hz * np.linspace(1.0, 0.9, n)
    src = rosenberg(n, f0, sample_rate)
    gain = np.ones(T) if voiced is None else np.asarray(voiced, dtype=float).reshape(T)
    win_len = int(round(2 * hop))
    n_fft = 1 << int(np.ceil(np.log2(2 * win_len)))
    window = np.hanning(win_len + 2)[1:-1]
    out = np.zeros(n + n_fft)
    norm = np.zeros(n + n_fft)
    for t in range(T):
        start = int(round((t - 0.5) * hop))
        lo, hi = max(start, 0), min(start + win_len, n)
        if hi <= lo:
            continue
        seg = np.zeros(win_len)
        seg[lo - start:hi - start] = src[lo:hi]
        seg *= window * gain[t]
        y = np.fft.irfft(np.fft.rfft(seg, n_fft) * _filter_response(A[t], L[t], n_fft,
                                                                    sample_rate, constants),
                         n_fft)
        a = max(start, 0)
        out[a:a + n_fft - (a - start)] += y[a - start:]
        norm[lo:hi] += window[lo - start:hi - start]
    y = out[:n] / np.maximum(norm[:n], 1e-3)
    return _normalise(y)
