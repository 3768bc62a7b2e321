"""Tongue targets: one :class:`~jtongue.ShapeParams` per phoneme (paper §4.1, §6, §7).

* **Vowels.**  The seven preset vowels (``jtongue.presets``: IY IH EH AE AA UH UW, whatever
  values the preset file holds) are anchors in the IPA vowel space (height, backness).  Any
  other vowel is a least-squares affine map of the anchors in the flat parameter vector
  (:meth:`ShapeParams.as_vector`) plus the anchors' residuals interpolated barycentrically
  (Delaunay triangles of the anchors; outside their hull the residual of the closest hull
  point): exact at the anchors, continuous, linear outside.
* **Compression (§4.1).**  The median lengths then follow a compression model relative to the
  neutral tongue: ``l_i = l_i,neutral * (1 - kappa_i)``, with ``kappa`` a function of vowel
  height for vowels (middle segment most compressed; high vowels compress the anterior segment,
  open vowels the middle and dorsal ones) and a smaller ``kappa`` for consonants.  The point
  ``vl1`` is kept where the source shape has it, so a compressed anterior segment pulls the tip
  back (retraction).  ``CoarticulationConfig.compression_strength`` blends this with the source
  lengths.
* **Consonants.**  By place of articulation: the tip (dental, alveolar, /l/), the blade
  (postalveolar, /r/), the front dorsum (palatal) or the back dorsum (velar, /w/) is brought
  to a contact site on the palate, so that the tongue *surface* (the iso-surface ``f = V0``,
  measured along the contact normal) reaches the site plus a manner-dependent depth.  A site is
  read against the palate's named places (:attr:`jtongue.Palate.landmarks`), so that it means
  the same place on the default half-sphere and on a speaker's traced outline (see
  :func:`contact_point`).  A small least-squares solve over the tip position and the three
  median angles keeps the root near the body reference and the angles near its angles; the
  body reference is the neutral tongue moved towards the vowel context by the consonant's
  deformability.  Contact targets may penetrate the palate by the contact depth on purpose:
  penetration avoidance is applied later, by the animation pipeline.
* **No target.**  Bilabials (P B M), labiodentals (F V) and /h/ leave the tongue free (``None``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial import ConvexHull, Delaunay, QhullError

from .. import presets
from .._errors import InputError
from ..geometry import UNBOUNDED_MM, Palate
from ..geometry._palate import DOME_LANDMARK_DEGREES
from ..model import (
    FIELD_INFO,
    FIELDS,
    GROUPS,
    KINDS,
    ShapeParams,
    field_from_skeleton,
    skeleton,
)
from ..speech import INVENTORY
from ._config import CoarticulationConfig, ContactSite

#: Field index in the flat vector.
IDX: dict[str, int] = {name: i for i, name in enumerate(FIELDS)}

#: Groups of shape parameters that move together (each median segment has its own velocity):
#: the :attr:`~jtongue.model.FieldInfo.group` column of :data:`jtongue.model.FIELD_INFO`, in
#: the order of :data:`jtongue.model.GROUPS`; within a group the median-chain fields come
#: first, then the lateral lengths and the elevations (the order of
#: :data:`jtongue.model.KINDS`).  The models move them in pose/form coordinates
#: (:mod:`~jtongue.coarticulation`), where the ``x0 y0 a1`` slots hold the centroid and mean
#: direction of the median chain: then ``position`` and ``orientation`` are the rigid pose of
#: the skeleton in the sagittal plane and the other groups its form.
TONGUE_GROUPS: dict[str, tuple[str, ...]] = {
    group: tuple(f.name for f in sorted((f for f in FIELD_INFO.values() if f.group == group),
                                        key=lambda f: KINDS.index(f.kind)))
    for group in GROUPS
}
#: The groups that make the rigid pose, and their fields (FIELDS order).
POSE_GROUPS: tuple[str, ...] = ("position", "orientation")
POSE_FIELDS: tuple[str, ...] = tuple(f.name for f in FIELD_INFO.values()
                                     if f.group in POSE_GROUPS)

#: Places whose consonants leave the tongue free.
NO_TONGUE_PLACES = frozenset({"bilabial", "labiodental", "glottal"})

#: The seven preset vowels and their IPA chart positions.
ANCHOR_VOWELS = ("IY", "IH", "EH", "AE", "AA", "UH", "UW")


def vowel_coordinates(phoneme: str, part: str = "") -> tuple[float, float]:
    """(height, backness) of a vowel, of a diphthong's nucleus, or of its glide."""
    p = INVENTORY[phoneme]
    if not p.is_vowel:
        raise InputError(f"{phoneme} is not a vowel")
    if part == "glide" and p.glide:
        p = INVENTORY[p.glide]
    return float(p.height), float(p.backness)


