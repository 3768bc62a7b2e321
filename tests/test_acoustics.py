"""Acoustics: the tube against maedeep's committed numbers, the area function, the whole chain.

The reference numbers (``data_synthetic/maeda/acoustics.json`` and the held-out
``acoustics_heldout.json``) were written by
``tools/extract_maeda_acoustics.py`` with maedeep 0.1.3; the tests never need maedeep.
"""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from data_synthetic import maeda
from jtongue import InputError, Palate, ShapeParams, acoustics as ac, presets

#: Below this smallest area (mm^2) the tract is nearly closed: its F1 is low and maedeep's
#: ESPRIT (its formants) misplaces it there (see docs/acoustics.md).
NEAR_CLOSURE_MM2 = 5.0


@pytest.fixture(scope="module")
def refs():
    doc = json.loads((maeda.maeda_dir() / "acoustics.json").read_text())
    cases = doc["random"] + [c for c in doc["shapes"].values()
                             if min(c["formants_hz"][:3]) > 0]
    return doc, cases


@pytest.fixture(scope="module")
def heldout():
    """The held-out set (another seed, 532 vectors): nothing in the tube was tuned on it."""
    doc = json.loads((maeda.maeda_dir() / "acoustics_heldout.json").read_text())
    cases = doc["random"]
    A = np.array([c["area_mm2"] for c in cases])
    L = np.repeat(np.array([[c["section_mm"]] for c in cases]), A.shape[1], axis=1)
    return A, L, np.array([c["formants_hz"] for c in cases])


@pytest.fixture(scope="module")
def both(refs, heldout):
    """The tube's resonances of the committed cases and the held-out set, in one call."""
    _, cases = refs
    A = np.array([c["area_mm2"] for c in cases])
    L = np.array([c["length_mm"] for c in cases])
    ref = np.array([c["formants_hz"] for c in cases])
    AA, LL = np.concatenate([A, heldout[0]]), np.concatenate([L, heldout[1]])
    F, B = (np.asarray(v) for v in ac.tube_resonances(AA, LL, 4))
    return len(A), AA, LL, F, B, np.concatenate([ref, heldout[2]])


@pytest.fixture(scope="module")
def tube(both):
    n, A, L, F, B, ref = both
    return A[:n], L[:n], F[:n], B[:n], ref[:n]


def test_tube_formants_match_maedeep_within_2_percent(tube):
    A, _, F, _, ref = tube
    err = np.abs(F[:, :3] / ref[:, :3] - 1)
    open_ = A.min(1) >= NEAR_CLOSURE_MM2
    assert open_.sum() >= 75
    assert err[open_].max() <= 0.02, err[open_].max()
    assert np.median(err) <= 1e-4
    # nearly closed tracts too, but for the few where maedeep's F1 is below ~150 Hz
    assert (err.max(1) <= 0.02).mean() >= 0.95


def test_held_out_formants_match_maedeep(both):
    """532 vectors of another seed: F1-F3 within 2 % wherever maedeep's F1 is at least 200 Hz
    (hidden poles included: those that make no peak of ``|H|``); below, maedeep's ESPRIT on its
    50 Hz grid (a 10 ms impulse response) misplaces or splits F1 (docs/acoustics.md)."""
    n, _, _, F, _, ref = both
    F, ref = F[n:], ref[n:]
    err = np.abs(F[:, :3] / ref[:, :3] - 1)
    high = ref[:, 0] >= 200
    assert high.sum() >= 450
    assert err[high].max() <= 0.01, err[high].max()
    assert np.median(err) <= 1e-4
    assert (err.max(1) <= 0.02).mean() >= 0.95


def test_bandwidths_are_positive_and_narrower_than_the_formant_spacing(tube):
    _, _, F, B, _ = tube
    ok = np.isfinite(F).all(1)  # four peaks below 5 kHz
    assert ok.mean() > 0.9 and np.isfinite(B[ok]).all()
    assert np.all(B[ok] > 0) and np.all(B[ok, :3] < np.diff(F[ok], axis=1))


def test_transfer_function_is_maedeeps(refs):
    doc, cases = refs
    f = np.arange(0.0, 5000.0 + 1, doc["tf_freq_hz"]["step"])[1:]
    for c in cases[:: 8]:
        H = np.abs(np.asarray(ac.transfer_function(c["area_mm2"], c["length_mm"], f)))
        np.testing.assert_allclose(H, np.asarray(c["tf_abs"])[1:], rtol=1e-4)


