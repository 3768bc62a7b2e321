import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, strategies as st

import jtongue
from jtongue.model import DEFAULT_TOPOLOGY, FIELDS, TRIANGLES, Topology, field_from_skeleton

import numpy_reference as ref


def _flat():
    zero = {k: 0.0 for k in ("a1", "a2", "a3", "c4", "c5", "c6", "c7", "c8", "c9")}
    return jtongue.ShapeParams.default().replace(**zero)


def test_weights_are_derived_from_the_topology():
    shared, w_v = ref.weights(TRIANGLES)
    topo = DEFAULT_TOPOLOGY
    assert len(topo.triangles) == 10 and len(topo.edges) == 19
    assert int((topo.edge_weights == -1).sum()) == len(shared) == 11
    np.testing.assert_array_equal(topo.vertex_weights, w_v)
    assert list(np.nonzero(topo.vertex_weights)[0]) == [1, 2]  # the two interior vertices
    assert topo.total_weight == 1.0  # Euler characteristic of a disc
    assert len(topo.boundary_loop) == 8


@pytest.mark.parametrize("h", [0.3, 1.0, 3.0])
def test_shared_edge_and_interior_vertex_have_no_bulge(h):
    P = jnp.asarray(jtongue.skeleton(_flat()))
    up = np.array([0.0, 1.0, 0.0])
    Pn = np.asarray(P)
    probes = np.array([
        Pn[[1, 6, 2]].mean(0),      # middle of a triangle
        0.5 * (Pn[1] + Pn[2]),      # shared median edge
        0.5 * (Pn[1] + Pn[6]),      # shared diagonal edge
        Pn[1], Pn[2],               # interior vertices
    ]) + h * up  # fmt: skip
    f = np.asarray(field_from_skeleton(P, 1.0, jnp.asarray(probes)))
    single_triangle = 1.0 / h  # one flat triangle, point above its middle
    np.testing.assert_allclose(f, single_triangle, rtol=0.02)
    if h <= 1.0:  # without the edge and vertex charges the same probes bulge by > 15 %
        nob = Topology(TRIANGLES, bulge_correction=False)
        g = np.asarray(field_from_skeleton(P, 1.0, jnp.asarray(probes), nob))
        assert np.all(g[1:] / g[0] > 1.15)


def test_curved_default_skeleton_has_no_bulge_near_its_median():
    p = jtongue.ShapeParams.default()
    P = np.asarray(jtongue.skeleton(p))
    h = 0.5
    n1 = np.cross(P[6] - P[1], P[2] - P[1])
    n1 /= np.linalg.norm(n1)
    mid = P[[1, 6, 2]].mean(0) + h * n1
    edge = 0.5 * (P[1] + P[6]) + h * n1
    f = np.asarray(jtongue.field(p, np.array([mid, edge])))
    np.testing.assert_allclose(f, 1.0 / h, rtol=0.02)


