import math
import warnings

import numpy as np
import optimistix as optx
import pytest

import data_synthetic
import fitting
import jtongue
from fitting import DEFAULT_FREE

#: How close a noiseless fit recovers a field: relative, with a floor per unit.
_FLOOR = {"x0": 1.0, "y0": 1.0, "a1": 0.2, "a2": 0.2, "a3": 0.2}


def _contour(params, step=4):
    return data_synthetic.model_contour(params)[::step]


def _init_with_truth_for_fixed(contour, truth):
    # The fields a sagittal contour cannot see (laterals, coronal angles, rho) are fixed at
    # their true values; the free ones start from the contour's own geometry.
    return fitting.initial_pose(contour, base=truth)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_noiseless_model_contours_recover_every_identifiable_parameter(seed):
    truth = data_synthetic.random_params(seed)
    # densely sampled, as a noiseless reference: the model outline has curvature jumps where
    # its arcs meet its straight parts, which a spline through sparse points rounds off
    c = _contour(truth, step=1)
    r = fitting.fit_contour(c, init=_init_with_truth_for_fixed(c, truth))
    assert r.converged, r.message
    assert r.rms_mm < 1e-3
    t, f = truth.to_dict(), r.params.to_dict()
    for k in DEFAULT_FREE:
        scale = max(abs(t[k]), _FLOOR.get(k, 0.0))
        assert abs(f[k] - t[k]) <= 1e-3 * scale, (k, t[k], f[k])


def _identifiable(params):
    """The default free fields as a contour determines them: ``rho / V0`` (the surface offset,
    mm) instead of ``V0``, since the fit holds ``rho`` at its default while it varies here."""
    d = params.to_dict()
    return {**{k: d[k] for k in DEFAULT_FREE if k != "V0"}, "offset": d["rho"] / d["V0"]}


def test_noisy_contours_recover_parameters_within_reported_uncertainty():
    """The reported standard deviations are the spread of the errors: over two noise draws
    on twelve random tongues, the errors in units of their std fall within 1 and 3 std about as
    often as a normal variable's do (a std too large or too small fails either way)."""
    truths = [data_synthetic.random_params(seed) for seed in range(10, 22)]
    batch, cases = [], []
    for noise_seed in (7, 8):
        rng = np.random.default_rng(noise_seed)
        for truth in truths:
            c = _contour(truth, step=4)
            batch.append(c + rng.normal(0.0, 0.3, c.shape))
            cases.append(truth)
    results = fitting.fit_contours(batch)
    z = []
    for truth, r in zip(cases, results, strict=True):
        assert r.converged, r.message
        assert 0.2 < r.rms_mm < 0.45  # the noise level, two-sided
        assert r.tip_visible  # whole contours: the model's tip ends where they end
        t, f = _identifiable(truth), _identifiable(r.params)
        # std of rho / V0 from that of V0 (rho fixed): d(rho/V0) = rho / V0^2 dV0
        std = {**r.std, "offset": float(r.params.rho) / float(r.params.V0) ** 2 * r.std["V0"]}
        z += [(f[k] - t[k]) / std[k] for k in t]
    z = np.abs(np.array(z))
    assert np.all(np.isfinite(z)) and len(z) == 2 * 12 * len(DEFAULT_FREE)
    within1, within3 = np.mean(z <= 1.0), np.mean(z <= 3.0)
    # normal: 68.3 % and 99.7 %, binomial spread on 216 values about 3 % at 1 std (here 59 %
    # and 99.1 %, largest 3.1 std; with the stds doubled 92 % fall within 1, halved 81 % within 3)
    assert 0.55 <= within1 <= 0.80, within1
    assert within3 >= 0.95, within3
    assert np.max(z) < 6.0, np.max(z)


def test_contour_in_another_frame_without_tip_and_uneven_spacing_fits_well():
    truth = jtongue.ShapeParams.default().replace(a2=1.0, l3=34.0)
    c = data_synthetic.model_contour(truth)
    # another speaker's frame: rotated 8 degrees, scaled 0.9, moved by (40, 25) mm
    ang = math.radians(8)
    R = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
    c = 0.9 * c @ R.T + np.array([40.0, 25.0])
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
    keep = s < s[-1] - 15.0  # the tip is not seen (ultrasound)
    rng = np.random.default_rng(3)
    picks, pos = [], 0.0
    while pos < s[keep][-1]:
        picks.append(int(np.searchsorted(s, pos)))
        pos += rng.uniform(2.0, 12.0)  # uneven spacing 2-12 mm
    target = c[picks]
    r = fitting.fit_contour(target)
    assert r.converged, r.message
    assert r.rms_mm < 0.1 and r.max_mm < 0.5
    # the model outline covers the whole target, root included: no hanging root
    assert r.target_to_model_mm.max() < 0.5


def _random_contour_in_another_frame(seed, rng):
    """The dense model contour of ``random_params(seed)`` rotated by up to 15 degrees, scaled by
    0.85-1.15 and moved by up to 50 mm (draws from ``rng``), and its arc length."""
    c = data_synthetic.model_contour(data_synthetic.random_params(seed))
    ang = math.radians(rng.uniform(-15.0, 15.0))
    R = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
    c = rng.uniform(0.85, 1.15) * c @ R.T + rng.uniform(-50.0, 50.0, 2)
    return c, np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])


