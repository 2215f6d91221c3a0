"""forecast.forecast_first_step: when and where the first recovery step lands, from a slip onset.

Checked against the closed forms of analysis (the step after a delay, docs/model.md §3.7), against the
whole simulated walk (exact engine on a random sample, the Drake diagram on a few cases), and
against itself deciding at every tick (the ticks it jumps over repeat a decision).
"""

from __future__ import annotations

import dataclasses
import math
import random

import pytest

from drake_slip import analysis
from drake_slip.exact import run_exact
from drake_slip.forecast import StepForecast, forecast_first_step
from drake_slip.hybrid import WalkerState, require_consistent_mode
from drake_slip.labels import Mode, Region
from drake_slip.params import Terrain
from drake_slip.policy import RecoveryPolicy
from drake_slip.scenarios import SCENARIOS, ScenarioConfig, run_scenario
from drake_slip.sweep import Span, SweepSpec, case_config

H = 1e-3  # the scenarios' control period [s]


def _slipping(mu: float, delay: float, step_model: str = "at_rest") -> ScenarioConfig:
    """A walker standing on uniform ground of friction mu (no patch edges), for slip states."""
    return ScenarioConfig(
        name="forecast-test",
        description="a slip on uniform ground",
        terrain=Terrain(mu=mu),
        gait=None,
        initial_state=(0.0, 0.0, 0.0, 0.0),
        policy=RecoveryPolicy(reaction_delay=delay),
        step_model=step_model,
    )


def _onset(result) -> tuple[float, tuple, Mode]:
    event = result.events_of("slip_onset")[0]
    a = event["after"]
    return event["t"], (a["x_c"], a["x_c_dot"], a["x_f"], a["x_f_dot"]), Mode.parse(a["mode"])


def test_a_persisting_slip_steps_after_the_delay_where_the_closed_form_says():
    """A fast forward slide on uniform low friction persists past the delay: the step comes at the
    first tick past detection + delay, from the state that analysis.state_trajectory gives (u_r = 0
    to the first tick, then u_max), and lands where the closed form for that state puts it."""
    mu, delay = 0.05, 0.08
    config = _slipping(mu, delay)
    p = config.params
    t0 = 0.2305  # between ticks
    x0 = (0.0, 1.2, 0.35, 0.6)  # delta = -0.35, the foot sliding forward at 0.6 m/s
    assert analysis.classify(-0.35, 0.6, p, Mode.SLIP_FORWARD, mu) is Region.FALL_PRONE
    f = forecast_first_step(config, t0, x0, Mode.SLIP_FORWARD)
    assert f.needed and not f.fell and not f.slip_ended and f.edges_crossed == 0
    t_detect = 0.231
    assert f.t == pytest.approx(t_detect + delay, abs=1e-12)
    x = analysis.state_trajectory(*x0, t_detect - t0, p, Mode.SLIP_FORWARD, mu, u_r=0.0)
    x = analysis.state_trajectory(*(float(v) for v in x), f.t - t_detect, p, Mode.SLIP_FORWARD, mu, u_r=p.u_max)
    assert f.state == pytest.approx([float(v) for v in x], abs=1e-10)
    assert f.state.x_f_dot > 0.0  # still sliding: the slip did persist
    # docs/model.md §3.7 from the detection tick: the required step grows as exp(omega_s t) under u_max.
    x_det = analysis.state_trajectory(*x0, t_detect - t0, p, Mode.SLIP_FORWARD, mu, u_r=0.0)
    d, dd = float(x_det[0] - x_det[2]), float(x_det[1] - x_det[3])
    grown = analysis.step_after_delay(d, dd, f.t - t_detect, p, Mode.SLIP_FORWARD, mu, p.u_max, 0.0)
    direct = analysis.recovery_step(f.state.delta, f.state.delta_dot, p, Mode.SLIP_FORWARD, mu, 0.0)
    assert grown == pytest.approx(direct, abs=1e-10)
    # The at-rest landing: the new foot at rest, delta_dot+ = x_c_dot, stable where it lands.
    assert f.length == pytest.approx(abs(f.landing - f.state.delta), abs=1e-15)
    assert f.landing >= -f.state.x_c_dot / p.omega_n - 1e-12 or f.landing >= -f.state.x_c_dot / p.omega_s


