"""The fit's solver programs: what is traced, exported and compiled (see :mod:`._cache`).

* ``"one"``: :func:`_solve_one`, one fit (the same as :func:`_solve`, in a smaller program);
* ``"batch"``: :func:`_solve_batch`, a chunk of fits vmapped (several devices; :func:`_solve`);
* ``"queue"``: :func:`_solve_queue`, a queue of fits on a few vmapped lanes, each lane taking
  the next fit as soon as its own has ended (one device).

Each returns a :class:`SolveOutput` (stacked for the batch and the queue).  optimistix is
imported here only while a program is traced: a compiled program does not need it.
"""

# jaxtyping shapes ("*b n 2") are not Python expressions: pyflakes reads them as broken
# forward annotations
# ruff: noqa: F722

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from jtongue.geometry._outline import _lift
from jtongue.model import ShapeParams, field_from_skeleton_compact, skeleton

from ._problem import _Problem, _residuals, _residuals_and_pieces, _Spec, _surface_distance, _vector
from ._settings import QUEUE_LANES


class SolveOutput(eqx.Module):
    """What a fit program returns for one fit (``*b``: the leading axes of several fits).

    ``p`` is the number of free fields, ``n`` the padded target length, ``k`` the number of
    outline rays.
    """

    vector: Float[Array, "*b 23"]  # fitted parameter vector (FIELDS order)
    u: Float[Array, "*b p"]  # the solution in the solver's scaled variables (0: broke down)
    outline: Float[Array, "*b k 2"]  # fitted dorsal outline points, root -> tip
    d_t: Float[Array, "*b n"]  # signed target -> surface distances (+ outside)
    d_m: Float[Array, "*b k"]  # signed outline -> target distances
    inside: Float[Array, "*b k"]  # the soft target-extent mask of the outline points
    ray_res: Float[Array, "*b k"]  # final |g| of the outline's ray root finding
    proj_res: Float[Array, "*b n"]  # final |h| of the target -> surface projection
    jacobian: Float[Array, "*b n p"]  # of the target distances w.r.t. the free fields (units)
    result: Int[Array, "*b"]  # optimistix result code (0: successful)
    steps: Int[Array, "*b"]  # solver steps
    ok: Bool[Array, "*b"]  # the solution is finite
    start: Float[Array, "*b 23"]  # the pose the solve started from (of its two)


#: The pytree structure of a :class:`SolveOutput` (its leaves are the fields, in order).
OUTPUT_TREEDEF = jax.tree_util.tree_structure(
    SolveOutput(*[np.zeros(0)] * len(dataclasses.fields(SolveOutput))))


def _make_solver(name: str):
    """The optimistix solver called ``name`` (see :data:`~fitting.SOLVERS`)."""
    from ._solvers import make_solver

    return make_solver(name)


def _start(spec: _Spec, prob: _Problem) -> _Problem:
    """``prob`` starting from whichever of its two poses has the lower loss."""
    u0 = jnp.zeros(len(spec.free_idx))

    def loss(base, z0):
        p = eqx.tree_at(lambda q: (q.base, q.z0), prob, (base, z0))
        r = _residuals(u0, (spec, p))
        return jnp.where(jnp.all(jnp.isfinite(r)), jnp.sum(r * r), jnp.inf)

    # one vmapped evaluation for both poses: half the program of two separate ones
    losses = jax.vmap(loss)(jnp.stack([prob.base, prob.base_alt]),
                            jnp.stack([prob.z0, prob.z0_alt]))
    use_alt = losses[1] < losses[0]
    return eqx.tree_at(lambda q: (q.base, q.z0), prob,
                       (jnp.where(use_alt, prob.base_alt, prob.base),
                        jnp.where(use_alt, prob.z0_alt, prob.z0)))


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _residuals_jac_first(spec: _Spec, u, prob):
    """:func:`_residuals_and_pieces` whose derivative is a materialised Jacobian.

    The least-squares solvers linearise the residuals at every step and then apply the
    linearisation to the basis (the QR of the damped system), to the step (the trust region's
    predicted reduction) and keep it in their state.  With this rule the linearisation is one
    forward pass that computes the residuals, the pieces and the (n, p) Jacobian together; the
    linear map the solver keeps is ``J @ du``, instead of the whole tangent program of the
    residuals and everything it needs.  ``prob`` is data: its tangent is taken as zero.
    """
    return _residuals_and_pieces(u, (spec, prob))


