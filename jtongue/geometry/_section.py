"""Midsagittal section of the tongue surface (the cut ``z = 0``) and its dorsal outline."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from skimage import measure

from .._errors import InputError
from ..model import (
    ShapeParams,
    field_and_gradient_from_skeleton,
    field_from_skeleton,
    median_directions,
    skeleton,
)


@jax.jit
def _plane_field(P, rho, pts2):
    pts = jnp.concatenate([pts2, jnp.zeros_like(pts2[:, :1])], axis=1)
    return field_from_skeleton(P, rho, pts)


@jax.jit
def _plane_field_grad(P, rho, pts2):
    pts = jnp.concatenate([pts2, jnp.zeros_like(pts2[:, :1])], axis=1)
    f, g = field_and_gradient_from_skeleton(P, rho, pts)
    return f, g[:, :2]


def _pad(pts: np.ndarray, size: int) -> np.ndarray:
    out = np.empty((size, 2))
    out[: len(pts)] = pts
    out[len(pts):] = pts[0]
    return out


def sagittal_section(params: ShapeParams, *, spacing_mm: float = 0.5,
                     z_mm: float = 0.0) -> np.ndarray:
    """Closed polyline of the surface cut by the plane ``z = z_mm`` (default midsagittal).

    Parameters
    ----------
    params : ShapeParams
    spacing_mm : float
        Sampling grid of the contour search, mm; points are then moved onto the exact
        iso-line with Newton steps (error below 1e-6 mm).
    z_mm : float
        Lateral position of the cut.

    Returns
    -------
    (N, 2) array, mm
        ``(x, y)`` points, counter-clockwise, starting at the tip end (the point furthest along
        the tip direction) and running over the dorsum first.  The last point is not repeated.
    """
    if not (np.isfinite(spacing_mm) and spacing_mm > 0):
        raise InputError(f"spacing_mm must be a positive number of mm, got {spacing_mm}")
    params.validate()
    P = np.asarray(skeleton(params))
    rho, V0 = float(params.rho), float(params.V0)
    Pc = P.copy()
    Pc[:, 2] -= z_mm
    pad = 1.6 * rho / V0 + 2 * spacing_mm
    lo = P[:, :2].min(0) - pad
    hi = P[:, :2].max(0) + pad
    nx = int(math.ceil((hi[0] - lo[0]) / spacing_mm)) + 1
    ny = int(math.ceil((hi[1] - lo[1]) / spacing_mm)) + 1
    xs = lo[0] + spacing_mm * np.arange(nx)
    ys = lo[1] + spacing_mm * np.arange(ny)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    size = 1 << math.ceil(math.log2(len(grid)))
    vals = np.asarray(_plane_field(jnp.asarray(Pc), rho, _pad(grid, size)))[: len(grid)]
    vals = vals.reshape(nx, ny)
    contours = measure.find_contours(vals, V0)
    if not contours:
        raise InputError(f"the surface does not cross the plane z = {z_mm:g} mm")
    # The outer outline is the longest closed contour (holes would be shorter and inside it).
    c = max(contours, key=len)
    pts = lo + c * spacing_mm
    if np.allclose(pts[0], pts[-1]):
        pts = pts[:-1]
    # Newton steps onto the exact iso-line.
    size = max(1024, 1 << math.ceil(math.log2(len(pts))))
    for _ in range(4):
        f, g = _plane_field_grad(jnp.asarray(Pc), rho, _pad(pts, size))
        f = np.asarray(f)[: len(pts)]
        g = np.asarray(g)[: len(pts)]
        g2 = np.maximum((g * g).sum(1), 1e-300)
        pts = pts - ((f - V0) / g2)[:, None] * g
    # Orientation: counter-clockwise (positive signed area).
    area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    if area < 0:
        pts = pts[::-1]
    # Start at the tip end: the point furthest along the tip direction from vl0.
    t1 = float(median_directions(params)[0])
    tip_dir = -np.array([-math.cos(t1), math.sin(t1)])  # pointing anteriorly, out of the tip
    start = int(np.argmax((pts - P[0, :2]) @ tip_dir))
    return np.roll(pts, -start, axis=0)


def dorsal_outline(params: ShapeParams, *, spacing_mm: float = 0.5) -> np.ndarray:
    """The upper (dorsal) part of the midsagittal section, ordered root -> tip.

    It runs from the root end (the section point furthest beyond ``vl[3]`` along the last
    median edge) over the dorsum to the tip end.  Because :func:`sagittal_section` is
    counter-clockwise from the tip, the dorsum is the part from the start to the root end.
    """
    sec = sagittal_section(params, spacing_mm=spacing_mm)
    P = np.asarray(skeleton(params))
    t3 = float(median_directions(params)[2])
    root_dir = np.array([-math.cos(t3), math.sin(t3)])
    root = int(np.argmax((sec - P[3, :2]) @ root_dir))
    return sec[: root + 1][::-1].copy()
