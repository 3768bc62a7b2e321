"""The two coarticulation models behind one interface: look-ahead (the paper's) and
Cohen-Massaro dominance blending (the standard baseline).

Both turn a :class:`~jtongue.speech.Timeline` into a :class:`Plan`: gestures with their final
targets, and a function of time giving every shape parameter and every AU.  :func:`coarticulate`
samples a plan at a frame rate into :class:`~jtongue.coarticulation.Tracks`.

Look-ahead (paper §7)
---------------------
1. Forward and backward rules (:func:`~jtongue.coarticulation.apply_lookahead_rules`),
   prosody (rate clusters, accent, loudness) and the popcorn geometric constraint.
2. Temporal constraints.  Every channel moves from one gesture's target to the next by a smooth
   ramp (``3u^2 - 2u^3``) that ends where the new target's hold begins and lasts the channel's
   movement time: an AU's contraction or relaxation time, a tongue group's time.  When the
   current segment is too short for that, the ramp starts in the previous segment (the AU "has
   no time to contract").  Ramps of successive targets add up, so a target that is left before
   it was reached is undershot -- more so in fast speech.
3. Closures are never undershot: after a P B M the release does not start before the closure's
   hold ends, and every ramp into the closure has ended when the hold begins.
4. Tongue: gestures without a tongue target (P B M F V HH, short pauses) are skipped, and the
   movement to the next target starts at the beginning of such a run (/be/: the tongue for /e/
   starts with /b/).  Targets are interpolated in pose/form coordinates
   (:mod:`~jtongue.coarticulation`).  A gesture moves in the window from the end of the
   previous target's hold (or its onset, ``tongue_lead_s`` before its own hold, if later) to
   the start of its hold.  All groups start together and each takes its own time
   (:data:`~jtongue.coarticulation.TONGUE_GROUPS`), fitted into the window, so the
   median points arrive one after the other.  The pose (centroid and mean direction of the
   median chain) covers only ``1 - exp(-T / tongue_undershoot_tau_s)`` of the way to its
   target, with ``T`` the gesture's own duration, or the time since the previous target's
   hold ended if that is shorter -- the target-undershoot law of Lindblom (1963), whose
   variable is the vowel's duration -- while
   the form (lengths, turning angles, laterals) always reaches its target: faster speech gives
   less displacement and the same curvature.

Cohen-Massaro (1993)
--------------------
``F(t) = sum_s D_s(t) T_s / sum_s D_s(t)`` with ``D_s(t) = alpha_s exp(-theta |t - t_s|^c)``
(``theta`` anticipatory before the centre, carry-over after) over the gestures that specify the
channel; targets are the context-free ones (no look-ahead rules), prosody is shared, tongue
targets are averaged in pose/form coordinates.  Closures
are enforced by a constraint step (after Albrecht et al. 2002 / Cosi et al. 2002): within a
closure's hold the lip AUs it fixes are set to its target, with a raised-cosine edge of
``cm_closure_ramp_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._errors import InputError
from ..model import FIELDS
from ..speech import Timeline
from ._config import CoarticulationConfig
from ._gestures import (
    Gesture,
    apply_geometric_constraints,
    apply_lookahead_rules,
    apply_prosody,
    make_gestures,
    raw_targets,
)
from ._lips import AUS
from ._pose import chain_points, closest_placement, from_pose_form, to_pose_form, with_chain_points
from ._tongue import IDX, POSE_GROUPS, TONGUE_GROUPS, TongueTargets

MODELS = ("lookahead", "cohen-massaro")

_GROUP_OF_FIELD = np.empty(len(FIELDS), dtype=object)
for _g, _names in TONGUE_GROUPS.items():
    for _n in _names:
        _GROUP_OF_FIELD[IDX[_n]] = _g


def smoothstep(u: np.ndarray) -> np.ndarray:
    """``3u^2 - 2u^3`` on [0, 1], 0 before, 1 after."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


