"""Acoustic inversion: formants of known shapes of the speaker back to the shapes."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from fitting import fit_formants
from jtongue import InputError, presets
from jtongue.speaker._variables import u_from_pose


@pytest.fixture(scope="module")
def known():
    """A shape of the speaker near its EH pose (tip 1.5 mm higher, dorsum bent), and its
    formants computed through the same chain."""
    from fitting._formants import _problem

    sp = presets.speaker()
    from jtongue import acoustics as ac

    prob = _problem(sp, sp.palate, ac.Lips(), 3)
    u = u_from_pose(sp.pose("EH"))
    u_true = u.copy()
    u_true[1] += 0.15
    u_true[3] += 0.3
    f = np.asarray(prob.formants(jnp.asarray(u_true[:8]), jnp.asarray(u_true[8])))
    widths = np.asarray(prob.widths(jnp.asarray(u_true[:8]), jnp.asarray(u_true[8])))
    return sp, f, widths


@pytest.fixture(scope="module")
def fit(known):
    """Regularised toward the speaker's vowels: identifiable near them."""
    sp, f, _ = known
    return fit_formants(f, speaker=sp, starts=2, references=list(presets.VOWELS))


@pytest.fixture(scope="module")
def fit_all_poses(known):
    """Regularised toward every pose, consonants included."""
    sp, f, _ = known
    return fit_formants(f, speaker=sp, starts=2)


def test_recovered_formants_within_2_percent(fit):
    assert np.all(np.abs(fit.rel_error) <= 0.02), fit.rel_error
    assert fit.converged and fit.reference == "EH"


def test_recovered_tongue_within_2_mm_of_the_known_one(fit, known):
    _, _, widths = known
    rms = float(np.sqrt(np.mean((fit.widths_mm - widths) ** 2)))
    assert rms <= 2.0, rms


def test_laplace_std_is_reported_for_every_pose_variable(fit):
    assert set(fit.std) == {"x0", "y0", "a1", "a2", "a3", "stretch1", "stretch2", "stretch3"}
    assert all(np.isfinite(v) and v > 0 for v in fit.std.values())


def test_bad_targets_are_input_errors():
    with pytest.raises(InputError, match="increasing"):
        fit_formants([1500.0, 500.0, 2500.0])
    with pytest.raises(InputError, match="at least 3"):
        fit_formants([500.0, 1500.0])


def test_formants_do_not_determine_the_tongue_two_distinct_solutions(fit, fit_all_poses, known):
    """With the consonant poses as references the same formants (within 2 %) come from a
    tongue far from the known one: F1-F3 alone do not identify the shape."""
    _, _, widths = known
    assert np.all(np.abs(fit_all_poses.rel_error) <= 0.02), fit_all_poses.rel_error
    apart = float(np.sqrt(np.mean((fit_all_poses.widths_mm - fit.widths_mm) ** 2)))
    assert fit_all_poses.reference != "EH" and apart > 2.0, (fit_all_poses.reference, apart)


def test_a_track_is_solved_frame_by_frame(known):
    sp, f, _ = known
    track = fit_formants(np.stack([f, f * 1.01]), speaker=sp, starts=1,
                         references=list(presets.VOWELS))
    assert len(track) == 2
    assert all(np.all(np.abs(r.rel_error) <= 0.02) for r in track)