def _tracing_without_tip(seed):
    """A noisy (0.3 mm) model contour of random params whose last 10-20 mm (the tip) are not
    seen, rotated by up to 15 degrees, scaled by 0.85-1.15 and moved by up to 50 mm."""
    rng = np.random.default_rng(seed)
    c, s = _random_contour_in_another_frame(seed, rng)
    c = c[s <= s[-1] - rng.uniform(10.0, 20.0)][::4]
    return c + rng.normal(0.0, 0.3, c.shape)


def test_tracings_without_the_tip_in_other_frames_fit_to_the_noise():
    """Initial poses from noisy contours that stop short of the tip: the offset's normals come
    from 6 mm chords (not the noisy spline's own), and the chain's tip segment reaches past the
    contour's end.  With the spline's normals and the chain ending at the contour, these fits
    ended in wrong minima at 0.45-1.94 mm (a thick blob, or the tip segment spent on the root)."""
    results = fitting.fit_contours([_tracing_without_tip(k)
                                    for k in (100, 107, 108, 114, 121, 122, 138, 156)])
    for r in results:
        assert r.converged, r.message
        assert r.rms_mm < 0.4, r.rms_mm
        assert r.target_to_model_mm.max() < 1.5


def _sparse_tracing(seed, tip, spacing_mm):
    """A noisy (0.3 mm) model contour of random params sampled every ``spacing_mm`` (a range,
    uneven), without its last 10-20 mm unless ``tip``, rotated, scaled and moved; and the true
    outline over the same extent."""
    rng = np.random.default_rng(seed)
    c, s = _random_contour_in_another_frame(seed, rng)
    end = s[-1] - (0.0 if tip else rng.uniform(10.0, 20.0))
    pos = [0.0]
    while pos[-1] < end:
        pos.append(pos[-1] + rng.uniform(*spacing_mm))
    pos = np.array(pos[:-1] + [end])
    pts = np.column_stack([np.interp(pos, s, c[:, 0]), np.interp(pos, s, c[:, 1])])
    return pts + rng.normal(0.0, 0.3, pts.shape), c[s <= end]


def _distance_to(points, line):
    a, ab = line[:-1], np.diff(line, axis=0)
    t = np.clip(np.einsum("nsk,sk->ns", points[:, None] - a[None], ab)
                / np.maximum(np.sum(ab * ab, 1), 1e-12), 0.0, 1.0)
    return np.min(np.linalg.norm(points[:, None] - (a[None] + t[..., None] * ab[None]), axis=-1),
                  axis=1)


def test_sparse_tracings_cut_on_the_curl_are_tried_without_the_tip():
    """Tracings 2-12 mm apart that stop 10-20 mm before the tip, where the blade curls down,
    read as reaching the tip.  Held there, these fits ended 0.95-1.48 mm (RMS) from the true
    outline while their two-sided RMS (0.39-0.74 mm) stayed within 1.2 times the noise estimate
    (0.38-0.64 mm): points this far apart do not cancel a smooth misfit in the estimate.  Above
    SPARSE_SPACING_MM they are tried without the tip whatever their RMS; sparse tracings that
    do reach the tip keep it."""
    from fitting._settings import SPARSE_SPACING_MM

    cases = [(238, False, (6, 12)), (310, False, (6, 12)), (326, False, (6, 12)),
             (516, False, (2, 5)), (528, False, (2, 5)),
             (239, True, (6, 12)), (311, True, (6, 12)), (517, True, (2, 5))]
    tracings = [_sparse_tracing(*case) for case in cases]
    results = fitting.fit_contours([t for t, _ in tracings])
    for (seed, tip, _), (target, true), r in zip(cases, tracings, results, strict=True):
        spacing = np.mean(np.linalg.norm(np.diff(target, axis=0), axis=1))
        assert spacing > SPARSE_SPACING_MM
        assert r.converged, (seed, r.message)
        assert r.tip_visible == tip, seed
        shape = np.sqrt(np.mean(_distance_to(r.model_contour_mm, true) ** 2))
        assert shape < 0.5, (seed, shape)


def test_a_contour_cut_where_the_blade_curls_down_is_fitted_without_the_tip():
    """These tracings stop 10-20 mm before the tip, where the blade already turns down, so their
    end reads as the tip.  Held there, the model's tip closes at the cut (0.69 and 0.73 mm);
    ``tip="auto"`` sees the fit end far above its noise, solves it again as a contour without
    the tip and keeps that fit, single and in a batch alike."""
    from fitting._contour import prepare_contour
    from fitting._problem import tip_is_visible

    contours = [_tracing_without_tip(k) for k in (109, 132)]
    batch = fitting.fit_contours(contours)
    for c, b in zip(contours, batch, strict=True):
        assert tip_is_visible(prepare_contour(c))  # the end reads as the tip
        held = fitting.fit_contour(c, tip="visible")
        assert held.tip_visible and held.rms_mm > 1.5 * held.noise_mm
        r = fitting.fit_contour(c)
        assert r.converged and not r.tip_visible and r.starts >= 2
        assert r.rms_mm < 0.35 and r.rms_mm < 1.2 * r.noise_mm
        assert r.rms_mm == pytest.approx(fitting.fit_contour(c, tip="missing").rms_mm, rel=1e-9)
        assert b.rms_mm == pytest.approx(r.rms_mm, rel=1e-6) and not b.tip_visible
        assert r.to_dict()["tip_visible"] is False


def _noisy_short_of_the_tip(seed, noise_seed):
    """The model contour of ``random_params(seed)`` without its last 5 and first 10 mm of arc,
    every second point, 0.5 mm noise."""
    c = data_synthetic.model_contour(data_synthetic.random_params(seed))
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
    c = c[(s >= 10.0) & (s <= s[-1] - 5.0)][::2]
    return c + np.random.default_rng(noise_seed).normal(0.0, 0.5, c.shape)


