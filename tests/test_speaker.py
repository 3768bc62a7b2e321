"""One speaker, one tongue: joint fits of a real speaker's contours (Maeda's X-ray model), the
Speaker document, constrictions at places of the speaker's palate."""

import math
import warnings

import jax.numpy as jnp
import numpy as np
import pytest

from data_synthetic import maeda
from fitting._speaker import fit_speaker, two_sided
from fitting._structured import BlockNormal, block_covariance, schur_solve
from jtongue import InputError, Palate, mesh_volume
from jtongue.geometry import dorsal_outline
from jtongue.speaker import (
    CONSONANT_PLACES,
    Pose,
    Speaker,
    plausibility_violations,
    solve_constriction,
)
from jtongue.speaker._constriction import midsagittal_excess

#: Four shapes of the real speaker (one compiled joint program serves every test here).
SHAPES = ("neutral", "shape_03", "shape_05", "shape_28")


@pytest.fixture(scope="module")
def palate():
    return Palate.from_contour(maeda.wall())


@pytest.fixture(scope="module")
def fit(palate):
    contours = maeda.contours()
    return fit_speaker({n: contours[n] for n in SHAPES}, palate=palate, name="maeda")


def test_joint_fit_is_close_and_one_plausible_tongue(fit, palate):
    assert fit.converged, fit.message
    rms = np.array(list(fit.rms_mm.values()))
    assert np.median(rms) <= 0.6 and rms.max() <= 1.5, fit.rms_mm
    assert all(v == [] for v in fit.violations.values()), fit.violations
    assert fit.volume_spread <= 0.02
    contours = maeda.contours()
    for name in SHAPES:
        params = fit.speaker.params(name)
        # the reported figures are those of the model's own section
        assert two_sided(params, contours[name])[0] == pytest.approx(fit.rms_mm[name])
        assert plausibility_violations(params, rest_lengths=fit.speaker.anatomy.rest_lengths) == []
        section = dorsal_outline(params)
        assert midsagittal_excess(palate, section).max() <= 0.3
        # one thickness, one set of rest lengths: every shape is the speaker's anatomy
        assert float(params.rho) / float(params.V0) == pytest.approx(
            fit.speaker.anatomy.thickness_mm)
    assert fit.speaker.volume_mm3 == pytest.approx(np.mean(list(fit.volumes_mm3.values())))
    for k in ("thickness", "rest_l1", "rest_l2", "rest_l3"):
        assert math.isfinite(fit.shared_std[k]) and fit.shared_std[k] > 0
    for stds in fit.pose_std.values():
        assert all(math.isfinite(v) and v >= 0 for v in stds.values())


def test_speaker_document_round_trip(fit, tmp_path):
    path = tmp_path / "speaker.json"
    fit.speaker.save(path)
    back = Speaker.load(path)
    assert back.names == fit.speaker.names
    assert back.palate.kind == "outline"
    for name in SHAPES:
        a, b = fit.speaker.params(name).to_dict(), back.params(name).to_dict()
        assert all(a[k] == pytest.approx(b[k], abs=1e-12) for k in a)
    assert back.volume_mm3 == fit.speaker.volume_mm3
    doc = fit.speaker.to_dict()
    doc["version"] = 99
    with pytest.raises(InputError, match="unknown jtongue.Speaker version 99"):
        Speaker.from_json(doc)
    with pytest.raises(InputError, match="not a jtongue.Speaker"):
        Speaker.from_json({"format": "something else"})
    with pytest.raises(InputError, match="has no pose 'AA'"):
        fit.speaker.params("AA")


def _dorsum_x(params):
    outline = dorsal_outline(params)
    return float(outline[np.argmax(outline[:, 1]), 0])


def test_constriction_contacts_the_place_and_follows_the_vowel(fit, palate):
    speaker = fit.speaker
    by_front = sorted(SHAPES, key=lambda n: _dorsum_x(speaker.params(n)))
    back, front = by_front[0], by_front[-1]
    results = {ctx: solve_constriction(speaker, "velar", ctx) for ctx in (front, back)}
    for r in results.values():
        assert r.converged, r.message
        assert abs(r.achieved_gap_mm) <= 0.3
        assert r.max_penetration_mm <= 0.3
        assert r.volume_mm3 == pytest.approx(speaker.volume_mm3, rel=0.01)
        assert plausibility_violations(r.params) == []
    # Öhman: the velar closure after a fronted body is further forward than after a retracted one
    assert results[front].contact_mm[0] > results[back].contact_mm[0] + 1.0
    # a fricative leaves its channel
    s = solve_constriction(speaker, "alveolar", front, gap_mm=1.0)
    assert s.achieved_gap_mm == pytest.approx(1.0, abs=0.3)
    assert s.max_penetration_mm <= 0.3
    assert CONSONANT_PLACES["S"] == ("alveolar", 1.0) and CONSONANT_PLACES["K"][0] == "velar"
    with pytest.raises(InputError, match="unknown place"):
        solve_constriction(speaker, "glottal", front)


