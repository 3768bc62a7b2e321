"""Letter-to-sound rules: the ARPAbet pronunciation of a word the CMU dictionary lacks.

The rules are those of H. S. Elovitz, R. Johnson, A. McHugh and J. E. Shore, "Automatic
translation of English text to phonetics by means of letter-to-sound rules", NRL Report 7948,
Naval Research Laboratory, 1976 (a work of the US government, in the public domain), as they
are usually transcribed (John A. Wasser's public-domain transcription).  They are written here
in the report's own notation, ``left[match]right=phonemes``, where the contexts use

====== =============================================================
``#``  one or more vowels (A E I O U)
``:``  zero or more consonants (Y counts as a consonant)
``^``  one consonant
``.``  one voiced consonant: B D V G J L M N R W Z
``+``  a front vowel: E I Y
``%``  a suffix: ER E ES ED ING ELY (right context only)
space  the edge of the word
====== =============================================================

A letter is rewritten by the first rule of its list whose match starts there and whose contexts
fit; the matched letters are consumed.  The report's phoneme codes are ARPAbet already; its
``WH`` is written ``W`` (as the CMU dictionary does for "where"), ``j`` ``JH`` and ``y`` ``Y``.
Changes to the report: word-initial X is /z/ (``" [X]=Z"``, xylophone) and initial SCH is
/sk/; two identical consonants in a row (``butter`` gives T T) are said once.

The report assigns no stress.  :func:`letter_to_sound` adds it by a simple rule (an assumption
of this module, not the report's): primary stress on the syllable before a stress-attracting
suffix (-ic, -ity, -tion, -ian, -ious, -logy, ...), else on the first syllable after a weak
prefix (be-, de-, re-, con-, com-, ex-, dis-, mis-, un-), else on the first full vowel (not
schwa); the first full vowel gets secondary stress when it is two or more syllables before the
primary one; every other vowel is unstressed.

Limits: the rules know English spelling only (A-Z and the apostrophe; accents are folded
first).  The report counts about 90 % of the words and nearly 97 % of the phonemes of running
text right, where common words dominate; on CMU dictionary words drawn at random (rare words,
names, borrowings) 35 % come out exactly right, with a phoneme error rate of 19 %
(``docs/speech.md`` gives the measurement).  Acronyms are read as words, not spelled out.
"""

from __future__ import annotations

import re
import unicodedata
from functools import lru_cache

from ._phonemes import INVENTORY

_VOWELS = "AEIOU"
_CONSONANTS = "BCDFGHJKLMNPQRSTVWXYZ"

