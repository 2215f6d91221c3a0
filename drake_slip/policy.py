"""The slip-recovery decision of paper section IV.A as a pure function, one call per control tick.

`decide` is what `systems.RecoveryController` computes at each sample; any other engine calling
it makes the same decisions. Scalars only (it runs in the control loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from drake_slip import analysis
from drake_slip.hybrid import NO_STEP, STEP_MODELS, StepRequest, WalkerState
from drake_slip.labels import Mode, Region
from drake_slip.params import Terrain, WalkerParams
from drake_slip.validation import require_finite, require_nonnegative, require_positive

STRATEGIES = ("paper", "hybrid")


@dataclass(frozen=True, kw_only=True)
class RecoveryPolicy:
    """How the controller recovers (paper IV.A); units in brackets."""

    desired_state: tuple[float, float] | None = None  # x^d = (delta_d [m], delta_dot_d [m/s]) for
    #   the stable-region law (14)/(15); None: u_r = 0 while stable
    hysteresis: float = 0.005  # bang-bang releases u_max once m_rs exceeds this [m], >= 0
    step_margin: float = 0.02  # added to the minimal recovery step [m], >= 0
    reaction_delay: float = 0.0  # from detecting fall-prone to the recovery step's touchdown [s], >= 0
    max_step_length: float = math.inf  # longest recovery step |x_st| [m], > 0
    min_step_interval: float = 0.25  # a new swing takes time: recovery steps at least this far apart [s], >= 0;
    #   inf: at most one recovery step
    steps_enabled: bool = True  # False: never take a recovery step (ankle only)
    strategy: str = "paper"  # "paper": step when fall-prone, by the closed forms (section IV.A);
    #   "hybrid": react to the slip onset and step where the exact hybrid model says the step
    #   recovers (drake_slip.hybrid_strategy; needs a sampled controller)

    def __post_init__(self):
        if self.strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {', '.join(STRATEGIES)}, got {self.strategy!r}")
        if self.desired_state is not None:
            d = self.desired_state
            if isinstance(d, str) or not hasattr(d, "__len__") or len(d) != 2:
                raise ValueError(f"desired_state must be None or (delta_d [m], delta_dot_d [m/s]), got {d!r}")
            object.__setattr__(
                self,
                "desired_state",
                (
                    require_finite("desired_state[0]", self.desired_state[0]),
                    require_finite("desired_state[1]", self.desired_state[1]),
                ),
            )
        object.__setattr__(self, "hysteresis", require_nonnegative("hysteresis", self.hysteresis))
        object.__setattr__(self, "step_margin", require_nonnegative("step_margin", self.step_margin))
        object.__setattr__(self, "reaction_delay", require_nonnegative("reaction_delay", self.reaction_delay))
        if _is_inf(self.min_step_interval):  # at most one recovery step
            object.__setattr__(self, "min_step_interval", math.inf)
        else:
            object.__setattr__(
                self, "min_step_interval", require_nonnegative("min_step_interval", self.min_step_interval)
            )
        if _is_inf(self.max_step_length):  # unlimited
            object.__setattr__(self, "max_step_length", math.inf)
        else:
            object.__setattr__(self, "max_step_length", require_positive("max_step_length", self.max_step_length))
        if not isinstance(self.steps_enabled, bool):
            raise ValueError(f"steps_enabled must be True or False, got {self.steps_enabled!r}")


def _is_inf(x) -> bool:
    return isinstance(x, (float, int)) and not isinstance(x, bool) and x == math.inf


# [m] A landing keeps this far from the friction cone's edge, so that the rounding of
# x_f+ = x_c - delta+ cannot decide between sticking and slipping.
CONE_CLEARANCE = 1e-9


class Memory(NamedTuple):
    """What the controller remembers between ticks (all floats but the flag: the Drake controller
    keeps it as a vector)."""

    ankle_active: bool = False  # bang-bang u_max is on
    fall_prone_since: float = math.nan  # [s] when the state became fall-prone ("hybrid": when the
    #   slip or the fall-prone state began); NaN while it is not
    last_step_at: float = -math.inf  # [s] of the last recovery step
    safe_until: float = -math.inf  # [s] "hybrid": the lookahead showed no fall before this time
    #   (inf: never) following the ankle law, so no step is needed before it
    next_landing: float = 0.0  # "hybrid": the landing candidate to try first (a tick out of budget stopped there)


class Decision(NamedTuple):
    u_r: float  # commanded CoP offset [m], |u_r| <= u_max
    step: StepRequest  # the plant's step_command input
    region: Region  # of the state in its current contact mode
    memory: Memory  # for the next tick


def decide(
    policy: RecoveryPolicy,
    p: WalkerParams,
    terrain: Terrain,
    step_model: str,
    x: WalkerState,
    mode: Mode,
    t: float,
    memory: Memory,
) -> Decision:
    """The controller's decision at time t [s] for state x in contact mode `mode`.

    stable: the tracking law (14)/(15) toward policy.desired_state, used only when it reaches
    the target, clipped to u_max (else u_r = 0); recoverable: bang-bang u_max with hysteresis;
    fall-prone: u_max and, after the reaction delay, a recovery step at the placement of
    docs/model.md §3.6 plus the margin; a state still fall-prone after a (clipped) step gets its next
    step no sooner than policy.min_step_interval later.
    """
    # One cheap chained test per control tick; a wrong object would otherwise fail deep inside with an
    # AttributeError, a bad step model only once a step is due, a NaN time never react (t - t: NaN for inf).
    if (
        type(policy) is not RecoveryPolicy
        or type(p) is not WalkerParams
        or type(mode) is not Mode
        or type(terrain) is not Terrain
        or type(x) is not WalkerState
        or type(memory) is not Memory
        or step_model not in STEP_MODELS
        or type(t) is not float
        or t - t != 0.0
    ):
        t, mode = _checked_arguments(policy, p, mode, terrain, step_model, x, t, memory)
    mu = terrain.mu_at(x.x_f)
    delta, delta_dot = x.delta, x.delta_dot
    # analysis.divergent_margin without re-checking what was just checked; NaN or inf in x is
    # caught here and named by the checked call.
    m_rs = analysis._margin(delta, delta_dot, p, mode, mu, 0.0)
    if m_rs - m_rs != 0.0:
        analysis.divergent_margin(delta, delta_dot, p, mode, mu)
    region = analysis.region_from_margin(m_rs, p)  # = analysis.classify(delta, delta_dot, ...)
    u_r, active = analysis.bang_bang_control(m_rs, memory.ankle_active, p, policy.hysteresis)
    if not active and region is Region.STABLE and policy.desired_state is not None:
        u_r = _tracking(policy.desired_state, delta, delta_dot, p, mode, mu)

    since, last_step = memory.fall_prone_since, memory.last_step_at
    step = NO_STEP
    if region is Region.FALL_PRONE and policy.steps_enabled:
        if math.isnan(since):
            since = t
        # A tiny tolerance: ticks are floating-point multiples of the period.
        reacted = t >= since + policy.reaction_delay - 1e-9
        spaced = last_step == -math.inf or t >= last_step + policy.min_step_interval - 1e-9  # (-inf + inf is NaN)
        if reacted and spaced:
            step = StepRequest(1.0, recovery_landing(policy, p, terrain, step_model, x, mode, u_r))
            last_step = t
    else:
        since = math.nan
    return Decision(u_r, step, region, Memory(active, since, last_step, memory.safe_until, memory.next_landing))


def _checked_arguments(policy, p, mode, terrain, step_model, x, t, memory) -> tuple[float, Mode]:
    """decide's arguments checked one by one, for a clear ValueError; returns t as a float and the Mode."""
    for name, value, kind in (("policy", policy, RecoveryPolicy), ("p", p, WalkerParams), ("terrain", terrain, Terrain),
                              ("x", x, WalkerState), ("memory", memory, Memory)):  # fmt: skip
        if not isinstance(value, kind):
            raise ValueError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
    for name, value in zip(WalkerState._fields, x, strict=True):
        require_finite(f"x.{name}", value)
    if step_model not in STEP_MODELS:
        raise ValueError(f"step_model must be one of {', '.join(STEP_MODELS)}, got {step_model!r}")
    return require_finite("t", t), Mode.parse(mode)


