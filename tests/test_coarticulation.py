"""Coarticulation: tongue targets, look-ahead and Cohen-Massaro tracks (paper §4.1, §6, §7)."""

from __future__ import annotations

import json

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from jtongue import ShapeParams, field, presets
from jtongue.coarticulation import (
    AU_INDEX,
    AUS,
    IDX,
    CoarticulationConfig,
    TongueTargets,
    Tracks,
    au_dict,
    au_row,
    coarticulate,
    cohen_massaro_plan,
    contact_point,
    default_targets,
    frame_times,
    from_pose_form,
    lip_clusters,
    lookahead_plan,
    measures,
    to_pose_form,
    vowel_coordinates,
)
from jtongue.speech import INVENTORY, Timeline, from_text

A = AU_INDEX


def timeline(spec: str) -> Timeline:
    """``"PAU:0.3 P:0.08 AA1:0.15"`` -> a timeline of those labels and durations (s)."""
    return Timeline.from_durations([(s.split(":")[0], float(s.split(":")[1]))
                                    for s in spec.split()])


def gesture(plan, phoneme, nth=0):
    return [g for g in plan.gestures if g.phoneme == phoneme][nth]


@pytest.fixture(scope="module")
def targets():
    return default_targets()


# ---------------------------------------------------------------------- tongue targets
def test_preset_vowels_are_the_targets_when_compression_is_off():
    cfg = CoarticulationConfig(compression_strength=0.0)
    tt = TongueTargets(config=cfg)
    for name in presets.names():
        np.testing.assert_allclose(tt.vowel(name), np.asarray(presets.load(name).as_vector()),
                                   atol=1e-9)


def test_vowel_space_follows_whatever_presets_it_is_given():
    shifted = {n: presets.load(n).replace(x0=float(presets.load(n).x0) + 3.0)
               for n in presets.names()}
    base = TongueTargets(config=CoarticulationConfig(compression_strength=0.0))
    moved = TongueTargets(config=CoarticulationConfig(compression_strength=0.0),
                          vowels=shifted)
    for vowel in ("AY", "OW", "AX", "ER", "AO"):
        diff = moved.vowel(vowel) - base.vowel(vowel)
        assert diff[IDX["x0"]] == pytest.approx(3.0)
        assert np.abs(np.delete(diff, IDX["x0"])).max() < 1e-9


def test_vowel_between_two_anchors_on_the_chart_is_their_linear_blend(targets):
    # /e/ (height 2/3, front) lies halfway between /i/ (1) and /ɛ/ (1/3) on the front edge.
    e = targets.vowel_shape(2 / 3, 0.0)
    iy = targets.vowel_shape(*vowel_coordinates("IY"))
    eh = targets.vowel_shape(*vowel_coordinates("EH"))
    np.testing.assert_allclose(e, 0.5 * (iy + eh), atol=1e-9)


def test_bilabials_labiodentals_and_h_carry_no_tongue_target(targets):
    for ph in ("P", "B", "M", "F", "V", "HH"):
        assert targets.target(ph) is None
    assert all(targets.target(ph) is not None for ph in ("T", "K", "S", "IY", "AY"))


@pytest.mark.parametrize("phoneme", ["T", "TH", "SH", "Y", "K", "R", "L"])
def test_consonant_surface_reaches_its_contact_site(targets, phoneme):
    """The iso-surface f = V0 crosses the contact normal at the site plus the manner depth."""
    for context in (None, "IY", "AA"):
        v = targets.target(phoneme, context=None if context is None else targets.target(context))
        point, n = contact_point(targets.site(phoneme), targets.palate)
        depth = targets.config.contact_depth_mm[INVENTORY[phoneme].manner]
        aim = point + depth * n
        p = ShapeParams.from_vector(jnp.asarray(v))
        inside, outside = (float(field(p, jnp.array([[*(aim + s * n), 0.0]]))[0])
                           for s in (-0.3, 0.3))
        assert inside > float(p.V0) > outside, (phoneme, context)


def test_velar_place_moves_with_the_vowel_context(targets):
    front = targets.target("K", context=targets.target("IY"))
    back = targets.target("K", context=targets.target("UW"))
    assert np.abs(front - back).max() > 0.05


# ---------------------------------------------------------------------- compressibility §4.1
def _compressions(targets, phonemes):
    return {p: measures.compression(targets.target(p))[0] for p in phonemes}