# fmt: off
_RULES: dict[str, tuple[str, ...]] = {
    "'": (".['S]=Z", "#:.E['S]=Z", "#['S]=Z", "[']="),
    "A": (
        "[A] =AX", " [ARE] =AA R", " [AR]O=AX R", "[AR]#=EH R", "^[AS]#=EY S", "[A]WA=AX",
        "[AW]=AO", " :[ANY]=EH N IY", "[A]^+#=EY", "#:[ALLY]=AX L IY", " [AL]#=AX L",
        "[AGAIN]=AX G EH N", "#:[AG]E=IH JH", "[A]^+:#=AE", " :[A]^+ =EY", "[A]^%=EY",
        " [ARR]=AX R", "[ARR]=AE R", " :[AR] =AA R", "[AR] =ER", "[AR]=AA R", "[AIR]=EH R",
        "[AI]=EY", "[AY]=EY", "[AU]=AO", "#:[AL] =AX L", "#:[ALS] =AX L Z", "[ALK]=AO K",
        "[AL]^=AO L", " :[ABLE]=EY B AX L", "[ABLE]=AX B AX L", "[ANG]+=EY N JH", "[A]=AE",
    ),
    "B": (
        " [BE]^#=B IH", "[BEING]=B IY IH NG", " [BOTH] =B OW TH", " [BUS]#=B IH Z",
        "[BUIL]=B IH L", "[B]=B",
    ),
    "C": (
        " [CH]^=K", "^E[CH]=K", "[CH]=CH", " S[CI]#=S AY", "[CI]A=SH", "[CI]O=SH",
        "[CI]EN=SH", "[C]+=S", "[CK]=K", "[COM]%=K AH M", "[C]=K",
    ),
    "D": (
        "#:[DED] =D IH D", ".E[D] =D", "#:^E[D] =T", " [DE]^#=D IH", " [DO] =D UW",
        " [DOES]=D AH Z", " [DOING]=D UW IH NG", " [DOW]=D AW", "[DU]A=JH UW", "[D]=D",
    ),
    "E": (
        "#:[E] =", "':^[E] =", " :[E] =IY", "#[ED] =D", "#:[E]D =", "[EV]ER=EH V",
        "[E]^%=IY", "[ERI]#=IY R IY", "[ERI]=EH R IH", "#:[ER]#=ER", "[ER]#=EH R", "[ER]=ER",
        " [EVEN]=IY V EH N", "#:[E]W=", "T[EW]=UW", "S[EW]=UW", "R[EW]=UW", "D[EW]=UW",
        "L[EW]=UW", "Z[EW]=UW", "N[EW]=UW", "J[EW]=UW", "TH[EW]=UW", "CH[EW]=UW",
        "SH[EW]=UW", "[EW]=Y UW", "[E]O=IY", "#:S[ES] =IH Z", "#:C[ES] =IH Z",
        "#:G[ES] =IH Z", "#:Z[ES] =IH Z", "#:X[ES] =IH Z", "#:J[ES] =IH Z", "#:CH[ES] =IH Z",
        "#:SH[ES] =IH Z", "#:[E]S =", "#:[ELY] =L IY", "#:[EMENT]=M EH N T",
        "[EFUL]=F UH L", "[EE]=IY", "[EARN]=ER N", " [EAR]^=ER", "[EAD]=EH D",
        "#:[EA] =IY AX", "[EA]SU=EH", "[EA]=IY", "[EIGH]=EY", "[EI]=IY", " [EYE]=AY",
        "[EY]=IY", "[EU]=Y UW", "[E]=EH",
    ),
    "F": ("[FUL]=F UH L", "[F]=F"),
    "G": (
        "[GIV]=G IH V", " [G]I^=G", "[GE]T=G EH", "SU[GGES]=G JH EH S", "[GG]=G",
        " B#[G]=G", "[G]+=JH", "[GREAT]=G R EY T", "#[GH]=", "[G]=G",
    ),
    "H": (
        " [HAV]=HH AE V", " [HERE]=HH IY R", " [HOUR]=AW ER", "[HOW]=HH AW", "[H]#=HH",
        "[H]=",
    ),
    "I": (
        " [IN]=IH N", " [I] =AY", "[IN]D=AY N", "[IER]=IY ER", "#:R[IED]=IY D",
        "[IED] =AY D", "[IEN]=IY EH N", "[IE]T=AY EH", " :[I]%=AY", "[I]%=IY", "[IE]=IY",
        "[I]^+:#=IH", "[IR]#=AY R", "[IZ]%=AY Z", "[IS]%=AY Z", "[I]D%=AY", "+^[I]^+=IH",
        "[I]T%=AY", "#:^[I]^+=IH", "[I]^+=AY", "[IR]=ER", "[IGH]=AY", "[ILD]=AY L D",
        "[IGN] =AY N", "[IGN]^=AY N", "[IGN]%=AY N", "[IQUE]=IY K", "[I]=IH",
    ),
    "J": ("[J]=JH",),
    "K": (" [K]N=", "[K]=K"),
    "L": ("[LO]C#=L OW", "L[L]=", "#:^[L]%=AX L", "[LEAD]=L IY D", "[L]=L"),
    "M": ("[MOV]=M UW V", "[M]=M"),
    "N": (
        "E[NG]+=N JH", "[NG]R=NG G", "[NG]#=NG G", "[NGL]%=NG G AX L", "[NG]=NG",
        "[NK]=NG K", " [NOW] =N AW", "[N]=N",
    ),
    "O": (
        "[OF] =AX V", "[OROUGH]=ER OW", "#:[OR] =ER", "#:[ORS] =ER Z", "[OR]=AO R",
        " [ONE]=W AH N", "[OW]=OW", " [OVER]=OW V ER", "[OV]=AH V", "[O]^%=OW",
        "[O]^EN=OW", "[O]^I#=OW", "[OL]D=OW L", "[OUGHT]=AO T", "[OUGH]=AH F", " [OU]=AW",
        "H[OU]S#=AW", "[OUS]=AX S", "[OUR]=AO R", "[OULD]=UH D", "^[OU]^L=AH", "[OUP]=UW P",
        "[OU]=AW", "[OY]=OY", "[OING]=OW IH NG", "[OI]=OY", "[OOR]=AO R", "[OOK]=UH K",
        "[OOD]=UH D", "[OO]=UW", "[O]E=OW", "[O] =OW", "[OA]=OW", " [ONLY]=OW N L IY",
        " [ONCE]=W AH N S", "[ON'T]=OW N T", "C[O]N=AA", "[O]NG=AO", " :^[O]N=AH",
        "I[ON]=AX N", "#:[ON] =AX N", "#^[ON]=AX N", "[O]ST =OW", "[OF]^=AO F",
        "[OTHER]=AH DH ER", "[OSS] =AO S", "#:^[OM]=AH M", "[O]=AA",
    ),
    "P": ("[PH]=F", "[PEOP]=P IY P", "[POW]=P AW", "[PUT] =P UH T", "[P]=P"),
    "Q": ("[QUAR]=K W AO R", "[QU]=K W", "[Q]=K"),
    "R": (" [RE]^#=R IY", "[R]=R"),
    "S": (
        "[SH]=SH", "#[SION]=ZH AX N", "[SOME]=S AH M", "#[SUR]#=ZH ER", "[SUR]#=SH ER",
        "#[SU]#=ZH UW", "#[SSU]#=SH UW", "#[SED] =Z D", "#[S]#=Z", "[SAID]=S EH D",
        "^[SION]=SH AX N", "[S]S=", ".[S] =Z", "#:.E[S] =Z", "#:^##[S] =Z", "#:^#[S] =S",
        "U[S] =S", " :#[S] =Z", " [SCH]=S K", "[S]C+=", "#[SM]=Z M", "#[SN]'=Z AX N",
        "[S]=S",
    ),
    "T": (
        " [THE] =DH AX", "[TO] =T UW", "[THAT] =DH AE T", " [THIS] =DH IH S",
        " [THEY]=DH EY", " [THERE]=DH EH R", "[THER]=DH ER", "[THEIR]=DH EH R",
        " [THAN] =DH AE N", " [THEM] =DH EH M", "[THESE] =DH IY Z", " [THEN]=DH EH N",
        "[THROUGH]=TH R UW", "[THOSE]=DH OW Z", "[THOUGH] =DH OW", " [THUS]=DH AH S",
        "[TH]=TH", "#:[TED] =T IH D", "S[TI]#N=CH", "[TI]O=SH", "[TI]A=SH", "[TIEN]=SH AX N",
        "[TUR]#=CH ER", "[TU]A=CH UW", " [TWO]=T UW", "[T]=T",
    ),
    "U": (
        " [UN]I=Y UW N", " [UN]=AH N", " [UPON]=AX P AO N", "T[UR]#=UH R", "S[UR]#=UH R",
        "R[UR]#=UH R", "D[UR]#=UH R", "L[UR]#=UH R", "Z[UR]#=UH R", "N[UR]#=UH R",
        "J[UR]#=UH R", "TH[UR]#=UH R", "CH[UR]#=UH R", "SH[UR]#=UH R", "[UR]#=Y UH R",
        "[UR]=ER", "[U]^ =AH", "[U]^^=AH", "[UY]=AY", " G[U]#=", "G[U]%=", "G[U]#=W",
        "#N[U]=Y UW", "T[U]=UW", "S[U]=UW", "R[U]=UW", "D[U]=UW", "L[U]=UW", "Z[U]=UW",
        "N[U]=UW", "J[U]=UW", "TH[U]=UW", "CH[U]=UW", "SH[U]=UW", "[U]=Y UW",
    ),
    "V": ("[VIEW]=V Y UW", "[V]=V"),
    "W": (
        " [WERE]=W ER", "[WA]S=W AA", "[WA]T=W AA", "[WHERE]=W EH R", "[WHAT]=W AA T",
        "[WHOL]=HH OW L", "[WHO]=HH UW", "[WH]=W", "[WAR]=W AO R", "[WOR]^=W ER", "[WR]=R",
        "[W]=W",
    ),
    "X": (" [X]=Z", "[X]=K S"),
    "Y": (
        "[YOUNG]=Y AH NG", " [YOU]=Y UW", " [YES]=Y EH S", " [Y]=Y", "#:^[Y] =IY",
        "#:^[Y]I=IY", " :[Y] =AY", " :[Y]#=AY", " :[Y]^+:#=IH", " :[Y]^#=AY", "[Y]=IH",
    ),
    "Z": ("[Z]=Z",),
}
# fmt: on

