"""Area function of the vocal tract: sagittal widths on the grid -> areas, glottis -> lips.

The tract is a sequence of points pairs (inner, outer) on lines across it, glottis -> lips:

1. the larynx line and a line half-way between it and the first grid line (Maeda's two larynx
   points; :class:`Larynx`, default Maeda's mean larynx);
2. the grid lines (:data:`~jtongue.acoustics.MAEDA_GRID`): tongue and wall on each line;
3. the lip line at the incisors and the lip end (:class:`Lips`): the upper lip is
   ``LIP_ABOVE_INCISOR_MM`` above the incisal edge, the lower one ``height_mm`` below it, the
   lip end ``protrusion_mm`` in front.

Between two consecutive lines the section is the quadrilateral of their four points; its mean
sagittal width is ``w = area / d`` with ``d`` the distance between the lines' midpoints, its
length is ``d`` (Maeda's construction, maedeep 0.1.3 ``modeltools.contour_to_area_function``).
The cross-sectional area is ``A = k alpha_j w^beta_j`` (w in cm, A in cm^2), the power law of
Heinz & Stevens (1964, "On the derivation of area functions and acoustic spectra from
cineradiographic films of speech", JASA 36, 1037) with the region-dependent coefficients of
Maeda's model (:data:`ALPHA`, :data:`BETA`, by grid line: pharynx alpha 1.8, beta 1.2; velar
and palatal region alpha 1.7, beta 1.3-1.5; alveolar and incisor region alpha 1.8-2.6, beta
1.5; as shipped in maedeep's ``model_spec.json``, "sagittal-area coefficients") and maedeep's
overall factor ``k = AREA_FACTOR = 1.4``.  The two lip sections are elliptic,
``pi height width / 4``, each half the protrusion long.  The sections are then resampled
to :data:`SECTIONS` tubes of equal length (linear interpolation of the areas at the sections'
ends, as maedeep's ``AreaFunction.interpolate``), a fixed size for jit and vmap.

``scale`` multiplies every distance before the mapping (maedeep's acoustics use its ``size
correction`` 1.1 on the 5 mm-per-unit geometry the Maeda contours are exported in).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError, check_positive
from ..geometry import Palate
from ..model import ShapeParams
from ._midline import (
    MAEDA_FIRST_LINE,
    MAEDA_GRID,
    default_fixed_gaps,
    tract_gaps,
    tract_wall,
    wall_crossings,
)

#: Maeda's sagittal-distance-to-area coefficients by grid line 0-30 (maedeep 0.1.3).
ALPHA = np.array([1.8] * 17 + [1.7] * 9 + [1.8, 1.8, 1.9, 2.0, 2.6])
BETA = np.array([1.2] * 16 + [1.3, 1.4, 1.4] + [1.5] * 12)
#: maedeep's overall factor on the power law (``1.4 * alpha * w ** beta``).
AREA_FACTOR = 1.4
#: Tubes of the resampled area function.
SECTIONS = 40
#: The upper lip's inner edge above the upper incisal edge, mm (maedeep's incisor-lip
#: distance, 0.8 cm, on the 5 mm-per-unit geometry).
LIP_ABOVE_INCISOR_MM = 8.0


class AreaFunction(NamedTuple):
    """A tube, glottis -> lips: ``area_mm2`` and ``length_mm`` per section (arrays (..., N))."""

    area_mm2: Any
    length_mm: Any

    @property
    def total_length_mm(self) -> Any:
        """Length of the tract, mm."""
        return jnp.sum(jnp.asarray(self.length_mm), -1)


class Lips(NamedTuple):
    """The lip opening: ``height_mm`` (upper-lower lip distance), ``width_mm`` (corner to
    corner) and ``protrusion_mm`` (the lip tube's length).  Default: Maeda's mean lips."""

    height_mm: Any = 7.2047
    width_mm: Any = 24.4034
    protrusion_mm: Any = 6.5094

    @property
    def area_mm2(self) -> Any:
        """Area of the elliptic opening, mm^2."""
        return jnp.pi * jnp.asarray(self.height_mm) * jnp.asarray(self.width_mm) / 4


class Larynx(NamedTuple):
    """The larynx line: its inner (anterior) and outer (posterior) points, (x, y) mm.
    Default: Maeda's mean larynx (larynx parameter 0)."""

    inner_mm: Any = (-49.3316, -58.1836)
    outer_mm: Any = (-63.1932, -58.9631)


def _check_lips(lips: Lips) -> Lips:
    if not isinstance(lips, Lips):
        raise InputError(f"lips must be a jtongue.acoustics.Lips, got {type(lips).__name__}")
    for name in ("height_mm", "width_mm", "protrusion_mm"):
        v = getattr(lips, name)
        if not isinstance(v, jax.core.Tracer):
            check_positive(f"lips.{name}", float(v))
    return lips


def _tri_area(a, b, c):
    return 0.5 * jnp.abs((b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
                         - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0]))


