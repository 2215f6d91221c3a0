"""TwoMassLipmPlant: the hybrid stick/slip two-mass LIPM as a Drake LeafSystem."""

from __future__ import annotations

import bisect
import math

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector,
    DiscreteStateIndex,
    EventStatus,
    LeafSystem,
    PublishEvent,
    UnrestrictedUpdateEvent,
    WitnessFunctionDirection,
)

from drake_slip import hybrid
from drake_slip.errors import CHATTERING, DIVERGED
from drake_slip.hybrid import (
    STEP_MODELS,
    Dynamics,
    EventKind,
    EventLog,
    EventRecord,
    StepRequest,
    WalkerState,
    saturate,
)
from drake_slip.labels import Mode
from drake_slip.params import Terrain, WalkerParams
from drake_slip.validation import require_finite, require_positive

MAX_EVENT_RATE = 200.0  # hybrid events per simulated second beyond which a run is chattering (the default)


class TwoMassLipmPlant(LeafSystem):
    """The two-mass LIPM of the paper with a stance foot that sticks or slides (docs/model.md §1).

    .. pydrake_system::

        name: TwoMassLipmPlant
        input_ports:
        - ankle_cop_offset
        - step_command
        - step_trigger
        - step_landing
        output_ports:
        - state
        - contact_mode
        - delta
        - applied_cop_offset
        - friction_coefficient
        - events

    State: continuous [x_c, x_c_dot, x_f, x_f_dot] [m, m/s, m, m/s], absolute positions along
    the ground (x forward); discrete [the contact mode (a Mode value), changed only by events; the
    held ankle input u_r [m]]; and the log of hybrid events (abstract state).

    Inputs: ``ankle_cop_offset`` u_r = x_f - u [m], the CoP behind the foot point, saturated at
    +-u_max (the applied value is on ``applied_cop_offset``); ``step_command``
    [now, landing_delta] (hybrid.StepRequest): a recovery step at this control sample, landing
    so that delta+ = landing_delta; ``step_trigger`` [m] and ``step_landing`` [m]: a gait heel
    strike when delta rises through step_trigger, landing so that delta+ = step_landing (read at
    touchdown, so computed for the state then). Any input may be left unconnected (u_r = 0; no
    recovery steps; no heel strikes).

    Sampling: with a ``control_period`` [s] the plant holds the ankle input between samples
    (zero-order hold) and, at each sample, performs a requested step and re-checks the friction
    cone, so a slip caused by an input jump or by a step landing outside the cone starts at that
    very instant (a witness function cannot see an input jump; docs/drake.md §0.3, pattern V4).
    With ``control_period=None`` the input acts continuously and the same checks run at the
    start of every integration step; an input that jumps in another system's *discrete* update
    (a ZeroOrderHold) is then seen one integration step late, since unrestricted updates run
    first at an instant. Feed-through controllers, like RecoveryController, are not affected.

    Guards (each a function that is positive until its event):
    - slip onset (sticking): r1 mu(x_f) z_c - |delta + r1 u_r|; the foot starts to slide.
    - slip end (slipping): +-x_f_dot; the sliding foot stops.
    - touchdown (step_trigger connected): step_trigger - delta; a heel strike.
    - reach: max_reach - |delta|; the CoM leaves the leg's reach ``max_reach`` [m]. Behind the
      foot (delta falling through -max_reach) it is a fall: a FALL record at that instant. Ahead of
      it (delta rising through +max_reach) it is forward progress, not a fall: the walker is past
      its foot and moving forward, the next step catches it; no record.
    - patch edge (slipping): x_f - edge for the two edges around the foot, either direction; the
      sliding foot crosses onto another friction patch (no reset: it only ends the step there).

    Witness functions (created once, chosen by the stored mode): one per mode for the guards of
    that mode that are positive at the start of every integration step, their minimum, since Drake
    isolates a witness by its sign alone (the same steps and event times as one witness per guard,
    at a third of the calls): sticking, slip onset, reach and touchdown; slipping, reach and
    touchdown, beside slip end (zero at a slip's onset) and the patch edges. A touchdown guard
    that is not positive when the witnesses are chosen (delta at or past step_trigger, e.g. after
    a step that landed there) has its own witness, as Drake then waits for it to become positive.

    A step (at a sample or a heel strike) that lands with |delta+| > max_reach is a fall at that
    instant; a state found beyond the reach at a sample without a step (one set there) is a fall
    unless it is ahead of the foot and moving forward. All of these are hybrid.leave_reach, and
    each ends the run: its handler returns EventStatus.ReachedTermination with the message, so
    `Simulator.AdvanceTo` returns kReachedTerminationCondition at that very instant.

    The plant ends the run the same way, with a message starting with errors.CHATTERING, when
    its records make more than ``max_event_rate`` hybrid events within one simulated second (a
    numeric parameter of the Context, MAX_EVENT_RATE by default: `set_max_event_rate`), and with
    one starting with errors.DIVERGED when a sample finds the state no longer finite.
    """

    def __init__(
        self,
        *,
        params: WalkerParams | None = None,
        terrain: Terrain | None = None,
        step_model: str = "paper",
        control_period: float | None = 1e-3,
        max_reach: float = 0.6,
    ):
        super().__init__()
        self.params = params if params is not None else WalkerParams()
        self.terrain = terrain if terrain is not None else Terrain()
        if not isinstance(self.params, WalkerParams):
            raise ValueError(f"params must be a WalkerParams, got {type(self.params).__name__}")
        if not isinstance(self.terrain, Terrain):
            raise ValueError(f"terrain must be a Terrain, got {type(self.terrain).__name__}")
        if step_model not in STEP_MODELS:
            raise ValueError(f"step_model must be one of {', '.join(STEP_MODELS)}, got {step_model!r}")
        self.step_model = step_model
        self.control_period = None if control_period is None else require_positive("control_period", control_period)
        self.max_reach = require_positive("max_reach", max_reach)

        self._x = self.DeclareContinuousState(4)
        # Plain ints: pybind converts a DiscreteStateIndex on every call, in the hot path.
        # The contact mode and the held ankle input [m] in one discrete state: one read for both.
        self._contact = int(self.DeclareDiscreteState(2))
        self._log = self.DeclareAbstractState(AbstractValue.Make(EventLog()))
        self._max_event_rate = int(self.DeclareNumericParameter(BasicVector([MAX_EVENT_RATE])))

        self._u_in = self.DeclareVectorInputPort("ankle_cop_offset", 1)
        self._step_in = self.DeclareVectorInputPort("step_command", 2)
        self._trigger_in = self.DeclareVectorInputPort("step_trigger", 1)
        self._landing_in = self.DeclareVectorInputPort("step_landing", 1)

        self.DeclareStateOutputPort("state", self._x)
        # Cached on the discrete state: recomputed only when an update changes it (not at every step).
        contact_ticket = {self.discrete_state_ticket(DiscreteStateIndex(self._contact))}
        self.DeclareVectorOutputPort(
            "contact_mode", 1, lambda c, out: out.SetAtIndex(0, c.get_discrete_state(self._contact).GetAtIndex(0)),
            prerequisites_of_calc=contact_ticket,
        )  # fmt: skip
        self.DeclareVectorOutputPort("delta", 2, self._calc_delta, prerequisites_of_calc={self.xc_ticket()})
        if self.control_period:  # the held value
            self.DeclareVectorOutputPort(
                "applied_cop_offset", 1,
                lambda c, out: out.SetAtIndex(0, c.get_discrete_state(self._contact).GetAtIndex(1)),
                prerequisites_of_calc=contact_ticket,
            )  # fmt: skip
        else:
            self.DeclareVectorOutputPort(
                "applied_cop_offset", 1, self._calc_applied_u, prerequisites_of_calc={self.all_input_ports_ticket()}
            )
        self.DeclareVectorOutputPort("friction_coefficient", 1, self._calc_mu, prerequisites_of_calc={self.xc_ticket()})
        self.DeclareStateOutputPort("events", self._log)

        self._dynamics = Dynamics(self.params)
        # One witness per set of guards (docstring); its handler applies the guards that fired, in
        # this order: slip end or onset, reach, touchdown.
        witness = {
            guards: self.MakeWitnessFunction(
                "|".join(guards), WitnessFunctionDirection.kPositiveThenNonPositive,
                lambda c, g=guards: min(self._guard_values(c, g)),
                UnrestrictedUpdateEvent(lambda c, e, s, g=guards: self._on_guards(c, s, g)),
            )
            for guards in ((_ONSET, _REACH, _TOUCHDOWN), (_ONSET, _REACH), (_REACH, _TOUCHDOWN), (_REACH,),
                           (_TOUCHDOWN,), (_END_FORWARD,), (_END_BACKWARD,))
        }  # fmt: skip
        # The lists by mode and touchdown guard: none (step_trigger unconnected), in the mode's
        # witness (positive), or apart (not positive).
        self._witness_lists = {}
        for mode, first in ((Mode.STICK, ()), (Mode.SLIP_FORWARD, (_END_FORWARD,)),
                            (Mode.SLIP_BACKWARD, (_END_BACKWARD,))):  # fmt: skip
            base = (_ONSET, _REACH) if mode is Mode.STICK else (_REACH,)
            lists = {
                None: [witness[g] for g in (first, base) if g],
                True: [witness[g] for g in (first, base + (_TOUCHDOWN,)) if g],
                False: [witness[g] for g in (first, base, (_TOUCHDOWN,)) if g],
            }
            self._witness_lists[float(mode)] = lists
        # A sliding foot crossing a patch edge changes mu, a jump in the flow: one witness per edge
        # (x_f - edge, either direction) makes the integrator stop exactly there. No state changes.
        self._edges = self.terrain.edges.tolist()
        self._w_edges = [
            self.MakeWitnessFunction(
                f"patch_edge_{i}", WitnessFunctionDirection.kCrossesZero,
                lambda c, e=edge: self._read_x(c)[2] - e, PublishEvent(lambda c, ev: None),
            )
            for i, edge in enumerate(self._edges)
        ]  # fmt: skip
        if self.control_period:
            self.DeclarePeriodicUnrestrictedUpdateEvent(self.control_period, 0.0, self._on_sample)
        else:
            self.DeclarePerStepUnrestrictedUpdateEvent(self._on_sample)

    # -- Context access ---------------------------------------------------------------------

    @staticmethod
    def _read_x(context) -> list[float]:
        """[x_c, x_c_dot, x_f, x_f_dot] [m, m/s, m, m/s]: the one read of the state per callback
        (a LeafSystem's continuous state is a BasicVector; the list is a copy)."""
        return context.get_continuous_state_vector().get_value().tolist()

    def _state(self, context) -> WalkerState:
        return WalkerState._make(self._read_x(context))

    def _mode_of(self, context) -> Mode:
        return _MODES[int(context.get_discrete_state(self._contact).GetAtIndex(0))]

    def _commanded_u(self, context) -> float:
        if not self._u_in.HasValue(context):
            return 0.0
        return saturate(float(self._u_in.Eval(context)[0]), self.params)

    def _applied_u(self, context) -> float:
        if self.control_period:
            return context.get_discrete_state(self._contact).GetAtIndex(1)
        return self._commanded_u(context)

    def _step_request(self, context) -> StepRequest | None:
        """The step_command input; None if it is unconnected or asks for no step."""
        if not self._step_in.HasValue(context):
            return None
        now, landing_delta = self._step_in.Eval(context).tolist()
        return StepRequest(now, landing_delta) if now > 0.5 else None

    def set_state(
        self,
        context,
        *,
        x_c: float,
        x_c_dot: float,
        x_f: float,
        x_f_dot: float = 0.0,
        mode: Mode | str | None = None,
        u_r: float = 0.0,
    ) -> None:
        """Set the walker's state [m, m/s, m, m/s] in `context`.

        mode None picks the consistent one: sliding in the direction of x_f_dot, else stick or
        slip by the friction cone at x_f under the held CoP offset u_r [m].
        """
        try:
            self.ValidateContext(context)
        except (RuntimeError, TypeError):
            raise ValueError(
                "context must be this plant's own Context (plant.GetMyContextFromRoot(root_context)), "
                f"got {type(context).__name__}"
            ) from None
        values = zip(WalkerState._fields, (x_c, x_c_dot, x_f, x_f_dot), strict=True)
        x = WalkerState(*(require_finite(name, v) for name, v in values))
        u = saturate(require_finite("u_r", u_r), self.params)
        if mode is None:
            mode = hybrid.consistent_mode(x, u, self.params, self.terrain)
        else:
            mode = hybrid.require_consistent_mode(x, Mode.parse(mode), u, self.params, self.terrain)
        context.SetContinuousState(list(x))
        context.SetDiscreteState(self._contact, [float(mode), u])

    def set_max_event_rate(self, context, max_event_rate: float) -> None:
        """More than `max_event_rate` hybrid events within one simulated second end the run in
        `context` as chattering (diagram.make_simulator sets it)."""
        rate = require_positive("max_event_rate", max_event_rate)
        context.get_mutable_numeric_parameter(self._max_event_rate).SetAtIndex(0, rate)

    def get_state(self, context) -> WalkerState:
        """The continuous state in `context`."""
        return self._state(context)

    def get_mode(self, context) -> Mode:
        """The stored contact mode in `context`."""
        return self._mode_of(context)

    def get_events(self, context) -> tuple[EventRecord, ...]:
        """The hybrid events recorded so far in `context`."""
        return context.get_abstract_state(self._log).get_value().records

    # -- Outputs and dynamics -----------------------------------------------------------------

    def _calc_delta(self, context, output):
        x = self._state(context)
        output.SetFromVector([x.delta, x.delta_dot])

    def _calc_applied_u(self, context, output):
        output.SetAtIndex(0, self._applied_u(context))

    def _calc_mu(self, context, output):
        output.SetAtIndex(0, self.terrain.mu_at(self._state(context).x_f))

    def DoCalcTimeDerivatives(self, context, derivatives):
        # The hot path: one read each of the state, the mode and the ankle input, then the flow
        # (a sticking foot's flow does not depend on mu).
        x_c, x_c_dot, x_f, x_f_dot = context.get_continuous_state_vector().get_value().tolist()
        mode, u = context.get_discrete_state(self._contact).get_value().tolist()
        if not self.control_period:
            u = self._commanded_u(context)
        mu = self.terrain.mu_at(x_f) if mode else 0.0
        derivatives.SetFromVector(self._dynamics.flow(x_c_dot, x_f_dot, x_c - x_f, u, mode, mu))

    def DoGetWitnessFunctions(self, context):
        mode = context.get_discrete_state(self._contact).GetAtIndex(0)
        lists = self._witness_lists[mode]
        has_trigger = self._trigger_in.HasValue(context)
        if mode == 0.0 and not has_trigger:  # sticking, no gait: the state does not matter
            return lists[None]
        x_c, _, x_f, _ = self._read_x(context)
        if has_trigger:
            witnesses = lists[self._trigger_in.Eval(context).item() - (x_c - x_f) > 0.0]
        else:
            witnesses = lists[None]
        if mode != 0.0 and self._edges:  # the edges around the sliding foot
            i = bisect.bisect_right(self._edges, x_f)
            witnesses = witnesses + self._w_edges[max(i - 1, 0) : i + 1]
        return witnesses

    # -- Guards ---------------------------------------------------------------------------------

    def _guard_values(self, context, guards) -> list[float]:
        """The guards' values in `context`, each positive until its event [m, or m/s for slip end]."""
        x_c, _, x_f, x_f_dot = context.get_continuous_state_vector().get_value().tolist()
        delta = x_c - x_f
        values = []
        for guard in guards:
            if guard is _ONSET:
                u = context.get_discrete_state(self._contact).GetAtIndex(1) if self.control_period else (
                    self._commanded_u(context))  # fmt: skip
                values.append(self._dynamics.cone_margin(delta, u, self.terrain.mu_at(x_f)))
            elif guard is _REACH:
                values.append(self.max_reach - abs(delta))
            elif guard is _TOUCHDOWN:
                values.append(self._trigger_in.Eval(context).item() - delta)
            else:
                values.append(x_f_dot if guard is _END_FORWARD else -x_f_dot)
        return values

    # -- Events ---------------------------------------------------------------------------------

    # Handlers read the state being written, not the Context: when several of this system's
    # events fire at one instant (a witness at a control sample), Drake passes them the same
    # `state` in turn, so each one composes on the previous one's result.

    def _read(self, state) -> tuple[WalkerState, Mode, float]:
        # (get_mutable_discrete_state of the State being written: one pydrake call fewer)
        x = WalkerState._make(state.get_continuous_state().CopyToVector().tolist())
        mode, held = state.get_mutable_discrete_state(self._contact).get_value().tolist()
        return x, _MODES[int(mode)], held

    def _write(self, context, state, x: WalkerState, mode: Mode, records: list, status=None):
        """Write the state, the mode and the new records; returns `status`, or, if the run goes on
        (status None), a termination when the records make it chatter."""
        state.get_mutable_continuous_state().SetFromVector(list(x))
        state.get_mutable_discrete_state(self._contact).SetAtIndex(0, float(mode))
        if not records:
            return status
        log = state.get_abstract_state(self._log).get_value().appended(*records)
        state.get_mutable_abstract_state(self._log).set_value(log)
        if status is not None:
            return status
        rate = context.get_numeric_parameter(self._max_event_rate).GetAtIndex(0)
        last = log.records[-1]
        recent = len(log) - bisect.bisect_right([r.t for r in log.records], last.t - 1.0)
        if recent <= rate:
            return None
        return EventStatus.ReachedTermination(
            self, f"{CHATTERING}: {recent} hybrid events in the last simulated second (more than {rate:g}); "
            f"last: {last.kind.label} at t = {last.t:.6f} s",
        )  # fmt: skip

    def _u_for_event(self, context, held: float) -> float:
        return held if self.control_period else self._commanded_u(context)

    def _on_guards(self, context, state, guards):
        """A witness of `guards` fired: apply those at or below zero in `context` (where Drake found
        the crossing), each to the state as the previous one left it; the first termination wins."""
        status = None
        for guard, value in zip(guards, self._guard_values(context, guards), strict=True):
            if value <= 0.0:
                result = _RULES[guard](self, context, state)
                status = status or result
        return status

    def _slip_onset(self, context, state):
        x, mode, held = self._read(state)
        if mode is not Mode.STICK:  # an earlier event at this instant already changed the mode
            return None
        records = []
        new_mode = hybrid.start_slip(context.get_time(), x, self._u_for_event(context, held), self.params,
                                     self.terrain, records)  # fmt: skip
        return self._write(context, state, x, new_mode, records)

    def _slip_end(self, context, state):
        x, mode, held = self._read(state)
        if mode is Mode.STICK:
            return None
        records = []
        x, mode = hybrid.end_slip(context.get_time(), x, mode, self._u_for_event(context, held), self.params,
                                  self.terrain, records)  # fmt: skip
        return self._write(context, state, x, mode, records)

    def _reach_exit(self, context, state):
        x, mode, _ = self._read(state)
        records = []
        message = hybrid.leave_reach(context.get_time(), x, mode, self.max_reach, self.terrain, records, reset=False)
        return self._write(context, state, x, mode, records, EventStatus.ReachedTermination(self, message))

    def _end_if_beyond_reach(self, t, x: WalkerState, mode: Mode, records: list, *, reset: bool):
        """After a reset or at a sample: end the run (an EventStatus) if |delta| > max_reach, else None."""
        if abs(x.delta) <= self.max_reach:
            return None
        message = hybrid.leave_reach(t, x, mode, self.max_reach, self.terrain, records, reset=reset)
        return EventStatus.ReachedTermination(self, message)

    def _touchdown(self, context, state):
        if not self._landing_in.HasValue(context):
            raise ValueError("TwoMassLipmPlant: step_trigger is connected but step_landing is not")
        x, mode, held = self._read(state)
        records = []
        landing = float(self._landing_in.Eval(context)[0])
        x, mode = hybrid.take_step(context.get_time(), x, mode, landing, EventKind.HEEL_STRIKE,
                                   self._u_for_event(context, held), self.params, self.terrain, self.step_model,
                                   records)  # fmt: skip
        status = self._end_if_beyond_reach(context.get_time(), x, mode, records, reset=True)
        return self._write(context, state, x, mode, records, status)

    def _on_sample(self, context, state):
        u = self._commanded_u(context)
        x, mode, held = self._read(state)
        t = context.get_time()
        if not all(map(math.isfinite, x)):
            return EventStatus.ReachedTermination(self, f"{DIVERGED}: the state is not finite ({x})")
        held_changed = self.control_period is not None and not _same_float(u, held)
        if held_changed:
            state.get_mutable_discrete_state(self._contact).SetAtIndex(1, u)
        records = []
        x, mode = hybrid.sample(t, x, mode, u, self._step_request(context), self.params, self.terrain,
                                self.step_model, records)  # fmt: skip
        status = None
        if abs(x.delta) > self.max_reach:  # a step landed there, or the state was set there (the flow is witnessed)
            stepped = any(r.kind is EventKind.RECOVERY_STEP for r in records)
            status = self._end_if_beyond_reach(t, x, mode, records, reset=stepped)
        if records:
            return self._write(context, state, x, mode, records, status)
        if status is None and not held_changed and mode is Mode.STICK:
            # Nothing changed: Drake then keeps the Context as it is (no copy back, no new choice of
            # witnesses). A sliding foot's sample counts as an update, so that Drake chooses the
            # witnesses of the patch edges around the moving foot anew.
            return _DID_NOTHING
        return status


def _same_float(a: float, b: float) -> bool:
    """a and b are the same float (0.0 and -0.0 are not)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


_DID_NOTHING = EventStatus.DidNothing()
_MODES = tuple(Mode)
# The guards (docstring), in the order their rules apply when several fire at one instant.
_END_FORWARD, _END_BACKWARD, _ONSET, _REACH, _TOUCHDOWN = (
    "slip_end_forward", "slip_end_backward", "slip_onset", "reach", "touchdown"
)  # fmt: skip
_RULES = {
    _END_FORWARD: TwoMassLipmPlant._slip_end,
    _END_BACKWARD: TwoMassLipmPlant._slip_end,
    _ONSET: TwoMassLipmPlant._slip_onset,
    _REACH: TwoMassLipmPlant._reach_exit,
    _TOUCHDOWN: TwoMassLipmPlant._touchdown,
}