def test_far_field_is_total_charge_over_distance():
    p = jtongue.ShapeParams.default().replace(rho=2.5)
    centre = np.asarray(jtongue.skeleton(p)).mean(0)
    dirs = np.random.default_rng(1).normal(size=(20, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    r = 5000.0
    f = np.asarray(jtongue.field(p, centre + r * dirs))
    Q = 2.5 * DEFAULT_TOPOLOGY.total_weight
    np.testing.assert_allclose(f * r, Q, rtol=0.01)


def test_symmetric_params_give_a_mirror_symmetric_field():
    p = jtongue.ShapeParams.default()
    pts = np.random.default_rng(2).uniform([-70, -50, -30], [0, 20, 30], size=(500, 3))
    f = np.asarray(jtongue.field(p, pts))
    g = np.asarray(jtongue.field(p, pts * np.array([1, 1, -1])))
    np.testing.assert_allclose(f, g, rtol=1e-12)


def test_matches_numpy_reference_to_1e_10_in_float64():
    rng = np.random.default_rng(3)
    for seed in range(3):
        p = jtongue.ShapeParams.default().replace(
            a1=0.2 + 0.2 * seed, c4=0.3 * seed, c7=-0.2, l5=10 + 3 * seed, z0=seed - 1.0
        )
        P = ref.skeleton(p.to_dict())
        np.testing.assert_allclose(P, np.asarray(jtongue.skeleton(p)), atol=1e-12)
        pts = rng.uniform(P.min(0) - 15, P.max(0) + 15, size=(4000, 3))
        fr = ref.field(P, float(p.rho), pts)
        fj = np.asarray(jtongue.field(p, pts))
        np.testing.assert_allclose(fj, fr, rtol=1e-10)


def test_float32_input_is_evaluated_in_float32_close_to_float64():
    p = jtongue.ShapeParams.default()
    m = jtongue.tessellate(p, spacing_mm=2.0)
    v = m.vertices
    f32 = jtongue.field(p, v.astype(np.float32))
    assert f32.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(f32), float(p.V0), rtol=1e-4)


def test_gradient_matches_finite_differences():
    p = jtongue.ShapeParams.default()
    x = np.array([[-30.0, 10.0, 4.0], [-55.0, -20.0, -12.0], [-5.0, -2.0, 3.0]])
    _, g = jtongue.field_and_gradient(p, x)
    h = 1e-5
    fd = np.stack([
        (np.asarray(jtongue.field(p, x + h * e)) - np.asarray(jtongue.field(p, x - h * e)))
        / (2 * h)
        for e in np.eye(3)
    ], axis=-1)  # fmt: skip
    np.testing.assert_allclose(np.asarray(g), fd, rtol=1e-6, atol=1e-12)


_ranges = {
    "x0": (-25, -5), "y0": (-10, 5), "z0": (-3, 3), "l1": (5, 30), "l2": (5, 35),
    "l3": (5, 40), "l4": (1e-6, 25), "l5": (1e-6, 25), "l6": (1e-6, 25), "l7": (1e-6, 25),
    "l8": (1e-6, 25), "l9": (1e-6, 25), "a1": (-1.0, 1.5), "a2": (-1.0, 2.0),
    "a3": (-1.0, 2.0), "c4": (-1.6, 1.6), "c5": (-1.6, 1.6), "c6": (-1.6, 1.6),
    "c7": (-1.6, 1.6), "c8": (-1.6, 1.6), "c9": (-1.6, 1.6), "rho": (0.2, 3.0), "V0": (0.05, 0.5),
}  # fmt: skip


@jax.jit
def _grads(vec, pts):
    def total(v, x):
        pp = jtongue.ShapeParams.from_vector(v)
        return jnp.sum(field_from_skeleton(jtongue.skeleton(pp), pp.rho, x))

    return jax.grad(total, argnums=(0, 1))(vec, pts)


@given(
    st.lists(st.floats(0.0, 1.0), min_size=len(FIELDS), max_size=len(FIELDS)),
    st.sampled_from(["none", "collapse_lateral", "collinear"]),
)
def test_gradients_are_finite_off_the_skeleton_even_for_degenerate_triangles(u, degenerate):
    values = {k: lo + t * (hi - lo) for (k, (lo, hi)), t in zip(_ranges.items(), u, strict=True)}
    if degenerate == "collapse_lateral":  # zero-area triangles at the tip fan
        values.update(l4=1e-9, l5=1e-9)
    elif degenerate == "collinear":  # lateral edges along the median: zero-area triangles
        values.update(a1=0.0, a2=0.0, a3=0.0, c4=math.pi / 2, c5=math.pi / 2)
    p = jtongue.ShapeParams.from_dict(values)
    P = np.asarray(jtongue.skeleton(p))
    rng = np.random.default_rng(0)
    pts = np.concatenate([
        rng.uniform(P.min(0) - 20, P.max(0) + 20, size=(64, 3)),
        P + 0.3,                                   # near every vertex
        0.5 * (P[[0, 1, 2]] + P[[1, 2, 3]]) + np.array([0, 0.2, 0]),  # near the median edges
        2 * P[[1]] - P[[0]] + 0.1,                 # on an edge's extension
    ])  # fmt: skip
    gv, gx = _grads(p.as_vector(), jnp.asarray(pts))
    assert np.all(np.isfinite(np.asarray(gv)))
    assert np.all(np.isfinite(np.asarray(gx)))
    f = np.asarray(jtongue.field(p, pts))
    assert np.all(np.isfinite(f)) and np.all(f > 0)


@pytest.mark.parametrize("degenerate", [False, True])
def test_closed_form_skeleton_derivatives_equal_autodiff(degenerate):
    """The fit's Jacobian kernel: value and forward derivatives (skeleton, rho, points) equal
    autodiff of the array-wise field, for points inside triangles, near rims and near
    vertices, also for a skeleton with a zero-area triangle."""
    from jtongue.model import field_analytic, field_from_skeleton_compact, skeleton

    p = jtongue.ShapeParams.default().replace(a2=0.7, c6=0.4)
    P = np.array(skeleton(p))
    if degenerate:
        P[6] = P[2]  # a lateral point on its median point: zero-area triangles
    P = jnp.asarray(P)
    rng = np.random.default_rng(3)
    near = np.asarray(P)[rng.integers(0, 10, 300)] + rng.normal(0, 2.0, (300, 3))
    far = np.asarray(P).mean(0) + rng.normal(0, 20.0, (200, 3))
    x = jnp.asarray(np.concatenate([near, far]))
    rho = jnp.asarray(1.3)
    np.testing.assert_allclose(jax.jit(field_analytic)(P, rho, x),
                               jax.jit(field_from_skeleton_compact)(P, rho, x), rtol=1e-12)
    x_small = x[::10]
    if not degenerate:
        jac = jax.jit(jax.jacfwd(field_analytic, argnums=(0, 1, 2)))
        auto = jax.jit(jax.jacfwd(field_from_skeleton_compact, argnums=(0, 1, 2)))
        for got, want in zip(jac(P, rho, x_small), auto(P, rho, x_small), strict=True):
            assert np.all(np.isfinite(got))
            scale = float(jnp.max(jnp.abs(want)))
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * scale)
        return
    # Coincident points: how the derivative splits between P[2] and P[6] is a choice among
    # equally valid ones (ties), so compare tangents that keep them together.
    def jvp(fn):
        return jax.jit(lambda *tangents: jax.jvp(fn, (P, rho, x_small), tangents)[1])

    got_jvp, want_jvp = jvp(field_analytic), jvp(field_from_skeleton_compact)
    for seed in range(3):
        t = np.random.default_rng(seed).normal(size=(10, 3))
        t[6] = t[2]
        tangents = (jnp.asarray(t), jnp.asarray(0.2), jnp.ones_like(x_small))
        got, want = got_jvp(*tangents), want_jvp(*tangents)
        assert np.all(np.isfinite(got))
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * float(jnp.max(jnp.abs(want))))