VOWELS = [p for p, i in INVENTORY.items() if i.kind == "vowel"]
CONSONANTS = [p for p, i in INVENTORY.items()
              if i.kind == "consonant" and i.place not in ("bilabial", "labiodental", "glottal")]


def test_middle_segment_is_the_most_compressed(targets):
    for p, k in _compressions(targets, VOWELS + CONSONANTS).items():
        assert k[1] > k[0] and k[1] > k[2], p


def test_vowels_are_more_compressed_than_consonants(targets):
    vowel = _compressions(targets, VOWELS)
    consonant = _compressions(targets, CONSONANTS)
    assert min(k.mean() for k in vowel.values()) > max(k.mean() for k in consonant.values())


def test_vowel_compression_is_a_function_of_height(targets):
    k = _compressions(targets, ["IY", "UW", "AE", "AA"])
    np.testing.assert_allclose(k["IY"], k["UW"], atol=1e-12)  # both close, front vs back
    assert np.abs(k["AA"] - k["IY"]).max() > 0.05


def test_high_vowels_compress_and_retract_the_anterior_segment_while_the_dorsum_rises(targets):
    neutral_top = measures.dorsum_height(ShapeParams.default())[0]
    low = _compressions(targets, ["AA"])["AA"]
    for vowel in ("IY", "UW"):
        k = _compressions(targets, [vowel])[vowel]
        assert k[0] > 0 and k[0] > low[0]
        # retraction: the tip lies behind where the same shape at neutral anterior length puts it
        shape = targets.vowel_shape(*vowel_coordinates(vowel))
        at_neutral = shape.copy()
        a1 = shape[IDX["a1"]]
        vl1 = shape[[IDX["x0"], IDX["y0"]]] + shape[IDX["l1"]] * np.array([-np.cos(a1),
                                                                            np.sin(a1)])
        at_neutral[[IDX["x0"], IDX["y0"]]] = vl1 - float(ShapeParams.default().l1) * np.array(
            [-np.cos(a1), np.sin(a1)])
        assert targets.target(vowel)[IDX["x0"]] < at_neutral[IDX["x0"]]
        # the dorsum rises: the top of the tongue surface is above the neutral one (measured on
        # the surface, since the skeleton's depth under it is the shape's own thickness)
        assert measures.dorsum_height(targets.target(vowel))[0] > neutral_top + 1.0


def test_open_vowel_compresses_the_middle_and_dorsal_segments(targets):
    k = _compressions(targets, ["AA", "IY"])
    assert k["AA"][1] > k["IY"][1] and k["AA"][2] > k["IY"][2] > 0


# ---------------------------------------------------------------------- look-ahead: lips
def test_popcorn_vowel_is_less_open_between_bilabial_closures():
    between = lookahead_plan(timeline("PAU:0.3 P:0.08 AA1:0.15 P:0.08 PAU:0.3"))
    open_ = lookahead_plan(timeline("PAU:0.3 HH:0.08 AA1:0.15 HH:0.08 PAU:0.3"))
    scale = CoarticulationConfig().popcorn_scale
    g_p, g_o = gesture(between, "AA"), gesture(open_, "AA")
    for au in (25, 26):
        assert g_p.lips[A[au]] == pytest.approx(scale * g_o.lips[A[au]])
    peaks = []
    for plan, g in ((between, g_p), (open_, g_o)):
        _, aus = plan.evaluate(np.linspace(g.start, g.end, 101))
        peaks.append(aus[:, [A[25], A[26]]].max(axis=0))
    assert np.all(peaks[0] < 0.8 * peaks[1])


@pytest.mark.parametrize("word,cluster", [("strew", ["S", "T", "R"]),
                                          ("construe", ["N", "S", "T", "R"])])
def test_rounding_starts_at_the_first_consonant_of_the_cluster(word, cluster):
    plan = lookahead_plan(from_text(word, backend="cmudict").timeline)
    uw = gesture(plan, "UW")
    before = [g for g in plan.gestures if g.end <= uw.start]
    first = [g.phoneme for g in before].index(cluster[0], len(before) - len(cluster))
    for g in before[first:]:
        assert g.lips[A[18]] == uw.lips[A[18]]
        _, aus = plan.evaluate([g.key_time])
        assert aus[0, A[18]] >= 0.95 * uw.lips[A[18]]
    for g in before[:first]:
        assert g.lips[A[18]] == 0.0  # the vowel / consonant before the cluster: unrounded
    _, aus = plan.evaluate([before[0].key_time])
    assert aus[0, A[18]] < 0.05