def test_noisy_contours_read_as_stopping_short_are_tried_with_the_tip_held():
    """At 0.5 mm noise these contours, which stop 5 mm before the tip where the blade curls
    down, read as stopping short of it.  Fitted that way alone, both end in a wrong minimum
    (a thick, straight blade that leaves the curl 2-3 mm off: 0.60 and 0.69 mm at noise
    estimates of 0.49 and 0.53 mm).  ``tip="auto"`` sees the fit end above TIP_RETRY_FACTOR
    times its noise, fits the contour with the tip held, and solves it once more without the
    tip from that fit, which reaches the noise; single and in a batch alike."""
    from fitting._contour import prepare_contour
    from fitting._problem import tip_is_visible
    from fitting._settings import TIP_RETRY_FACTOR

    contours = [_noisy_short_of_the_tip(1040, 1), _noisy_short_of_the_tip(1042, 1)]
    batch = fitting.fit_contours(contours)
    for c, b in zip(contours, batch, strict=True):
        assert not tip_is_visible(prepare_contour(c))  # reads as stopping short of the tip
        alone = fitting.fit_contour(c, tip="missing")
        assert alone.rms_mm > TIP_RETRY_FACTOR * alone.noise_mm
        r = fitting.fit_contour(c)
        assert r.converged and r.starts >= 3
        assert r.rms_mm < 1.0 * r.noise_mm and r.rms_mm < 0.85 * alone.rms_mm
        assert b.rms_mm == pytest.approx(r.rms_mm, rel=1e-6)
        assert b.tip_visible == r.tip_visible and b.starts == r.starts


def test_drawn_outlines_follow_the_drawing_past_an_ambiguous_tip():
    """The clean figure-4 drawing of UW (digitised, all but noiseless): with its tip held at the
    drawn end the fit ends at 0.72 mm; read as a contour without the tip it follows the drawing
    (0.18 mm), so ``tip="auto"`` keeps that reading."""
    from data_synthetic import digitize
    from data_synthetic.dataset import dataset_path

    c = digitize(dataset_path("clean") / "UW.png")
    r = fitting.fit_contour(c)
    assert r.converged and not r.tip_visible
    assert r.rms_mm < 0.25
    assert fitting.fit_contour(c, tip="visible").rms_mm > 1.25 * r.rms_mm


def test_result_reports_two_sided_errors_and_uncertainty():
    c = _contour(jtongue.ShapeParams.default())
    r = fitting.fit_contour(c)
    assert r.target_to_model_mm.shape == (len(c),)
    assert len(r.model_to_target_mm) > 20 and r.model_contour_mm.shape[1] == 2
    both = np.concatenate([r.target_to_model_mm, r.model_to_target_mm])
    assert r.rms_mm == pytest.approx(float(np.sqrt(np.mean(both ** 2))))
    assert set(r.std) == set(r.free) == set(DEFAULT_FREE)
    assert r.singular_values.shape == (len(DEFAULT_FREE),) and np.all(r.singular_values > 0)
    assert r.steps > 0 and r.seconds > 0
    d = r.to_dict()
    assert {"rms_mm", "max_mm", "converged", "params", "std", "model_contour_mm"} <= set(d)


def test_reversed_contour_gives_the_same_fit():
    c = _contour(jtongue.ShapeParams.default())
    a = fitting.fit_contour(c)
    b = fitting.fit_contour(c[::-1])
    np.testing.assert_allclose(a.params.as_vector(), b.params.as_vector(), atol=1e-6)


def test_skeleton_cannot_grow_past_the_target():
    # A one-sided loss lets the tongue grow far past a short target; the two-sided one keeps
    # the fitted outline within a few mm of the target's extent.
    c = _contour(jtongue.ShapeParams.default())
    r = fitting.fit_contour(c)
    P = np.asarray(jtongue.skeleton(r.params))
    lo, hi = c.min(0) - 15, c.max(0) + 15
    assert np.all(P[:4, :2] > lo) and np.all(P[:4, :2] < hi)
    length = float(r.params.l1 + r.params.l2 + r.params.l3)
    assert length < 1.2 * np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1))


@pytest.mark.parametrize("solver", ["gauss-newton", "bfgs"])
def test_other_solvers_are_selectable(solver):
    truth = jtongue.ShapeParams.default()
    c = _contour(truth)
    start = truth.replace(x0=-12.0, y0=-1.0, a1=0.35, a2=0.7, l2=24.0)
    lm = fitting.fit_contour(c, init=start)
    r = fitting.fit_contour(c, init=start, solver=solver)
    assert r.converged, (solver, r.message)
    assert abs(r.rms_mm - lm.rms_mm) < 1e-3  # the same optimum as Levenberg-Marquardt
    np.testing.assert_allclose(r.params.as_vector(), lm.params.as_vector(), atol=1e-3)


def test_palate_penalty_keeps_the_outline_inside():
    pal = jtongue.Palate.default()
    truth = jtongue.ShapeParams.default().replace(y0=4.0, a1=0.55)  # dorsum into the dome
    c = _contour(truth)
    free = fitting.fit_contour(c)
    held = fitting.fit_contour(c, palate=pal)
    out_free = np.asarray(pal.sphere_excess(np.column_stack([free.model_contour_mm,
                                                              np.zeros(len(free.model_contour_mm))])))
    out_held = np.asarray(pal.sphere_excess(np.column_stack([held.model_contour_mm,
                                                              np.zeros(len(held.model_contour_mm))])))
    assert out_free.max() > 1.0
    assert out_held.max() < 0.5 * out_free.max()