@dataclass
class Ramps:
    """Channel tracks as a start value plus a sum of smooth steps.

    ``value(t) = v0 + sum_k delta[k] * smoothstep((t - start[k]) / duration[k])``, per channel
    (arrays of shape (K, C); v0 of shape (C,)).
    """

    v0: np.ndarray
    delta: np.ndarray
    start: np.ndarray
    duration: np.ndarray

    def __call__(self, times: np.ndarray) -> np.ndarray:
        t = np.asarray(times, dtype=float)[:, None, None]
        if self.delta.shape[0] == 0:
            return np.broadcast_to(self.v0, (t.shape[0], self.v0.size)).copy()
        steps = smoothstep((t - self.start[None]) / self.duration[None])
        return self.v0[None] + np.einsum("nkc,kc->nc", steps, self.delta)


@dataclass
class Plan:
    """A model's result for one timeline, evaluable at any time.

    Attributes
    ----------
    model : str
    timeline : Timeline
    gestures : list of Gesture
        With their final (ruled, constrained) targets ``lips`` and ``tongue``.
    relative_rate, loudness : float
    info : dict
        Diagnostics, e.g. ``early_onsets``: (gesture, AU) pairs whose contraction or relaxation
        started in the previous segment.
    """

    model: str
    timeline: Timeline
    gestures: list[Gesture]
    relative_rate: float
    loudness: float
    config: CoarticulationConfig
    _evaluate: object = field(repr=False, default=None)
    info: dict = field(default_factory=dict)

    def evaluate(self, times) -> tuple[np.ndarray, np.ndarray]:
        """Shape parameters (N, 23) in FIELDS order and AU intensities (N, 13) at ``times``."""
        t = np.atleast_1d(np.asarray(times, dtype=float))
        params, aus = self._evaluate(t)
        return params, np.clip(aus, 0.0, 1.0)


# ---------------------------------------------------------------------- shared front end
def relative_rate_of(timeline: Timeline, config: CoarticulationConfig) -> float:
    """Speech rate of the timeline relative to ``config.reference_rate`` (1 if no speech)."""
    rate = timeline.speech_rate
    return rate / config.reference_rate if rate > 0 else 1.0


def _prepare(timeline: Timeline, *, targets: TongueTargets, config: CoarticulationConfig,
             relative_rate: float | None, loudness: float, frame_times, lookahead: bool):
    if not isinstance(timeline, Timeline):
        raise InputError(f"expected a jtongue.speech.Timeline, got {type(timeline).__name__}")
    if not (isinstance(loudness, int | float) and math.isfinite(loudness) and loudness > 0):
        raise InputError(f"loudness must be a positive number, got {loudness!r}")
    rel = relative_rate_of(timeline, config) if relative_rate is None else float(relative_rate)
    if not math.isfinite(rel) or rel <= 0:
        raise InputError(f"relative_rate must be > 0, got {relative_rate!r}")
    gestures = make_gestures(timeline, config, frame_times, relative_rate=rel)
    raw_targets(gestures, targets)
    if lookahead:
        apply_lookahead_rules(gestures, targets, relative_rate=rel, config=config)
    apply_prosody(gestures, relative_rate=rel, loudness=loudness, config=config,
                  jaw_moves_tongue=getattr(targets, "kind", "") != "speaker")
    if lookahead:
        apply_geometric_constraints(gestures, timeline, config)
    return gestures, rel


