"""The one place where the walker's systems and loggers are wired (add_walker) and simulated (make_simulator)."""

from __future__ import annotations

import shutil
import subprocess
from typing import NamedTuple

from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder, System
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_slip.errors import CHATTERING  # noqa: F401 (re-exported: how the plant's chattering message starts)
from drake_slip.params import Terrain, WalkerParams
from drake_slip.policy import RecoveryPolicy
from drake_slip.systems import PeriodicGait, RecoveryController, RegionClassifier, TwoMassLipmPlant
from drake_slip.systems.plant import MAX_EVENT_RATE
from drake_slip.validation import require_finite, require_positive
from drake_slip.walking import GaitSpec

INTEGRATOR = "runge_kutta3"  # cheapest accurate scheme for these smooth per-mode linear flows
DEFAULT_ACCURACY = 1e-7  # integrator and context accuracy: event times to ~3e-8 s (docs/drake.md §1)
DEFAULT_MAX_STEP = 0.01  # [s]


class WalkerHandles(NamedTuple):
    """The walker's systems in a diagram, by role; None where a configuration has no such system."""

    plant: TwoMassLipmPlant
    classifier: RegionClassifier
    controller: RecoveryController | None
    gait: PeriodicGait | None
    loggers: dict  # output port name -> VectorLogSink (see add_walker)
    visualizer: object | None = None


def add_walker(
    builder: DiagramBuilder,
    *,
    params: WalkerParams | None = None,
    terrain: Terrain | None = None,
    step_model: str = "paper",
    control_period: float | None = 1e-3,
    policy: RecoveryPolicy | None = None,
    gait: GaitSpec | None = None,
    controller: bool = True,
    max_reach: float = 0.6,
    log_classifier: bool = False,
    meshcat=None,
    visualizer_options: dict | None = None,
) -> WalkerHandles:
    """Add the walker's systems to a caller's `builder`; returns their WalkerHandles.

    Always: the TwoMassLipmPlant (named "plant"; leg reach `max_reach` [m], step model, control
    period [s]), the RegionClassifier on its state, and loggers of the plant's state, contact mode
    and applied ankle input at every step (the classifier's region and margins too with
    `log_classifier`). With `controller` (the default) the RecoveryController with `policy`
    drives the plant's ankle_cop_offset and step_command inputs; with controller=False they stay
    unconnected, for the caller's own controller (unconnected, they mean u_r = 0 and no steps).
    With a `gait` the PeriodicGait drives step_trigger and step_landing (the heel strikes of
    walking; without one the walker stands on one foot and those inputs stay free too). A
    `meshcat` instance adds the WalkerVisualizer. Build the diagram, then `make_simulator(diagram,
    handles)` and `handles.plant.set_state(...)` as `scenarios.run_scenario` does.
    """
    if not isinstance(builder, DiagramBuilder):
        raise ValueError(f"builder must be a pydrake DiagramBuilder, got {type(builder).__name__}")
    if not isinstance(controller, bool):
        raise ValueError(f"controller must be True or False, got {controller!r}")
    params = params if params is not None else WalkerParams()
    terrain = terrain if terrain is not None else Terrain()
    if gait is not None and not isinstance(gait, GaitSpec):
        raise ValueError(f"gait must be a GaitSpec or None, got {type(gait).__name__}")
    if policy is not None and not isinstance(policy, RecoveryPolicy):
        raise ValueError(f"policy must be a RecoveryPolicy or None, got {type(policy).__name__}")
    if policy is not None and not controller:
        raise ValueError("policy is the RecoveryController's: it needs controller=True")
    plant = builder.AddNamedSystem(
        "plant",
        TwoMassLipmPlant(
            params=params, terrain=terrain, step_model=step_model, control_period=control_period, max_reach=max_reach
        ),
    )
    classifier = builder.AddNamedSystem("classifier", RegionClassifier(params=params, terrain=terrain))
    builder.Connect(plant.GetOutputPort("state"), classifier.GetInputPort("state"))
    builder.Connect(plant.GetOutputPort("contact_mode"), classifier.GetInputPort("contact_mode"))

    recovery = gait_system = None
    if controller:
        # The one place the controller is made.
        recovery = RecoveryController(
            params=params, terrain=terrain, policy=policy, step_model=step_model, control_period=control_period,
            gait=gait, max_reach=max_reach,
        )  # fmt: skip
        builder.AddNamedSystem("controller", recovery)
        builder.Connect(plant.GetOutputPort("state"), recovery.GetInputPort("state"))
        builder.Connect(plant.GetOutputPort("contact_mode"), recovery.GetInputPort("contact_mode"))
        builder.Connect(recovery.GetOutputPort("ankle_cop_offset"), plant.GetInputPort("ankle_cop_offset"))
        builder.Connect(recovery.GetOutputPort("step_command"), plant.GetInputPort("step_command"))
    if gait is not None:
        gait_system = builder.AddNamedSystem("gait", PeriodicGait(params=params, spec=gait))
        builder.Connect(plant.GetOutputPort("state"), gait_system.GetInputPort("state"))
        builder.Connect(gait_system.GetOutputPort("step_trigger"), plant.GetInputPort("step_trigger"))
        builder.Connect(gait_system.GetOutputPort("step_landing"), plant.GetInputPort("step_landing"))

    logged = [plant.GetOutputPort(name) for name in ("state", "contact_mode", "applied_cop_offset")]
    if log_classifier:
        logged += [classifier.GetOutputPort("region"), classifier.GetOutputPort("margins")]
    loggers = {port.get_name(): LogVectorOutput(port, builder) for port in logged}
    for name, logger in loggers.items():
        logger.set_name(f"log_{name}")

    visualizer = None
    if meshcat is not None:
        from drake_slip.systems.visualizer import WalkerVisualizer

        visualizer = WalkerVisualizer.AddToBuilder(builder, plant, meshcat, **(visualizer_options or {}))
    return WalkerHandles(plant, classifier, recovery, gait_system, loggers, visualizer)


