"""A speaker's anatomy (what every shape of one tongue shares) and a pose (what one shape
changes), the one map of the two to :class:`~jtongue.ShapeParams`, and the bounds that make
every pose a plausible tongue by construction.

Anatomy: the surface thickness ``rho / V0``, the rest lengths of the three median segments, the
rest widths of the three lateral rows (the skeleton is mirror-symmetric, so one width per row),
their coronal elevations, and the volume.  Pose: the tip position, the three median angles
(``a1`` orientation, ``a2``/``a3`` bends), a bounded stretch of each median segment about its
rest length and one width scale.  A segment of rest length ``L`` stretched by ``s`` has length
``L (1 + s)`` and its lateral row the width ``W w / (1 + s)``: a hydrostat that lengthens thins
(its cross-section shrinks in proportion), and the per-shape scale ``w`` takes up what is left so
that the volume stays the speaker's (docs/speaker.md, "Volume").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..model import FIELD_INFO, ShapeParams, host_vector, median_directions

#: The three median segments (tip->vl1, vl1->vl2, vl2->vl3) and the lateral rows at their
#: posterior ends.
SEGMENTS: tuple[str, ...] = ("anterior", "middle", "dorsal")
#: No median segment of any pose is shorter than this (mm).
MIN_SEGMENT_MM = 5.0
#: Largest stretch or compression of a median segment about its rest length (relative).  In
#: MRI shapes of one speaker the arc length of the upper surface varies by about +-8 %; single
#: segments vary more (the tip region lengthens as the body shortens), 30 % bounds them.
MAX_STRETCH = 0.3
#: The rest lengths are at least this long, so that a segment at its largest compression is
#: still :data:`MIN_SEGMENT_MM` long.
MIN_REST_MM = MIN_SEGMENT_MM / (1.0 - MAX_STRETCH)
#: Range (radians) of the bends ``a2`` (at vl1) and ``a3`` (at vl2): the turn from one median
#: segment to the next.  The dorsum is convex along its whole length (its muscles wrap round a
#: convex body; the midsagittal outline of a tongue in MRI and X-ray shapes has no concave
#: bend of more than about 20 degrees, at the blade of a retroflex or grooved tip), so a
#: concave bend is limited to 30 degrees.  The three segments of the skeleton turn with the
#: outline, which turns by up to about 220 degrees from the tip, pointing forwards and down,
#: over the dorsum to the root, running down the pharynx (X-ray shapes of /i/ and /u/); so
#: one bend may reach 120 degrees, where the next segment meets the one before at 60 degrees.
#: Beyond that the segments approach running back alongside each other: a chain folded on
#: itself, which no tongue is (:func:`plausibility_violations` also rejects a chain whose first
#: and last segments cross).
BEND_RANGE: tuple[float, float] = (math.radians(-30.0), math.radians(120.0))
#: Range of the orientation ``a1`` of the anterior segment (from posterior, up positive): from
#: a tip pointing 60 degrees downwards (tip lowered behind the lower incisors) to one pointing
#: straight down from above (a curled, retroflex tip): the chain may turn, never fold.
ORIENTATION_RANGE: tuple[float, float] = (math.radians(-60.0), math.radians(150.0))
#: Largest half-width (mm) of the tongue: the largest lateral distance of a lateral skeleton
#: point plus the thickness ``rho / V0`` (the surface lies one thickness beyond the lateral
#: points: measured on the bundled speaker's shapes, mesh half-width = lateral z + rho/V0 to
#: 0.1 mm).  An adult tongue is about 5 cm wide (anatomy texts; it fills the space between
#: the lower dental arch, about 5-6 cm between the molars' lingual faces), so 2 x 27 mm
#: bounds it.  A midsagittal contour does not see the width: without this bound a fit may
#: give a thick tongue wide lateral edges as well (an 88 mm wide tongue, with its sides
#: 5-10 mm through the palate's vault).
MAX_HALF_WIDTH_MM = 27.0
#: Range of the width scale ``w`` of a pose.
WIDTH_SCALE_RANGE: tuple[float, float] = (0.4, 2.5)


def _f64(value: Any, shape: tuple[int, ...], name: str) -> Any:
    if isinstance(value, jax.Array):
        return jnp.asarray(value, dtype=float)
    try:
        out = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numbers, got {value!r}") from exc
    if out.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {out.shape}")
    out.flags.writeable = False
    return out


class Anatomy(eqx.Module):
    """What all shapes of one speaker share.

    Attributes
    ----------
    rest_lengths : (3,) mm
        Rest lengths of the anterior, middle and dorsal median segments.
    rest_widths : (3,) mm
        Rest lengths of the lateral edges at vl1, vl2 and vl3 (both sides).
    coronal : (3,) rad
        Coronal elevation of the lateral edges of each row (both sides).
    rho : potential*mm
        Charge of every skeleton triangle.
    V0 : potential
        Iso-value; ``rho / V0`` (:attr:`thickness_mm`) is the surface offset.
    volume_mm3 : mm^3
        The tongue's volume (mesh volume at 1 mm), kept by every pose.
    """

    rest_lengths: Any
    rest_widths: Any
    coronal: Any
    rho: Any
    V0: Any
    volume_mm3: Any

    def __init__(self, rest_lengths, rest_widths, coronal, rho, V0, volume_mm3=math.nan):
        self.rest_lengths = _f64(rest_lengths, (3,), "Anatomy.rest_lengths")
        self.rest_widths = _f64(rest_widths, (3,), "Anatomy.rest_widths")
        self.coronal = _f64(coronal, (3,), "Anatomy.coronal")
        self.rho = _f64(rho, (), "Anatomy.rho")
        self.V0 = _f64(V0, (), "Anatomy.V0")
        self.volume_mm3 = _f64(volume_mm3, (), "Anatomy.volume_mm3")

    @property
    def thickness_mm(self) -> float:
        """The surface offset ``rho / V0`` (mm)."""
        return float(self.rho) / float(self.V0)

    def check(self) -> Anatomy:
        """Raise :class:`~jtongue.InputError` naming the first implausible value."""
        for name, values, lo in (("rest_lengths", self.rest_lengths, MIN_REST_MM),
                                 ("rest_widths", self.rest_widths, 0.0)):
            v = np.asarray(values, dtype=float)
            if not np.all(np.isfinite(v)) or np.any(v <= lo - 1e-9):
                raise InputError(f"Anatomy.{name} must be finite and > {lo:.3g} mm, got "
                                 f"{v.round(3).tolist()}")
        for name in ("rho", "V0"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"Anatomy.{name} must be a positive number, got {v}")
        if not np.all(np.isfinite(np.asarray(self.coronal))):
            raise InputError("Anatomy.coronal must be finite")
        return self

    @classmethod
    def from_params(cls, params: ShapeParams, volume_mm3: float = math.nan) -> Anatomy:
        """The anatomy of one shape: its median lengths as rest lengths (raised to
        :data:`MIN_REST_MM`), its lateral lengths and elevations averaged over both sides."""
        v = dict(zip(FIELD_INFO, host_vector(params), strict=True))
        return cls(
            rest_lengths=np.maximum([v["l1"], v["l2"], v["l3"]], MIN_REST_MM),
            rest_widths=[(v["l4"] + v["l5"]) / 2, (v["l6"] + v["l7"]) / 2,
                         (v["l8"] + v["l9"]) / 2],
            coronal=[(v["c4"] + v["c5"]) / 2, (v["c6"] + v["c7"]) / 2, (v["c8"] + v["c9"]) / 2],
            rho=v["rho"], V0=v["V0"], volume_mm3=volume_mm3,
        )

    def replace(self, **changes: Any) -> Anatomy:
        """A copy with the named fields changed."""
        fields = {k: getattr(self, k) for k in ("rest_lengths", "rest_widths", "coronal",
                                                 "rho", "V0", "volume_mm3")}
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise InputError(f"unknown Anatomy field(s) {unknown}; valid: {list(fields)}")
        fields.update(changes)
        return Anatomy(**fields)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready view (mm, radians)."""
        return {
            "rest_lengths_mm": np.asarray(self.rest_lengths).tolist(),
            "rest_widths_mm": np.asarray(self.rest_widths).tolist(),
            "coronal_rad": np.asarray(self.coronal).tolist(),
            "rho": float(self.rho),
            "V0": float(self.V0),
            "thickness_mm": self.thickness_mm,
            "volume_mm3": float(self.volume_mm3),
        }

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], where: str = "anatomy") -> Anatomy:
        """Inverse of :meth:`to_dict` (``thickness_mm`` is derived and ignored)."""
        keys = {"rest_lengths_mm": "rest_lengths", "rest_widths_mm": "rest_widths",
                "coronal_rad": "coronal", "rho": "rho", "V0": "V0", "volume_mm3": "volume_mm3"}
        missing = [k for k in keys if k not in doc]
        if missing:
            raise InputError(f"{where}: missing field(s) {missing}")
        try:
            return cls(**{keys[k]: doc[k] for k in keys}).check()
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from exc


