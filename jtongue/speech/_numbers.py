"""Numbers and symbols in text -> English words, before words are looked up or synthesised.

:func:`normalize_text` rewrites what a pronouncing dictionary has no entry for: cardinals
(``3``, ``1,000``, ``-4``), decimals (``2.5``), ordinals (``3rd``), years (``1994``), decades
(``1990s``), clock times (``3:45``), fractions (``3/4``), percentages, amounts of money
(``$3.50``, ``£2``, ``5 €``) and the symbols ``& + @ = % # / × ° < >``.  The rules are plain
American English reading conventions (no published table is used):

* a four-digit whole number from 1100 to 1999 or 2010 to 2099, not written with a thousands
  comma and not an amount of money or a percentage, is read as a year (``1994`` -> "nineteen
  ninety-four", ``2024`` -> "twenty twenty-four"); 2000-2009 read the same either way;
* a number with leading zeros (``007``) is read digit by digit, as are numbers of 19 digits or
  more;
* a decimal part is read digit by digit (``2.25`` -> "two point two five"), except in an amount
  of money with exactly two decimals (``$3.50`` -> "three dollars and fifty cents").
"""

from __future__ import annotations

import re

_ONES = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine",
         "ten", "eleven", "twelve", "thirteen", "fourteen", "fifteen", "sixteen",
         "seventeen", "eighteen", "nineteen")
_TENS = ("", "", "twenty", "thirty", "forty", "fifty", "sixty", "seventy", "eighty", "ninety")
_SCALES = ((10**15, "quadrillion"), (10**12, "trillion"), (10**9, "billion"),
           (10**6, "million"), (10**3, "thousand"))
#: Whole numbers from this size on are read digit by digit.
_DIGITWISE_FROM = 10**18

_ORDINAL_WORDS = {"one": "first", "two": "second", "three": "third", "five": "fifth",
                  "eight": "eighth", "nine": "ninth", "twelve": "twelfth"}

# (singular, plural, cent singular, cent plural) of each currency sign
_CURRENCY = {"$": ("dollar", "dollars", "cent", "cents"),
             "£": ("pound", "pounds", "penny", "pence"),
             "€": ("euro", "euros", "cent", "cents"),
             "¥": ("yen", "yen", "sen", "sen"),
             "₹": ("rupee", "rupees", "paisa", "paise")}
_SCALE_WORDS = {"k": "thousand", "thousand": "thousand", "m": "million", "mn": "million",
                "million": "million", "bn": "billion", "b": "billion", "billion": "billion",
                "trillion": "trillion"}

_SYMBOLS = {"&": "and", "+": "plus", "@": "at", "=": "equals", "%": "percent",
            "×": "times", "°": "degrees", "<": "less than", ">": "greater than",
            "/": "slash", "#": "hash"}

_LETTER = r"[^\W\d_]"
# A number: grouped by thousands commas, or plain digits; an optional decimal part.
_NUM = r"(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?|\.\d+"
_CUR = "".join(re.escape(c) for c in _CURRENCY)
_SCALE = r"(?:\s?(?P<scale>thousand|million|billion|trillion|bn|mn|k|m|b)(?!\w))?"

_PATTERN = re.compile(
    "|".join([
        rf"(?P<money>[{_CUR}])\s?(?P<amount>{_NUM}){_SCALE}",
        rf"(?P<amount2>{_NUM})\s?(?P<money2>[{_CUR}])(?!\s?[\d.])",
        r"(?<![\d:])(?P<hour>\d{1,2}):(?P<minute>[0-5]\d)(?![\d:])",
        r"(?<![\d/])(?P<num>\d+)/(?P<den>\d+)(?![\d/])",
        rf"(?P<ord>\d{{1,3}}(?:,\d{{3}})+|\d+)(?P<suffix>st|nd|rd|th)(?!{_LETTER})",
        rf"(?P<decade>\d{{4}}|\d0)'?s(?!{_LETTER})",
        rf"(?P<sign>(?<![\w.])[-−+])?(?P<number>{_NUM})(?P<percent>\s?%)?",
        r"#(?=\s?\d)",
        r"[&+@=%×°<>/#]",
    ]),
    re.IGNORECASE,
)


def cardinal(n: int) -> str:
    """English words of a whole number: ``cardinal(1994)`` -> ``"one thousand nine hundred
    ninety-four"``; negative numbers start with ``"minus"``."""
    if n < 0:
        return "minus " + cardinal(-n)
    if n >= _DIGITWISE_FROM:
        return _digits(str(n))
    if n < 20:
        return _ONES[n]
    if n < 100:
        tens, ones = divmod(n, 10)
        return _TENS[tens] + (f"-{_ONES[ones]}" if ones else "")
    if n < 1000:
        hundreds, rest = divmod(n, 100)
        return f"{_ONES[hundreds]} hundred" + (f" {cardinal(rest)}" if rest else "")
    for size, name in _SCALES:
        if n >= size:
            high, rest = divmod(n, size)
            return f"{cardinal(high)} {name}" + (f" {cardinal(rest)}" if rest else "")
    raise AssertionError(n)  # unreachable: every n >= 1000 has a scale


def ordinal(n: int) -> str:
    """English ordinal words: ``ordinal(21)`` -> ``"twenty-first"``."""
    words = cardinal(n)
    head, sep, last = words.rpartition("-") if "-" in words.split(" ")[-1] else \
        words.rpartition(" ")
    if last in _ORDINAL_WORDS:
        last = _ORDINAL_WORDS[last]
    elif last.endswith("y"):
        last = last[:-1] + "ieth"
    else:
        last += "th"
    return head + sep + last


