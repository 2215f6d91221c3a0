"""The named scenarios tell the stories docs/outputs.md promises, checked on the Drake diagram."""

import json
import math

import numpy as np
import pytest

from drake_slip import Mode, Region, analysis
from drake_slip.policy import RecoveryPolicy
from drake_slip.scenarios import SCENARIOS, describe, run_scenario, scenario

CONTROL_PERIOD = 1e-3  # [s], the scenarios' default
# The story of each scenario (docs/outputs.md): how it ends.
OUTCOMES = {"paper-example": "recovered", "no-recovery-step": "fell", "ankle-only": "recovered",
            "stable-slip": "recovered", "walking": "walking"}  # fmt: skip
TICK_SLACK = 1e-9  # [s]: ticks are floating-point multiples of the period


@pytest.fixture(scope="module")
def results():
    """Each named scenario run once with the Drake diagram."""
    return {name: run_scenario(name) for name in SCENARIOS}


def _after_region(event, result):
    """Region of the state just after an event, in the mode it is in then."""
    after, config = event["after"], result.config
    mu = config.terrain.mu_at(after["x_f"])
    return analysis.classify(after["delta"], after["delta_dot"], config.params, Mode.parse(after["mode"]), mu)


def _applied_u(result, t0, t1):
    """Logged applied CoP offsets at sample times in (t0, t1]."""
    times, data = result.logs["applied_cop_offset"]
    return data[0][(times > t0) & (times <= t1)]


def test_every_design_scenario_exists_with_a_description():
    """The five scenarios of docs/outputs.md are registered and described."""
    names = [name for name, _ in describe()]
    assert names == ["paper-example", "no-recovery-step", "ankle-only", "stable-slip", "walking"]
    assert all(len(text) > 20 for _, text in describe())


def test_paper_example_tells_the_story_of_fig_6(results):
    """Heel strike on the patch, slip into R_sl^f, u_max, a recovery step within one control
    period into the stable region, then at least five more steps: recovered."""
    r = results["paper-example"]
    p = r.config.params
    onset = r.events_of("slip_onset")[0]
    assert r.events[r.events.index(onset) - 1]["kind"] == "heel_strike"
    assert r.events[r.events.index(onset) - 1]["t"] == onset["t"]
    assert onset["after"]["mode"] == "slip-forward"
    assert _after_region(onset, r) is Region.FALL_PRONE
    step = r.events_of("recovery_step")[0]
    assert 0.0 < step["t"] - onset["t"] <= CONTROL_PERIOD + TICK_SLACK
    assert step["region"] == "fall_prone" and step["mode"] == "slip-forward"
    # The first tick after onset commands u_max together with the step (a sample logs the value
    # held before that instant's update, docs/drake.md §0.9, so look just after the tick).
    u = _applied_u(r, step["t"] + TICK_SLACK, step["t"] + CONTROL_PERIOD - TICK_SLACK)
    assert u.size > 0 and np.all(u == p.u_max)
    assert _after_region(step, r) is Region.STABLE
    assert step["after"]["mode"] == "slip-forward"  # the paper's step model: still sliding
    later_steps = [e for e in r.events_of("heel_strike") if e["t"] > step["t"]]
    assert len(later_steps) >= 5
    assert r.outcome == "recovered"
    assert r.summary["recovery_steps"] == 1


def test_no_recovery_step_falls(results):
    """The same slip without a recovery step: u_max alone cannot save it."""
    r = results["no-recovery-step"]
    assert r.outcome == "fell"
    assert r.summary["recovery_steps"] == 0
    assert r.events[-1]["kind"] == "fall"
    assert "fell" in r.termination
    assert abs(r.events[-1]["delta"]) > r.config.max_reach
    assert r.summary["duration"] < r.config.duration


def test_ankle_only_recovers_with_bang_bang_and_no_step(results):
    """A slip into R_sl^r: u_max is applied and recovers without any recovery step."""
    r = results["ankle-only"]
    onset = r.events_of("slip_onset")[0]
    assert _after_region(onset, r) is Region.RECOVERABLE
    end = r.events_of("slip_end")[0]
    times, data = r.logs["applied_cop_offset"]
    window = (times > onset["t"] + CONTROL_PERIOD + TICK_SLACK) & (times <= end["t"])
    u = data[0][window]
    # Bang-bang: u_max from the first tick, released once (never re-applied) when stable again.
    assert u[0] == r.config.params.u_max
    assert np.all(np.isin(u, (0.0, r.config.params.u_max))) and np.all(np.diff(u) <= 0.0)
    release = np.argmax(u == 0.0)
    assert release > 0
    x_c, x_c_dot, x_f, x_f_dot = r.logs["state"][1][:, window][:, release]
    mu = r.config.terrain.mu_at(x_f)
    m_rs = analysis.divergent_margin(x_c - x_f, x_c_dot - x_f_dot, r.config.params, Mode.SLIP_FORWARD, mu)
    assert m_rs > r.config.policy.hysteresis
    assert r.summary["recovery_steps"] == 0
    assert r.outcome == "recovered"


def test_stable_slip_needs_no_action(results):
    """A slip into R_sl^s: the ankle stays at u_r = 0 through the slip and no step is taken."""
    r = results["stable-slip"]
    onset = r.events_of("slip_onset")[0]
    assert _after_region(onset, r) is Region.STABLE
    _, data = r.logs["applied_cop_offset"]
    assert np.all(data == 0.0)
    assert r.summary["recovery_steps"] == 0
    assert r.outcome == "recovered"


