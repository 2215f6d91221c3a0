"""The hybrid-aware recovery policy, RecoveryPolicy(strategy="hybrid"): it decides when and where
to step from what the hybrid model will do, not from the persisting-slip regions.

The paper's controller steps once the state is fall-prone in its current contact mode, a verdict
that assumes the slip persists; a slide that ends, or carries the foot onto grippy ground, can turn
that verdict round, stop its reaction clock and leave it stepping late or not at all. This policy:

- reacts to the slip onset (or to a fall-prone state while sticking): its reaction-delay clock
  starts at the first tick of the alert and runs while the alert lasts;
- once the delay has passed (and the last step is min_step_interval ago), looks ahead with the
  exact hybrid engine (drake_slip.oracle.Lookahead: the slip ending, patch edges, heel strikes, the
  fall): if the ankle law alone does not fall within `horizon`, it takes no step, and trusts that
  verdict until it expires (Memory.safe_until: no lookahead at all in between); otherwise it steps
  now, at the first landing the lookahead shows to recover: a landing stable with the policy's step
  margin where one recovers, else the oracle's candidates nearest the foot: at most LANDINGS of
  them, and in one tick only until the continuations have simulated EVENT_BUDGET events (the next
  tick goes on from the next candidate: Memory.next_landing), so the worst tick fits the control
  period's budget of a few milliseconds;
- if no landing recovers now, it takes the paper's step (policy.recovery_landing) if the paper's
  controller recovers from it (with a second step), or on the last tick before the foreseen fall;
  else it waits (a step may recover later: the slide ending, the foot reaching other ground) and
  looks again after as long as it has waited (1, 2, 4, ... ticks, at most MAX_WAIT) and on the last
  tick before the fall.

The ankle is always the paper's law (manifold tracking, bang-bang with hysteresis). Every step it
takes is one the oracle's action class contains, so it cannot beat the oracle either.

Units: [m], [s].
"""

from __future__ import annotations

import dataclasses
import math

from drake_slip.hybrid import NO_STEP, StepRequest, WalkerState
from drake_slip.labels import Mode, Region
from drake_slip.oracle import Lookahead, Snapshot
from drake_slip.policy import Decision, Memory, decide, recovery_landing
from drake_slip.validation import require_positive

__all__ = ["HORIZON", "HybridStrategy"]

HORIZON = 3.0  # [s] looked ahead from a due tick: a fall that has not come by then is not foreseen
LANDINGS = 10  # landings tried at most before it falls back on the paper's step or waits
EVENT_BUDGET = 30  # events simulated in one tick (~0.1 ms each) before the next landing waits for the next tick
MAX_WAIT = 0.008  # [s] while no step recovers, it looks again after 1, 2, 4, ... ticks, at most this long


class HybridStrategy:
    """`decide(x, mode, t, memory) -> policy.Decision` for RecoveryPolicy(strategy="hybrid"), with
    the walker, terrain, step model, control period [s], gait and leg reach [m] it looks ahead in."""

    def __init__(self, *, policy, params, terrain, step_model, control_period, gait=None, max_reach=0.6,
                 horizon=HORIZON):  # fmt: skip
        from drake_slip.scenarios import ScenarioConfig

        if control_period is None:
            raise ValueError("strategy 'hybrid' needs a sampled controller: control_period must not be None")
        self.policy, self.p, self.terrain, self.step_model = policy, params, terrain, step_model
        self.h = require_positive("control_period", control_period)
        self.horizon = require_positive("horizon", horizon)
        config = ScenarioConfig(
            name="hybrid-lookahead",
            description="the hybrid strategy's model of the walk ahead",
            params=params, terrain=terrain, gait=gait, policy=policy, step_model=step_model,
            control_period=control_period, max_reach=max_reach, initial_state=(0.0, 0.0, 0.0, 0.0),
            duration=horizon,
        )  # fmt: skip
        self.look = Lookahead(config)
        self.law_policy = self.look.law_policy
        self.margin_policy = dataclasses.replace(policy, strategy="paper")
        self.lookaheads = 0  # due ticks that looked ahead (for benchmarks)

    def decide(self, x: WalkerState, mode: Mode, t: float, memory: Memory) -> Decision:
        law = decide(self.law_policy, self.p, self.terrain, self.step_model, x, mode, t, memory)
        u, region, active = law.u_r, law.region, law.memory.ankle_active
        since, last, safe_until = memory.fall_prone_since, memory.last_step_at, memory.safe_until
        policy = self.policy
        alert = mode is not Mode.STICK or region is Region.FALL_PRONE
        if not alert or not policy.steps_enabled:
            return Decision(u, NO_STEP, region, Memory(active, math.nan, last, safe_until))
        if math.isnan(since):
            since = t
        due = t >= since + policy.reaction_delay - 1e-9 and (
            last == -math.inf or t >= last + policy.min_step_interval - 1e-9  # (-inf + inf is NaN)
        )
        if not due or t < safe_until:
            return Decision(u, NO_STEP, region, Memory(active, since, last, safe_until, memory.next_landing))
        self.lookaheads += 1
        end, events = t + self.horizon, self.look.events
        snap = Snapshot(round(t / self.h), t, x, mode, u, memory, u, law.memory)
        until = self.look.law_future(snap, end)
        if until > t:
            return Decision(u, NO_STEP, region, Memory(active, since, last, until))
        fall = self.look.fall_time
        landings = self._landings(snap)[:LANDINGS]
        first = min(int(memory.next_landing), len(landings))
        for i in range(first, len(landings)):
            if i > first and self.look.events - events >= EVENT_BUDGET and fall > t + 2.0 * self.h:
                # Out of this tick's budget (one landing at least a tick): the next tick goes on from this one.
                return Decision(u, NO_STEP, region, Memory(active, since, last, t + 0.5 * self.h, i))
            until = self.look.step_future(snap, landings[i], end)
            if until > t:
                return Decision(u, StepRequest(1.0, landings[i]), region, Memory(active, since, t, until))
        # No single step recovers now. The paper's step, if the paper's controller (a second step
        # after min_step_interval) recovers from it, or if this is the last tick before the fall;
        # else wait: a step may recover later (the slide ending, the foot reaching other ground).
        landing = recovery_landing(self.margin_policy, self.p, self.terrain, self.step_model, x, mode, u)
        if fall < t + 2.0 * self.h or (
            region is Region.FALL_PRONE and self.look.paper_future(snap, landing, end) > t
        ):
            return Decision(u, StepRequest(1.0, landing), region, Memory(active, since, t, -math.inf))
        # Wait: look again after as long as it has waited (1, 2, 4, ... ticks, at most MAX_WAIT), and
        # on the last tick before the fall; no step is taken before then (safe_until).
        waited = t - (since + policy.reaction_delay)
        again = min(t + min(max(waited, self.h), MAX_WAIT), fall - 1.5 * self.h)
        return Decision(u, NO_STEP, region, Memory(active, since, last, max(again, t + 0.5 * self.h)))

    def _landings(self, snap: Snapshot) -> list[float]:
        """Landings stable with the step margin in their landing mode first (shortest first), then
        the oracle's candidates."""
        p, delta = self.p, snap.x.delta
        a = p.r1 * p.u_max
        stable = []
        for lo, hi, need in self.look.landing_intervals(snap):
            low = max(lo, need + a + self.policy.step_margin)  # need is B^rf; B^rs lies a further
            if low <= hi:
                stable.append(min(max(delta, low), hi))
        stable.sort(key=lambda v: abs(v - delta))
        return stable + [v for v in self.look.candidates(snap) if v not in stable]
