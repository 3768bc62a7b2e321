"""The fit's solvers: optimistix's, with the Levenberg-Marquardt settings of
:mod:`fitting._settings` (imported only when a fit program is traced, not to run a compiled one)."""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from jtongue import InputError

from ._settings import ATOL, LM_CUTOFFS, LM_INITIAL_STEP, RTOL, SOLVERS


class _TrustRegion(optx.ClassicalTrustRegion):
    """optimistix's classical trust region, starting from ``initial_step_size``."""

    initial_step_size: float = 1.0

    def init(self, y, f_info_struct):
        state = super().init(y, f_info_struct)
        return eqx.tree_at(lambda s: s.step_size, state,
                           jnp.full_like(state.step_size, self.initial_step_size))


def _silent(**_):
    return None


class _NormalDampedNewtonDescent(optx.DampedNewtonDescent):
    """optimistix's damped Newton descent, solved through the normal equations.

    The step solves ``(J^T J + lambda I) dy = J^T r``: the same linear least-squares problem
    ``[J; sqrt(lambda) I] dy = [r; 0]`` that optimistix hands to a QR factorisation, by a
    Cholesky factorisation of a (p, p) matrix (p = the free parameters, about ten) instead of
    a QR of the (n + p, p) damped system (n = a few hundred residuals).  The scaled problem is
    well conditioned (the prior rows bound J's smallest singular value away from zero), so
    squaring the condition number costs nothing measurable; the damping only improves it.
    """

    def step(self, step_size, state):
        f_info = state.f_info
        J = f_info.jac.as_matrix()
        r = f_info.residual
        pred = step_size > jnp.finfo(step_size.dtype).eps
        lm = jnp.where(pred, 1 / jnp.where(pred, step_size, 1), jnp.finfo(step_size.dtype).max)
        A = J.T @ J + lm * jnp.eye(J.shape[1], dtype=J.dtype)
        L = jnp.linalg.cholesky(A)
        dy = jax.scipy.linalg.cho_solve((L, True), J.T @ r)
        ok = jnp.all(jnp.isfinite(dy))
        return -jnp.where(ok, dy, 0.0), optx.RESULTS.where(
            ok, optx.RESULTS.successful, optx.RESULTS.singular)


class _LevenbergMarquardt(optx.AbstractGaussNewton):
    """optimistix's Levenberg-Marquardt (damped Newton descent in a classical trust region,
    damping = 1 / step size) with the initial step size :data:`LM_INITIAL_STEP`."""

    rtol: float
    atol: float
    norm: Callable
    descent: optx.DampedNewtonDescent
    search: _TrustRegion
    verbose: Callable

    def __init__(self, rtol: float, atol: float, initial_step_size: float = LM_INITIAL_STEP):
        self.rtol = rtol
        self.atol = atol
        self.norm = optx.max_norm
        self.descent = _NormalDampedNewtonDescent()
        self.search = _TrustRegion(low_cutoff=LM_CUTOFFS[0], high_cutoff=LM_CUTOFFS[1],
                                   initial_step_size=initial_step_size)
        self.verbose = _silent

    def step(self, fn, y, args, options, state, tags):
        """optimistix's step, which also ends the fit at the point it has just accepted when
        the step it proposes from there is already within the tolerance.

        The Cauchy criterion only stops once a step within the tolerance has been taken, one
        more linearisation after the one that predicted it; near the solution the steps shrink
        quadratically, so that last step changes the result by less than the tolerance.
        """
        y, state, aux = super().step(fn, y, args, options, state, tags)
        proposed = state.y_eval - y
        scale = self.atol + self.rtol * jnp.abs(y)
        small = self.norm(proposed / scale) < 1
        accepted = state.num_steps_since_acceptance == 0
        state = eqx.tree_at(lambda s: s.terminate, state, state.terminate | (accepted & small))
        return y, state, aux


def make_solver(name: str):
    if name == "levenberg-marquardt":
        return _LevenbergMarquardt(rtol=RTOL, atol=ATOL)
    if name == "gauss-newton":
        return optx.GaussNewton(rtol=RTOL, atol=ATOL)
    if name == "bfgs":
        return optx.BFGS(rtol=RTOL, atol=ATOL)
    raise InputError(f"unknown solver {name!r}; use one of {', '.join(SOLVERS)}")