def test_walking_is_periodic_and_never_fall_prone(results):
    """Nominal walking: 20 steps or more, no slip, always stable in the normal mode."""
    r = results["walking"]
    assert r.outcome == "walking"
    assert r.summary["steps"] >= 20 and r.summary["slips"] == 0
    _, modes = r.logs["contact_mode"]
    _, regions = r.logs["region"]
    assert np.all(modes == Mode.STICK)
    assert np.all(regions == Region.STABLE)
    strikes = r.events_of("heel_strike")
    period = r.config.gait.step_period
    np.testing.assert_allclose(np.diff([e["t"] for e in strikes]), period, atol=1e-6)
    np.testing.assert_allclose(r.summary["distance_walked"] / r.summary["duration"], r.config.gait.speed, rtol=0.02)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_result_json_has_the_design_schema(results, name):
    """to_json() is strict JSON with every key docs/outputs.md lists, the scenario's outcome, each event with its region
    and its 'after' state."""
    d = json.loads(results[name].to_json())
    assert {"scenario", "outcome", "params", "terrain", "events", "summary"} <= d.keys()
    assert d["outcome"] == OUTCOMES[name]
    assert set(d["params"]) == {"m1", "m2", "z_c", "g", "u_max"}
    assert {"mu", "patches"} <= d["terrain"].keys()
    assert {"distance_walked", "steps", "slips", "recovery_steps", "duration"} <= d["summary"].keys()
    keys = {"t", "kind", "x_c", "x_c_dot", "x_f", "x_f_dot", "delta", "delta_dot", "mode", "region", "after"}
    for e in d["events"]:
        assert keys <= e.keys()
        assert e["kind"] in ("heel_strike", "slip_onset", "slip_end", "recovery_step", "fall")
        assert e["mode"] in ("stick", "slip-forward", "slip-backward")
        mu = results[name].config.terrain.mu_at(e["x_f"])
        region = analysis.classify(e["delta"], e["delta_dot"], results[name].config.params, Mode.parse(e["mode"]), mu)
        assert e["region"] == region.label  # the region of the state just before the event
        assert math.isclose(e["delta"], e["x_c"] - e["x_f"], abs_tol=1e-12)
        assert {"x_c", "x_c_dot", "x_f", "x_f_dot", "delta", "delta_dot", "mode"} <= e["after"].keys()
    times = [e["t"] for e in d["events"]]
    assert times == sorted(times)


def test_the_same_configuration_gives_identical_json():
    """Determinism: two runs of one scenario give byte-identical JSON."""
    a = run_scenario("paper-example", duration=2.0).to_json()
    b = run_scenario("paper-example", duration=2.0).to_json()
    assert a == b


@pytest.mark.parametrize("delay", [0.02, 0.1])
def test_reaction_delay_postpones_the_recovery_step(delay):
    """With a reaction delay the recovery step lands at the first tick >= onset + delay, and the
    walker still recovers (the required step grows, docs/model.md §3.7)."""
    r = run_scenario("paper-example", duration=3.0, policy=RecoveryPolicy(reaction_delay=delay))
    onset = r.events_of("slip_onset")[0]
    step = r.events_of("recovery_step")[0]
    # Detection happens at the first tick after onset; the step a delay later.
    assert onset["t"] + delay <= step["t"] + TICK_SLACK <= onset["t"] + delay + 2 * CONTROL_PERIOD
    assert r.outcome == "recovered"
    immediate = run_scenario("paper-example", duration=3.0).events_of("recovery_step")[0]
    length = step["after"]["delta"] - step["delta"]
    assert length > immediate["after"]["delta"] - immediate["delta"]


@pytest.mark.parametrize("overrides", [{"step_model": "at_rest"}, {"control_period": None}])
def test_paper_example_recovers_in_each_step_model_and_control_mode(overrides):
    """The recovery also works when the new foot lands at rest and with continuous control."""
    r = run_scenario("paper-example", duration=3.0, **overrides)
    assert r.outcome == "recovered"
    assert r.summary["recovery_steps"] == 1
    step = r.events_of("recovery_step")[0]
    if overrides.get("step_model") == "at_rest":
        assert step["after"]["x_f_dot"] == 0.0
        # Landing at rest on the patch, outside the cone: the slip restarts at that instant.
        follow = r.events[r.events.index(step) + 1]
        assert follow["kind"] == "slip_onset" and follow["t"] == step["t"]


def test_unknown_scenario_and_field_are_refused():
    """A bad scenario name or override field is a ValueError naming the allowed values."""
    with pytest.raises(ValueError, match="scenario must be one of paper-example"):
        scenario("nope")
    with pytest.raises(ValueError, match="unknown scenario field"):
        scenario("walking", speed=3.0)
    with pytest.raises(ValueError, match="duration must be finite and > 0"):
        scenario("walking", duration=-1.0)


def test_event_chattering_is_a_clear_error():
    """More hybrid events per simulated second than allowed stops the run with a SimulationError."""
    from drake_slip.errors import SimulationError

    with pytest.raises(SimulationError, match="event chattering: 3 hybrid events in the last simulated second"):
        run_scenario("paper-example", duration=2.0, max_event_rate=2.0)
    assert run_scenario("paper-example", duration=2.0).outcome == "recovered"  # the default bound is far above
