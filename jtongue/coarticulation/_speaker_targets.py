"""Tongue targets of one speaker: vowels are its poses, consonants its constrictions in context.

* **Vowels.**  A vowel the speaker has a pose for (a joint fit's shapes, e.g. the bundled
  speaker's IY IH EH AE AA UH UW) *is* that pose.  Any other vowel (or a diphthong's nucleus or
  glide) is the speaker's :class:`~jtongue.coarticulation.VowelSpace` over those poses in
  *pose rows* (tip, angles, stretches, width scale; :mod:`jtongue.speaker._rows`): an affine map
  of the chart position plus the anchors' residuals interpolated barycentrically, exact at the
  anchors.  Every target then gets the speaker's volume through its widths.  No compression
  formula is applied: the stretches of the speaker's poses are the compression its contours
  show (the old §4.1 formula, :func:`~jtongue.coarticulation.apply_compression`, belongs to
  the :class:`~jtongue.coarticulation.TongueTargets` of free-standing presets).
* **Consonants** (:data:`jtongue.speaker.CONSONANT_PLACES`: stops, nasals, affricates and /l/
  in contact, fricatives and approximants with their gap) are
  :func:`jtongue.speaker.solve_constriction` at their place, as a minimal change from the body
  they are made on: the rest pose moved towards the vowel context by the place's
  deformability (:attr:`CoarticulationConfig.tongue_deformability`; 1 would be the vowel
  itself).  The solve is local; when it misses from the body it is run again from the
  constriction of the same place made on the rest pose, and when that misses too, the rest
  pose's constriction (which is in contact) is the target and :attr:`SpeakerTargets.fallbacks`
  names the consonant and its context.
* **No target.**  Bilabials, labiodentals, /w/ and /h/ leave the tongue free (``None``).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache

import jax.numpy as jnp
import numpy as np

from .. import presets
from .._errors import InputError
from ..geometry import Palate
from ..model import ShapeParams
from ..speaker import CONSONANT_PLACES, Pose, Speaker, solve_constriction_from
from ..speaker._rows import clip_rows, param_rows, pose_rows
from ..speech import INVENTORY
from ._config import CoarticulationConfig
from ._tongue import VowelSpace, vowel_coordinates


def pose_row(pose: Pose) -> np.ndarray:
    """The 9 numbers of a pose (:data:`jtongue.speaker._rows.POSE_ROW` order)."""
    return np.concatenate([np.asarray(pose.tip, dtype=float),
                           np.asarray(pose.angles, dtype=float),
                           np.asarray(pose.stretch, dtype=float),
                           [float(pose.width_scale)]])


def row_pose(row: np.ndarray) -> Pose:
    """The pose of a row of 9 numbers."""
    r = np.asarray(row, dtype=float)
    return Pose(r[0:2], r[2:5], r[5:8], float(r[8]))


#: A point counts as inside a virtual palate up to this excess (mm), as in pass 1.
_INSIDE_MM = 1e-6
_BISECTIONS = 14


class SpeakerTargets:
    """Per-phoneme tongue targets of one :class:`~jtongue.Speaker` (see the module notes).

    Parameters
    ----------
    speaker : Speaker, optional
        Default: the bundled speaker, :func:`jtongue.presets.speaker`.
    config : CoarticulationConfig, optional
    palate : Palate, optional
        Replaces the speaker's palate (the contacts are solved against it).

    Attributes
    ----------
    speaker : Speaker
    palate : Palate
    neutral : (23,) array
        The rest pose's shape parameters (the speaker's pose ``"rest"``, else
        :meth:`Speaker.rest_pose`), with the speaker's volume.
    fallbacks : list of str
        Consonants (``"T after/before IY"``) whose constriction in context missed and that
        took the rest pose's constriction instead.
    """

    kind = "speaker"

    def __init__(self, speaker: Speaker | None = None, *,
                 config: CoarticulationConfig | None = None,
                 palate: Palate | None = None) -> None:
        speaker = presets.speaker() if speaker is None else speaker
        if not isinstance(speaker, Speaker):
            raise InputError(f"speaker must be a jtongue.Speaker, got {type(speaker).__name__}")
        if palate is not None:
            if not isinstance(palate, Palate):
                raise InputError(f"palate must be a jtongue.Palate, got "
                                 f"{type(palate).__name__}")
            speaker = Speaker(speaker.anatomy, {n: speaker.pose(n) for n in speaker.names},
                              palate, name=speaker.name, volume_scale=speaker.volume_scale)
        self.speaker = speaker
        self.palate = speaker.palate
        self.config = config if config is not None else CoarticulationConfig()
        vowels = [n for n in speaker.names if n in INVENTORY and INVENTORY[n].is_vowel]
        if len(vowels) < 3:
            raise InputError(f"speaker {speaker.name!r} has {len(vowels)} vowel poses "
                             f"({', '.join(vowels) or 'none'}); speech needs at least 3 "
                             "(ARPAbet names, e.g. IY AA UW)")
        self.vowel_names = tuple(vowels)
        self.space = VowelSpace({n: pose_row(speaker.pose(n)) for n in vowels})
        rest = speaker.pose("rest") if "rest" in speaker else speaker.rest_pose()
        self.neutral_row = pose_row(rest)
        self.neutral = self.flat(self.neutral_row)[0]
        self.neutral_params = ShapeParams.from_vector(jnp.asarray(self.neutral))
        self.fallbacks: list[str] = []
        self._cache: dict[tuple, np.ndarray] = {}

    # -- rows <-> parameters ----------------------------------------------------------
    @property
    def anatomy(self):
        return self.speaker.anatomy

    def rows(self, params) -> np.ndarray:
        """Pose rows (N, 9) of flat parameter rows (N, 23) of this speaker."""
        return pose_rows(self.anatomy, params)

    def flat(self, rows) -> np.ndarray:
        """Flat parameter rows (N, 23) of pose rows (N, 9), with the speaker's volume."""
        return self.speaker.keep_volume(param_rows(self.anatomy, clip_rows(rows)))

    # -- vowels -----------------------------------------------------------------------
    def vowel(self, phoneme: str, part: str = "") -> np.ndarray:
        """Target vector of a vowel (or a diphthong's nucleus/glide)."""
        key = ("V", phoneme, part)
        if key not in self._cache:
            name = phoneme if part == "" else INVENTORY[phoneme].glide if part == "glide" \
                else ""
            if name and name in self.speaker:
                row = pose_row(self.speaker.pose(name))
            else:
                row = self.space.vector(*vowel_coordinates(phoneme, part))
            self._cache[key] = self.flat(row)[0]
        return self._cache[key]

    # -- consonants -------------------------------------------------------------------
    def has_target(self, phoneme: str) -> bool:
        """True for vowels and the consonants made by a constriction."""
        p = INVENTORY[phoneme]
        return p.is_vowel or phoneme in CONSONANT_PLACES

    def deformability(self, phoneme: str) -> float:
        key = "R" if phoneme == "R" else INVENTORY[phoneme].place
        return float(self.config.tongue_deformability.get(key, 0.0))

    def _rest_pose_of(self, phoneme: str, place: str, gap: float) -> Pose:
        """The consonant's constriction on the rest pose: the speaker's own pose of that name
        when it has one (the bundled speaker's consonants are), else solved."""
        if phoneme in self.speaker:
            return self.speaker.pose(phoneme)
        key = ("rest", place, gap)
        if key not in self._cache:
            r = solve_constriction_from(self.speaker, place, row_pose(self.neutral_row), gap,
                                        self._place_poses(place))
            self._cache[key] = r.pose
            if not r.converged:
                self.fallbacks.append(f"{phoneme} on the rest pose ({r.message})")
        return self._cache[key]

    def _place_poses(self, place: str) -> list[Pose]:
        return [self.speaker.pose(p) for p, (pl, _) in CONSONANT_PLACES.items()
                if pl == place and p in self.speaker]

    def consonant(self, phoneme: str, context: np.ndarray | None = None) -> np.ndarray:
        """Target vector of a consonant whose vowel context is ``context`` (or none)."""
        place, gap = CONSONANT_PLACES[phoneme]
        d = self.deformability(phoneme) if context is not None else 0.0
        ctx = self.neutral_row if context is None else self.rows(context)[0]
        body = self.neutral_row + d * (ctx - self.neutral_row)
        key = ("C", place, gap, tuple(np.round(body, 9)))
        if key in self._cache:
            return self._cache[key]
        pose = self._rest_pose_of(phoneme, place, gap)
        if d > 0 and np.max(np.abs(body - self.neutral_row)) > 1e-9:
            result = solve_constriction_from(self.speaker, place, row_pose(body), gap,
                                             [pose, *self._place_poses(place)])
            if result.converged:
                pose = result.pose
            else:
                self.fallbacks.append(f"{phoneme} in context ({result.message})")
        self._cache[key] = self.flat(pose_row(pose))[0]
        return self._cache[key]

    # -- any phoneme ------------------------------------------------------------------
    def target(self, phoneme: str, *, part: str = "",
               context: np.ndarray | None = None) -> np.ndarray | None:
        """Target vector (FIELDS order) of a phoneme, or ``None`` if it has no tongue target."""
        if phoneme not in INVENTORY:
            raise InputError(f"unknown phoneme {phoneme!r}")
        if not self.has_target(phoneme):
            return None
        if INVENTORY[phoneme].is_vowel:
            return self.vowel(phoneme, part)
        return self.consonant(phoneme, context)

    def params(self, phoneme: str, **kwargs) -> ShapeParams | None:
        """:meth:`target` as :class:`ShapeParams`."""
        v = self.target(phoneme, **kwargs)
        return None if v is None else ShapeParams.from_vector(jnp.asarray(v))

    def clearances(self) -> tuple[float, float]:
        """The largest virtual-palate margins (mm) that hold the median and the lateral
        skeleton points of every shape of the speaker (every pose but the rest), up to 1.5
        thicknesses: pass 1's margins, so that it moves no frame whose skeleton is as far
        inside as the speaker's own shapes."""
        if "clearances" not in self._cache:
            from ..geometry._penetration import _excess
            from ..model import skeleton

            names = [n for n in self.speaker.names if n != "rest"]
            rows = self.flat(np.stack([pose_row(self.speaker.pose(n)) for n in names]))
            P = skeleton(ShapeParams.from_vector(jnp.asarray(rows)))
            a = self.anatomy
            top = 1.5 * float(a.rho / a.V0)

            def inside(m: float, points: slice) -> bool:
                ex = np.asarray(_excess(self.palate.virtual(m), P[:, points]))
                return bool(np.all(ex <= _INSIDE_MM))

            out = []
            for points in (slice(0, 4), slice(4, 10)):
                lo, hi = 0.0, top  # the largest margin that keeps every shape inside
                if inside(hi, points):
                    lo = hi
                for _ in range(_BISECTIONS):
                    if hi - lo < 0.01:
                        break
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if inside(mid, points) else (lo, mid)
                out.append(lo)
            self._cache["clearances"] = (out[0], out[1])
        return self._cache["clearances"]

    def info(self) -> Mapping[str, object]:
        """What the tracks record about the speaker (name, volume, thickness, palate)."""
        from ..speaker._speaker import palate_to_dict

        a = self.anatomy
        return {"name": self.speaker.name, "volume_mm3": self.speaker.volume_mm3,
                "volume_estimate_mm3": self.speaker.volume_estimate_mm3,
                "thickness_mm": float(a.rho / a.V0), "palate": palate_to_dict(self.palate),
                "clearance_mm": list(self.clearances())}


@lru_cache(maxsize=4)
def default_speaker_targets() -> SpeakerTargets:
    """Targets of the bundled speaker with the default config (cached; call
    ``default_speaker_targets.cache_clear()`` after the presets change)."""
    return SpeakerTargets()
