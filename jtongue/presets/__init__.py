"""Phoneme presets: vowel shapes fitted from the figure-4 vowel images.

``vowels.json`` is written by ``jtongue presets build`` (package ``fitting``): one entry per
vowel with its fitted :class:`~jtongue.ShapeParams` and the two-sided RMS of the fit.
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


@lru_cache(maxsize=1)
def _document() -> dict[str, Any]:
    try:
        text = resources.files(__package__).joinpath(PRESET_FILE).read_text()
    except FileNotFoundError as exc:  # pragma: no cover - the file ships with the package
        raise InputError(
            f"preset file {PRESET_FILE} is missing; run `jtongue presets build`"
        ) from exc
    return json.loads(text)


def reload() -> None:
    """Forget the cached preset file (after ``jtongue presets build`` rewrote it)."""
    _document.cache_clear()


def names() -> list[str]:
    """Names of the available presets (ARPAbet vowel symbols, figure-4 order)."""
    return list(_document()["presets"].keys())


def info(name: str) -> dict[str, Any]:
    """The whole entry of a preset: params, rms_mm, ipa, word, ..."""
    presets = _document()["presets"]
    key = name.upper()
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
