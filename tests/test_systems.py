"""RecoveryController, PeriodicGait, RegionClassifier and the diagram builder: structure, then behaviour.

The controller is checked against `policy.decide` (the pure decision it wraps) and against the
physics it promises (u_max when recoverable, the recovery landing when fall-prone, the reaction
delay counted in control ticks, the hysteresis memory); the classifier against `analysis`; the
gait against walking.regulating_landing and the closed-form orbit of nominal LIPM walking.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem, PortDataType
from pydrake.systems.primitives import ConstantVectorSource

from drake_slip import analysis, hybrid, policy, scenarios
from drake_slip.diagram import (
    DEFAULT_ACCURACY,
    DEFAULT_MAX_STEP,
    WalkerHandles,
    add_walker,
    build_diagram,
    make_simulator,
)
from drake_slip.hybrid import EventKind, WalkerState
from drake_slip.labels import Mode, Region
from drake_slip.params import Terrain, WalkerParams
from drake_slip.result import region_history
from drake_slip.systems import PeriodicGait, RecoveryController, RegionClassifier, TwoMassLipmPlant
from drake_slip.walking import GaitSpec, regulating_landing

P = WalkerParams()
R1 = (P.m1 + P.m2) / P.m1
W_N = math.sqrt(P.g / P.z_c)
W_S = math.sqrt(((P.m1 + P.m2) / P.m2) * P.g / P.z_c)
PERIOD = 1e-3  # default control period [s]
MODES = (Mode.STICK, Mode.SLIP_FORWARD, Mode.SLIP_BACKWARD)
PATCHY = Terrain(mu=0.8, patches=((1.0, 2.0, 0.1), (3.0, 4.0, 0.03)))
FOOTHOLDS = (0.5, 1.5, 3.5)  # [m]: mu 0.8, 0.1, 0.03 on PATCHY

# --- Tolerances -------------------------------------------------------------------------------
# The classifier and analysis evaluate the same float expressions (scalar vs array paths): a few ulps.
MARGIN_TOL = 1e-12  # [m]
# Heel-strike times [s]: RK3 localizes witnesses to ~0.3 x accuracy (docs/drake.md §1) = 3e-8 s at 1e-7;
# five strikes accumulate < 2e-7 s.
EVENT_TOL = 1e-6
# Sample-time events are at k * period exactly (float round-off).
TICK_TOL = 1e-9
# A stance start vs the nominal heel-strike state: the landing is computed from x_c_dot, which carries
# the integration error (~1e-8 m/s); delta+ = landing and delta_dot+ = x_c_dot.
NOMINAL_TOL = 1e-6
# The brief's convergence criterion for the disturbed gait [m, m/s].
RETURN_TOL = 1e-3
# Orbital energy after a regulating landing [m^2/s^2]: a square root squared again, O(1) numbers.
ENERGY_TOL = 1e-12


def _ports(system, kind):
    count = system.num_input_ports() if kind == "input" else system.num_output_ports()
    get = system.get_input_port if kind == "input" else system.get_output_port
    return {get(i).get_name(): get(i) for i in range(count)}


def _assert_vector_ports(system, kind, expected):
    ports = _ports(system, kind)
    assert set(ports) == set(expected), f"{kind} ports of {type(system).__name__}"
    for name, size in expected.items():
        assert ports[name].get_data_type() == PortDataType.kVectorValued, name
        assert ports[name].size() == size, name


def _state_counts(system):
    return system.num_continuous_states(), system.num_discrete_state_groups(), system.num_abstract_states()


def _consistent_state(rng, mode, x_f):
    """A (WalkerState) with the foot at x_f [m] and a foot velocity of the mode's sign."""
    speed = rng.uniform(0.05, 1.0)
    x_f_dot = {Mode.STICK: 0.0, Mode.SLIP_FORWARD: speed, Mode.SLIP_BACKWARD: -speed}[mode]
    delta, delta_dot = rng.uniform(-0.5, 0.5), rng.uniform(-1.5, 1.5)
    return WalkerState(x_f + delta, delta_dot + x_f_dot, x_f, x_f_dot)


# =============================================================================================
# Structure


def test_controller_ports_states_and_defaults():
    """RecoveryController: inputs state 4, contact_mode 1; outputs ankle_cop_offset 1, step_command 2,
    region 1; one 2-vector discrete memory [ankle_active, fall_prone_since] = [0, NaN]; paper, 1 ms."""
    dut = RecoveryController(params=P, terrain=Terrain())
    _assert_vector_ports(dut, "input", {"state": 4, "contact_mode": 1})
    _assert_vector_ports(dut, "output", {"ankle_cop_offset": 1, "step_command": 2, "region": 1})
    assert _state_counts(dut) == (0, 1, 0)
    memory = dut.CreateDefaultContext().get_discrete_state(0).CopyToVector()
    assert memory[0] == 0.0 and math.isnan(memory[1])
    assert dut.step_model == "paper"
    assert dut.control_period == 1e-3
    assert dut.policy == policy.RecoveryPolicy()


