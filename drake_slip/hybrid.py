"""The hybrid stick/slip model as pure functions: state layout, flow, guards and reset maps.

The Drake plant (`systems.plant`) only unpacks its Context and calls these, so any other engine
that calls them has the same semantics. Scalars only: these run inside the simulation loop.
Derivations: docs/model.md §1.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

from drake_slip import analysis
from drake_slip.labels import Mode, spelling
from drake_slip.params import WalkerParams
from drake_slip.validation import require_finite

# The step models in their one spelling: what the CLI offers and every output writes.
STEP_MODEL_NAMES = ("paper", "at-rest")
# Every spelling the plant, controller and policy accept as it is: the names and the older "at_rest".
STEP_MODELS = (*STEP_MODEL_NAMES, "at_rest")
FELL, PROGRESS = "fell", "forward progress"  # the first word of the termination message when the reach ends a run


def parse_step_model(value) -> str:
    """A step model's one spelling, "paper" or "at-rest", from either spelling of it ("at_rest"
    reads as "at-rest"); ValueError otherwise. The CLI, ScenarioConfig and SweepSpec all read step models
    through it, so they cannot disagree."""
    if isinstance(value, str) and spelling(value) in STEP_MODEL_NAMES:
        return spelling(value)
    raise ValueError(f"step_model must be one of {', '.join(STEP_MODEL_NAMES)}, got {value!r}")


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

    Drake deep-copies abstract state for every unrestricted update (into the State its handlers
    write, and back unless they all did nothing); this log never changes after it is made, so its
    deep copy is itself and a control sample costs O(1), not O(events).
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
    """Time derivative of the state in a contact mode (docs/model.md §1; analysis.com_acceleration
    and analysis.foot_acceleration)."""
    delta = x.x_c - x.x_f
    acc_f = analysis.foot_acceleration(delta, u_r, p, mode, mu)
    return x.x_c_dot, analysis.com_acceleration(delta, u_r, p), x.x_f_dot, acc_f


class Dynamics:
    """`flow` and `analysis.friction_cone_margin` for one walker on plain floats, with the constants
    computed once: the Drake plant's derivatives and witnesses call these thousands of times per
    simulated second. The same float operations in the same order, so the results are
    bit-identical (tests/test_plant.py::test_dynamics_is_bit_identical_to_flow_and_cone_margin)."""

    __slots__ = ("com", "foot", "r1", "z_c")

    def __init__(self, p: WalkerParams):
        self.com = p.g / p.z_c  # analysis.com_acceleration: x_c_ddot = (g/z_c) (delta + r1 u_r)
        self.foot = -(p.m1 * p.g / (p.m2 * p.z_c))  # analysis.foot_acceleration, sliding
        self.r1, self.z_c = p.r1, p.z_c

    def flow(self, x_c_dot: float, x_f_dot: float, delta: float, u_r: float, mode: float, mu: float) -> tuple:
        """flow(x, u_r, p, Mode(mode), mu) for delta = x_c - x_f; `mode` is the stored Mode value."""
        acc_c = self.com * (delta + self.r1 * u_r)
        if mode == 0.0:  # Mode.STICK
            return x_c_dot, acc_c, x_f_dot, 0.0
        k = mu * self.z_c if mode == 1.0 else -mu * self.z_c  # Mode.SLIP_FORWARD, else SLIP_BACKWARD
        return x_c_dot, acc_c, x_f_dot, self.foot * (delta + self.r1 * (u_r + k))

    def cone_margin(self, delta: float, u_r: float, mu: float) -> float:
        """analysis.friction_cone_margin(delta, u_r, p, mu) [m]."""
        return self.r1 * mu * self.z_c - abs(delta + self.r1 * u_r)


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
    "at-rest" (also spelled "at_rest"): every new foot lands at rest, so delta_dot jumps to x_c_dot.
    A gait heel strike (recovery=False) lands at rest in both models: in the paper's periodic
    walking the foot is at rest before and after a heel strike, and a swing foot does not
    inherit the stance foot's slide.
    The returned mode is STICK for a foot at rest; the caller checks the friction cone.
    """
    if not math.isfinite(landing_delta):
        raise ValueError(f"step landing_delta must be finite, got {landing_delta}")
    if step_model not in STEP_MODELS:  # anything else would silently act as "paper"
        step_model = parse_step_model(step_model)  # another spelling of a step model, or a ValueError
    if step_model != "paper" or not recovery or x.x_f_dot == 0.0:
        return WalkerState(x.x_c, x.x_c_dot, x.x_c - landing_delta, 0.0), Mode.STICK
    return x._replace(x_f=x.x_c - landing_delta), mode