@_residuals_jac_first.defjvp
def _residuals_jac_first_jvp(spec, primals, tangents):
    u, prob = primals
    du = tangents[0]

    def with_value(v):
        r, pieces = _residuals_and_pieces(v, (spec, prob))
        return r, (r, pieces)

    J, (r, pieces) = jax.jacfwd(with_value, has_aux=True)(u)
    zeros = jax.tree_util.tree_map(jnp.zeros_like, pieces)
    return (r, pieces), (J @ du, zeros)


def _lsq_objective(u, args):
    spec, prob = args
    return _residuals_jac_first(spec, u, prob)


def _objective(solver_name: str):
    """What the solver takes: the residuals (least squares) or half their squared norm (BFGS),
    with the pieces the result reports as aux."""
    if solver_name != "bfgs":
        return _lsq_objective

    def loss(u, a):
        r, pieces = _residuals_and_pieces(u, a)
        return 0.5 * jnp.sum(r ** 2), pieces

    return loss


def _outputs(spec: _Spec, prob: _Problem, u, pieces, J_u, result, steps) -> SolveOutput:
    """The program's outputs for one fit: from the solution ``u`` and the pieces there (the
    solver state's aux), and the Jacobian of the target distances w.r.t. ``u`` (None: by
    autodiff of the array-wise field, a far smaller program than another copy of the fused
    closed-form kernel)."""
    ok = jnp.all(jnp.isfinite(u))
    u = jnp.where(ok, u, 0.0)
    outline, d_t, d_m, inside, ray_res = (jnp.where(ok, x, 0.0) for x in pieces)
    params = ShapeParams.from_vector(_vector(spec, prob, u))
    if J_u is None:
        def target_distances(v):
            q = ShapeParams.from_vector(_vector(spec, prob, v))
            f = field_from_skeleton_compact(skeleton(q), q.rho, _lift(prob.target),
                                            spec.topology)
            return q.rho / f - q.rho / q.V0

        J_u = jax.jacfwd(target_distances)(u)
    # the Jacobian in the free fields' own units
    vec = _vector(spec, prob, u)
    vals = vec[jnp.asarray(spec.free_idx)]
    dtheta_du = jnp.asarray(spec.scale) * jnp.where(jnp.asarray(spec.is_log), vals, 1.0)
    J = J_u / dtheta_du[None, :] * (prob.target_w > 0)[:, None]
    d_proj, proj_res = _surface_distance(
        *jax.lax.stop_gradient((skeleton(params), params.rho, params.V0)), prob.target,
        topo=spec.topology)
    d_t = jnp.where(d_t < 0.0, -d_proj, d_proj)  # signed like the effective distance: + outside
    proj_res = jnp.where(prob.target_w > 0, proj_res, 0.0)
    return SolveOutput(vector=vec, u=u, outline=outline, d_t=d_t, d_m=d_m, inside=inside,
                       ray_res=ray_res, proj_res=proj_res, jacobian=J, result=result,
                       steps=steps, ok=ok, start=prob.base)


def _target_jacobian(J_r, prob: _Problem):
    """The Jacobian of the target distances from the solver's own linearisation of the
    residuals at its last accepted point ``J_r`` (the weighted target rows d_t sqrt(w), from
    which the weights divide out)."""
    J_r = J_r[: prob.target.shape[0]]
    sw = jnp.sqrt(prob.target_w / jnp.sum(prob.target_w))
    return J_r / jnp.where(sw > 0.0, sw, 1.0)[:, None]


def _solve(spec: _Spec, prob: _Problem, solver_name: str, max_steps: int) -> SolveOutput:
    import optimistix as optx

    solver = _make_solver(solver_name)
    prob = _start(spec, prob)
    u0 = jnp.zeros(len(spec.free_idx))
    args = (spec, prob)
    fn = _objective(solver_name)
    if solver_name == "bfgs":
        sol = optx.minimise(fn, solver, u0, args=args, max_steps=max_steps, throw=False,
                            has_aux=True)
        J_u = None  # BFGS keeps no residual Jacobian
    else:
        sol = optx.least_squares(fn, solver, u0, args=args, max_steps=max_steps, throw=False,
                                 has_aux=True)
        # the solver's own linearisation at the solution, materialised
        J_u = _target_jacobian(sol.state.f_info.jac.as_matrix(), prob)
    # The pieces at the solution are the solver state's aux: evaluated with the accepted step
    # (``sol.aux`` lags one step behind), so the program holds no further copy of them.
    return _outputs(spec, prob, sol.value, sol.state.aux, J_u, sol.result._value,
                    sol.stats["num_steps"])


