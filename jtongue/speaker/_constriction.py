"""Consonants from contact: the constriction at a place of the speaker's palate, as a minimal
change of a vowel pose (Öhman's consonant superposed on the vowel).

A place is a stretch of the palate around its landmark (:attr:`Palate.landmarks`): from half
way to the landmark in front to half way to the one behind.  The constriction solve moves the
nine pose variables (:mod:`jtongue.speaker._variables`) from the vowel ``context`` so that

* the smallest gap between the place and the tongue, a soft minimum over points along the
  place (the effective distance ``rho / f - rho / V0`` of each point to the surface, exact at
  contact), equals ``gap_mm`` (0: contact, for stops, nasals and laterals; a narrow gap for
  fricatives);
* the articulator is the right one: the tip and blade (the anterior segment) for the dental,
  alveolar and postalveolar places, the body (the middle and dorsal segments) for the palatal,
  velar and uvular ones;
* no point of the midsagittal outline lies outside the palate (a smooth penalty);
* the volume stays the speaker's (the width scale takes up the change, as in the joint fit);
* and the tongue changes as little as possible: a pull of every median skeleton point to its
  place in the vowel, weakest at the tip and strongest at the root (:data:`CHANGE_WEIGHTS_PER_MM`).

Where along the place the contact falls is the solver's choice: the closest part of the
place to the vowel's tongue moves least, so a velar stop after /i/ (body fronted) closes
further forward than after /u/ (body retracted).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from .._padding import bucket
from ..geometry import Palate, dorsal_outline
from ..geometry._outline import nearest_on_polyline, outline_points
from ..model import MIDSAGITTAL_TOPOLOGY, ShapeParams, field_analytic, skeleton
from ._anatomy import Pose, host_pose_params, skeleton_params
from ._variables import (
    anatomy_from_v,
    half_width_residual,
    pose_from_u,
    pose_of_u,
    u_from_pose,
    v_from_anatomy,
    volume_estimate,
)

if TYPE_CHECKING:
    from ._speaker import Speaker

#: The places of articulation: the palate landmark at their centre and the articulator.
PLACES: Mapping[str, tuple[str, str]] = {
    "dental": ("incisor", "tip"),
    "alveolar": ("alveolar", "tip"),
    "postalveolar": ("postalveolar", "tip"),
    "palatal": ("palatal", "body"),
    "velar": ("velar", "body"),
    "uvular": ("uvular", "body"),
}
_ORDER = ("incisor", "alveolar", "postalveolar", "palatal", "velar", "uvular")

#: The consonants (ARPAbet) whose tongue is a constriction: place and gap (mm).  Stops, nasals,
#: affricates and the lateral close (0 mm); fricatives leave a narrow channel (1 mm: a sibilant
#: groove of a few square millimetres); the approximants a wide one.  Bilabials, labiodentals,
#: /w/ and /h/ are not here: they keep the vowel's tongue.
CONSONANT_PLACES: Mapping[str, tuple[str, float]] = {
    "T": ("alveolar", 0.0), "D": ("alveolar", 0.0), "N": ("alveolar", 0.0),
    "L": ("alveolar", 0.0), "S": ("alveolar", 1.0), "Z": ("alveolar", 1.0),
    "TH": ("dental", 1.0), "DH": ("dental", 1.0),
    "SH": ("postalveolar", 1.0), "ZH": ("postalveolar", 1.0),
    "CH": ("postalveolar", 0.0), "JH": ("postalveolar", 0.0),
    "R": ("postalveolar", 4.0), "Y": ("palatal", 3.0),
    "K": ("velar", 0.0), "G": ("velar", 0.0), "NG": ("velar", 0.0),
}

#: Points sampled along a place.
PLACE_POINTS = 15
#: Softness (mm) of the minimum over the place's points.
SOFT_MIN_MM = 0.05
CONTACT_WEIGHT = 10.0
#: A constriction is reached when the gap at the place is within this of the one asked and no
#: point of the section lies further outside the palate.
CONTACT_TOL_MM = 0.3
ARTICULATOR_WEIGHT = 3.0
PENETRATION_WEIGHT = 30.0
#: Softness (mm) of the penetration penalty.
PENETRATION_SOFTNESS_MM = 0.03
VOLUME_WEIGHT = 50.0
#: Pull of each median skeleton point (tip, vl1, vl2, root) towards its place in the vowel,
#: per mm: only the root, held by the hyoid and the jaw (stronger pulls on the other points
#: made the solve stall between contact and penetration on Maeda's speaker).
CHANGE_WEIGHTS_PER_MM = (0.0, 0.0, 0.0, 0.01)
#: Pull per unit of every pose variable (10 mm of tip, about 0.4 rad of an angle, 23 % of
#: stretch): weak, so the constriction is reached, but what it does not need stays the
#: vowel's.
CHANGE_WEIGHT = 0.05


@dataclass(frozen=True)
class Constriction:
    """Outcome of :func:`solve_constriction`.

    Attributes
    ----------
    params : ShapeParams
        The constriction's shape.
    pose : Pose
    place, gap_mm
        As asked.
    achieved_gap_mm : float
        Smallest distance between the place (its stretch of the palate) and the model's
        midsagittal section; negative when the section crosses the palate there.
    contact_mm : (2,) array
        The point of the place closest to the tongue.
    max_penetration_mm : float
        Largest excess of the midsagittal section over the palate (<= 0: inside).
    volume_mm3 : float
        Mesh volume (1 mm marching cubes) of :attr:`params`.
    converged : bool
    message : str
    """

    params: ShapeParams
    pose: Pose
    place: str
    gap_mm: float
    achieved_gap_mm: float
    contact_mm: np.ndarray
    max_penetration_mm: float
    volume_mm3: float
    converged: bool
    message: str


def place_points(palate: Palate, place: str, n: int = PLACE_POINTS) -> np.ndarray:
    """``n`` points (n, 2) along the stretch of ``palate`` that ``place`` names, front to back:
    from half way to the landmark in front to half way to the one behind (the first and last
    places reach their landmark's own half width beyond it), projected onto the palate."""
    if place not in PLACES:
        raise InputError(f"unknown place {place!r}; use one of {', '.join(PLACES)}")
    marks = palate.landmarks
    pts = np.array([np.asarray(marks[k], dtype=float) for k in _ORDER])
    i = _ORDER.index(PLACES[place][0])
    lo = 0.5 * (pts[i] + pts[i - 1]) if i > 0 else pts[0]
    hi = 0.5 * (pts[i] + pts[i + 1]) if i < len(pts) - 1 else pts[i] + 0.5 * (pts[i] - pts[i - 1])
    half = n // 2
    front = lo + (pts[i] - lo) * np.linspace(0.0, 1.0, half + 1)[:, None]
    back = pts[i] + (hi - pts[i]) * np.linspace(0.0, 1.0, n - half)[1:, None]
    chord = np.concatenate([front, back])
    return _onto_palate(palate, chord)


@jax.jit
def _onto_palate_jit(palate: Palate, pts):
    grad = jax.vmap(jax.grad(lambda p: palate.midsagittal_excess(p[None])[0]))
    x = pts
    for _ in range(6):
        ex = palate.midsagittal_excess(x)
        g = grad(x)
        g2 = jnp.maximum(jnp.sum(g * g, axis=1), 1e-12)
        x = x - jnp.where((jnp.abs(ex) < 50.0)[:, None], (ex / g2)[:, None] * g, 0.0)
    return x


@jax.jit
def _excess_jit(palate: Palate, pts):
    return palate.midsagittal_excess(pts)


def midsagittal_excess(palate: Palate, pts: np.ndarray) -> np.ndarray:
    """:meth:`Palate.midsagittal_excess` of any number of points, compiled once per padded
    size (powers of two)."""
    pts = np.asarray(pts, dtype=float)
    n = len(pts)
    padded = np.empty((bucket(n, 64), 2))
    padded[:n] = pts
    padded[n:] = pts[-1]
    return np.asarray(_excess_jit(palate, jnp.asarray(padded)))[:n]


def _onto_palate(palate: Palate, pts: np.ndarray) -> np.ndarray:
    """Newton steps of ``pts`` along the gradient of the palate's excess onto its boundary."""
    return np.asarray(_onto_palate_jit(palate, jnp.asarray(pts, dtype=float)))


def _segment_distance(q, a, b):
    ab = b - a
    t = jnp.clip(jnp.dot(q - a, ab) / jnp.maximum(jnp.dot(ab, ab), 1e-12), 0.0, 1.0)
    d = q - (a + t * ab)
    return jnp.sqrt(jnp.dot(d, d) + 1e-12)


def _residuals(u, args):
    (u_ctx, v, rho, coronal, palate, place_pts, gap, vol_target, tip_articulator) = args
    L, W, V0, _ = anatomy_from_v(v, rho, coronal)
    tip, angles, stretch, width = pose_from_u(u)
    vec = skeleton_params(L, W, coronal, rho, V0, tip, angles, stretch, width)
    params = ShapeParams.from_vector(vec)
    P = skeleton(params)
    t = rho / V0
    # gap: soft minimum over the place's points of the effective distance to the surface
    q3 = jnp.concatenate([place_pts, jnp.zeros_like(place_pts[:, :1])], axis=1)
    f = field_analytic(P, rho, q3, MIDSAGITTAL_TOPOLOGY)
    g = rho / jnp.maximum(f, 1e-30) - t
    soft = -SOFT_MIN_MM * jax.nn.logsumexp(-g / SOFT_MIN_MM)
    r_contact = CONTACT_WEIGHT * (soft - gap)
    # the articulator: the contact point lies next to the anterior segment (tip places) or
    # next to the middle and dorsal segments (body places)
    w = jax.nn.softmax(-g / SOFT_MIN_MM)
    contact = w @ place_pts
    v2 = P[:4, :2]
    d_tip = _segment_distance(contact, v2[0], v2[1])
    d_body = jnp.minimum(_segment_distance(contact, v2[1], v2[2]),
                         _segment_distance(contact, v2[2], v2[3]))
    d_art = jnp.where(tip_articulator, d_tip, d_body)
    reach = t + gap + 2.0
    r_art = ARTICULATOR_WEIGHT * 0.5 * jax.nn.softplus((d_art - reach) / 0.5)
    # nowhere through the palate
    outline, _ = outline_points(P, rho, V0, MIDSAGITTAL_TOPOLOGY)
    ex = palate.midsagittal_excess(outline)
    s = PENETRATION_SOFTNESS_MM
    r_pen = PENETRATION_WEIGHT * s * jax.nn.softplus(ex / s) / math.sqrt(outline.shape[0])
    # the speaker's volume
    r_vol = VOLUME_WEIGHT * (jnp.log(volume_estimate(P, rho, V0)) - jnp.log(vol_target))
    r_width = half_width_residual(P, t)
    r_change = CHANGE_WEIGHT * (u - u_ctx)
    P_ctx = skeleton(ShapeParams.from_vector(skeleton_params(
        L, W, coronal, rho, V0, *pose_from_u(u_ctx))))
    r_points = (jnp.asarray(CHANGE_WEIGHTS_PER_MM)[:, None] * (P[:4, :2] - P_ctx[:4, :2])).ravel()
    return jnp.concatenate([r_contact[None], r_art[None], r_pen, r_vol[None], r_width[None],
                            r_change, r_points])


def _solve_traced(u0, args):
    import optimistix as optx

    solver = optx.LevenbergMarquardt(rtol=1e-5, atol=1e-5)
    sol = optx.least_squares(_residuals, solver, u0, args=args, max_steps=400, throw=False)
    return sol.value, sol.result._value, sol.stats["num_steps"]


def _traced_sources() -> list:
    """The sources the constriction program is traced from (its export is keyed by them)."""
    from pathlib import Path

    from .. import geometry, model

    here = Path(__file__).parent
    return (sorted(Path(model.__file__).parent.glob("*.py"))
            + sorted(Path(geometry.__file__).parent.glob("*.py"))
            + [here / "_constriction.py", here / "_variables.py", here / "_anatomy.py"])


_PROGRAM = None


def _solve(u0, args):
    """The constriction solve, compiled once per process from its export (tracing the
    solver costs some 20 s, loading the export milliseconds: :mod:`jtongue._export`)."""
    global _PROGRAM
    if _PROGRAM is None:
        from .._export import exported_function

        _PROGRAM = exported_function(_solve_traced, "speaker_programs", _traced_sources())
    return _PROGRAM(u0, args)


def solve_constriction(speaker: Speaker, place: str, context: str | ShapeParams | Pose,
                       gap_mm: float = 0.0, *, start: Pose | None = None) -> Constriction:
    """The constriction at ``place`` of the speaker's palate as a minimal change from
    ``context``.

    Parameters
    ----------
    speaker : Speaker
    place : {"dental", "alveolar", "postalveolar", "palatal", "velar", "uvular"}
    context : str, Pose or ShapeParams
        A pose name of the speaker (a vowel), a pose, or parameters (taken to the closest pose
        of the speaker's anatomy).
    gap_mm : float
        0 for contact; the width of the channel otherwise (a fricative's 1 mm).
    start : Pose, optional
        Where the solve starts (default: the context).  The solve is local: from a context far
        from the place it may stop in a minimum short of contact, and starting from a nearby
        constriction (the same place in another context) reaches it more often.

    Returns
    -------
    Constriction
        Failure is a value (``converged`` False, ``message``); never NaN.
    """
    from ..tessellate import tessellate

    if place not in PLACES:
        raise InputError(f"unknown place {place!r}; use one of {', '.join(PLACES)}")
    try:
        gap = float(gap_mm)
    except (TypeError, ValueError):
        gap = math.nan
    if not (math.isfinite(gap) and 0.0 <= gap <= 20.0):
        raise InputError(f"gap_mm must be a number of mm in [0, 20], got {gap_mm!r}")
    if isinstance(context, str):
        pose = speaker.pose(context)
    elif isinstance(context, Pose):
        pose = context
    elif isinstance(context, ShapeParams):
        pose = speaker.pose_of(context)
    else:
        raise InputError(f"context must be a pose name, a Pose or ShapeParams, got "
                         f"{type(context).__name__}")
    anatomy = speaker.anatomy
    pts = place_points(speaker.palate, place)
    u_ctx = u_from_pose(pose)
    vol_target = speaker.volume_mm3 / speaker.volume_scale
    v = v_from_anatomy(anatomy, vol_target)
    args = (jnp.asarray(u_ctx), jnp.asarray(v), jnp.asarray(float(anatomy.rho)),
            jnp.asarray(np.asarray(anatomy.coronal, dtype=float)), speaker.palate,
            jnp.asarray(pts), jnp.asarray(gap), jnp.asarray(vol_target),
            jnp.asarray(PLACES[place][1] == "tip"))
    u0 = u_ctx if start is None else u_from_pose(start)
    u, code, steps = _solve(jnp.asarray(u0), args)
    u = np.asarray(u)
    finite = bool(np.all(np.isfinite(u)))
    if not finite:
        u = u_ctx
    new_pose = pose_of_u(u)
    params = host_pose_params(anatomy, new_pose)
    section = dorsal_outline(params)
    ex = midsagittal_excess(speaker.palate, section)
    # gap at the place: distance from each place point to the section, negative inside it
    d = nearest_on_polyline(pts, section)[0]
    j = int(np.argmin(d))
    achieved = float(d[j])
    if float(np.max(ex)) > 0 and achieved < 0.05:
        achieved = -float(np.max(ex))
    volume = float(tessellate(params, spacing_mm=1.0).volume)
    reached = abs(achieved - gap) <= CONTACT_TOL_MM and float(np.max(ex)) <= CONTACT_TOL_MM
    kept = abs(volume / speaker.volume_mm3 - 1.0) <= 0.02
    converged = finite and int(code) == 0 and reached and kept
    if not finite:
        message = "solver produced non-finite values; returning the context"
    elif not reached:
        message = (f"the constriction missed: gap {achieved:.2f} mm at the place (asked "
                   f"{gap:g} mm), penetration {float(np.max(ex)):.2f} mm")
    elif not kept:
        message = f"the volume changed by {100 * (volume / speaker.volume_mm3 - 1):+.1f} %"
    elif int(code) != 0:
        message = f"constriction solve stopped without converging after {int(steps)} steps"
    else:
        message = "converged"
    return Constriction(params=params, pose=new_pose, place=place, gap_mm=gap,
                        achieved_gap_mm=achieved, contact_mm=pts[j],
                        max_penetration_mm=float(np.max(ex)), volume_mm3=volume,
                        converged=converged, message=message)


def solve_constriction_from(speaker: Speaker, place: str, context: str | ShapeParams | Pose,
                            gap_mm: float = 0.0, starts=()) -> Constriction:
    """:func:`solve_constriction` from the context, then from each pose of ``starts`` (nearby
    constrictions: the same place in another context or another consonant of the place)
    until one converges; the first that converges, else the one closest to its gap."""
    best = None
    tried: list[np.ndarray] = []
    for start in (None, *starts):
        if start is not None:  # the same start twice solves the same problem twice
            u = u_from_pose(start)
            if any(np.allclose(u, t, rtol=0, atol=1e-9) for t in tried):
                continue
            tried.append(u)
        r = solve_constriction(speaker, place, context, gap_mm, start=start)
        if r.converged:
            return r
        miss = abs(r.achieved_gap_mm - r.gap_mm) + max(r.max_penetration_mm, 0.0)
        if best is None or miss < best[0]:
            best = (miss, r)
    return best[1]


def consonant(speaker: Speaker, phoneme: str, context: str | ShapeParams) -> ShapeParams | None:
    """The tongue of consonant ``phoneme`` (ARPAbet) after/before vowel ``context``: its
    constriction (:data:`CONSONANT_PLACES`), or ``None`` for a consonant that keeps the vowel's
    tongue (bilabials, labiodentals, /w/, /h/)."""
    key = phoneme.upper().rstrip("012")
    if key not in CONSONANT_PLACES:
        return None
    place, gap = CONSONANT_PLACES[key]
    return solve_constriction(speaker, place, context, gap).params