def sections_from_lines(inner, outer, coefficient_lines, lips: Lips, scale=1.0):
    """Area function (unresampled) from the points on the lines, glottis -> lips.

    Parameters
    ----------
    inner, outer : (M, 2) arrays, mm
        Tongue-side and wall-side points of the lines from the larynx to the lip line
        (included); the lip end is added from ``lips``.
    coefficient_lines : (M - 1,) int array
        Maeda grid line whose coefficients map each of the M - 1 sections.
    lips : Lips
    scale : float
        Factor on every distance.

    Returns
    -------
    AreaFunction
        M + 1 sections: M - 1 quadrilaterals and two lip sections.
    """
    inner, outer = jnp.asarray(inner), jnp.asarray(outer)
    p0, q0, p1, q1 = inner[:-1], outer[:-1], inner[1:], outer[1:]
    quad = _tri_area(p0, q0, p1) + _tri_area(q0, q1, p1)
    d = 0.5 * jnp.linalg.norm((p0 + q0) - (p1 + q1), axis=-1)
    d = jnp.maximum(d, 1e-6)
    w_cm = scale * quad / d / 10.0
    j = np.asarray(coefficient_lines)
    area = 100.0 * AREA_FACTOR * ALPHA[j] * w_cm ** BETA[j]
    length = scale * d
    lip_a = scale ** 2 * lips.area_mm2
    lip_l = 0.5 * scale * jnp.asarray(lips.protrusion_mm)
    area = jnp.concatenate([area, jnp.stack([lip_a, lip_a])])
    length = jnp.concatenate([length, jnp.stack([lip_l, lip_l])])
    # maedeep's floors: 1e-11 m^2 and 0.1 mm
    return AreaFunction(jnp.maximum(area, 1e-5), jnp.maximum(length, 0.1))


def resample(af: AreaFunction, n: int = SECTIONS) -> AreaFunction:
    """``n`` tubes of equal length, areas linearly interpolated (and extrapolated) at the
    sections' ends, as maedeep's ``AreaFunction.interpolate``."""
    a, l_ = jnp.asarray(af.area_mm2), jnp.asarray(af.length_mm)
    x = jnp.cumsum(l_)
    total = x[-1]
    xo = total * jnp.arange(1, n + 1) / n
    i = jnp.clip(jnp.searchsorted(x, xo), 1, x.shape[0] - 1)
    x0, x1, a0, a1 = x[i - 1], x[i], a[i - 1], a[i]
    out = a0 + (a1 - a0) * (xo - x0) / jnp.where(x1 > x0, x1 - x0, 1.0)
    return AreaFunction(jnp.maximum(out, 1e-5), jnp.full((n,), total / n))


def _lip_line(lips: Lips):
    top = jnp.array([0.0, LIP_ABOVE_INCISOR_MM])
    return top - jnp.array([0.0, 1.0]) * jnp.asarray(lips.height_mm), top


def lines_area_function(inner_grid, outer_grid, lips: Lips, larynx: Larynx, scale=1.0,
                        n: int = SECTIONS) -> AreaFunction:
    """Area function from the tongue and wall points on the grid lines (Maeda's lines 6-30),
    with the larynx and the lips around them, resampled to ``n`` tubes."""
    if not any(isinstance(v, jax.core.Tracer) for v in (inner_grid, outer_grid, scale)):
        # called eagerly: one compiled program instead of many small dispatches
        return _lines_jit(jnp.asarray(inner_grid, dtype=float),
                          jnp.asarray(outer_grid, dtype=float), _as_arrays(lips),
                          _as_arrays(larynx), jnp.asarray(float(scale)), n)
    return _lines(inner_grid, outer_grid, lips, larynx, scale, n)


def _lines(inner_grid, outer_grid, lips, larynx, scale, n):
    li, lo = jnp.asarray(larynx.inner_mm, dtype=float), jnp.asarray(larynx.outer_mm, dtype=float)
    inner_grid, outer_grid = jnp.asarray(inner_grid), jnp.asarray(outer_grid)
    mi, mo = 0.5 * (li + inner_grid[0]), 0.5 * (lo + outer_grid[0])
    lip_in, lip_out = _lip_line(lips)
    inner = jnp.concatenate([li[None], mi[None], inner_grid, lip_in[None]])
    outer = jnp.concatenate([lo[None], mo[None], outer_grid, lip_out[None]])
    # sections 1 .. M-1 use Maeda's coefficients of line (section + 3)
    lines = np.arange(1, inner.shape[0]) + MAEDA_FIRST_LINE - 3
    return resample(sections_from_lines(inner, outer, lines, lips, scale), n)


_lines_jit = jax.jit(_lines, static_argnames="n")


class Tract(NamedTuple):
    """The fixed part of a tract: the grid, the wall's distance on each line, the wall points."""

    grid: np.ndarray
    reach: np.ndarray
    wall_points: np.ndarray