# ---------------------------------------------------------------------------------------------
# The plant's event rules, shared by the Drake plant, the exact engine and the scipy baseline.
# Each returns the new state and mode and appends the EventRecords it makes to `records`.


def consistent_mode(x: WalkerState, u_r: float, p: WalkerParams, terrain) -> Mode:
    """The contact mode a state implies: sliding in the direction of x_f_dot, else stick or slip
    by the friction cone at x_f under the CoP offset u_r [m]."""
    if x.x_f_dot != 0.0:
        return Mode.SLIP_FORWARD if x.x_f_dot > 0 else Mode.SLIP_BACKWARD
    return analysis.mode_at_rest(x.delta, u_r, p, terrain.mu_at(x.x_f))


def require_consistent_mode(x: WalkerState, mode: Mode, u_r: float, p: WalkerParams, terrain) -> Mode:
    """`mode` if a state may be in it, else ValueError: a sticking foot does not move, a sliding
    one does not move against its mode, and a slide starting at rest goes the way the friction
    cone at x_f under u_r [m] pushes it."""
    if (
        (mode is Mode.STICK and x.x_f_dot != 0.0)
        or (mode is Mode.SLIP_FORWARD and x.x_f_dot < 0.0)
        or (mode is Mode.SLIP_BACKWARD and x.x_f_dot > 0.0)
    ):
        raise ValueError(f"mode {mode.label} is inconsistent with x_f_dot = {x.x_f_dot}")
    at_rest = analysis.mode_at_rest(x.delta, u_r, p, terrain.mu_at(x.x_f))
    if x.x_f_dot == 0.0 and mode is not Mode.STICK and at_rest is not mode:
        raise ValueError(
            f"mode {mode.label} is inconsistent with a foot at rest that the friction cone says is {at_rest.label}"
        )
    return mode


def checked_situation(state, mode, u_r, p: WalkerParams, terrain) -> tuple[WalkerState, float, Mode]:
    """(x, u_r, mode) of a situation a caller gives: `state` (x_c, x_c_dot, x_f, x_f_dot) [m, m/s,
    m, m/s], each finite; u_r [m] finite and saturated; `mode` (a Mode or its name) one the state
    may be in (require_consistent_mode). ValueError naming the field otherwise."""
    if isinstance(state, str) or not hasattr(state, "__len__") or len(state) != 4:
        raise ValueError(f"state must be (x_c, x_c_dot, x_f, x_f_dot) [m, m/s, m, m/s], got {state!r}")
    x = WalkerState(*(require_finite(f"state.{n}", v) for n, v in zip(WalkerState._fields, state, strict=True)))
    u_r = saturate(require_finite("u_r", u_r), p)
    return x, u_r, require_consistent_mode(x, Mode.parse(mode), u_r, p, terrain)


def _record(t, kind, before, mode_before, after, mode_after, terrain) -> EventRecord:
    return EventRecord(t, kind, before, mode_before, after, mode_after, terrain.mu_at(after.x_f))


def check_cone(t: float, x: WalkerState, mode: Mode, u_r: float, p: WalkerParams, terrain, records: list) -> Mode:
    """A resting foot outside the friction cone starts to slide now (a SLIP_ONSET record)."""
    if mode is not Mode.STICK:
        return mode
    new_mode = analysis.mode_at_rest(x.delta, u_r, p, terrain.mu_at(x.x_f))
    if new_mode is not Mode.STICK:
        records.append(_record(t, EventKind.SLIP_ONSET, x, mode, x, new_mode, terrain))
    return new_mode