_CONTEXT = {"#": f"[{_VOWELS}]+", ":": f"[{_CONSONANTS}]*", "^": f"[{_CONSONANTS}]",
            ".": "[BDVGJLMNRWZ]", "+": "[EIY]", "%": "(?:ER|ES|ED|ING|ELY|E)"}
_RULE_RE = re.compile(r"^(?P<left>[^\[]*)\[(?P<match>[^\]]+)\](?P<right>[^=]*)=(?P<out>.*)$")

#: Suffixes that draw the primary stress onto the syllable just before them.
_STRESS_SUFFIXES = ("ically", "ical", "ics", "ic", "ities", "ity", "tions", "tion", "sions",
                    "sion", "cian", "ially", "ial", "ians", "ian", "ious", "eous", "ify",
                    "logies", "logy", "graphy")
#: Unstressed prefixes (an open be-/de-/re- syllable, or con-, com-, dis-, mis-, ex-, un-
#: before a consonant): the stress goes to the first syllable after them.
_WEAK_PREFIX = re.compile(r"^(?:(?:be|de|re)(?=[bcdfghjklmnpqrstvwxz][aeiouy])"
                          r"|(?:con|com|dis|mis|ex|un)(?=[bcdfghjklmnpqrstvwxz]))")

# Letters that accent folding (NFKD) does not reduce to A-Z.
_FOLD = {"ß": "ss", "æ": "ae", "œ": "oe", "ø": "o", "đ": "d", "ð": "th", "þ": "th", "ł": "l",
         "ı": "i", "ŋ": "ng", "ſ": "s", "ħ": "h", "’": "'", "‘": "'"}


