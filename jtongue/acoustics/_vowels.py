"""Reference vowel formants: Hillenbrand et al. (1995) means of American English vowels.

J. Hillenbrand, L. A. Getty, M. J. Clark and K. Wheeler, "Acoustic characteristics of
American English vowels", J. Acoust. Soc. Am. 97(5), 3099-3111 (1995), Table V: average
F1, F2, F3 (Hz) at steady state of 45 men and 48 women reading /hVd/ words.
"""

from __future__ import annotations

import numpy as np

#: ARPAbet -> (F1, F2, F3) Hz, men's averages.
HILLENBRAND_MEN: dict[str, tuple[float, float, float]] = {
    "IY": (342, 2322, 3000), "IH": (427, 2034, 2684), "EY": (476, 2089, 2691),
    "EH": (580, 1799, 2605), "AE": (588, 1952, 2601), "AA": (768, 1333, 2522),
    "AO": (652, 997, 2538), "OW": (497, 910, 2459), "UH": (469, 1122, 2434),
    "UW": (378, 997, 2343), "AH": (623, 1200, 2550), "ER": (474, 1379, 1710),
}
#: ARPAbet -> (F1, F2, F3) Hz, women's averages.
HILLENBRAND_WOMEN: dict[str, tuple[float, float, float]] = {
    "IY": (437, 2761, 3372), "IH": (483, 2365, 3053), "EY": (536, 2530, 3047),
    "EH": (731, 2058, 2979), "AE": (669, 2349, 2972), "AA": (936, 1551, 2815),
    "AO": (781, 1136, 2824), "OW": (555, 1035, 2828), "UH": (519, 1225, 2827),
    "UW": (459, 1105, 2735), "AH": (753, 1426, 2933), "ER": (523, 1588, 1929),
}


def nearest_vowel(f1_hz: float, f2_hz: float, *, means=None) -> tuple[str, float]:
    """The vowel whose mean (men's or women's, Hillenbrand 1995) is nearest in the log
    F1-F2 plane: ``(ARPAbet, distance)`` with the distance in natural-log units."""
    tables = means if means is not None else (HILLENBRAND_MEN, HILLENBRAND_WOMEN)
    best, dist = "", np.inf
    x = np.log([f1_hz, f2_hz])
    for table in tables:
        for name, f in table.items():
            d = float(np.linalg.norm(x - np.log(f[:2])))
            if d < dist:
                best, dist = name, d
    return best, dist