# ---------------------------------------------------------------------- look-ahead
def _lip_ramps(gestures: list[Gesture], config: CoarticulationConfig):
    """Lip ramps with the temporal constraints both ways (see the module notes).

    Contraction (the AU rises) is anticipated: the ramp ends where the new target's hold
    begins and starts its contraction time before, in the previous segment if need be.
    Relaxation (the AU falls) carries over: it starts where the previous target's hold ends
    (its value is held to the end of its hold) and lasts the relaxation time, ending by the
    new hold's start when there is time and later, into the new segment, when there is not.
    Into a closure (P B M) every ramp ends by the start of its hold (closures are never
    undershot); after a closure no ramp starts before its hold ends.
    """
    n, c = len(gestures), len(AUS)
    contraction = np.array([config.au_contraction_s[a] for a in AUS])
    relaxation = np.array([config.au_relaxation_s[a] for a in AUS])
    keys = np.stack([g.lips for g in gestures])
    prev = np.vstack([np.zeros((1, c)), keys[:-1]])
    delta = keys - prev
    rising = delta > 0
    hold_start = np.array([g.hold[0] for g in gestures])[:, None] * np.ones((1, c))
    prev_end = np.array([-np.inf] + [g.hold[1] for g in gestures[:-1]])[:, None] * np.ones((1, c))
    # contraction: ends at the hold; relaxation: starts at the previous hold's end, ends by the
    # hold when there is time, else the relaxation time later
    start_c = hold_start - contraction[None]
    start_r = np.maximum(hold_start - relaxation[None], prev_end)
    start = np.where(rising, start_c, start_r)
    end = np.where(rising, hold_start, start_r + relaxation[None])
    early = []
    for k in range(1, n):
        if gestures[k].closure:  # every ramp into a closure has ended when its hold begins
            end[k] = np.minimum(end[k], hold_start[k])
            start[k] = np.minimum(start[k], end[k] - 1e-4)
        if gestures[k - 1].closure:  # the release waits for the end of the closure
            start[k] = np.maximum(start[k], gestures[k - 1].hold[1])
            end[k] = np.maximum(end[k], start[k] + 1e-4)
        for col in np.nonzero((np.abs(delta[k]) > 1e-9) & (start[k] < gestures[k].start))[0]:
            early.append((k, AUS[col]))
    duration = np.maximum(end - start, 1e-4)
    return Ramps(np.zeros(c), delta, start, duration), early


def _tongue_windows(gestures: list[Gesture], config: CoarticulationConfig):
    """``(gesture, window start, time available, previous hold's end)`` for every gesture with
    a tongue target: it moves from the end of the previous target's hold, or
    ``tongue_lead_s`` before its own hold if later; after a run of segments without a target
    (/be/) it starts with the run."""
    hold_end_prev = -math.inf
    run_start: float | None = None  # start of the current run of gestures without a target
    for g in gestures:
        if g.tongue is None:
            if run_start is None:
                run_start = g.start
            continue
        onset = g.hold[0] - config.tongue_lead_s if run_start is None else run_start
        window_start = max(onset, hold_end_prev)
        yield g, window_start, max(g.hold[0] - window_start, 1e-4), hold_end_prev
        hold_end_prev = g.hold[1]
        run_start = None


def _tongue_ramps(gestures: list[Gesture], targets: TongueTargets,
                  config: CoarticulationConfig) -> Ramps:
    """Tongue ramps: the 23 pose/form channels, then the 8 coordinates of vl0..vl3.

    The median chain is moved point by point, each point on a straight line with its own
    movement time, so the points arrive in the order of ``config.tongue_point_s`` whatever the
    targets' geometry (a chain that changes its bend, or its thickness, between targets).  The
    pose/form channels carry the other fields and the pose undershoot of short segments.
    """
    group_time = np.array([config.tongue_group_s[g] for g in _GROUP_OF_FIELD])
    point_time = np.repeat(np.asarray(config.tongue_point_s, dtype=float), 2)
    channel_time = np.concatenate([group_time, point_time])
    is_pose = np.array([g in POSE_GROUPS for g in _GROUP_OF_FIELD])
    reached = to_pose_form(targets.neutral)  # what the tongue actually reached last
    reached_pts = chain_points(targets.neutral).ravel()
    deltas, starts, durations = [], [], []
    for g, window_start, available, hold_end_prev in _tongue_windows(gestures, config):
        # Lindblom-style undershoot: the pose covers 1 - exp(-T/tau) of the way, the form
        # (curvature, compression) is always reached.  T is the segment's own duration (the
        # variable of Lindblom's law, which halves at double rate), or the time since the
        # previous target's hold ended if that is shorter (crowded targets).  An early start
        # over a pause or a free run (/be/) gives no more time than the segment has, and the
        # lead time only places the ramp.  The way starts at the placement of the target's
        # form closest to where the tongue is, so an undershot target is as near the previous
        # shape as its form allows, whatever the two forms.
        clock = min(g.end - g.start, g.hold[0] - hold_end_prev)
        q = 1.0 - math.exp(-max(clock, 1e-4) / config.tongue_undershoot_tau_s)
        target = to_pose_form(g.tongue)
        start = closest_placement(target, reached_pts.reshape(4, 2))
        effective = np.where(is_pose, start + q * (target - start), target)
        effective_pts = chain_points(from_pose_form(effective)).ravel()
        starts.append(np.full(channel_time.size, window_start))
        # a short window scales every movement time alike: the order of arrival is kept
        durations.append(channel_time * min(1.0, available / channel_time.max()))
        deltas.append(np.concatenate([effective - reached, effective_pts - reached_pts]))
        reached, reached_pts = effective, effective_pts

    def as_array(rows: list[np.ndarray]) -> np.ndarray:
        return np.stack(rows) if rows else np.zeros((0, channel_time.size))

    v0 = np.concatenate([to_pose_form(targets.neutral), chain_points(targets.neutral).ravel()])
    return Ramps(v0, as_array(deltas), as_array(starts), np.maximum(as_array(durations), 1e-4))