def test_controller_outputs_feed_through_its_inputs():
    """The controller's outputs depend directly on state and mode (the plant's hold breaks the loop)."""
    dut = RecoveryController(params=P, terrain=Terrain())
    for inp in ("state", "contact_mode"):
        for out in ("ankle_cop_offset", "step_command", "region"):
            assert dut.HasDirectFeedthrough(dut.GetInputPort(inp).get_index(), dut.GetOutputPort(out).get_index())


@pytest.mark.parametrize(
    "kwargs",
    [{"step_model": "hop"}, {"control_period": 0.0}, {"control_period": -1e-3}, {"control_period": math.nan}],
)
def test_controller_rejects_bad_arguments(kwargs):
    """A bad step_model or a non-positive control_period raises ValueError."""
    with pytest.raises(ValueError):
        RecoveryController(params=P, terrain=Terrain(), **kwargs)


def test_gait_ports_and_states():
    """PeriodicGait: input state 4; outputs step_trigger 1 (constant: no feedthrough), step_landing 1; stateless."""
    dut = PeriodicGait(params=P)
    _assert_vector_ports(dut, "input", {"state": 4})
    _assert_vector_ports(dut, "output", {"step_trigger": 1, "step_landing": 1})
    assert _state_counts(dut) == (0, 0, 0)
    assert dut.spec == GaitSpec()
    state = dut.GetInputPort("state").get_index()
    assert not dut.HasDirectFeedthrough(state, dut.GetOutputPort("step_trigger").get_index())
    assert dut.HasDirectFeedthrough(state, dut.GetOutputPort("step_landing").get_index())


def test_classifier_ports_and_states():
    """RegionClassifier: inputs state 4, contact_mode 1; outputs region 1, region_pair 2, nine_set 1, margins 2."""
    dut = RegionClassifier(params=P, terrain=Terrain())
    _assert_vector_ports(dut, "input", {"state": 4, "contact_mode": 1})
    _assert_vector_ports(dut, "output", {"region": 1, "region_pair": 2, "nine_set": 1, "margins": 2})
    assert _state_counts(dut) == (0, 0, 0)


def _edges(diagram):
    """Connections as {(source system, output port, destination system, input port)} by name."""
    return {
        (src.get_name(), src.get_output_port(o).get_name(), dst.get_name(), dst.get_input_port(i).get_name())
        for (dst, i), (src, o) in diagram.connection_map().items()
    }


LOOP_EDGES = {
    ("plant", "state", "classifier", "state"),
    ("plant", "contact_mode", "classifier", "contact_mode"),
    ("plant", "state", "controller", "state"),
    ("plant", "contact_mode", "controller", "contact_mode"),
    ("controller", "ankle_cop_offset", "plant", "ankle_cop_offset"),
    ("controller", "step_command", "plant", "step_command"),
}
GAIT_EDGES = {
    ("plant", "state", "gait", "state"),
    ("gait", "step_trigger", "plant", "step_trigger"),
    ("gait", "step_landing", "plant", "step_landing"),
}
LOG_EDGES = {("plant", name, f"log_{name}", "data") for name in ("state", "contact_mode", "applied_cop_offset")}
CLASSIFIER_LOG_EDGES = {("classifier", name, f"log_{name}", "data") for name in ("region", "margins")}


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({}, LOOP_EDGES | LOG_EDGES),
        ({"gait": GaitSpec()}, LOOP_EDGES | GAIT_EDGES | LOG_EDGES),
        ({"gait": GaitSpec(), "log_classifier": True}, LOOP_EDGES | GAIT_EDGES | LOG_EDGES | CLASSIFIER_LOG_EDGES),
        (
            {"constant_ankle": 0.01},
            {edge for edge in LOOP_EDGES if "controller" not in edge}
            | {("ankle", "y0", "plant", "ankle_cop_offset")}
            | LOG_EDGES,
        ),
    ],
    ids=("closed-loop", "walking", "walking-logged", "open-loop"),
)
def test_build_diagram_wiring(kwargs, expected):
    """build_diagram connects exactly these ports by name, and its handles name the systems by role."""
    diagram, handles = build_diagram(params=P, **kwargs)
    assert _edges(diagram) == expected
    assert isinstance(handles, WalkerHandles)
    assert isinstance(handles.plant, TwoMassLipmPlant) and handles.plant.get_name() == "plant"
    assert isinstance(handles.classifier, RegionClassifier)
    assert (handles.controller is None) == ("constant_ankle" in kwargs)
    assert (handles.gait is None) == ("gait" not in kwargs)
    logged = {"state", "contact_mode", "applied_cop_offset"} | (
        {"region", "margins"} if kwargs.get("log_classifier") else set()
    )
    assert set(handles.loggers) == logged
    assert handles.plant.step_model == "paper" and handles.plant.control_period == 1e-3


@pytest.mark.parametrize(
    "kwargs",
    [
        {"constant_ankle": 0.0, "policy": policy.RecoveryPolicy()},
        {"constant_ankle": 0.0, "gait": GaitSpec()},
        {"constant_ankle": math.nan},
    ],
)
def test_build_diagram_rejects_open_loop_with_closed_loop_parts(kwargs):
    """constant_ankle excludes policy and gait, and must be finite: ValueError."""
    with pytest.raises(ValueError):
        build_diagram(**kwargs)