def year(n: int) -> str:
    """A year as it is said: ``year(1994)`` -> ``"nineteen ninety-four"``, ``year(1900)`` ->
    ``"nineteen hundred"``, ``year(2005)`` -> ``"two thousand five"``."""
    if not 1000 <= n <= 9999 or 2000 <= n <= 2009 or n % 1000 == 0:
        return cardinal(n)
    high, low = divmod(n, 100)
    if low == 0:
        return f"{cardinal(high)} hundred"
    if low < 10:
        return f"{cardinal(high)} oh {_ONES[low]}"
    return f"{cardinal(high)} {cardinal(low)}"


def _digits(text: str) -> str:
    return " ".join(_ONES[int(d)] for d in text if d.isdigit())


def _plural(words: str) -> str:
    """Plural of the last word of a number (``"nineteen ninety"`` -> ``"nineteen nineties"``)."""
    if words.endswith("y"):
        return words[:-1] + "ies"
    if words.endswith("x"):
        return words + "es"
    return words + "s"


def _is_year(digits: str) -> bool:
    value = int(digits)
    return len(digits) == 4 and (1100 <= value <= 1999 or 2010 <= value <= 2099)


def number_words(text: str, *, years: bool = True) -> str:
    """Words of a written number: ``"1,000"``, ``"2.5"``, ``".5"``, ``"007"``, ``"1994"``.

    Parameters
    ----------
    text : str
        Digits with optional thousands commas and decimal part.
    years : bool
        Read a plain four-digit number from 1100-1999 or 2010-2099 as a year.
    """
    whole, _, fraction = text.replace(",", "").partition(".")
    if not whole:
        words = "point " + _digits(fraction)
        return words
    if len(whole) > 1 and whole.startswith("0"):
        words = _digits(whole)
    elif years and not fraction and "," not in text and _is_year(whole):
        words = year(int(whole))
    else:
        words = cardinal(int(whole))
    if fraction:
        words += " point " + _digits(fraction)
    return words


def _money(amount: str, sign: str, scale: str | None) -> str:
    one, many, cent, cents = _CURRENCY[sign]
    whole, _, fraction = amount.replace(",", "").partition(".")
    if scale:
        return f"{number_words(amount, years=False)} {_SCALE_WORDS[scale.lower()]} {many}"
    if len(fraction) == 2:
        value, sub = int(whole or "0"), int(fraction)
        parts = []
        if value or not sub:
            parts.append(f"{cardinal(value)} {one if value == 1 else many}")
        if sub:
            parts.append(f"{cardinal(sub)} {cent if sub == 1 else cents}")
        return " and ".join(parts)
    words = number_words(amount, years=False)
    return f"{words} {one if amount == '1' else many}"


def _fraction(num: int, den: int) -> str:
    if den == 0:
        return f"{cardinal(num)} slash {cardinal(den)}"
    if den == 1:
        return f"{cardinal(num)} over one"
    name = "half" if den == 2 else "quarter" if den == 4 else ordinal(den)
    if num == 1:
        return f"one {name}"
    return f"{cardinal(num)} {'halves' if den == 2 else name + 's'}"


def _clock(hour: int, minute: int) -> str:
    if minute == 0:
        return f"{cardinal(hour)} o'clock"
    if minute < 10:
        return f"{cardinal(hour)} oh {_ONES[minute]}"
    return f"{cardinal(hour)} {cardinal(minute)}"


def _spoken(m: re.Match[str]) -> str:
    g = m.groupdict()
    if g["money"]:
        return _money(g["amount"], g["money"], g["scale"])
    if g["money2"]:
        return _money(g["amount2"], g["money2"], None)
    if g["hour"]:
        return _clock(int(g["hour"]), int(g["minute"]))
    if g["num"]:
        return _fraction(int(g["num"]), int(g["den"]))
    if g["ord"]:
        return ordinal(int(g["ord"].replace(",", "")))
    if g["decade"]:
        digits = g["decade"]
        return _plural(year(int(digits)) if len(digits) == 4 else cardinal(int(digits)))
    if g["number"]:
        words = number_words(g["number"], years=not g["percent"] and not g["sign"])
        sign = g["sign"]
        if sign in ("-", "−"):
            words = "minus " + words
        elif sign == "+":
            words = "plus " + words
        return words + (" percent" if g["percent"] else "")
    token = m.group(0)
    if token == "#":  # only matched before a digit
        return "number"
    return _SYMBOLS[token]


def normalize_text(text: str) -> tuple[str, list[tuple[str, str]]]:
    """Spell out the numbers and symbols of ``text``.

    Returns
    -------
    text : str
        The text with every number and symbol replaced by words (surrounded by spaces, so that
        ``"3D"`` becomes ``"three D"``), whitespace collapsed.
    replacements : list of (str, str)
        ``(written, spoken)`` for each replacement, in order.
    """
    replacements: list[tuple[str, str]] = []

    def replace(m: re.Match[str]) -> str:
        spoken = _spoken(m)
        replacements.append((m.group(0).strip(), spoken))
        return f" {spoken} "

    out = _PATTERN.sub(replace, text)
    if not replacements:
        return text, []
    out = re.sub(r"[ \t]+", " ", out)
    return re.sub(r" ([,.;:!?)\]])", r"\1", out).strip(), replacements