def test_bad_speaker_input(palate):
    contours = maeda.contours()
    a, b = contours["neutral"], contours["shape_03"]
    with pytest.raises(InputError, match="given twice"):
        fit_speaker([("a", a), ("a", b)])
    with pytest.raises(InputError, match="very different scale"):
        fit_speaker({"mm": a, "cm": b / 10.0})
    with pytest.raises(InputError, match="below the tongue"):
        fit_speaker({"a": a, "b": b}, palate=Palate.from_contour(maeda.wall() - [0.0, 25.0]))
    with pytest.raises(InputError, match="no contours"):
        fit_speaker({})


def test_single_contour_is_fitted_with_a_warning(palate):
    with pytest.warns(UserWarning, match="says nothing about the speaker's anatomy"):
        one = fit_speaker({"neutral": maeda.contours()["neutral"]}, palate=palate)
    # one shape leaves the anatomy to the priors (the joint solve need not meet its step
    # tolerance there); the contour itself is fitted, and the volume is the mesh's
    assert one.rms_mm["neutral"] <= 1.0
    assert np.all(np.isfinite(one.speaker.params("neutral").as_vector()))
    assert mesh_volume(one.speaker.params("neutral")) == pytest.approx(one.speaker.volume_mm3,
                                                                        rel=0.01)


def test_schur_solve_is_the_damped_normal_solve():
    rng = np.random.default_rng(0)
    K, n, p, q = 5, 30, 4, 3
    J = rng.normal(size=(K, n, p))
    S = rng.normal(size=(K, n, q))
    r = rng.normal(size=(K, n))
    N = BlockNormal(A=jnp.einsum("kni,knj->kij", J, J), B=jnp.einsum("kni,knj->kij", J, S),
                    C=jnp.einsum("kni,knj->ij", S, S), g_local=jnp.einsum("kni,kn->ki", J, r),
                    g_shared=jnp.einsum("kni,kn->i", S, r))
    dense = np.zeros((K * n, K * p + q))
    for k in range(K):
        dense[k * n:(k + 1) * n, k * p:(k + 1) * p] = J[k]
        dense[k * n:(k + 1) * n, K * p:] = S[k]
    lam = 0.3
    H = dense.T @ dense
    x = np.linalg.solve(H + lam * np.eye(K * p + q), dense.T @ r.ravel())
    dv, dU = schur_solve(N, lam)
    np.testing.assert_allclose(np.asarray(dU).ravel(), x[:K * p], rtol=1e-10)
    np.testing.assert_allclose(np.asarray(dv), x[K * p:], rtol=1e-10)
    var_s, var_l = block_covariance(N)
    inv = np.linalg.inv(H)
    np.testing.assert_allclose(np.asarray(var_s), np.diag(inv)[K * p:], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(var_l).ravel(), np.diag(inv)[:K * p], rtol=1e-6)


def test_plausibility_violations_name_what_is_wrong():
    from jtongue import ShapeParams

    assert plausibility_violations(ShapeParams.default()) == []
    short = ShapeParams.default().replace(l2=3.0)
    assert any("l2 = 3.00 mm is shorter" in v for v in plausibility_violations(short))
    folded = ShapeParams.default().replace(a2=math.radians(150.0))
    assert any("a2" in v and "folded" in v for v in plausibility_violations(folded))
    with pytest.raises(InputError, match="Pose.tip"):
        Pose([0.0], [0.0, 0.0, 0.0])
    warnings.simplefilter("default")


def test_presets_are_one_speaker():
    from jtongue import presets

    sp = presets.speaker()
    assert set(presets.VOWELS) <= set(sp.names) and "rest" in sp.names
    thickness = {float(sp.params(n).rho) / float(sp.params(n).V0) for n in sp.names}
    assert len(thickness) == 1  # one anatomy
    assert "K" in presets.consonants() and presets.names() == list(presets.VOWELS)
    k = presets.load("K")
    assert plausibility_violations(k, rest_lengths=sp.anatomy.rest_lengths) == []
    assert presets.info("S")["place"] == "alveolar"
    assert presets.load("IY").to_dict() == presets.load("i").to_dict()
