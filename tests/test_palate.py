"""Palate geometry: excess functions, the virtual (eroded) palate, construction checks."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, strategies as st

import jtongue
from jtongue import Palate, ShapeParams

PAL = Palate.default()
GOOD = dict(
    center=[-30.0, -15.0, 0.0], radius=37.0, teeth_origin=[-1.0, 0.0, 0.0],
    teeth_up=[-0.4, 0.92, 0.0], teeth_height=11.0, teeth_half_width=18.0, margin=4.0,
)  # fmt: skip


def _palate(**changes):
    return Palate(**{**GOOD, **changes})


def test_default_tongue_is_inside_the_default_virtual_palate():
    P = np.asarray(jtongue.skeleton(ShapeParams.default()))
    virt = PAL.virtual()
    assert np.all(np.asarray(virt.contains(P)))
    PAL.check_tongue(ShapeParams.default())  # does not raise
    PAL.check_tongue(ShapeParams.default(), margin=None)  # nor against the virtual palate


def test_default_margin_covers_the_default_surface_offset():
    p = ShapeParams.default()
    offset = float(p.rho / p.V0)
    # The measured reach of the surface beyond the virtual palate is 1.00-1.11 offsets.
    assert float(PAL.margin) >= 1.11 * offset


def test_teeth_normal_points_into_the_mouth():
    n = np.asarray(PAL.teeth_normal)
    assert n[0] < 0  # posterior
    assert abs(float(n @ np.asarray(PAL.teeth_up))) < 1e-12
    assert abs(np.linalg.norm(n) - 1) < 1e-12


def test_sphere_excess_is_distance_outside_above_the_rim_only():
    c = np.asarray(PAL.center)
    r = float(PAL.radius)
    above = c + np.array([0.0, r + 2.0, 0.0])
    below = c + np.array([r + 5.0, -1.0, 0.0])
    ex = np.asarray(PAL.sphere_excess(np.stack([above, below])))
    assert ex[0] == pytest.approx(2.0, abs=1e-12)
    assert ex[1] == -np.inf


def test_teeth_excess_is_depth_in_front_of_the_strip():
    o = np.asarray(PAL.teeth_origin)
    n = np.asarray(PAL.teeth_normal)
    u = np.asarray(PAL.teeth_up)
    front = o + 5.0 * u - 1.5 * n
    behind = o + 5.0 * u + 1.5 * n
    beside = front + np.array([0.0, 0.0, 30.0])
    ex = np.asarray(PAL.teeth_excess(np.stack([front, behind, beside])))
    assert ex[0] == pytest.approx(1.5, abs=1e-12)
    assert ex[1] == pytest.approx(-1.5, abs=1e-12)
    assert ex[2] == -np.inf


VIRT = PAL.virtual()


@st.composite
def virtual_points(draw) -> np.ndarray:
    """A point of the default virtual palate, by construction.

    Half the draws lie in the virtual dome's ball (a point in front of the virtual teeth
    plane is mirrored behind it: the ball's centre lies behind the plane, so the mirror image
    stays in the ball), half below the virtual rim, where the dome sets no bound and the
    teeth strip does not reach.
    """
    c = np.asarray(VIRT.center)
    if draw(st.booleans()):
        frac = draw(st.floats(0.0, 1.0)) ** (1 / 3)  # uniform over the ball's volume
        phi = draw(st.floats(0.0, 2 * np.pi))
        cz = draw(st.floats(-1.0, 1.0))
        s = np.sqrt(1 - cz * cz)
        p = c + frac * float(VIRT.radius) * np.array([s * np.cos(phi), s * np.sin(phi), cz])
        n = np.asarray(VIRT.teeth_normal)
        depth = -float((p - np.asarray(VIRT.teeth_origin)) @ n)  # > 0: the lips' side
        if depth > 0:
            p = p + 2 * depth * n
    else:
        rim = float(c[1] - VIRT.floor_drop)
        p = np.array([draw(st.floats(-60.0, 10.0)), draw(st.floats(-45.0, rim)),
                      draw(st.floats(-30.0, 30.0))])
    return p


@given(virtual_points(), st.floats(0.0, 2 * np.pi), st.floats(-1.0, 1.0))
def test_ball_of_margin_around_a_virtual_point_is_inside_the_true_palate(p, phi, cz):
    # Every drawn point is a virtual-palate point (within rounding of the mirror step).
    assert bool(VIRT.contains(p, tol=1e-9)), p
    m = float(PAL.margin)
    s = np.sqrt(1 - cz * cz)
    dirs = np.array([[s * np.cos(phi), s * np.sin(phi), cz], [1, 0, 0], [-1, 0, 0], [0, 1, 0],
                     [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    q = p + m * dirs * (1 - 1e-9)
    assert np.all(np.asarray(PAL.contains(q, tol=1e-9)))


def test_virtual_palate_shrinks_by_the_margin():
    virt = PAL.virtual(5.0)
    assert float(virt.radius) == pytest.approx(float(PAL.radius) - 5.0)
    assert float(virt.floor_drop) == pytest.approx(5.0)
    assert float(virt.margin) == 0.0
    # The teeth plane moved 5 mm into the mouth.
    o = np.asarray(virt.teeth_origin) - np.asarray(PAL.teeth_origin)
    assert float(o @ np.asarray(PAL.teeth_normal)) == pytest.approx(5.0)


def test_virtual_palate_works_under_jit():
    @jax.jit
    def radius(palate, m):
        return palate.virtual(m).radius

    assert float(radius(PAL, 3.0)) == pytest.approx(float(PAL.radius) - 3.0)


def test_sagittal_outline_draws_down_to_the_rim():
    out = PAL.virtual().sagittal_outline()
    rim = float(PAL.center[1]) - float(PAL.margin)
    assert out["dome"][:, 1].min() == pytest.approx(rim, abs=1e-9)
    assert out["teeth"].shape[1] == 2


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        (dict(center=[0.0, np.nan, 0.0]), "Palate.center"),
        (dict(center=[0.0, 1.0]), "Palate.center"),
        (dict(teeth_up=[0.0, 0.0, 0.0]), "Palate.teeth_up"),
        (dict(teeth_up=[0.0, 1.0, 0.5]), "sagittal plane"),
        (dict(radius=-1.0), "Palate.radius"),
        (dict(radius=np.inf), "Palate.radius"),
        (dict(teeth_height=0.0), "Palate.teeth_height"),
        (dict(teeth_half_width="wide"), "Palate.teeth_half_width"),
        (dict(margin=-1.0), "Palate.margin"),
        (dict(margin=np.nan), "Palate.margin"),
        (dict(margin=40.0), "smaller than the radius"),
        (dict(teeth_origin=[30.0, 0.0, 0.0]), "outside the sphere"),
        (dict(teeth_origin=[-1.0, -30.0, 0.0], teeth_up=[0.0, -1.0, 0.0], teeth_height=5.0),
         "below the dome"),
    ],
)
def test_bad_palate_is_rejected_with_a_named_field(changes, needle):
    with pytest.raises(ValueError, match=needle):
        _palate(**changes)


def test_virtual_margin_larger_than_radius_is_rejected():
    with pytest.raises(ValueError, match="smaller than the radius"):
        PAL.virtual(50.0)


def test_tongue_root_outside_the_sphere_is_rejected():
    # Raise the whole tongue so that its root vl3 climbs above the dome's rim, outside it.
    p = ShapeParams.default().replace(x0=-35.0, y0=25.0)
    with pytest.raises(ValueError, match="root vl3"):
        PAL.check_tongue(p)


def test_excess_functions_take_batches():
    pts = jnp.zeros((4, 5, 3))
    assert PAL.sphere_excess(pts).shape == (4, 5)
    assert PAL.contains(pts).shape == (4, 5)
