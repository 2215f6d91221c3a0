"""The hybrid stick/slip model as pure functions: state layout, flow, guards and reset maps.

The Drake plant (`systems.plant`) only unpacks its Context and calls these, so any other engine
that calls them has the same semantics. Scalars only: these run inside the simulation loop.
Derivations: MODEL.md section 1.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

from drake_slip import analysis
from drake_slip.labels import Mode
from drake_slip.params import WalkerParams
from drake_slip.validation import require_finite

STEP_MODELS = ("paper", "at_rest")


class WalkerState(NamedTuple):
    """Continuous state of the walker [m, m/s, m, m/s]: absolute CoM and foot positions."""

    x_c: float
    x_c_dot: float
    x_f: float
    x_f_dot: float

    @property
    def delta(self) -> float:
        """delta = x_c - x_f [m]."""
        return self.x_c - self.x_f

    @property
    def delta_dot(self) -> float:
        """d(delta)/dt [m/s]."""
        return self.x_c_dot - self.x_f_dot


class StepRequest(NamedTuple):
    """The plant's `step_command` input [now, landing_delta [m]]: a recovery step.

    When `now` > 0.5 at a control sample, the new foot lands there and then so that
    delta+ = x_c - x_f+ = landing_delta, computed for the state at that sample.
    """

    now: float
    landing_delta: float


NO_STEP = StepRequest(0.0, 0.0)


class EventKind(enum.IntEnum):
    HEEL_STRIKE = 0
    SLIP_ONSET = 1
    SLIP_END = 2
    RECOVERY_STEP = 3
    FALL = 4

    @property
    def label(self) -> str:
        return self.name.lower()


class EventRecord(NamedTuple):
    """One hybrid transition, with the exact state just before and just after it."""

    t: float  # [s]
    kind: EventKind
    before: WalkerState
    mode_before: Mode
    after: WalkerState
    mode_after: Mode
    mu: float  # friction coefficient under the stance foot after the event [-]


class EventLog:
    """An immutable sequence of EventRecords kept in a Context's abstract state.

    Drake deep-copies abstract state at every unrestricted update; this log never changes after
    it is made, so its deep copy is itself and a control sample costs O(1), not O(events).
    """

    __slots__ = ("records",)

    def __init__(self, records: tuple = ()):
        self.records = tuple(records)

    def appended(self, *records: EventRecord) -> EventLog:
        return EventLog(self.records + records)

    def __deepcopy__(self, memo):
        return self

    def __len__(self):
        return len(self.records)

    def __iter__(self):
        return iter(self.records)


def saturate(u_r: float, p: WalkerParams) -> float:
    """The CoP offset the ankle can produce: u_r clipped to [-u_max, u_max] [m]."""
    if type(u_r) is not float or not math.isfinite(u_r):
        u_r = require_finite("ankle_cop_offset", u_r)
    return min(max(u_r, -p.u_max), p.u_max)


def flow(x: WalkerState, u_r: float, p: WalkerParams, mode: Mode, mu: float) -> tuple[float, float, float, float]:
    """Time derivative of the state in a contact mode (MODEL.md 1; analysis.com_acceleration
    and analysis.foot_acceleration)."""
    delta = x.x_c - x.x_f
    acc_f = analysis.foot_acceleration(delta, u_r, p, mode, mu)
    return x.x_c_dot, analysis.com_acceleration(delta, u_r, p), x.x_f_dot, acc_f


def slip_direction(x: WalkerState, u_r: float, p: WalkerParams) -> Mode:
    """Direction of a slip starting on the cone's edge: forward if the CoM is behind the foot."""
    return Mode.SLIP_FORWARD if x.x_c - x.x_f + p.r1 * u_r < 0.0 else Mode.SLIP_BACKWARD


def slip_end_reset(x: WalkerState, u_r: float, p: WalkerParams, mu: float) -> tuple[WalkerState, Mode]:
    """The foot's velocity has reached 0: it stops, then sticks or slides the other way."""
    rest = x._replace(x_f_dot=0.0)
    return rest, analysis.mode_at_rest(rest.delta, u_r, p, mu)


def step_reset(
    x: WalkerState, mode: Mode, landing_delta: float, step_model: str, *, recovery: bool
) -> tuple[WalkerState, Mode]:
    """A step: the new stance foot lands at x_f+ = x_c - landing_delta (a horizontal jump).

    "paper": a recovery step keeps the foot velocity, hence delta_dot, continuous (the paper's
    assumption, section IV.A.3), so a sliding foot lands sliding in the same direction.
    "at_rest": every new foot lands at rest, so delta_dot jumps to x_c_dot.
    A gait heel strike (recovery=False) lands at rest in both models: in the paper's periodic
    walking the foot is at rest before and after a heel strike, and a swing foot does not
    inherit the stance foot's slide.
    The returned mode is STICK for a foot at rest; the caller checks the friction cone.
    """
    if not math.isfinite(landing_delta):
        raise ValueError(f"step landing_delta must be finite, got {landing_delta}")
    if step_model not in STEP_MODELS:  # anything else would silently act as "paper"
        raise ValueError(f"step_model must be one of {', '.join(STEP_MODELS)}, got {step_model!r}")
    if step_model == "at_rest" or not recovery or x.x_f_dot == 0.0:
        return WalkerState(x.x_c, x.x_c_dot, x.x_c - landing_delta, 0.0), Mode.STICK
    return x._replace(x_f=x.x_c - landing_delta), mode
