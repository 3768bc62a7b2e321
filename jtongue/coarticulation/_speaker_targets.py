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

import jax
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
from ._tongue import PhonemeTargets, VowelSpace, vowel_coordinates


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


def context_label(phoneme: str, part: str = "") -> str:
    """``"AO"``, or ``"EY.nucleus"`` for a diphthong's part."""
    return phoneme if not part else f"{phoneme}.{part}"


def context_pose_name(place: str, gap: float, vowel: str) -> str:
    """Name of a speaker pose holding the constriction at ``place`` (with ``gap``) made on
    ``vowel``, e.g. ``"velar:0@IY"``."""
    return f"{place}:{gap:g}@{vowel}"


#: A constriction interpolated over the vowel chart is taken when its gap is within this of
#: the one asked and it crosses the palate nowhere by more (mm), after rigid moves.
_CHECK_TOL_MM = 0.2
_CHECK_MOVES = 3


def check_constriction(speaker: Speaker, place: str, gap: float, pose: Pose) -> Pose | None:
    """``pose`` moved rigidly (its tip) until its gap at ``place`` is ``gap`` and it crosses
    the palate nowhere, within :data:`_CHECK_TOL_MM`; ``None`` when that fails."""
    from ..geometry import dorsal_outline
    from ..geometry._outline import nearest_on_polyline
    from ..speaker import PLACES, place_points
    from ..speaker._anatomy import host_pose_params
    from ..speaker._constriction import midsagittal_excess

    pts = place_points(speaker.palate, place)
    # away from the tongue at the place: the rigid move closes or opens the gap along it
    outward = -np.asarray(speaker.palate.landmark_normal(PLACES[place][0]), dtype=float)
    outward = outward / max(float(np.linalg.norm(outward)), 1e-12)
    tip = np.asarray(pose.tip, dtype=float)
    for _ in range(_CHECK_MOVES + 1):
        moved = Pose(tip, pose.angles, pose.stretch, pose.width_scale)
        section = dorsal_outline(host_pose_params(speaker.anatomy, moved))
        ex = float(np.max(midsagittal_excess(speaker.palate, section)))
        d = nearest_on_polyline(pts, section)[0]
        j = int(np.argmin(d))
        achieved = -ex if (ex > 0 and d[j] < 0.05) else float(d[j])
        if abs(achieved - gap) <= _CHECK_TOL_MM and ex <= _CHECK_TOL_MM:
            return moved
        tip = tip + (achieved - gap) * outward
    return None


#: A point counts as inside a virtual palate up to this excess (mm), as in pass 1.
_INSIDE_MM = 1e-6
#: Margins tried at once, and refinements of the bracket: 1.5 thicknesses / 31^2, ~0.03 mm.
_GRID = 32
_REFINEMENTS = 2


@jax.jit
def _inside_margins(palate, P, margins):
    """For each margin (M,): whether every median point (column 0) and every lateral point
    (column 1) of the skeletons ``P`` (N, 10, 3) lies inside the palate shrunk by it."""
    from ..geometry._penetration import _excess

    def one(m):
        virt = palate.virtual(m)
        ex = _excess(virt, P)
        return jnp.stack([jnp.all(ex[:, :4] <= _INSIDE_MM), jnp.all(ex[:, 4:] <= _INSIDE_MM)])

    return jax.vmap(one)(margins)