def _solve_one(spec: _Spec, prob: _Problem, solver_name: str, max_steps: int) -> SolveOutput:
    """One fit, as :func:`_solve` (from whichever of the two poses has the lower loss), in a
    program without :func:`_start`'s copy of the residuals (a quarter of the one-contour
    program, and of its compile).

    The least-squares solvers' first step evaluates the residuals at ``u = 0`` (and always
    accepts that point): the loop takes that step from both poses, keeps the one of the lower
    loss, exactly :func:`_start`'s choice, and goes on from there as
    ``optimistix.least_squares`` does (the same steps, stopping rule and result codes), so one
    copy of the residuals and their Jacobian serves both starts and the solve.  BFGS: as
    :func:`_solve`.
    """
    if solver_name == "bfgs":
        return _solve(spec, prob, solver_name, max_steps)
    import optimistix as optx

    solver = _make_solver(solver_name)
    fn = _lsq_objective
    opts: dict = {}
    tags: frozenset = frozenset()
    ok_code = optx.RESULTS.successful._value
    u0 = jnp.zeros(len(spec.free_idx))
    f_struct, aux_struct = jax.eval_shape(fn, u0, (spec, prob))
    dyn0, static = eqx.partition(solver.init(fn, u0, (spec, prob), opts, f_struct, aux_struct,
                                             tags), eqx.is_array)
    poses = ((prob.base, prob.z0), (prob.base_alt, prob.z0_alt))

    def with_pose(pose):
        return eqx.tree_at(lambda q: (q.base, q.z0), prob, pose)

    def step(y, dyn, pose):
        # optimistix's loop body: the termination test (and its finiteness check) on the
        # solver variable before the step
        args = (spec, with_pose(pose))
        new_y, state, _ = solver.step(fn, y, args, opts, eqx.combine(dyn, static), tags)
        term, res = solver.terminate(fn, y, args, opts, state, tags)
        res = optx.RESULTS.where(jnp.all(jnp.isfinite(y)), res, optx.RESULTS.nonfinite)
        return new_y, eqx.filter(state, eqx.is_array), term, res._value

    def loss(dyn):
        # _start's loss at u = 0: the first step's residuals
        r = eqx.combine(dyn, static).f_info.residual
        return jnp.where(jnp.all(jnp.isfinite(r)), jnp.sum(r * r), jnp.inf)

    def where(mask, new, old):
        return jax.tree_util.tree_map(lambda a, b: jnp.where(mask, a, b), new, old)

    # carry: (y, dyn, terminate, result, pose, steps, phase, the first pose's first step);
    # phase 0: the first pose's first step, 1: the second pose's, 2: the solve goes on
    def body(c):
        y, dyn, term, res, pose, steps, phase, first = c
        lane = step(y, dyn, pose)
        first = where(phase == 0, lane, first)
        use_first = (phase == 1) & ~(loss(lane[1]) < loss(first[1]))
        lane = where(use_first, first, lane)
        restart = (u0, dyn0, jnp.asarray(False), jnp.asarray(ok_code))
        y, dyn, term, res = where(phase == 0, restart, lane)
        pose = where(phase == 0, poses[1], where(use_first, poses[0], pose))
        return (y, dyn, term, res, pose, steps + (phase > 0), jnp.minimum(phase + 1, 2), first)

    def more(c):
        _, _, term, res, _, steps, phase, _ = c
        return (phase < 2) | (~term & (res == ok_code) & (steps < max_steps))

    c0 = (u0, dyn0, jnp.asarray(False), jnp.asarray(ok_code), poses[0], jnp.asarray(0),
          jnp.asarray(0), (u0, dyn0, jnp.asarray(False), jnp.asarray(ok_code)))
    y, dyn, term, res, pose, steps, _, _ = jax.lax.while_loop(more, body, c0)
    res = jnp.where((res == ok_code) & ~term,
                    optx.RESULTS.nonlinear_max_steps_reached._value, res)
    prob = with_pose(pose)
    state = eqx.combine(dyn, static)
    J_u = _target_jacobian(state.f_info.jac.as_matrix(), prob)
    return _outputs(spec, prob, y, state.aux, J_u, res, steps)


