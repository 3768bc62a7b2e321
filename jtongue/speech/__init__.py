"""Speech input: phoneme inventory, timelines, timing-file readers and text -> timed phonemes.

* :class:`Timeline` / :class:`Segment` -- phonemes (ARPAbet, with IPA) with start, end (s) and
  stress.
* :data:`INVENTORY`, :func:`parse_label` -- ARPAbet (full and TIMIT, :data:`ARPABET_ALIASES`)
  <-> IPA (including Montreal Forced Aligner's ``english_mfa`` phones) <-> SAMPA with
  articulatory features.
* :func:`read_table` (TSV/CSV ``phoneme, start, end``, aligner CSVs with word and phone rows),
  :func:`read_lab` (HTK ``.lab``, TIMIT ``.phn``, seconds, ESPS xlabel), :func:`read_pho`
  (MBROLA), :func:`read_textgrid` (Praat phone tier), :func:`read_timeline` (by suffix and
  content).
* :func:`from_text` -- numbers and symbols spelt out (:func:`normalize_text`), then espeak-ng
  phoneme events (real durations and audio) through ``ctypes``, or the CMU dictionary with
  :class:`DurationTable` when libespeak-ng is missing, and :func:`letter_to_sound` (NRL rules)
  for words the dictionary lacks.

The coarticulation model that turns a timeline into tongue and lip tracks is
:mod:`jtongue.coarticulation`.
"""

from ._espeak import (
    EspeakResult as EspeakResult,
    PhonemeEvent as PhonemeEvent,
    available as espeak_available,  # noqa: F401 - the public name of espeak's probe
    synthesize as synthesize,
)
from ._g2p import letter_to_sound as letter_to_sound
from ._numbers import normalize_text as normalize_text
from ._phonemes import (
    ALPHABETS as ALPHABETS,
    ARPABET_ALIASES as ARPABET_ALIASES,
    INVENTORY as INVENTORY,
    PAUSE as PAUSE,
    PAUSE_LABELS as PAUSE_LABELS,
    Phoneme as Phoneme,
    inventory_text as inventory_text,
    ipa_stress as ipa_stress,
    ipa_to_arpabet as ipa_to_arpabet,
    parse_label as parse_label,
    phoneme as phoneme,
)
from ._readers import (
    LAB_UNITS as LAB_UNITS,
    PHONE_ROW_TYPES as PHONE_ROW_TYPES,
    PHONE_TIER_NAMES as PHONE_TIER_NAMES,
    read_lab as read_lab,
    read_pho as read_pho,
    read_table as read_table,
    read_textgrid as read_textgrid,
    read_timeline as read_timeline,
)
from ._text import (
    BACKENDS as BACKENDS,
    OOV_POLICIES as OOV_POLICIES,
    DurationTable as DurationTable,
    Utterance as Utterance,
    from_text as from_text,
)
from ._timeline import (
    TIME_TOLERANCE_S as TIME_TOLERANCE_S,
    Segment as Segment,
    Timeline as Timeline,
)