class SpeakerTargets(PhonemeTargets):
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
        # vowel targets by their bytes -> (the speaker's pose name or "", chart position)
        self._contexts: dict[bytes, tuple[str, tuple[float, float]]] = {}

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
            self._contexts[self._cache[key].tobytes()] = (context_label(phoneme, part),
                                                          vowel_coordinates(phoneme, part))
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

    def _body(self, phoneme: str, ctx_row: np.ndarray | None) -> tuple[np.ndarray, float]:
        d = self.deformability(phoneme) if ctx_row is not None else 0.0
        ctx = self.neutral_row if ctx_row is None else ctx_row
        return self.neutral_row + d * (ctx - self.neutral_row), d

    def consonant(self, phoneme: str, context: np.ndarray | None = None) -> np.ndarray:
        """Target vector of a consonant whose vowel context is ``context`` (or none)."""
        place, gap = CONSONANT_PLACES[phoneme]
        body, d = self._body(phoneme, None if context is None else self.rows(context)[0])
        key = ("C", place, gap, tuple(np.round(body, 9)))
        if key in self._cache:
            return self._cache[key]
        pose = self._rest_pose_of(phoneme, place, gap)
        if d > 0 and np.max(np.abs(body - self.neutral_row)) > 1e-9:
            pose = self._in_context(phoneme, place, gap, body, context, pose)
        self._cache[key] = self.flat(pose_row(pose))[0]
        return self._cache[key]

    def _in_context(self, phoneme: str, place: str, gap: float, body: np.ndarray,
                    context: np.ndarray, rest: Pose) -> Pose:
        """The constriction on ``body``: from the speaker's context table when it has one
        (exact for its vowels, interpolated over the vowel chart and checked for others),
        else solved."""
        table = self._table_space(place, gap)
        found = self._contexts.get(np.asarray(context, dtype=float).tobytes())
        start = None
        if found is not None:
            entry = context_pose_name(place, gap, found[0])
            if entry in self.speaker and self._default_deformability():
                return self.speaker.pose(entry)
        if table is not None and found is not None:
            candidate = row_pose(table.vector(*found[1]))
            checked = check_constriction(self.speaker, place, gap, candidate)
            if checked is not None:
                return checked
            start = candidate
        starts = [p for p in (start, rest) if p is not None] + self._place_poses(place)[:1]
        result = solve_constriction_from(self.speaker, place, row_pose(body), gap, starts)
        if result.converged:
            return result.pose
        self.fallbacks.append(f"{phoneme} in context ({result.message})")
        return rest

    def _table_space(self, place: str, gap: float) -> VowelSpace | None:
        """The speaker's constrictions at ``place`` on its vowels, as a vowel space (``None``
        when the speaker has no complete table, or the config's deformability is not the one
        the table was made with)."""
        key = ("table", place, gap)
        if key not in self._cache:
            names = [context_pose_name(place, gap, v) for v in self.vowel_names]
            self._cache[key] = (VowelSpace({v: pose_row(self.speaker.pose(n)) for v, n in
                                            zip(self.vowel_names, names, strict=True)})
                                if self._default_deformability()
                                and all(n in self.speaker for n in names) else None)
        return self._cache[key]

    def _default_deformability(self) -> bool:
        """Whether the config's deformabilities are those a context table is made with."""
        return (dict(self.config.tongue_deformability)
                == dict(CoarticulationConfig().tongue_deformability))

    def contexts(self) -> list[tuple[str, str]]:
        """Every vowel context of the inventory: ``(phoneme, part)``, a diphthong's nucleus
        and glide separately."""
        out = []
        for name, p in INVENTORY.items():
            if p.is_vowel:
                out += [(name, "nucleus"), (name, "glide")] if p.kind == "diphthong" \
                    else [(name, "")]
        return out

    def context_table(self) -> dict[str, Pose]:
        """The constriction of every place and gap of :data:`CONSONANT_PLACES` on every vowel
        context of the inventory (:meth:`contexts`; its body moved by the place's
        deformability), by :func:`context_pose_name`: what :meth:`consonant` looks up instead
        of solving.  A constriction that misses is left out (the pipeline then interpolates
        or solves it when needed)."""
        out: dict[str, Pose] = {}
        combos = {}
        for phoneme, (place, gap) in CONSONANT_PLACES.items():
            combos.setdefault((place, gap), phoneme)
        for (place, gap), phoneme in combos.items():
            rest = self._rest_pose_of(phoneme, place, gap)
            previous = None
            for vowel, part in self.contexts():
                body, _ = self._body(phoneme, self.rows(self.vowel(vowel, part))[0])
                starts = [p for p in (rest, previous) if p is not None]
                r = solve_constriction_from(self.speaker, place, row_pose(body), gap, starts)
                if r.converged:
                    name = context_pose_name(place, gap, context_label(vowel, part))
                    out[name] = previous = r.pose
        return out


    def clearances(self) -> tuple[float, float]:
        """The largest virtual-palate margins (mm) that hold the median and the lateral
        skeleton points of every shape of the speaker (every pose but the rest), up to 1.5
        thicknesses: pass 1's margins, so that it moves no frame whose skeleton is as far
        inside as the speaker's own shapes."""
        if "clearances" not in self._cache:
            from ..model import skeleton
            from ..speaker._rows import param_rows

            names = [n for n in self.speaker.names if n != "rest"]
            # the poses as stored (their widths are within ~1 % of the kept volume's)
            rows = param_rows(self.anatomy, np.stack([pose_row(self.speaker.pose(n))
                                                      for n in names]))
            P = skeleton(ShapeParams.from_vector(jnp.asarray(rows)))
            a = self.anatomy
            lo, hi = 0.0, 1.5 * float(a.rho / a.V0)
            found = np.zeros(2)
            bounds = np.array([[lo, hi], [lo, hi]])
            for _ in range(_REFINEMENTS):  # a grid of margins, then a finer one in the bracket
                out = []
                for k in range(2):
                    grid = np.linspace(bounds[k, 0], bounds[k, 1], _GRID)
                    ok = np.asarray(_inside_margins(self.palate, P, jnp.asarray(grid)))[:, k]
                    good = np.flatnonzero(ok)
                    if good.size == 0:
                        out.append((bounds[k, 0], bounds[k, 0]))
                        continue
                    i = int(good[-1]) if np.all(ok[: good[-1] + 1]) else int(
                        np.flatnonzero(~ok)[0] - 1)
                    i = max(i, 0)
                    out.append((grid[i], grid[min(i + 1, _GRID - 1)]))
                bounds = np.array(out)
                found = bounds[:, 0]
            self._cache["clearances"] = (float(found[0]), float(found[1]))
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