def test_bad_contours_are_clear_errors():
    c = _contour(jtongue.ShapeParams.default())
    with pytest.raises(ValueError, match="at least 10"):
        fitting.fit_contour(c[:5])
    bad = c.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="point 3 is not finite"):
        fitting.fit_contour(bad)
    with pytest.raises(ValueError, match="crosses itself"):
        fitting.fit_contour(np.random.default_rng(0).permutation(c))
    with pytest.raises(ValueError, match="occurs twice"):
        fitting.fit_contour(np.concatenate([c[:20], c[10:11], c[20:]]))
    with pytest.raises(ValueError, match="unknown ShapeParams field"):
        fitting.fit_contour(c, free=["l1", "bogus"])
    with pytest.raises(ValueError, match="unknown solver"):
        fitting.fit_contour(c, solver="newton")
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        fitting.fit_contour(np.zeros((20, 3)))
    for steps in (0, 2.5):
        with pytest.raises(ValueError, match="max_steps must be a positive integer"):
            fitting.fit_contour(c, max_steps=steps)
        with pytest.raises(ValueError, match="max_steps must be a positive integer"):
            fitting.fit_contours([c], max_steps=steps)
    for bad, match in (({"prior_weight": -1.0}, "prior_weight must be a finite number"),
                       ({"prior_weight": "x"}, "prior_weight must be a finite number"),
                       ({"palate": "default"}, "palate must be a jtongue.Palate"),
                       ({"tip": "sometimes"}, "tip must be one of")):
        with pytest.raises(jtongue.InputError, match=match):
            fitting.fit_contour(c, **bad)
    with pytest.raises(jtongue.InputError, match="palate must be a jtongue.Palate"):
        fitting.fit_contours([c], palate=np.zeros(12))


def test_the_fit_keeps_every_palate_field():
    """The fit's palate penalty reads the Palate itself: in z = 0 its excess is the larger of
    the dome's and the teeth's (finite where they set no bound), the rim lowered by
    ``floor_drop`` included (a virtual palate's)."""
    import jax.numpy as jnp

    from fitting._problem import _palate_excess, host_palate

    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-80, 20, 4000), rng.uniform(-40, 30, 4000)])
    for pal in (jtongue.Palate.default(), jtongue.Palate.default().virtual()):
        held = host_palate(pal)
        assert all(isinstance(x, np.ndarray) and x.dtype == np.float64
                   for x in (held.center, held.radius, held.floor_drop, held.margin))
        got = np.asarray(_palate_excess(held, jnp.asarray(pts)))
        lifted = np.column_stack([pts, np.zeros(len(pts))])
        want = np.maximum(np.asarray(pal.sphere_excess(lifted)),
                          np.asarray(pal.teeth_excess(lifted)))
        bounded = np.isfinite(want)
        np.testing.assert_allclose(got[bounded], want[bounded], rtol=1e-12, atol=1e-12)
        assert np.all(got[~bounded] == -1e3)
    rim = float(jtongue.Palate.default().center[1])
    drop = float(jtongue.Palate.default().virtual().floor_drop)
    assert drop > 0 and np.any((pts[:, 1] < rim) & (pts[:, 1] > rim - drop))


def test_contour_in_cm_warns_about_units_and_duplicates_are_dropped():
    c = _contour(jtongue.ShapeParams.default())
    with pytest.warns(fitting.ContourWarning, match="in cm"):
        fitting.prepare_contour(c / 10.0)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        prep = fitting.prepare_contour(np.concatenate([c[:5], c[4:5], c[5:]]))
    assert len(prep.points) == len(c)
    assert any("repeated" in str(w.message) for w in rec)


def test_contours_prepared_together_equal_those_prepared_one_by_one():
    """fit_contours prepares a batch's contours together (the splines' recurrences stepped as
    arrays, the dense samples from one table): the same contours, bit for bit, as one by one,
    for contours of different lengths, either direction; the spline is the natural cubic."""
    from scipy.interpolate import CubicSpline

    from fitting._contour import _BATCH_SPLINES, natural_cubic_spline, prepare_contours

    seq = list(data_synthetic.vowel_sequence(12)[0])
    rng = np.random.default_rng(4)
    batch = [c[: int(rng.integers(30, len(c) + 1))] for c in seq] + [seq[0][::-1], seq[1][::4]]
    assert len(batch) >= _BATCH_SPLINES
    together = prepare_contours(batch, [f"contour {i}" for i in range(len(batch))])
    for c, t in zip(batch, together, strict=True):
        one = fitting.prepare_contour(c)
        assert one.reversed == t.reversed
        for field in ("points", "weights", "dense"):
            assert np.array_equal(getattr(one, field), getattr(t, field)), field
    P = together[3].points
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    u = np.linspace(-2.0, s[-1] + 2.0, 400)  # beyond the ends too: the end pieces continued
    np.testing.assert_allclose(natural_cubic_spline(s, P, u),
                               CubicSpline(s, P, bc_type="natural")(u), atol=1e-10)


