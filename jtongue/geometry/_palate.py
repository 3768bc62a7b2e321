"""Palate and upper teeth (paper §5): a half-sphere and a finite planar strip.

Frame (docs/model.md, "Frame"): mm, x anterior, y superior, z lateral (speaker's left); the
origin is the upper incisal edge.
The tongue lives *inside* the palate: below the sphere's centre height the half-sphere sets no
bound (that is the floor of the mouth and the pharynx), above it a point must lie within the
sphere.  The teeth strip is a rectangle hanging from the alveolar region down to the incisal
edge; a point on its anterior side (the lips' side) inside the rectangle's extent penetrates the
teeth.

The *virtual* palate is the same shapes shrunk by a margin: the skeleton is kept inside it so
that the soft surface around the skeleton stays inside the true palate.
"""

from __future__ import annotations

from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError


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
    for name, value in (("margin", margin), ("floor_drop", floor_drop)):
        v = _as_floats(name, value)
        if v.shape != () or not np.isfinite(v) or v < 0:
            raise InputError(f"Palate.{name} must be a finite length >= 0 mm, got {v.tolist()}")


class Palate(eqx.Module):
    """Half-sphere palate plus upper-teeth strip.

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
        The dome bounds the points above ``center[1] - floor_drop``; 0 for a true palate, the
        margin for a virtual one (the region below the dome's rim is eroded too).
    """

    center: Any
    radius: Any
    teeth_origin: Any
    teeth_up: Any
    teeth_height: Any
    teeth_half_width: Any
    margin: Any = 0.0
    floor_drop: Any = 0.0

    def __init__(self, center, radius, teeth_origin, teeth_up, teeth_height,
                 teeth_half_width, margin=0.0, *, floor_drop=0.0, check: bool = True):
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
        if check:
            self._check()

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

    def check_tongue(self, params: Any, *, margin: float | None = 0.0) -> None:
        """Raise ``ValueError`` when the tongue root of ``params`` lies outside this palate.

        Pass 1 (:func:`jtongue.geometry.avoid_penetration`) turns the median chain about its
        root ``vl[3]`` and never moves the root itself, so a palate whose sphere does not
        contain the root cannot hold the tongue.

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

    # ------------------------------------------------------------------ geometry
    @property
    def teeth_normal(self) -> jnp.ndarray:
        """Unit normal of the teeth plane pointing into the mouth (posterior)."""
        # teeth_up runs from the incisal edge up to the gum; turning it by +90 degrees in the
        # sagittal plane points posterior, into the mouth.
        u = self.teeth_up
        return jnp.array([-u[1], u[0], 0.0])

    def virtual(self, margin: float | None = None) -> Palate:
        """The palate shrunk by ``margin`` mm (default :attr:`margin`), with margin 0.

        Every point of the virtual palate has a ball of radius ``margin`` around it inside the
        true palate: the sphere radius shrinks by ``margin`` and the rim under which the dome
        sets no bound drops by ``margin`` (:attr:`floor_drop`); the teeth plane moves
        ``margin`` mm into the mouth along :attr:`teeth_normal` and the strip grows by
        ``margin`` at each edge.  Usable under ``jit`` (the check that the margin is smaller
        than the radius only runs on concrete values).
        """
        m = self.margin if margin is None else jnp.asarray(margin, dtype=float)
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
        p = jnp.asarray(points)
        d = jnp.linalg.norm(p - self.center, axis=-1)
        above = p[..., 1] > self.center[1] - self.floor_drop
        return jnp.where(above, d - self.radius, -jnp.inf)

    def teeth_excess(self, points: Any) -> jnp.ndarray:
        """How far (mm) each point lies through the teeth strip; <= 0 when clear of it."""
        p = jnp.asarray(points)
        rel = p - self.teeth_origin
        depth = -(rel @ self.teeth_normal)  # > 0 on the lips' side of the plane
        along = rel @ self.teeth_up
        within = (along >= 0) & (along <= self.teeth_height)
        within &= jnp.abs(p[..., 2]) <= self.teeth_half_width
        return jnp.where(within, depth, -jnp.inf)

    def contains(self, points: Any, *, tol: float = 0.0) -> jnp.ndarray:
        """True for points inside the palate (within ``tol`` mm of its boundary counts)."""
        return (self.sphere_excess(points) <= tol) & (self.teeth_excess(points) <= tol)

    def sagittal_outline(self, n: int = 200) -> dict[str, np.ndarray]:
        """Polylines (mm, z = 0) of the dome arc and the teeth strip for drawing."""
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