@pytest.mark.parametrize("gait", [None, GaitSpec()], ids=("standing", "walking"))
def test_add_walker_without_controller_leaves_the_plant_inputs_free(gait):
    """add_walker(controller=False) into a caller's builder: no controller, the plant's ankle and
    step inputs unconnected (the gait's two connected when there is a gait), the walker's own
    edges and loggers otherwise; make_simulator runs it (u_r = 0, no steps)."""
    builder = DiagramBuilder()
    handles = add_walker(builder, params=P, gait=gait, controller=False)
    assert handles.controller is None and (handles.gait is None) == (gait is None)
    free = {"ankle_cop_offset", "step_command"} | ({"step_trigger", "step_landing"} if gait is None else set())
    for name in ("ankle_cop_offset", "step_command", "step_trigger", "step_landing"):
        assert builder.IsConnectedOrExported(handles.plant.GetInputPort(name)) == (name not in free), name
    diagram = builder.Build()
    expected = {edge for edge in LOOP_EDGES if "controller" not in edge} | LOG_EDGES
    assert _edges(diagram) == expected | (GAIT_EDGES if gait is not None else set())
    simulator = make_simulator(diagram, handles)
    context = handles.plant.GetMyContextFromRoot(simulator.get_context())
    handles.plant.set_state(context, x_c=0.0, x_c_dot=0.1, x_f=0.0)
    simulator.AdvanceTo(0.05)
    assert handles.plant.get_events(context) == ()
    assert handles.loggers["applied_cop_offset"].FindLog(simulator.get_context()).data().max() == 0.0


@pytest.mark.parametrize("name", ["paper-example", "open-loop-ankle"])
def test_build_diagram_is_add_walker_in_a_new_builder(name):
    """A scenario run through build_diagram (run_scenario) and through add_walker into a caller's
    builder, with the caller's own open-loop source: the same result JSON."""
    from drake_slip.result import build_result

    config = {c.name: c for c in (*scenarios.SCENARIOS.values(), *scenarios.DIAGRAM_CONFIGURATIONS.values())}[name]
    config = dataclasses.replace(config, duration=min(config.duration, 1.5))
    expected = scenarios.run_scenario(config)
    builder = DiagramBuilder()
    open_loop = config.constant_ankle is not None
    handles = add_walker(
        builder, params=config.params, terrain=config.terrain, step_model=config.step_model,
        control_period=config.control_period, policy=None if open_loop else config.policy,
        gait=None if open_loop else config.gait, controller=not open_loop, max_reach=config.max_reach,
    )  # fmt: skip
    if open_loop:
        source = builder.AddSystem(ConstantVectorSource([config.constant_ankle]))
        builder.Connect(source.get_output_port(), handles.plant.GetInputPort("ankle_cop_offset"))
    simulator = make_simulator(builder.Build(), handles, accuracy=config.accuracy)
    context = handles.plant.GetMyContextFromRoot(simulator.get_mutable_context())
    x_c, x_c_dot, x_f, x_f_dot = config.start()
    handles.plant.set_state(context, x_c=x_c, x_c_dot=x_c_dot, x_f=x_f, x_f_dot=x_f_dot)
    simulator.AdvanceTo(config.duration)
    got = build_result(config, handles, simulator.get_context(), message="")
    assert got.to_json() == expected.to_json()
    assert expected.events  # the runs did something to compare


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"builder": None}, "builder"),
        ({"controller": 1}, "controller"),
        ({"controller": False, "policy": policy.RecoveryPolicy()}, "policy"),
        ({"gait": "walk"}, "gait"),
        ({"max_reach": 0.0}, "max_reach"),
    ],
)
def test_add_walker_refuses_bad_arguments(kwargs, field):
    """A builder that is not a DiagramBuilder, a non-bool controller, a policy without the
    controller, a gait that is not a GaitSpec, a non-positive max_reach: ValueError naming it."""
    kwargs = {"builder": DiagramBuilder(), **kwargs}
    with pytest.raises(ValueError, match=field):
        add_walker(kwargs.pop("builder"), **kwargs)


def test_make_simulator_sets_rk3_accuracy_on_integrator_and_context():
    """make_simulator: RK3 with the accuracy on both the integrator and the Context (docs/drake.md §0.1)."""
    diagram, handles = build_diagram()
    simulator = make_simulator(diagram, handles)
    integrator = simulator.get_integrator()
    assert type(integrator).__name__ == "RungeKutta3Integrator"
    assert integrator.get_target_accuracy() == DEFAULT_ACCURACY
    assert simulator.get_context().get_accuracy() == DEFAULT_ACCURACY
    assert integrator.get_maximum_step_size() == DEFAULT_MAX_STEP
    simulator = make_simulator(diagram, handles, accuracy=1e-5, max_step=0.002)
    assert simulator.get_integrator().get_target_accuracy() == 1e-5
    assert simulator.get_context().get_accuracy() == 1e-5
    assert simulator.get_integrator().get_maximum_step_size() == 0.002


@pytest.mark.parametrize("kwargs", [{"accuracy": 0.0}, {"max_step": -0.01}, {"max_reach": 0.0}, {"accuracy": math.nan}])
def test_make_simulator_rejects_non_positive_settings(kwargs):
    """Non-positive (or NaN) accuracy, max_step or max_reach raise ValueError."""
    diagram, handles = build_diagram()
    with pytest.raises(ValueError):
        make_simulator(diagram, handles, **kwargs)


