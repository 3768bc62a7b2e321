"""Phoneme presets: vowel shapes fitted from the figure-4 vowel images, and the speaker.

``jtongue presets build`` (package ``fitting``) writes ``vowels.json`` -- one entry per vowel
with its :class:`~jtongue.ShapeParams` fitted on its own and the two-sided RMS of the fit --
and ``speaker.json``: the seven vowels fitted jointly as one :class:`~jtongue.speaker.Speaker`
(one anatomy, one volume) with the consonants of
:data:`jtongue.speaker.CONSONANT_PLACES` derived by contact.  :func:`load` reads the vowels
from ``vowels.json`` (the speech pipeline's targets) and the consonants from the speaker.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from typing import Any

from .._errors import InputError
from ..model import ShapeParams

#: The seven vowels of the paper's figure 4, in its order: ARPAbet -> (IPA, key word).
VOWELS: dict[str, tuple[str, str]] = {
    "IY": ("i", "heed"),
    "IH": ("ɪ", "hid"),
    "EH": ("ɛ", "head"),
    "AE": ("æ", "had"),
    "AA": ("ɑ", "father"),
    "UH": ("ʊ", "good"),
    "UW": ("u", "food"),
}

PRESET_FILE = "vowels.json"
SPEAKER_FILE = "speaker.json"


def _read(file: str) -> str:
    try:
        return resources.files(__package__).joinpath(file).read_text()
    except FileNotFoundError as exc:  # pragma: no cover - the file ships with the package
        raise InputError(f"preset file {file} is missing; run `jtongue presets build`") from exc


@lru_cache(maxsize=1)
def _document() -> dict[str, Any]:
    return json.loads(_read(PRESET_FILE))


@lru_cache(maxsize=1)
def speaker():
    """The figure-4 speaker (:class:`~jtongue.speaker.Speaker`): the seven vowels fitted
    jointly, the consonants by contact, and its ``rest`` pose."""
    from ..speaker import Speaker

    return Speaker.from_json(_read(SPEAKER_FILE))


def reload() -> None:
    """Forget the cached preset files (after ``jtongue presets build`` rewrote them)."""
    _document.cache_clear()
    speaker.cache_clear()


def names() -> list[str]:
    """Names of the vowel presets (ARPAbet, figure-4 order); the consonant presets are
    :func:`consonants` (both load with :func:`load`)."""
    return list(_document()["presets"].keys())


def consonants() -> list[str]:
    """The consonant presets (ARPAbet): the speaker's constrictions."""
    from ..speaker import CONSONANT_PLACES

    sp = speaker()
    return [k for k in CONSONANT_PLACES if k in sp]


def info(name: str) -> dict[str, Any]:
    """The whole entry of a preset: params, rms_mm, ipa, word, ..."""
    presets = _document()["presets"]
    key = name.upper()
    if key not in presets and key in consonants():
        from ..speaker import CONSONANT_PLACES

        place, gap = CONSONANT_PLACES[key]
        return {"params": speaker().params(key).to_dict(), "place": place, "gap_mm": gap,
                "ipa": None, "word": None, "rms_mm": None, "source": "speaker.json"}
    if key not in presets:
        # accept IPA symbols too
        by_ipa = {v.get("ipa"): k for k, v in presets.items()}
        if name in by_ipa:
            key = by_ipa[name]
        else:
            raise InputError(f"unknown preset {name!r}; available: {', '.join(presets)}")
    return presets[key]


def load(name: str) -> ShapeParams:
    """The :class:`ShapeParams` of preset ``name`` (ARPAbet such as ``"IY"``, or IPA ``"i"``)."""
    return ShapeParams.from_dict(info(name)["params"])
