"""A speaker's own recording as the video's sound: read a WAV, check it, fit it to the video.

The animation of a recording is timed by a phoneme file aligned to it (a Praat TextGrid, a
``phoneme,start,end`` table, an MBROLA ``.pho``), so the recording and the animation have the
same length up to the aligner's rounding.  :func:`check_recording` refuses a recording whose
length differs from the animation's by more than :func:`audio_tolerance` (it is then another
take, or the timing file of another recording); :meth:`Recording.fitted` pads the tail with
silence or trims it to the video's exact length, so the sound never outlasts the pictures.

The file is read with :func:`scipy.io.wavfile.read`: integer PCM of 8 to 64 bits, 32- and
64-bit float, and ``WAVE_FORMAT_EXTENSIBLE`` headers (which the standard library's
:mod:`wave` reads only from Python 3.12, and never for float).  Compressed WAVs (ADPCM,
mu-law) are refused.
"""

from __future__ import annotations

import io
import os
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._errors import InputError

#: A recording may differ from the animation by ``max(AUDIO_TOLERANCE_S, AUDIO_TOLERANCE_FRACTION
#: * duration)``: 0.1 s covers an aligner's boundary rounding and a frame or two of a short
#: utterance, 2 % the silence a long recording keeps after its last labelled phone.
AUDIO_TOLERANCE_S = 0.1
AUDIO_TOLERANCE_FRACTION = 0.02
#: Most channels a recording may have: the video's AAC encoder takes up to 7.1.
AUDIO_MAX_CHANNELS = 8


def audio_tolerance(duration: float) -> float:
    """Largest accepted difference (s) between a recording and an animation of ``duration`` s."""
    return max(AUDIO_TOLERANCE_S, AUDIO_TOLERANCE_FRACTION * float(duration))


@dataclass(frozen=True)
class Recording:
    """The samples of a WAV file.

    Attributes
    ----------
    path : Path
        The file read.
    rate : int
        Samples per second.
    samples : (N,) or (N, channels) array
        As stored: ``uint8``, ``int16``, ``int32`` (24- and 32-bit PCM), ``int64``, ``float32``
        or ``float64``.
    """

    path: Path
    rate: int
    samples: np.ndarray

    @property
    def n_samples(self) -> int:
        return int(self.samples.shape[0])

    @property
    def channels(self) -> int:
        return 1 if self.samples.ndim == 1 else int(self.samples.shape[1])

    @property
    def duration(self) -> float:
        """Length, s."""
        return self.n_samples / self.rate

    def fitted(self, seconds: float) -> bytes:
        """The recording as WAV bytes of exactly ``round(seconds * rate)`` samples.

        A shorter recording gets silence at its end, a longer one loses its tail; the start,
        which the timing file is aligned to, never moves.
        """
        if not (np.isfinite(seconds) and seconds > 0):
            raise InputError(f"audio length must be > 0 s, got {seconds!r}")
        n = max(1, round(float(seconds) * self.rate))
        data = self.samples[:n]
        if data.shape[0] < n:
            # 8-bit PCM is unsigned, its silence is 128; every other format's is 0
            silence = 128 if data.dtype == np.uint8 else 0
            pad = np.full((n - data.shape[0],) + data.shape[1:], silence, dtype=data.dtype)
            data = np.concatenate([data, pad])
        from scipy.io import wavfile

        buf = io.BytesIO()
        wavfile.write(buf, self.rate, np.ascontiguousarray(data))
        return buf.getvalue()


def read_recording(path: str | os.PathLike) -> Recording:
    """Read a WAV recording (PCM or float, mono or more channels).

    Raises
    ------
    InputError
        Naming the file: it does not exist, cannot be read, is not a WAV file, is compressed,
        holds no samples or has more than :data:`AUDIO_MAX_CHANNELS` channels.
    """
    from scipy.io import wavfile

    path = Path(path)
    if not path.exists():
        raise InputError(f"audio file {path} does not exist")
    if path.is_dir():
        raise InputError(f"audio file {path} is a folder, not a WAV file")
    try:
        with warnings.catch_warnings():
            # scipy warns about chunks it skips (LIST, cue, ...), which carry no sound
            warnings.simplefilter("ignore", wavfile.WavFileWarning)
            rate, samples = wavfile.read(path)
    except OSError as exc:
        raise InputError(f"cannot read audio file {path}: {exc.strerror or exc}") from None
    except (ValueError, EOFError, struct.error) as exc:
        raise InputError(f"audio file {path} is not a PCM or float WAV file ({exc})") from None
    samples = np.asarray(samples)
    if rate <= 0:
        raise InputError(f"audio file {path} has a sample rate of {rate} Hz")
    if samples.ndim not in (1, 2) or samples.shape[0] == 0 or samples.size == 0:
        raise InputError(f"audio file {path} holds no samples")
    channels = 1 if samples.ndim == 1 else samples.shape[1]
    if channels > AUDIO_MAX_CHANNELS:
        raise InputError(f"audio file {path} has {channels} channels; the video's AAC sound "
                         f"takes at most {AUDIO_MAX_CHANNELS}")
    return Recording(path=path, rate=int(rate), samples=samples)


def check_recording(recording: Recording, duration: float) -> None:
    """Refuse a recording whose length differs from the animation's ``duration`` (s).

    Raises
    ------
    InputError
        Naming the file and both lengths, when they differ by more than
        :func:`audio_tolerance` of ``duration``.
    """
    tol = audio_tolerance(duration)
    diff = recording.duration - float(duration)
    if abs(diff) > tol:
        raise InputError(f"audio file {recording.path} lasts {recording.duration:.3f} s but "
                         f"the animation {float(duration):.3f} s (they may differ by "
                         f"{tol:.3f} s at most); the timing must come from this recording")