def fold_accents(word: str) -> str:
    """``word`` with accents removed and special letters spelt in ASCII: ``"Café"`` ->
    ``"Cafe"``, ``"Straße"`` -> ``"Strasse"``; letters of other scripts are kept."""
    out = []
    for ch in unicodedata.normalize("NFKD", word):
        if unicodedata.combining(ch):
            continue
        low = ch.lower()
        if low in _FOLD:
            rep = _FOLD[low]
            out.append(rep.upper() if ch != low and len(rep) == 1 else
                       rep.capitalize() if ch != low else rep)
        else:
            out.append(ch)
    return "".join(out)


def _context_regex(pattern: str, *, reverse: bool) -> re.Pattern[str]:
    """A context as a regex; a left context is matched leftwards on the reversed text."""
    symbols = list(reversed(pattern)) if reverse else list(pattern)
    parts = []
    for sym in symbols:
        if sym == "%" and reverse:
            raise ValueError("the % context is only defined on the right")
        parts.append(_CONTEXT.get(sym, re.escape(sym)))
    return re.compile("".join(parts))


@lru_cache(maxsize=1)
def _compiled() -> dict[str, tuple[tuple[re.Pattern[str], str, re.Pattern[str],
                                         tuple[str, ...]], ...]]:
    table = {}
    for letter, rules in _RULES.items():
        compiled = []
        for rule in rules:
            m = _RULE_RE.match(rule)
            if m is None:
                raise ValueError(f"malformed letter-to-sound rule {rule!r}")
            out = tuple(m.group("out").split())
            for p in out:
                if p not in INVENTORY:
                    raise ValueError(f"rule {rule!r}: {p!r} is not in the inventory")
            compiled.append((_context_regex(m.group("left"), reverse=True), m.group("match"),
                             _context_regex(m.group("right"), reverse=False), out))
        table[letter] = tuple(compiled)
    return table


