"""Stage two's wiring: the two-footed walker under the project's unchanged controllers, and its runs.

`add_biped_walker(builder, ...)` adds, like `diagram.add_walker` for the LIPM, the biped's
MultibodyPlant (`biped`), the StanceAdapter (`stance`: the stance foot from the contact forces,
the LIPM state and mode on it), the StanceLegController (`stance_leg`), the SwingFootController
(`swing`) and, with `controller=True`, the project's unchanged RecoveryController (paper or hybrid
policy, with the gait and the reach), its ``step_command`` driving the swing foot. A `meshcat` adds
Drake's own MeshcatVisualizer and ContactVisualizer and, beside them, the project's phase plane
(`systems.visualizer.WalkerVisualizer` fed by the adapter), the view following the walker.
`run_biped(config)` runs any `ScenarioConfig` (walking with heel strikes, recovery steps) and
returns the same `SimulationResult` as `scenarios.run_scenario`, its events read from the contact
state (`steps`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from pydrake.geometry import Cylinder, MeshcatVisualizer, Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import Adder, ConstantVectorSource, LogVectorOutput

from drake_slip.errors import SimulationError
from drake_slip.hybrid import EventKind, EventRecord, WalkerState, leave_reach
from drake_slip.multibody.adapter import ModeThresholds
from drake_slip.multibody.biped import BipedPlant, add_biped_plant, set_biped_state
from drake_slip.multibody.builder import monitor_end
from drake_slip.multibody.events import interpolate_state
from drake_slip.multibody.height_and_ankle import HeightGains
from drake_slip.multibody.stance import StanceAdapter
from drake_slip.multibody.stance_leg import StanceLegController
from drake_slip.multibody.steps import biped_records, stance_in_force
from drake_slip.multibody.swing import SwingFootController, SwingSettings
from drake_slip.multibody.walker import ContactSettings, leapfrog_velocities, start_leapfrog
from drake_slip.params import Terrain, WalkerParams
from drake_slip.policy import RecoveryPolicy
from drake_slip.result import SimulationResult, result_from_records
from drake_slip.scenarios import ScenarioConfig
from drake_slip.systems import RecoveryController
from drake_slip.systems.visualizer import WalkerVisualizer
from drake_slip.validation import require_finite, require_nonnegative, require_positive
from drake_slip.walking import GaitSpec

SWING_LEG = "/drake/biped/swing_leg"  # Meshcat path of the drawn swing leg (under "/drake": it follows the walker)
CONTACT_FORCES = ContactVisualizerParams(newtons_per_meter=1000.0, radius=0.006)  # the body's weight: a 0.69 m arrow
LOGGED = ("plant_state", "stance_foot", "contact_mode", "foot_normal_forces", "applied_cop_offset", "swing_plan")


class BipedHandles(NamedTuple):
    """The systems of a biped walker in a diagram, by role; None where a configuration has none."""

    biped: BipedPlant
    adapter: StanceAdapter
    stance_leg: StanceLegController
    swing: SwingFootController
    controller: RecoveryController | None
    loggers: dict  # LOGGED name -> VectorLogSink
    visualizer: object | None = None  # MeshcatVisualizer (with a ContactVisualizer and the phase plane)
    phase_plane: WalkerVisualizer | None = None


def add_biped_walker(
    builder: DiagramBuilder,
    *,
    params: WalkerParams | None = None,
    terrain: Terrain | None = None,
    gait: GaitSpec | None = None,
    policy: RecoveryPolicy | None = None,
    controller: bool = True,
    step_model: str = "paper",
    control_period: float = 1e-3,
    max_reach: float = 0.6,
    contact: ContactSettings | None = None,
    gains: HeightGains | None = None,
    thresholds: ModeThresholds | None = None,
    swing: SwingSettings | None = None,
    meshcat=None,
) -> BipedHandles:
    """Add the biped walker's systems to a caller's `builder`; returns their BipedHandles.

    With `controller` (the default) the RecoveryController with `policy` (its gait and leg reach
    `max_reach` [m], for the hybrid policy) drives the stance leg's ``ankle_cop_offset`` and the
    swing foot's ``step_command``; with controller=False both inputs stay free for the caller's own
    controller (unconnected: u_r = 0, no recovery steps). With a `gait` the swing foot makes its
    heel strikes; without one it hovers, ready for a recovery step. Logged at every plant step:
    LOGGED. Build, then `make_biped_simulator(diagram, handles)`, as `run_biped` does.
    """
    if not isinstance(builder, DiagramBuilder):
        raise ValueError(f"builder must be a pydrake DiagramBuilder, got {type(builder).__name__}")
    if not isinstance(controller, bool):
        raise ValueError(f"controller must be True or False, got {controller!r}")
    if policy is not None and not controller:
        raise ValueError("policy is the RecoveryController's: it needs controller=True")
    params = params if params is not None else WalkerParams()
    terrain = terrain if terrain is not None else Terrain()
    control_period = require_positive("control_period", control_period)
    biped = add_biped_plant(builder, params=params, terrain=terrain, contact=contact)
    plant = biped.plant
    adapter = builder.AddNamedSystem("adapter", StanceAdapter(biped, thresholds=thresholds))
    stance_leg = builder.AddNamedSystem(
        "stance_leg", StanceLegController(biped, gains=gains, control_period=control_period)
    )
    swing_foot = builder.AddNamedSystem(
        "swing", SwingFootController(biped, gait=gait, step_model=step_model, control_period=control_period,
                                     settings=swing),
    )  # fmt: skip
    for system in (adapter, stance_leg, swing_foot):
        builder.Connect(plant.get_state_output_port(), system.GetInputPort("plant_state"))
    builder.Connect(plant.get_contact_results_output_port(), adapter.GetInputPort("contact_results"))
    for system in (stance_leg, swing_foot):
        builder.Connect(adapter.GetOutputPort("stance_foot"), system.GetInputPort("stance_foot"))
    builder.Connect(adapter.GetOutputPort("state"), swing_foot.GetInputPort("state"))
    builder.Connect(adapter.GetOutputPort("contact_mode"), swing_foot.GetInputPort("contact_mode"))
    builder.Connect(stance_leg.GetOutputPort("applied_cop_offset"), swing_foot.GetInputPort("applied_cop_offset"))
    legs = builder.AddNamedSystem("legs", Adder(2, plant.num_velocities()))
    builder.Connect(stance_leg.GetOutputPort("generalized_force"), legs.get_input_port(0))
    builder.Connect(swing_foot.GetOutputPort("generalized_force"), legs.get_input_port(1))
    builder.Connect(legs.get_output_port(), plant.get_applied_generalized_force_input_port())

    recovery = None
    if controller:
        recovery = builder.AddNamedSystem(
            "controller",
            RecoveryController(params=params, terrain=terrain, policy=policy, step_model=step_model,
                               control_period=control_period, gait=gait, max_reach=max_reach),
        )  # fmt: skip
        builder.Connect(adapter.GetOutputPort("state"), recovery.GetInputPort("state"))
        builder.Connect(adapter.GetOutputPort("contact_mode"), recovery.GetInputPort("contact_mode"))
        builder.Connect(recovery.GetOutputPort("ankle_cop_offset"), stance_leg.GetInputPort("ankle_cop_offset"))
        builder.Connect(recovery.GetOutputPort("step_command"), swing_foot.GetInputPort("step_command"))

    ports = {
        "plant_state": plant.get_state_output_port(),
        "stance_foot": adapter.GetOutputPort("stance_foot"),
        "contact_mode": adapter.GetOutputPort("contact_mode"),
        "foot_normal_forces": adapter.GetOutputPort("foot_normal_forces"),
        "applied_cop_offset": stance_leg.GetOutputPort("applied_cop_offset"),
        "swing_plan": swing_foot.GetOutputPort("swing_plan"),
    }
    loggers = {}
    for name, port in ports.items():
        loggers[name] = LogVectorOutput(port, builder)
        loggers[name].set_name(f"log_{name}")

    visualizer = phase_plane = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, biped.scene_graph, meshcat)
        ContactVisualizer.AddToBuilder(builder, plant, meshcat, CONTACT_FORCES)
        phase_plane = builder.AddNamedSystem("phase_plane", WalkerVisualizer(meshcat=meshcat, params=params,
                                                                              terrain=terrain))  # fmt: skip
        builder.Connect(adapter.GetOutputPort("state"), phase_plane.GetInputPort("state"))
        builder.Connect(adapter.GetOutputPort("contact_mode"), phase_plane.GetInputPort("contact_mode"))
        builder.Connect(stance_leg.GetOutputPort("applied_cop_offset"), phase_plane.GetInputPort("applied_cop_offset"))
        follow = builder.AddNamedSystem("follow_walker", FollowWalker(biped, meshcat))
        builder.Connect(plant.get_state_output_port(), follow.GetInputPort("plant_state"))
        builder.Connect(adapter.GetOutputPort("stance_foot"), follow.GetInputPort("stance_foot"))
    return BipedHandles(biped, adapter, stance_leg, swing_foot, recovery, loggers, visualizer, phase_plane)


class FollowWalker(LeafSystem):
    """Shifts Drake's own visualizers' scene ("/drake") by -x_c, as WalkerVisualizer shifts its world,
    so that the MeshcatVisualizer's bodies and the ContactVisualizer's forces stay in view beside the
    phase plane, and draws the swing leg from the body to the real swing foot (the WalkerVisualizer's
    own swing leg, a mirror image of the stance leg, is hidden). Inputs ``plant_state`` [q, v] and
    ``stance_foot``; publishes at `publish_period` [s] with the time, so a Meshcat recording replays it."""

    def __init__(self, biped: BipedPlant, meshcat, *, publish_period: float = 1.0 / 30.0):
        super().__init__()
        self.meshcat, self._indices = meshcat, biped.indices
        self._state_in = self.DeclareVectorInputPort("plant_state", biped.plant.num_multibody_states())
        self._stance_in = self.DeclareVectorInputPort("stance_foot", 1)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._draw)
        self.DeclareForcedPublishEvent(self._draw)
        for link in ("swing_thigh", "swing_shank"):
            meshcat.SetProperty(f"/drake_slip/world/walker/{link}", "visible", False)
        meshcat.SetObject(f"{SWING_LEG}/geom", Cylinder(0.008, 1.0), Rgba(0.5, 0.6, 0.8, 1.0))

    def _draw(self, context):
        x, i, t = self._state_in.Eval(context), self._indices, context.get_time()
        swing = i.feet[1 - int(round(self._stance_in.Eval(context)[0]))]
        self.meshcat.SetTransform("/drake", RigidTransform([-x[i.body_x], 0.0, 0.0]), t)
        hip, ankle = np.array([x[i.body_x], 0.0, x[i.body_z]]), np.array([x[swing.x], 0.0, x[swing.z]])
        d = hip - ankle
        pose = RigidTransform(RotationMatrix.MakeYRotation(math.atan2(d[0], d[2])), 0.5 * (hip + ankle))
        self.meshcat.SetTransform(SWING_LEG, pose, t)
        self.meshcat.SetProperty(f"{SWING_LEG}/geom", "scale", [1.0, 1.0, max(float(np.linalg.norm(d)), 1e-6)], t)


def build_biped_walker(**options):
    """The biped walker alone in a Diagram (`add_biped_walker` into a new builder, its options);
    with `constant_ankle` [m] an open loop: that CoP offset, no controller. Returns (diagram, handles)."""
    constant_ankle = options.pop("constant_ankle", None)
    builder = DiagramBuilder()
    if constant_ankle is not None:
        if options.get("policy") is not None or options.get("gait") is not None:
            raise ValueError("constant_ankle (open loop) excludes policy and gait (closed loop)")
        u_r = require_finite("constant_ankle", constant_ankle)
        handles = add_biped_walker(builder, controller=False, **options)
        source = builder.AddNamedSystem("ankle", ConstantVectorSource([u_r]))
        builder.Connect(source.get_output_port(), handles.stance_leg.GetInputPort("ankle_cop_offset"))
    else:
        handles = add_biped_walker(builder, **options)
    diagram = builder.Build()
    diagram.set_name("drake_slip_biped_walker")
    return diagram, handles


def make_biped_simulator(diagram, handles: BipedHandles, *, max_reach: float = 0.6) -> Simulator:
    """A Simulator whose monitor ends the run when the CoM is more than `max_reach` [m] from the
    stance ankle, the stance foot tips (|pitch| > MAX_FOOT_PITCH) or the state is not finite."""
    max_reach = require_positive("max_reach", max_reach)
    simulator = Simulator(diagram)
    biped, adapter = handles.biped, handles.adapter
    root = simulator.get_context()
    plant_context, adapter_context = biped.plant.GetMyContextFromRoot(root), adapter.GetMyContextFromRoot(root)
    i = biped.indices

    def monitor(root_context):
        x = biped.plant.GetPositionsAndVelocities(plant_context)
        foot = i.feet[adapter.stance(adapter_context)]
        why = monitor_end(x, x[i.body_x] - x[foot.x], x[foot.pitch], max_reach)
        return EventStatus.Succeeded() if why is None else EventStatus.ReachedTermination(diagram, why)

    simulator.set_monitor(monitor)
    return simulator


def biped_logs(handles: BipedHandles, root_context) -> dict:
    """The loggers' data {name: (times [s], data)} as the LIPM's logs: 'state' (4 x N) on the
    stance foot in force (`steps.stance_in_force`; velocities read at the step times,
    `walker.leapfrog_velocities`), 'contact_mode', 'applied_cop_offset', 'stance_foot' (in force),
    'other_foot' (2 x N: the other foot's x [m], x_dot [m/s]), 'landing_speed' (the stance foot's
    x_dot as the plant stores it, half a step old: at a touchdown, what it landed with; 1 x N),
    'swing_plan', 'foot_normal_forces',
    'body_height' (above the stance ankle [m]) and 'foot_pitch' (the stance foot's, about +y [rad])."""
    logs = {}
    for name, logger in handles.loggers.items():
        log = logger.FindLog(root_context)
        logs[name] = (log.sample_times().copy(), log.data().copy())
    t, raw = logs.pop("plant_state")
    i = handles.biped.indices
    x = np.vstack([raw[: i.nq], leapfrog_velocities(t, raw[i.nq :])])
    stance = stance_in_force(logs["stance_foot"][1])
    logs["stance_foot"] = (t, stance.astype(float).reshape(1, -1))

    def on(name: str, foot: np.ndarray, data=x) -> np.ndarray:
        return np.where(foot == 0, data[getattr(i.feet[0], name)], data[getattr(i.feet[1], name)])

    logs["landing_speed"] = (t, on("x_dot", stance, raw).reshape(1, -1))

    logs["state"] = (t, np.vstack([x[i.body_x], x[i.body_x_dot], on("x", stance), on("x_dot", stance)]))
    logs["other_foot"] = (t, np.vstack([on("x", 1 - stance), on("x_dot", 1 - stance)]))
    logs["body_height"] = (t, (x[i.body_z] - on("z", stance)).reshape(1, -1))
    logs["foot_pitch"] = (t, -on("pitch", stance).reshape(1, -1))
    return logs


def run_biped(
    config: ScenarioConfig,
    *,
    contact: ContactSettings | None = None,
    thresholds: ModeThresholds | None = None,
    gains: HeightGains | None = None,
    swing: SwingSettings | None = None,
    meshcat=None,
    realtime_rate: float = 0.0,
) -> SimulationResult:
    """Simulate a `scenarios.ScenarioConfig` on the biped walker (stage two: steps are a swing foot
    set down, Drake's contact at touchdown).

    Walking configs start just after a heel strike: the other foot on the ground a step length
    behind, lifting off; standing ones with it hovering under the CoM. The result is built like the
    LIPM's (`result.result_from_records`): steps from the stance passing between the feet, slides
    from the stance foot's motion (`steps.biped_records`); a run the monitor ended is judged by the
    LIPM's reach rule (hybrid.leave_reach). With a `meshcat` the run is recorded there (its
    StaticHtml() replays it), at `realtime_rate` simulated s per wall s (0: as fast as it goes).
    """
    if not isinstance(config, ScenarioConfig):
        raise ValueError(f"config must be a ScenarioConfig, got {type(config).__name__}")
    if config.control_period is None:
        raise ValueError("config.control_period must be a period [s]: the biped's controllers are sampled")
    contact = contact if contact is not None else ContactSettings()
    open_loop = config.constant_ankle is not None
    diagram, handles = build_biped_walker(
        params=config.params, terrain=config.terrain, gait=None if open_loop else config.gait,
        policy=None if open_loop else config.policy, constant_ankle=config.constant_ankle,
        step_model=config.step_model, control_period=config.control_period, max_reach=config.max_reach,
        contact=contact, gains=gains, thresholds=thresholds, swing=swing, meshcat=meshcat,
    )  # fmt: skip
    simulator = make_biped_simulator(diagram, handles, max_reach=config.max_reach)
    context = simulator.get_mutable_context()
    biped, swing_settings = handles.biped, handles.swing.settings
    x0 = WalkerState(*config.start())
    walking = config.gait is not None and not open_loop
    if walking:  # just after a heel strike: the last stance foot a step behind, on the ground
        other, velocity = (x0.x_f - config.gait.step_length, 0.0), (0.0, 0.0)
    else:  # hovering under the CoM
        other, velocity = (x0.x_c, swing_settings.clearance), (x0.x_c_dot, 0.0)
    set_biped_state(biped, biped.plant.GetMyMutableContextFromRoot(context), x0, stance=0, swing=other,
                    swing_velocity=velocity)  # fmt: skip
    handles.adapter.set_initial(handles.adapter.GetMyMutableContextFromRoot(context), stance=0,
                                airborne=not walking, x_f_dot=x0.x_f_dot)  # fmt: skip
    start_leapfrog(simulator, biped)
    if require_nonnegative("realtime_rate", realtime_rate) > 0:
        simulator.set_target_realtime_rate(realtime_rate)
    if meshcat is not None:
        meshcat.DeleteRecording()
        meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=True)
    simulator.Initialize()
    status = simulator.AdvanceTo(config.duration)
    if meshcat is not None:
        diagram.ForcedPublish(context)
        meshcat.StopRecording()
        meshcat.PublishRecording()
    ended = status.reason() == status.ReturnReason.kReachedTerminationCondition
    logs = biped_logs(handles, context)
    times, states = logs["state"]
    if not np.isfinite(states).all():
        raise SimulationError(f"scenario {config.name}: the multibody simulation diverged (non-finite state)")
    records = biped_records(
        times, states, logs["other_foot"][1], logs["stance_foot"][1][0].astype(int), logs["swing_plan"][1][0],
        logs["landing_speed"][1][0], contact.sliding_speed, config.terrain, reversal_gap=2.0 * contact.time_step,
    )  # fmt: skip
    t_end, end = context.get_time(), WalkerState(*(float(v) for v in states[:, -1]))
    message = ""
    if ended:
        mode = handles.adapter.estimate(handles.adapter.GetMyContextFromRoot(context))
        t_end, end, message = _end_of_run(records, times, states, logs["stance_foot"][1][0], config, mode, t_end,
                                          end, status.message())  # fmt: skip
    return result_from_records(config, records, logs, end, t_end, message=message)