def test_a_state_no_longer_finite_ends_the_run_at_the_next_sample():
    """make_simulator's plant ends the run with a 'diverged' termination at the first sample that finds
    the state not finite (here the state is made so behind set_state's back), and the plant's
    max_event_rate in the Context is make_simulator's."""
    from drake_slip.errors import DIVERGED

    diagram, handles = build_diagram(params=P, terrain=Terrain(mu=0.8), constant_ankle=0.0)
    simulator = make_simulator(diagram, handles, max_event_rate=7.0)
    context = handles.plant.GetMyContextFromRoot(simulator.get_mutable_context())
    assert context.get_numeric_parameter(0).GetAtIndex(0) == 7.0
    context.SetContinuousState([0.0, math.nan, 0.1, 0.0])
    status = simulator.AdvanceTo(1.0)
    assert status.reason() == status.ReturnReason.kReachedTerminationCondition
    assert status.message().startswith(f"{DIVERGED}: the state is not finite")
    assert simulator.get_context().get_time() == 0.0


def test_control_samples_that_change_nothing_leave_the_context_as_it_is():
    """Walking on grippy ground, the plant's and the controller's samples change nothing (u_r = 0, the
    memory stays), so Drake applies an unrestricted update only at the heel strikes, not at each of
    the 1000 samples per second."""
    config = scenarios.scenario("walking", duration=2.0)
    diagram, handles = scenarios.build_for(config)
    simulator = make_simulator(diagram, handles)
    context = handles.plant.GetMyContextFromRoot(simulator.get_mutable_context())
    x_c, x_c_dot, x_f, x_f_dot = config.start()
    handles.plant.set_state(context, x_c=x_c, x_c_dot=x_c_dot, x_f=x_f, x_f_dot=x_f_dot)
    simulator.AdvanceTo(config.duration)
    strikes = handles.plant.get_events(context)
    assert [e.kind for e in strikes] == [EventKind.HEEL_STRIKE] * 3
    assert simulator.get_num_unrestricted_updates() == len(strikes)


def _crossing(d0: float, v0: float, level: float) -> float:
    """The time [s] the sticking walker's delta(t) (analysis.trajectory) reaches `level`, by brentq."""
    from scipy.optimize import brentq

    return brentq(lambda t: float(analysis.trajectory(d0, v0, t, P, Mode.STICK, 0.8)[0]) - level, 0.0, 5.0, xtol=1e-13)


def _open_loop_run(x_c, x_c_dot, max_reach, duration=5.0):
    """The plant alone (u_r = 0, sticking on mu = 0.8) from (x_c, x_c_dot) over a foot at 0:
    (status, time, plant, context)."""
    diagram, handles = build_diagram(params=P, terrain=Terrain(mu=0.8), constant_ankle=0.0, max_reach=max_reach)
    simulator = make_simulator(diagram, handles)
    context = handles.plant.GetMyContextFromRoot(simulator.get_context())
    handles.plant.set_state(context, x_c=x_c, x_c_dot=x_c_dot, x_f=0.0)
    status = simulator.AdvanceTo(duration)
    return status, simulator.get_context().get_time(), handles.plant, context


def test_leaving_the_reach_behind_the_foot_is_a_fall_at_its_exact_time():
    """Falling backward: the reach witness ends the run where delta reaches -max_reach (closed form,
    within 1e-7 s), with a FALL record at that instant and a 'fell' termination."""
    max_reach = 0.4
    status, t_end, plant, context = _open_loop_run(-0.1, -0.2, max_reach)
    assert status.reason() == status.ReturnReason.kReachedTerminationCondition
    assert status.message().startswith("fell:")
    assert abs(t_end - _crossing(-0.1, -0.2, -max_reach)) < 1e-7
    (fall,) = plant.get_events(context)
    assert fall.kind is EventKind.FALL and fall.t == t_end
    assert abs(fall.before.delta + max_reach) < 1e-7


def test_leaving_the_reach_ahead_of_the_foot_is_forward_progress_not_a_fall():
    """Moving forward past the foot: the run ends where delta reaches +max_reach (closed form, within
    1e-7 s) with a 'forward progress' termination and no event; the scenario's outcome is not 'fell'."""
    max_reach = 0.4
    status, t_end, plant, context = _open_loop_run(0.0, 0.3, max_reach)
    assert status.reason() == status.ReturnReason.kReachedTerminationCondition
    assert status.message().startswith(hybrid.PROGRESS), status.message()
    assert abs(t_end - _crossing(0.0, 0.3, max_reach)) < 1e-7
    assert plant.get_events(context) == ()
    assert abs(plant.get_state(context).delta - max_reach) < 1e-7


def test_a_state_set_beyond_the_reach_ends_the_run_at_the_first_sample():
    """A state set beyond the reach: behind the foot (or ahead, moving back) a fall at t = 0; ahead
    and moving forward forward progress at t = 0."""
    for x_c, x_c_dot, fell in ((-0.5, 0.0, True), (0.5, -0.1, True), (0.5, 0.1, False)):
        status, t_end, plant, context = _open_loop_run(x_c, x_c_dot, 0.4)
        assert t_end == 0.0 and status.reason() == status.ReturnReason.kReachedTerminationCondition
        assert [e.kind for e in plant.get_events(context)] == ([EventKind.FALL] if fell else [])
        assert status.message().startswith("fell:" if fell else hybrid.PROGRESS)