def test_quick_self_intersection_test_agrees_with_the_pairwise_one():
    """Contours that wind once round the middle of their end chord skip the pairwise crossing
    test; on polylines that do and do not cross (random walks, spirals past a full turn,
    reversed and noisy contours) the answer is the pairwise test's."""
    from fitting import _contour

    def pairwise(P):
        quick = _contour._turns_once_around
        _contour._turns_once_around = lambda P, c: False
        try:
            return _contour._segments_intersect(P)
        finally:
            _contour._turns_once_around = quick

    rng = np.random.default_rng(7)
    cases = []
    for c in data_synthetic.vowel_sequence(8)[0]:
        cases += [c, c[::-1], c + rng.normal(0, 0.5, c.shape)]
    for _ in range(300):
        n = int(rng.integers(4, 40))
        cases.append(np.cumsum(rng.normal(0, 5, (n, 2)), axis=0))
        t = np.sort(rng.uniform(0, rng.uniform(0.5, 8.0), n))
        r = rng.uniform(10, 40) + rng.normal(0, rng.uniform(0, 4), n)
        cases.append(np.column_stack([r * np.cos(t), r * np.sin(t)]))
    quick = [_contour._turns_once_around(P, 0.5 * (P[0] + P[-1])) for P in cases]
    assert 50 < sum(quick) < len(cases) - 50  # both paths are exercised
    crossing = [pairwise(P) is not None for P in cases]
    assert sum(crossing) > 50
    for P in cases:
        assert _contour._segments_intersect(P) == pairwise(P)


def test_levenberg_marquardt_starts_from_the_documented_damping():
    """The solver is optimistix's Levenberg-Marquardt with the initial step size and the trust
    region ratios of docs/fitting.md (Solvers); this fails if optimistix's trust-region state
    stops carrying the step size the override sets."""
    import jax.numpy as jnp

    from fitting._programs import _make_solver
    from fitting._settings import LM_CUTOFFS, LM_INITIAL_STEP

    lm = _make_solver("levenberg-marquardt")
    assert isinstance(lm.descent, optx.DampedNewtonDescent)
    assert float(lm.search.init(jnp.zeros(3), None).step_size) == LM_INITIAL_STEP
    assert (lm.search.low_cutoff, lm.search.high_cutoff) == LM_CUTOFFS


def test_fit_that_cannot_converge_says_so_without_nan():
    c = _contour(jtongue.ShapeParams.default())
    r = fitting.fit_contour(c, max_steps=2)
    assert not r.converged
    assert "without converging" in r.message
    assert np.all(np.isfinite(r.params.as_vector()))
    for b in fitting.fit_contours([c, c + [1.0, 0.0]], max_steps=2):  # a batch's queue too
        assert not b.converged and "without converging" in b.message
        assert b.steps == 2 and np.isfinite(b.rms_mm)
        assert np.all(np.isfinite(b.params.as_vector()))


_TWO_DEVICES = """
import json, sys
import jax
import data_synthetic, fitting
assert jax.device_count() == 2, jax.devices()
truths = [data_synthetic.random_params(s) for s in (30, 31, 32)]
batch = [data_synthetic.model_contour(t)[::4] for t in truths]
out = []
for c, t, r in zip(batch, truths, fitting.fit_contours(batch), strict=True):
    root = c[0] if c[0, 0] <= c[-1, 0] else c[-1]  # the fit orders contours root -> tip
    out.append({"first": r.target_mm[0].tolist(), "start": root.tolist(),
                "converged": r.converged, "rms": r.rms_mm, "x0": [float(r.params.x0), float(t.x0)],
                "y0": [float(r.params.y0), float(t.y0)]})
print(json.dumps(out))
"""