def _reach(duration: float, relative_rate: float, config: CoarticulationConfig) -> float:
    """Fraction of the way a speaker's vowel covers in its placement (see the module notes).

    Throughout the normal range of rates (up to ``config.fast_rate``, where the fast lip
    cluster begins) a vowel reaches the speaker's pose.  Faster, Lindblom's law
    ``L(T) = 1 - exp(-T / tau)`` of its duration ``T``, relative to the same vowel at the
    fast-rate threshold: ``L(T) / L(T r / fast_rate)`` (1 at the threshold, continuous)."""
    excess = relative_rate / config.fast_rate
    if excess <= 1.0:
        return 1.0
    tau = config.tongue_undershoot_tau_s
    t = max(duration, 1e-4)
    return (1.0 - math.exp(-t / tau)) / (1.0 - math.exp(-t * excess / tau))


#: Pose-row channels (x0 y0 a1 a2 a3 s1 s2 s3 w) by the median point whose timing they follow:
#: the tip (0), and each segment's angle and stretch its own point (1..3); the widths the root.
_POSE_POINT = np.array([0, 0, 1, 2, 3, 1, 2, 3, 3])
#: The channels of the tongue's placement (tip and orientation), the part a short vowel
#: undershoots; the form (bends, stretches, widths) is always reached.
_POSE_PLACEMENT = np.array([True, True, True, False, False, False, False, False, False])


def _pose_ramps(gestures: list[Gesture], targets, config: CoarticulationConfig,
                relative_rate: float = 1.0) -> Ramps:
    """Tongue ramps of a speaker's targets in pose rows (see the module notes)."""
    channel_time = np.asarray(config.tongue_point_s, dtype=float)[_POSE_POINT]
    reached = targets.neutral_row.copy()
    deltas, starts, durations = [], [], []
    for g, window_start, available, _ in _tongue_windows(gestures, config):
        target = targets.rows(g.tongue)[0]
        q = 1.0
        if g.is_vowel:
            q = _reach(g.end - g.start, relative_rate, config)
        effective = np.where(_POSE_PLACEMENT, reached + q * (target - reached), target)
        starts.append(np.full(channel_time.size, window_start))
        durations.append(channel_time * min(1.0, available / channel_time.max()))
        deltas.append(effective - reached)
        reached = effective

    def as_array(rows: list[np.ndarray]) -> np.ndarray:
        return np.stack(rows) if rows else np.zeros((0, channel_time.size))

    return Ramps(targets.neutral_row.copy(), as_array(deltas), as_array(starts),
                 np.maximum(as_array(durations), 1e-4))


def _tongue_params(channels: np.ndarray) -> np.ndarray:
    """Shape parameters (N, 23) from the tongue ramp channels (N, 31)."""
    n = len(FIELDS)
    params = from_pose_form(channels[:, :n])
    return with_chain_points(params, channels[:, n:].reshape(-1, 4, 2))