def test_an_au_without_time_to_contract_starts_in_the_previous_segment():
    short = lookahead_plan(timeline("PAU:0.3 AA1:0.3 P:0.05 AA1:0.3 PAU:0.3"))
    long_ = lookahead_plan(timeline("PAU:0.3 AA1:0.3 P:0.4 AA1:0.3 PAU:0.3"))
    for plan, early in ((short, True), (long_, False)):
        p = gesture(plan, "P")
        _, aus = plan.evaluate([p.start - 1e-3])
        assert bool(aus[0, A[24]] > 0.05) == early
        assert (("P", 24) in plan.info["early_onsets"]) == early


def test_fast_speech_drops_the_mouth_stretch_of_the_slow_cluster():
    slow = lookahead_plan(timeline("PAU:0.4 AA1:0.4 PAU:0.4"), relative_rate=0.5)
    fast = lookahead_plan(timeline("PAU:0.4 AA1:0.4 PAU:0.4"), relative_rate=2.0)
    assert gesture(slow, "AA").lips[A[27]] > 0 and gesture(fast, "AA").lips[A[27]] == 0
    assert "reduced" in lip_clusters(2.0) and "reduced" not in lip_clusters(1.0)


@pytest.mark.parametrize("model", ["lookahead", "cohen-massaro"])
def test_bilabials_reach_full_lip_closure_at_any_rate(model):
    for rate in (0.5, 1.0, 2.0, 3.0):
        tl = from_text("bob maps mom", backend="cmudict", rate=rate).timeline
        tracks = coarticulate(tl, model=model, fps=30)
        closures = [k for k in tracks.keyframes if k.phoneme in ("P", "B", "M")]
        assert len(closures) == 6  # b-o-b, m-a-p-s, m-o-m
        for k in closures:
            frame = int(np.argmin(np.abs(tracks.times - k.time)))
            # closed: lips not parted, pressed at least as much as the weakest closure (/m/)
            for aus in (k.aus, {a: tracks.aus[a][frame] for a in AUS}):
                assert aus[25] == pytest.approx(0.0, abs=1e-9), (rate, k.phoneme)
                assert aus[24] >= 0.7 - 1e-9, (rate, k.phoneme)


# ---------------------------------------------------------------------- look-ahead: tongue
def test_tongue_moves_towards_e_inside_b():
    """/be/: the tongue gesture of /e/ starts with /b/, which has no tongue target."""
    plan = lookahead_plan(timeline("PAU:0.3 AA1:0.25 B:0.2 EH1:0.25 PAU:0.3"))
    aa, b, eh = gesture(plan, "AA"), gesture(plan, "B"), gesture(plan, "EH")
    direction = eh.tongue - aa.tongue

    def progress(t):
        v, _ = plan.evaluate([t])
        return float(np.dot(v[0] - aa.tongue, direction) / np.dot(direction, direction))

    fractions = [progress(b.start + f * (b.end - b.start)) for f in (0.0, 0.25, 0.5, 0.75)]
    assert fractions[0] < 0.05 < fractions[1] < fractions[2]
    # without the rule the gesture would start only tongue_lead_s before its hold, late in /b/
    assert eh.hold[0] - CoarticulationConfig().tongue_lead_s > b.start + 0.25 * 0.2


def test_each_median_point_arrives_at_its_own_time():
    plan = lookahead_plan(timeline("PAU:0.4 AA1:0.4 IY1:0.4 PAU:0.4"))
    aa, iy = gesture(plan, "AA"), gesture(plan, "IY")
    t = np.linspace(aa.hold[1], iy.hold[1], 4001)
    v, _ = plan.evaluate(t)
    arrival = measures.arrival_times(t, v)
    assert np.all(np.diff(arrival) > 0)  # tip first, root last
    assert arrival[-1] - arrival[0] > 0.005