def test_a_foot_that_slides_off_the_patch_restarts_the_reaction_clock():
    """Sweep case 90 of seed 2 (the kind the forecast used to get wrong): the heel lands 0.3 m before
    the end of a mu = 0.064 patch and slides off it onto mu = 0.8 ground. There the slip-mode
    state is stable (the clock stops), the foot soon sticks, the stuck state is fall-prone again,
    and the step comes a full delay after that, not a delay after the onset."""
    delay = 0.19166023404933158
    config = ScenarioConfig(
        name="slide-off",
        description="a heel strike near the end of a slippery patch",
        terrain=Terrain(mu=0.8, patches=((1.3, 1.8, 0.0643139442434054),)),
        gait=None,
        initial_state=(0.0, 0.0, 0.0, 0.0),
        policy=RecoveryPolicy(reaction_delay=delay, max_step_length=0.4629876529288184),
        step_model="at_rest",
    )
    f = forecast_first_step(config, 1.2, (1.2, 1.2783, 1.5, 0.0), Mode.SLIP_FORWARD)
    assert f.needed and f.edges_crossed == 1 and f.slip_ended and f.mode is Mode.STICK
    assert f.state.x_f > 1.8  # stuck on the grippy ground
    naive = 1.201 + delay  # the first tick after the onset plus the delay
    assert f.t > naive + 0.2
    assert not f.within(0.4629876529288184)  # and by then one step is too short (the simulation agrees)


def test_a_stable_walker_walks_on_with_no_step():
    base = SCENARIOS["paper-example"]
    f = forecast_first_step(base, 0.0, base.start(), Mode.STICK)
    assert not f.needed and not f.fell and f.within(0.1)


def test_standing_still_past_reach_is_a_fall_without_a_step():
    config = dataclasses.replace(_slipping(0.8, 0.0), policy=RecoveryPolicy(reaction_delay=0.0))
    # Falling backward fast with no gait: the step is due at once, so a step is forecast...
    f = forecast_first_step(config, 0.0, (0.0, -1.5, 0.1, 0.0), Mode.STICK)
    assert f.needed
    # ...but with a delay longer than the fall takes, the walker falls first.
    slow = dataclasses.replace(config, policy=RecoveryPolicy(reaction_delay=2.0))
    g = forecast_first_step(slow, 0.0, (0.0, -1.5, 0.1, 0.0), Mode.STICK)
    assert g.fell and not g.needed and not g.within(10.0)


def test_standing_still_past_reach_forward_is_progress_as_in_both_engines():
    """A standing walker moving forward out of its reach: the forecast says no step and no fall,
    and the exact engine and the Drake diagram end the same walk as forward progress, not a fall."""
    state = (0.0, 0.9, 0.1, 0.0)
    config = dataclasses.replace(_slipping(0.8, 0.0), initial_state=state, duration=2.0)
    f = forecast_first_step(config, 0.0, state, Mode.STICK, decide_now=True)
    assert not f.needed and not f.fell and f.within(0.1)
    for result in (run_exact(config), run_scenario(config)):
        assert result.outcome == "walking" and not result.events_of("fall")
        assert result.termination.startswith("forward progress"), result.termination


def _slip_onsets(n: int, seed: int):
    """(case, config, simulated result, t, state, mode) at the first slip onset of each of n random
    sweep cases that slip."""
    spec = SweepSpec(
        samples=n, seed=seed, mu=Span(0.03, 0.3), reaction_delay=Span(0.0, 0.2), max_step=Span(0.15, 0.5),
        step_model=("paper", "at_rest"), patch_length=Span(0.22, 0.6), duration=1.5,
    )  # fmt: skip
    for case in spec.cases():
        config = case_config(spec, case)
        result = run_exact(config)
        if result.events_of("slip_onset"):
            yield case, config, result, *_onset(result)


