"""Palate and upper teeth (paper §5): a half-sphere and a finite planar strip, or a speaker's
own traced outline.

Frame (docs/model.md, "Frame"): mm, x anterior, y superior, z lateral (speaker's left); the
origin is the upper incisal edge.

**Sphere palate** (:meth:`Palate.default`, the paper's).  The tongue lives *inside* the palate:
below the sphere's centre height the half-sphere sets no bound (that is the floor of the mouth
and the pharynx), above it a point must lie within the sphere.  The teeth strip is a rectangle
hanging from the alveolar region down to the incisal edge; a point on its anterior side (the
lips' side) inside the rectangle's extent penetrates the teeth.

**Outline palate** (:meth:`Palate.from_contour`, :func:`read_palate_csv`).  A traced midsagittal
upper outline (optionally the posterior pharyngeal wall, the velum, the hard palate, the alveolar
ridge, the lingual face of the upper incisor down to its edge), resampled to
:data:`OUTLINE_POINTS` points evenly spaced in arc length and stored posterior -> anterior, so
that the tongue lies on the right of the direction of travel.  Its 3-D extension is a circular
coronal vault: at lateral offset ``z`` the surface is the midsagittal outline moved towards the
tongue by ``d(z) = R - sqrt(R^2 - z^2)`` (``R`` = :attr:`Palate.lateral_radius`), continued
along its tangent beyond ``|z| = 0.99 R`` (see :func:`lateral_drop`).  A point's excess is its
signed distance to the outline polyline (> 0 on the side away from the tongue) plus ``d(z)``;
where the point's nearest outline point is one of the outline's ends (below the pharyngeal end,
in front of or below the incisal edge) the outline sets no bound, like the sphere below its rim,
and the excess is the finite :data:`UNBOUNDED_MM`.

The *virtual* palate is the same shapes shrunk by a margin: the skeleton is kept inside it so
that the soft surface around the skeleton stays inside the true palate.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError

#: Virtual-palate margin per mm of surface offset ``rho / V0``.  Measured: over random tongues
#: pushed into the palate, corrected by pass 1 and tessellated at 1 mm, the surface reaches
#: 1.00-1.11 offsets beyond the virtual dome and teeth (docs/penetration.md); 1.15 leaves room.
MARGIN_PER_OFFSET = 1.15
#: Points of a resampled outline (evenly spaced in arc length).  Fixed, so that one compile
#: serves every outline palate.
OUTLINE_POINTS = 128
#: Default radius of the coronal vault of an outline palate, mm.  A circular arc through the
#: midline of the hard palate that is 36 mm wide at 17 mm depth (typical adult palatal width
#: between the first molars' gingival margins and palatal depth, from dental-cast studies)
#: has radius (36^2 / 4 + 17^2) / (2 * 17) = 18 mm.
LATERAL_RADIUS_MM = 18.0
#: Fraction of the vault radius beyond which the coronal profile continues along its tangent
#: (slope 7: the vault's walls run on nearly vertically, down towards the teeth).
LATERAL_KNEE = 0.99
#: Excess (mm) returned where the outline sets no bound: finite, so derivatives stay finite.
UNBOUNDED_MM = -1e3
#: The named places on a palate, from the front to the back.
LANDMARKS = ("incisor", "alveolar", "postalveolar", "palatal", "velar", "uvular")
#: A landmark given for an outline palate must lie this close to the outline, mm.
LANDMARK_TOL_MM = 1.0
#: Sphere palate: the dome landmarks' sagittal angles (degrees from +x about the centre, 90 =
#: the top) -- the places of the default tongue's contact sites.
DOME_LANDMARK_DEGREES = {"postalveolar": 60.0, "palatal": 80.0, "velar": 112.0,
                         "uvular": 140.0}
#: Outline palate, estimated landmarks: velar and uvular lie this far (arc length, mm) behind
#: the palatal point -- as the default palate's velar and uvular places lie behind its palatal
#: one (21 and 39 mm).
VELAR_BEHIND_MM = 20.0
UVULAR_BEHIND_MM = 40.0
#: The outline counts as reaching the incisal edge when its last ``INCISOR_RUN_MM`` of arc
#: descend by at least ``INCISOR_DROP_MM`` (the lingual face of the incisor runs steeply down
#: to the edge; a trace that stops on the alveolar ridge or the hard palate does not).
INCISOR_RUN_MM = 8.0
INCISOR_DROP_MM = 5.0
#: Plausible total arc length of a palate outline in mm (shorter: cm or m; longer: 0.1 mm or
#: pixels).
OUTLINE_LENGTH_MM = (20.0, 400.0)
#: Drawn incisor crown of an outline palate (display only): thickness and largest height, mm.
_CROWN_THICK_MM = 7.0
_CROWN_HEIGHT_MM = 11.0
#: Above this many point-segment pairs the nearest-segment search runs in chunks of points.
_BROADCAST_PAIRS = 1 << 20
_CHUNK = 4096


def _as_floats(name: str, value: Any) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"Palate.{name} must be numbers, got {value!r}") from exc


def _check_raw(center, radius, teeth_origin, teeth_up, teeth_height, teeth_half_width,
               margin, floor_drop) -> None:
    """Shapes and finiteness of the constructor arguments, before any normalisation."""
    for name, value in (("center", center), ("teeth_origin", teeth_origin),
                        ("teeth_up", teeth_up)):
        v = _as_floats(name, value)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise InputError(f"Palate.{name} must be 3 finite numbers, got {v.tolist()}")
    if not np.linalg.norm(_as_floats("teeth_up", teeth_up)) > 0:
        raise InputError("Palate.teeth_up must be a non-zero direction")
    for name, value in (("radius", radius), ("teeth_height", teeth_height),
                        ("teeth_half_width", teeth_half_width)):
        v = _as_floats(name, value)
        if v.shape != () or not np.isfinite(v) or v <= 0:
            raise InputError(f"Palate.{name} must be a positive length in mm, got {v.tolist()}")
    _check_lengths(margin=margin, floor_drop=floor_drop)


def _check_lengths(**values) -> None:
    for name, value in values.items():
        v = _as_floats(name, value)
        if v.shape != () or not np.isfinite(v) or v < 0:
            raise InputError(f"Palate.{name} must be a finite length >= 0 mm, got {v.tolist()}")


def _is_traced(*values) -> bool:
    return any(isinstance(leaf, jax.core.Tracer) for v in values for leaf in jax.tree.leaves(v))


# ---------------------------------------------------------------------- outline geometry (jnp)
def lateral_drop(z: Any, radius: Any) -> jnp.ndarray:
    """Depth (mm) of the coronal vault at lateral offset ``z``: ``R - sqrt(R^2 - z^2)``.

    The outline palate's surface at ``z`` is its midsagittal outline moved this far towards the
    tongue.  Beyond ``|z| = LATERAL_KNEE * R`` the profile continues along its tangent there
    (C1, slope about 7), so a point far out to the side is outside and the derivative stays
    finite.  With ``R`` the radius of a sphere centred in the midsagittal plane, the zero set
    of ``distance to the sphere's midsagittal circle + lateral_drop(z)`` is exactly the
    sphere's section at ``z`` (for ``|z| < 0.99 R``).
    """
    z = jnp.asarray(z)
    R = jnp.asarray(radius)
    zc = LATERAL_KNEE * R
    z2 = z * z
    inner = R - jnp.sqrt(jnp.maximum(R * R - z2, R * R - zc * zc))
    slope = zc / jnp.sqrt(R * R - zc * zc)
    return inner + slope * (jnp.sqrt(jnp.maximum(z2, zc * zc)) - zc)


def _segments(outline):
    a = outline[:-1]
    e = outline[1:] - a
    length = jnp.sqrt(jnp.sum(e * e, -1))
    # Outward normals (away from the tongue): the outline runs posterior -> anterior with the
    # tongue on its right, so the outward side is the left one.
    n = jnp.stack([-e[:, 1], e[:, 0]], -1) / length[:, None]
    return a, e, length, n


def _vertex_normals(n_seg):
    """Outward unit normals at the vertices: the ends' segment normals, between them the
    normalised sum of the two neighbours' (which decides the side at a vertex foot)."""
    mid = n_seg[:-1] + n_seg[1:]
    mid = mid / jnp.sqrt(jnp.sum(mid * mid, -1, keepdims=True) + 1e-30)
    return jnp.concatenate([n_seg[:1], mid, n_seg[-1:]])