def _vowel_undershoot_and_curvature(text, rate):
    """Per vowel: how far (mm) its median points end from its target at its key time, and the
    fraction of the way from the previous key-frame that they cover; curvature at targets."""
    tl = from_text(text, backend="cmudict", rate=rate).timeline
    plan = lookahead_plan(tl)
    keys = [g for g in plan.gestures if g.tongue is not None]
    at = plan.evaluate([g.key_time for g in keys])[0]
    miss, covered = [], []
    for k in range(1, len(keys)):
        if not keys[k].is_vowel:
            continue
        reached, aimed = measures.median_points(at[k])[0], measures.median_points(
            keys[k].tongue)[0]
        before = measures.median_points(at[k - 1])[0]
        miss.append(np.linalg.norm(reached - aimed, axis=1).max())
        way = np.linalg.norm(aimed - before, axis=1).max()
        covered.append(1.0 - miss[-1] / way if way > 1.0 else 1.0)
    forms = [k for k, g in enumerate(keys) if g.role != "rest"]
    return np.array(miss), np.array(covered), measures.curvature(at[forms]), plan.relative_rate


@pytest.mark.parametrize("text", ["the tongue moves quickly between teeth and palate",
                                  "popcorn, strew, construe"])
def test_doubling_the_rate_lowers_vowel_displacement_and_keeps_curvature_at_targets(text):
    miss1, cover1, curv1, r1 = _vowel_undershoot_and_curvature(text, 1.0)
    miss2, cover2, curv2, r2 = _vowel_undershoot_and_curvature(text, 2.0)
    assert r1 < 1.2 and r2 > 1.6
    # at the reference rate every vowel is its target at its key time (the speaker's pose) ...
    assert miss1.max() <= 0.3
    # ... at double rate its placement covers L(T) / L(T r / fast_rate) of the way (83-94 %
    # for vowels of 30-75 ms, CoarticulationConfig.tongue_undershoot_tau_s): measured on the
    # median points
    assert np.median(miss2) > 0.3
    assert 0.6 < np.median(cover2) < 0.97
    # the form is always reached: the bends at the key-frames are the same
    assert np.abs(curv2 / curv1 - 1).max() < 0.05


def test_shape_measures_see_the_bends_of_the_skeleton_and_the_surface():
    p = ShapeParams.default()
    np.testing.assert_allclose(measures.turning_angles(p), [[float(p.a2), float(p.a3)]],
                               rtol=1e-9)
    flat = p.replace(a1=0.0, a2=0.0, a3=0.0)
    np.testing.assert_allclose(measures.turning_angles(flat), [[0.0, 0.0]], atol=1e-12)
    bent = p.replace(a2=float(p.a2) + 0.2, a3=float(p.a3) + 0.2)
    assert measures.dorsum_bulge(flat)[0] < measures.dorsum_bulge(p)[0]
    assert measures.dorsum_bulge(p)[0] < measures.dorsum_bulge(bent)[0]


def test_loudness_accentuates_curvature_at_targets():
    tl = timeline("PAU:0.4 IY1:0.4 T:0.2 AA1:0.4 PAU:0.4")
    normal = coarticulate(tl, loudness=1.0)
    loud = coarticulate(tl, loudness=1.5)
    for kn, kl in zip(normal.keyframes, loud.keyframes, strict=True):
        if kn.phoneme in ("IY", "AA", "T"):
            # measured on the shape: the skeleton's bends at vl1 and vl2 ...
            bend_n, bend_l = measures.turning_angles(kn.params), measures.turning_angles(kl.params)
            assert np.all(np.abs(bend_l) > 1.05 * np.abs(bend_n)), kn.phoneme
            assert kl.aus[26] >= kn.aus[26]
        if kn.phoneme in ("IY", "AA"):
            # ... and the surface: the dorsum bulges further from its end-to-end chord
            assert measures.dorsum_bulge(kl.params)[0] > 1.05 * measures.dorsum_bulge(kn.params)[0]


def test_accented_vowel_opens_the_jaw_and_lowers_the_tongue_of_free_presets(targets):
    cfg = CoarticulationConfig()
    stressed = lookahead_plan(timeline("PAU:0.4 AA1:0.4 PAU:0.4"), relative_rate=1.0,
                              targets=targets)
    plain = lookahead_plan(timeline("PAU:0.4 AA0:0.4 PAU:0.4"), relative_rate=1.0,
                           targets=targets)
    s, p = gesture(stressed, "AA"), gesture(plain, "AA")
    boost = s.lips[A[26]] - p.lips[A[26]]
    assert boost == pytest.approx(cfg.accent_jaw_boost)
    assert p.tongue[IDX["y0"]] - s.tongue[IDX["y0"]] == pytest.approx(cfg.jaw_tongue_mm * boost)