def lookahead_plan(timeline: Timeline, *, targets: TongueTargets | None = None,
                   config: CoarticulationConfig | None = None, loudness: float = 1.0,
                   relative_rate: float | None = None, frame_times=None) -> Plan:
    """Plan the paper's look-ahead model (see the module notes)."""
    config = config or CoarticulationConfig()
    targets = targets or _targets_for(config)
    gestures, rel = _prepare(timeline, targets=targets, config=config,
                             relative_rate=relative_rate, loudness=loudness,
                             frame_times=frame_times, lookahead=True)
    lips, early = _lip_ramps(gestures, config)
    if getattr(targets, "kind", "") == "speaker":
        poses = _pose_ramps(gestures, targets, config, rel)
        evaluate = lambda t: (targets.flat(poses(t)), lips(t))  # noqa: E731
    else:
        tongue = _tongue_ramps(gestures, targets, config)
        evaluate = lambda t: (_tongue_params(tongue(t)), lips(t))  # noqa: E731
    plan = Plan("lookahead", timeline, gestures, rel, loudness, config, _evaluate=evaluate)
    if getattr(targets, "kind", "") == "speaker":
        plan.info["speaker"] = targets.info()
        plan.info["constriction_fallbacks"] = list(targets.fallbacks)
    plan.info["early_onsets"] = [(gestures[k].label, au) for k, au in early]
    return plan


# ---------------------------------------------------------------------- Cohen-Massaro
def _dominance_params(g: Gesture, config: CoarticulationConfig):
    """(alpha_lips (13,), alpha_tongue, theta_ant, theta_carry) of one gesture."""
    if g.role == "rest":
        alpha = config.cm_alpha_rest
        theta = config.cm_theta_vowel
    elif g.is_vowel:
        alpha = config.cm_alpha_vowel
        theta = config.cm_theta_vowel
    else:
        alpha = config.cm_alpha_consonant
        theta = config.cm_theta_consonant
    alpha_lips = np.full(len(AUS), alpha)
    if g.closure or g.phoneme in ("F", "V"):
        alpha_lips = np.where(g.lip_mask, config.cm_alpha_closure, alpha)
    return alpha_lips, alpha, theta


def _blend(times: np.ndarray, centres: np.ndarray, alpha: np.ndarray, theta_ant: np.ndarray,
           theta_carry: np.ndarray, shape: float, values: np.ndarray, mask: np.ndarray,
           rest: np.ndarray) -> np.ndarray:
    """Dominance-weighted average (N, C) of per-gesture targets (G, C) where ``mask``."""
    tau = centres[None, :, None] - times[:, None, None]      # > 0 before the centre
    theta = np.where(tau >= 0, theta_ant[None], theta_carry[None])
    dom = alpha[None] * np.exp(-theta * np.abs(tau) ** shape) * mask[None]
    eps = 1e-12  # a vanishing rest term: never 0/0, even where no gesture specifies a channel
    num = np.einsum("ngc,gc->nc", dom, values) + eps * rest[None]
    return num / (dom.sum(axis=1) + eps)