def _tracking(desired, delta, delta_dot, p, mode, mu) -> float:
    if delta == desired[0]:
        return 0.0
    control = analysis.tracking_control(delta, delta_dot, desired[0], desired[1], p, mode, mu)
    if not control.reaches:
        return 0.0
    return min(max(control.u_r, -p.u_max), p.u_max)


def recovery_landing(
    policy: RecoveryPolicy,
    p: WalkerParams,
    terrain: Terrain,
    step_model: str,
    x: WalkerState,
    mode: Mode,
    u_r: float,
) -> float:
    """delta+ [m] of the shortest recovery step that makes the state stable where it lands (the
    stable landing nearest the current foot).

    With the paper's step model a sliding foot lands sliding (delta_dot continuous) and the
    slip-mode formula x_st = -(delta + delta_dot/omega_s + k) applies (and the step must also
    be stable once the slide stops); a foot landing at rest
    has delta_dot+ = x_c_dot and sticks or slips by the friction cone at the landing point, so
    the shortest step stable in the mode it lands in is taken. The friction coefficient is the
    one where the foot lands. The step is clipped to policy.max_step_length.
    """
    if step_model not in STEP_MODELS:
        raise ValueError(f"step_model must be one of {', '.join(STEP_MODELS)}, got {step_model!r}")
    # The requirement depends on mu where the foot lands, which depends on the step: over the
    # friction zones, each landing inside its own zone, take the stable landing nearest the current
    # foot (the shortest step; the most negative delta+ would step far forward, out of reach).
    best, best_length = math.inf, math.inf
    for x_start, x_end, mu in terrain.zones():
        # x_f+ = x_c - delta+ in [x_start, x_end)  <=>  delta+ in (x_c - x_end, x_c - x_start]
        zone = (math.nextafter(x.x_c - x_end, math.inf), x.x_c - x_start)
        for low, high in _stable_landings(p, step_model, x, mode, u_r, mu, policy.step_margin):
            low, high = max(low, zone[0]), min(high, zone[1])
            if low > high:
                continue
            landing = min(max(x.delta, low), high)
            toward = high if landing == low else low  # rounding at the zone's edge: nudge inward
            while not x_start <= x.x_c - landing < x_end and landing != toward:
                landing = math.nextafter(landing, toward)
            if x_start <= x.x_c - landing < x_end and abs(landing - x.delta) < best_length:
                best, best_length = landing, abs(landing - x.delta)
    if best_length <= policy.max_step_length:
        return best  # not x.delta + x_st: that rounding could put the foot across a zone edge
    return x.delta + math.copysign(policy.max_step_length, best - x.delta)


