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

Formants are the poles ``F + j B / 2`` of ``H`` (the zeros of ``A - C Z_rad`` in the complex
frequency plane; ``B`` is the bandwidth), what maedeep's ESPRIT estimates: counted by the phase
of the denominator along a line below the real axis, then placed by Newton steps in the
complex plane (:func:`_resonances`).  Every array is fixed-size, so every function jits, vmaps
and differentiates (the gradient is the implicit one of the pole).  A missing formant is NaN.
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

#: Lowest formant, Hz: a pole of the tube below it (a nearly closed tract's mode on the
#: yielding wall, whose mass and stiffness resonate at about 100 Hz) is not counted, as
#: maedeep's ESPRIT counts no pole below 100 Hz.
FLOOR_HZ = 100.0
#: Smallest quality factor ``F / B`` of a formant: a nearly closed tract has, besides its
#: formants, heavily damped low poles (70-130 Hz, ``B`` 20-60 Hz: the constriction's air
#: mass on the yielding wall) that make no peak of ``|H|``; they are not counted.
MIN_Q = 3.0
#: Formants are searched up to this frequency, Hz (maedeep's band, 0-5000 Hz).
SEARCH_STOP_HZ = 5000.0
#: The pole-counting line: every ``SEARCH_STEP_HZ`` from ``SEARCH_START_HZ``, at
#: ``SEARCH_OFFSET_HZ`` below the real frequency axis (see :func:`_resonances`).
SEARCH_START_HZ = 25.0
SEARCH_STEP_HZ = 100.0
SEARCH_OFFSET_HZ = 100.0
#: Newton steps in the complex frequency plane from each counted pole's first estimate.
NEWTON_STEPS = 6
#: Poles counted beyond ``n`` (those below :data:`FLOOR_HZ` are then dropped).
EXTRA_POLES = 2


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


def _mul(ar, ai, br, bi):
    return ar * br - ai * bi, ar * bi + ai * br


def _sqrt(ur, ui):
    """Principal square root of ``u`` where ``Re u > 0`` (``|Im sqrt| = |Im u| / 2 Re sqrt``)."""
    m = jnp.sqrt(ur * ur + ui * ui)
    sr = jnp.sqrt(0.5 * (m + ur))
    return sr, ui / (2 * sr)