def test_a_step_that_lands_beyond_the_reach_is_a_fall_at_that_instant():
    """A recovery step limited to nothing cannot help; a step landing beyond the reach, even ahead
    and moving forward, is a fall at the step's sample (recovery_step then fall, at one time)."""

    class StepOnceAt(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareVectorOutputPort(
                "step", 2, lambda c, out: out.SetFromVector([1.0 if abs(c.get_time() - 0.005) < 1e-9 else 0.0, 0.5])
            )

    builder = DiagramBuilder()
    plant = builder.AddSystem(TwoMassLipmPlant(params=P, terrain=Terrain(mu=0.8), max_reach=0.4))
    ankle = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(ankle.get_output_port(), plant.GetInputPort("ankle_cop_offset"))
    builder.Connect(builder.AddSystem(StepOnceAt()).get_output_port(), plant.GetInputPort("step_command"))
    simulator = make_simulator(builder.Build(), WalkerHandles(plant, None, None, None, {}))
    context = plant.GetMyContextFromRoot(simulator.get_context())
    plant.set_state(context, x_c=0.0, x_c_dot=0.3, x_f=0.0)
    status = simulator.AdvanceTo(1.0)
    assert status.message().startswith("fell:")
    events = plant.get_events(context)
    assert [e.kind for e in events] == [EventKind.RECOVERY_STEP, EventKind.FALL]
    assert events[0].t == events[1].t == simulator.get_context().get_time()
    assert abs(events[1].after.delta - 0.5) < 1e-12


def test_max_reach_belongs_to_the_plant():
    """max_reach is validated by the plant; make_simulator refuses a max_reach that is not the plant's."""
    for bad in (0.0, -0.6, math.nan, math.inf, "0.6"):
        with pytest.raises(ValueError, match="max_reach"):
            TwoMassLipmPlant(params=P, max_reach=bad)
    diagram, handles = build_diagram(max_reach=0.5)
    assert handles.plant.max_reach == 0.5
    make_simulator(diagram, handles, max_reach=0.5)  # the same: accepted
    with pytest.raises(ValueError, match="max_reach must equal the plant's"):
        make_simulator(diagram, handles, max_reach=0.6)


# =============================================================================================
# RecoveryController behaviour


def _controller(policy_=None, step_model="paper", terrain=PATCHY):
    dut = RecoveryController(params=P, terrain=terrain, policy=policy_, step_model=step_model)
    return dut, dut.CreateDefaultContext()


def _outputs(dut, context):
    return (
        dut.GetOutputPort("ankle_cop_offset").Eval(context)[0],
        dut.GetOutputPort("step_command").Eval(context).copy(),
        Region(int(dut.GetOutputPort("region").Eval(context)[0])),
    )


@pytest.mark.parametrize("step_model", ("paper", "at_rest"))
@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.label)
def test_controller_follows_the_recovery_policy(mode, step_model):
    """Fresh memory, fixed inputs: stable -> u_r 0 and no step; recoverable -> u_max, no step; fall-prone ->
    u_max and step_command [1, policy.recovery_landing], a step that lands stable; always policy.decide."""
    rng = np.random.default_rng(11 + 3 * int(mode) + (step_model == "at_rest"))
    pol = policy.RecoveryPolicy()
    dut, context = _controller(step_model=step_model)
    seen = set()
    for x_f in FOOTHOLDS:
        for _ in range(40):
            x = _consistent_state(rng, mode, x_f)
            dut.GetInputPort("state").FixValue(context, list(x))
            dut.GetInputPort("contact_mode").FixValue(context, [float(mode)])
            u_r, step, region = _outputs(dut, context)
            mu = PATCHY.mu_at(x_f)
            assert region is analysis.classify(x.delta, x.delta_dot, P, mode, mu)
            seen.add(region)
            if region is Region.STABLE:
                assert u_r == 0.0
                np.testing.assert_array_equal(step, [0.0, 0.0])
            elif region is Region.RECOVERABLE:
                assert u_r == P.u_max
                np.testing.assert_array_equal(step, [0.0, 0.0])
            else:
                assert u_r == P.u_max
                landing = policy.recovery_landing(pol, P, PATCHY, step_model, x, mode, P.u_max)
                np.testing.assert_array_equal(step, [1.0, landing])
                # And that step recovers: the walker lands stable in the mode it lands in (docs/model.md §3.6).
                after, mode_after = hybrid.step_reset(x, mode, landing, step_model, recovery=True)
                mu_after = PATCHY.mu_at(after.x_f)
                if mode_after is Mode.STICK:
                    mode_after = analysis.mode_at_rest(after.delta, P.u_max, P, mu_after)
                assert analysis.classify(after.delta, after.delta_dot, P, mode_after, mu_after) is Region.STABLE
            decision = policy.decide(pol, P, PATCHY, step_model, x, mode, 0.0, policy.Memory())
            assert (u_r, tuple(step), region) == (decision.u_r, tuple(decision.step), decision.region)
    assert seen == set(Region), "the grid must visit every region"


