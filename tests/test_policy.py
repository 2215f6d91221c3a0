"""The recovery decision (policy.decide) and the recovery landing, against the closed forms."""

import math

import numpy as np
import pytest

from drake_slip import Mode, Region, Terrain, WalkerParams, analysis
from drake_slip.hybrid import WalkerState
from drake_slip.policy import Memory, RecoveryPolicy, decide, recovery_landing

P = WalkerParams()


def _region_after(landing, x, mode, terrain, step_model):
    """Region where the new foot lands, in the mode it lands in (paper: sliding; at rest: by the cone)."""
    x_f = x.x_c - landing
    mu = terrain.mu_at(x_f)
    if step_model == "paper" and x.x_f_dot != 0.0:
        return analysis.classify(landing, x.delta_dot, P, mode, mu)
    landed = analysis.mode_at_rest(landing, 0.0, P, mu)
    return analysis.classify(landing, x.x_c_dot, P, landed, mu)


@pytest.mark.parametrize("step_model", ["paper", "at_rest"])
def test_recovery_landing_is_stable_where_it_lands_near_patch_edges(step_model):
    """For random sliding states over a terrain with several patches, the landing is stable in the
    mode and on the friction zone where the foot lands (the requirement depends on that mu)."""
    rng = np.random.default_rng(3)
    terrain = Terrain(mu=0.3, patches=((0.1, 0.22, 0.05), (0.25, 0.27, 0.6), (0.4, 0.6, 0.1)))
    policy = RecoveryPolicy()
    for _ in range(300):
        x = WalkerState(rng.uniform(-0.2, 0.4), rng.uniform(0.2, 1.5), rng.uniform(0.1, 0.6), rng.uniform(0.05, 2.0))
        landing = recovery_landing(policy, P, terrain, step_model, x, Mode.SLIP_FORWARD, 0.0)
        assert _region_after(landing, x, Mode.SLIP_FORWARD, terrain, step_model) is Region.STABLE, (x, landing)


def test_recovery_landing_is_the_shortest_stable_step_on_uniform_ground():
    """On one friction, a sliding foot's landing is the docs/model.md §3.6 slip step plus the margin
    (when the sticking requirement is weaker), so it cannot be shortened."""
    terrain = Terrain(mu=0.1)
    policy = RecoveryPolicy(step_margin=0.02)
    x = WalkerState(0.0, 1.25, 0.3, 0.02)
    landing = recovery_landing(policy, P, terrain, "paper", x, Mode.SLIP_FORWARD, 0.0)
    expected = x.delta + analysis.recovery_step(x.delta, x.delta_dot, P, Mode.SLIP_FORWARD, 0.1, margin=0.02)
    assert landing == pytest.approx(expected, abs=1e-12)


def test_max_step_length_clips_the_recovery_step():
    """A recovery step longer than policy.max_step_length is shortened to it."""
    x = WalkerState(0.0, 1.25, 0.3, 0.02)
    landing = recovery_landing(RecoveryPolicy(max_step_length=0.05), P, Terrain(mu=0.1), "paper", x,
                               Mode.SLIP_FORWARD, 0.0)  # fmt: skip
    assert landing - x.delta == pytest.approx(0.05)


def test_decide_by_region():
    """stable: u_r = 0, no step; recoverable: u_max, no step; fall-prone: u_max and a step now."""
    terrain = Terrain(mu=0.1)
    cases = {Region.STABLE: (-0.05, 1.0), Region.RECOVERABLE: (-0.22, 1.0), Region.FALL_PRONE: (-0.3, 1.0)}
    for region, (delta, delta_dot) in cases.items():
        x = WalkerState(0.0, delta_dot + 0.1, -delta, 0.1)
        assert analysis.classify(delta, delta_dot, P, Mode.SLIP_FORWARD, 0.1) is region
        d = decide(RecoveryPolicy(), P, terrain, "paper", x, Mode.SLIP_FORWARD, 0.0, Memory())
        assert d.region is region
        assert d.u_r == (0.0 if region is Region.STABLE else P.u_max)
        assert (d.step.now > 0.5) == (region is Region.FALL_PRONE)


def test_reaction_delay_counts_from_detection_and_steps_are_spaced():
    """With a delay, the step is requested first at detection + delay; a state still fall-prone
    gets its next step only min_step_interval later; the memory keeps both times."""
    terrain, policy = Terrain(mu=0.1), RecoveryPolicy(reaction_delay=0.05, min_step_interval=0.1)
    x = WalkerState(0.0, 1.1, 0.3, 0.1)  # held fall-prone: the step is never applied here
    memory, steps = Memory(), []
    for k in range(200):
        t = k * 1e-3
        d = decide(policy, P, terrain, "paper", x, Mode.SLIP_FORWARD, t, memory)
        if d.step.now > 0.5:
            steps.append(t)
        memory = d.memory
    np.testing.assert_allclose(steps, [0.05, 0.15], atol=1e-12)
    assert memory.fall_prone_since == 0.0 and memory.ankle_active and memory.last_step_at == steps[-1]


