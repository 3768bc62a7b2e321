"""Lip shapes as FACS Action Unit intensities, and the deformability clusters of phonemes.

The AU vocabulary and names are FACS (Ekman & Friesen).  The per-phoneme intensities and the
cluster membership are **proposal-grade assumptions** (no published per-phoneme AU table was
found; see the research note on coarticulation): they follow articulatory phonetics -- which
articulator a phoneme must fix and which it leaves free.

Deformability classes (how much a phoneme's lip shape yields to its neighbours):

* ``fixed`` -- F V (labiodental contact), W and the rounded/protruded SH ZH CH JH: own shape.
* ``moderate`` -- P B M (the closure is fixed, rounding/spreading are free: "moon" vs "mean")
  and the vowels (own shape; in fast speech unstressed vowels are reduced towards context).
* ``high`` -- consonants made with the tongue (T D N L S Z TH DH K G NG Y R): rounding and
  spreading come from the context; their own aperture stays.
* ``transparent`` -- HH and short pauses: every AU comes from the context.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from .._errors import InputError
from ..speech import INVENTORY, PAUSE

#: The Action Units modelled, in the column order of every AU array.
AUS: tuple[int, ...] = (10, 12, 16, 17, 18, 20, 22, 23, 24, 25, 26, 27, 28)

#: FACS names.
AU_NAMES: dict[int, str] = {
    10: "Upper Lip Raiser", 12: "Lip Corner Puller", 16: "Lower Lip Depressor",
    17: "Chin Raiser", 18: "Lip Pucker", 20: "Lip Stretcher", 22: "Lip Funneler",
    23: "Lip Tightener", 24: "Lip Pressor", 25: "Lips Part", 26: "Jaw Drop",
    27: "Mouth Stretch", 28: "Lip Suck",
}

#: Rounding / spreading / protrusion AUs: the part of a lip shape that look-ahead moves.
SHAPE_AUS: tuple[int, ...] = (12, 18, 20, 22)

#: Column of each AU.
AU_INDEX: dict[int, int] = {au: i for i, au in enumerate(AUS)}


# AU values have one representation: arrays whose last axis holds the AUs in AUS order (a (13,)
# row for one instant, an (N, 13) matrix for a track).  The {AU: value} forms below are views
# of it for readers, built by these three functions only.
def au_row(values: Mapping[int, float]) -> np.ndarray:
    """(13,) intensities in :data:`AUS` order from ``{AU: value}`` (AUs left out are 0)."""
    unknown = sorted(set(values) - set(AU_INDEX))
    if unknown:
        raise InputError(f"unknown Action Unit(s) {unknown}; modelled: {list(AUS)}")
    out = np.zeros(len(AUS))
    for au, v in values.items():
        out[AU_INDEX[au]] = v
    return out


def au_dict(row: Any) -> dict[int, float]:
    """``{AU: float}`` of one (13,) row in :data:`AUS` order."""
    return {au: float(v) for au, v in zip(AUS, np.asarray(row), strict=True)}


def au_columns(matrix: np.ndarray) -> Mapping[int, np.ndarray]:
    """Read-only ``{AU: (N,) column}`` of an (N, 13) matrix; the columns are views of it."""
    return MappingProxyType({au: matrix[:, i] for i, au in enumerate(AUS)})

_T = {
    # vowels (spread 20/12, rounding 18/22, opening 25/26/27, lower lip 16)
    "IY": {20: 0.6, 12: 0.3, 25: 0.7, 26: 0.15},
    "IH": {20: 0.4, 12: 0.2, 25: 0.8, 26: 0.25},
    "EY": {20: 0.4, 12: 0.2, 25: 0.8, 26: 0.3},
    "EH": {20: 0.3, 25: 0.9, 26: 0.4, 16: 0.2},
    "AE": {20: 0.3, 25: 1.0, 26: 0.6, 16: 0.3},
    "AA": {25: 1.0, 26: 0.8, 27: 0.3, 16: 0.3},
    "AH": {25: 0.9, 26: 0.5, 16: 0.1},
    "AX": {25: 0.6, 26: 0.3},
    "ER": {22: 0.5, 18: 0.3, 25: 0.7, 26: 0.25},
    "AO": {18: 0.4, 22: 0.3, 25: 1.0, 26: 0.6},
    "OW": {18: 0.7, 22: 0.5, 25: 0.8, 26: 0.4},
    "UH": {18: 0.6, 22: 0.3, 25: 0.7, 26: 0.25},
    "UW": {18: 1.0, 22: 0.6, 23: 0.2, 25: 0.6, 26: 0.15},
    # bilabial closure: pressed lips, no lips-part, jaw up
    "P": {24: 1.0, 23: 0.5, 17: 0.3},
    "B": {24: 1.0, 23: 0.5, 17: 0.3},
    "M": {24: 0.7, 23: 0.4, 17: 0.2},
    # labiodental: lower lip under the upper teeth
    "F": {10: 0.4, 28: 0.5, 17: 0.2, 25: 0.4, 26: 0.1},
    "V": {10: 0.4, 28: 0.5, 17: 0.2, 25: 0.4, 26: 0.1},
    # rounded / protruded consonants
    "W": {18: 1.0, 22: 0.4, 23: 0.3, 25: 0.4, 26: 0.1},
    "SH": {22: 0.8, 18: 0.4, 16: 0.3, 10: 0.2, 25: 0.6, 26: 0.15},
    "ZH": {22: 0.8, 18: 0.4, 16: 0.3, 10: 0.2, 25: 0.6, 26: 0.15},
    "CH": {22: 0.8, 18: 0.4, 16: 0.3, 10: 0.2, 25: 0.6, 26: 0.15},
    "JH": {22: 0.8, 18: 0.4, 16: 0.3, 10: 0.2, 25: 0.6, 26: 0.15},
    # tongue consonants: own aperture only (shape AUs come from the context)
    "T": {25: 0.6, 26: 0.15}, "D": {25: 0.6, 26: 0.15}, "N": {25: 0.6, 26: 0.15},
    "S": {25: 0.5, 26: 0.05}, "Z": {25: 0.5, 26: 0.05},
    "TH": {25: 0.7, 26: 0.2}, "DH": {25: 0.7, 26: 0.2},
    "L": {25: 0.7, 26: 0.25}, "R": {25: 0.6, 26: 0.2}, "Y": {25: 0.6, 26: 0.15},
    "K": {25: 0.6, 26: 0.25}, "G": {25: 0.6, 26: 0.25}, "NG": {25: 0.6, 26: 0.25},
    "HH": {},
    PAUSE: {},
}

#: Diphthongs: lip targets of nucleus and glide, by the monophthong they resemble.
DIPHTHONG_LIPS: dict[str, tuple[str, str]] = {
    "AY": ("AA", "IH"), "AW": ("AA", "UH"), "OY": ("AO", "IH"), "EY": ("EY", "IH"),
    "OW": ("OW", "UH"),
}

_CLASS = {
    **{p: "fixed" for p in ("F", "V", "W", "SH", "ZH", "CH", "JH")},
    **{p: "moderate" for p in ("P", "B", "M")},
    **{p: "high" for p in ("T", "D", "N", "L", "S", "Z", "TH", "DH", "K", "G", "NG", "Y", "R")},
    "HH": "transparent",
    PAUSE: "transparent",
}

#: Bilabial closures.
CLOSURES = frozenset({"P", "B", "M"})


def lip_class(phoneme: str) -> str:
    """Deformability class of a phoneme's lip shape (``fixed``, ``moderate``, ``high``,
    ``transparent``)."""
    if phoneme not in INVENTORY:
        raise InputError(f"unknown phoneme {phoneme!r}")
    return "moderate" if INVENTORY[phoneme].is_vowel else _CLASS[phoneme]


def lip_target(phoneme: str, part: str = "") -> np.ndarray:
    """AU intensities (in :data:`AUS` order, 0..1) of a phoneme (a diphthong's ``part``)."""
    if phoneme in DIPHTHONG_LIPS:
        phoneme = DIPHTHONG_LIPS[phoneme][1 if part == "glide" else 0]
    if phoneme not in _T:
        raise InputError(f"unknown phoneme {phoneme!r}")
    return au_row(_T[phoneme])


def specified_aus(phoneme: str) -> np.ndarray:
    """Boolean mask over :data:`AUS`: the AUs a phoneme fixes itself (the rest come from
    its context through the forward/backward rules)."""
    cls = lip_class(phoneme)
    if cls == "transparent":
        return np.zeros(len(AUS), dtype=bool)
    mask = np.ones(len(AUS), dtype=bool)
    if cls in ("high",) or phoneme in CLOSURES:
        for au in SHAPE_AUS:
            mask[AU_INDEX[au]] = False
    return mask


def lip_clusters(relative_rate: float = 1.0, *, fast_rate: float = 1.4) -> dict[str, tuple]:
    """Phonemes grouped by lip deformability at a relative speech rate.

    In fast speech (``relative_rate > fast_rate``) unstressed vowels lose their characteristic
    shape (the paper: "the faster a person talks, the more marginally visible segments will
    lose their characteristic lip shapes"), which shows as an extra ``reduced`` cluster holding
    the unstressed vowels (ARPAbet with stress digit 0).
    """
    groups: dict[str, list[str]] = {"fixed": [], "moderate": [], "high": [], "transparent": []}
    for p in INVENTORY:
        groups[lip_class(p)].append(p)
    out = {k: tuple(v) for k, v in groups.items()}
    if relative_rate > fast_rate:
        out["reduced"] = tuple(p + "0" for p in INVENTORY if INVENTORY[p].is_vowel)
    return out