def test_controller_tracks_the_desired_state_when_stable():
    """With a desired_state the stable-region output is policy.decide's clipped tracking law (14)/(15)."""
    pol = policy.RecoveryPolicy(desired_state=(0.0, 0.6))
    dut, context = _controller(policy_=pol, terrain=Terrain(mu=0.8))
    rng = np.random.default_rng(5)
    tracked = 0
    for _ in range(60):
        x = _consistent_state(rng, Mode.STICK, 0.0)
        dut.GetInputPort("state").FixValue(context, list(x))
        dut.GetInputPort("contact_mode").FixValue(context, [float(Mode.STICK)])
        u_r, _, region = _outputs(dut, context)
        decision = policy.decide(pol, P, Terrain(mu=0.8), "paper", x, Mode.STICK, 0.0, policy.Memory())
        assert u_r == decision.u_r
        assert abs(u_r) <= P.u_max
        if region is Region.STABLE and u_r != 0.0:
            tracked += 1
            control = analysis.tracking_control(x.delta, x.delta_dot, 0.0, 0.6, P, Mode.STICK, 0.8)
            assert control.reaches
            assert u_r == min(max(control.u_r, -P.u_max), P.u_max)
    assert tracked > 0


def _run_ticks(dut, inputs):
    """Simulate the controller alone; inputs[k] = (state, mode) fixed for the tick at k * PERIOD.
    Returns the outputs the plant samples at each tick (computed from the pre-update Context)."""
    simulator = Simulator(dut)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    sampled = []
    for k, (x, mode) in enumerate(inputs):
        dut.GetInputPort("state").FixValue(context, list(x))
        dut.GetInputPort("contact_mode").FixValue(context, [float(mode)])
        if k:
            simulator.AdvanceTo(k * PERIOD)  # the tick at k * PERIOD is now pending
        sampled.append(_outputs(dut, context))
        simulator.AdvanceTo((k + 0.5) * PERIOD)  # runs that tick with these inputs
    return sampled, context


def _stick_state(m_rs, delta=-0.1):
    """A sticking state with divergent margin m_rs = delta + delta_dot/omega_n [m]."""
    return WalkerState(delta, W_N * (m_rs - delta), 0.0, 0.0)


def test_reaction_delay_counts_from_the_detection_tick():
    """Fall-prone first seen at the 2 ms tick with a 3.5 ms delay: no step is requested before the first
    tick >= 5.5 ms, and one is at the 6 ms tick, with u_max meanwhile; the memory keeps the detection time."""
    delay = 0.0035
    dut, _ = _controller(policy_=policy.RecoveryPolicy(reaction_delay=delay), terrain=Terrain(mu=0.8))
    stable, fall_prone = _stick_state(0.02), _stick_state(-0.2)
    assert analysis.classify(fall_prone.delta, fall_prone.delta_dot, P, Mode.STICK, 0.8) is Region.FALL_PRONE
    inputs = [(stable, Mode.STICK)] * 2 + [(fall_prone, Mode.STICK)] * 5  # ticks 0..6 ms
    sampled, context = _run_ticks(dut, inputs)
    for k, (u_r, step, region) in enumerate(sampled):
        t = k * PERIOD
        if k < 2:
            assert (u_r, region) == (0.0, Region.STABLE)
        else:
            assert (u_r, region) == (P.u_max, Region.FALL_PRONE)
        assert (step[0] == 1.0) == (t >= 2 * PERIOD + delay), f"tick {t} s"
    assert context.get_discrete_state(0).GetAtIndex(1) == pytest.approx(2 * PERIOD, abs=TICK_TOL)


def test_reaction_delay_in_closed_loop_steps_at_the_first_tick_past_it():
    """Plant + controller, fall-prone from t = 0 with a 3.5 ms delay: one recovery step, at the 4 ms sample."""
    diagram, handles = build_diagram(
        params=P, terrain=Terrain(mu=0.8), policy=policy.RecoveryPolicy(reaction_delay=0.0035)
    )
    simulator = make_simulator(diagram, handles)
    context = handles.plant.GetMyContextFromRoot(simulator.get_context())
    x = _stick_state(-0.2)
    handles.plant.set_state(context, x_c=x.x_c, x_c_dot=x.x_c_dot, x_f=x.x_f)
    simulator.AdvanceTo(0.0095)
    events = handles.plant.get_events(context)
    assert [e.kind for e in events] == [EventKind.RECOVERY_STEP]
    assert events[0].t == pytest.approx(0.004, abs=TICK_TOL)
    after = events[0].after
    assert analysis.classify(after.delta, after.delta_dot, P, events[0].mode_after, 0.8) is Region.STABLE


def test_max_step_length_bounds_the_recovery_in_closed_loop():
    """A stick state needing a 0.52 m step, with max_step_length 0.2 m: one step of at most 0.2 m within
    20 ms, not a 0.2 m step every millisecond until the foot has moved the whole way."""
    max_step = 0.2
    diagram, handles = build_diagram(
        params=P, terrain=Terrain(mu=0.8), policy=policy.RecoveryPolicy(max_step_length=max_step), max_reach=5.0
    )
    simulator = make_simulator(diagram, handles)
    context = handles.plant.GetMyContextFromRoot(simulator.get_context())
    x = _stick_state(-0.5)
    assert analysis.recovery_step(x.delta, x.delta_dot, P, Mode.STICK, 0.8) > 2 * max_step
    handles.plant.set_state(context, x_c=x.x_c, x_c_dot=x.x_c_dot, x_f=x.x_f)
    simulator.AdvanceTo(0.02)
    steps = [e for e in handles.plant.get_events(context) if e.kind is EventKind.RECOVERY_STEP]
    assert len(steps) == 1
    assert abs(steps[0].after.x_f - x.x_f) <= max_step + TICK_TOL


