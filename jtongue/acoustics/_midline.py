"""The tract across its midline: a semi-polar grid of lines, the wall and the tongue on each.

The vocal tract is measured on a fixed grid of lines across it (the grid method of Maeda's
articulatory model: parallel lines in the pharynx, lines through a centre in the mouth,
parallel lines towards the teeth).  On each line the outer wall (posterior pharyngeal wall,
velum, palate, the lingual face of the upper incisor) is where the line meets the wall
polyline, and the tongue is the last point of the line, counted from its interior start,
inside the tongue's midsagittal section ``f >= V0`` -- found by sampling the potential along
the line and refining with Newton steps, so it is a differentiable function of the
:class:`~jtongue.ShapeParams`.  Lines the tongue does not reach (below the root, in front of
the tip) take the tract width of the nearest line it does reach.

:data:`MAEDA_GRID` is the grid of maedeep 0.1.3's model (lines 6-30 of its 31; the grid of
``parametric/models/model_spec.json`` in the jtongue frame, 5 mm per grid unit, origin at
the upper incisal edge; see ``data_synthetic/maeda/README.md``).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..geometry import Palate
from ..model import ShapeParams, field_and_gradient_from_skeleton, field_from_skeleton, skeleton

#: Maeda's grid lines 6-30 in the jtongue frame: (x, y) of each line's interior start and its
#: unit direction towards the outer wall (mm; maedeep 0.1.3, ``semi-polar coordinates``).
MAEDA_GRID = np.array([
    (-34.9171, -42.2549, -0.980785, -0.195090),
    (-35.8925, -37.3510, -0.980785, -0.195090),
    (-36.8680, -32.4471, -0.980785, -0.195090),
    (-37.8434, -27.5431, -0.980785, -0.195090),
    (-38.8189, -22.6392, -0.980785, -0.195090),
    (-39.7943, -17.7353, -0.980785, -0.195090),
    (-40.7698, -12.8314, -0.980785, -0.195090),
    (-41.7452, -7.9274, -0.980785, -0.195090),
    (-41.7452, -7.9274, -1.000000, 0.000000),
    (-41.7452, -7.9274, -0.980785, 0.195090),
    (-41.7452, -7.9274, -0.923880, 0.382683),
    (-41.7452, -7.9274, -0.831470, 0.555570),
    (-41.7452, -7.9274, -0.707107, 0.707107),
    (-41.7452, -7.9274, -0.555570, 0.831470),
    (-41.7452, -7.9274, -0.382683, 0.923880),
    (-41.7452, -7.9274, -0.195090, 0.980785),
    (-41.7452, -7.9274, 0.000000, 1.000000),
    (-41.7452, -7.9274, 0.195090, 0.980785),
    (-41.7452, -7.9274, 0.382683, 0.923880),
    (-37.1258, -9.8409, 0.382683, 0.923880),
    (-32.5064, -11.7543, 0.382683, 0.923880),
    (-27.8870, -13.6677, 0.382683, 0.923880),
    (-23.2676, -15.5811, 0.382683, 0.923880),
    (-18.6482, -17.4945, 0.382683, 0.923880),
    (-14.0288, -19.4079, 0.382683, 0.923880),
])
#: Maeda's grid line number of the first row of :data:`MAEDA_GRID`.
MAEDA_FIRST_LINE = 6

#: Default posterior pharyngeal wall, for palates whose outline stops above the pharynx (the
#: sphere palate, a hard-palate trace): a vertical wall at Maeda's mean pharyngeal depth
#: (x = -75 mm, the mean of his wall on lines 6-13) from below the larynx up to 20 mm below
#: the incisal edge, joined straight to the palate's posterior end.
PHARYNX_WALL_X_MM = -75.0
PHARYNX_WALL_BOTTOM_MM = -70.0
PHARYNX_WALL_TOP_MM = -20.0

#: How far the wall's lowest segment is continued downwards, mm.
WALL_EXTENSION_MM = 15.0
#: Samples of the potential along each grid line.
LINE_SAMPLES = 64
#: Newton steps onto the iso-line after the sampled bracket.
NEWTON_STEPS = 3
#: Cosine of the largest angle between the tongue's outward normal and a grid line for the
#: crossing to count as the tract's inner wall.
FACING_COS = 0.5
#: Tract width on the two lowest grid lines (Maeda's lines 6-7: the epiglottis, which the
#: tongue model does not have), mm: the mean of Maeda's 41 committed shapes.
EPIGLOTTIS_GAPS_MM = (5.68, 8.22)
#: Smallest tract width kept on a line where the tongue touches or crosses the wall, mm.
MIN_GAP_MM = 0.05


def tract_wall(palate: Palate | None = None) -> np.ndarray:
    """The outer wall of the tract in the midsagittal plane, posterior -> anterior (mm).

    Outline palate: its outline, with the default pharyngeal wall (:data:`PHARYNX_WALL_X_MM`)
    below it when the outline does not reach down to :data:`PHARYNX_WALL_TOP_MM`.  Sphere
    palate: the default pharyngeal wall, the dome arc from its posterior rim to where it meets
    the teeth line, and the lingual face of the incisor down to its edge.
    """
    palate = Palate.default() if palate is None else palate
    if not isinstance(palate, Palate):
        raise InputError(f"palate must be a jtongue Palate, got {type(palate).__name__}")
    if palate.kind == "outline":
        pts = np.asarray(palate.outline, dtype=float)
    else:
        c = np.asarray(palate.center, dtype=float)[:2]
        r = float(palate.radius)
        o = np.asarray(palate.teeth_origin, dtype=float)[:2]
        u = np.asarray(palate.teeth_up, dtype=float)[:2]
        u = u / np.linalg.norm(u)
        # the teeth line o + t u meets the circle at t > 0 (the incisal edge is inside it)
        oc = o - c
        b = float(oc @ u)
        t = -b + math.sqrt(max(b * b - float(oc @ oc - r * r), 0.0))
        meet = o + t * u
        phi_end = math.atan2(meet[1] - c[1], meet[0] - c[0])
        below = math.asin(min(float(palate.floor_drop) / r, 1.0))
        ang = np.linspace(math.pi + below, phi_end, 96)
        dome = c + r * np.stack([np.cos(ang), np.sin(ang)], 1)
        pts = np.concatenate([dome, [o]])
    if pts[0, 1] > PHARYNX_WALL_TOP_MM:
        wall = np.array([[PHARYNX_WALL_X_MM, PHARYNX_WALL_BOTTOM_MM],
                         [PHARYNX_WALL_X_MM, PHARYNX_WALL_TOP_MM]])
        pts = np.concatenate([wall, pts])
    # continue the lowest segment 15 mm down, so that the lowest grid line meets a wall traced
    # just to it (a resampled outline may end a hair short of it)
    d = pts[0] - pts[1]
    pts = np.concatenate([[pts[0] + WALL_EXTENSION_MM * d / np.linalg.norm(d)], pts])
    return pts


def wall_crossings(wall: np.ndarray, grid: np.ndarray = MAEDA_GRID) -> np.ndarray:
    """Distance along each grid line from its start to the wall (mm; the nearest crossing
    beyond the start).

    Raises
    ------
    InputError
        A grid line that misses the wall.
    """
    s, u = grid[:, :2], grid[:, 2:]
    a, b = wall[:-1], wall[1:]
    e = b - a
    out = np.empty(len(grid))
    for i in range(len(grid)):
        # s + t u = a + w e  ->  [u, -e] (t, w) = a - s
        det = u[i, 0] * (-e[:, 1]) - u[i, 1] * (-e[:, 0])
        rhs = a - s[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (rhs[:, 0] * (-e[:, 1]) - rhs[:, 1] * (-e[:, 0])) / det
            w = (u[i, 0] * rhs[:, 1] - u[i, 1] * rhs[:, 0]) / det
        ok = (np.abs(det) > 1e-12) & (w >= -1e-9) & (w <= 1 + 1e-9) & (t > 0)
        if not np.any(ok):
            raise InputError(f"grid line {i} (start {s[i].round(1).tolist()} mm) does not meet "
                             "the tract wall: the palate outline does not span the tract")
        out[i] = float(np.min(t[ok]))
    return out


def _tongue_distance(P, rho, V0, start, direction, reach):
    """Distance along each line to the tongue's outer crossing, and whether there is one.

    The search (samples, bracket, Newton steps) runs without derivatives; the result's
    derivative comes from one last Newton step on the exact field with the slope held fixed,
    which is the implicit-function derivative ``dv = -df / (df/dv)`` (first derivatives of
    the field only, so it compiles and runs fast under ``grad`` and ``jacfwd``).
    """
    Ps, rhos, V0s = (jax.lax.stop_gradient(a) for a in (P, rho, V0))
    frac = jnp.linspace(0.0, 1.0, LINE_SAMPLES)
    t = reach[:, None] * frac[None, :]  # (L, K)
    pts2 = start[:, None, :] + t[..., None] * direction[:, None, :]
    pts = jnp.concatenate([pts2, jnp.zeros_like(pts2[..., :1])], -1).reshape(-1, 3)
    f = field_from_skeleton(Ps, rhos, pts).reshape(t.shape)
    inside = f >= V0s
    found = jnp.any(inside, axis=1)
    # the last inside sample, and the crossing between it and the next one
    k = (LINE_SAMPLES - 1) - jnp.argmax(inside[:, ::-1], axis=1)
    k = jnp.clip(k, 0, LINE_SAMPLES - 2)
    take = jax.vmap(lambda row, i: row[i])
    f0, f1 = take(f, k), take(f, k + 1)
    t0, t1 = take(t, k), take(t, k + 1)
    lam = jnp.clip((f0 - V0s) / jnp.where(f0 - f1 > 0, f0 - f1, 1.0), 0.0, 1.0)
    v = t0 + lam * (t1 - t0)

    def on_line(v_):
        p2 = start + v_[:, None] * direction
        return jnp.concatenate([p2, jnp.zeros_like(p2[:, :1])], -1)

    def newton(_, v_):
        fv_, g_ = field_and_gradient_from_skeleton(Ps, rhos, on_line(v_))
        slope_ = jnp.sum(g_[:, :2] * direction, -1)
        step = (fv_ - V0s) / jnp.where(slope_ < 0, slope_, -1.0)
        return jnp.clip(v_ - jnp.clip(step, -1.0, 1.0), t0 - 1e-9, t1 + 1e-9)

    # a loop, not unrolled: one copy of the field's program
    v = jax.lax.stop_gradient(jax.lax.fori_loop(0, NEWTON_STEPS, newton, v))
    fv, g = field_and_gradient_from_skeleton(Ps, rhos, on_line(v))
    slope = jnp.sum(g[:, :2] * direction, -1)
    # the surface faces the wall there (outward normal -grad f within 60 degrees of the line):
    # under the root and the tip the section curves away and is not the tract's inner wall
    facing = -slope >= FACING_COS * jnp.linalg.norm(g[:, :2], axis=-1)
    safe = jnp.where(slope < 0, slope, -1.0)
    # value unchanged (f(v) = V0 there); derivative -(df/dparams) / (df/dv)
    v = v - (field_from_skeleton(P, rho, on_line(v)) - V0 - (fv - V0s)) / safe
    return v, found & facing


def tract_gaps(params: ShapeParams, reach: jnp.ndarray, grid=MAEDA_GRID,
               fixed: jnp.ndarray | None = None) -> jnp.ndarray:
    """Width of the tract along each grid line, wall minus tongue (mm, >= MIN_GAP_MM).

    ``fixed`` (L,) gives the width of lines the tongue model does not cover (NaN elsewhere;
    default :data:`EPIGLOTTIS_GAPS_MM` on the two lowest lines).  Lines without a tongue
    crossing that faces the wall take the width of the nearest line with one (or a fixed one).
    """
    grid = jnp.asarray(grid)
    n = grid.shape[0]
    if fixed is None:
        fixed = default_fixed_gaps(n)
    P = skeleton(params)
    start, direction = grid[:, :2], grid[:, 2:]
    v, found = _tongue_distance(P, params.rho, params.V0, start, direction, reach)
    is_fixed = jnp.isfinite(fixed)
    gap = jnp.where(is_fixed, jnp.where(is_fixed, fixed, 0.0), jnp.maximum(reach - v, MIN_GAP_MM))
    found = found | is_fixed
    idx = jnp.arange(n)
    cost = jnp.abs(idx[:, None] - idx[None, :]) + jnp.where(found, 0, 10 ** 6)[None, :]
    nearest = jnp.argmin(cost, axis=1)
    return jnp.where(found, gap, gap[nearest])


def default_fixed_gaps(n: int) -> jnp.ndarray:
    """(n,) widths fixed independently of the tongue: :data:`EPIGLOTTIS_GAPS_MM` on the two
    lowest grid lines, NaN (the tongue's) on the others."""
    out = np.full(n, np.nan)
    out[: len(EPIGLOTTIS_GAPS_MM)] = EPIGLOTTIS_GAPS_MM
    return jnp.asarray(out)
