"""Seven figure-4 style midsagittal vowel outlines, drawn independently of the tongue model.

The paper's figure 4 (adapted from Ladefoged, *A Course in Phonetics*) overlays the tongue
outlines of seven English vowels; the figure itself is lost.  These outlines stand in for it:
each is a smooth curve through hand-placed control points, traced from the root near the
epiglottis over the dorsum to the tip, in the project frame (mm, origin at the upper incisal
edge, x anterior, y up) under :meth:`jtongue.Palate.default` (dome centre (-30, -15), radius
37 mm, so its top is at y = 22; lingual face of the upper incisors from (-1, 0) up and back).

Where the control points come from
----------------------------------
They are placed by hand to follow the textbook articulatory description of these vowels
(Ladefoged, *A Course in Phonetics*, ch. 1 and 4: the vowel chart and the midsagittal
tracings of English vowels; the cardinal-vowel tongue positions of Daniel Jones).  They are
not measured from any published tracing, and nothing is sampled from the jtongue model.

* **Height** sets how close the highest point of the dorsum comes to the roof of the mouth
  (vertical gap to the dome): 3.5 mm for /i/, 8.5 mm /ɪ/, 12.7 mm /ɛ/, 17.4 mm /æ/, 22 mm /ɑ/
  on the front-low side; 6.0 mm /u/ and 10.5 mm /ʊ/ under the soft palate.
* **Backness** sets where that highest point lies: under the hard palate for the front
  vowels (x = -21 mm /i/, -25 /ɪ/, -27 /ɛ/, -31 /æ/), under the soft palate for the back
  vowels (x = -37 mm /u/, -40 /ʊ/, -39 /ɑ/, whose low, flat dorsum peaks far back).
* **Root position** follows tongue height for front vowels (the higher the front of the
  tongue, the further forward the root, widening the pharynx: most posterior point of the
  root x = -57.5 mm /i/, -60.5 /ɪ/, -66.8 /ɛ/, -70.3 /æ/) and is retracted furthest for /ɑ/
  (x = -73.2 mm, close to the posterior pharyngeal wall at about x = -75 mm) -- the pharyngeal
  constriction of open back vowels.  The high back /u/ keeps an advanced root (-62.7 mm), the
  lax /ʊ/ a less advanced one (-65.0 mm).  From front to back the roots are ordered
  i, ɪ, u, ʊ, ɛ, æ, ɑ, about 2.5 mm apart, as in overlaid X-ray tracings where the roots fan out.
* **Tip**: behind the incisors for the front vowels (x = -2.5 .. -7 mm, y = -1 .. -5.5 mm),
  withdrawn and lowered for the back vowels (x = -9 .. -9.5 mm).
* **Root end**: every tracing starts at the vallecula above the epiglottis, y = -35.5 ..
  -38.5 mm, i.e. 57.5-60.5 mm below the palate top, with the small forward hook a tracer draws
  there.

Every outline lies inside the default palate (checked by the tests); the back of the dome
meets the pharynx at (-67, -15), so the retracted roots of /æ/ and /ɑ/ pass it within
0.2-1.2 mm.

A tracing is also not perfectly smooth: each outline carries a small, fixed "hand" wobble
(normal offsets below 0.4 mm, wavelengths 12-40 mm, tapered to zero at both ends, per-vowel
phases from the fixed seed :data:`WOBBLE_SEED`).  The wobble is part of the ground truth; it is
there so that nothing in the data looks like the piecewise-smooth surface of the soft-object
model.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from jtongue import InputError

#: The seven vowels in the paper's figure-4 order: number, ARPAbet, IPA, key word.
FIGURE4_VOWELS: tuple[tuple[int, str, str, str], ...] = (
    (1, "IY", "i", "heed"),
    (2, "IH", "ɪ", "hid"),
    (3, "EH", "ɛ", "head"),
    (4, "AE", "æ", "had"),
    (5, "AA", "ɑ", "father"),
    (6, "UH", "ʊ", "good"),
    (7, "UW", "u", "food"),
)

#: ARPAbet names in figure-4 order.
VOWEL_ORDER: tuple[str, ...] = tuple(v[1] for v in FIGURE4_VOWELS)

#: Control points (x, y) in mm, root -> tip, per vowel (see the module docstring for why).
CONTROL_POINTS: dict[str, tuple[tuple[float, float], ...]] = {
    # high front: dorsum 3.5 mm under the hard palate, root well forward, tip at the incisors
    "IY": ((-56.0, -36.5), (-57.5, -30.0), (-57.0, -22.0), (-55.0, -13.5), (-51.5, -4.5),
           (-45.5, 4.5), (-35.5, 12.0), (-25.5, 16.5), (-16.0, 16.5), (-9.0, 11.5),
           (-4.5, 4.5), (-2.5, -1.0)),
    # high-mid front: a little lower and further back than /i/
    "IH": ((-58.5, -37.5), (-60.5, -31.0), (-60.0, -23.0), (-58.5, -14.5), (-55.0, -5.5),
           (-48.5, 3.0), (-38.0, 9.5), (-26.5, 12.8), (-17.0, 11.8), (-10.0, 7.5),
           (-6.0, 2.0), (-4.0, -2.5)),
    # low-mid front: root behind that of /u/ and /ʊ/
    "EH": ((-63.5, -38.0), (-66.5, -31.0), (-66.5, -24.0), (-64.8, -16.5), (-62.3, -10.5),
           (-57.0, -5.0), (-51.0, 0.5), (-41.0, 6.5), (-30.0, 9.0), (-19.5, 7.5),
           (-12.0, 3.0), (-7.5, -1.5), (-5.5, -4.0)),
    # low front: flat, low dorsum, root drawn back towards the pharynx
    "AE": ((-66.0, -38.0), (-69.0, -31.5), (-70.0, -24.0), (-66.8, -17.5), (-64.5, -11.5),
           (-58.5, -5.5), (-46.5, 1.0), (-33.0, 4.5), (-22.0, 3.0), (-14.0, -1.0),
           (-9.5, -4.0), (-7.0, -5.5)),
    # low back: root on the pharyngeal wall, highest part far back and low
    "AA": ((-68.5, -38.5), (-72.0, -33.0), (-73.0, -26.0), (-70.3, -20.3), (-66.2, -14.0),
           (-63.0, -9.5), (-56.0, -5.8), (-46.0, -2.2), (-37.0, -1.2), (-27.0, -2.8),
           (-18.5, -4.5), (-12.5, -6.0), (-9.0, -6.0)),
    # mid back: raised towards the soft palate, root neutral
    "UH": ((-61.5, -36.5), (-64.5, -31.0), (-64.5, -24.0), (-63.0, -17.0), (-60.8, -11.0),
           (-58.0, -3.5), (-52.0, 5.0), (-42.5, 9.8), (-32.0, 9.5), (-23.0, 6.0),
           (-16.0, 1.5), (-11.5, -1.5), (-9.5, -3.5)),
    # high back: dorsum 6 mm under the soft palate, root advanced
    "UW": ((-59.5, -35.5), (-62.5, -30.0), (-62.0, -22.0), (-60.5, -15.0), (-58.5, -9.0),
           (-55.0, 0.5), (-48.0, 10.5), (-39.5, 15.0), (-30.5, 14.0), (-21.5, 9.0),
           (-15.0, 4.0), (-11.0, 0.0), (-9.0, -2.0)),
}  # fmt: skip

#: Seed of the per-vowel hand wobble (fixed: the outlines are data, not a random draw).
WOBBLE_SEED = 19940601

#: Wobble components: (wavelength mm, amplitude mm).
_WOBBLE = ((40.0, 0.18), (23.0, 0.12), (12.0, 0.06))


def _resolve(name: str) -> str:
    key = str(name).upper()
    if key in CONTROL_POINTS:
        return key
    for _, arpa, ipa, word in FIGURE4_VOWELS:
        if name in (ipa, word):
            return arpa
    raise InputError(
        f"unknown vowel {name!r}; valid names are {list(VOWEL_ORDER)} "
        f"(or the IPA symbols / key words of figure 4)"
    )


def _spline(points: np.ndarray, n: int = 4000) -> np.ndarray:
    """Dense samples of a centripetal cubic spline through ``points`` (no overshoot loops)."""
    d = np.sqrt(np.linalg.norm(np.diff(points, axis=0), axis=1))
    t = np.concatenate([[0.0], np.cumsum(d)])
    spline = CubicSpline(t, points, bc_type="natural")
    return spline(np.linspace(0.0, t[-1], n))


def resample_polyline(points: np.ndarray, spacing_mm: float) -> np.ndarray:
    """Points at equal arc-length steps of about ``spacing_mm`` along a polyline (ends kept)."""
    points = np.asarray(points, dtype=np.float64)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(round(s[-1] / spacing_mm)) + 1)
    target = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(target, s, points[:, k]) for k in range(2)])


def _wobble(dense: np.ndarray, key: str) -> np.ndarray:
    """Offset the dense curve along its normal by the fixed per-vowel hand wobble."""
    rng = np.random.default_rng([WOBBLE_SEED, VOWEL_ORDER.index(key)])
    tangent = np.gradient(dense, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    # Taper to zero at both ends so the end points stay where the control points put them.
    taper = np.sqrt(np.clip(np.sin(np.pi * s / s[-1]), 0.0, None))
    offset = sum(a * np.sin(2 * np.pi * s / wl + rng.uniform(0, 2 * np.pi)) for wl, a in _WOBBLE)
    return dense + (taper * offset)[:, None] * normal


def vowel_outline(name: str, *, spacing_mm: float = 0.5) -> np.ndarray:
    """The midsagittal outline of one figure-4 vowel, root -> tip.

    Parameters
    ----------
    name : str
        ARPAbet name (``"IY"``), IPA symbol (``"i"``) or key word (``"heed"``).
    spacing_mm : float
        Arc-length step of the returned points, mm.

    Returns
    -------
    (N, 2) float64 array, mm
        Points of the outline in the project frame; first the root end, last the tip.
    """
    if not (np.isfinite(spacing_mm) and spacing_mm > 0):
        raise InputError(f"spacing_mm must be a positive number of mm, got {spacing_mm}")
    key = _resolve(name)
    dense = _wobble(_spline(np.asarray(CONTROL_POINTS[key], dtype=np.float64)), key)
    return resample_polyline(dense, spacing_mm)


def vowel_outlines(*, spacing_mm: float = 0.5) -> dict[str, np.ndarray]:
    """All seven outlines in figure-4 order, keyed by ARPAbet name (see :func:`vowel_outline`)."""
    return {key: vowel_outline(key, spacing_mm=spacing_mm) for key in VOWEL_ORDER}


def arc_length(points: np.ndarray) -> float:
    """Length of a polyline, mm."""
    return float(np.linalg.norm(np.diff(np.asarray(points), axis=0), axis=1).sum())
