"""A stand-in for the walker's Drake diagram: its event structure, with Python callbacks that compute nothing.

`run_standin(config, event_times)` measures what the structure of the walker's diagram costs in
Python by itself, the limit for any Python LeafSystem implementation of it: the same integrator
(RK3), accuracy and maximum step; a plant with four continuous states, one discrete state for
the contact mode and the held ankle input (with output ports cached on it), an event log in
abstract state (Drake copies it for each unrestricted update), a periodic unrestricted update at
the control period that samples the controller's two feedthrough outputs, and one witness
function, reading a third input as the touchdown guard reads the gait's trigger, that fires at
the event times of the same scenario (from the exact engine, so that Drake localizes as many
events over steps of the same length), each event an unrestricted update; a controller whose
two outputs come from one cached decision, with a memory update at the control period; the
three per-step loggers. Each callback makes the Context reads the real one makes (the state once,
the mode and held input once, the inputs) and returns a constant; the samples change nothing
and say so (EventStatus.DidNothing), as the real ones do on most ticks.

Not part of the package: it is the floor under benchmarks/bench_realtime.py.
"""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import (
    DiagramBuilder,
    DiscreteStateIndex,
    EventStatus,
    LeafSystem,
    UnrestrictedUpdateEvent,
    ValueProducer,
    WitnessFunctionDirection,
)
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_slip.diagram import DEFAULT_MAX_STEP, INTEGRATOR
from drake_slip.exact import run_exact
from drake_slip.hybrid import EventLog

DID_NOTHING = EventStatus.DidNothing()
ON_TICK = 1e-9  # [s] an event this close to a control tick is the tick's own (a reset, not a witness)


class StandInPlant(LeafSystem):
    """Witness events at `event_times` [s] and a sample of two inputs every `control_period` [s]."""

    def __init__(self, event_times: list[float], control_period: float):
        super().__init__()
        self.event_times = [*sorted(event_times), float("inf")]
        x = self.DeclareContinuousState(4)
        self._contact = int(self.DeclareDiscreteState(2))  # [mode, held input]
        self._next = int(self.DeclareDiscreteState(1))  # index of the next event time
        self.DeclareAbstractState(AbstractValue.Make(EventLog()))
        self._u_in = self.DeclareVectorInputPort("ankle_cop_offset", 1)
        self._step_in = self.DeclareVectorInputPort("step_command", 2)
        self._trigger_in = self.DeclareVectorInputPort("step_trigger", 1)
        self.DeclareStateOutputPort("state", x)
        ticket = {self.discrete_state_ticket(DiscreteStateIndex(self._contact))}
        for i, name in enumerate(("contact_mode", "applied_cop_offset")):
            self.DeclareVectorOutputPort(
                name, 1, lambda c, out, i=i: out.SetAtIndex(0, c.get_discrete_state(self._contact).GetAtIndex(i)),
                prerequisites_of_calc=ticket,
            )  # fmt: skip
        self._witnesses = [
            self.MakeWitnessFunction(
                "event", WitnessFunctionDirection.kPositiveThenNonPositive, self._guard,
                UnrestrictedUpdateEvent(self._on_event),
            )
        ]  # fmt: skip
        self.DeclarePeriodicUnrestrictedUpdateEvent(control_period, 0.0, self._on_sample)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x_c, x_c_dot, x_f, x_f_dot = context.get_continuous_state_vector().get_value().tolist()
        context.get_discrete_state(self._contact).get_value().tolist()
        derivatives.SetFromVector((x_c_dot, 0.0, x_f_dot, 0.0))

    def DoGetWitnessFunctions(self, context):
        context.get_discrete_state(self._contact).GetAtIndex(0)
        return self._witnesses

    def _guard(self, context):
        context.get_continuous_state_vector().get_value().tolist()
        context.get_discrete_state(self._contact).GetAtIndex(1)
        self._trigger_in.Eval(context).item()
        k = int(context.get_discrete_state(self._next).GetAtIndex(0))  # (the real guard reads the time instead)
        return self.event_times[k] - context.get_time()

    def _on_event(self, context, event, state):
        index = state.get_mutable_discrete_state(self._next)
        index.SetAtIndex(0, index.GetAtIndex(0) + 1.0)

    def _on_sample(self, context, state):
        if self._u_in.HasValue(context) and self._step_in.HasValue(context):
            self._u_in.Eval(context)[0]
            self._step_in.Eval(context).tolist()
        state.get_continuous_state().CopyToVector().tolist()
        state.get_mutable_discrete_state(self._contact).get_value().tolist()
        context.get_time()
        return DID_NOTHING