class VowelSpace:
    """Vowel shapes as a function of (height, backness) from anchor shapes.

    Parameters
    ----------
    anchors : {name: ShapeParams or array}
        At least three vowels that are not collinear in the vowel space: shape parameters, or
        any rows of numbers of one length (a speaker's pose rows).
    coords : {name: (height, backness)}, optional
        Their positions; by default from the inventory.
    """

    def __init__(self, anchors: Mapping[str, ShapeParams],
                 coords: Mapping[str, tuple[float, float]] | None = None) -> None:
        names = list(anchors)
        if len(names) < 3:
            raise InputError(f"vowel space needs at least 3 anchor vowels, got {names}")
        self.names = tuple(names)
        self.points = np.array([(coords or {}).get(n) or vowel_coordinates(n) for n in names],
                               dtype=float)
        self.vectors = np.stack([np.asarray(anchors[n].as_vector() if hasattr(
            anchors[n], "as_vector") else anchors[n], dtype=float) for n in names])
        design = np.column_stack([np.ones(len(names)), self.points])
        self.affine, *_ = np.linalg.lstsq(design, self.vectors, rcond=None)
        self.residuals = self.vectors - design @ self.affine
        try:
            self._tri = Delaunay(self.points)
            self._hull = ConvexHull(self.points)
        except QhullError as exc:
            raise InputError(f"vowel anchors {names} are collinear in the vowel space") from exc

    def vector(self, height: float, backness: float) -> np.ndarray:
        """Flat parameter vector (FIELDS order) of the vowel at (height, backness)."""
        q = np.array([height, backness], dtype=float)
        base = np.concatenate([[1.0], q]) @ self.affine
        return base + self._residual(q)

    def _residual(self, q: np.ndarray) -> np.ndarray:
        simplex = int(self._tri.find_simplex(q))
        if simplex < 0:
            q = self._closest_on_hull(q)
            simplex = int(self._tri.find_simplex(q, tol=1e-9))
            if simplex < 0:  # on the boundary up to rounding: nudge towards the centroid
                q = q + 1e-9 * (self.points.mean(axis=0) - q)
                simplex = int(self._tri.find_simplex(q, tol=1e-7))
        transform = self._tri.transform[simplex]
        b = transform[:2] @ (q - transform[2])
        weights = np.append(b, 1.0 - b.sum())
        return weights @ self.residuals[self._tri.simplices[simplex]]

    def _closest_on_hull(self, q: np.ndarray) -> np.ndarray:
        best, best_d = q, math.inf
        for i, j in self._hull.simplices:
            a, b = self.points[i], self.points[j]
            t = np.clip(np.dot(q - a, b - a) / max(np.dot(b - a, b - a), 1e-300), 0.0, 1.0)
            c = a + t * (b - a)
            d = float(np.sum((q - c) ** 2))
            if d < best_d:
                best, best_d = c, d
        return best


# ---------------------------------------------------------------------- compression (§4.1)
def median_lengths(vector: np.ndarray) -> np.ndarray:
    """(l1, l2, l3) of a flat vector (mm)."""
    return np.asarray(vector)[..., [IDX["l1"], IDX["l2"], IDX["l3"]]]


def compression_of(phoneme: str, part: str, config: CoarticulationConfig) -> np.ndarray:
    """Model compression ``kappa`` of (l1, l2, l3) for a phoneme (0 = neutral length)."""
    if INVENTORY[phoneme].is_vowel:
        h = min(max(vowel_coordinates(phoneme, part)[0], 0.0), 1.0)
        return (np.asarray(config.vowel_compression_base)
                + np.asarray(config.vowel_compression_high) * h
                + np.asarray(config.vowel_compression_low) * (1.0 - h))
    return np.asarray(config.consonant_compression, dtype=float)


