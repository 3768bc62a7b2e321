"""The phoneme inventory: ARPAbet symbols with IPA, SAMPA and articulatory features.

The inventory is the 39 ARPAbet phonemes of the CMU dictionary, plus ``AX`` (schwa, IPA ``ə``,
which the CMU dictionary writes ``AH0``) and ``PAU`` (a pause or silence).  Each entry carries
the articulatory features the coarticulation model needs: vowel height and backness on the
IPA vowel chart (0 = open/front, 1 = close/back), place and manner of articulation for
consonants, and, for diphthongs, the glide vowel.

Labels are read in three alphabets: ARPAbet (case-insensitive, optional stress digit 0/1/2;
the symbols of the full ARPAbet and of TIMIT beyond the CMU set, such as ``AXR``, ``IX``,
``DX``, ``EL`` or the closures ``tcl``, map to their nearest inventory phoneme), IPA (``ɑ``,
``tʃ``, ``ɹ``, and the ``english_mfa`` phone set of the Montreal Forced Aligner, such as
``aj``, ``ʉː``, ``cʰ``, ``ɫ̩``; length, stress, aspiration, secondary articulation and other
diacritics are ignored) and the English SAMPA used by MBROLA ``.pho`` files (``A:``, ``tS``,
``@U``).  ARPAbet and SAMPA disagree on some symbols (ARPAbet
``D`` is /d/, SAMPA ``D`` is /ð/), so SAMPA is never guessed: ask for it with
``alphabet="sampa"``.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass

from .._errors import InputError

#: Label of a pause / silence segment.
PAUSE = "PAU"

#: Labels that aligners and synthesisers write for silence (compared case-insensitively).
PAUSE_LABELS = frozenset(
    {"", "pau", "sil", "sp", "spn", "_", "#", "<p:>", "<sil>", "silence", "h#", "pause", "epi"}
)


@dataclass(frozen=True)
class Phoneme:
    """One entry of the inventory.

    Attributes
    ----------
    arpabet : str
        ARPAbet symbol without stress digit (``"AA"``), or ``"PAU"``.
    ipa : str
        Broad IPA transcription (``"ɑ"``).
    sampa : str
        English SAMPA (MBROLA) symbol.
    kind : str
        ``"vowel"``, ``"diphthong"``, ``"consonant"`` or ``"pause"``.
    word : str
        An English key word.
    height, backness : float or None
        Position of the vowel (of a diphthong's nucleus) on the IPA chart, 0..1:
        height 1 = close, 0 = open; backness 0 = front, 1 = back.
    glide : str or None
        For diphthongs, the ARPAbet vowel the glide moves to.
    rounded : bool
        Lip rounding is part of the phoneme (rounded vowels, /w/).
    place : str or None
        Consonant place: ``bilabial``, ``labiodental``, ``dental``, ``alveolar``,
        ``postalveolar``, ``palatal``, ``velar``, ``labiovelar``, ``glottal``.
    manner : str or None
        ``stop``, ``nasal``, ``fricative``, ``affricate``, ``approximant``, ``lateral``.
    voiced : bool
    """

    arpabet: str
    ipa: str
    sampa: str
    kind: str
    word: str
    height: float | None = None
    backness: float | None = None
    glide: str | None = None
    rounded: bool = False
    place: str | None = None
    manner: str | None = None
    voiced: bool = False

    @property
    def is_vowel(self) -> bool:
        """True for monophthongs and diphthongs."""
        return self.kind in ("vowel", "diphthong")

    @property
    def is_pause(self) -> bool:
        return self.kind == "pause"


def _v(arpa, ipa, sampa, word, h, b, *, rounded=False, glide=None):
    kind = "diphthong" if glide else "vowel"
    return Phoneme(arpa, ipa, sampa, kind, word, height=h, backness=b, glide=glide,
                   rounded=rounded, voiced=True)


def _c(arpa, ipa, sampa, word, place, manner, voiced, *, rounded=False):
    return Phoneme(arpa, ipa, sampa, "consonant", word, place=place, manner=manner,
                   voiced=voiced, rounded=rounded)


# Vowel chart positions follow the IPA chart's conventions (close 1, close-mid 2/3, open-mid
# 1/3, open 0; near-close 5/6; front 0, central 1/2, back 1); American /ʌ/ is placed between
# central and back.  Diphthong nuclei: /aɪ/ and /aʊ/ start open and central-front.
_ENTRIES: tuple[Phoneme, ...] = (
    _v("IY", "i", "i:", "heed", 1.0, 0.0),
    _v("IH", "ɪ", "I", "hid", 5 / 6, 0.2),
    _v("EH", "ɛ", "E", "head", 1 / 3, 0.0),
    _v("AE", "æ", "{", "had", 1 / 6, 0.0),
    _v("AA", "ɑ", "A:", "father", 0.0, 1.0),
    _v("AO", "ɔ", "O:", "thought", 1 / 3, 1.0, rounded=True),
    _v("AH", "ʌ", "V", "hut", 1 / 3, 0.75),
    _v("AX", "ə", "@", "about", 0.5, 0.5),
    _v("ER", "ɝ", "3:", "bird", 0.5, 0.5),
    _v("UH", "ʊ", "U", "good", 5 / 6, 0.8, rounded=True),
    _v("UW", "u", "u:", "food", 1.0, 1.0, rounded=True),
    _v("EY", "eɪ", "eI", "bait", 2 / 3, 0.0, glide="IH"),
    _v("OW", "oʊ", "@U", "boat", 2 / 3, 1.0, rounded=True, glide="UH"),
    _v("AY", "aɪ", "aI", "bite", 0.0, 0.35, glide="IH"),
    _v("AW", "aʊ", "aU", "bout", 0.0, 0.45, glide="UH"),
    _v("OY", "ɔɪ", "OI", "boy", 1 / 3, 1.0, rounded=True, glide="IH"),
    _c("P", "p", "p", "pea", "bilabial", "stop", False),
    _c("B", "b", "b", "bee", "bilabial", "stop", True),
    _c("M", "m", "m", "me", "bilabial", "nasal", True),
    _c("F", "f", "f", "fee", "labiodental", "fricative", False),
    _c("V", "v", "v", "vee", "labiodental", "fricative", True),
    _c("TH", "θ", "T", "thin", "dental", "fricative", False),
    _c("DH", "ð", "D", "then", "dental", "fricative", True),
    _c("T", "t", "t", "tea", "alveolar", "stop", False),
    _c("D", "d", "d", "dee", "alveolar", "stop", True),
    _c("N", "n", "n", "knee", "alveolar", "nasal", True),
    _c("S", "s", "s", "sea", "alveolar", "fricative", False),
    _c("Z", "z", "z", "zee", "alveolar", "fricative", True),
    _c("L", "l", "l", "lee", "alveolar", "lateral", True),
    _c("R", "ɹ", "r", "read", "postalveolar", "approximant", True),
    _c("SH", "ʃ", "S", "she", "postalveolar", "fricative", False),
    _c("ZH", "ʒ", "Z", "seizure", "postalveolar", "fricative", True),
    _c("CH", "tʃ", "tS", "cheese", "postalveolar", "affricate", False),
    _c("JH", "dʒ", "dZ", "gee", "postalveolar", "affricate", True),
    _c("Y", "j", "j", "yield", "palatal", "approximant", True),
    _c("K", "k", "k", "key", "velar", "stop", False),
    _c("G", "g", "g", "green", "velar", "stop", True),
    _c("NG", "ŋ", "N", "ping", "velar", "nasal", True),
    _c("W", "w", "w", "we", "labiovelar", "approximant", True, rounded=True),
    _c("HH", "h", "h", "he", "glottal", "fricative", False),
    Phoneme(PAUSE, "", "_", "pause", "(silence)"),
)

#: ARPAbet symbol -> :class:`Phoneme`, in a fixed order (vowels, consonants, pause).
INVENTORY: dict[str, Phoneme] = {p.arpabet: p for p in _ENTRIES}

# IPA spellings beyond the primary ones: narrow symbols espeak-ng and aligners write, and
# r-coloured / centring combinations that are two ARPAbet phonemes.
_IPA_EXTRA: dict[str, tuple[str, ...]] = {
    "ɑ": ("AA",), "ɒ": ("AA",), "a": ("AE",), "ɐ": ("AH",), "ᵻ": ("IH",), "ɨ": ("IH",),
    "e": ("EY",), "o": ("OW",), "ɚ": ("ER",), "ɜ": ("ER",), "əʊ": ("OW",), "ɛɪ": ("EY",),
    "ɔɹ": ("AO", "R"), "ɑɹ": ("AA", "R"), "ɪɹ": ("IH", "R"), "ɛɹ": ("EH", "R"),
    "ʊɹ": ("UH", "R"), "ɪə": ("IH", "AX"), "eə": ("EH", "AX"), "ʊə": ("UH", "AX"),
    "aɪɚ": ("AY", "ER"), "aɪə": ("AY", "AX"), "aʊɚ": ("AW", "ER"), "iə": ("IY", "AX"),
    "r": ("R",), "ɾ": ("D",), "ʔ": ("HH",), "ɫ": ("L",), "ɡ": ("G",), "x": ("K",),
    "ʍ": ("W",), "ç": ("HH",), "ʧ": ("CH",), "ʤ": ("JH",), "ɦ": ("HH",),
    # Montreal Forced Aligner (english_mfa): diphthongs written with a glide are one phoneme
    "ej": ("EY",), "aj": ("AY",), "aw": ("AW",), "ow": ("OW",), "ɔj": ("OY",), "əw": ("OW",),
    "oɪ": ("OY",), "ɑɪ": ("AY",), "ɑʊ": ("AW",), "ʌɪ": ("AY",), "æʊ": ("AW",),
    # ... fronted /u/, palatal allophones of /k g n l/, and narrow consonants, each to the
    # inventory phoneme nearest in place and manner
    "ʉ": ("UW",), "ɯ": ("UW",), "ɘ": ("AX",), "c": ("K",), "ɟ": ("G",), "ɲ": ("N",),
    "ʎ": ("L",), "ɱ": ("M",), "ɖ": ("D",), "ʈ": ("T",), "ɳ": ("N",), "ɭ": ("L",),
    "ɻ": ("R",), "ʀ": ("R",), "ʁ": ("R",), "ɣ": ("G",), "χ": ("K",),
    "β": ("V",), "ɸ": ("F",), "ʋ": ("V",), "ʝ": ("Y",), "ɰ": ("W",), "ɥ": ("W",),
    "ɬ": ("L",), "ɮ": ("L",), "ɕ": ("SH",), "ʑ": ("ZH",), "ʂ": ("SH",), "ʐ": ("ZH",),
    "ħ": ("HH",), "ʕ": ("HH",),
}

# Marks that carry no phoneme identity here: length, stress, syllabicity, aspiration,
# secondary articulation, tone, ...  Every spacing modifier letter (Unicode category Lm, Sk:
# ː ˑ ˈ ˌ ʰ ʲ ʷ ˠ ˤ ˀ ʼ ˞ ...) and every combining mark except the cedilla of ç (kept so that
# NFC restores ç) is dropped, as are these separators.
_IPA_SEPARATORS = ".‿-"
_IPA_KEPT_COMBINING = {"\u0327"}
# Narrow spellings resolved before the marks are dropped: the nasal flap of "winter" is an
# /n/ (not the /d/ of a plain flap), a rhotic hook makes a central vowel /ɝ/ and any other vowel
# vowel + /ɹ/, and two long vowels of the British sets are the /ɛ/ of "square" and the /ɑ/ of
# "start".
_IPA_NARROW = (("ɾ\u0303", "n"), ("ə\u02de", "ɚ"), ("ɜ\u02de", "ɚ"), ("\u02de", "ɹ"),
               ("eː", "ɛ"), ("aː", "ɑ"))

_SAMPA_EXTRA: dict[str, tuple[str, ...]] = {
    "A": ("AA",), "Q": ("AA",), "O": ("AO",), "3": ("ER",), "3`": ("ER",), "@`": ("ER",),
    "e": ("EY",), "o": ("OW",), "oU": ("OW",), "i": ("IY",), "u": ("UW",), "r\\": ("R",),
    "4": ("D",), "?": ("HH",), "5": ("L",), "I@": ("IH", "AX"), "e@": ("EH", "AX"),
    "U@": ("UH", "AX"),
}


def _build_ipa_table() -> dict[str, tuple[str, ...]]:
    table: dict[str, tuple[str, ...]] = {}
    for p in _ENTRIES:
        if p.ipa:
            table[p.ipa] = (p.arpabet,)
    table.update(_IPA_EXTRA)
    return table


_IPA_TABLE = _build_ipa_table()
_IPA_KEYS = sorted(_IPA_TABLE, key=len, reverse=True)
_SAMPA_TABLE: dict[str, tuple[str, ...]] = {p.sampa: (p.arpabet,) for p in _ENTRIES if p.sampa}
_SAMPA_TABLE.update(_SAMPA_EXTRA)
_SAMPA_TABLE.pop("_", None)

_ARPA_RE = re.compile(r"^([A-Za-z]{1,3}(?:-[Hh])?)([012])?$")

# Symbols of the full ARPAbet and of TIMIT that the CMU dictionary does not use, each to the
# nearest inventory phoneme.  Syllabic consonants are the consonant, flaps the stop (the nasal
# flap NX its nasal), the glottal stop Q the glottal HH (as IPA ʔ), and a stop closure
# (``tcl``) the stop itself; the readers join a closure and its release into one segment.
ARPABET_ALIASES: dict[str, str] = {
    "AXR": "ER", "IX": "IH", "UX": "UW", "AX-H": "AX", "AXH": "AX", "EL": "L", "EM": "M",
    "EN": "N", "ENG": "NG", "NX": "N", "DX": "D", "Q": "HH", "HV": "HH", "H": "HH",
    "WH": "W", "BCL": "B", "DCL": "D", "GCL": "G", "PCL": "P", "TCL": "T", "KCL": "K",
}

ALPHABETS = ("auto", "arpabet", "ipa", "sampa")


def inventory_text() -> str:
    """The inventory as one line, ``AA (ɑ), AE (æ), ...``, for error messages."""
    return ", ".join(f"{p.arpabet} ({p.ipa})" for p in _ENTRIES if not p.is_pause) + \
        f", {PAUSE} (pause)"


def _clean_ipa(token: str) -> str:
    text = unicodedata.normalize("NFD", token)
    for narrow, broad in _IPA_NARROW:
        text = text.replace(narrow, broad)
    text = "".join(ch for ch in text
                   if not (unicodedata.combining(ch) and ch not in _IPA_KEPT_COMBINING))
    text = unicodedata.normalize("NFC", text)
    return "".join(ch for ch in text if ch not in _IPA_SEPARATORS and not ch.isspace()
                   and unicodedata.category(ch) not in ("Lm", "Sk"))


def ipa_to_arpabet(token: str) -> tuple[str, ...] | None:
    """ARPAbet symbols of an IPA string (longest match first); ``None`` if a part is unknown.

    Length, stress and syllabicity marks are ignored, so ``"ˈɔːɹ"`` gives ``("AO", "R")``.
    An empty string (after removing marks) gives ``()``.
    """
    text = _clean_ipa(token)
    out: list[str] = []
    i = 0
    while i < len(text):
        for key in _IPA_KEYS:
            if text.startswith(key, i):
                out.extend(_IPA_TABLE[key])
                i += len(key)
                break
        else:
            return None
    return tuple(out)


def ipa_stress(token: str) -> int:
    """Stress written in an IPA token: 1 for ``ˈ``, 2 for ``ˌ``, else 0."""
    if "ˈ" in token:
        return 1
    if "ˌ" in token:
        return 2
    return 0


def parse_label(label: str, *, alphabet: str = "auto",
                where: str = "phoneme label") -> list[tuple[str, int]]:
    """Parse one phoneme label into ``[(arpabet, stress), ...]``.

    Most labels give one phoneme; IPA combinations such as ``ɔɹ`` give two.  Pause labels
    (``sil``, ``sp``, ``_``, empty, ...) give ``[("PAU", 0)]``.

    Parameters
    ----------
    label : str
        The label as written in the input.
    alphabet : {"auto", "arpabet", "ipa", "sampa"}
        ``auto`` tries ARPAbet (with optional stress digit), then IPA.
    where : str
        Names the input in the error message (file and line).

    Raises
    ------
    InputError
        Naming the label and ``where`` and listing the inventory.
    """
    if alphabet not in ALPHABETS:
        raise InputError(f"unknown phoneme alphabet {alphabet!r}; use one of {ALPHABETS}")
    text = label.strip()
    if text.lower() in PAUSE_LABELS:
        return [(PAUSE, 0)]
    if alphabet in ("auto", "arpabet"):
        m = _ARPA_RE.match(text)
        if m:
            symbol = m.group(1).upper()
            symbol = ARPABET_ALIASES.get(symbol, symbol)
            if symbol in INVENTORY:
                return [(symbol, int(m.group(2) or 0))]
    if alphabet in ("auto", "ipa"):
        parts = ipa_to_arpabet(text)
        if parts:
            stress = ipa_stress(text)
            return [(p, stress if INVENTORY[p].is_vowel else 0) for p in parts]
    if alphabet == "sampa":
        stress = 1 if text.startswith(('"', "'")) else 2 if text.startswith("%") else 0
        key = text.lstrip("\"'%")
        if key in _SAMPA_TABLE:
            return [(p, stress if INVENTORY[p].is_vowel else 0) for p in _SAMPA_TABLE[key]]
    raise InputError(
        f"{where}: unknown phoneme {label!r} (alphabet {alphabet}); the inventory is "
        f"{inventory_text()}"
    )


def phoneme(symbol: str) -> Phoneme:
    """The :class:`Phoneme` of an ARPAbet symbol (stress digit allowed)."""
    ((arpa, _),) = parse_label(symbol, alphabet="arpabet", where="phoneme")
    return INVENTORY[arpa]