def test_batches_are_split_over_several_devices_and_come_back_in_order():
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    proc = subprocess.run([sys.executable, "-c", _TWO_DEVICES], env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    assert len(results) == 3
    for r in results:
        assert r["converged"] and r["rms"] < 0.1, r
        # each result belongs to its own contour (root end of the same polyline) ...
        assert np.allclose(r["first"], r["start"]), r
        # ... and recovers that contour's tip position
        assert abs(r["x0"][0] - r["x0"][1]) < 0.5 and abs(r["y0"][0] - r["y0"][1]) < 0.5, r


def test_reported_target_distances_are_true_distances_near_and_far_from_the_surface():
    """The reported target -> model distance (Newton projection) converges and equals the
    Euclidean distance to the sagittal section, for points inside the tongue, next to it and
    40 mm away (a poor fit must report its real, finite error)."""
    import jax.numpy as jnp
    from skimage import measure

    from fitting._problem import _surface_distance
    from fitting._settings import PROJECTION_TOL_MM
    from jtongue.model import skeleton

    p = jtongue.ShapeParams.default()
    P = skeleton(p)
    xs, ys = np.linspace(-90, 40, 651), np.linspace(-90, 50, 701)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    F = np.asarray(jtongue.field(p, np.stack([X, Y, np.zeros_like(X)], -1)))
    sec = max(measure.find_contours(F, float(p.V0)), key=len)
    sec = np.column_stack([np.interp(sec[:, 0], np.arange(len(xs)), xs),
                           np.interp(sec[:, 1], np.arange(len(ys)), ys)])
    rng = np.random.default_rng(0)
    base = sec[rng.integers(0, len(sec), 200)]
    out = base - np.asarray(P)[:4, :2].mean(0)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    offset = rng.choice([-3.0, -1.0, 2.0, 8.0, 20.0, 40.0], len(base))
    q = base + offset[:, None] * out
    d, res = (np.asarray(a) for a in _surface_distance(P, p.rho, p.V0, jnp.asarray(q)))
    true = np.min(np.linalg.norm(q[:, None] - sec[None], axis=-1), axis=1)
    assert np.all(res < PROJECTION_TOL_MM)
    np.testing.assert_allclose(d, true, atol=0.05)  # the 0.2 mm grid's section


def test_symmetric_fit_program_computes_the_same_residuals_and_jacobian():
    """With a symmetric skeleton the fit evaluates half the primitives; its residuals and their
    Jacobian equal the full field's, and it is used only where the skeleton stays symmetric."""
    import jax
    import jax.numpy as jnp

    from fitting import _problem as _fit
    from fitting._contour import prepare_contour

    truth = jtongue.ShapeParams.default().replace(a2=0.9, l2=25.0)
    c = prepare_contour(_contour(truth, step=3) + np.random.default_rng(2).normal(0, 0.2, (1, 2)))
    init = fitting.initial_pose(c.points)
    assert _fit.is_symmetric(init)
    assert not _fit.is_symmetric(init.replace(l5=float(init.l5) + 1.0))
    assert not _fit.is_symmetric(init.replace(z0=0.5))
    sym, full = _fit._spec(DEFAULT_FREE, True), _fit._spec(DEFAULT_FREE, False)
    assert sym.symmetric and not full.symmetric
    assert not _fit._spec((*DEFAULT_FREE, "l4"), True).symmetric  # a lateral field moves
    prob = _fit._problem(c, init, sym, None, 128, _fit.padded_length(len(_fit.fit_polyline(c)[1])))
    prob = jax.tree_util.tree_map(jnp.asarray, prob)
    u = jnp.asarray(np.random.default_rng(0).normal(0, 0.3, len(DEFAULT_FREE)))
    def value_and_jacobian(spec):
        def f(u):
            return _fit._residuals(u, (spec, prob))

        return jax.jit(lambda u: (f(u), jax.jacfwd(f)(u)))(u)

    (ra, ja), (rb, jb) = value_and_jacobian(sym), value_and_jacobian(full)
    np.testing.assert_allclose(ra, rb, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ja, jb, rtol=1e-8, atol=1e-10 * float(jnp.max(jnp.abs(jb))))


def test_two_pass_nearest_segment_search_equals_the_exhaustive_one():
    """The model -> target distance searches a long target in sections, then within one: the
    same distances and feet as trying every segment, for points up to ~10 mm off a curved,
    padded line."""
    import jax
    import jax.numpy as jnp

    from jtongue.geometry import _outline

    s = np.arange(0.0, 130.0, 0.5)
    radius = 30.0 - 0.15 * s  # curvature rising towards the end, like a tip
    line = np.column_stack([radius * np.cos(s / 25.0), radius * np.sin(s / 25.0)])
    M = 512
    padded = np.concatenate([line, np.repeat(line[-1:], M - len(line), 0)])
    mask = np.arange(M - 1) < len(line) - 1
    rng = np.random.default_rng(4)
    q = line[rng.integers(0, len(line), 3000)] + rng.normal(0, 3.0, (3000, 2))
    d, foot = (np.asarray(a) for a in jax.jit(_outline.polyline_signed_distance)(
        jnp.asarray(q), jnp.asarray(padded), jnp.asarray(mask)))
    # every segment, in NumPy
    a, ab = line[:-1], np.diff(line, axis=0)
    t = np.clip(np.einsum("nsk,sk->ns", q[:, None] - a[None], ab) / (ab * ab).sum(1), 0.0, 1.0)
    d2 = ((q[:, None] - (a[None] + t[..., None] * ab[None])) ** 2).sum(-1)
    k = d2.argmin(1)
    assert np.sqrt(d2.min(1)).max() > 5.0  # the points reach well off the line
    np.testing.assert_allclose(np.abs(d), np.sqrt(d2.min(1)), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(foot, k + t[np.arange(len(q)), k], rtol=0, atol=1e-9)


def test_thick_tongues_fit_to_the_noise_from_their_own_geometry():
    """The grid-search pose assumes the default thickness (10 mm); the vowel presets are 17 mm
    thick.  The refined pose recovers the thickness, and from it most fits reach the minimum the
    true parameters reach instead of a collapsed-segment one, in far fewer steps (from the
    grid-search pose alone: 3 of 7 within 0.02 mm, median 39 steps).  The loss keeps other
    minima, so not every vowel is claimed.  Batch and single fits build the same poses."""
    from fitting._contour import prepare_contour
    from fitting._init import initial_candidates, initial_candidates_batch
    from jtongue import presets
    from jtongue.model import host_vector

    rng = np.random.default_rng(5)
    at_truth, steps, denses = 0, [], []
    for name in presets.names():
        truth = presets.load(name)
        clean = data_synthetic.model_contour(truth)[::4]
        c = clean + rng.normal(0.0, 0.3, clean.shape)
        dense = prepare_contour(c).dense
        denses.append(dense)
        geometric, refined = initial_candidates(dense)
        assert float(geometric.V0) == float(jtongue.ShapeParams.default().V0)
        t_true = float(truth.rho / truth.V0)
        assert abs(float(refined.rho / refined.V0) - t_true) < 0.25 * t_true, name  # 10 mm: 41 %
        r = fitting.fit_contour(c)
        assert r.converged, (name, r.message)
        if r.starts <= 2:  # from one of the two poses (a restart from the other one included)
            assert any(np.array_equal(host_vector(r.initial_params), host_vector(p))
                       for p in (geometric, refined))
        elif not r.tip_visible:  # tried without the tip too, and kept that fit
            assert any(np.array_equal(host_vector(r.initial_params), host_vector(p))
                       for p in initial_candidates(dense, tip=False))
        best = fitting.fit_contour(c, init=truth)
        at_truth += r.rms_mm < best.rms_mm + 0.02
        steps.append(r.steps)
    assert at_truth >= 5, at_truth
    assert np.median(steps) <= 15, steps
    for one, both in zip([initial_candidates(d) for d in denses[:3]],
                         initial_candidates_batch(denses[:3]), strict=True):
        for a, b in zip(one, both, strict=True):
            np.testing.assert_array_equal(host_vector(a), host_vector(b))


def test_noise_estimate_reads_the_measurement_noise():
    """``noise_mm`` (successive differences of the signed target residuals) recovers the
    noise added to a model contour, and a fit to the right minimum is at the noise level."""
    truth = jtongue.ShapeParams.default().replace(a2=0.9, l2=23.0)
    clean = data_synthetic.model_contour(truth)[::4]
    rng = np.random.default_rng(2)
    for sigma in (0.2, 0.5):
        r = fitting.fit_contour(clean + rng.normal(0.0, sigma, clean.shape))
        assert abs(r.noise_mm - sigma) < 0.2 * sigma, (sigma, r.noise_mm)
        assert r.rms_mm < 1.2 * r.noise_mm and r.starts == 1
    r = fitting.fit_contour(clean)
    assert r.noise_mm < 1e-3 and r.starts == 1


def test_a_fit_far_above_the_noise_is_solved_again_from_the_other_pose(monkeypatch):
    """A fit whose starting pose (the lower starting loss of the two candidates) lies in a wrong
    minimum sees its RMS far above its own noise estimate, solves again from the other pose and
    returns the better fit, single and in a batch alike.

    The candidates are set here: the initial poses of :mod:`fitting._init` no longer start
    these fits in a wrong minimum.  The wrong minimum is that of a thick blob with a collapsed
    root segment (where the poses of earlier versions led on contours without the tip); the
    other pose is the contour's own pose moved 8 mm, a higher starting loss than the wrong
    minimum's, from which the fit reaches the noise."""
    from fitting import _policy

    truth = data_synthetic.random_params(145)
    c = data_synthetic.model_contour(truth)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
    c = c[s <= s[-1] - 15.0][::4]  # no tip
    c = c + np.random.default_rng(0).normal(0.0, 0.3, c.shape)
    blob = truth.replace(x0=-40.0, y0=-8.0, l1=13.0, l2=24.0, l3=4.0, a1=-0.3, a2=1.1,
                         a3=3.0, V0=0.05)
    wrong = fitting.fit_contour(c, init=blob)
    assert wrong.rms_mm > 1.8 * wrong.noise_mm  # a wrong minimum, well above the noise
    pose = fitting.initial_pose(c)
    far = pose.replace(x0=pose.x0 + 8.0)
    other = fitting.fit_contour(c, init=far)
    assert other.rms_mm < 1.2 * other.noise_mm
    # the one place both paths take their candidate poses from
    monkeypatch.setattr(_policy, "initial_candidates_batch",
                        lambda denses, **_: [(far, wrong.params)] * len(denses))
    r = fitting.fit_contour(c)
    assert r.starts == 2 and r.converged
    assert r.rms_mm == pytest.approx(other.rms_mm, rel=1e-9)
    assert r.initial_params.x0 == pytest.approx(far.x0)
    batch = fitting.fit_contours([c, c + [1.0, 0.0]])
    assert [b.starts for b in batch] == [2, 2]
    assert batch[0].rms_mm == pytest.approx(r.rms_mm, rel=1e-6)


def test_restarts_are_the_exception():
    """Frames of the vowel sequence: every fit ends near its noise, nearly all from the first
    pose (once 2.03 mm at a noise of 0.39 mm, before the restarts)."""
    contours, _ = data_synthetic.vowel_sequence(64)
    batch = fitting.fit_contours(contours[30:46])
    for b in batch:
        assert b.converged and b.rms_mm < 1.9 * b.noise_mm, (b.rms_mm, b.noise_mm)
    assert sum(b.starts == 1 for b in batch) >= 12


def test_a_batch_with_slow_and_fast_fits_gives_each_its_own_result():
    """The batch's lanes take the next contour as soon as their fit ends: every contour still
    gets the result of its own solve (frame 14 takes about 40 steps, its neighbours 6 to 11;
    mixed with shifted copies of the first frame, 20 contours run in one queue)."""
    contours, _ = data_synthetic.vowel_sequence(64)
    batch = contours[8:20] + [contours[0] + [dx, 0.0] for dx in np.linspace(-2, 2, 8)]
    results = fitting.fit_contours(batch)
    steps = [r.steps for r in results]
    assert max(steps) > 4 * min(steps)  # slow and fast fits are really there
    for c, b in zip(batch, results, strict=True):
        s = fitting.fit_contour(c)
        assert b.steps == s.steps and b.converged == s.converged and b.starts == s.starts
        assert b.rms_mm == pytest.approx(s.rms_mm, rel=1e-9, abs=1e-12)
        np.testing.assert_allclose(b.params.as_vector(), s.params.as_vector(), rtol=1e-9,
                                   atol=1e-9)
        for k, v in s.std.items():
            assert b.std[k] == pytest.approx(v, rel=1e-6)
        np.testing.assert_allclose(b.model_contour_mm, s.model_contour_mm, atol=1e-9)


_WITHOUT_X64 = """
import json, sys
import numpy as np
import jax, jtongue, fitting
from jtongue.model import host_vector
c = np.loadtxt(sys.argv[1], delimiter=",")
one = fitting.fit_contour(c)
x64_after_one = bool(jax.config.jax_enable_x64)
both = fitting.fit_contours([c, c + [1.0, 0.0]])
pose = fitting.initial_pose(c)
print(json.dumps({"x64": [x64_after_one, bool(jax.config.jax_enable_x64)],
                  "one": host_vector(one.params).tolist(), "steps": one.steps,
                  "both": [host_vector(r.params).tolist() for r in both],
                  "pose": host_vector(pose).tolist()}))
"""


def test_fits_run_in_float64_without_switching_the_process(tmp_path):
    """A process that imports jtongue and fitting without ``jtongue.configure()`` keeps its
    float32 default (``jax_enable_x64`` stays False) and gets the fits of a float64 process."""
    import json
    import subprocess
    import sys

    from jtongue.model import host_vector

    truth = jtongue.ShapeParams.default().replace(a2=0.9, l2=23.0)
    c = _contour(truth) + np.random.default_rng(1).normal(0.0, 0.3, (1, 2))
    path = tmp_path / "c.csv"
    np.savetxt(path, c, delimiter=",", fmt="%.17g")
    c = np.loadtxt(path, delimiter=",")
    proc = subprocess.run([sys.executable, "-c", _WITHOUT_X64, str(path)], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["x64"] == [False, False]
    one = fitting.fit_contour(c)  # this process runs in float64 (tests' conftest)
    assert got["steps"] == one.steps
    np.testing.assert_allclose(got["one"], host_vector(one.params), rtol=1e-12, atol=0)
    for g, r in zip(got["both"], fitting.fit_contours([c, c + [1.0, 0.0]]), strict=True):
        np.testing.assert_allclose(g, host_vector(r.params), rtol=1e-12, atol=0)
    np.testing.assert_allclose(got["pose"], host_vector(fitting.initial_pose(c)), rtol=1e-12,
                               atol=0)


def test_the_stage_rule_picks_restarts_and_tip_retries():
    """The policy's rule (fitting._policy) on made-up results: a bad first fit is restarted
    from the other pose; with tip="auto" a sparse contour read as reaching the tip is also
    tried without it, beside the restart in a batch and after it for one contour; a retry
    the restart made unnecessary is dropped; the retry's result is read again as the contour
    reads (HELD) and kept only when it is clearly better."""
    from fitting._contour import prepare_contour
    from fitting._policy import STAGES, Stage, Track
    from fitting._problem import tip_is_visible
    from fitting._settings import SPARSE_SPACING_MM

    truth = jtongue.ShapeParams.default()
    sparse = prepare_contour(_contour(truth, step=12))
    assert sparse.arc_length / (len(sparse.points) - 1) > SPARSE_SPACING_MM
    assert tip_is_visible(sparse)
    a, b = truth, truth.replace(x0=float(truth.x0) + 5.0)

    def result(rms, converged=True, start=a, noise=0.1):
        return fitting.FitResult(
            params=start, rms_mm=rms, max_mm=rms, target_to_model_mm=np.zeros(0),
            model_to_target_mm=np.zeros(0), converged=converged, result=0, message="",
            steps=1, seconds=0.0, free=DEFAULT_FREE, singular_values=np.zeros(0), std={},
            model_contour_mm=np.zeros((0, 2)), initial_params=start, noise_mm=noise)

    assert [st for st in Stage] == sorted(STAGES)
    for together in (True, False):
        t = Track(sparse, "auto", None)
        t.candidates = [(b, a), (b, a)]
        pose, alt = t.start(Stage.FIRST)
        assert pose is a and alt is b and t.mode(Stage.FIRST) == "visible"
        assert t.mode(Stage.RETRY) == "missing"
        t.record(Stage.FIRST, result(1.0, start=a))
        nxt = t.next({Stage.FIRST}, together)
        # a sparse contour read as reaching the tip always wants the retry
        assert nxt == ([Stage.RESTART, Stage.RETRY] if together else [Stage.RESTART])
        pose, alt = t.start(Stage.RESTART)
        assert pose is b and alt is None
        t.record(Stage.RESTART, result(0.1, start=b))
        assert t.results[0].rms_mm == 0.1 and t.results[0].starts == 2
        if together:
            t.record(Stage.RETRY, result(0.5, start=a))
            assert t.next({Stage.RESTART, Stage.RETRY}, together) == [Stage.RETRY_RESTART]
        else:
            assert t.next({Stage.RESTART}, together) == [Stage.RETRY]
            t.record(Stage.RETRY, result(0.5, start=a))
            assert t.next({Stage.RETRY}, together) == [Stage.RETRY_RESTART]
        t.record(Stage.RETRY_RESTART, result(0.06, start=b))
        assert t.next({Stage.RETRY_RESTART}, together) == [Stage.HELD]
        pose, alt = t.start(Stage.HELD)
        assert pose is t.results[1].params and alt is None
        t.record(Stage.HELD, result(0.09))
        final = t.result()  # 0.06 * 1.25 < 0.09: the other tip hypothesis is kept
        assert final.rms_mm == 0.06 and final.starts == 5
    # the fixed tip hypothesis: no retry; a converged fit at the noise: no restart either
    t = Track(sparse, "visible", None)
    t.candidates[0] = (b, a)
    t.record(Stage.FIRST, result(0.1, noise=0.1))
    assert t.next({Stage.FIRST}, True) == []
    # with init given there is one pose and no restart
    t = Track(sparse, "missing", a)
    pose, alt = t.start(Stage.FIRST)
    assert pose is a and alt is None
    t.record(Stage.FIRST, result(1.0, converged=False))
    assert t.next({Stage.FIRST}, True) == []