def test_bang_bang_hysteresis_memory_persists_across_ticks():
    """Once on (m_rs <= 0), u_max stays on while 0 < m_rs <= hysteresis, switches off only past it, and
    stays off at the same 0 < m_rs <= hysteresis until the state is unstable again (docs/model.md §3.5)."""
    h = policy.RecoveryPolicy().hysteresis
    dut, _ = _controller(terrain=Terrain(mu=0.8))
    inside = 0.4 * h  # stable, but within the hysteresis band
    sequence = [-0.001, inside, inside, 2 * h, inside, inside, -0.001, inside]
    expected = [P.u_max, P.u_max, P.u_max, 0.0, 0.0, 0.0, P.u_max, P.u_max]
    sampled, _ = _run_ticks(dut, [(_stick_state(m), Mode.STICK) for m in sequence])
    assert [u for u, _, _ in sampled] == expected
    # The region label itself has no memory.
    assert [r for _, _, r in sampled] == [Region.RECOVERABLE if m <= 0 else Region.STABLE for m in sequence]


# =============================================================================================
# RegionClassifier behaviour


def test_classifier_outputs_match_analysis():
    """region, region_pair, nine_set and margins equal analysis for the mode and the mu under the foot."""
    rng = np.random.default_rng(3)
    dut = RegionClassifier(params=P, terrain=PATCHY)
    context = dut.CreateDefaultContext()
    for mode in MODES:
        for x_f in FOOTHOLDS:
            mu = PATCHY.mu_at(x_f)
            for _ in range(20):
                x = _consistent_state(rng, mode, x_f)
                dut.GetInputPort("state").FixValue(context, list(x))
                dut.GetInputPort("contact_mode").FixValue(context, [float(mode)])
                d, v = x.delta, x.delta_dot
                assert dut.GetOutputPort("region").Eval(context)[0] == analysis.classify(d, v, P, mode, mu)
                np.testing.assert_array_equal(
                    dut.GetOutputPort("region_pair").Eval(context),
                    [analysis.classify(d, v, P, Mode.STICK, mu), analysis.classify(d, v, P, Mode.SLIP_FORWARD, mu)],
                )
                assert dut.GetOutputPort("nine_set").Eval(context)[0] == analysis.nine_set(d, v, P, mu)
                np.testing.assert_allclose(
                    dut.GetOutputPort("margins").Eval(context),
                    analysis.margins(d, v, P, mode, mu),
                    rtol=0,
                    atol=MARGIN_TOL,
                )


def test_classifier_log_matches_analysis_along_a_slip_run():
    """paper-example for 2 s: at every logged sample the logged region and margins equal analysis.classify
    and analysis.margins of the logged state and mode (mu at x_f); result.region_history agrees."""
    config = scenarios.scenario("paper-example")
    diagram, handles = build_diagram(
        params=config.params,
        terrain=config.terrain,
        step_model=config.step_model,
        control_period=config.control_period,
        policy=config.policy,
        gait=config.gait,
        log_classifier=True,
    )
    simulator = make_simulator(diagram, handles, accuracy=config.accuracy, max_reach=config.max_reach)
    root = simulator.get_mutable_context()
    plant_context = handles.plant.GetMyContextFromRoot(root)
    x_c, x_c_dot, x_f, x_f_dot = config.start()
    handles.plant.set_state(plant_context, x_c=x_c, x_c_dot=x_c_dot, x_f=x_f, x_f_dot=x_f_dot)
    simulator.AdvanceTo(2.0)
    logs = {name: logger.FindLog(root) for name, logger in handles.loggers.items()}
    times = logs["state"].sample_times()
    for name in ("contact_mode", "region", "margins"):
        np.testing.assert_array_equal(logs[name].sample_times(), times)
    states, modes = logs["state"].data(), logs["contact_mode"].data()
    delta, delta_dot = states[0] - states[2], states[1] - states[3]
    mode_ids = modes[0].astype(np.int64)
    mu = config.terrain.mu_at(states[2])
    assert {Mode.STICK, Mode.SLIP_FORWARD} <= set(mode_ids.tolist()), "the run must slip"
    np.testing.assert_array_equal(logs["region"].data()[0], analysis.classify(delta, delta_dot, P, mode_ids, mu))
    np.testing.assert_allclose(
        logs["margins"].data(), np.array(analysis.margins(delta, delta_dot, P, mode_ids, mu)), rtol=0, atol=MARGIN_TOL
    )
    np.testing.assert_array_equal(region_history(states, modes, config), logs["region"].data())
    assert EventKind.SLIP_ONSET in [e.kind for e in handles.plant.get_events(plant_context)]


# =============================================================================================
# PeriodicGait behaviour