def _unit(theta: float) -> np.ndarray:
    return np.array([-math.cos(theta), math.sin(theta)])


def apply_compression(vector: np.ndarray, kappa: np.ndarray, neutral: np.ndarray, *,
                      strength: float) -> np.ndarray:
    """Set the median lengths to the compression model, keeping ``vl1`` in place."""
    v = np.array(vector, dtype=float)
    old = median_lengths(v)
    model = median_lengths(neutral) * (1.0 - np.asarray(kappa))
    new = (1.0 - strength) * old + strength * model
    a1 = v[IDX["a1"]]
    vl1 = np.array([v[IDX["x0"]], v[IDX["y0"]]]) + old[0] * _unit(a1)
    tip = vl1 - new[0] * _unit(a1)
    v[IDX["x0"]], v[IDX["y0"]] = tip
    v[IDX["l1"]], v[IDX["l2"]], v[IDX["l3"]] = new
    return v


# ---------------------------------------------------------------------- contact solve
_SOLVED = [IDX["x0"], IDX["y0"], IDX["a1"], IDX["a2"], IDX["a3"]]


@jax.jit
def _contact_residual(theta, base, aim, normal, root, tip, angles_ref, edge, fraction, weights,
                      bound, teeth):
    """Residuals of the contact solve (see :func:`solve_contact`)."""
    v = base.at[jnp.array(_SOLVED)].set(theta)
    params = ShapeParams.from_vector(v)
    points = skeleton(params)
    med = points[:4, :2]
    # The tongue surface passes through the aimed point: the field there equals V0.  Divided
    # by the gradient of a point charge at the surface distance rho/V0 (|grad f| = V0^2/rho),
    # this is about the signed distance in mm.
    aim3 = jnp.concatenate([aim, jnp.zeros(1)])[None, :]
    f = field_from_skeleton(points, params.rho, aim3)
    signed = (f[0] - params.V0) * params.rho / params.V0**2
    # The named part of the median (tip, blade, dorsum) is the one under the aimed point.
    part = med[edge] + fraction * (med[edge + 1] - med[edge])
    under = aim - (params.rho / params.V0) * normal
    # The tip stays near its reference unless it makes the contact (edge 0).
    tip_weight = jnp.where(edge == 0, 0.0, weights[4])
    index = jnp.arange(4)
    free = (index != edge) & (index != edge + 1)
    # Median points off the contact edge keep their surface inside the palate: a soft
    # one-sided penalty on how far each lies beyond the palate shrunk by the surface offset.
    # The contact edge is held back too where it would go through the teeth, unless the teeth
    # are the site (teeth[8]).
    held = free | (teeth[8] > 0)
    if isinstance(bound, Palate):
        # An outline palate: its signed distance (the ends set no bound: UNBOUNDED_MM).  The
        # teeth are the outline in front of the alveolar place (teeth = that place, the
        # outline's forward direction there, surface offset, the flag).
        beyond = jnp.maximum(bound.midsagittal_excess(med) + teeth[4], 0.0)
        excess = jnp.where(free, beyond, 0.0)
        front = (med - teeth[0:2]) @ teeth[2:4] > 0
        through = jnp.where(front & held & ~free, beyond, 0.0)
    else:
        # The sphere palate: its dome (bound = centre x, centre y, radius - surface offset),
        # above the centre ...
        rel = med - bound[:2]
        dist = jnp.sqrt(jnp.sum(rel**2, axis=1) + 1e-12)
        excess = jnp.where((rel[:, 1] > 0) & free, jnp.maximum(dist - bound[2], 0.0), 0.0)
        # ... and its teeth strip (teeth = incisal edge, into-mouth normal, up, height,
        # surface offset).
        rel_t = med - teeth[0:2]
        into = rel_t @ teeth[2:4]
        along = rel_t @ teeth[4:6]
        near = (along > -teeth[7]) & (along < teeth[6] + teeth[7]) & held
        through = jnp.where(near, jnp.maximum(teeth[7] - into, 0.0), 0.0)
    return jnp.concatenate([
        weights[0] * signed[None],
        weights[1] * (part - under),
        weights[2] * (med[3] - root),
        tip_weight * (med[0] - tip),
        weights[3] * (theta[2:] - angles_ref),
        weights[0] * excess,
        weights[0] * through,
    ])