def cohen_massaro_plan(timeline: Timeline, *, targets: TongueTargets | None = None,
                       config: CoarticulationConfig | None = None, loudness: float = 1.0,
                       relative_rate: float | None = None, frame_times=None) -> Plan:
    """Plan the Cohen-Massaro dominance model (see the module notes)."""
    config = config or CoarticulationConfig()
    targets = targets or _targets_for(config)
    gestures, rel = _prepare(timeline, targets=targets, config=config,
                             relative_rate=relative_rate, loudness=loudness,
                             frame_times=frame_times, lookahead=False)
    centres = np.array([g.key_time for g in gestures])
    g_count = len(gestures)
    speaker = getattr(targets, "kind", "") == "speaker"
    encode = targets.rows if speaker else to_pose_form
    decode = targets.flat if speaker else from_pose_form
    n_tongue = 9 if speaker else len(FIELDS)
    alpha_l = np.zeros((g_count, len(AUS)))
    alpha_t = np.zeros((g_count, n_tongue))
    th_ant_l, th_car_l = np.zeros_like(alpha_l), np.zeros_like(alpha_l)
    th_ant_t, th_car_t = np.zeros_like(alpha_t), np.zeros_like(alpha_t)
    scale = np.array([config.cm_tongue_theta_scale[g] for g in _GROUP_OF_FIELD])
    if speaker:  # pose rows: the placement like the position group, the form like the rest
        scale = np.array([config.cm_tongue_theta_scale[g] for g in (
            "position", "position", "orientation", "anterior", "middle", "anterior",
            "middle", "dorsal", "dorsal")])
    for k, g in enumerate(gestures):
        a_l, a_t, (ta, tc) = _dominance_params(g, config)
        alpha_l[k], alpha_t[k] = a_l, a_t
        th_ant_l[k], th_car_l[k] = ta, tc
        th_ant_t[k], th_car_t[k] = ta * scale, tc * scale
    lip_values = np.stack([g.lips for g in gestures])
    lip_mask = np.stack([g.lip_mask for g in gestures]).astype(float)
    tongue_values = encode(np.stack([g.tongue if g.tongue is not None
                                     else targets.neutral for g in gestures]))
    tongue_mask = np.array([[g.tongue is not None] * n_tongue for g in gestures], float)
    closures = [g for g in gestures if g.closure]
    ramp = config.cm_closure_ramp_s

    def evaluate(t: np.ndarray):
        lips = _blend(t, centres, alpha_l, th_ant_l, th_car_l, config.cm_shape, lip_values,
                      lip_mask, np.zeros(len(AUS)))
        tongue = decode(_blend(t, centres, alpha_t, th_ant_t, th_car_t, config.cm_shape,
                               tongue_values, tongue_mask, encode(targets.neutral[None])[0]))
        for g in closures:  # closure constraint on the AUs the closure fixes
            p = _closure_profile(t, g.hold, ramp)[:, None] * g.lip_mask[None]
            lips = (1 - p) * lips + p * g.lips[None]
        return tongue, lips

    plan = Plan("cohen-massaro", timeline, gestures, rel, loudness, config, _evaluate=evaluate)
    if speaker:
        plan.info["speaker"] = targets.info()
        plan.info["constriction_fallbacks"] = list(targets.fallbacks)
    return plan


def _closure_profile(t: np.ndarray, hold: tuple[float, float], ramp: float) -> np.ndarray:
    """1 inside ``hold``, a raised-cosine edge of width ``ramp`` outside, 0 beyond."""
    dist = np.maximum(hold[0] - t, 0.0) + np.maximum(t - hold[1], 0.0)
    u = np.clip(dist / ramp, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * u))


# ---------------------------------------------------------------------- dispatch
#: Config fields the tongue targets depend on (the rest only affect the models' timing).
_TARGET_FIELDS = ("compression_strength", "vowel_compression_base", "vowel_compression_high",
                  "vowel_compression_low", "consonant_compression", "contact_depth_mm",
                  "contacts", "lateral_lowering_rad", "tongue_deformability", "contact_weights")
_TARGETS: dict[str, object] = {}


def _target_key(config: CoarticulationConfig) -> str:
    values = [getattr(config, name) for name in _TARGET_FIELDS]
    return repr([dict(v) if hasattr(v, "items") else v for v in values])


def _targets_for(config: CoarticulationConfig):
    """The bundled speaker's targets for ``config``, shared by configs that agree on the
    targets."""
    from ._speaker_targets import SpeakerTargets, default_speaker_targets

    key = _target_key(config)
    if key == _target_key(CoarticulationConfig()):
        return default_speaker_targets()
    if key not in _TARGETS:
        if len(_TARGETS) > 8:
            _TARGETS.clear()
        _TARGETS[key] = SpeakerTargets(config=config)
    return _TARGETS[key]


def plan(timeline: Timeline, *, model: str = "lookahead", **kwargs) -> Plan:
    """Plan ``timeline`` with ``model`` (``"lookahead"`` or ``"cohen-massaro"``)."""
    if model == "lookahead":
        return lookahead_plan(timeline, **kwargs)
    if model in ("cohen-massaro", "cohen_massaro", "cm"):
        return cohen_massaro_plan(timeline, **kwargs)
    raise InputError(f"unknown coarticulation model {model!r}; use one of {MODELS}")