def take_step(t, x: WalkerState, mode: Mode, landing_delta: float, kind: EventKind, u_r: float, p: WalkerParams,
              terrain, step_model: str, records: list) -> tuple[WalkerState, Mode]:  # fmt: skip
    """A step (heel strike or recovery step, `kind`) lands by step_reset; then the cone decides."""
    recovery = kind is EventKind.RECOVERY_STEP
    x_new, mode_new = step_reset(x, mode, landing_delta, step_model, recovery=recovery)
    records.append(_record(t, kind, x, mode, x_new, mode_new, terrain))
    return x_new, check_cone(t, x_new, mode_new, u_r, p, terrain, records)


def slide_is_over(x: WalkerState, mode: Mode, u_r: float, p: WalkerParams, terrain) -> bool:
    """A 'slide' against its mode's direction, or at rest and pushed against it, has ended.

    The slip-end witness needs a foot speed of the right sign first; a slide that stops right at
    its onset (or a slip set on a resting foot) never gives it one, so the next sample ends it.
    """
    sign = 1.0 if mode is Mode.SLIP_FORWARD else -1.0
    if sign * x.x_f_dot < 0.0:
        return True
    acc = analysis.foot_acceleration(x.delta, u_r, p, mode, terrain.mu_at(x.x_f))
    return x.x_f_dot == 0.0 and sign * acc < 0.0


def end_slip(t, x: WalkerState, mode: Mode, u_r: float, p: WalkerParams, terrain, records: list):
    """The sliding foot stops (slip_end_reset): it sticks or slides the other way (a SLIP_END record)."""
    x_new, mode_new = slip_end_reset(x, u_r, p, terrain.mu_at(x.x_f))
    records.append(_record(t, EventKind.SLIP_END, x, mode, x_new, mode_new, terrain))
    return x_new, mode_new


def start_slip(t, x: WalkerState, u_r: float, p: WalkerParams, terrain, records: list) -> Mode:
    """The slip-onset witness fired: the foot slides by the cone, or (localized a hair before the
    edge) the way it is heading (a SLIP_ONSET record)."""
    new_mode = analysis.mode_at_rest(x.delta, u_r, p, terrain.mu_at(x.x_f))
    if new_mode is Mode.STICK:
        new_mode = slip_direction(x, u_r, p)
    records.append(_record(t, EventKind.SLIP_ONSET, x, Mode.STICK, x, new_mode, terrain))
    return new_mode


def sample(t, x: WalkerState, mode: Mode, u_r: float, request, p: WalkerParams, terrain, step_model: str,
           records: list) -> tuple[WalkerState, Mode]:  # fmt: skip
    """A control sample with the new ankle input u_r: a requested recovery step lands now, else a
    slide that is over ends; then a resting foot outside the cone starts to slide."""
    if request is not None and request.now > 0.5:
        x, mode = take_step(t, x, mode, request.landing_delta, EventKind.RECOVERY_STEP, u_r, p, terrain, step_model,
                            records)  # fmt: skip
    elif mode is not Mode.STICK and slide_is_over(x, mode, u_r, p, terrain):
        x, mode = end_slip(t, x, mode, u_r, p, terrain, records)
    return x, check_cone(t, x, mode, u_r, p, terrain, records)


def leave_reach(t, x: WalkerState, mode: Mode, max_reach: float, terrain, records: list, *, reset: bool) -> str:
    """The CoM is out of the leg's reach max_reach [m]: the run ends here; the termination message.

    Behind the foot (delta <= -max_reach), after a reset (a step that lands with |delta+| >
    max_reach) or not moving forward, it is a fall: a FALL record at this instant. Ahead of the
    foot and moving forward, as when delta rises through +max_reach during the flow, it is
    forward progress (the safe set of docs/model.md §4: the walker is past its foot and its next
    step catches it): no record. The Drake plant, the exact engine and the forecast all call this.
    """
    if reset or x.delta < 0.0 or x.delta_dot <= 0.0:
        records.append(_record(t, EventKind.FALL, x, mode, x, mode, terrain))
        return f"{FELL}: |delta| = {abs(x.delta):.3f} m exceeds the leg reach {max_reach:g} m"
    return (
        f"{PROGRESS}: delta = {x.delta:.3f} m passed the leg reach {max_reach:g} m ahead of the foot, moving "
        f"forward at {x.delta_dot:.3f} m/s (not a fall: the next step catches the walker)"
    )
