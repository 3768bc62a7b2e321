"""Levenberg-Marquardt on block-sparse least squares: the joint fit of a speaker's shapes.

The joint problem has per-shape variables ``U`` (K, p) and shared ones ``v`` (q,); shape ``k``'s
residuals ``r_k`` depend on ``U[k]`` and ``v`` only, and a few residuals ``r_s`` (priors on the
anatomy) on ``v`` only.  Its Jacobian is therefore block-sparse: a block ``J_k`` (n, p) per
shape, a shared column block ``S_k`` (n, q) per shape and ``P`` (m, q).

* **Columns by colouring.**  Because the shapes' residuals do not couple, the Jacobian-vector
  product with the tangent "variable ``j`` of every shape at once" gives column ``j`` of every
  ``J_k`` in one pass; ``p + q`` products of optimistix's linearisation (``jax.linearize``)
  give every block, instead of ``K p + q`` for the dense Jacobian.
* **Schur complement.**  The damped normal equations
  ``[A + lam I, B; B^T, C + lam I] [dU; dv] = [g_U; g_v]`` with ``A = blockdiag(J_k^T J_k)``
  are solved by eliminating the per-shape blocks: ``(C + lam I - sum B_k^T (A_k + lam I)^-1
  B_k) dv = g_v - sum B_k^T (A_k + lam I)^-1 g_k``, then ``dU_k = (A_k + lam I)^-1
  (g_k - B_k dv)``: K Cholesky factorisations of (p, p) and one of (q, q), so a step costs
  O(K) rather than O(K^3).

The descent plugs into optimistix's Gauss-Newton machinery (its classical trust region decides
the damping ``lam = 1 / step size``, as :class:`optimistix.LevenbergMarquardt` does).
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from ._settings import LM_CUTOFFS
from ._solvers import _silent, _TrustRegion


class BlockNormal(eqx.Module):
    """The blocks of ``J^T J`` and ``J^T r`` of a block-sparse least-squares problem."""

    A: jax.Array  # (K, p, p)
    B: jax.Array  # (K, p, q)
    C: jax.Array  # (q, q)
    g_local: jax.Array  # (K, p)
    g_shared: jax.Array  # (q,)


def block_normal(jac_mv: Callable, residual, y) -> BlockNormal:
    """The normal-equation blocks from a Jacobian-vector product ``jac_mv((dv, dU))`` of a
    problem with variables ``y = (v, U)`` and residuals ``(R (K, n), r_s (m,))``."""
    v, U = y
    q, (K, p) = v.shape[0], U.shape
    # tangents: the shared variables one by one, then "variable j of every shape"
    tv = jnp.concatenate([jnp.eye(q, dtype=v.dtype), jnp.zeros((p, q), v.dtype)])
    tU = jnp.concatenate([jnp.zeros((q, K, p), U.dtype),
                          jnp.broadcast_to(jnp.eye(p, dtype=U.dtype)[:, None, :], (p, K, p))])
    cols_R, cols_s = jax.vmap(lambda a, b: jac_mv((a, b)))(tv, tU)  # (q+p, K, n), (q+p, m)
    S = jnp.moveaxis(cols_R[:q], 0, -1)  # (K, n, q)
    J = jnp.moveaxis(cols_R[q:], 0, -1)  # (K, n, p)
    Ps = cols_s[:q].T  # (m, q); the shared residuals do not depend on U
    R, r_s = residual
    return BlockNormal(
        A=jnp.einsum("kni,knj->kij", J, J),
        B=jnp.einsum("kni,knj->kij", J, S),
        C=jnp.einsum("kni,knj->ij", S, S) + Ps.T @ Ps,
        g_local=jnp.einsum("kni,kn->ki", J, R),
        g_shared=jnp.einsum("kni,kn->i", S, R) + Ps.T @ r_s,
    )


def schur_solve(N: BlockNormal, lam) -> tuple[jax.Array, jax.Array]:
    """Solve ``(J^T J + lam I) (dv, dU) = (g_v, g_U)`` by the Schur complement."""
    K, p, _ = N.A.shape
    q = N.C.shape[0]
    Ad = N.A + lam * jnp.eye(p, dtype=N.A.dtype)
    L = jnp.linalg.cholesky(Ad)  # (K, p, p)
    solve = jax.vmap(lambda Lk, b: jax.scipy.linalg.cho_solve((Lk, True), b))
    AiB = solve(L, N.B)  # (K, p, q)
    Aig = solve(L, N.g_local)  # (K, p)
    M = N.C + lam * jnp.eye(q, dtype=N.C.dtype) - jnp.einsum("kpi,kpj->ij", N.B, AiB)
    rhs = N.g_shared - jnp.einsum("kpi,kp->i", N.B, Aig)
    dv = jnp.linalg.solve(M, rhs)
    dU = Aig - jnp.einsum("kpq,q->kp", AiB, dv)
    return dv, dU


def block_covariance(N: BlockNormal) -> tuple[jax.Array, jax.Array]:
    """The diagonal of ``(J^T J)^-1``: ``(shared (q,), per shape (K, p))`` (undamped; a
    direction the data do not determine gives a large value, not an error)."""
    K, p, _ = N.A.shape
    q = N.C.shape[0]
    eps = 1e-12
    Ainv = jnp.linalg.inv(N.A + eps * jnp.eye(p, dtype=N.A.dtype))
    AiB = jnp.einsum("kij,kjq->kiq", Ainv, N.B)
    M = N.C - jnp.einsum("kpi,kpj->ij", N.B, AiB) + eps * jnp.eye(q, dtype=N.C.dtype)
    Minv = jnp.linalg.inv(M)
    local = (jnp.diagonal(Ainv, axis1=1, axis2=2)
             + jnp.einsum("kiq,qr,kir->ki", AiB, Minv, AiB))
    return jnp.diagonal(Minv), local


#: MINPACK's ``ftol``, counted over accepted steps: the solve ends after
#: :data:`FTOL_STEPS` accepted steps in a row each reduced the sum of squares by less than this
#: fraction.  On the joint problem the trust region can creep along a curved valley, every
#: step accepted, reducing the loss by a few millionths, long after the fit has stopped
#: changing in any digit anyone reads; optimistix's Cauchy criterion (every variable and every
#: residual within tolerance) then never holds.
FTOL = 1e-5
FTOL_STEPS = 3


class _SchurState(eqx.Module):
    normal: BlockNormal
    loss: jax.Array
    small_steps: jax.Array


class SchurDampedNewtonDescent(optx.AbstractDescent):
    """optimistix's damped Newton (Levenberg-Marquardt) descent for block-sparse problems:
    the blocks are built once per accepted point (:meth:`query`), every trial damping is one
    Schur-complement solve (:meth:`step`)."""

    def init(self, y, f_info_struct):
        v, U = y
        K, p = U.shape
        q = v.shape[0]
        z = jnp.zeros
        return _SchurState(BlockNormal(z((K, p, p)), z((K, p, q)), z((q, q)), z((K, p)),
                                       z((q,))), jnp.asarray(jnp.inf), jnp.asarray(0))

    def query(self, y, f_info, state):
        R, r_s = f_info.residual
        loss = 0.5 * (jnp.sum(R ** 2) + jnp.sum(r_s ** 2))
        small = (state.loss - loss) <= FTOL * loss
        return _SchurState(block_normal(f_info.jac.mv, f_info.residual, y), loss,
                           jnp.where(small, state.small_steps + 1, 0))

    def step(self, step_size, state):
        pred = step_size > jnp.finfo(step_size.dtype).eps
        lam = jnp.where(pred, 1 / jnp.where(pred, step_size, 1), jnp.finfo(step_size.dtype).max)
        dv, dU = schur_solve(state.normal, lam)
        ok = jnp.all(jnp.isfinite(dv)) & jnp.all(jnp.isfinite(dU))
        result = optx.RESULTS.where(ok, optx.RESULTS.successful, optx.RESULTS.singular)
        return (-jnp.where(ok, dv, 0.0), -jnp.where(ok, dU, 0.0)), result


class StructuredLevenbergMarquardt(optx.AbstractGaussNewton):
    """Levenberg-Marquardt with :class:`SchurDampedNewtonDescent` in optimistix's classical
    trust region (the settings of the single-contour fit: initial step size and Moré's
    cutoffs)."""

    rtol: float
    atol: float
    norm: Callable
    descent: SchurDampedNewtonDescent
    search: _TrustRegion
    verbose: Callable

    def __init__(self, rtol: float, atol: float, initial_step_size: float = 10.0):
        self.rtol = rtol
        self.atol = atol
        self.norm = optx.max_norm
        self.descent = SchurDampedNewtonDescent()
        self.search = _TrustRegion(low_cutoff=LM_CUTOFFS[0], high_cutoff=LM_CUTOFFS[1],
                                   initial_step_size=initial_step_size)
        self.verbose = _silent

    def step(self, fn, y, args, options, state, tags):
        """optimistix's step, ending the solve by :data:`FTOL` as well."""
        y, state, aux = super().step(fn, y, args, options, state, tags)
        stalled = state.descent_state.small_steps >= FTOL_STEPS
        return y, eqx.tree_at(lambda s: s.terminate, state, state.terminate | stalled), aux
