"""When and where the first recovery step must land, forecast in closed form from a slip onset.

The slip-mode regions and the step growth of docs/model.md §3.7 assume that the slip persists on one
friction coefficient. A real slide ends (docs/model.md §1, the slip-end verdict) or carries the foot off
the patch onto other ground, and the controller reacts to each change: its reaction-delay clock
restarts whenever the state stops being fall-prone. `forecast_first_step` follows all of that. From
the state at time t it runs the exact engine's closed-form flows and event times (`drake_slip.exact`:
slip end, slip onset, patch edges, the fall, the gait's heel strike; no integration), lets
`policy.decide` decide at the ticks, and stops at the first recovery step, returning its time, the
state it is taken from and the landing of `policy.recovery_landing` with no length limit; a heel
strike first means no recovery step is needed. Nothing before t is used except what the arguments
say: the ankle holds u_r until the next tick and the controller's memory is fresh.

Between events most ticks provably repeat the previous decision: a fall-prone state under u_max
stays fall-prone (its divergent margin under u_max, m(u_max)(t) = m(u_max)(0) exp(omega t), keeps
its sign, docs/model.md §2) and a stable state under u_r = 0 stays stable; the contact mode and mu do not
change before the next event. Those ticks are jumped over, so a forecast costs a few closed-form
evaluations per event rather than one decision per millisecond (`every_tick=True` decides at every
tick: the same forecast).

Units: [m], [s], [m/s].
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

from drake_slip.exact import TIE, Engine
from drake_slip.hybrid import EventKind, WalkerState, checked_situation
from drake_slip.labels import Mode
from drake_slip.validation import require_finite, require_positive

__all__ = ["HORIZON", "StepForecast", "forecast_first_step"]

HORIZON = 3.0  # [s] looked ahead by default: a recovery step that has not come by then never comes


@dataclass(frozen=True)
class StepForecast:
    """The first recovery step after time t, as the controller will take it.

    `needed` False: no step within the horizon (the walker recovers with the ankle alone, or
    falls first: `fell`). Otherwise `t` [s] is the tick the step lands, `state`/`mode` what it is
    taken from, `landing` the delta+ [m] the policy chooses with no length limit and `length`
    = |landing - state.delta| [m]. `slip_ended`: a slip ended before the step; `edges_crossed`:
    how many times the sliding foot crossed a friction-patch edge.
    """

    needed: bool
    fell: bool
    t: float = math.nan
    state: WalkerState | None = None
    mode: Mode | None = None
    landing: float = math.nan
    length: float = math.nan
    slip_ended: bool = False
    edges_crossed: int = 0

    def within(self, max_step: float) -> bool:
        """True if at most one step of at most max_step [m] recovers: no step is needed and the
        walker does not fall, or the step's length is at most max_step."""
        if isinstance(max_step, bool) or not isinstance(max_step, numbers.Real) or not max_step > 0.0:
            raise ValueError(f"max_step must be > 0 [m] (inf: no limit), got {max_step!r}")
        if not self.needed:
            return not self.fell
        return self.length <= max_step


def forecast_first_step(
    config, t, state, mode, u_r=0.0, *, decide_now=False, horizon=HORIZON, every_tick=False
) -> StepForecast:
    """Forecast the first recovery step from `state` (x_c, x_c_dot, x_f, x_f_dot) in contact mode
    `mode` at time t [s] under the scenario `config`'s walker, terrain, policy, step model, control
    period and gait (its duration is not used), with u_r [m] held until the next tick.

    Ticks are at multiples of the control period. The first decision is at the first tick after t
    (the state is that of an event at t, like a slip onset, handled after a tick at t), or with
    `decide_now` at the first tick at or after t (a state sampled at a tick). The forecast ends at
    the first recovery step, at a gait heel strike (no step needed), or at the fall.
    `horizon` [s]: how far to look. `every_tick`: decide at every tick instead of jumping over
    the ticks that repeat a decision (for testing; the same forecast).
    """
    if config.control_period is None:
        raise ValueError("forecast_first_step needs a sampled controller: config.control_period must not be None")
    if config.constant_ankle is not None or not config.policy.steps_enabled:
        raise ValueError("forecast_first_step needs the closed-loop controller with steps enabled")
    t = require_finite("t", t)
    horizon = require_positive("horizon", horizon)
    x, u_r, mode = checked_situation(state, mode, u_r, config.params, config.terrain)
    # The paper policy's landing with no length limit; the hybrid strategy's landings are within it.
    policy = config.policy
    if policy.strategy == "paper":
        policy = dataclasses.replace(policy, max_step_length=math.inf)
    engine = Engine(
        dataclasses.replace(config, initial_state=tuple(x), policy=policy, duration=t + horizon),
        coast=not every_tick,
        log=False,
    )
    engine.t, engine.x, engine.mode, engine.u = t, x, mode, u_r
    h = engine.h
    if decide_now:
        k = math.ceil(t / h - TIE / h)  # the first tick at or after t
    else:
        k = math.floor(t / h + TIE / h) + 1  # the first tick after t (an event within TIE before a tick follows it)

    def stepped(e: Engine) -> bool:
        return any(r.kind in (EventKind.HEEL_STRIKE, EventKind.RECOVERY_STEP) for r in e.records)

    # The engine jumps over the ticks that repeat a decision (exact.Engine._repeats_until).
    engine.run(k, until=stepped)
    first = next((r for r in engine.records if r.kind in (EventKind.HEEL_STRIKE, EventKind.RECOVERY_STEP)), None)
    if first is not None and first.kind is EventKind.RECOVERY_STEP:
        landing = engine.decision.step.landing_delta
        return _forecast(
            engine, needed=True, fell=False, t=first.t, state=first.before, mode=first.mode_before, landing=landing,
            length=abs(landing - first.before.delta),
        )  # fmt: skip
    # A heel strike first: walking on. Else the CoM left the leg's reach (hybrid.leave_reach, as in
    # both engines): behind the foot a fall, ahead of it forward progress (docs/model.md §4); or the
    # horizon came first.
    return _forecast(engine, needed=False, fell=engine.fell and first is None)


def _forecast(engine: Engine, **fields) -> StepForecast:
    return StepForecast(
        slip_ended=any(r.kind is EventKind.SLIP_END for r in engine.records),
        edges_crossed=engine.edges_crossed,
        **fields,
    )