@jax.jit
def _ray_field(vector, origin, direction, steps):
    """Field along ``origin + s * direction`` for the distances ``steps`` (mm)."""
    params = ShapeParams.from_vector(vector)
    pts2 = origin[None, :] + steps[:, None] * direction[None, :]
    pts = jnp.concatenate([pts2, jnp.zeros((steps.shape[0], 1))], axis=1)
    return field_from_skeleton(skeleton(params), params.rho, pts)


_RAY_STEPS = np.linspace(0.0, 30.0, 601)


def surface_distance(vector: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> float:
    """Distance (mm) from an inside point along a sagittal direction to the surface f = V0."""
    f = np.asarray(_ray_field(jnp.asarray(vector), jnp.asarray(origin, dtype=float),
                              jnp.asarray(direction, dtype=float), jnp.asarray(_RAY_STEPS)))
    v0 = float(vector[IDX["V0"]])
    outside = np.nonzero(f < v0)[0]
    if outside.size == 0:
        return float(_RAY_STEPS[-1])
    k = int(outside[0])
    if k == 0:
        return 0.0
    f0, f1 = f[k - 1], f[k]
    s0, s1 = _RAY_STEPS[k - 1], _RAY_STEPS[k]
    return float(s0 + (f0 - v0) / (f0 - f1) * (s1 - s0))


#: The dome landmarks, front to back, and their angles on the sphere palate (degrees about
#: its centre): the scale on which a dome site's ``where`` is read, for any palate.
_DOME_SCALE: tuple[tuple[str, float], ...] = tuple(
    sorted(DOME_LANDMARK_DEGREES.items(), key=lambda item: item[1]))
#: Below this |sin| of the angle between two landmark normals the piece between the landmarks
#: is taken as straight (the sphere palate's teeth strip has one normal).
_PARALLEL = 1e-9
#: A point is on the palate when its midsagittal excess is below this, mm.
_ON_PALATE_MM = 1e-9
_ONTO_STEPS = 12


def _site_landmarks(site: ContactSite) -> tuple[str, str, float]:
    """The two neighbouring landmarks a contact site is read between, and how far along.

    Returns ``(first, second, t)``: the site lies the fraction ``t`` of the way from landmark
    ``first`` to landmark ``second`` (0 and 1: on them; outside [0, 1]: beyond them).
    ``"teeth"``: from ``incisor`` to ``alveolar``, ``t = where`` (the teeth strip's height
    from the incisal edge to the gum on the sphere palate).  ``"dome"``: ``where`` (degrees) on
    the scale of the dome landmarks' angles on the sphere palate
    (``DOME_LANDMARK_DEGREES``: postalveolar 60, palatal 80, velar 112, uvular 140), between
    the two that bracket it, linear in the angle (before the first or after the last pair:
    extrapolated on it).
    """
    if site.surface == "teeth":
        return "incisor", "alveolar", float(site.where)
    if site.surface == "dome":
        deg = float(site.where)
        for (a, da), (b, db) in zip(_DOME_SCALE[:-1], _DOME_SCALE[1:], strict=True):
            if deg <= db or b == _DOME_SCALE[-1][0]:
                return a, b, (deg - da) / (db - da)
    raise InputError(f"ContactSite.surface must be 'teeth' or 'dome', got {site.surface!r}")


def _between(pa: np.ndarray, na: np.ndarray, pb: np.ndarray, nb: np.ndarray,
             t: float) -> tuple[np.ndarray, np.ndarray]:
    """Point and inward unit normal the fraction ``t`` of the way from landmark a to b.

    Where the normals turn, the piece is the spiral about the meeting point ``c`` of the two
    normal lines: its normal turns at a constant rate from ``na`` to ``nb`` and its distance
    from ``c`` changes linearly.  Through two places on a circle with the circle's normals
    (the sphere palate's dome), that is the circle itself, ``t`` linear in the angle.  Where
    the normals are parallel, or the two distances have opposite signs (an inflection
    between), the piece is the straight segment.
    """
    d = pb - pa
    cross = float(na[0] * nb[1] - na[1] * nb[0])
    if abs(cross) > _PARALLEL:
        ra = float(d[0] * nb[1] - d[1] * nb[0]) / cross  # pa + ra * na = pb + rb * nb = c
        rb = float(d[0] * na[1] - d[1] * na[0]) / cross
        if ra * rb > 0:
            ang = t * math.atan2(cross, float(na @ nb))
            cos, sin = math.cos(ang), math.sin(ang)
            n = np.array([cos * na[0] - sin * na[1], sin * na[0] + cos * na[1]])
            return pa + ra * na - (ra + t * (rb - ra)) * n, n
    n = na + t * (nb - na)
    return pa + t * d, n / max(float(np.linalg.norm(n)), 1e-12)


def _onto(palate: Palate, point: np.ndarray, inward: np.ndarray) -> np.ndarray:
    """``point`` moved along ``inward`` onto the palate's midsagittal boundary.

    The piece between two landmarks (:func:`_between`) follows a traced outline only
    approximately; the palate's signed distance puts the point on it (Newton steps: the
    distance changes by about -1 mm per mm along an inward direction).  Left where it is
    where the palate sets no bound (beyond an outline's ends).
    """
    p = np.asarray(point, dtype=float)
    for _ in range(_ONTO_STEPS):
        ex = float(palate.midsagittal_excess(jnp.asarray(p[None]))[0])
        if ex <= 0.5 * UNBOUNDED_MM or abs(ex) < _ON_PALATE_MM:
            break
        p = p + ex * inward
    return p


def contact_point(site: ContactSite, palate: Palate) -> tuple[np.ndarray, np.ndarray]:
    """Sagittal contact point (mm) and the outward normal (away from the tongue) there.

    Read against the palate's named places (:attr:`Palate.landmarks` and
    :meth:`Palate.landmark_normal`), so that a site means the same place on either kind of
    palate: a site on a landmark is that landmark and its normal; a site between two
    landmarks (``"teeth"``: incisor -> alveolar, ``where`` the fraction; ``"dome"``: ``where``
    degrees on the scale of the sphere palate's dome landmarks, see :func:`_site_landmarks`)
    lies on the piece between them that turns with their normals (:func:`_between`).  On the
    sphere palate that piece is the teeth strip or the dome itself: the point of the strip at
    that fraction of its height, or of the dome at that angle about its centre (also beyond
    the landmarks).  On an outline palate the piece only follows the outline (within 1.7 mm
    on Maeda's speaker) and the point is moved onto it along the piece's normal, unless the
    outline sets no bound there (beyond its ends).

    Parameters
    ----------
    site : ContactSite
    palate : Palate
        Either kind (sphere or outline).

    Returns
    -------
    point : (2,) array, mm
    normal : (2,) unit array
        Pointing away from the tongue (out of the mouth).

    Raises
    ------
    InputError
        An unknown ``site.surface``.
    """
    a, b, t = _site_landmarks(site)
    if t == 0.0 or t == 1.0:
        name = a if t == 0.0 else b
        return (np.array(palate.landmarks[name], dtype=float),
                -np.asarray(palate.landmark_normal(name), dtype=float))
    marks = palate.landmarks
    pa, pb = np.asarray(marks[a], dtype=float), np.asarray(marks[b], dtype=float)
    na = np.asarray(palate.landmark_normal(a), dtype=float)
    nb = np.asarray(palate.landmark_normal(b), dtype=float)
    point, inward = _between(pa, na, pb, nb, t)
    if palate.kind == "outline":  # the sphere's pieces are its strip and its dome themselves
        point = _onto(palate, point, inward)
    return point, -inward


def _teeth(palate: Palate, offset: float, site: ContactSite) -> np.ndarray:
    """The teeth of :func:`_contact_residual`, from the palate's landmarks.

    Sphere palate: its teeth strip -- from the ``incisor`` landmark along the palate there
    (perpendicular to its inward normal) up to the ``alveolar`` landmark.  Outline palate: the
    outline in front of the ``alveolar`` landmark (the lingual face of the incisor and the
    ridge), given by that place and the outline's forward direction there.  Last, whether the
    contact edge is held back too (1: the site is not on the teeth).
    """
    marks = palate.landmarks
    hold = 0.0 if site.surface == "teeth" else 1.0
    if palate.kind == "outline":
        into = np.asarray(palate.landmark_normal("alveolar"), dtype=float)
        # The outline runs posterior -> anterior with the tongue on its right.
        forward = np.array([-into[1], into[0]])
        return np.array([*np.asarray(marks["alveolar"], dtype=float), *forward, offset, hold])
    edge = np.asarray(marks["incisor"], dtype=float)
    into = np.asarray(palate.landmark_normal("incisor"), dtype=float)
    up = np.array([into[1], -into[0]])  # turned back by 90 degrees: from the edge to the gum
    height = float((np.asarray(marks["alveolar"]) - edge) @ up)
    return np.array([*edge, *into, *up, height, offset, hold])


def solve_contact(body: np.ndarray, site: ContactSite, depth_mm: float, palate: Palate, *,
                  weights: tuple[float, float, float, float, float]) -> np.ndarray:
    """Pose ``body`` so that its surface passes ``depth_mm`` beyond the contact site.

    Moves the tip position and the three median angles (lengths, laterals and charge stay);
    least squares over: the field at the aimed point ``site + depth * n`` equals ``V0``
    (``n`` the outward palate normal, :func:`contact_point`), the site's part of the median
    lies under it, and the root, the tip (for dorsal contacts) and the angles stay near the
    body's; median points off the contact edge keep their surface inside the palate (the
    sphere palate's dome, or a traced outline), and behind the teeth (for a contact off the
    teeth the contact edge too).

    Parameters
    ----------
    body : (n_fields,) array
        Flat parameter vector (FIELDS order) of the body reference.
    site : ContactSite
    depth_mm : float
        How far beyond the site the surface is aimed (negative: a gap).
    palate : Palate
        Either kind (sphere or outline).
    weights : (surface, part, root, angles, tip)
        As :attr:`CoarticulationConfig.contact_weights`.

    Returns
    -------
    (n_fields,) array
        ``body`` with the tip position and the median angles solved.
    """
    point, normal = contact_point(site, palate)
    aim = point + depth_mm * normal
    base = np.asarray(body, dtype=float)
    med_ref = np.asarray(_median_xy(jnp.asarray(base)))
    angles_ref = base[[IDX["a1"], IDX["a2"], IDX["a3"]]]
    offset = float(base[IDX["rho"]] / base[IDX["V0"]])
    if palate.kind == "sphere":
        bound = jnp.asarray([*np.asarray(palate.center)[:2], float(palate.radius) - offset])
    else:
        bound = palate
    teeth = _teeth(palate, offset, site)
    args = (jnp.asarray(base), jnp.asarray(aim), jnp.asarray(normal), jnp.asarray(med_ref[3]),
            jnp.asarray(med_ref[0]), jnp.asarray(angles_ref), site.edge, float(site.fraction),
            jnp.asarray(weights, dtype=float), bound, jnp.asarray(teeth))
    lower = np.array([-np.inf, -np.inf, -0.8, -0.8, -0.8])
    upper = np.array([np.inf, np.inf, 1.8, 2.2, 2.2])
    theta0 = np.clip(base[_SOLVED], lower + 1e-9, upper - 1e-9)
    # Finite-difference Jacobian: differentiating through the field would cost a much larger
    # compile than the few extra residual evaluations.
    sol = least_squares(lambda t: np.asarray(_contact_residual(jnp.asarray(t), *args)), theta0,
                        jac="2-point", diff_step=1e-7, bounds=(lower, upper), method="trf",
                        xtol=1e-9, ftol=1e-9, max_nfev=100)
    v = base.copy()
    v[_SOLVED] = sol.x
    return v


def _median_xy(vector: jnp.ndarray) -> jnp.ndarray:
    return skeleton(ShapeParams.from_vector(vector))[:4, :2]


# ---------------------------------------------------------------------- the targets
class PhonemeTargets:
    """What both kinds of tongue targets share: a target per phoneme from their
    ``has_target``, ``vowel`` and ``consonant``."""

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


class TongueTargets(PhonemeTargets):
    """Per-phoneme tongue targets for a palate and a configuration.

    Parameters
    ----------
    palate : Palate, optional
        Contact geometry; default :meth:`Palate.default`.
    config : CoarticulationConfig, optional
    vowels : {ARPAbet: ShapeParams}, optional
        Anchor vowels; default the seven presets of :mod:`jtongue.presets`.
    neutral : ShapeParams, optional
        Rest / reference tongue; default :meth:`ShapeParams.default`.

    Notes
    -----
    Consonant targets are solved once per (phoneme, body reference) and cached on the instance.
    """

    def __init__(self, *, palate: Palate | None = None,
                 config: CoarticulationConfig | None = None,
                 vowels: Mapping[str, ShapeParams] | None = None,
                 neutral: ShapeParams | None = None) -> None:
        self.palate = palate if palate is not None else Palate.default()
        self.config = config if config is not None else CoarticulationConfig()
        if vowels is None:
            vowels = {name: presets.load(name) for name in presets.names()}
        self.space = VowelSpace(vowels)
        self.neutral_params = neutral if neutral is not None else ShapeParams.default()
        self.neutral = np.asarray(self.neutral_params.as_vector(), dtype=float)
        self._cache: dict[tuple, np.ndarray] = {}

    # -- vowels -----------------------------------------------------------------------
    def vowel_shape(self, height: float, backness: float) -> np.ndarray:
        """Uncompressed vowel-space vector at (height, backness)."""
        return self.space.vector(height, backness)

    def vowel(self, phoneme: str, part: str = "") -> np.ndarray:
        """Target vector of a vowel (or a diphthong's nucleus/glide), compression applied."""
        key = ("V", phoneme, part)
        if key not in self._cache:
            h, b = vowel_coordinates(phoneme, part)
            shape = self.vowel_shape(h, b)
            kappa = compression_of(phoneme, part, self.config)
            self._cache[key] = apply_compression(shape, kappa, self.neutral,
                                                 strength=self.config.compression_strength)
        return self._cache[key]

    # -- consonants -------------------------------------------------------------------
    def has_target(self, phoneme: str) -> bool:
        """False for bilabials, labiodentals, /h/ and pauses."""
        p = INVENTORY[phoneme]
        return p.is_vowel or (p.kind == "consonant" and p.place not in NO_TONGUE_PLACES)

    def site(self, phoneme: str) -> ContactSite:
        """Contact site of a consonant."""
        key = "R" if phoneme == "R" else INVENTORY[phoneme].place
        return self.config.contacts[key]

    def deformability(self, phoneme: str) -> float:
        key = "R" if phoneme == "R" else INVENTORY[phoneme].place
        return float(self.config.tongue_deformability.get(key, 0.0))

    def consonant(self, phoneme: str, context: np.ndarray | None = None) -> np.ndarray:
        """Target vector of a consonant whose vowel context is ``context`` (or none)."""
        d = self.deformability(phoneme) if context is not None else 0.0
        body = self.neutral if context is None else self.neutral + d * (context - self.neutral)
        key = ("C", phoneme, tuple(np.round(body, 9)))
        if key in self._cache:
            return self._cache[key]
        cfg = self.config
        body = apply_compression(body, compression_of(phoneme, "", cfg), self.neutral,
                                 strength=cfg.compression_strength)
        if phoneme == "L":
            for name in ("c4", "c5"):
                body[IDX[name]] -= cfg.lateral_lowering_rad
        manner = INVENTORY[phoneme].manner or "stop"
        depth = float(cfg.contact_depth_mm.get(manner, 0.0))
        target = solve_contact(body, self.site(phoneme), depth, self.palate,
                               weights=cfg.contact_weights)
        self._cache[key] = target
        return target



@lru_cache(maxsize=4)
def default_targets() -> TongueTargets:
    """Targets for the default palate, config and presets (cached; call
    ``default_targets.cache_clear()`` after the presets change)."""
    return TongueTargets()