class StandInController(LeafSystem):
    """Two feedthrough outputs from one cached decision; a memory update every `control_period` [s]."""

    def __init__(self, control_period: float):
        super().__init__()
        self._memory = int(self.DeclareDiscreteState(4))
        self._state_in = self.DeclareVectorInputPort("state", 4)
        self._mode_in = self.DeclareVectorInputPort("contact_mode", 1)
        self._decision = self.DeclareCacheEntry(
            "decision", ValueProducer(allocate=AbstractValue.Make(None).Clone, calc=self._calc_decision),
            {self.all_input_ports_ticket(), self.all_state_ticket(), self.time_ticket()},
        )  # fmt: skip
        self.DeclareVectorOutputPort("ankle_cop_offset", 1, lambda c, out: out.SetAtIndex(0, self._decision.Eval(c)[0]))
        self.DeclareVectorOutputPort("step_command", 2, lambda c, out: out.SetFromVector(self._decision.Eval(c)[1]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(control_period, 0.0, self._remember)

    def _calc_decision(self, context, value):
        self._state_in.Eval(context).tolist()
        self._mode_in.Eval(context)[0]
        context.get_discrete_state(self._memory).get_value().tolist()
        context.get_time()
        value.set_value((0.0, (0.0, 0.0), (0.0, 0.0, 0.0, 0.0)))

    def _remember(self, context, state):
        self._decision.Eval(context)
        return DID_NOTHING


def witness_times(config) -> list[float]:
    """The times [s] of the events of `config` that a witness function finds (not those at a tick)."""
    period = config.control_period
    times = {e["t"] for e in run_exact(config).events}
    return sorted(t for t in times if abs(t / period - round(t / period)) * period > ON_TICK)


def run_standin(config, event_times: list[float]) -> float:
    """Simulate the stand-in over config.duration; returns the simulated time [s]."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(StandInPlant(event_times, config.control_period))
    controller = builder.AddSystem(StandInController(config.control_period))
    builder.Connect(plant.GetOutputPort("state"), controller.GetInputPort("state"))
    builder.Connect(plant.GetOutputPort("contact_mode"), controller.GetInputPort("contact_mode"))
    builder.Connect(controller.GetOutputPort("ankle_cop_offset"), plant.GetInputPort("ankle_cop_offset"))
    builder.Connect(controller.GetOutputPort("step_command"), plant.GetInputPort("step_command"))
    trigger = builder.AddSystem(ConstantVectorSource([1.0]))
    builder.Connect(trigger.get_output_port(), plant.GetInputPort("step_trigger"))
    for name in ("state", "contact_mode", "applied_cop_offset"):
        LogVectorOutput(plant.GetOutputPort(name), builder)
    simulator = Simulator(builder.Build())
    ResetIntegratorFromFlags(simulator, INTEGRATOR, DEFAULT_MAX_STEP).set_target_accuracy(config.accuracy)
    context = simulator.get_mutable_context()
    context.SetAccuracy(config.accuracy)
    plant.GetMyContextFromRoot(context).SetContinuousState(list(config.start()))
    simulator.Initialize()
    simulator.AdvanceTo(config.duration)
    return context.get_time()