def test_a_speakers_accented_vowel_opens_the_jaw_and_keeps_its_measured_tongue():
    cfg = CoarticulationConfig()
    stressed = lookahead_plan(timeline("PAU:0.4 AA1:0.4 PAU:0.4"), relative_rate=1.0)
    plain = lookahead_plan(timeline("PAU:0.4 AA0:0.4 PAU:0.4"), relative_rate=1.0)
    s, p = gesture(stressed, "AA"), gesture(plain, "AA")
    assert s.lips[A[26]] - p.lips[A[26]] == pytest.approx(cfg.accent_jaw_boost)
    np.testing.assert_array_equal(s.tongue, p.tongue)
    pose = np.asarray(presets.speaker().params("AA").as_vector())
    widths = [IDX[f"l{k}"] for k in range(4, 10)]
    sagittal = [i for i in range(len(pose)) if i not in widths]
    np.testing.assert_allclose(s.tongue[sagittal], pose[sagittal], atol=1e-9)
    # the widths carry the volume: within 2 % of the pose's (one volume calibration for all)
    np.testing.assert_allclose(s.tongue[widths], pose[widths], rtol=0.02)


@pytest.mark.parametrize("free", [False, True])
def test_lookahead_and_cohen_massaro_agree_on_slow_isolated_vowels(targets, free):
    """Both models reach a long isolated vowel, in the coordinates they blend in: the
    speaker's pose rows, or the pose/form coordinates of free presets."""
    from jtongue.coarticulation import default_speaker_targets

    tg = targets if free else default_speaker_targets()
    coords = to_pose_form if free else tg.rows
    neutral = np.asarray(tg.neutral)
    for vowel in presets.names():
        tl = timeline(f"PAU:0.6 {vowel}1:1.0 PAU:0.6")
        la, cm = lookahead_plan(tl, targets=tg), cohen_massaro_plan(tl, targets=tg)
        g = gesture(la, vowel)
        pf_target = coords(g.tongue[None])[0]
        scale = np.abs(pf_target - coords(neutral[None])[0]) + 1e-3
        for plan in (la, cm):
            params, aus = plan.evaluate([gesture(plan, vowel).key_time])
            assert np.all(np.abs(coords(params[:1])[0] - pf_target) <= 0.01 * scale + 1e-9)
            np.testing.assert_allclose(aus[0], g.lips, atol=0.01)
        np.testing.assert_allclose(gesture(cm, vowel).tongue, g.tongue)


def test_pose_form_coordinates_round_trip(targets):
    v = np.stack([targets.target(p) for p in ("IY", "AA", "T", "K")])
    np.testing.assert_allclose(from_pose_form(to_pose_form(v)), v, atol=1e-10)
    np.testing.assert_allclose(to_pose_form(v)[:, [IDX["x0"], IDX["y0"]]],
                               measures.median_points(v).mean(axis=1), atol=1e-10)


# ---------------------------------------------------------------------- tracks and output
def test_frame_count_is_duration_times_fps():
    tl = timeline("PAU:0.2 P:0.1 AA1:0.4 PAU:0.3")
    for fps in (24, 25, 30, 60):
        tracks = coarticulate(tl, fps=fps)
        assert tracks.n_frames == round(1.0 * fps) == tracks.params.shape[0]
        np.testing.assert_allclose(tracks.times, np.arange(tracks.n_frames) / fps)
        assert all(tracks.aus[a].shape == (tracks.n_frames,) for a in AUS)
    with pytest.raises(ValueError, match="fps must be a positive number"):
        frame_times(1.0, 0)