def tract(palate: Palate | None = None, grid: np.ndarray = MAEDA_GRID) -> Tract:
    """The grid lines and where they meet the wall of ``palate`` (default
    :meth:`Palate.default`, with the default pharyngeal wall)."""
    grid = np.asarray(grid, dtype=float)
    reach = wall_crossings(tract_wall(palate), grid)
    return Tract(grid, reach, grid[:, :2] + reach[:, None] * grid[:, 2:])


@jax.jit
def _area_from_params(params, grid, reach, wall_points, lips, larynx, scale, fixed):
    gaps = tract_gaps(params, reach, grid, fixed)
    inner = wall_points - gaps[:, None] * grid[:, 2:]
    return lines_area_function(inner, wall_points, lips, larynx, scale)


def area_function(params: ShapeParams, palate: Palate | None = None, *,
                  lips: Lips | None = None, larynx: Larynx | None = None,
                  scale: float = 1.0, tract_: Tract | None = None,
                  fixed_gaps_mm: Any = None) -> AreaFunction:
    """The area function of a tongue shape, glottis -> lips (:data:`SECTIONS` tubes).

    Parameters
    ----------
    params : ShapeParams
        The tongue.
    palate : Palate, optional
        The wall: default :meth:`Palate.default`; a speaker's own
        :meth:`Palate.from_contour` (with the posterior pharyngeal wall when traced; else the
        default pharyngeal wall is added).
    lips : Lips, optional
        The lip opening (default Maeda's mean lips).
    larynx : Larynx, optional
        The larynx line (default Maeda's mean larynx).
    scale : float
        Factor on every distance (1: the geometry as it is).
    tract_ : Tract, optional
        The precomputed :func:`tract` of the palate (saves the wall crossings in loops).
    fixed_gaps_mm : (L,) array, optional
        Tract widths on the grid lines that the tongue model does not cover (NaN: the
        tongue's).  Default: Maeda's mean epiglottis on the two lowest lines
        (:data:`~jtongue.acoustics.EPIGLOTTIS_GAPS_MM`).

    Returns
    -------
    AreaFunction
        ``area_mm2`` and ``length_mm``, (SECTIONS,) each.
    """
    if not isinstance(params, ShapeParams):
        raise InputError(f"params must be a jtongue.ShapeParams, got {type(params).__name__}")
    lips = _check_lips(Lips() if lips is None else lips)
    larynx = Larynx() if larynx is None else larynx
    check_positive("scale", float(scale))
    t = tract(palate) if tract_ is None else tract_
    n = len(t.grid)
    if fixed_gaps_mm is None:
        fixed = default_fixed_gaps(n)
    else:
        fixed = np.asarray(fixed_gaps_mm, dtype=float)
        if fixed.shape != (n,) or np.any(np.isfinite(fixed) & ~(fixed > 0)):
            raise InputError(f"fixed_gaps_mm must be ({n},) widths > 0 mm or NaN, got shape "
                             f"{fixed.shape}")
    return _area_from_params(params, jnp.asarray(t.grid), jnp.asarray(t.reach),
                             jnp.asarray(t.wall_points), _as_arrays(lips),
                             _as_arrays(larynx), jnp.asarray(float(scale)),
                             jnp.asarray(fixed))


def _as_arrays(t):
    return type(t)(*(jnp.asarray(v, dtype=float) for v in t))


def lips_from_aus(aus: dict[int, float]) -> Lips:
    """A lip opening from FACS Action Unit intensities (0-1), as the speech tracks carry them.

    A linear reading of the lip AUs (a heuristic, as the AU targets themselves are): lips part
    (AU25), jaw drop (AU26) and mouth stretch (AU27) open the lips; the lip stretcher (AU20) and
    the smile (AU12) widen them and shorten the lip tube; the lip pucker (AU18) and funneler
    (AU22) narrow and protrude them; the lip tightener (AU23) and presser (AU24) close them.
    All-zero AUs give a 2 mm x 30 mm slit, 6.5 mm long (Maeda's mean protrusion).

    Parameters
    ----------
    aus : dict
        ``{AU number: intensity}``; AUs left out are 0.

    Returns
    -------
    Lips
    """
    a = {int(k): float(v) for k, v in dict(aus).items()}

    def g(k: int) -> float:
        return a.get(k, 0.0)

    height = 2.0 + 6.0 * g(25) + 8.0 * g(26) + 6.0 * g(27) - 4.0 * g(23) - 6.0 * g(24)
    width = 30.0 + 10.0 * g(20) + 6.0 * g(12) - 12.0 * g(18) - 6.0 * g(22) - 5.0 * g(23)
    protrusion = 6.5 + 8.0 * g(18) + 6.0 * g(22) - 3.0 * g(20) - 2.0 * g(12)
    return Lips(max(height, 0.5), max(width, 4.0), max(protrusion, 2.0))