def test_forecast_from_the_onset_is_the_simulated_first_step():
    """On 400 random sweep cases (short patches included, so feet slide off them), the forecast
    from the slip-onset state alone gives the simulated first recovery step's time exactly (same
    tick) and its state and unlimited landing to 1e-9, and no step where none was taken."""
    checked = edges = ended = 0
    for case, config, result, t, x, mode in _slip_onsets(400, seed=11):
        f = forecast_first_step(config, t, x, mode)
        steps = result.events_of("recovery_step")
        if not steps:
            assert not f.needed or f.t > result.summary["duration"] - 1e-9, (case, f)
            continue
        step = steps[0]
        assert f.needed, (case, f)
        assert f.t == pytest.approx(step["t"], abs=1e-9), case
        assert list(f.state) == pytest.approx([step[k] for k in ("x_c", "x_c_dot", "x_f", "x_f_dot")], abs=1e-9)
        simulated = abs(step["after"]["delta"] - step["delta"])
        if simulated < case.max_step - 1e-12:  # not clipped: the policy's landing itself
            assert f.length == pytest.approx(simulated, abs=1e-9), case
        else:
            assert f.length >= case.max_step - 1e-9, case
        checked += 1
        edges += f.edges_crossed > 0
        ended += f.slip_ended
    assert checked > 100 and edges > 5 and ended > 5  # the sample exercises both hybrid effects


def test_jumping_over_ticks_changes_nothing():
    """Deciding at every tick (every_tick=True) gives the same forecast, from slip onsets with either
    held u (where the cone allows it)."""
    rng = random.Random(3)
    for case, config, _, t, x, mode in _slip_onsets(150, seed=12):
        u = rng.choice((0.0, config.params.u_max))
        try:  # a slide starting at rest must be one the cone allows under the held u
            require_consistent_mode(WalkerState(*x), mode, u, config.params, config.terrain)
        except ValueError:
            u = 0.0
        a = forecast_first_step(config, t, x, mode, u)
        b = forecast_first_step(config, t, x, mode, u, every_tick=True)
        assert (a.needed, a.fell, a.mode, a.slip_ended, a.edges_crossed) == (
            b.needed, b.fell, b.mode, b.slip_ended, b.edges_crossed,
        ), case  # fmt: skip
        if a.needed:
            assert a.t == b.t
            assert list(a.state) == pytest.approx(list(b.state), abs=1e-11)
            assert a.landing == pytest.approx(b.landing, abs=1e-11)