def _nearest_segment_block(a, e, len2, pts):
    rel = pts[:, None, :] - a
    t = jnp.clip(jnp.sum(rel * e, -1) / len2, 0.0, 1.0)
    diff = rel - t[..., None] * e
    return jnp.argmin(jnp.sum(diff * diff, -1), axis=-1)


def _nearest_segment(outline, pts2):
    """Index of the outline segment nearest to each point (no derivative: an index)."""
    outline = jax.lax.stop_gradient(outline)
    pts = jax.lax.stop_gradient(pts2).reshape(-1, 2)
    a = outline[:-1]
    e = outline[1:] - a
    len2 = jnp.sum(e * e, -1)
    n = pts.shape[0]
    if n * a.shape[0] <= _BROADCAST_PAIRS:
        j = _nearest_segment_block(a, e, len2, pts)
    else:  # many points (pass 2 on a mesh): in chunks, to bound the memory
        blocks = -(-n // _CHUNK)
        padded = jnp.concatenate([pts, jnp.zeros((blocks * _CHUNK - n, 2), pts.dtype)])
        j = jax.lax.map(lambda b: _nearest_segment_block(a, e, len2, b),
                        padded.reshape(blocks, _CHUNK, 2)).reshape(-1)[:n]
    return j.reshape(pts2.shape[:-1])


def _outline_query(outline, pts2):
    """Signed distance to the outline, outward normal at the foot, and overshoot past the ends.

    Returns ``(sd, normal, over)`` for points ``(..., 2)``: ``sd`` mm (> 0 away from the
    tongue), the outward unit normal at the nearest outline point, and how far (mm) the point
    lies beyond the outline's end along the end segment (> 0: the outline sets no bound there;
    otherwise <= 0).  ``sd`` has the exact gradient ``normal``.
    """
    a, e, length, n_seg = _segments(outline)
    S = a.shape[0]
    j = _nearest_segment(outline, pts2)
    aj, ej = a[j], e[j]
    t_raw = jnp.sum((pts2 - aj) * ej, -1) / (length[j] ** 2)
    at_vertex = (t_raw <= 0.0) | (t_raw >= 1.0)
    k = j + (t_raw >= 1.0).astype(j.dtype)
    vn = _vertex_normals(n_seg)
    dv = pts2 - outline[k]
    rv = jnp.sqrt(jnp.sum(dv * dv, -1) + 1e-30)
    side = jnp.where(jnp.sum(dv * vn[k], -1) >= 0.0, 1.0, -1.0)
    sd_seg = jnp.sum((pts2 - aj) * n_seg[j], -1)
    sd = jnp.where(at_vertex, side * rv, sd_seg)
    radial = side[..., None] * dv / rv[..., None]
    radial = jnp.where((rv > 1e-9)[..., None], radial, vn[k])
    normal = jnp.where(at_vertex[..., None], radial, n_seg[j])
    over = jnp.maximum(jnp.where(j == 0, -t_raw * length[0], UNBOUNDED_MM),
                       jnp.where(j == S - 1, (t_raw - 1.0) * length[-1], UNBOUNDED_MM))
    return sd, normal, over


# ---------------------------------------------------------------------- outline input (NumPy)
def _arc_np(points: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def _resample_np(points: np.ndarray, n: int) -> np.ndarray:
    s = _arc_np(points)
    u = np.linspace(0.0, s[-1], n)
    out = np.stack([np.interp(u, s, points[:, 0]), np.interp(u, s, points[:, 1])], axis=1)
    out[0], out[-1] = points[0], points[-1]  # the ends exactly
    return out


def _nearest_np(poly: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """Distance (mm) of ``p`` to the polyline and the fractional vertex index of its nearest
    point."""
    a, b = poly[:-1], poly[1:]
    e = b - a
    len2 = np.maximum(np.sum(e * e, 1), 1e-300)
    t = np.clip(np.sum((p - a) * e, 1) / len2, 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * e - p, axis=1)
    j = int(np.argmin(d))
    return float(d[j]), float(j + t[j])


def _cross2(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _first_crossing(P: np.ndarray, rows: np.ndarray) -> str | None:
    """A description of the first pair of segments of polyline ``P`` that meet (other than
    neighbours at their shared point), or None.  ``rows`` maps points to input indices."""
    A, B = P[:-1], P[1:]
    E = B - A
    L = np.linalg.norm(E, axis=1)
    eps = 1e-9 * max(float(np.ptp(P, axis=0).max()), 1.0)

    def name(i: int) -> str:
        return f"points {rows[i]}-{rows[i + 1]}"

    # Neighbours that fold back onto each other (a spike) overlap along a piece.
    cr = _cross2(E[:-1], E[1:])
    dot = np.sum(E[:-1] * E[1:], 1)
    fold = np.flatnonzero((np.abs(cr) <= 1e-9 * L[:-1] * L[1:]) & (dot < 0))
    if fold.size:
        i = int(fold[0])
        return (f"segments {name(i)} and {name(i + 1)} overlap: the outline turns back on "
                f"itself at {np.round(P[i + 1], 2).tolist()}")
    n = len(E)
    for i in range(n - 2):
        j = np.arange(i + 2, n)
        o1 = _cross2(E[i], A[j] - A[i])
        o2 = _cross2(E[i], B[j] - A[i])
        o3 = _cross2(E[j], A[i] - A[j])
        o4 = _cross2(E[j], B[i] - A[j])
        tol1 = eps * L[i]
        hit = (o1 * o2 <= 0) & (o3 * o4 <= 0)
        hit &= ~((np.abs(o1) <= tol1) & (np.abs(o2) <= tol1)) | _overlap(A[i], B[i], A[j], B[j])
        # Touching at a point (an o equal to zero) counts: the outline meets itself there.
        if np.any(hit):
            k = int(j[np.argmax(hit)])
            t = _intersection_point(A[i], E[i], A[k], E[k])
            return (f"segments {name(i)} and {name(k)} cross near {np.round(t, 2).tolist()}")
    return None


def _overlap(a, b, c, d) -> np.ndarray:
    """Collinear segments a-b and c-d (c, d arrays) share a piece (projection on a-b)."""
    e = b - a
    len2 = max(float(e @ e), 1e-300)
    tc = (c - a) @ e / len2
    td = (d - a) @ e / len2
    return (np.maximum(tc, td) >= 0) & (np.minimum(tc, td) <= 1)


def _intersection_point(a, e, c, f) -> np.ndarray:
    den = float(_cross2(e, f))
    if abs(den) < 1e-300:
        return c
    t = float(_cross2(c - a, f)) / den
    return a + min(max(t, 0.0), 1.0) * e


class Palate(eqx.Module):
    """The palate and upper teeth: a half-sphere plus a teeth strip, or a traced outline.

    Two kinds share this class (:attr:`kind`; the pytree structure differs between them, and
    the methods dispatch on it when traced):

    * ``"sphere"`` (:meth:`default`, the paper's): the fields ``center`` ... ``teeth_half_width``
      below; the outline fields are None.
    * ``"outline"`` (:meth:`from_contour`, :func:`read_palate_csv`): the fields ``outline``,
      ``lateral_radius``, ``landmark_s`` and ``incisal``; the sphere fields are None.

    Attributes
    ----------
    center : (3,) mm
        Centre of the palate sphere.
    radius : mm
        Sphere radius; only the half above ``center[1]`` is a boundary.
    teeth_origin : (3,) mm
        Midline point of the strip's lower (incisal) edge, on its lingual face.
    teeth_up : (3,) unit vector
        Direction along the strip from the incisal edge towards the gum, in the sagittal plane.
    teeth_height : mm
        Extent of the strip along ``teeth_up``.
    teeth_half_width : mm
        Half extent of the strip along z.
    margin : mm
        How much smaller the virtual palate is (see :meth:`virtual`).  The default palate's
        margin is measured so that the surface of a skeleton kept inside the virtual palate
        (pass 1) stays inside the true one for the default surface offset ``rho / V0 = 10`` mm
        (see ``docs/penetration.md``).
    floor_drop : mm
        Sphere: the dome bounds the points above ``center[1] - floor_drop``; 0 for a true
        palate, the margin for a virtual one (the region below the dome's rim is eroded too).
        Outline: how far the boundary lies inside the outline in the midsagittal plane (0 for a
        true palate, the margin for a virtual one): the excess there is the outline's plus
        ``floor_drop``.
    outline : (OUTLINE_POINTS, 2) mm
        Outline palate: the midsagittal outline, posterior -> anterior (the tongue on the right
        of the direction of travel), evenly spaced in arc length.
    lateral_radius : mm
        Outline palate: radius ``R`` of the coronal vault (:func:`lateral_drop`).
    landmark_s : (6,) mm
        Outline palate: arc length from the posterior end of each of :data:`LANDMARKS`.
    incisal : 0-d array
        Outline palate: 1.0 when the outline ends at the incisal edge (its anterior end is the
        ``incisor`` landmark; a crown is drawn there), else 0.0.
    """

    center: Any
    radius: Any
    teeth_origin: Any
    teeth_up: Any
    teeth_height: Any
    teeth_half_width: Any
    margin: Any = 0.0
    floor_drop: Any = 0.0
    outline: Any = None
    lateral_radius: Any = None
    landmark_s: Any = None
    incisal: Any = None

    def __init__(self, center=None, radius=None, teeth_origin=None, teeth_up=None,
                 teeth_height=None, teeth_half_width=None, margin=0.0, *, floor_drop=0.0,
                 outline=None, lateral_radius=None, landmark_s=None, incisal=None,
                 check: bool = True):
        if outline is not None:
            self._init_outline(outline, lateral_radius, landmark_s, incisal, margin,
                               floor_drop, check)
            return
        if check:
            _check_raw(center, radius, teeth_origin, teeth_up, teeth_height,
                       teeth_half_width, margin, floor_drop)
        self.center = jnp.asarray(center, dtype=float)
        self.radius = jnp.asarray(radius, dtype=float)
        self.teeth_origin = jnp.asarray(teeth_origin, dtype=float)
        up = jnp.asarray(teeth_up, dtype=float)
        self.teeth_up = up / jnp.linalg.norm(up)
        self.teeth_height = jnp.asarray(teeth_height, dtype=float)
        self.teeth_half_width = jnp.asarray(teeth_half_width, dtype=float)
        self.margin = jnp.asarray(margin, dtype=float)
        self.floor_drop = jnp.asarray(floor_drop, dtype=float)
        self.outline = self.lateral_radius = self.landmark_s = self.incisal = None
        if check:
            self._check()

    def _init_outline(self, outline, lateral_radius, landmark_s, incisal, margin, floor_drop,
                      check: bool) -> None:
        if check:
            o = _as_floats("outline", outline)
            if o.shape != (OUTLINE_POINTS, 2) or not np.all(np.isfinite(o)):
                raise InputError(
                    f"Palate.outline must be {OUTLINE_POINTS} finite (x, y) points, got shape "
                    f"{o.shape}; build an outline palate with Palate.from_contour")
            s = _as_floats("landmark_s", landmark_s)
            if s.shape != (len(LANDMARKS),) or not np.all(np.isfinite(s)):
                raise InputError(f"Palate.landmark_s must be {len(LANDMARKS)} finite arc "
                                 f"lengths (mm), got {s.tolist()}")
            r = _as_floats("lateral_radius", lateral_radius)
            if r.shape != () or not np.isfinite(r) or r <= 0:
                raise InputError("Palate.lateral_radius must be a positive length in mm, got "
                                 f"{r.tolist()}")
            _check_lengths(margin=margin, floor_drop=floor_drop)
        self.center = self.radius = self.teeth_origin = self.teeth_up = None
        self.teeth_height = self.teeth_half_width = None
        self.outline = jnp.asarray(outline, dtype=float)
        self.lateral_radius = jnp.asarray(lateral_radius, dtype=float)
        self.landmark_s = jnp.asarray(landmark_s, dtype=float)
        self.incisal = jnp.asarray(0.0 if incisal is None else incisal, dtype=float)
        self.margin = jnp.asarray(margin, dtype=float)
        self.floor_drop = jnp.asarray(floor_drop, dtype=float)

    @property
    def kind(self) -> str:
        """``"sphere"`` (half-sphere and teeth strip) or ``"outline"`` (a traced outline)."""
        return "sphere" if self.outline is None else "outline"

    def _check(self) -> None:
        """Geometric consistency of the (finite, well-shaped) fields."""
        c = np.asarray(self.center)
        r, m = float(self.radius), float(self.margin)
        if m >= r:
            raise InputError(f"Palate.margin ({m} mm) must be smaller than the radius ({r} mm)")
        if abs(float(np.asarray(self.teeth_up)[2])) > 1e-9:
            raise InputError("Palate.teeth_up must lie in the sagittal plane (z component 0)")
        o = np.asarray(self.teeth_origin)
        top = o + float(self.teeth_height) * np.asarray(self.teeth_up)
        # The strip hangs inside the front of the dome; a strip outside the sphere would never
        # bound anything the dome does not already bound, which is a mistake in the input.
        for label, point in (("incisal edge", o), ("gum end", top)):
            d = float(np.linalg.norm(point - c))
            if d > r * (1.0 + 1e-9):
                raise InputError(
                    f"Palate teeth strip lies outside the sphere: its {label} {point.round(2)} "
                    f"is {d:.1f} mm from the centre, radius {r:.1f} mm"
                )
        if max(float(o[1]), float(top[1])) <= float(c[1]):
            raise InputError(
                f"Palate teeth strip lies below the dome (y <= centre height {c[1]:.1f} mm); "
                "it must hang from the front of the palate"
            )

    def _sphere_only(self, what: str) -> None:
        if self.kind != "sphere":
            raise InputError(f"Palate.{what} belongs to the sphere palate; an outline palate "
                             "has excess() and midsagittal_excess()")

    def check_tongue(self, params: Any, *, margin: float | None = 0.0) -> None:
        """Raise ``ValueError`` when the tongue root of ``params`` lies outside this palate.

        Pass 1 (:func:`jtongue.geometry.avoid_penetration`) turns the median chain about its
        root ``vl[3]`` and never moves the root itself, so a palate that does not contain the
        root cannot hold the tongue.

        Parameters
        ----------
        params : ShapeParams
            Scalar (unbatched) shape parameters.
        margin : float or None
            Check against the palate shrunk by this many mm (0: the true palate; ``None``:
            :attr:`margin`, the virtual palate pass 1 keeps the skeleton in).
        """
        from ..model import skeleton

        root = np.asarray(skeleton(params))[3]
        shape = self.virtual(margin)
        which = "palate" if margin is not None and float(margin) == 0 else "virtual palate"
        if self.kind == "outline":
            ex = float(shape.excess(root))
            if ex > 0:
                raise InputError(
                    f"the tongue root vl3 {root.round(2)} lies outside the {which} outline: "
                    f"{ex:.1f} mm beyond it (on the side away from the tongue); move the "
                    "tongue or check the outline's frame (mm, x anterior, y superior)"
                )
            return
        d = float(np.linalg.norm(root - np.asarray(shape.center)))
        if float(shape.sphere_excess(root)) > 0:
            raise InputError(
                f"the tongue root vl3 {root.round(2)} lies outside the {which} sphere: it is "
                f"{d:.1f} mm from the centre, above the dome's rim, and the radius is "
                f"{float(shape.radius):.1f} mm; move the sphere or the tongue"
            )
        if float(shape.teeth_excess(root)) > 0:
            raise InputError(
                f"the tongue root vl3 {root.round(2)} lies in front of the {which}'s teeth "
                "strip; move the teeth or the tongue"
            )

    # ------------------------------------------------------------------ defaults
    @classmethod
    def default(cls) -> Palate:
        """An adult palate in the project frame (origin at the upper incisal edge).

        The margin, 11.5 mm, is ``MARGIN_PER_OFFSET = 1.15`` times the surface offset of
        :meth:`ShapeParams.default` (see :func:`jtongue.geometry.surface_margin`).
        """
        up = np.array([-0.4, 0.92, 0.0])
        return cls(
            center=[-30.0, -15.0, 0.0],
            radius=37.0,
            teeth_origin=[-1.0, 0.0, 0.0],
            teeth_up=up / np.linalg.norm(up),
            teeth_height=11.0,
            teeth_half_width=18.0,
            # 1.15 surface offsets (rho / V0 = 10 mm for ShapeParams.default()): the measured
            # reach of the surface beyond the virtual palate is 1.00-1.11 offsets.
            margin=11.5,
        )

    @classmethod
    def from_contour(cls, outline_mm: Any, landmarks: dict[str, Any] | None = None, *,
                     lateral_radius_mm: float = LATERAL_RADIUS_MM,
                     margin: float | None = None) -> Palate:
        """A speaker's palate from a traced midsagittal upper outline.

        Parameters
        ----------
        outline_mm : (N, 2) array, mm
            The outline in the project frame (x anterior, y superior), in either direction,
            sampled evenly or not: any connected part of posterior pharyngeal wall -> velum ->
            hard palate -> alveolar ridge -> lingual face of the upper incisor -> its edge (a
            trace of the hard palate alone is fine).  Consecutive repeated points are dropped.
        landmarks : dict, optional
            Some of :data:`LANDMARKS` -> (x, y) points on the outline (within
            :data:`LANDMARK_TOL_MM`; each is moved onto it).  The others are estimated from the
            outline's geometry (:attr:`landmarks` says how).
        lateral_radius_mm : float
            Radius of the coronal vault (:data:`LATERAL_RADIUS_MM`).
        margin : float, optional
            Shrink of the virtual palate, mm; default as for :meth:`default`:
            ``MARGIN_PER_OFFSET`` times the surface offset of :meth:`ShapeParams.default`.

        Returns
        -------
        Palate
            Of kind ``"outline"``: the outline resampled to :data:`OUTLINE_POINTS` points evenly
            spaced in arc length, posterior -> anterior.  The side of the tongue is the concave
            one: the input is reversed when it runs anterior -> posterior (clockwise closure).

        Raises
        ------
        InputError
            Not an (N, 2) array of finite numbers; fewer than 4 distinct points; a total length
            outside 20-400 mm (cm, m or pixels rather than mm); an outline that crosses or
            folds back on itself (naming the two segments); an outline whose concave side faces
            up (image rows run downwards: flip y); unknown landmark names, landmarks off the
            outline or out of order along it; a bad radius or margin.
        """
        pts = _checked_outline(outline_mm)
        R = _checked_length("lateral_radius_mm", lateral_radius_mm, positive=True)
        if margin is None:
            from ..model import ShapeParams

            p = ShapeParams.default()
            margin = MARGIN_PER_OFFSET * float(p.rho) / float(p.V0)
        m = _checked_length("margin", margin, positive=False)
        given = _checked_landmark_points(landmarks, pts)
        res = _resample_np(pts, OUTLINE_POINTS)
        h = float(_arc_np(res)[-1]) / (OUTLINE_POINTS - 1)
        snapped = {k: h * _nearest_np(res, v)[1] for k, v in given.items()}
        s, incisal = _estimate_landmarks(res, snapped)
        return cls(outline=res, lateral_radius=R, landmark_s=s, incisal=float(incisal),
                   margin=m, check=False)

    # ------------------------------------------------------------------ geometry
    @property
    def teeth_normal(self) -> jnp.ndarray:
        """Unit normal of the teeth plane pointing into the mouth (posterior)."""
        self._sphere_only("teeth_normal")
        # teeth_up runs from the incisal edge up to the gum; turning it by +90 degrees in the
        # sagittal plane points posterior, into the mouth.
        u = self.teeth_up
        return jnp.array([-u[1], u[0], 0.0])

    def virtual(self, margin: float | None = None) -> Palate:
        """The palate shrunk by ``margin`` mm (default :attr:`margin`), with margin 0.

        Every point of the virtual palate has a ball of radius ``margin`` around it inside the
        true palate.  Sphere: the sphere radius shrinks by ``margin`` and the rim under which
        the dome sets no bound drops by ``margin`` (:attr:`floor_drop`); the teeth plane moves
        ``margin`` mm into the mouth along :attr:`teeth_normal` and the strip grows by
        ``margin`` at each edge.  Outline: in the midsagittal plane the boundary moves
        ``margin`` towards the tongue (the excess there grows by ``margin``;
        :attr:`floor_drop` holds the total), and the coronal vault's radius shrinks by
        ``margin``, as the sphere's does -- the erosion of a circular vault by a ball is the
        concentric vault of radius ``R - margin``; adding the margin to the excess alone would
        leave the vault's steep sides too little room.  Usable under ``jit`` (the checks of the
        margin only run on concrete values).
        """
        m = self.margin if margin is None else jnp.asarray(margin, dtype=float)
        concrete = not _is_traced(m, self.margin, self.floor_drop)
        if self.kind == "outline":
            if concrete and not _is_traced(self.lateral_radius) and not (
                    np.isfinite(float(m)) and 0 <= float(m) < float(self.lateral_radius)):
                raise InputError(
                    f"virtual palate margin ({float(m)} mm) must be >= 0 and smaller than the "
                    f"vault's lateral radius ({float(self.lateral_radius)} mm)")
            return Palate(outline=self.outline, lateral_radius=self.lateral_radius - m,
                          landmark_s=self.landmark_s, incisal=self.incisal, margin=0.0,
                          floor_drop=self.floor_drop + m, check=False)
        if not isinstance(m, jax.core.Tracer) and not isinstance(self.radius, jax.core.Tracer):
            if not (np.isfinite(float(m)) and 0 <= float(m) < float(self.radius)):
                raise InputError(
                    f"virtual palate margin ({float(m)} mm) must be >= 0 and smaller than the "
                    f"radius ({float(self.radius)} mm)"
                )
        return Palate(
            self.center,
            self.radius - m,
            self.teeth_origin + m * (self.teeth_normal - self.teeth_up),
            self.teeth_up,
            self.teeth_height + 2.0 * m,
            self.teeth_half_width + m,
            0.0,
            floor_drop=self.floor_drop + m,
            check=False,
        )

    def sphere_excess(self, points: Any) -> jnp.ndarray:
        """How far (mm) each point lies outside the dome; <= 0 inside or below its rim."""
        self._sphere_only("sphere_excess")
        p = jnp.asarray(points)
        d = jnp.linalg.norm(p - self.center, axis=-1)
        above = p[..., 1] > self.center[1] - self.floor_drop
        return jnp.where(above, d - self.radius, -jnp.inf)

    def teeth_excess(self, points: Any) -> jnp.ndarray:
        """How far (mm) each point lies through the teeth strip; <= 0 when clear of it."""
        self._sphere_only("teeth_excess")
        p = jnp.asarray(points)
        rel = p - self.teeth_origin
        depth = -(rel @ self.teeth_normal)  # > 0 on the lips' side of the plane
        along = rel @ self.teeth_up
        within = (along >= 0) & (along <= self.teeth_height)
        within &= jnp.abs(p[..., 2]) <= self.teeth_half_width
        return jnp.where(within, depth, -jnp.inf)

    def excess(self, points: Any) -> jnp.ndarray:
        """The largest penetration (mm) of each point into the true palate; <= 0 inside.

        Parameters
        ----------
        points : (..., 3) array, mm

        Returns
        -------
        (...,) array, mm
            Sphere: ``max(sphere_excess, teeth_excess)`` (``-inf`` where neither bounds the
            point).  Outline: signed distance of ``(x, y)`` to the outline (> 0 away from the
            tongue) plus :func:`lateral_drop` of ``z`` plus :attr:`floor_drop`;
            :data:`UNBOUNDED_MM` where the point's nearest outline point is one of its ends.
            Jittable, finite gradients.
        """
        p = jnp.asarray(points)
        if self.kind == "sphere":
            return jnp.maximum(self.sphere_excess(p), self.teeth_excess(p))
        sd, _, over = _outline_query(self.outline, p[..., :2])
        ex = sd + lateral_drop(p[..., 2], self.lateral_radius) + self.floor_drop
        return jnp.where(over > 0, UNBOUNDED_MM, ex)

    def midsagittal_excess(self, pts2: Any) -> jnp.ndarray:
        """Largest penetration (mm, <= 0 inside) of points in the plane z = 0.

        Parameters
        ----------
        pts2 : (N, 2) array, mm
            Points ``(x, y)`` in the midsagittal plane.

        Returns
        -------
        (N,) array, mm
            Finite everywhere: :data:`UNBOUNDED_MM` where the palate sets no bound (sphere:
            below the dome's rim and outside the teeth strip's height; outline: beyond its
            ends), which keeps a penalty's derivatives finite.  Sphere: as
            :meth:`sphere_excess` and :meth:`teeth_excess` in z = 0 (so within the strip's half
            width).  The palate is the one given: its ``margin`` only says how far
            :meth:`virtual` shrinks it, and is not applied here.
        """
        pts2 = jnp.asarray(pts2)
        if self.kind == "outline":
            sd, _, over = _outline_query(self.outline, pts2)
            return jnp.where(over > 0, UNBOUNDED_MM, sd + self.floor_drop)
        c, r = self.center, self.radius
        o, up, h = self.teeth_origin, self.teeth_up[:2], self.teeth_height
        d = jnp.sqrt(jnp.sum((pts2 - c[:2]) ** 2, -1) + c[2] ** 2)
        dome = jnp.where(pts2[:, 1] > c[1] - self.floor_drop, d - r, -1e3)
        normal = jnp.array([-up[1], up[0]])  # into the mouth
        rel = pts2 - o[:2]
        along = rel @ up
        depth = -(rel @ normal)
        teeth = jnp.where((along >= 0) & (along <= h), depth, -1e3)
        return jnp.maximum(dome, teeth)

    def contains(self, points: Any, *, tol: float = 0.0) -> jnp.ndarray:
        """True for points inside the palate (within ``tol`` mm of its boundary counts)."""
        if self.kind == "outline":
            return self.excess(points) <= tol
        return (self.sphere_excess(points) <= tol) & (self.teeth_excess(points) <= tol)

    # ------------------------------------------------------------------ landmarks
    @property
    def landmarks(self) -> dict[str, np.ndarray]:
        """The named places on the palate's boundary, ``{name: (2,) (x, y) mm}`` in z = 0.

        Keys :data:`LANDMARKS` (front to back).  Sphere palate: ``incisor`` is the teeth
        strip's incisal edge and ``alveolar`` its gum end (the top of the strip); the others lie
        on the dome at the sagittal angles :data:`DOME_LANDMARK_DEGREES` about its centre (the
        places of the default tongue's contact sites).

        Outline palate: the places given to :meth:`from_contour`; each other one is estimated
        along the outline, in this order:

        * ``incisor``: the anterior end of the outline -- the incisal edge when the outline
          reaches it (:attr:`incisal`: its last ``INCISOR_RUN_MM`` descend by at least
          ``INCISOR_DROP_MM``), otherwise the point nearest the teeth the outline knows.
        * ``palatal``: the highest point of the outline (the vault of the hard palate) between
          the given places behind and in front of it.
        * ``alveolar``: with the incisal edge, the knee between it and the palatal point: the
          outline point farthest outside their chord (where the lingual face of the incisor
          turns into the palate); without it, the anterior end.
        * ``postalveolar``: half-way (arc length) between ``alveolar`` and ``palatal``.
        * ``velar`` and ``uvular``: :data:`VELAR_BEHIND_MM` and :data:`UVULAR_BEHIND_MM` of arc
          behind ``palatal`` (at least at the posterior end: on a trace that stops at the hard
          palate they fall on its end).

        For a virtual palate the places move with the boundary (towards the tongue).
        """
        if self.kind == "sphere":
            c, r = np.asarray(self.center), float(self.radius)
            o, u = np.asarray(self.teeth_origin), np.asarray(self.teeth_up)
            out = {"incisor": o[:2].copy(), "alveolar": (o + float(self.teeth_height) * u)[:2]}
            for name, deg in DOME_LANDMARK_DEGREES.items():
                phi = math.radians(deg)
                out[name] = c[:2] + r * np.array([math.cos(phi), math.sin(phi)])
            return {k: out[k] for k in LANDMARKS}
        pts, normals = self._outline_samples()
        s = np.asarray(self.landmark_s)
        return {k: _interp_np(pts, normals, self._spacing(), s[i])[0]
                for i, k in enumerate(LANDMARKS)}

    def landmark_normal(self, name: str) -> np.ndarray:
        """Inward unit normal (x, y) at landmark ``name``: the direction into the mouth.

        Sphere: the teeth strip's :attr:`teeth_normal` at ``incisor`` and ``alveolar``, towards
        the centre on the dome.  Outline: the outline's normal at the place (interpolated
        between the vertices' normals), on the tongue's side.
        """
        if name not in LANDMARKS:
            raise InputError(f"unknown palate landmark {name!r}; known: {', '.join(LANDMARKS)}")
        if self.kind == "sphere":
            if name in ("incisor", "alveolar"):
                return np.asarray(self.teeth_normal)[:2].copy()
            phi = math.radians(DOME_LANDMARK_DEGREES[name])
            return -np.array([math.cos(phi), math.sin(phi)])
        pts, normals = self._outline_samples()
        s = float(np.asarray(self.landmark_s)[LANDMARKS.index(name)])
        return -_interp_np(pts, normals, self._spacing(), s)[1]

    def _spacing(self) -> float:
        return float(_arc_np(np.asarray(self.outline))[-1]) / (OUTLINE_POINTS - 1)

    def _outline_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The boundary's midsagittal points (the outline moved ``floor_drop`` towards the
        tongue) and the outward vertex normals, NumPy."""
        o = np.asarray(self.outline, dtype=float)
        _, _, _, n_seg = _segments(jnp.asarray(o))
        vn = np.asarray(_vertex_normals(n_seg))
        return o - float(self.floor_drop) * vn, vn

    # ------------------------------------------------------------------ drawing
    def sagittal_outline(self, n: int = 200) -> dict[str, np.ndarray]:
        """Polylines (mm, z = 0) of the palate and the upper incisor, for drawing.

        Returns ``{"dome": (M, 2), "teeth": (K, 2)}``.  Sphere: the dome arc down to its rim
        (``n`` points) and the teeth strip drawn as a crown.  Outline: the boundary itself (for
        a virtual palate the outline's points moved onto it, but those that a sharp corner
        takes off it) and,
        when the outline reaches the incisal edge, a crown drawn on its lingual face from the
        ``alveolar`` landmark to the edge (else an empty ``(0, 2)`` array).
        """
        if self.kind == "outline":
            return self._outline_drawing()
        c = np.asarray(self.center)
        r = float(self.radius)
        # The bounding arc runs down to the rim at center[1] - floor_drop.
        below = float(np.arcsin(min(float(self.floor_drop) / r, 1.0)))
        ang = np.linspace(-below, np.pi + below, n)
        dome = np.stack([c[0] + r * np.cos(ang), c[1] + r * np.sin(ang)], axis=1)
        o = np.asarray(self.teeth_origin)
        u = np.asarray(self.teeth_up)
        nrm = np.asarray(self.teeth_normal)
        h = float(self.teeth_height)
        thick = 7.0  # drawn thickness of the incisor crown, mm (display only)
        lingual = np.array([o, o + h * u])[:, :2]
        labial = np.array([o + h * u - thick * nrm, o - 0.3 * thick * nrm])[:, :2]
        tooth = np.concatenate([lingual, labial, lingual[:1]])
        return {"dome": dome, "teeth": tooth}

    def _outline_drawing(self) -> dict[str, np.ndarray]:
        pts, _ = self._outline_samples()
        dome = pts
        if float(self.floor_drop) > 0:
            # Moved inwards, the points next to a sharp corner leave the boundary (they cross
            # over each other, or part around the corner); only those on it are drawn.
            ex = np.asarray(self.midsagittal_excess(jnp.asarray(pts)))
            dome = pts[(np.abs(ex) < 1e-3) | (ex == UNBOUNDED_MM)]
        if float(self.incisal) < 0.5:
            return {"dome": dome, "teeth": np.zeros((0, 2))}
        h = self._spacing()
        s = np.asarray(self.landmark_s)
        s_edge = float(s[LANDMARKS.index("incisor")])
        s_top = max(float(s[LANDMARKS.index("alveolar")]), s_edge - _CROWN_HEIGHT_MM)
        k = np.arange(OUTLINE_POINTS) * h
        inner = pts[(k > s_top) & (k < s_edge)]
        edge = _interp_np(pts, pts, h, s_edge)[0]
        top = _interp_np(pts, pts, h, s_top)[0]
        lingual = np.concatenate([[edge], inner[::-1], [top]])
        u = top - edge
        u = u / max(float(np.linalg.norm(u)), 1e-12)
        into = np.array([-u[1], u[0]])  # into the mouth, as the sphere's teeth_normal
        t = _CROWN_THICK_MM
        labial = np.array([top - t * into, edge - 0.3 * t * into])
        return {"dome": dome, "teeth": np.concatenate([lingual, labial, lingual[:1]])}

    def wireframe(self, n_along: int = 19, n_across: int = 13) -> tuple[np.ndarray, ...]:
        """Grids ``(X, Y, Z)`` (mm, shape ``(n_across, n_along)``) of the palate surface.

        Sphere: the half-sphere's meridians and parallels.  Outline: the surface at
        ``n_across`` lateral offsets within ``0.99 R``, each row the boundary's outline moved
        :func:`lateral_drop` towards the tongue.
        """
        if self.kind == "sphere":
            c = np.asarray(self.center)
            r = float(self.radius)
            u, w = np.meshgrid(np.linspace(0, np.pi, n_along), np.linspace(0, np.pi, n_across))
            return (c[0] + r * np.cos(u) * np.sin(w), c[1] + r * np.sin(u) * np.sin(w),
                    c[2] + r * np.cos(w))
        pts, vn = self._outline_samples()
        idx = np.round(np.linspace(0, OUTLINE_POINTS - 1, n_along)).astype(int)
        R = float(self.lateral_radius)
        z = np.linspace(-LATERAL_KNEE * R, LATERAL_KNEE * R, n_across)
        d = np.asarray(lateral_drop(jnp.asarray(z), R))
        X = pts[idx, 0][None] - d[:, None] * vn[idx, 0][None]
        Y = pts[idx, 1][None] - d[:, None] * vn[idx, 1][None]
        return X, Y, np.repeat(z[:, None], n_along, axis=1)

    def view_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners (x, y, z mm) of a box around the palate, for framing views."""
        if self.kind == "sphere":
            c, r = np.asarray(self.center), float(self.radius)
            lo = c - r
            hi = c + r
            o = np.asarray(self.teeth_origin)
            return np.minimum(lo, o), np.maximum(hi, o)
        pts, _ = self._outline_samples()
        R = float(self.lateral_radius)
        return (np.array([*pts.min(0), -R]), np.array([*pts.max(0), R]))


# ---------------------------------------------------------------------- outline construction
def _interp_np(pts: np.ndarray, normals: np.ndarray, h: float, s: float):
    """Point and unit normal at arc length ``s`` of an evenly spaced polyline (spacing ``h``)."""
    u = min(max(s / h, 0.0), OUTLINE_POINTS - 1.0)
    i = min(int(np.floor(u)), OUTLINE_POINTS - 2)
    f = u - i
    p = (1 - f) * pts[i] + f * pts[i + 1]
    n = (1 - f) * normals[i] + f * normals[i + 1]
    return p, n / max(float(np.linalg.norm(n)), 1e-12)


def _checked_length(name: str, value: Any, *, positive: bool) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a length in mm, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise InputError(f"{name} must be a finite length {'> 0' if positive else '>= 0'} mm, "
                         f"got {value!r}")
    return v


def _checked_outline(outline_mm: Any) -> np.ndarray:
    """The outline as distinct points, posterior -> anterior, or :class:`InputError`."""
    try:
        raw = np.asarray(outline_mm, dtype=float)
    except (TypeError, ValueError):
        raise InputError("palate outline must be an (N, 2) array of numbers (x, y in mm)") \
            from None
    if raw.ndim != 2 or raw.shape[1] != 2:
        raise InputError(f"palate outline must be an (N, 2) array (x, y in mm), got shape "
                         f"{raw.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(raw), axis=1))
    if bad.size:
        raise InputError(f"palate outline point {int(bad[0])} is not finite: "
                         f"{raw[bad[0]].tolist()}")
    # Consecutive repeats (a tracing tool's double clicks) carry no shape.
    keep = np.concatenate([[True], np.linalg.norm(np.diff(raw, axis=0), axis=1) > 1e-9])
    rows = np.flatnonzero(keep)
    pts = raw[keep]
    if len(np.unique(pts, axis=0)) < 4:
        raise InputError(f"palate outline needs at least 4 distinct points, got "
                         f"{len(np.unique(pts, axis=0))}")
    length = float(_arc_np(pts)[-1])
    lo, hi = OUTLINE_LENGTH_MM
    if length < lo:
        raise InputError(f"palate outline is {length:.3g} mm long, too short for a palate "
                         f"({lo:g}-{hi:g} mm): give it in mm, not cm or m")
    if length > hi:
        raise InputError(f"palate outline is {length:.4g} mm long, too long for a palate "
                         f"({lo:g}-{hi:g} mm): give it in mm, not in pixels or 0.1 mm")
    crossing = _first_crossing(pts, rows)
    if crossing is not None:
        raise InputError(f"palate outline crosses itself: {crossing}")
    # The tongue lies on the concave side: closed by the chord between its ends, the outline
    # of an arch runs clockwise when it goes posterior -> anterior.
    closed = np.concatenate([pts, pts[:1]])
    area = 0.5 * float(np.sum(_cross2(closed[:-1], closed[1:])))
    if abs(area) > 1e-3 * length * length:
        if area > 0:
            pts = pts[::-1].copy()
    elif pts[-1, 0] < pts[0, 0]:  # (nearly) straight: posterior is the smaller x
        pts = pts[::-1].copy()
    e = np.diff(pts, axis=0)
    inward_y = float(np.sum(-e[:, 0]))  # sum of the right-hand normals' y, length-weighted
    if inward_y >= 0:
        raise InputError(
            "palate outline arches downwards (its concave side, where the tongue goes, faces "
            "up): the frame is x anterior, y superior; image rows run downwards, so flip y")
    return pts


def _checked_landmark_points(landmarks: Any, pts: np.ndarray) -> dict[str, np.ndarray]:
    if landmarks is None:
        return {}
    if not isinstance(landmarks, dict):
        raise InputError(f"palate landmarks must be a dict name -> (x, y), got "
                         f"{type(landmarks).__name__}")
    out = {}
    for name, value in landmarks.items():
        if name not in LANDMARKS:
            raise InputError(f"unknown palate landmark {name!r}; known: {', '.join(LANDMARKS)}")
        try:
            p = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            p = np.full(3, np.nan)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise InputError(f"palate landmark {name!r} must be a finite point (x, y) in mm, "
                             f"got {value!r}")
        d, _ = _nearest_np(pts, p)
        if d > LANDMARK_TOL_MM:
            raise InputError(f"palate landmark {name!r} {np.round(p, 2).tolist()} is {d:.2f} mm "
                             f"off the outline (at most {LANDMARK_TOL_MM:g} mm)")
        out[name] = p
    return out


def _estimate_landmarks(res: np.ndarray, given: dict[str, float]) -> tuple[np.ndarray, bool]:
    """Arc lengths (from the posterior end) of :data:`LANDMARKS` on the resampled outline
    ``res``, the ``given`` ones kept; and whether the outline ends at the incisal edge."""
    h = float(_arc_np(res)[-1]) / (OUTLINE_POINTS - 1)
    s_all = np.arange(OUTLINE_POINTS) * h
    L = float(s_all[-1])
    s = dict(given)

    def y_at(u: float) -> float:
        return float(np.interp(u, s_all, res[:, 1]))

    drop = y_at(L - INCISOR_RUN_MM) - y_at(L)
    if "incisor" in s:
        incisal = abs(s["incisor"] - L) <= LANDMARK_TOL_MM
    else:
        s["incisor"] = L
        incisal = drop >= INCISOR_DROP_MM
    if "palatal" not in s:
        back = max([s[k] for k in ("velar", "uvular") if k in s], default=-np.inf)
        front = min(s[k] for k in ("incisor", "alveolar", "postalveolar") if k in s)
        window = (s_all > back) & (s_all < front)
        if not np.any(window):
            window = s_all <= front
        y = np.where(window, res[:, 1], -np.inf)
        # the highest point; of equal ones the most anterior
        s["palatal"] = float(s_all[OUTLINE_POINTS - 1 - int(np.argmax(y[::-1]))])
    if "alveolar" not in s:
        lo = s.get("postalveolar", s["palatal"])
        if incisal:
            a, b = _interp_np(res, res, h, lo)[0], _interp_np(res, res, h, s["incisor"])[0]
            chord = b - a
            nrm = np.array([-chord[1], chord[0]]) / max(float(np.linalg.norm(chord)), 1e-12)
            window = (s_all > lo) & (s_all < s["incisor"])
            out = np.where(window, (res - a) @ nrm, -np.inf)  # > 0: outside the chord
            s["alveolar"] = float(s_all[int(np.argmax(out))]) if np.any(window) else lo
        else:
            s["alveolar"] = s["incisor"]
    if "postalveolar" not in s:
        s["postalveolar"] = 0.5 * (s["alveolar"] + s["palatal"])
    if "velar" not in s:
        v = max(s["palatal"] - VELAR_BEHIND_MM, 0.0)
        if "uvular" in s and v < s["uvular"]:
            v = 0.5 * (s["uvular"] + s["palatal"])
        s["velar"] = v
    if "uvular" not in s:
        s["uvular"] = min(max(s["palatal"] - UVULAR_BEHIND_MM, 0.0), s["velar"])
    order = [s[k] for k in LANDMARKS]
    for i in range(len(LANDMARKS) - 1):
        if order[i] < order[i + 1] - 1e-9:
            raise InputError(
                f"palate landmarks out of order along the outline: {LANDMARKS[i + 1]!r} lies in "
                f"front of {LANDMARKS[i]!r} (expected, from the front: {', '.join(LANDMARKS)})")
    return np.array(order), bool(incisal)


def read_palate_csv(path: str | os.PathLike, *, lateral_radius_mm: float = LATERAL_RADIUS_MM,
                    margin: float | None = None) -> Palate:
    """Read a speaker's palate outline from a CSV file (:meth:`Palate.from_contour`).

    The file has a header row with the columns ``x_mm`` and ``y_mm`` (or ``x`` and ``y``) and
    optionally ``landmark``: a row whose landmark cell names one of :data:`LANDMARKS` gives
    that place (the others stay empty).  Lines starting with ``#`` are comments.

    Parameters
    ----------
    path : str or path-like
    lateral_radius_mm, margin : float
        As for :meth:`Palate.from_contour`.

    Returns
    -------
    Palate
        An outline palate.

    Raises
    ------
    InputError
        Naming the file (and the line, for a bad cell): missing file or columns, a cell that
        is not a number, an unknown or repeated landmark, or any problem of
        :meth:`Palate.from_contour`.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"palate file {p} does not exist")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"palate file {p} cannot be read: {exc}") from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"palate file {p} is empty")
    rows = list(csv.reader([ln for _, ln in lines]))
    header = [c.strip().lower() for c in rows[0]]
    cols = {}
    for want, names in (("x", ("x_mm", "x")), ("y", ("y_mm", "y"))):
        found = [header.index(n) for n in names if n in header]
        if not found:
            raise InputError(f"palate file {p}: the header {rows[0]} has no {names[0]} (or "
                             f"{names[1]}) column")
        cols[want] = found[0]
    lm_col = header.index("landmark") if "landmark" in header else None
    points, landmarks = [], {}
    for (line, _), row in zip(lines[1:], rows[1:], strict=True):
        values = []
        for key in ("x", "y"):
            cell = row[cols[key]].strip() if cols[key] < len(row) else ""
            try:
                values.append(float(cell))
            except ValueError:
                raise InputError(f"palate file {p}, line {line}: {header[cols[key]]} {cell!r} "
                                 "is not a number") from None
        points.append(values)
        name = row[lm_col].strip() if lm_col is not None and lm_col < len(row) else ""
        if name:
            if name not in LANDMARKS:
                raise InputError(f"palate file {p}, line {line}: unknown landmark {name!r}; "
                                 f"known: {', '.join(LANDMARKS)}")
            if name in landmarks:
                raise InputError(f"palate file {p}, line {line}: landmark {name!r} is given "
                                 "twice")
            landmarks[name] = values
    if not points:
        raise InputError(f"palate file {p} has a header but no points")
    try:
        return Palate.from_contour(np.array(points), landmarks or None,
                                   lateral_radius_mm=lateral_radius_mm, margin=margin)
    except InputError as exc:
        raise InputError(f"palate file {p}: {exc}") from None