def _apply_rules(word: str) -> list[tuple[str, int]]:
    """``(phoneme, index of the first letter it came from)`` for an upper-case A-Z/' word."""
    rules = _compiled()
    padded = f" {word} "
    out: list[tuple[str, int]] = []
    i = 1
    while i < len(padded) - 1:
        for left, match, right, phones in rules.get(padded[i], ()):
            if (padded.startswith(match, i)
                    and left.match(padded[:i][::-1])
                    and right.match(padded, i + len(match))):
                out.extend((p, i - 1) for p in phones)
                i += len(match)
                break
        else:
            i += 1  # a character no rule knows is silent
    # A double consonant letter is one sound (butter, zinnia): keep the first of a pair.
    return [item for k, item in enumerate(out)
            if k == 0 or item[0] != out[k - 1][0] or INVENTORY[item[0]].is_vowel]


def _primary(word: str, phones: list[tuple[str, int]], vowels: list[int]) -> int:
    """Index (into ``phones``) of the vowel with primary stress."""
    lower = word.lower()
    full = [k for k in vowels if phones[k][0] != "AX"]
    for suffix in _STRESS_SUFFIXES:
        if lower.endswith(suffix) and len(lower) > len(suffix) + 1:
            edge = len(lower) - len(suffix)
            before = [k for k in vowels if phones[k][1] < edge]
            before_full = [k for k in before if phones[k][0] != "AX"]
            if before_full or before:
                return (before_full or before)[-1]
            break
    prefix = _WEAK_PREFIX.match(lower)
    if prefix:
        after = [k for k in full if phones[k][1] >= prefix.end()]
        if after:
            return after[0]
    return (full or vowels)[0]


def letter_to_sound(word: str) -> tuple[str, ...]:
    """ARPAbet phonemes, with stress digits on vowels, of an English word by the NRL rules.

    Parameters
    ----------
    word : str
        One word: letters (accents are folded) and apostrophes.

    Returns
    -------
    tuple of str
        Such as ``("B", "L", "AO2", "R", "P", "T", "AE1", "S", "T", "IH0", "K")`` for
        ``"blorptastic"``; empty when the word has no letter A-Z.
    """
    letters = "".join(ch for ch in fold_accents(word).upper() if ch in _CONSONANTS + _VOWELS
                      or ch == "'")
    if not any(ch.isalpha() for ch in letters):
        return ()
    core = letters.strip("'")
    ending: list[str] = []
    if core.endswith("'S") and len(core) > 2:
        # A possessive is the stem's sound plus /ɪz/, /s/ or /z/ as for a plural.
        core = core[:-2].rstrip("'")
        ending = ["S"]
    phones = _apply_rules(core)
    if ending and phones:
        last = phones[-1][0]
        ending = (["IH", "Z"] if last in ("S", "Z", "SH", "ZH", "CH", "JH") else
                  ["S"] if last in ("P", "T", "K", "F", "TH") else ["Z"])
        phones += [(p, len(core)) for p in ending]
    vowels = [k for k, (p, _) in enumerate(phones) if INVENTORY[p].is_vowel]
    stress = [0] * len(phones)
    names = [p for p, _ in phones]
    if vowels:
        primary = _primary(core, phones, vowels)
        stress[primary] = 1
        if names[primary] == "AX":  # a stressed schwa is the vowel of "but"
            names[primary] = "AH"
        full = [k for k in vowels if names[k] != "AX"]
        if full and vowels.index(primary) - vowels.index(full[0]) >= 2:
            stress[full[0]] = 2
    return tuple(p + str(s) if INVENTORY[p].is_vowel else p
                 for p, s in zip(names, stress, strict=True))