@pytest.mark.parametrize("spec", (GaitSpec(), GaitSpec(step_length=0.5, speed=0.8, max_step_length=0.7)))
def test_gait_trigger_is_half_step_and_landing_restores_nominal_energy(spec):
    """step_trigger = step_length/2; step_landing = regulating_landing(x_c_dot): the next stance then has the
    nominal orbital energy delta_dot^2 - omega_n^2 delta^2 (deadbeat), unless clipped to max_step_length
    (too fast) or to landing under the CoM (too slow); the stance foot's own speed plays no part."""
    dut = PeriodicGait(params=P, spec=spec)
    context = dut.CreateDefaultContext()
    energy = spec.orbital_energy(P)
    longest = spec.max_step_length - spec.half_step
    cases = {"regulated": 0, "too_fast": 0, "too_slow": 0}
    for x_c_dot, x_f_dot in zip(np.linspace(0.3, 3.0, 28), np.tile([0.0, -0.4, 0.3, 0.0], 7), strict=True):
        # A sliding stance foot changes delta_dot, not the landing: the new foot lands at rest, with x_c_dot.
        dut.GetInputPort("state").FixValue(context, [0.7, x_c_dot, 0.4, x_f_dot])
        assert dut.GetOutputPort("step_trigger").Eval(context)[0] == spec.half_step
        landing = dut.GetOutputPort("step_landing").Eval(context)[0]
        assert landing == regulating_landing(x_c_dot, P, spec)
        if x_c_dot**2 < energy:
            assert landing == 0.0
            cases["too_slow"] += 1
        elif x_c_dot**2 - energy > (W_N * longest) ** 2:
            assert landing == pytest.approx(-longest, abs=ENERGY_TOL)
            cases["too_fast"] += 1
        else:
            assert x_c_dot**2 - (W_N * landing) ** 2 == pytest.approx(energy, abs=ENERGY_TOL)
            cases["regulated"] += 1
    assert min(cases.values()) > 0


def _walk(x_c_dot_scale, duration):
    """Walk on mu = 0.8 from just after a heel strike (CoM at x = 0) with x_c_dot scaled; the events and logs."""
    spec = GaitSpec()
    diagram, handles = build_diagram(params=P, terrain=Terrain(mu=0.8), gait=spec, log_classifier=True)
    simulator = make_simulator(diagram, handles)
    root = simulator.get_mutable_context()
    context = handles.plant.GetMyContextFromRoot(root)
    delta0, delta_dot0 = spec.heel_strike_state(P)
    handles.plant.set_state(context, x_c=0.0, x_c_dot=x_c_dot_scale * delta_dot0, x_f=-delta0)
    simulator.AdvanceTo(duration)
    logs = {name: logger.FindLog(root).data() for name, logger in handles.loggers.items()}
    return spec, handles.plant.get_events(context), logs


def test_nominal_walking_strikes_every_step_period_from_the_nominal_state():
    """From the nominal heel-strike state: heel strikes at k x step_period (1e-6 s), each stance starting at
    GaitSpec.heel_strike_state, sticking throughout, never fall-prone, no recovery step."""
    spec, events, logs = _walk(1.0, 5.5 * GaitSpec().step_period)
    assert [e.kind for e in events] == [EventKind.HEEL_STRIKE] * 5
    delta0, delta_dot0 = spec.heel_strike_state(P)
    for k, strike in enumerate(events, start=1):
        assert strike.t == pytest.approx(k * spec.step_period, abs=EVENT_TOL)
        assert strike.before.delta == pytest.approx(spec.half_step, abs=NOMINAL_TOL)
        assert strike.after.delta == pytest.approx(delta0, abs=NOMINAL_TOL)
        assert strike.after.delta_dot == pytest.approx(delta_dot0, abs=NOMINAL_TOL)
        assert strike.mode_after is Mode.STICK
    assert np.all(logs["contact_mode"] == float(Mode.STICK))
    assert not np.any(logs["region"] == float(Region.FALL_PRONE))
    assert np.all(logs["applied_cop_offset"] == 0.0)  # stable throughout: no ankle action


@pytest.mark.parametrize("scale", (1.2, 0.8))
def test_disturbed_walking_returns_to_the_nominal_heel_strike_state(scale):
    """With x_c_dot 20% off the nominal, the first regulating landing restores the nominal orbital energy and
    every stance from the second heel strike on starts at the nominal (delta, delta_dot) to 1e-3."""
    spec, events, logs = _walk(scale, 3.1)
    strikes = [e for e in events if e.kind is EventKind.HEEL_STRIKE]
    assert len(strikes) == len(events) >= 4  # nothing but heel strikes
    delta0, delta_dot0 = spec.heel_strike_state(P)
    first = strikes[0].after
    assert first.delta_dot**2 - (W_N * first.delta) ** 2 == pytest.approx(spec.orbital_energy(P), abs=NOMINAL_TOL)
    for strike in strikes[1:]:
        assert strike.after.delta == pytest.approx(delta0, abs=RETURN_TOL)
        assert strike.after.delta_dot == pytest.approx(delta_dot0, abs=RETURN_TOL)
    assert np.all(logs["contact_mode"] == float(Mode.STICK))
    assert not np.any(logs["region"] == float(Region.FALL_PRONE))