def _end_of_run(records, times, states, stance, config, mode, t_end, end, message):
    """(t_end, end state, termination message) of a run the monitor ended, with its FALL record
    appended as hybrid.leave_reach decides: where |delta| first left config.max_reach (interpolated
    within a stance; at a step that landed beyond it, that step's instant, a fall); a tipped foot
    is a fall where the monitor stopped."""
    reach = np.abs(states[0] - states[2]) - config.max_reach
    beyond = np.nonzero(reach > 0.0)[0]
    if beyond.size and beyond[0] > 0:
        k = beyond[0]
        if stance[k] != stance[k - 1]:  # a step landed out of reach
            x = WalkerState(*(float(v) for v in states[:, k]))
            return float(times[k]), x, leave_reach(float(times[k]), x, mode, config.max_reach, config.terrain,
                                                   records, reset=True)  # fmt: skip
        t = float(times[k - 1] + (times[k] - times[k - 1]) * -reach[k - 1] / (reach[k] - reach[k - 1]))
        x = interpolate_state(times, states, t)
        return t, x, leave_reach(t, x, mode, config.max_reach, config.terrain, records, reset=False)
    records.append(EventRecord(t_end, EventKind.FALL, end, mode, end, mode, config.terrain.mu_at(end.x_f)))
    return t_end, end, message