def _solve_batch(spec: _Spec, probs: _Problem, solver_name: str, max_steps: int) -> SolveOutput:
    return jax.vmap(lambda p: _solve(spec, p, solver_name, max_steps))(probs)


class QueueState(eqx.Module):
    """The loop state of :func:`_solve_queue`: ``L`` lanes, a queue of ``Q`` fits.

    (The fields are declared in the order of the loop's earlier dict keys, sorted, so that
    the traced program keeps its carry order.)
    """

    #: per fit: the target Jacobian of its result (None for BFGS, which keeps none)
    jac_out: Float[Array, "Q n p"] | None
    #: per lane: it holds a fit of the queue (False: retired, the queue has run dry)
    active: Bool[Array, " L"]
    #: per fit: the pieces (outline, distances, mask, ray residuals) at its result
    aux_out: tuple
    #: per lane: its fit has ended (refilled on the same step)
    done: Bool[Array, " L"]
    #: per lane: the array leaves of the solver state
    dyn: Any
    #: per lane: the queue index of its fit
    idx: Int[Array, " L"]
    #: the queue index of the next fit to start
    nxt: Int[Array, ""]
    #: per lane: its fit's problem
    prob: _Problem
    #: per lane: the result code so far
    res: Int[Array, " L"]
    #: per fit: its result code
    res_out: Int[Array, " Q"]
    #: per lane: steps taken by its fit
    steps: Int[Array, " L"]
    #: per fit: steps taken
    steps_out: Int[Array, " Q"]
    #: per lane: its fit's current solver variable
    y: Float[Array, "L p"]
    #: per fit: its solution
    y_out: Float[Array, "Q p"]