def test_area_construction_reproduces_maedeeps_area_functions(refs):
    doc, _ = refs
    for name, c in doc["shapes"].items():
        inner, outer = np.array(c["interior_mm"]), np.array(c["exterior_mm"])
        h = outer[27, 1] - inner[27, 1]
        s = doc["size_correction"]
        lips = ac.Lips(h, 4 * c["lip_area_mm2"] / s ** 2 / np.pi / h, inner[28, 0] - inner[27, 0])
        af = ac.lines_area_function(inner[2:27], outer[2:27], lips,
                                    ac.Larynx(inner[0], outer[0]), s)
        ref = np.asarray(c["area_mm2"])
        keep = ref > 1.0  # the committed points carry 4 decimals: tiny areas are coarse
        np.testing.assert_allclose(np.asarray(af.area_mm2)[keep], ref[keep], rtol=2e-4,
                                   err_msg=name)
        np.testing.assert_allclose(np.asarray(af.length_mm), c["length_mm"], rtol=1e-4)


def test_uniform_tube_resonates_at_odd_quarter_wavelengths():
    length = 170.0
    F = np.asarray(ac.tube_formants(np.full(40, 300.0), np.full(40, length / 40), 4,
                                    constants=ac.LOSSLESS))
    c = ac.LOSSLESS.c
    expected = (2 * np.arange(1, 5) - 1) * c / (4 * length * 1e-3)
    np.testing.assert_allclose(F, expected, rtol=2e-3)
    # the lossy tube with lip radiation: the end correction (0.85 r) lowers every formant, the
    # yielding wall raises F1
    Fl = np.asarray(ac.tube_formants(np.full(40, 300.0), np.full(40, length / 40), 4))
    r = np.sqrt(300.0 / np.pi)
    corrected = (2 * np.arange(1, 5) - 1) * c / (4 * (length + 0.85 * r) * 1e-3)
    np.testing.assert_allclose(Fl[1:], corrected[1:], rtol=0.02)
    assert Fl[0] > corrected[0]


def test_vmapped_equals_one_by_one_and_gradients_are_finite(tube):
    A, L, F, _, _ = tube
    for k in (0, 7):
        np.testing.assert_allclose(np.asarray(ac.tube_formants(A[k], L[k])), F[k], rtol=1e-9)
    g = jax.grad(lambda a: jnp.sum(ac.tube_formants(a, jnp.asarray(L[0]), 3)))(jnp.asarray(A[0]))
    assert np.all(np.isfinite(np.asarray(g))) and np.any(np.asarray(g) != 0)


def test_bad_tubes_are_input_errors():
    with pytest.raises(InputError, match="same shape"):
        ac.tube_formants(np.ones(4), np.ones(5))
    with pytest.raises(InputError, match="area_mm2"):
        ac.tube_formants(np.array([1.0, 0.0, 1.0]), np.ones(3))
    with pytest.raises(InputError, match="positive number of formants"):
        ac.tube_formants(np.ones(3), np.ones(3), 0)


@pytest.fixture(scope="module")
def preset_formants():
    tract = ac.tract()
    out = {}
    for name in presets.names():
        af = ac.area_function(presets.load(name), tract_=tract)
        out[name] = np.asarray(ac.tube_formants(af.area_mm2, af.length_mm))
    return out


def test_vowel_presets_order_like_vowels(preset_formants):
    F = preset_formants
    # high front /i/: lowest F1 and highest F2; low /a/ (AA): high F1, low F2
    assert F["IY"][0] < F["AA"][0] and F["IY"][0] < F["AE"][0]
    assert F["IY"][1] > F["AA"][1] and F["IY"][1] > F["UW"][1]
    assert F["AA"][0] > F["IH"][0]


def test_area_function_differentiates_through_the_tongue():
    p = presets.load("EH")
    tract = ac.tract()

    def f1(params: ShapeParams):
        af = ac.area_function(params, tract_=tract)
        return ac.tube_formants(af.area_mm2, af.length_mm, 2)[0]

    g = jax.grad(f1)(p)
    leaves = np.array([float(v) for v in jax.tree_util.tree_leaves(g)])
    assert np.all(np.isfinite(leaves)) and np.abs(leaves).max() > 0


def test_speaker_palate_with_pharyngeal_wall_is_used():
    wall = ac.tract_wall(Palate.from_contour(maeda.wall()))
    assert wall[0, 1] < -40  # Maeda's traced wall reaches down the pharynx: no default added
    default = ac.tract_wall()
    assert default[0, 0] == pytest.approx(-75.0)