@pytest.mark.parametrize("case_index", [0, 1, 2])
def test_forecast_agrees_with_the_drake_diagram(case_index):
    """The Drake diagram (numerical integration, witness functions) steps when the forecast says,
    at the forecast tick, from the forecast state to 1e-6."""
    spec = SweepSpec(
        samples=3, seed=4, mu=Span(0.04, 0.09), reaction_delay=Span(0.05, 0.15), step_model=("at_rest",),
        patch_length=Span(0.3, 0.35), duration=1.0,
    )  # fmt: skip
    case = spec.cases()[case_index]
    config = case_config(spec, case)
    result = run_scenario(config)
    t, x, mode = _onset(result)
    f = forecast_first_step(config, t, x, mode)
    steps = result.events_of("recovery_step")
    assert f.needed == bool(steps)
    if not steps:
        return
    step = steps[0]
    assert f.t == pytest.approx(step["t"], abs=1e-6)
    assert list(f.state) == pytest.approx([step[k] for k in ("x_c", "x_c_dot", "x_f", "x_f_dot")], abs=1e-6)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"t": math.nan}, "t"),
        ({"state": (0.0, math.inf, 0.0, 0.0)}, "state.x_c_dot"),
        ({"horizon": 0.0}, "horizon"),
        ({"horizon": -1.0}, "horizon"),
        ({"mode": "hover"}, "mode"),
        ({"mode": Mode.STICK, "state": (0.0, 1.0, 0.3, 0.2)}, "mode stick is inconsistent with x_f_dot"),
        ({"mode": Mode.SLIP_BACKWARD, "state": (0.0, 1.0, 0.3, 0.2)}, "inconsistent with x_f_dot"),
        ({"mode": Mode.SLIP_BACKWARD}, "the friction cone says is stick"),
        ({"state": (0.0, 1.0, 0.3)}, "state must be"),
        ({"state": "0,1,0,0"}, "state must be"),
        ({"u_r": math.nan}, "u_r"),
        ({"u_r": "0.01"}, "u_r"),
    ],
)
def test_bad_input_is_refused_by_name(kwargs, field):
    args = {"t": 0.0, "state": (0.0, 1.0, 0.3, 0.0), "mode": Mode.STICK, "horizon": 1.0, "u_r": 0.0} | kwargs
    with pytest.raises(ValueError, match=field):
        forecast_first_step(
            SCENARIOS["paper-example"], args["t"], args["state"], args["mode"], args["u_r"], horizon=args["horizon"]
        )


def test_the_held_input_is_saturated_like_the_plant_does():
    config = _slipping(0.05, 0.05)
    x = (0.0, 1.2, 0.35, 0.6)
    big = forecast_first_step(config, 0.0, x, Mode.SLIP_FORWARD, u_r=5.0)
    held = forecast_first_step(config, 0.0, x, Mode.SLIP_FORWARD, u_r=config.params.u_max)
    assert big == held


def test_configurations_without_a_sampled_closed_loop_are_refused():
    base = SCENARIOS["paper-example"]
    with pytest.raises(ValueError, match="control_period"):
        forecast_first_step(dataclasses.replace(base, control_period=None), 0.0, base.start(), Mode.STICK)
    ankle_only = dataclasses.replace(base, policy=RecoveryPolicy(steps_enabled=False))
    with pytest.raises(ValueError, match="steps enabled"):
        forecast_first_step(ankle_only, 0.0, base.start(), Mode.STICK)


def test_within_needs_a_positive_limit():
    with pytest.raises(ValueError, match="max_step"):
        StepForecast(needed=False, fell=False).within(0.0)


def test_reaching_grippy_ground_fast_stops_the_clock_and_the_walker_falls_first():
    """With 0.36 m of mu = 0.064 patch ahead, the foot reaches mu = 0.8 ground fast; there the
    slip-mode verdict is stable, the reaction clock stops, and the walker falls backward before it
    is fall-prone for a whole delay again. The forecast says so, and the exact engine agrees."""
    config = ScenarioConfig(
        name="grippy-ground", description="a fast slide onto grippy ground",
        terrain=Terrain(mu=0.8, patches=((-10.0, 0.36, 0.064),)), gait=None,
        initial_state=(-0.3, 1.2783, 0.0, 0.0), policy=RecoveryPolicy(reaction_delay=0.19), step_model="at_rest",
        duration=2.0,
    )  # fmt: skip
    f = forecast_first_step(config, 0.0, config.initial_state, Mode.SLIP_FORWARD)
    assert f.fell and not f.needed and not f.within(10.0)
    result = run_exact(config)
    assert result.outcome == "fell" and not result.events_of("recovery_step")
    assert result.events[-1]["delta"] < 0.0  # backward
    persisting = forecast_first_step(
        dataclasses.replace(config, terrain=Terrain(mu=0.064)), 0.0, config.initial_state, Mode.SLIP_FORWARD
    )
    assert persisting.needed and persisting.t < result.summary["duration"]  # on an endless patch it steps in time