def _stable_landings(p, step_model, x: WalkerState, mode, u_r, mu, margin) -> list[tuple[float, float]]:
    """Closed intervals of delta+ [m] where the new foot is stable (by `margin`) in the mode it
    lands in, on ground of friction mu."""
    v = x.x_c_dot  # delta_dot once the new foot is at rest
    stick_need = -v / p.omega_n + margin
    if step_model == "paper" and x.x_f_dot != 0.0:
        # Lands sliding in the same mode with delta_dot unchanged: delta+ on that mode's B^rs
        # plus the margin. The slide ends (at once on a grippy patch), so the foot must also be
        # stable sticking with delta_dot = x_c_dot.
        sliding_need = x.delta + analysis.recovery_step(x.delta, x.delta_dot, p, mode, mu, margin)
        return [(max(sliding_need, stick_need), math.inf)]
    # At rest the friction cone at the landing decides the mode: the new foot slips forward
    # (CoM far behind it), sticks, or slips backward; each with its own stable set.
    limit, shift = p.r1 * mu * p.z_c, p.r1 * u_r
    forward_need = -v / p.omega_s - mu * p.z_c + margin
    backward_need = mu * p.z_c - v / p.omega_s + margin
    return [
        (forward_need, -limit - shift - CONE_CLEARANCE),
        (max(stick_need, -limit - shift + CONE_CLEARANCE), limit - shift - CONE_CLEARANCE),
        (max(backward_need, limit - shift + CONE_CLEARANCE), math.inf),
    ]