def test_whole_chain_on_fitted_maeda_tongues_matches_maedeep_within_5_percent(refs):
    """jtongue fitted to each Maeda contour (``data_synthetic/maeda/fitted.json``, written by
    ``tools/fit_maeda_shapes.py``), Maeda's wall as the palate, Maeda's lips and larynx: the
    formants of jtongue's area function against maedeep's for the same vector."""
    doc, _ = refs
    fits = json.loads((maeda.maeda_dir() / "fitted.json").read_text())["shapes"]
    palate = Palate.from_contour(maeda.wall())
    tract = ac.tract(palate)
    contours = maeda.contours()
    s = doc["size_correction"]
    errors = {}
    for name, c in doc["shapes"].items():
        if min(c["area_mm2"]) < NEAR_CLOSURE_MM2:
            continue  # maedeep's own formants there are ESPRIT's, apart from |H|'s peaks
        inner, outer = np.array(c["interior_mm"]), np.array(c["exterior_mm"])
        h = outer[27, 1] - inner[27, 1]
        lips = ac.Lips(h, 4 * c["lip_area_mm2"] / s ** 2 / np.pi / h, inner[28, 0] - inner[27, 0])
        # the grid lines below the contour's first point (epiglottis, vallecula) are not in
        # the fitted contour: their widths are Maeda's
        widths = np.linalg.norm(outer[2:27] - inner[2:27], axis=1)
        first = int(np.argmin(np.linalg.norm(inner[2:27] - contours[name][0], axis=1)))
        fixed = np.full(len(widths), np.nan)
        fixed[:first] = widths[:first]
        af = ac.area_function(ShapeParams.from_dict(fits[name]["params"]), palate, lips=lips,
                              larynx=ac.Larynx(inner[0], outer[0]), scale=s, tract_=tract,
                              fixed_gaps_mm=fixed)
        F = np.asarray(ac.tube_formants(af.area_mm2, af.length_mm, 3))
        errors[name] = np.abs(F / np.asarray(c["formants_hz"][:3]) - 1).max()
    assert len(errors) >= 35
    worst = max(errors, key=errors.get)
    assert errors[worst] <= 0.05, (worst, errors[worst])
    assert np.median(list(errors.values())) <= 0.01


def test_synthesized_vowel_has_its_formants_in_the_spectrum(tube):
    A, L, F, _, _ = tube
    k = 0
    y = ac.synthesize(A[k], L[k], duration_s=0.4, f0_hz=100.0)
    assert y.dtype == np.float32 and len(y) == 6400 and np.abs(y).max() == pytest.approx(0.9)
    spec = np.abs(np.fft.rfft(y * np.hanning(len(y))))
    freq = np.fft.rfftfreq(len(y), 1 / 16000)

    def band(lo, hi):
        return spec[(freq >= lo) & (freq < hi)].max()

    f1, f2 = F[k, 0], F[k, 1]
    mid = 0.5 * (f1 + f2)
    assert band(f1 - 60, f1 + 60) > 3 * band(mid - 60, mid + 60)
    assert band(f2 - 60, f2 + 60) > 3 * band(mid - 60, mid + 60)


def test_time_varying_synthesis_follows_the_frames(tube):
    A, L, _, _, _ = tube
    frames_a = np.stack([A[0]] * 5 + [A[1]] * 5)
    frames_l = np.stack([L[0]] * 5 + [L[1]] * 5)
    y = ac.synthesize_frames(frames_a, frames_l, 25.0, voiced=[1] * 8 + [0] * 2)
    assert len(y) == 6400 and np.all(np.isfinite(y))
    assert np.abs(y[-400:]).max() < 0.05 * np.abs(y).max()  # the muted last frames


def test_lpc_tracker_finds_the_formants_of_a_synthesized_vowel(tube):
    from jtongue.cli._acoustics import track_formants

    A, L, F, _, _ = tube
    k = 1
    y = ac.synthesize(A[k], L[k], duration_s=0.4, f0_hz=110.0)
    times, tracked = track_formants(y, 16000)
    mid = tracked[len(times) // 4: 3 * len(times) // 4]
    assert np.all(np.isfinite(mid))
    np.testing.assert_allclose(np.median(mid, axis=0), F[k, :3], rtol=0.06)


def test_tract_voice_of_an_animation_is_a_wav_of_its_length():
    import io
    from types import SimpleNamespace

    from scipy.io import wavfile

    from jtongue.cli._acoustics import tract_voice_wav
    from jtongue.coarticulation import AUS

    frames = ["IY", "IY", "AA", "AA", "UW", "UW"]
    aus = np.zeros((len(frames), len(AUS)))
    aus[:, AUS.index(25)] = 0.8
    aus[-1] = 0.0  # a pause: silent
    anim = SimpleNamespace(params=np.stack([presets.load(n).as_vector() for n in frames]),
                           au_matrix=aus, fps=30.0, palate=Palate.default())
    rate, y = wavfile.read(io.BytesIO(tract_voice_wav(anim)))
    assert rate == 16000 and y.dtype == np.int16 and len(y) == 3200
    assert np.abs(y[:2000]).max() > 10000