def test_tracking_law_is_used_only_when_it_reaches_and_is_clipped():
    """Stable with a desired state: u_r is eq. (14)'s constant when it reaches the target
    (clipped to u_max), else 0."""
    terrain = Terrain(mu=0.8)
    x = WalkerState(0.0, 0.8, 0.1, 0.0)  # delta = -0.1, delta_dot = 0.8: stable sticking
    for target in [(0.05, 0.7), (0.05, 0.2), (-0.3, 0.1)]:
        policy = RecoveryPolicy(desired_state=target)
        d = decide(policy, P, terrain, "paper", x, Mode.STICK, 0.0, Memory())
        control = analysis.tracking_control(x.delta, x.delta_dot, *target, P, Mode.STICK, 0.8)
        expected = min(max(control.u_r, -P.u_max), P.u_max) if control.reaches else 0.0
        assert d.u_r == pytest.approx(expected)
    assert not math.isnan(d.u_r)


@pytest.mark.parametrize(
    "field, value",
    [("hysteresis", -1.0), ("step_margin", math.nan), ("reaction_delay", -0.1), ("max_step_length", 0.0),
     ("steps_enabled", 1), ("desired_state", (0.0,))],
)  # fmt: skip
def test_policy_refuses_bad_values(field, value):
    """RecoveryPolicy raises ValueError naming the field."""
    with pytest.raises(ValueError, match=field.split("_")[0]):
        RecoveryPolicy(**{field: value})


def test_an_infinite_step_interval_allows_a_single_recovery_step():
    """min_step_interval = inf: one recovery step, however long the state stays fall-prone."""
    terrain, policy = Terrain(mu=0.1), RecoveryPolicy(min_step_interval=math.inf)
    x = WalkerState(0.0, 1.1, 0.3, 0.1)  # held fall-prone
    memory, steps = Memory(), 0
    for k in range(2000):
        d = decide(policy, P, terrain, "paper", x, Mode.SLIP_FORWARD, k * 1e-3, memory)
        steps += d.step.now > 0.5
        memory = d.memory
    assert steps == 1


def _landing_margin(landing, x, terrain, u_r=0.0):
    """The divergent margin [m] of a new foot landing at rest at delta+ = landing, in the mode the
    friction cone gives it there (at_rest step model)."""
    mu = terrain.mu_at(x.x_c - landing)
    landed = analysis.mode_at_rest(landing, u_r, P, mu)
    return analysis.divergent_margin(landing, x.x_c_dot, P, landed, mu, 0.0)


def test_at_rest_landing_is_the_stable_one_nearest_the_foot():
    """At rest, among the landings stable by the step margin, the policy takes the one nearest the
    current foot: every landing nearer to it is not stable by the margin (the old rule took the
    most forward band, stepping by the full limit onto grippy ground ahead)."""
    rng = np.random.default_rng(5)
    terrain = Terrain(mu=0.8, patches=((-10.0, 0.45, 0.1),))
    policy = RecoveryPolicy(step_margin=0.02)
    for _ in range(200):
        x = WalkerState(0.0, rng.uniform(0.3, 1.6), rng.uniform(0.1, 0.45), rng.uniform(0.05, 2.0))
        landing = recovery_landing(policy, P, terrain, "at_rest", x, Mode.SLIP_FORWARD, 0.0)
        assert _landing_margin(landing, x, terrain) >= 0.02 - 1e-9, (x, landing)
        length = abs(landing - x.delta)
        for nearer in np.linspace(x.delta - length, x.delta + length, 101)[1:-1]:
            if abs(nearer - x.delta) < length - 1e-6 and abs(nearer - landing) > 1e-6:
                assert _landing_margin(float(nearer), x, terrain) < 0.02 + 1e-9, (x, landing, nearer)


def test_at_rest_landing_steps_back_not_forward_past_the_reach():
    """The issue's case: sliding toward grippy ground with a 0.4 m step limit, the at-rest landing is
    a step back behind the CoM within the leg's reach, not 0.4 m forward to delta+ = -0.755 m."""
    terrain = Terrain(mu=0.8, patches=((-10.0, 0.45, 0.1),))
    x = WalkerState(0.0, 1.0886, 0.3553, 1.1101)
    landing = recovery_landing(RecoveryPolicy(max_step_length=0.4), P, terrain, "at_rest", x, Mode.SLIP_FORWARD, 0.0)
    assert landing > x.delta and abs(landing) < 0.6