def _denominator_parts(area_m2, length_m, wr, wi, k: TubeConstants):
    """``A - C Z_rad`` of the lips-first chain at the complex angular frequencies
    ``wr + j wi`` (shape ``(F,)``), as its real and imaginary parts.

    Real arithmetic on float64 pairs (XLA:CPU vectorises it; complex128 it does not), and only
    the first column of the chain product: ``(A, C) = T_{N-1} ... T_0 (1, 0)``, two
    matrix-vector products per section instead of a 2x2 matrix product.  The formulas hold for
    complex frequencies too (the pole search evaluates them off the real axis): ``g`` is
    ``j sqrt(-Z Y)``, whose branch cut (``Z Y`` positive real) is far from the frequencies used,
    where ``-Z Y`` is near ``w^2 / c^2``.
    """
    wr, wi = wr[:, None], wi[:, None]
    A = area_m2[None, :]
    S = 2 * jnp.sqrt(A * jnp.pi)
    y0 = A / (k.rho * k.c)
    if k.losses:
        swr, swi = _sqrt(wr, wi)  # sqrt(w) of the viscous and thermal terms
        cr = S * math.sqrt(k.rho * k.mu) / (2 * math.sqrt(2) * A ** 2)
        cg = ((k.adiabatic - 1) * S / (k.rho * k.c ** 2)
              * math.sqrt(k.heat_conduction / (2 * k.specific_heat * k.rho)))
        # Z = R + j w rho / A, with j w = -wi + j wr
        zr, zi = cr * swr - wi * (k.rho / A), cr * swi + wr * (k.rho / A)
        # 1 / Z_wall = S^2 / (r_w + j w m_w + k_w / (j w)), k_w / (j w) = -j k_w conj(w) / |w|^2
        ww = wr * wr + wi * wi
        wallr = k.wall_resistance - wi * k.wall_mass - k.wall_stiffness * wi / ww
        walli = wr * k.wall_mass - k.wall_stiffness * wr / ww
        inv = (S * S) / (wallr * wallr + walli * walli)
        yr = cg * swr - wi * (y0 / k.c) + inv * wallr
        yi = cg * swi + wr * (y0 / k.c) - inv * walli
        pr, pi_ = _mul(zr, zi, yr, yi)
        sr, si = _sqrt(-pr, -pi_)
        gr, gi = -si, sr  # g = j sqrt(-Z Y)
    else:
        gr, gi = -wi / k.c + 0 * A, wr / k.c + 0 * A
    el = jnp.exp(gr * length_m[None, :])
    cosb, sinb = jnp.cos(gi * length_m[None, :]), jnp.sin(gi * length_m[None, :])
    cha, sha = 0.5 * (el + 1 / el), 0.5 * (el - 1 / el)
    chr_, chi = cha * cosb, sha * sinb  # cosh(g l)
    shr, shi = sha * cosb, cha * sinb  # sinh(g l)
    seq = tuple(jnp.moveaxis(v, 1, 0) for v in
                (chr_, chi, -shr / y0, -shi / y0, -y0 * shr, -y0 * shi))

    def step(v, m):
        v1r, v1i, v2r, v2i = v
        c_r, c_i, p_r, p_i, q_r, q_i = m
        a1r, a1i = _mul(c_r, c_i, v1r, v1i)
        a2r, a2i = _mul(p_r, p_i, v2r, v2i)
        b1r, b1i = _mul(q_r, q_i, v1r, v1i)
        b2r, b2i = _mul(c_r, c_i, v2r, v2i)
        return (a1r + a2r, a1i + a2i, b1r + b2r, b1i + b2i), None

    one = jnp.ones_like(wr[:, 0] + 0 * A[:, 0])
    zero = jnp.zeros_like(one)
    (ar, ai, cr_, ci), _ = jax.lax.scan(step, (one, zero, zero, zero), seq)
    if not k.radiation:
        return ar, ai
    w1r, w1i = wr[:, 0], wi[:, 0]
    w2r, w2i = _mul(w1r, w1i, w1r, w1i)
    mass = 8 * k.rho / (3 * jnp.pi ** 1.5 * jnp.sqrt(area_m2[-1]))
    radr = k.rho / (2 * jnp.pi * k.c) * w2r - mass * w1i
    radi = k.rho / (2 * jnp.pi * k.c) * w2i + mass * w1r
    mr, mi = _mul(cr_, ci, radr, radi)
    return ar - mr, ai - mi


def _denominator(area_m2, length_m, freq_hz, k: TubeConstants):
    """``A - C Z_rad`` of the lips-first chain at real ``freq_hz`` (shape ``(F,)``), complex."""
    w = 2 * jnp.pi * jnp.asarray(freq_hz, dtype=float)
    dr, di = _denominator_parts(area_m2, length_m, w, jnp.zeros_like(w), k)
    return dr + 1j * di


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


def _search_grid() -> np.ndarray:
    n = int(np.ceil((SEARCH_STOP_HZ - SEARCH_START_HZ) / SEARCH_STEP_HZ)) + 2
    return SEARCH_START_HZ + SEARCH_STEP_HZ * np.arange(n)


