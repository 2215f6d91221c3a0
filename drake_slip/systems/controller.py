"""RecoveryController: the paper's section IV.A slip-recovery control as a Drake LeafSystem."""

from __future__ import annotations

import struct

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem, ValueProducer

from drake_slip.hybrid import STEP_MODELS, WalkerState
from drake_slip.hybrid_strategy import HybridStrategy
from drake_slip.labels import Mode
from drake_slip.params import Terrain, WalkerParams
from drake_slip.policy import Memory, RecoveryPolicy, decide
from drake_slip.validation import require_positive
from drake_slip.walking import GaitSpec


class RecoveryController(LeafSystem):
    """Stable: manifold tracking (14)/(15); recoverable: bang-bang u_max; fall-prone: a step.

    .. pydrake_system::

        name: RecoveryController
        input_ports:
        - state
        - contact_mode
        output_ports:
        - ankle_cop_offset
        - step_command
        - region

    The decision is `policy.decide` on the current input; its memory (bang-bang on/off, when
    the state became fall-prone, the last recovery step) is discrete state, updated at each control sample (or at each
    integration step when ``control_period`` is None) from the same pre-update Context that the
    plant samples the outputs from, so the plant and the memory see one decision. The outputs
    are direct feedthrough; the plant holds them between samples (zero-order hold), which is why
    there is no algebraic loop. ``step_command`` is a hybrid.StepRequest.
    """

    def __init__(
        self,
        *,
        params: WalkerParams,
        terrain: Terrain,
        policy: RecoveryPolicy | None = None,
        step_model: str = "paper",
        control_period: float | None = 1e-3,
        gait: GaitSpec | None = None,
        max_reach: float = 0.6,
    ):
        super().__init__()
        if step_model not in STEP_MODELS:
            raise ValueError(f"step_model must be one of {', '.join(STEP_MODELS)}, got {step_model!r}")
        policy = policy if policy is not None else RecoveryPolicy()
        for name, value, kind in (("params", params, WalkerParams), ("terrain", terrain, Terrain),
                                  ("policy", policy, RecoveryPolicy)):  # fmt: skip
            if not isinstance(value, kind):
                raise ValueError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
        self.params, self.terrain, self.step_model = params, terrain, step_model
        self.policy = policy
        self.control_period = None if control_period is None else require_positive("control_period", control_period)
        # strategy "hybrid" looks ahead in the walk it is part of: the gait and the leg's reach.
        self.strategy = None
        if policy.strategy == "hybrid":
            self.strategy = HybridStrategy(
                policy=policy, params=params, terrain=terrain, step_model=step_model,
                control_period=self.control_period, gait=gait, max_reach=max_reach,
            )  # fmt: skip

        self._memory = self.DeclareDiscreteState([float(v) for v in Memory()])  # a policy.Memory
        self._state_in = self.DeclareVectorInputPort("state", 4)
        self._mode_in = self.DeclareVectorInputPort("contact_mode", 1)
        # One decision per Context, shared by the three outputs and the memory update.
        self._decision = self.DeclareCacheEntry(
            "decision",
            ValueProducer(allocate=AbstractValue.Make(None).Clone, calc=self._calc_decision),
            {self.all_input_ports_ticket(), self.discrete_state_ticket(self._memory), self.time_ticket()},
        )
        decision = self._decision.Eval
        self.DeclareVectorOutputPort("ankle_cop_offset", 1, lambda c, out: out.SetAtIndex(0, decision(c)[0].u_r))
        self.DeclareVectorOutputPort("step_command", 2, lambda c, out: out.SetFromVector(decision(c)[0].step))
        self.DeclareVectorOutputPort("region", 1, lambda c, out: out.SetAtIndex(0, decision(c)[0].region))
        if self.control_period:
            self.DeclarePeriodicUnrestrictedUpdateEvent(self.control_period, 0.0, self._remember)
        else:
            self.DeclarePerStepUnrestrictedUpdateEvent(self._remember)

    def decision(self, context):
        """The `policy.Decision` for the inputs and memory in `context`."""
        return self._decision.Eval(context)[0]

    def _calc_decision(self, context, value):
        # The cached value: (the decision, its memory as the discrete state's floats, or None if
        # that is the stored memory already).
        x = WalkerState._make(self._state_in.Eval(context).tolist())
        value_of_mode = self._mode_in.Eval(context).item()
        mode = _MODES.get(value_of_mode)
        if mode is None:
            mode = Mode(int(value_of_mode))  # (as before: ValueError if it is no Mode)
        stored = context.get_discrete_state(self._memory).get_value().tolist()
        memory = Memory(stored[0] > 0.5, *stored[1:])
        t = context.get_time()
        if self.strategy is not None:
            decision = self.strategy.decide(x, mode, t, memory)
        else:
            decision = decide(self.policy, self.params, self.terrain, self.step_model, x, mode, t, memory)
        new = [float(v) for v in decision.memory]
        same = struct.pack(_MEMORY_FORMAT, *new) == struct.pack(_MEMORY_FORMAT, *stored)
        value.set_value((decision, None if same else new))

    def _remember(self, context, state):
        new = self._decision.Eval(context)[1]
        if new is None:  # the memory stays: Drake then keeps the Context as it is
            return _DID_NOTHING
        state.get_mutable_discrete_state(self._memory).SetFromVector(new)
        return None


_DID_NOTHING = EventStatus.DidNothing()
_MODES = {float(m): m for m in Mode}
_MEMORY_FORMAT = f"{len(Memory._fields)}d"  # the memory as packed doubles, to compare it bit for bit