def test_au_values_are_one_matrix_with_per_au_and_per_frame_views():
    tracks = coarticulate(timeline("PAU:0.2 UW1:0.3 M:0.1 IY1:0.3 PAU:0.2"), fps=30)
    m = tracks.au_matrix
    assert m.shape == (tracks.n_frames, len(AUS))
    for i, a in enumerate(AUS):
        assert np.shares_memory(tracks.aus[a], m)
        np.testing.assert_array_equal(tracks.aus[a], m[:, i])
    with pytest.raises(TypeError):
        tracks.aus[10] = m[:, 0]  # a read-only view
    # one interpolation, linear between frames, the frames themselves at frame times
    np.testing.assert_array_equal(tracks.au_matrix_at(tracks.times), m)
    mid = 0.5 * (tracks.times[7] + tracks.times[8])
    np.testing.assert_allclose(tracks.au_matrix_at(mid)[0], 0.5 * (m[7] + m[8]), rtol=1e-12)
    np.testing.assert_array_equal(tracks.au_matrix_at([-1.0, 99.0]), m[[0, -1]])
    for k in tracks.keyframes:
        assert list(k.aus) == list(AUS) and k.aus == au_dict(k.au_values)
        np.testing.assert_array_equal(au_row(k.aus), k.au_values)
        np.testing.assert_array_equal(au_row(k.au_targets), k.au_target_values)
    assert au_dict(au_row({26: 0.4})) == {a: 0.4 if a == 26 else 0.0 for a in AUS}
    with pytest.raises(ValueError, match="unknown Action Unit"):
        au_row({11: 0.5})


def test_tracks_round_trip_through_json_and_csv(tmp_path):
    tracks = coarticulate(from_text("popcorn", backend="cmudict").timeline, fps=30)
    tracks.to_json(tmp_path / "t.json")
    again = Tracks.from_json(tmp_path / "t.json")
    np.testing.assert_allclose(again.params, tracks.params)
    np.testing.assert_allclose(again.au_matrix, tracks.au_matrix)
    assert [k.phoneme for k in again.keyframes] == [k.phoneme for k in tracks.keyframes]
    assert again.keyframes[1].tongue_target is None  # /p/
    assert [k.aus for k in again.keyframes] == [k.aus for k in tracks.keyframes]
    assert [k.au_targets for k in again.keyframes] == [k.au_targets for k in tracks.keyframes]
    rows = tracks.to_csv(tmp_path / "t.csv").splitlines()
    assert rows[0].split(",")[:4] == ["time", "x0", "y0", "z0"] and rows[0].endswith("AU28")
    assert len(rows) == tracks.n_frames + 1
    doc = json.loads((tmp_path / "t.json").read_text())
    assert doc["info"]["config"]["popcorn_scale"] == CoarticulationConfig().popcorn_scale
    assert tracks.shape_params.l1.shape == (tracks.n_frames,)


def test_saving_into_a_missing_folder_fails_and_leaves_nothing(tmp_path):
    tracks = coarticulate(timeline("PAU:0.2 AA1:0.3 PAU:0.2"))
    with pytest.raises(ValueError, match="does not exist"):
        tracks.save(tmp_path / "nope" / "t.json")
    with pytest.raises(ValueError, match="use a .json or .csv"):
        tracks.save(tmp_path / "t.txt")
    assert list(tmp_path.iterdir()) == []


def test_bad_model_options_are_named():
    tl = timeline("PAU:0.2 AA1:0.3 PAU:0.2")
    with pytest.raises(ValueError, match="unknown coarticulation model 'spline'"):
        coarticulate(tl, model="spline")
    with pytest.raises(ValueError, match="loudness must be a positive number"):
        coarticulate(tl, loudness=0)
    with pytest.raises(ValueError, match="popcorn_scale must be"):
        CoarticulationConfig(popcorn_scale=1.5)
    with pytest.raises(ValueError, match="expected a jtongue.speech.Timeline"):
        coarticulate(["AA"])


_LABELS = ["P", "B", "M", "F", "T", "S", "SH", "K", "R", "L", "W", "HH", "IY", "AA", "UW",
           "EH", "AY", "OW", "AX", "PAU"]


@settings(max_examples=15)
@given(st.lists(st.tuples(st.sampled_from(_LABELS), st.floats(0.02, 0.3)), min_size=1,
                max_size=8),
       st.sampled_from(["lookahead", "cohen-massaro"]))
def test_tracks_are_finite_and_within_bounds_for_any_sequence(items, model):
    tl = Timeline.from_durations([("PAU", 0.2), *items, ("PAU", 0.2)])
    tracks = coarticulate(tl, model=model, fps=50)
    assert np.all(np.isfinite(tracks.params)) and np.all(np.isfinite(tracks.au_matrix))
    assert tracks.au_matrix.min() >= 0.0 and tracks.au_matrix.max() <= 1.0
    lengths = tracks.params[:, [IDX[f"l{i}"] for i in range(1, 10)]]
    assert lengths.min() > 0
    assert len(tracks.keyframes) == sum(2 if INVENTORY[s.phoneme].kind == "diphthong" else 1
                                        for s in tracks.timeline)
