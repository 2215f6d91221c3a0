"""The one place where the rigid-body walker's systems are wired, simulated and turned into a result.

`build_multibody_walker` wires the MultibodyPlant (`walker`), the HeightAndAnkleController, the
LipmStateAdapter and either the project's unchanged RecoveryController (closed loop) or a
constant CoP offset (open loop). `run_multibody(config)` runs a standing `ScenarioConfig` (stage
one: no gait, no recovery steps) and returns the same `SimulationResult` as
`scenarios.run_scenario`, its slip events read from the foot's motion (`events`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydrake.geometry import MeshcatVisualizer
from pydrake.multibody.meshcat import ContactVisualizer
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_slip.errors import SimulationError
from drake_slip.hybrid import EventKind, EventRecord, WalkerState, leave_reach
from drake_slip.multibody.adapter import LipmStateAdapter, ModeThresholds
from drake_slip.multibody.events import interpolate_state, slip_records
from drake_slip.multibody.height_and_ankle import HeightAndAnkleController, HeightGains
from drake_slip.multibody.walker import (
    ContactSettings,
    WalkerPlant,
    add_walker_plant,
    body_heights,
    coordinates,
    leapfrog_velocities,
    leg_geometry,
    lipm_states,
    set_lipm_state,
    start_leapfrog,
)
from drake_slip.params import Terrain, WalkerParams
from drake_slip.policy import RecoveryPolicy
from drake_slip.result import SimulationResult, result_from_records
from drake_slip.scenarios import ScenarioConfig
from drake_slip.systems import RecoveryController
from drake_slip.validation import require_finite, require_positive

MAX_FOOT_PITCH = 0.1  # [rad] a foot pitched further has tipped onto its heel or toe: the run stops


class MultibodyHandles(NamedTuple):
    """The systems of a built multibody walker, by role; None where a configuration has none."""

    walker: WalkerPlant
    low_level: HeightAndAnkleController
    adapter: LipmStateAdapter
    controller: RecoveryController | None
    loggers: dict  # "plant_state", "contact_mode", "applied_cop_offset" -> VectorLogSink
    visualizer: object | None = None  # MeshcatVisualizer (with a ContactVisualizer) when built with meshcat


def build_multibody_walker(
    *,
    params: WalkerParams | None = None,
    terrain: Terrain | None = None,
    contact: ContactSettings | None = None,
    policy: RecoveryPolicy | None = None,
    constant_ankle: float | None = None,
    control_period: float | None = 1e-3,
    thresholds: ModeThresholds | None = None,
    gains: HeightGains | None = None,
    meshcat=None,
):
    """Build the rigid-body walker Diagram; returns (diagram, MultibodyHandles).

    Closed loop (default): RecoveryController(policy) reads the adapter's ``state`` and
    ``contact_mode`` and commands the CoP offset; its ``step_command`` stays unconnected (stage one
    has no swing leg, so the policy must have steps_enabled=False). Open loop: ``constant_ankle``
    [m] is a constant CoP offset. Logged at every plant step: the plant's state, the estimated
    contact mode and the applied CoP offset. A `meshcat` (pydrake.geometry.Meshcat) adds Drake's
    own MeshcatVisualizer and ContactVisualizer.
    """
    params = params if params is not None else WalkerParams()
    terrain = terrain if terrain is not None else Terrain()
    builder = DiagramBuilder()
    walker = add_walker_plant(builder, params=params, terrain=terrain, contact=contact)
    plant = walker.plant
    low_level = builder.AddNamedSystem(
        "height_and_ankle", HeightAndAnkleController(walker, gains=gains, control_period=control_period)
    )
    adapter = builder.AddNamedSystem("adapter", LipmStateAdapter(walker, thresholds=thresholds))
    builder.Connect(plant.get_state_output_port(), low_level.GetInputPort("plant_state"))
    builder.Connect(plant.get_state_output_port(), adapter.GetInputPort("plant_state"))
    builder.Connect(low_level.GetOutputPort("actuation"), plant.get_actuation_input_port())

    controller = None
    if constant_ankle is not None:
        if policy is not None:
            raise ValueError("constant_ankle (open loop) excludes policy (closed loop)")
        source = builder.AddNamedSystem(
            "ankle", ConstantVectorSource([require_finite("constant_ankle", constant_ankle)])
        )
        builder.Connect(source.get_output_port(), low_level.GetInputPort("ankle_cop_offset"))
    else:
        policy = policy if policy is not None else RecoveryPolicy(steps_enabled=False)
        if not isinstance(policy, RecoveryPolicy):
            raise ValueError(f"policy must be a RecoveryPolicy or None, got {type(policy).__name__}")
        if policy.steps_enabled:
            raise ValueError(
                "policy.steps_enabled must be False: the multibody walker has no swing leg yet (stage one)"
            )
        controller = builder.AddNamedSystem(
            "controller",
            RecoveryController(params=params, terrain=terrain, policy=policy, control_period=control_period),
        )
        builder.Connect(adapter.GetOutputPort("state"), controller.GetInputPort("state"))
        builder.Connect(adapter.GetOutputPort("contact_mode"), controller.GetInputPort("contact_mode"))
        builder.Connect(controller.GetOutputPort("ankle_cop_offset"), low_level.GetInputPort("ankle_cop_offset"))

    logged = {
        "plant_state": plant.get_state_output_port(),
        "contact_mode": adapter.GetOutputPort("contact_mode"),
        "applied_cop_offset": low_level.GetOutputPort("applied_cop_offset"),
    }
    loggers = {}
    for name, port in logged.items():
        loggers[name] = LogVectorOutput(port, builder)
        loggers[name].set_name(f"log_{name}")
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, walker.scene_graph, meshcat)
        ContactVisualizer.AddToBuilder(builder, plant, meshcat)
    diagram = builder.Build()
    diagram.set_name("drake_slip_multibody_walker")
    return diagram, MultibodyHandles(walker, low_level, adapter, controller, loggers, visualizer)


def make_multibody_simulator(diagram, handles: MultibodyHandles, *, max_reach: float = 0.6) -> Simulator:
    """A Simulator with a monitor that ends the run when |delta| exceeds `max_reach` [m] (a fall, as
    diagram.make_simulator), the state is not finite, or the foot tips (|pitch| > MAX_FOOT_PITCH)."""
    max_reach = require_positive("max_reach", max_reach)
    simulator = Simulator(diagram)
    walker = handles.walker
    plant_context = walker.plant.GetMyContextFromRoot(simulator.get_context())
    c = coordinates(walker)

    def monitor(root_context):
        x = walker.plant.GetPositionsAndVelocities(plant_context)
        why = monitor_end(x, leg_geometry(x, c).delta, x[c.pitch], max_reach)
        return EventStatus.Succeeded() if why is None else EventStatus.ReachedTermination(diagram, why)

    simulator.set_monitor(monitor)
    return simulator


def monitor_end(x: np.ndarray, delta: float, pitch: float, max_reach: float) -> str | None:
    """Why a multibody run must stop now, or None: the plant state `x` is not finite, |delta| [m]
    exceeds `max_reach` [m] (end_of_run then applies the LIPM's reach rule), or the stance foot's
    `pitch` [rad] is beyond MAX_FOOT_PITCH (it tipped onto its heel or toe: a fall)."""
    if not np.isfinite(x).all():
        return "the multibody state is not finite"
    if abs(delta) > max_reach:
        return f"|delta| = {abs(delta):.3f} m exceeds the leg reach {max_reach} m"
    if abs(pitch) > MAX_FOOT_PITCH:
        return f"fell: the stance foot tipped (pitch {pitch:.3f} rad beyond {MAX_FOOT_PITCH} rad)"
    return None


def lipm_logs(handles: MultibodyHandles, root_context) -> dict:
    """The loggers' data as the LIPM's logs {name: (times [s], data)}: 'state' (4 x N) from the
    plant state (its velocities read at the step times, `walker.leapfrog_velocities`),
    'contact_mode' (estimated), 'applied_cop_offset', 'body_height' (the body above the ankle
    [m]) and 'foot_pitch' (about +y [rad]), each 1 x N."""
    logs = {}
    for name, logger in handles.loggers.items():
        log = logger.FindLog(root_context)
        logs[name] = (log.sample_times().copy(), log.data().copy())
    t, x = logs.pop("plant_state")
    c = coordinates(handles.walker)
    x = np.vstack([x[: c.nq], leapfrog_velocities(t, x[c.nq :])])
    logs["state"] = (t, lipm_states(x, c))
    logs["body_height"] = (t, body_heights(x, c))
    logs["foot_pitch"] = (t, -x[c.pitch].reshape(1, -1))
    return logs


def run_multibody(
    config,
    *,
    contact: ContactSettings | None = None,
    thresholds: ModeThresholds | None = None,
    gains: HeightGains | None = None,
) -> SimulationResult:
    """Simulate a standing `scenarios.ScenarioConfig` on the multibody walker (stage one).

    The config must have no gait and, in closed loop, a policy with steps disabled. The result
    is built like the LIPM's (`result.result_from_records`): the slip events are the slides of
    the logged foot motion (`events.slip_records` at the contact model's sliding speed), the
    logs are the LIPM's plus 'body_height' and 'foot_pitch'. A run the monitor ended is judged by
    the LIPM's reach rule (`end_of_run`): the CoM leaving the leg's reach behind the foot is a fall
    (a FALL record where |delta| reached config.max_reach, interpolated in the log), ahead of it
    moving forward forward progress; a tipped foot is a fall.
    """
    if not isinstance(config, ScenarioConfig):
        raise ValueError(f"config must be a ScenarioConfig, got {type(config).__name__}")
    if config.gait is not None:
        raise ValueError("config.gait must be None: the multibody walker stands on one foot (stage one)")
    contact = contact if contact is not None else ContactSettings()
    open_loop = config.constant_ankle is not None
    diagram, handles = build_multibody_walker(
        params=config.params, terrain=config.terrain, contact=contact,
        policy=None if open_loop else config.policy, constant_ankle=config.constant_ankle,
        control_period=config.control_period, thresholds=thresholds, gains=gains,
    )  # fmt: skip
    simulator = make_multibody_simulator(diagram, handles, max_reach=config.max_reach)
    context = simulator.get_mutable_context()
    walker = handles.walker
    plant_context = walker.plant.GetMyMutableContextFromRoot(context)
    x0 = config.start()
    set_lipm_state(walker, plant_context, WalkerState(*x0))
    handles.adapter.prime(handles.adapter.GetMyMutableContextFromRoot(context), x0[3])
    start_leapfrog(simulator, walker)
    simulator.Initialize()
    status = simulator.AdvanceTo(config.duration)
    ended = status.reason() == status.ReturnReason.kReachedTerminationCondition
    logs = lipm_logs(handles, context)
    times, states = logs["state"]
    records = slip_records(times, states, contact.sliding_speed, config.terrain, reversal_gap=2.0 * contact.time_step)
    if not np.isfinite(states[:, -1]).all():
        raise SimulationError(f"scenario {config.name}: the multibody simulation diverged (non-finite state)")
    t_end, end = context.get_time(), WalkerState(*(float(v) for v in states[:, -1]))
    message = ""
    if ended:
        final_mode = handles.adapter.estimate(handles.adapter.GetMyContextFromRoot(context))
        t_end, end, message = end_of_run(records, times, states, config, final_mode, t_end, end, status.message())
    return result_from_records(config, records, logs, end, t_end, message=message)


def end_of_run(records: list, times, states, config, mode, t_end: float, end: WalkerState, message: str):
    """(t_end [s], end state, termination message) of a run the monitor ended, with its FALL record
    appended to `records` as the LIPM's rule says (hybrid.leave_reach): where |delta| first reached
    config.max_reach, interpolated in the log, a fall behind the foot and forward progress ahead of
    it moving forward; a tipped foot is a fall where the monitor stopped."""
    t, x = _reach_crossing(times, states, config.max_reach, t_end, end)
    if abs(x.delta) >= config.max_reach * (1.0 - 1e-9):
        return t, x, leave_reach(t, x, mode, config.max_reach, config.terrain, records, reset=False)
    records.append(EventRecord(t_end, EventKind.FALL, end, mode, end, mode, config.terrain.mu_at(end.x_f)))
    return t_end, end, message


def _reach_crossing(times, states, max_reach: float, t_end: float, end: WalkerState):
    """Where |delta| first reached max_reach [m] in the log, linearly interpolated (the LIPM's exact
    fall instant, which the monitor sees only at the end of a step); (t_end, end) if it never did."""
    reach = np.abs(states[0] - states[2]) - max_reach
    beyond = np.nonzero(reach > 0.0)[0]
    if not beyond.size or beyond[0] == 0:
        return t_end, end
    k = beyond[0]
    s = -reach[k - 1] / (reach[k] - reach[k - 1])
    t = float(times[k - 1] + s * (times[k] - times[k - 1]))
    return t, interpolate_state(times, states, t)