def build_diagram(
    *,
    params: WalkerParams | None = None,
    terrain: Terrain | None = None,
    step_model: str = "paper",
    control_period: float | None = 1e-3,
    policy: RecoveryPolicy | None = None,
    gait: GaitSpec | None = None,
    constant_ankle: float | None = None,
    log_classifier: bool = False,
    meshcat=None,
    visualizer_options: dict | None = None,
    max_reach: float = 0.6,
):
    """The walker alone in a Diagram (`add_walker` into a new builder); returns (diagram, WalkerHandles).

    Closed loop (the default): the RecoveryController with `policy` drives the ankle and the
    recovery steps; with a `gait` the PeriodicGait adds the heel strikes of walking (without
    one the walker stands on one foot).
    Open loop: `constant_ankle` [m] is a constant CoP offset (a ConstantVectorSource named
    "ankle") and there is no controller (and no steps). The other arguments are add_walker's.
    """
    if constant_ankle is not None:
        if policy is not None or gait is not None:
            raise ValueError("constant_ankle (open loop) excludes policy and gait (closed loop)")
        u_r = require_finite("constant_ankle", constant_ankle)
    builder = DiagramBuilder()
    handles = add_walker(
        builder, params=params, terrain=terrain, step_model=step_model, control_period=control_period, policy=policy,
        gait=gait, controller=constant_ankle is None, max_reach=max_reach, log_classifier=log_classifier,
        meshcat=meshcat, visualizer_options=visualizer_options,
    )  # fmt: skip
    if constant_ankle is not None:
        source = builder.AddNamedSystem("ankle", ConstantVectorSource([u_r]))
        builder.Connect(source.get_output_port(), handles.plant.GetInputPort("ankle_cop_offset"))
    diagram = builder.Build()
    diagram.set_name("drake_slip_walker")
    return diagram, handles


def render_svg(diagram, *, max_depth: int = 1) -> bytes:
    """The Graphviz picture of a Diagram as SVG, drawn by the `dot` binary (Debian: graphviz)."""
    dot = shutil.which("dot")
    if dot is None:
        raise FileNotFoundError("the Graphviz `dot` binary is not installed: apt-get install graphviz")
    source = diagram.GetGraphvizString(max_depth=max_depth)
    done = subprocess.run([dot, "-Tsvg"], input=source.encode(), capture_output=True, check=False, timeout=60)
    if done.returncode != 0:
        raise RuntimeError(f"dot failed: {done.stderr.decode(errors='replace').strip()}")
    return done.stdout


def make_simulator(
    diagram,
    handles: WalkerHandles,
    *,
    accuracy: float = DEFAULT_ACCURACY,
    max_step: float = DEFAULT_MAX_STEP,
    max_reach: float | None = None,
    max_event_rate: float = MAX_EVENT_RATE,
) -> Simulator:
    """A Simulator with RK3 at `accuracy` (set on both the integrator and the Context: witness
    localization needs the latter; docs/drake.md §0.1), whose plant terminates the run, for
    `run_scenario` to raise a SimulationError, when more than `max_event_rate` hybrid events
    happen within one simulated second (chattering) or the state is no longer finite. The plant
    checks both where it writes its records and at its samples, so the simulator needs no
    monitor (a Python call after every integration step).

    The leg's reach is the plant's own (`TwoMassLipmPlant(max_reach=...)`): its witness and
    handlers end the run at a fall or at forward progress, at the exact instant. `max_reach` [m],
    if given, must equal it (a check for callers that pass a scenario's max_reach)."""
    if not isinstance(diagram, System):
        raise ValueError(
            f"diagram must be a Drake System (build_diagram's, or built with add_walker), got {type(diagram).__name__}"
        )
    if not (isinstance(handles, WalkerHandles) and isinstance(handles.plant, TwoMassLipmPlant)):
        raise ValueError(
            f"handles must be the WalkerHandles of add_walker or build_diagram, got {type(handles).__name__}"
        )
    accuracy = require_positive("accuracy", accuracy)
    max_step = require_positive("max_step", max_step)
    if max_reach is not None and require_positive("max_reach", max_reach) != handles.plant.max_reach:
        raise ValueError(
            f"max_reach must equal the plant's max_reach {handles.plant.max_reach:g} m (set it where the plant is "
            f"built, e.g. build_diagram(max_reach=...)), got {max_reach:g}"
        )
    max_event_rate = require_positive("max_event_rate", max_event_rate)
    simulator = Simulator(diagram)
    integrator = ResetIntegratorFromFlags(simulator, INTEGRATOR, max_step)
    integrator.set_target_accuracy(accuracy)
    simulator.get_mutable_context().SetAccuracy(accuracy)
    try:
        plant_context = handles.plant.GetMyContextFromRoot(simulator.get_mutable_context())
    except RuntimeError:
        raise ValueError("handles.plant must be a subsystem of diagram (the diagram of add_walker's builder)") from None
    handles.plant.set_max_event_rate(plant_context, max_event_rate)
    return simulator
