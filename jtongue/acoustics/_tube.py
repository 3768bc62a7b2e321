"""Lossy concatenated-tube acoustics: chain matrices, lip radiation, formants and bandwidths.

The vocal tract is a chain of short cylinders, glottis -> lips.  Each section ``k`` (area
``A``, length ``l``, perimeter ``S = 2 sqrt(pi A)``) is a lossy transmission line (Sondhi &
Schroeter 1987, "A hybrid time-frequency domain articulatory speech synthesizer", IEEE Trans.
ASSP 35(7), eqs. for the per-unit-length series impedance and shunt admittance):

* series impedance ``Z = R + j w rho / A`` with viscous resistance
  ``R = S sqrt(rho mu w / 2) / (2 A^2)``;
* shunt admittance ``Y = G + j w A / (rho c^2) + 1 / Z_wall`` with thermal conduction
  ``G = (gamma - 1) S / (rho c^2) sqrt(lambda w / (2 c_p rho))`` and a yielding wall of
  resistance, mass and stiffness per unit area ``Z_wall = (r_w + j w m_w + k_w / (j w)) / S^2``;
* propagation constant ``g = sqrt(Z Y)``; the section's chain matrix is
  ``[[cosh g l, -sinh g l / Y0], [-Y0 sinh g l, cosh g l]]`` with ``Y0 = A / (rho c)``.

The lips radiate into a piston-in-a-sphere load ``Z_rad = rho w^2 / (2 pi c) + j 8 rho w /
(3 pi^1.5 sqrt(A_lips))`` and the glottis end is an ideal volume-velocity source, so the
volume-velocity transfer function is ``H = U_lips / U_glottis = 1 / (A - C Z_rad)`` of the
product of the section matrices taken lips first.  This is, term for term, the ``'tmm'``
transfer function of maedeep 0.1.3 (``signaltools.ChainMatrix`` and
``Waveguide.computetransferfunction``), with its constants (:data:`MAEDA`: air at 37 degC,
Birkholz's wall parameters), so that the two agree like for like.

Formants are the peaks of ``|H|``: a fixed frequency grid finds the first ``n`` local maxima,
then three parabolic refinements on ``log |H|`` at 3 points around each (steps
:data:`REFINE_STEPS_HZ`) place each peak; the bandwidth is the -3 dB width of a single
resonance with that curvature (``B = 2 / sqrt(-d^2 log|H| / df^2)``).  All arrays are
fixed-size, so every function jits, vmaps and differentiates (the formant is a smooth
function of the areas between the grid cells' changes of peak).  A missing peak is NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError

#: Body temperature of the air in the tract, degC (maedeep's ``Tair``).
AIR_TEMPERATURE_C = 37.0


@dataclass(frozen=True)
class TubeConstants:
    """Physical constants of the tube model, SI units.

    Attributes
    ----------
    rho : float
        Air density, kg/m^3.
    c : float
        Speed of sound, m/s.
    mu : float
        Air viscosity, Pa s.
    wall_resistance, wall_mass, wall_stiffness : float
        Yielding wall per unit area (the values and units of maedeep's ``timestruct``, which
        takes them from Birkholz; they enter ``Z_wall`` as written in the module docstring).
    heat_conduction, specific_heat, adiabatic : float
        Thermal conduction ``lambda``, specific heat ``c_p`` and ``gamma`` (maedeep's values).
    losses : bool
        Viscous, thermal and wall losses on; off gives a lossless tube.
    radiation : bool
        Lip radiation on; off closes the lips with a zero load (an ideal open end).
    """

    rho: float = 1.2929 * (1 - 0.0037 * AIR_TEMPERATURE_C)
    c: float = 331.45 * (1 + 0.0018 * AIR_TEMPERATURE_C)
    mu: float = 1.85e-5
    wall_resistance: float = 8e3
    wall_mass: float = 21.0
    wall_stiffness: float = 8.45e6
    heat_conduction: float = 0.0034
    specific_heat: float = 160.0
    adiabatic: float = 1.4
    losses: bool = True
    radiation: bool = True


#: maedeep 0.1.3's constants (air at 37 degC: rho = 1.1160 kg/m^3, c = 353.5 m/s).
MAEDA = TubeConstants()
#: A lossless tube with an ideal open end: formants (2k - 1) c / 4L for a uniform tube.
LOSSLESS = TubeConstants(losses=False, radiation=False)

#: Coarse frequency grid of the peak search, Hz.
GRID_START_HZ = 50.0
GRID_STEP_HZ = 50.0
GRID_STOP_HZ = 5000.0
#: Steps of the two parabolic refinements around each coarse peak, Hz.
REFINE_STEPS_HZ = (12.0, 3.0, 1.0)


def _check_tube(area_mm2, length_mm) -> None:
    a, l_ = np.shape(area_mm2), np.shape(length_mm)
    if len(a) < 1 or a != l_:
        raise InputError(f"area_mm2 and length_mm must be arrays of the same shape "
                         f"(..., sections), got {a} and {l_}")
    if a[-1] < 1:
        raise InputError("the area function has no sections")
    if not isinstance(area_mm2, jax.core.Tracer) and not isinstance(length_mm, jax.core.Tracer):
        av, lv = np.asarray(area_mm2, dtype=float), np.asarray(length_mm, dtype=float)
        if not (np.all(np.isfinite(av)) and np.all(av > 0)):
            raise InputError("area_mm2 must be finite and > 0 in every section (a closed "
                             "section has no formants)")
        if not (np.all(np.isfinite(lv)) and np.all(lv > 0)):
            raise InputError("length_mm must be finite and > 0 in every section")


def _denominator(area_m2, length_m, freq_hz, k: TubeConstants):
    """``A - C Z_rad`` of the lips-first chain at ``freq_hz`` (shape ``(F,)``); H = 1 / it."""
    w = 2 * jnp.pi * jnp.asarray(freq_hz)[:, None]  # (F, 1)
    A = area_m2[None, :]
    S = 2 * jnp.sqrt(A * jnp.pi)
    y0 = A / (k.rho * k.c)
    jw = 1j * w
    if k.losses:
        R = S * jnp.sqrt(k.rho * k.mu * w) / (2 * math.sqrt(2) * A ** 2)
        G = ((k.adiabatic - 1) * S / (k.rho * k.c ** 2)
             * jnp.sqrt(k.heat_conduction * w / (2 * k.specific_heat * k.rho)))
        z_wall = (k.wall_resistance + jw * k.wall_mass + k.wall_stiffness / jw) / S ** 2
        g = jnp.sqrt((R + jw * k.rho / A) * (G + jw * y0 / k.c + 1 / z_wall))
    else:
        g = jw / k.c + 0 * A
    # cosh and sinh from one exponential (the transcendental functions dominate the cost)
    e = jnp.exp(g * length_m[None, :])
    inv = 1 / e
    ch, sh = 0.5 * (e + inv), 0.5 * (e - inv)
    # The chain is taken lips first: T_{N-1} ... T_0, each T = [[ch, p], [q, ch]]; the 2x2
    # products are written out elementwise (a batched 2x2 matmul is slow on XLA:CPU).
    p, q = -sh / y0, -y0 * sh

    def step(acc, m):
        a_, b_, c_, d_ = acc
        ch_k, p_k, q_k = m
        return (a_ * ch_k + b_ * q_k, a_ * p_k + b_ * ch_k,
                c_ * ch_k + d_ * q_k, c_ * p_k + d_ * ch_k), None

    one = jnp.ones_like(ch[:, 0])
    zero = jnp.zeros_like(one)
    seq = tuple(jnp.moveaxis(v, 1, 0)[::-1] for v in (ch, p, q))
    (a, _, c, _), _ = jax.lax.scan(step, (one, zero, zero, one), seq)
    if k.radiation:
        w1 = w[:, 0]
        z_rad = (k.rho * w1 ** 2 / (2 * jnp.pi * k.c)
                 + 1j * 8 * k.rho * w1 / (3 * jnp.pi ** 1.5 * jnp.sqrt(area_m2[-1])))
        return a - c * z_rad
    return a


def transfer_function(area_mm2, length_mm, freq_hz, *,
                      constants: TubeConstants = MAEDA) -> jnp.ndarray:
    """Volume-velocity transfer function ``U_lips / U_glottis`` of a concatenated tube.

    Parameters
    ----------
    area_mm2, length_mm : (N,) array
        Areas (mm^2) and lengths (mm) of the sections, glottis -> lips.
    freq_hz : (F,) array
        Frequencies, Hz (> 0).
    constants : TubeConstants
        Physical constants and switches (default :data:`MAEDA`).

    Returns
    -------
    (F,) complex array
    """
    _check_tube(area_mm2, length_mm)
    return _transfer(jnp.asarray(area_mm2), jnp.asarray(length_mm), jnp.asarray(freq_hz),
                     constants)


@partial(jax.jit, static_argnames="k")
def _transfer(area_mm2, length_mm, freq_hz, k):
    return 1 / _denominator(area_mm2 * 1e-6, length_mm * 1e-3, freq_hz, k)


def _grid() -> np.ndarray:
    n = int(round((GRID_STOP_HZ - GRID_START_HZ) / GRID_STEP_HZ)) + 1
    return GRID_START_HZ + GRID_STEP_HZ * np.arange(n)


def _log_mag(area_m2, length_m, f, k):
    return -jnp.log(jnp.abs(_denominator(area_m2, length_m, f, k)))


def _parabola(f, h, y):
    """Vertex and curvature of the parabola through ``(f - h, f, f + h)``, values ``y`` (n, 3)."""
    y0, y1, y2 = y[:, 0], y[:, 1], y[:, 2]
    curv = (y0 - 2 * y1 + y2)
    # A concave triple (a peak) has curv < 0; clip the step to the bracket.
    step = jnp.clip(0.5 * (y0 - y2) / jnp.where(curv < 0, curv, -1e-30), -1.0, 1.0)
    return f + h * step, curv / h ** 2


@partial(jax.jit, static_argnames=("n", "k"))
def _resonances(area_mm2, length_mm, n, k):
    area_m2, length_m = area_mm2 * 1e-6, length_mm * 1e-3
    grid = jnp.asarray(_grid())
    y = _log_mag(area_m2, length_m, grid, k)
    peak = (y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])
    idx = jnp.nonzero(peak, size=n, fill_value=-1)[0]
    found = idx >= 0
    i = jnp.where(found, idx + 1, 1)
    tri = jnp.stack([y[i - 1], y[i], y[i + 1]], -1)
    f, curv = _parabola(grid[i], GRID_STEP_HZ, tri)
    for h in REFINE_STEPS_HZ:
        pts = (f[:, None] + h * jnp.array([-1.0, 0.0, 1.0])[None]).reshape(-1)
        tri = _log_mag(area_m2, length_m, pts, k).reshape(n, 3)
        f, curv = _parabola(f, h, tri)
    bw = 2 / jnp.sqrt(jnp.maximum(-curv, 1e-30))
    nan = jnp.full_like(f, jnp.nan)
    return jnp.where(found, f, nan), jnp.where(found, bw, nan)


def tube_resonances(area_mm2, length_mm, n: int = 4, *,
                    constants: TubeConstants = MAEDA) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Formant frequencies and bandwidths (Hz) of a concatenated tube.

    Parameters
    ----------
    area_mm2, length_mm : (..., N) array
        Areas (mm^2) and lengths (mm) of the sections, glottis -> lips; leading axes are a
        batch (vmapped).
    n : int
        How many formants (the first ``n`` peaks of ``|H|`` below :data:`GRID_STOP_HZ`).
    constants : TubeConstants
        Physical constants and switches (default :data:`MAEDA`).

    Returns
    -------
    (F, B) : two (..., n) arrays, Hz
        Peak frequencies and -3 dB bandwidths; NaN where fewer than ``n`` peaks exist.
    """
    _check_tube(area_mm2, length_mm)
    if not (isinstance(n, int) and n >= 1):
        raise InputError(f"n must be a positive number of formants, got {n!r}")
    a, l_ = jnp.asarray(area_mm2), jnp.asarray(length_mm)
    fn = partial(_resonances, n=n, k=constants)
    for _ in range(a.ndim - 1):
        fn = jax.vmap(fn)
    return fn(a, l_)


def tube_formants(area_mm2, length_mm, n: int = 4, *,
                  constants: TubeConstants = MAEDA) -> jnp.ndarray:
    """Formant frequencies (Hz) of a concatenated tube: :func:`tube_resonances` without the
    bandwidths.

    Parameters
    ----------
    area_mm2, length_mm : (..., N) array
        Areas (mm^2) and lengths (mm), glottis -> lips.
    n : int
        How many formants.
    constants : TubeConstants
        Physical constants and switches.

    Returns
    -------
    (..., n) array, Hz
    """
    return tube_resonances(area_mm2, length_mm, n, constants=constants)[0]