def _solve_queue(spec: _Spec, job: tuple[_Problem, Any, Any], solver_name: str,
                 _=None) -> SolveOutput:
    """Solve a queue of fits on up to :data:`QUEUE_LANES` vmapped lanes.

    ``job``: the problems stacked to a padded length Q, how many of them are real (the padding
    is never solved) and the step limit per fit (an input, so one program serves every limit).

    The solver is stepped through its documented interface (``init``, ``step``,
    ``terminate``), one step of every busy lane at a time, with the same stopping rule as
    ``optimistix.least_squares``; a lane whose fit has ended takes the next fit of the queue,
    so the lanes stay busy until the queue runs dry instead of waiting for the slowest fit of
    a chunk.
    """
    import optimistix as optx

    probs, n_real, max_steps = job
    Q = probs.target.shape[0]
    L = min(QUEUE_LANES, Q)
    solver = _make_solver(solver_name)
    fn = _objective(solver_name)
    opts: dict = {}
    tags: frozenset = frozenset()
    ok_code = optx.RESULTS.successful._value
    cap_code = optx.RESULTS.nonlinear_max_steps_reached._value
    probs = jax.vmap(lambda p: _start(spec, p))(probs)
    u0 = jnp.zeros(len(spec.free_idx))

    def init(prob):
        args = (spec, prob)
        f_struct, aux_struct = jax.eval_shape(fn, u0, args)
        return solver.init(fn, u0, args, opts, f_struct, aux_struct, tags)

    lane_probs = jax.tree_util.tree_map(lambda x: x[:L], probs)
    dyn, static = eqx.partition(eqx.filter_vmap(init)(lane_probs), eqx.is_array)

    def step(y, dyn, prob):
        args = (spec, prob)
        y, state, _ = solver.step(fn, y, args, opts, eqx.combine(dyn, static), tags)
        term, res = solver.terminate(fn, y, args, opts, state, tags)
        res = optx.RESULTS.where(jnp.all(jnp.isfinite(y)), res, optx.RESULTS.nonfinite)
        return y, eqx.filter(state, eqx.is_array), term, res._value

    def lanes_where(mask, new, old):
        return jax.tree_util.tree_map(
            lambda a, b: jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b),
            new, old)

    aux_struct = eqx.combine(dyn, static).aux

    def target_jacobian(dyn, prob):
        # the solver's own linearisation at its last accepted point (see _solve)
        return _target_jacobian(eqx.combine(dyn, static).f_info.jac.as_matrix(), prob)

    # least squares: the Jacobians of the results are the solver's (BFGS keeps none)
    lsq = solver_name != "bfgs"
    carry = QueueState(
        jac_out=jnp.zeros((Q, probs.target.shape[1], u0.shape[0])) if lsq else None,
        active=jnp.arange(L) < n_real,
        aux_out=jax.tree_util.tree_map(lambda a: jnp.zeros((Q,) + a.shape[1:], a.dtype),
                                       aux_struct),
        done=jnp.zeros(L, bool), dyn=dyn, idx=jnp.arange(L), nxt=jnp.asarray(L),
        prob=lane_probs, res=jnp.full(L, ok_code), res_out=jnp.full(Q, ok_code),
        steps=jnp.zeros(L, jnp.int32), steps_out=jnp.zeros(Q, jnp.int32),
        y=jnp.zeros((L, u0.shape[0])), y_out=jnp.zeros((Q, u0.shape[0])),
    )

    def body(c: QueueState) -> QueueState:
        # one solver step on every busy lane
        y, new_dyn, term, res = eqx.filter_vmap(step)(c.y, c.dyn, c.prob)
        run = c.active & ~c.done
        steps = c.steps + run
        stop = term | (res != ok_code)
        capped = ~stop & (steps >= max_steps)
        res = jnp.where(run, jnp.where(capped, cap_code, res), c.res)
        done = c.done | (run & (stop | capped))
        # No lane is both busy and done here (a lane that ends is refilled or retired below),
        # so only the retired lanes did not run: their state is never read again.
        c = dataclasses.replace(c, y=y, dyn=new_dyn, steps=steps, res=res, done=done)
        # only on steps where some fit has ended: skipped otherwise (a batch of similar fits
        # ends on few steps)
        return jax.lax.cond(jnp.any(c.active & done), refill, lambda c: c, c)

    def refill(c: QueueState) -> QueueState:
        # ended fits go to the outputs (an index past the end is dropped) ...
        fin = c.active & c.done
        tgt = jnp.where(fin, c.idx, Q)
        aux = eqx.combine(c.dyn, static).aux
        jac_out = None if c.jac_out is None else c.jac_out.at[tgt].set(
            jax.vmap(target_jacobian)(c.dyn, c.prob), mode="drop")
        # ... and their lanes take the next fits of the queue
        new = c.nxt + jnp.cumsum(fin) - 1
        take = fin & (new < n_real)
        prob = lanes_where(take, jax.tree_util.tree_map(lambda x: x[jnp.minimum(new, Q - 1)],
                                                        probs), c.prob)
        fresh = eqx.filter(eqx.filter_vmap(init)(prob), eqx.is_array)
        return QueueState(
            jac_out=jac_out,
            active=c.active & ~(fin & ~take),
            aux_out=jax.tree_util.tree_map(lambda o, a: o.at[tgt].set(a, mode="drop"),
                                           c.aux_out, aux),
            done=c.done & ~take,
            dyn=lanes_where(take, fresh, c.dyn),
            idx=jnp.where(take, new, c.idx),
            nxt=c.nxt + jnp.sum(take),
            prob=prob,
            res=jnp.where(take, ok_code, c.res),
            res_out=c.res_out.at[tgt].set(c.res, mode="drop"),
            steps=jnp.where(take, 0, c.steps),
            steps_out=c.steps_out.at[tgt].set(c.steps, mode="drop"),
            y=jnp.where(take[:, None], 0.0, c.y),
            y_out=c.y_out.at[tgt].set(c.y, mode="drop"),
        )

    c = jax.lax.while_loop(lambda c: jnp.any(c.active), body, carry)
    return jax.vmap(lambda prob, u, pieces, J, res, steps: _outputs(
        spec, prob, u, pieces, J, res, steps))(
        probs, c.y_out, c.aux_out, c.jac_out, c.res_out, c.steps_out)