def _symmetric(p):
    return p.replace(z0=0.0, l5=p.l4, l7=p.l6, l9=p.l8, c5=p.c4, c7=p.c6, c9=p.c8)


def test_midsagittal_half_topology_gives_the_full_field_in_the_plane_of_a_symmetric_skeleton():
    """One of every mirrored pair of primitives, with twice its weight: the same potential,
    in-plane gradient and skeleton derivatives (along symmetric motions) at points in z = 0; a
    different potential once the skeleton is asymmetric, so the condition is a real one."""
    from data_synthetic import random_params
    from jtongue.model import (
        MIDSAGITTAL_TOPOLOGY as half,
        field_analytic,
        field_and_gradient_from_skeleton,
        field_from_skeleton_compact,
        skeleton,
    )

    assert len(half.triangles) == 5 and len(half.edges) == 11
    assert half.total_weight == DEFAULT_TOPOLOGY.total_weight == 1.0
    rng = np.random.default_rng(11)
    x = jnp.asarray(np.column_stack([rng.normal(-20, 25, 300), rng.normal(-10, 20, 300),
                                     np.zeros(300)]))
    rho = jnp.asarray(1.2)
    full_fns = {
        "unrolled": jax.jit(lambda P, x: field_from_skeleton(P, rho, x)),
        "compact": jax.jit(lambda P, x: field_from_skeleton_compact(P, rho, x)),
        "analytic": jax.jit(lambda P, x: field_analytic(P, rho, x)),
        "gradient": jax.jit(lambda P, x: field_and_gradient_from_skeleton(P, rho, x)[1][:, :2]),
    }
    half_fns = {
        "unrolled": jax.jit(lambda P, x: field_from_skeleton(P, rho, x, half)),
        "compact": jax.jit(lambda P, x: field_from_skeleton_compact(P, rho, x, half)),
        "analytic": jax.jit(lambda P, x: field_analytic(P, rho, x, half)),
        # in-plane components (the z component, zero by symmetry, needs both halves)
        "gradient": jax.jit(
            lambda P, x: field_and_gradient_from_skeleton(P, rho, x, half)[1][:, :2]),
    }
    tangent = jnp.asarray([{"x0": 0.7, "l2": -1.3, "a2": 0.4, "a3": -0.2}.get(k, 0.0)
                           for k in FIELDS])

    def moved(scale, vec, topo):
        return field_analytic(
            skeleton(jtongue.ShapeParams.from_vector(vec + scale * tangent)), rho, x, topo)

    jac_full = jax.jit(jax.jacfwd(lambda s, v: moved(s, v, DEFAULT_TOPOLOGY)))
    jac_half = jax.jit(jax.jacfwd(lambda s, v: moved(s, v, half)))
    for seed in range(3):
        p = _symmetric(random_params(seed))
        P = skeleton(p)
        for name in full_fns:
            want, got = full_fns[name](P, x), half_fns[name](P, x)
            # the sums differ in order only: rounding (the expanded squares of the unrolled
            # kernel lose ~6 digits right next to the skeleton, f ~ 80 there)
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-13, err_msg=name)
        # forward derivative along a motion of the median fields (keeps the symmetry)
        vec = jnp.asarray(p.as_vector())
        d_full, d_half = jac_full(0.0, vec), jac_half(0.0, vec)
        assert float(jnp.max(jnp.abs(d_full))) > 1e-3  # the motion does move the field
        np.testing.assert_allclose(d_half, d_full, rtol=1e-9,
                                   atol=1e-12 * float(jnp.max(jnp.abs(d_full))))
    asym = skeleton(random_params(0).replace(l5=25.0, c5=0.9))
    assert np.max(np.abs(np.asarray(half_fns["compact"](asym, x) - full_fns["compact"](asym, x)))
                  ) > 1e-3