@partial(jax.jit, static_argnames=("n", "k"))
def _resonances(area_mm2, length_mm, n, k):
    """The first ``n`` poles of ``H`` above :data:`FLOOR_HZ`: (frequencies, bandwidths), Hz.

    1. Count: along the line ``f - j SEARCH_OFFSET_HZ`` (below every pole: a passive tube's
       poles ``F + j B / 2`` lie above the real axis) the phase of the denominator ``D`` rises
       by pi at each pole passed, smoothly (the offset widens every pole's phase step to at
       least the grid step), whatever the pole's residue: a pole hidden in a neighbour's
       flank, with no peak of ``|H|``, is counted.  Where the phase crosses
       ``(m + 1/2) pi`` is the ``m``-th pole's first estimate, its slope there the width.
    2. Newton steps on ``D(f) = 0`` in the complex plane from each estimate (steps clipped to
       half a grid step), ``D'`` by forward differentiation (``D`` is holomorphic).
    3. Gradients: one more Newton step from the converged poles held fixed gives the implicit
       derivative ``dp = -dD / D'(p)`` (no differentiation through the iterations).
    """
    a, l_ = area_mm2 * 1e-6, length_mm * 1e-3
    m = n + EXTRA_POLES
    h, off = SEARCH_STEP_HZ, SEARCH_OFFSET_HZ
    grid = jnp.asarray(_search_grid())
    two_pi = 2 * jnp.pi
    a0, l0 = jax.lax.stop_gradient(a), jax.lax.stop_gradient(l_)
    dr, di = _denominator_parts(a0, l0, two_pi * grid, jnp.full_like(grid, -two_pi * off), k)
    # phase increment between grid points: the angle of D_{i+1} / D_i
    inc = jnp.arctan2(dr[:-1] * di[1:] - di[:-1] * dr[1:], dr[:-1] * dr[1:] + di[:-1] * di[1:])
    psi = jnp.concatenate([jnp.zeros(1), jnp.cumsum(inc)]) / jnp.pi
    levels = jnp.arange(m) + 0.5
    above = psi[None, :] >= levels[:, None]
    found = above.any(1)
    j = jnp.clip(jnp.argmax(above, 1), 1, len(grid) - 1)
    rise = psi[j] - psi[j - 1]
    t = jnp.clip((levels - psi[j - 1]) / jnp.where(rise > 0, rise, 1.0), 0.0, 1.0)
    fr = grid[j - 1] + h * t
    # one pole's phase rises at 1 / (b + off) rad/Hz where its half-bandwidth is b
    fi = jnp.clip(h / (jnp.pi * jnp.maximum(rise, 1e-3)) - off, 1.0, 3 * h)

    def dfun(aa, ll):
        def d(xr, xi):
            return _denominator_parts(aa, ll, two_pi * xr, two_pi * xi, k)
        return d

    d0 = dfun(a0, l0)
    ones, zeros = jnp.ones(m), jnp.zeros(m)

    def newton(_, state):
        fr, fi, _, _ = state
        (vr, vi), (tr, ti) = jax.jvp(d0, (fr, fi), (ones, zeros))
        den = tr * tr + ti * ti
        step_r, step_i = (vr * tr + vi * ti) / den, (vi * tr - vr * ti) / den
        size = jnp.sqrt(step_r * step_r + step_i * step_i)
        scale = jnp.minimum(1.0, h / jnp.maximum(size, 1e-300))
        return fr - scale * step_r, fi - scale * step_i, step_r, step_i

    # a loop, not unrolled: one compiled Newton step
    fr, fi, step_r, step_i = jax.lax.fori_loop(0, NEWTON_STEPS, newton, (fr, fi, zeros, zeros))
    converged = jnp.sqrt(step_r * step_r + step_i * step_i) < 1e-2
    fr, fi = jax.lax.stop_gradient(fr), jax.lax.stop_gradient(fi)
    # the implicit derivative: D(p; a) with a traced, D' at the fixed pole
    vr, vi = dfun(a, l_)(fr, fi)
    (_, _), (tr, ti) = jax.jvp(d0, (fr, fi), (ones, zeros))
    den = tr * tr + ti * ti
    fr_d = fr - (vr * tr + vi * ti) / den
    fi_d = fi - (vi * tr - vr * ti) / den
    earlier = jnp.arange(m)[:, None] > jnp.arange(m)[None, :]
    ok = (found & converged & (fi > -0.25 * off) & (fr >= FLOOR_HZ) & (fr <= SEARCH_STOP_HZ)
          & (fr >= MIN_Q * 2 * fi))
    twin = jnp.any((jnp.abs(fr[:, None] - fr[None, :]) + jnp.abs(fi[:, None] - fi[None, :])
                    < 1e-2) & earlier & ok[None, :], 1)
    ok = ok & ~twin
    order = jnp.argsort(jnp.where(ok, fr, jnp.inf))[:n]
    keep = ok[order]
    nan = jnp.full(n, jnp.nan)
    return jnp.where(keep, fr_d[order], nan), jnp.where(keep, 2 * fi_d[order], nan)


def tube_resonances(area_mm2, length_mm, n: int = 4, *,
                    constants: TubeConstants = MAEDA) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Formant frequencies and bandwidths (Hz) of a concatenated tube.

    Parameters
    ----------
    area_mm2, length_mm : (..., N) array
        Areas (mm^2) and lengths (mm) of the sections, glottis -> lips; leading axes are a
        batch (vmapped).
    n : int
        How many formants (the first ``n`` poles of ``H`` between :data:`FLOOR_HZ` and
        :data:`SEARCH_STOP_HZ` whose quality factor ``F / B`` is at least :data:`MIN_Q`).
    constants : TubeConstants
        Physical constants and switches (default :data:`MAEDA`).

    Returns
    -------
    (F, B) : two (..., n) arrays, Hz
        Pole frequencies and bandwidths (twice the pole's imaginary part, the -3 dB width of
        an isolated resonance); NaN where fewer than ``n`` formants exist.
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