class Pose(eqx.Module):
    """What one shape of a speaker changes.

    Attributes
    ----------
    tip : (2,) mm
        Tip position ``(x0, y0)`` in the midsagittal plane.
    angles : (3,) rad
        ``a1`` (orientation of the anterior segment), ``a2``, ``a3`` (bends at vl1, vl2).
    stretch : (3,)
        Relative stretch of each median segment about its rest length, within
        ``+-MAX_STRETCH``.
    width_scale : float
        Scale of the lateral rest widths (the volume condition sets it).
    """

    tip: Any
    angles: Any
    stretch: Any
    width_scale: Any

    def __init__(self, tip, angles, stretch=(0.0, 0.0, 0.0), width_scale=1.0):
        self.tip = _f64(tip, (2,), "Pose.tip")
        self.angles = _f64(angles, (3,), "Pose.angles")
        self.stretch = _f64(stretch, (3,), "Pose.stretch")
        self.width_scale = _f64(width_scale, (), "Pose.width_scale")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready view (mm, radians)."""
        return {"tip_mm": np.asarray(self.tip).tolist(),
                "angles_rad": np.asarray(self.angles).tolist(),
                "stretch": np.asarray(self.stretch).tolist(),
                "width_scale": float(self.width_scale)}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], where: str = "pose") -> Pose:
        """Inverse of :meth:`to_dict`."""
        keys = ("tip_mm", "angles_rad", "stretch", "width_scale")
        missing = [k for k in keys if k not in doc]
        if missing:
            raise InputError(f"{where}: missing field(s) {missing}")
        try:
            return cls(doc["tip_mm"], doc["angles_rad"], doc["stretch"], doc["width_scale"])
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from exc


def skeleton_params(L, W, coronal, rho, V0, tip, angles, stretch, width):
    """The flat :class:`~jtongue.ShapeParams` vector (FIELDS order) of a pose on an anatomy
    given as arrays: the one map of :func:`pose_params` (jittable, differentiable)."""
    lengths = L * (1.0 + stretch)
    widths = W * width / (1.0 + stretch)
    zero = jnp.zeros_like(tip[0])
    return jnp.stack([
        tip[0], tip[1], zero, lengths[0], lengths[1], lengths[2],
        widths[0], widths[0], widths[1], widths[1], widths[2], widths[2],
        angles[0], angles[1], angles[2],
        coronal[0] + zero, coronal[0] + zero, coronal[1] + zero, coronal[1] + zero,
        coronal[2] + zero, coronal[2] + zero, rho + zero, V0 + zero,
    ])



def pose_params(anatomy: Anatomy, pose: Pose) -> ShapeParams:
    """The :class:`~jtongue.ShapeParams` of ``pose`` on ``anatomy`` (jittable, differentiable).

    Median length ``i`` is ``L_i (1 + s_i)``; the lateral edges of row ``i`` are
    ``W_i w / (1 + s_i)`` long on both sides, at the row's coronal elevation; ``z0 = 0``.
    """
    return ShapeParams.from_vector(skeleton_params(
        jnp.asarray(anatomy.rest_lengths), jnp.asarray(anatomy.rest_widths),
        jnp.asarray(anatomy.coronal), jnp.asarray(anatomy.rho), jnp.asarray(anatomy.V0),
        jnp.asarray(pose.tip), jnp.asarray(pose.angles), jnp.asarray(pose.stretch),
        jnp.asarray(pose.width_scale)))


def host_pose_params(anatomy: Anatomy, pose: Pose) -> ShapeParams:
    """:func:`pose_params` on the host (NumPy leaves, validated)."""
    with jax.default_device(jax.devices("cpu")[0]):
        p = pose_params(anatomy, pose)
    return ShapeParams.from_dict({k: float(v) for k, v in p.to_dict().items()})


def pose_from_params(anatomy: Anatomy, params: ShapeParams) -> Pose:
    """The pose of ``anatomy`` closest to ``params``: its tip and angles (clipped into the
    plausible ranges), the stretch of its median lengths about the rest lengths (clipped to
    ``+-MAX_STRETCH``) and the mean width scale of its lateral lengths."""
    v = dict(zip(FIELD_INFO, host_vector(params), strict=True))
    L = np.asarray(anatomy.rest_lengths, dtype=float)
    s = np.clip(np.array([v["l1"], v["l2"], v["l3"]]) / L - 1.0,
                -MAX_STRETCH * 0.98, MAX_STRETCH * 0.98)
    widths = np.array([(v["l4"] + v["l5"]) / 2, (v["l6"] + v["l7"]) / 2, (v["l8"] + v["l9"]) / 2])
    w = float(np.exp(np.mean(np.log(widths * (1.0 + s) / np.asarray(anatomy.rest_widths)))))
    a = np.array([np.clip(v["a1"], *ORIENTATION_RANGE), np.clip(v["a2"], *BEND_RANGE),
                  np.clip(v["a3"], *BEND_RANGE)])
    lo, hi = WIDTH_SCALE_RANGE
    return Pose([v["x0"], v["y0"]], a, s, float(np.clip(w, lo * 1.01, hi * 0.99)))


def plausibility_violations(params: ShapeParams, *, rest_lengths: Any = None) -> list[str]:
    """What makes ``params`` an implausible tongue, one line each (empty: plausible).

    Checked: every median segment at least :data:`MIN_SEGMENT_MM` long; with
    ``rest_lengths`` every segment within ``+-MAX_STRETCH`` of its rest length; the bends
    ``a2``, ``a3`` within :data:`BEND_RANGE` (no folding, no concave kink); the median chain
    does not cross itself.
    """
    v = dict(zip(FIELD_INFO, host_vector(params), strict=True))
    out = []
    lengths = np.array([v["l1"], v["l2"], v["l3"]])
    for name, length in zip(("l1", "l2", "l3"), lengths, strict=True):
        if length < MIN_SEGMENT_MM - 1e-6:
            out.append(f"{name} = {length:.2f} mm is shorter than {MIN_SEGMENT_MM:g} mm")
    if rest_lengths is not None:
        stretch = lengths / np.asarray(rest_lengths, dtype=float) - 1.0
        for name, s in zip(("l1", "l2", "l3"), stretch, strict=True):
            if abs(s) > MAX_STRETCH + 1e-6:
                out.append(f"{name} is stretched {100 * s:+.1f} % from its rest length "
                           f"(limit +-{100 * MAX_STRETCH:g} %)")
    lo, hi = BEND_RANGE
    for name in ("a2", "a3"):
        if not lo - 1e-6 <= v[name] <= hi + 1e-6:
            out.append(f"{name} = {math.degrees(v[name]):.1f} deg is outside "
                       f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg (folded chain)")
    half = half_width_mm(params)
    if half > MAX_HALF_WIDTH_MM + 1e-6:
        out.append(f"the tongue is {2 * half:.1f} mm wide (lateral points plus thickness; "
                   f"limit {2 * MAX_HALF_WIDTH_MM:g} mm)")
    theta = np.asarray(median_directions(params))
    d = np.stack([-np.cos(theta), np.sin(theta)], axis=1) * lengths[:, None]
    p0 = np.array([v["x0"], v["y0"]])
    pts = np.concatenate([[p0], p0 + np.cumsum(d, axis=0)])
    if _segments_cross(pts[0], pts[1], pts[2], pts[3]):
        out.append("the median chain crosses itself (segments 1 and 3)")
    return out


def half_width_mm(params: ShapeParams) -> float:
    """Half-width of the tongue (mm): the largest ``|z|`` of a lateral skeleton point plus
    the thickness ``rho / V0`` (see :data:`MAX_HALF_WIDTH_MM`)."""
    from ..model import skeleton

    P = np.asarray(skeleton(params))
    v = dict(zip(FIELD_INFO, host_vector(params), strict=True))
    return float(np.max(np.abs(P[4:, 2] - v["z0"])) + v["rho"] / v["V0"])


def _segments_cross(a, b, c, d) -> bool:
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    o1, o2 = orient(a, b, c), orient(a, b, d)
    o3, o4 = orient(c, d, a), orient(c, d, b)
    return bool(o1 * o2 < 0 and o3 * o4 < 0)
