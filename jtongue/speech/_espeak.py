"""Text -> timed phonemes and audio through the libespeak-ng C library (``ctypes``).

espeak-ng is initialised with ``espeakINITIALIZE_PHONEME_EVENTS | espeakINITIALIZE_PHONEME_IPA``
and synthesises synchronously; its callback receives the audio samples and one
``espeakEVENT_PHONEME`` per phoneme with the phoneme's IPA and its position in the audio.  A
phoneme lasts until the next event; the last one until ``espeakEVENT_END``.  The stress of each
vowel comes from ``espeak_TextToPhonemes`` (IPA with stress marks), aligned to the events.

The library is optional: :func:`available` says whether it can be loaded; the system package is
``espeak-ng`` (Debian/Ubuntu: ``apt-get install espeak-ng``).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import difflib
import threading
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .._errors import InputError

# speak_lib.h constants (espeak-ng 1.49+; the ABI is stable across 1.5x).
AUDIO_OUTPUT_SYNCHRONOUS = 2
POS_CHARACTER = 1
ESPEAK_CHARS_UTF8 = 1
ESPEAK_INITIALIZE_PHONEME_EVENTS = 0x0001
ESPEAK_INITIALIZE_PHONEME_IPA = 0x0002
ESPEAK_INITIALIZE_DONT_EXIT = 0x8000
ESPEAK_RATE = 1
EVENT_LIST_TERMINATED = 0
EVENT_END = 5
EVENT_PHONEME = 7
#: espeak-ng's default speaking rate, words per minute, and its accepted range.
DEFAULT_WPM = 175
WPM_RANGE = (80, 450)

_LIBRARY_NAMES = ("espeak-ng", "libespeak-ng.so.1", "espeak")


class _EventId(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p),
                ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    _fields_ = [
        ("type", ctypes.c_int),
        ("unique_identifier", ctypes.c_uint),
        ("text_position", ctypes.c_int),
        ("length", ctypes.c_int),
        ("audio_position", ctypes.c_int),
        ("sample", ctypes.c_int),
        ("user_data", ctypes.c_void_p),
        ("id", _EventId),
    ]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int,
                             ctypes.POINTER(_Event))
_LOCK = threading.Lock()


@dataclass(frozen=True)
class PhonemeEvent:
    """One espeak-ng phoneme event: IPA string (empty for a pause) and start in s."""

    ipa: str
    time: float
    stress: int = 0


@dataclass(frozen=True)
class EspeakResult:
    """Events, end time (s) and audio of one synthesis."""

    events: tuple[PhonemeEvent, ...]
    end: float
    audio: np.ndarray
    sample_rate: int


@lru_cache(maxsize=1)
def _library():
    """The loaded library and its sample rate, or ``None`` when it cannot be loaded."""
    path = None
    for name in _LIBRARY_NAMES:
        path = ctypes.util.find_library(name)
        if path:
            break
    if path is None:
        return None
    try:
        lib = ctypes.CDLL(path)
    except OSError:
        return None
    lib.espeak_Initialize.restype = ctypes.c_int
    lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
    lib.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
    lib.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
    lib.espeak_SetSynthCallback.argtypes = [_CALLBACK]
    lib.espeak_Synth.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int,
                                 ctypes.c_uint, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p]
    lib.espeak_TextToPhonemes.restype = ctypes.c_char_p
    lib.espeak_TextToPhonemes.argtypes = [ctypes.POINTER(ctypes.c_char_p), ctypes.c_int,
                                          ctypes.c_int]
    options = (ESPEAK_INITIALIZE_PHONEME_EVENTS | ESPEAK_INITIALIZE_PHONEME_IPA
               | ESPEAK_INITIALIZE_DONT_EXIT)
    rate = lib.espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, None, options)
    if rate <= 0:
        return None
    return lib, int(rate)


def available() -> bool:
    """True when libespeak-ng can be loaded and initialised."""
    return _library() is not None


def synthesize(text: str, *, voice: str = "en-us", rate: float = 1.0) -> EspeakResult:
    """Synthesise ``text``; return the phoneme events and the audio.

    Parameters
    ----------
    text : str
        Non-empty text.
    voice : str
        espeak-ng voice name (``espeak-ng --voices`` lists them).
    rate : float
        Speaking rate relative to espeak-ng's default of 175 words per minute; espeak-ng
        accepts 80-450 wpm, i.e. ``rate`` in about 0.46-2.57.

    Raises
    ------
    InputError
        When the library is missing, the voice is unknown or ``rate`` is out of range.
    """
    loaded = _library()
    if loaded is None:
        raise InputError("libespeak-ng is not installed (apt-get install espeak-ng)")
    lib, sample_rate = loaded
    wpm = round(DEFAULT_WPM * rate)
    if not WPM_RANGE[0] <= wpm <= WPM_RANGE[1]:
        lo, hi = (w / DEFAULT_WPM for w in WPM_RANGE)
        raise InputError(f"rate {rate} is outside espeak-ng's range {lo:.2f}-{hi:.2f} "
                         f"({WPM_RANGE[0]}-{WPM_RANGE[1]} words per minute)")
    events: list[tuple[str, int]] = []
    chunks: list[np.ndarray] = []
    end_sample = [0]

    def callback(wav, numsamples, event_ptr):
        if numsamples > 0 and wav:
            chunks.append(np.ctypeslib.as_array(wav, shape=(numsamples,)).copy())
        i = 0
        while event_ptr[i].type != EVENT_LIST_TERMINATED:
            ev = event_ptr[i]
            if ev.type == EVENT_PHONEME:
                raw = bytes(ev.id.string).split(b"\0", 1)[0]
                events.append((raw.decode("utf-8", "replace"), int(ev.sample)))
            elif ev.type == EVENT_END:
                end_sample[0] = max(end_sample[0], int(ev.sample))
            i += 1
        return 0

    c_callback = _CALLBACK(callback)  # keep a reference for the duration of the call
    data = text.encode("utf-8")
    with _LOCK:
        if lib.espeak_SetVoiceByName(voice.encode()) != 0:
            raise InputError(f"espeak-ng has no voice {voice!r} (see `espeak-ng --voices`)")
        lib.espeak_SetParameter(ESPEAK_RATE, wpm, 0)
        lib.espeak_SetSynthCallback(c_callback)
        buf = ctypes.create_string_buffer(data)
        status = lib.espeak_Synth(buf, len(data) + 1, 0, POS_CHARACTER, 0, ESPEAK_CHARS_UTF8,
                                  None, None)
        lib.espeak_Synchronize()
        stressed = _stressed_tokens(lib, data)
    if status != 0:
        raise InputError(f"espeak-ng could not synthesise the text (error {status})")
    audio = np.concatenate(chunks) if chunks else np.zeros(0, dtype=np.int16)
    end = max(end_sample[0], audio.size, events[-1][1] if events else 0) / sample_rate
    stresses = _align_stress([ipa for ipa, _ in events], stressed)
    timed = tuple(PhonemeEvent(ipa, sample / sample_rate, s)
                  for (ipa, sample), s in zip(events, stresses, strict=True))
    return EspeakResult(timed, end, audio.astype(np.int16), sample_rate)


def _stressed_tokens(lib, data: bytes) -> list[str]:
    """IPA phoneme tokens of the text with stress marks (``espeak_TextToPhonemes``)."""
    separator = ord("|") << 8
    mode = 0x02 | separator  # bit 1: IPA; bits 8-23: the separator between phonemes
    buf = ctypes.create_string_buffer(data)
    ptr = ctypes.c_char_p(ctypes.addressof(buf))
    tokens: list[str] = []
    for _ in range(10_000):  # one clause per call; bounded in case the pointer stalls
        if not ptr.value:
            break
        out = lib.espeak_TextToPhonemes(ctypes.byref(ptr), ESPEAK_CHARS_UTF8, mode)
        if out is None:
            break
        for word in out.decode("utf-8", "replace").split():
            tokens.extend(t for t in word.split("|") if t)
    return tokens


def _align_stress(event_ipa: list[str], stressed: list[str]) -> list[int]:
    """Stress per event, copied from the matching stress-marked token (0 when unmatched)."""
    plain = [t.replace("ˈ", "").replace("ˌ", "") for t in stressed]
    out = [0] * len(event_ipa)
    matcher = difflib.SequenceMatcher(a=event_ipa, b=plain, autojunk=False)
    for block in matcher.get_matching_blocks():
        for k in range(block.size):
            token = stressed[block.b + k]
            out[block.a + k] = 1 if "ˈ" in token else 2 if "ˌ" in token else 0
    return out
