"""Volume of the surface and the option that keeps it at a rest volume (beyond the paper)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jtongue
from jtongue import ShapeParams, presets
from jtongue.geometry import ESTIMATE_SCALE, keep_volume, mesh_volume, smooth_volume, solve_volume
from jtongue.geometry._volume import _estimate_from_field

BASE = ShapeParams.default()


@pytest.fixture(scope="module")
def rest_volume():
    return mesh_volume(BASE)


def _sweep():
    """The vowel presets and three shapes between /i/ and /ɑ/ in flat-vector space."""
    shapes = {name: presets.load(name) for name in presets.names()}
    iy, aa = presets.load("IY").as_vector(), presets.load("AA").as_vector()
    for t in (0.25, 0.5, 0.75):
        shapes[f"IY-AA {t}"] = ShapeParams.from_vector((1 - t) * iy + t * aa)
    return shapes


def test_smooth_estimate_tracks_the_mesh_volume_by_a_steady_ratio():
    for p in (BASE, BASE.replace(V0=0.08), BASE.replace(V0=0.125), presets.load("AA")):
        ratio = mesh_volume(p) / smooth_volume(p)
        assert abs(ratio - ESTIMATE_SCALE) <= 0.002


def test_smooth_estimate_falls_smoothly_as_V0_rises():
    f = jnp.linspace(0.02, 0.3, 2000)  # field values on some grid

    @jax.jit
    def value_and_slope(v):
        return jax.value_and_grad(lambda w: _estimate_from_field(f, 1.0, w, 1.0, 1.0))(v)

    est, slope = zip(*[value_and_slope(v) for v in np.linspace(0.05, 0.2, 7)], strict=True)
    assert np.all(np.diff(np.asarray(est)) < 0)
    assert np.all(np.isfinite(slope)) and np.all(np.asarray(slope) < 0)


def test_keep_volume_holds_the_rest_volume_over_the_vowel_sweep(rest_volume):
    for name, p in _sweep().items():
        res = solve_volume(p, rest_volume)
        assert res.converged, (name, res.message)
        assert abs(res.volume_mm3 / rest_volume - 1) <= 0.01, name
        assert res.mesh.volume == pytest.approx(res.volume_mm3)
        # The verifying mesh is the surface of the returned parameters.
        assert res.mesh.is_watertight


def test_keep_volume_changes_only_V0(rest_volume):
    p = presets.load("AA")
    q = keep_volume(p, rest_volume)
    before, after = np.asarray(p.as_vector()), np.asarray(q.as_vector())
    changed = np.nonzero(before != after)[0]
    assert [jtongue.FIELDS[i] for i in changed] == ["V0"]
    # A larger rest volume needs a thicker tongue (lower iso-value).
    assert float(keep_volume(p, 1.1 * rest_volume).V0) < float(q.V0)


def test_previous_frame_scale_needs_one_tessellation(rest_volume):
    first = solve_volume(presets.load("IY"), rest_volume)
    # A poor first guess of the mesh/estimate ratio costs a second tessellation ...
    cold = solve_volume(presets.load("IH"), rest_volume, scale=0.95)
    assert cold.converged and cold.iterations >= 2
    # ... the previous frame's ratio does not.
    warm = solve_volume(presets.load("IH"), rest_volume, scale=first.scale)
    assert warm.converged and warm.iterations == 1


def test_unreached_tolerance_is_reported_as_a_value(rest_volume):
    res = solve_volume(presets.load("AA"), rest_volume, rtol=1e-9, max_iterations=1)
    assert not res.converged
    assert "not within" in res.message
    assert np.all(np.isfinite(np.asarray(res.params.as_vector())))
    with pytest.raises(RuntimeError, match="keep_volume"):
        keep_volume(presets.load("AA"), rest_volume, rtol=1e-9, max_iterations=1)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        (dict(rest_volume_mm3=-5.0), "rest_volume_mm3"),
        (dict(rest_volume_mm3=float("nan")), "rest_volume_mm3"),
        (dict(rest_volume_mm3="big"), "rest_volume_mm3"),
        (dict(rest_volume_mm3=6e4, spacing_mm=0.0), "spacing_mm"),
        (dict(rest_volume_mm3=6e4, max_iterations=0), "max_iterations"),
        (dict(rest_volume_mm3=6e4, scale=-1.0), "scale"),
    ],
)
def test_bad_volume_options_are_value_errors(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        solve_volume(BASE, **kwargs)
