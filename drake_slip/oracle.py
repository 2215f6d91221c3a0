"""Ground truth of recoverability: is a situation recoverable by ANY admissible action, and how?

The paper's regions estimate recoverability with closed forms that assume the slip persists, and
its controller is one simple policy. `recoverability(config, t, state, mode)` answers the question
itself, by search over a stated class of actions, each simulated exactly by the closed-form hybrid
engine (`drake_slip.exact`: the slip ending, patch edges, heel strikes, the fall; no integration).

The admissible actions (docs/oracle.md states the class, the search and what is proven):

- Ankle: before the step, one of four inputs, each held from t on: the paper controller's own ankle
  law (manifold tracking, bang-bang u_max with hysteresis; `policy.decide` with steps disabled),
  or a constant u_r in {+u_max, 0, -u_max}. After the (last) step, the paper's ankle law.
- Steps: none ("ankle only": each of the four inputs held throughout), one, or up to two recovery
  steps. A step lands at a control tick no earlier than t + reaction_delay (and after t), anywhere
  with |delta+ - delta| <= max_step_length and |delta+| <= max_reach, in the config's step model
  (the friction cone where it lands decides stick or slip). A second step comes at least
  min_step_interval after the first; between the two the paper's ankle law acts.
- After the last step the walk goes on with the paper's controller, steps disabled, to the end of
  the scenario (config.duration, or t + horizon). "Recovered" means it does not fall: the CoM never
  leaves the leg's reach behind the foot, and no step lands out of reach.

The class contains every action of the paper's controller (its ankle law before its first step,
its landing clipped to the step limit, at a tick past its reaction delay), so no controller can
recover where the oracle says impossible: that would be an oracle bug, and the tests look for it.

The search samples the window of step ticks (the first allowed tick, evenly spaced samples, every
change between two samples bisected to one tick) and reduces the landings to closed-form
candidates: for each friction zone within reach and each contact mode the new foot can land in, an
interval of delta+, of which it simulates the landing nearest the current foot, the shortest one
that the closed form says is not fall-prone in its landing mode, the midpoint, the most stable end
and a 2 cm lattice. A recovering band narrower than that between candidates can be missed; brute
force on random cases measures how often (tests/oracle_brute_force.py). A simulation stops early
once the walker is provably safe (sticking and stable on ground where no slip can happen, walking
on the nominal gait).

Units: [m], [s], [m/s].
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

from drake_slip.exact import TIE, Engine
from drake_slip.hybrid import NO_STEP, EventKind, StepRequest, WalkerState, checked_situation, saturate
from drake_slip.labels import Mode, Region
from drake_slip.policy import CONE_CLEARANCE, Decision, Memory, decide
from drake_slip.validation import require_finite, require_positive

__all__ = ["ANKLE_INPUTS", "Lookahead", "OracleResult", "Snapshot", "recoverability"]

ANKLE_INPUTS = ("law", "+u_max", "0", "-u_max")  # the pre-step ankle inputs, in search order
LANDING_TOL = 1e-4  # [m] the recovering landings at the best tick are bisected to this
LATTICE = 0.02  # [m] spacing of the lattice of landings tried after the closed-form candidates
_EDGE = 1e-9  # [m] landings keep this far inside a zone or cone interval (rounding of x_c - delta+)
_SAMPLES = 24  # samples of the window of step ticks; changes between samples are bisected to one tick


@dataclass(frozen=True)
class OracleResult:
    """What is recoverable from a situation, and how (see the module docstring for the class).

    recoverable: by the ankle alone or one step; recoverable_2: by at most two steps; needs_step:
    the ankle alone falls (every input). For the best first step: `step_t` [s], the earliest tick at
    which one step recovers; `step_length` [m], the shortest step that recovers then, landing at
    `landing` (delta+ [m]) with the pre-step ankle input `ankle` (an ANKLE_INPUTS name); `landings`,
    the intervals of delta+ [m] that recover at step_t (to LANDING_TOL); `margin` [m], how much
    the step limit exceeds step_length. NaN (and empty) when no step is needed or none recovers.
    `window`: the intervals [first, last] [s] of the ticks at which one step recovers.
    `second_step`: (t [s], delta+ [m]) of a second step that recovers where one cannot, else None.
    `simulations`: how many continuations were simulated (the search's cost).
    """

    recoverable: bool
    recoverable_2: bool
    needs_step: bool
    step_t: float = math.nan
    step_length: float = math.nan
    landing: float = math.nan
    ankle: str = ""
    landings: tuple[tuple[float, float], ...] = ()
    margin: float = math.nan
    window: tuple[tuple[float, float], ...] = ()
    first_step: tuple[float, float] | None = None
    second_step: tuple[float, float] | None = None
    simulations: int = 0


class Snapshot(NamedTuple):
    """The walker just before a control tick's update: what a decision at that tick sees (state,
    contact mode, the held input, the controller memory), and the input and memory the tick
    applies besides a step."""

    k: int  # tick index: t = k * control_period
    t: float  # [s]
    x: WalkerState
    mode: Mode
    u_held: float  # [m]
    memory: Memory
    u_next: float  # [m]
    mem_next: Memory


class Lookahead:
    """Continuations of a scenario under the paper's ankle law with steps disabled, simulated by the
    exact engine: the oracle's and the hybrid policy's model of what the walker will do.

    `step_works(snap, landing, end)`: a recovery step at the snapshot's tick, then the law to `end`
    [s]: does the walker survive? `law_works(snap, end)`: the same without a step.
    `landing_intervals` and `candidates` give the closed-form landings a search tries.
    `simulations` counts the continuations run, `events` the events they simulated.
    """

    def __init__(self, config):
        if config.control_period is None:
            raise ValueError("a lookahead needs a sampled controller: config.control_period must not be None")
        self.p, self.terrain, self.step_model = config.params, config.terrain, config.step_model
        self.h, self.policy = config.control_period, config.policy
        # The law: the paper's controller with steps disabled (no limit: it takes no step anyway).
        self.law_policy = dataclasses.replace(
            config.policy, strategy="paper", steps_enabled=False, max_step_length=math.inf
        )
        self.law_config = dataclasses.replace(
            config, policy=self.law_policy, constant_ankle=None, initial_state=config.initial_state or (0.0,) * 4
        )
        self.reach, self.max_step = config.max_reach, config.policy.max_step_length
        self.simulations = 0
        self.events = 0  # the events those continuations simulated (their cost: ~0.1 ms each)
        self.fall_time = math.inf  # [s] of the fall in the last `future`, inf if none
        self._safe_x = _safe_ground_start(config)
        # The paper's controller itself, steps on: what it would make of a step it took.
        paper = dataclasses.replace(config.policy, strategy="paper")
        self.paper_config = dataclasses.replace(self.law_config, policy=paper)

    def engine(self, start, end: float, ankle: str = "law") -> Engine:
        """An engine at `start` = (t, x, mode, u, memory), run to `end` [s], under the ankle input."""
        hold = None if ankle == "law" else {"+u_max": 1.0, "0": 0.0, "-u_max": -1.0}[ankle] * self.p.u_max
        engine = Engine(self.law_config, coast=True, hold=hold, log=False)
        engine.t, engine.x, engine.mode, engine.u, engine.memory = start
        engine.t_end = end
        return engine

    def next_tick(self, t: float) -> int:
        """The index of the first tick after time t [s] (an event at t follows a tick at t)."""
        return math.floor(t / self.h + TIE / self.h) + 1

    def safe(self, engine: Engine) -> bool:
        """True once the walker provably never falls again without a step: sticking and stable, the
        ankle idle, on ground that cannot slip (_safe_ground_start), and with a gait, its next heel
        strike within the reach and the gait's step limit (the walker is then on the nominal gait
        for good: docs/oracle.md)."""
        x, mode, p = engine.x, engine.mode, self.p
        if mode is not Mode.STICK or engine.u != 0.0 or engine.memory.ankle_active or x.x_f < self._safe_x:
            return False
        if self.policy.desired_state is not None or x.delta + x.delta_dot / p.omega_n <= 0.0:
            return False
        gait = engine.gait
        if gait is None:
            return True  # stable on ground that cannot slip: it leaves the reach forward (progress)
        # The next heel strike lands at -d_new, d_new^2 = (E - E_nominal)/omega^2 + d^2 (the orbital
        # energy E is conserved in the stance); the next stance then has the nominal energy.
        w2 = p.omega_n**2
        energy = x.delta_dot**2 - w2 * x.delta**2
        d = gait.half_step
        d_new2 = max((energy - gait.orbital_energy(p)) / w2 + d * d, 0.0)
        return x.delta <= d and d_new2 <= min(self.reach, gait.max_step_length - d) ** 2

    def future(self, engine: Engine, k: int) -> float:
        """Run the engine from tick k to its end, or until provably safe: -inf if the walker falls,
        inf if it is safe for good, else the end time [s] (no fall before it)."""
        self.simulations += 1
        engine.run(k, until=self.safe)
        self.events += len(engine.records)
        self.fall_time = engine.t if engine.fell else math.inf
        if engine.fell:
            return -math.inf
        return math.inf if self.safe(engine) else engine.t_end

    def survives(self, engine: Engine, k: int) -> bool:
        """`future` > -inf: the walker does not fall."""
        return self.future(engine, k) > -math.inf

    def after_step(self, snap: Snapshot, landing: float, end: float) -> Engine | None:
        """The engine just after a recovery step at the snapshot's tick (None: it landed out of reach)."""
        engine = self.engine((snap.t, snap.x, snap.mode, snap.u_held, snap.memory), end)
        engine.apply(snap.t, Decision(snap.u_next, StepRequest(1.0, landing), Region.FALL_PRONE, snap.mem_next))
        if abs(engine.x.delta) > self.reach:
            return None
        return engine

    def step_future(self, snap: Snapshot, landing: float, end: float) -> float:
        """`future` of a recovery step at the snapshot's tick landing at delta+ = landing, then the
        law to `end` [s]."""
        engine = self.after_step(snap, landing, end)
        if engine is None:
            self.simulations += 1
            return -math.inf
        return self.future(engine, snap.k + 1)

    def step_works(self, snap: Snapshot, landing: float, end: float) -> bool:
        """A recovery step at the snapshot's tick landing at delta+ = landing, then the law to `end`
        [s]: does the walker survive?"""
        return self.step_future(snap, landing, end) > -math.inf

    def paper_future(self, snap: Snapshot, landing: float, end: float) -> float:
        """`future` of a recovery step at the snapshot's tick, then the paper's controller with its
        steps (a second step after min_step_interval) to `end` [s]."""
        engine = Engine(self.paper_config, coast=True, log=False)
        engine.t, engine.x, engine.mode, engine.u, engine.memory = snap.t, snap.x, snap.mode, snap.u_held, snap.memory
        engine.t_end = end
        memory = snap.mem_next._replace(last_step_at=snap.t)
        engine.apply(snap.t, Decision(snap.u_next, StepRequest(1.0, landing), Region.FALL_PRONE, memory))
        if abs(engine.x.delta) > self.reach:
            self.simulations += 1
            return -math.inf
        return self.future(engine, snap.k + 1)

    def law_future(self, snap: Snapshot, end: float) -> float:
        """`future` without a step at the snapshot's tick, the law to `end` [s]."""
        engine = self.engine((snap.t, snap.x, snap.mode, snap.u_held, snap.memory), end)
        engine.apply(snap.t, Decision(snap.u_next, NO_STEP, Region.FALL_PRONE, snap.mem_next))
        if engine.fell:
            return -math.inf
        return self.future(engine, snap.k + 1)

    def landing_intervals(self, snap: Snapshot) -> list[tuple[float, float, float]]:
        """(low, high, need) intervals of delta+ [m] that the step can land in, one per friction zone
        and landing mode, within the step limit and the reach; `need`: the delta+ above which the
        landing is not fall-prone in its landing mode (docs/model.md §3.6)."""
        x, p, u = snap.x, self.p, saturate(snap.u_next, self.p)
        lo_b = max(x.delta - self.max_step, -self.reach)
        hi_b = min(x.delta + self.max_step, self.reach)
        if lo_b > hi_b:
            return []
        sliding = self.step_model == "paper" and x.x_f_dot != 0.0
        a = p.r1 * p.u_max
        out = []
        for x_start, x_end, mu in self.terrain.zones():
            z_lo, z_hi = x.x_c - x_end + _EDGE, x.x_c - x_start - _EDGE  # x_f+ = x_c - delta+ in [x_start, x_end)
            if sliding:
                w = p.omega_s
                k = mu * p.z_c if snap.mode is Mode.SLIP_FORWARD else -mu * p.z_c
                parts = [(z_lo, z_hi, -x.delta_dot / w - k - a)]
            else:
                v = x.x_c_dot  # delta_dot once the new foot is at rest
                limit, shift = p.r1 * mu * p.z_c, p.r1 * u
                edge_f, edge_b = -limit - shift, limit - shift
                parts = [
                    (z_lo, edge_f - CONE_CLEARANCE, -v / p.omega_s - mu * p.z_c - a),  # slides forward
                    (max(z_lo, edge_f + CONE_CLEARANCE), min(z_hi, edge_b - CONE_CLEARANCE), -v / p.omega_n - a),
                    (max(z_lo, edge_b + CONE_CLEARANCE), z_hi, -v / p.omega_s + mu * p.z_c - a),  # slides back
                ]
            for lo, hi, need in parts:
                lo, hi = max(lo, z_lo, lo_b), min(hi, z_hi, hi_b)
                if lo <= hi:
                    out.append((lo, hi, need))
        return out

    def candidates(self, snap: Snapshot) -> list[float]:
        """The landings to simulate, in this order: in every interval where the closed form allows a
        landing that is not fall-prone, the landing nearest the foot, the shortest such landing, the
        midpoint and the most stable end (nearest the foot first); then a lattice of LATTICE [m]
        over those parts; then the most stable end of each remaining interval."""
        delta = snap.x.delta
        main, lattice, hopeless = [], [], []
        for lo, hi, need in self.landing_intervals(snap):
            if need < hi:
                start = min(max(lo, need + 1e-6), hi)
                main += [min(max(delta, start), hi), start, 0.5 * (start + hi), hi]
                lattice += [i * LATTICE for i in range(math.ceil(start / LATTICE), math.floor(hi / LATTICE) + 1)]
            else:
                hopeless.append(hi)  # fall-prone in its landing mode: only the most stable end
        seen, out = set(), []
        nearest_first = sorted(main, key=lambda v: abs(v - delta)) + sorted(lattice, key=lambda v: abs(v - delta))
        for landing in nearest_first + hopeless:
            if landing not in seen:
                seen.add(landing)
                out.append(landing)
        return out


class _Search:
    """One recoverability question: the situation, its window of step ticks, caches."""

    def __init__(self, config, t, x, mode, u_r, end):
        self.look = Lookahead(config)
        self.h, self.policy, self.p = config.control_period, config.policy, config.params
        self.reach, self.max_step, self.end = config.max_reach, config.policy.max_step_length, end
        self.start = (t, x, mode, u_r, Memory())
        self.k_first = self.look.next_tick(t)
        self.k_due = max(self.k_first, math.ceil((t + config.policy.reaction_delay) / self.h - 1e-9))
        self._last_tick: dict = {}
        self._snapshots: dict = {}

    @property
    def simulations(self) -> int:
        return self.look.simulations

    def step_works(self, snap: Snapshot, landing: float) -> bool:
        return self.look.step_works(snap, landing, self.end)

    def candidates(self, snap: Snapshot) -> list[float]:
        return self.look.candidates(snap)

    def landing_intervals(self, snap: Snapshot):
        return self.look.landing_intervals(snap)

    def ankle_only(self, ankle: str) -> bool:
        """The ankle input held throughout, no step: does the walker survive?"""
        return self.look.survives(self.look.engine(self.start, self.end, ankle), self.k_first)

    def last_tick(self, ankle: str, start=None) -> int:
        """The index of the last tick before the walker falls under the input with no step (to the end)."""
        key = (ankle, start)
        if key not in self._last_tick:
            start = start or self.start
            engine = self.look.engine(start, self.end, ankle)
            self.look.simulations += 1
            engine.run(self.look.next_tick(start[0]))
            # The last tick strictly before the fall, or before the end (whose tick is not run).
            self._last_tick[key] = math.ceil((engine.t if engine.fell else self.end) / self.h - 1e-9) - 1
        return self._last_tick[key]

    def snapshot(self, ankle: str, k: int, start=None) -> Snapshot | None:
        """The walker before tick k under the pre-step input with no step (None: it fell before)."""
        key = (ankle, k, start)
        if key not in self._snapshots:
            self._snapshots[key] = self._snapshot(ankle, k, start or self.start)
        return self._snapshots[key]

    def _snapshot(self, ankle: str, k: int, start) -> Snapshot | None:
        engine = self.look.engine(start, self.end, ankle)
        engine.run(self.look.next_tick(start[0]), stop_before=k)
        self.look.simulations += 1
        if engine.fell or abs(engine.t - k * self.h) > 0.5 * self.h:
            return None
        t = k * self.h
        if ankle == "law":
            look = self.look
            d = decide(look.law_policy, look.p, look.terrain, look.step_model, engine.x, engine.mode, t, engine.memory)
            u_next, mem_next = d.u_r, d.memory
        else:
            u_next, mem_next = engine.u_open, engine.memory
        return Snapshot(k, t, engine.x, engine.mode, engine.u, engine.memory, u_next, mem_next)

    def working_landing(self, snap: Snapshot) -> float | None:
        """The first candidate landing that recovers (None: none does)."""
        for landing in self.candidates(snap):
            if self.step_works(snap, landing):
                return landing
        return None

    def works_at(self, k: int, start=None, inputs=ANKLE_INPUTS):
        """(snapshot, input, landing) of the first pre-step input with which one step at tick k
        recovers, else None."""
        for ankle in inputs:
            if k > self.last_tick(ankle, start):
                continue
            snap = self.snapshot(ankle, k, start)
            if snap is not None:
                landing = self.working_landing(snap)
                if landing is not None:
                    return snap, ankle, landing
        return None

    def shortest(self, k: int) -> tuple[float, float, str]:
        """(length [m], delta+ [m], input) of the shortest recovering step at tick k: over every
        input and landing interval, the recovering candidate nearest the foot, moved toward it by
        bisection (to LANDING_TOL) while the step still recovers."""
        best = (math.inf, math.nan, "")
        for ankle in ANKLE_INPUTS:
            snap = self.snapshot(ankle, k) if k <= self.last_tick(ankle) else None
            if snap is None:
                continue
            delta = snap.x.delta
            points = self.candidates(snap)
            for lo, hi, _ in self.landing_intervals(snap):
                inside = sorted((v for v in points if lo <= v <= hi), key=lambda v: abs(v - delta))
                if not inside or abs(inside[0] - delta) >= best[0]:
                    continue
                good = next((v for v in inside if self.step_works(snap, v)), None)
                if good is None:
                    continue
                near = min(max(delta, lo), hi)
                if near != good:
                    good = self._boundary(snap, near, good) if not self.step_works(snap, near) else near
                if abs(good - delta) < best[0]:
                    best = (abs(good - delta), good, ankle)
        return best

    def recovering_landings(self, snap: Snapshot) -> list[tuple[float, float]]:
        """The intervals of delta+ [m] that recover at this tick: every landing interval sampled at
        its ends and candidates, each change between samples bisected to LANDING_TOL."""
        out = []
        for lo, hi, _ in self.landing_intervals(snap):
            points = sorted({lo, hi, *[v for v in self.candidates(snap) if lo <= v <= hi]})
            ok = [self.step_works(snap, v) for v in points]
            i = 0
            while i < len(points):
                if not ok[i]:
                    i += 1
                    continue
                j = i
                while j + 1 < len(points) and ok[j + 1]:
                    j += 1
                low = points[i] if i == 0 else self._boundary(snap, points[i - 1], points[i])
                high = points[j] if j == len(points) - 1 else self._boundary(snap, points[j + 1], points[j])
                out.append((low, high))
                i = j + 1
        merged: list[tuple[float, float]] = []
        for low, high in sorted(out):  # intervals that meet across a zone or cone edge are one
            if merged and low - merged[-1][1] <= 4 * _EDGE + 2 * CONE_CLEARANCE:
                merged[-1] = (merged[-1][0], max(high, merged[-1][1]))
            else:
                merged.append((low, high))
        return merged

    def _boundary(self, snap, bad: float, good: float) -> float:
        """The recovering end of [bad, good] (either order), to LANDING_TOL."""
        while abs(good - bad) > LANDING_TOL:
            mid = 0.5 * (good + bad)
            if self.step_works(snap, mid):
                good = mid
            else:
                bad = mid
        return good


def _safe_ground_start(config) -> float:
    """x [m] beyond which the ground cannot make a sticking foot slip: r1 mu z_c > max_reach + r1 u_max
    (the cone test |delta + r1 u_r| <= r1 mu z_c then holds for every |delta| <= max_reach)."""
    p = config.params
    need = (config.max_reach + p.r1 * p.u_max) / (p.r1 * p.z_c)
    start = -math.inf
    for _, x_end, mu in config.terrain.zones():
        if mu <= need:
            start = x_end
    return start


def _scan(search: _Search, k_lo: int, k_hi: int, *, full: bool, start=None, inputs=ANKLE_INPUTS):
    """The ticks in [k_lo, k_hi] at which one step recovers: {tick: (snapshot, input, landing)} for
    the ticks tested, and the window's intervals of tick indices. Ticks are sampled every `stride`
    (at most _SAMPLES samples), each change between samples bisected to one tick; `full=False`
    stops at the first working tick."""
    results: dict[int, tuple | None] = {}

    def test(k: int):
        if k not in results:
            results[k] = search.works_at(k, start, inputs)
        return results[k]

    if k_hi < k_lo:
        return results, []
    stride = max(1, math.ceil((k_hi - k_lo) / _SAMPLES))
    samples = list(range(k_lo, k_hi + 1, stride))
    if samples[-1] != k_hi:
        samples.append(k_hi)
    previous = None
    intervals: list[list[int]] = []
    for k in samples:
        ok = test(k) is not None
        if previous is not None and ok != (results[previous] is not None):
            lo, hi = previous, k  # bisect the change to one tick
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if (test(mid) is not None) == (results[lo] is not None):
                    lo = mid
                else:
                    hi = mid
            edge = hi if ok else lo  # the first working, or the last working tick
            if ok:
                intervals.append([edge, k])
            else:
                intervals[-1][1] = edge
        elif ok:
            if intervals and previous is not None and results[previous] is not None:
                intervals[-1][1] = k
            else:
                intervals.append([k, k])
        if ok and not full:
            break
        previous = k
    return results, intervals


def recoverability(config, t, state, mode, u_r=0.0, *, horizon=None, two_steps=True, detail=True) -> OracleResult:
    """Is the situation `state` (x_c, x_c_dot, x_f, x_f_dot) [m, m/s, m, m/s] in contact mode `mode`
    at time t [s], under the scenario `config`, recoverable by any admissible action, and how?

    The controller's memory is fresh; u_r [m] is the ankle input held until the next tick. The
    config's reaction delay, step limit, minimum step interval, step model, gait, terrain and reach
    apply; its `steps_enabled` does not (a controller's choice, not a physical limit). The walk is
    followed to config.duration, or to t + horizon [s] if given. `two_steps=False` skips the
    two-step search (recoverable_2 is then recoverable); `detail=False` skips the window and the
    recovering landings (the rest is unchanged; sweeps use it).
    """
    if config.control_period is None:
        raise ValueError("recoverability needs a sampled controller: config.control_period must not be None")
    if config.constant_ankle is not None:
        raise ValueError("recoverability needs the closed-loop controller: config.constant_ankle must be None")
    t = require_finite("t", t)
    x, u_r, mode = checked_situation(state, mode, u_r, config.params, config.terrain)
    end = config.duration if horizon is None else t + require_positive("horizon", horizon)
    for name, flag in (("two_steps", two_steps), ("detail", detail)):
        if not isinstance(flag, bool):
            raise ValueError(f"{name} must be True or False, got {flag!r}")
    search = _Search(config, t, x, mode, u_r, end)

    if any(search.ankle_only(ankle) for ankle in ANKLE_INPUTS):
        return OracleResult(True, True, False, simulations=search.simulations)
    k_hi = max(search.last_tick(ankle) for ankle in ANKLE_INPUTS)
    results, intervals = _scan(search, search.k_due, k_hi, full=detail)
    working = sorted(k for k, r in results.items() if r is not None)
    walks = None
    if not working:
        # The sampling found no step: try the controllers' own walks too (their actions are in the
        # class; the hybrid strategy can find a recovering tick between the samples).
        walks = _controller_walks(search, config)
        one = next((steps for steps in walks if len(steps) == 1), None)
        if one is not None:
            working = [round(one[0][0] / search.h)]
            results[working[0]] = (search.snapshot("law", working[0]), "law", one[0][1])
            intervals = [[working[0], working[0]]]
    if not working:
        recoverable_2, first, second = False, None, None
        if two_steps and math.isfinite(config.policy.min_step_interval):
            recoverable_2, first, second = _two_steps(search)
            two = next((steps for steps in walks if len(steps) == 2), None)
            if not recoverable_2 and two is not None:
                recoverable_2, first, second = True, two[0], two[1]
        return OracleResult(
            False, recoverable_2, True, first_step=first, second_step=second, simulations=search.simulations
        )
    snap, _, landing = results[working[0]]
    length, nearest, ankle = search.shortest(snap.k)
    if not math.isfinite(length):  # a controller's step that no candidate reproduces: that step
        length, nearest, ankle = abs(landing - snap.x.delta), landing, "law"
    landings = ()
    if detail:
        best_snap = search.snapshot(ankle, snap.k)
        landings = tuple(search.recovering_landings(best_snap)) or ((nearest, nearest),)
    window = tuple((a * search.h, b * search.h) for a, b in intervals) if detail else ()
    return OracleResult(
        True, True, True, step_t=snap.t, step_length=length, landing=nearest, ankle=ankle, landings=landings,
        margin=search.max_step - length, window=window, first_step=(snap.t, nearest),
        simulations=search.simulations,
    )  # fmt: skip


def _controller_walks(search: _Search, config) -> list[list[tuple[float, float]]]:
    """The recovery steps [(t [s], delta+ [m])] of each controller strategy's walk from the
    situation (its memory fresh, to the search's end) that does not fall; [] for one that falls."""
    from drake_slip.policy import STRATEGIES

    walks = []
    for strategy in STRATEGIES:
        policy = dataclasses.replace(config.policy, strategy=strategy, steps_enabled=True)
        engine = Engine(dataclasses.replace(config, policy=policy), coast=True, log=False)
        t, x, mode, u, memory = search.start
        engine.t, engine.x, engine.mode, engine.u, engine.memory, engine.t_end = t, x, mode, u, memory, search.end
        search.look.simulations += 1
        engine.run(search.k_first)
        if not engine.fell:
            walks.append([(r.t, r.after.delta) for r in engine.records if r.kind is EventKind.RECOVERY_STEP])
    return walks


def _two_steps(search: _Search):
    """(recoverable_2, first step, second step) [(t [s], delta+ [m])]: a first step at the first
    allowed tick, with one of its three most stable candidate landings (the paper's clipped step
    is the most stable), then the law, then a one-step search from min_step_interval after it."""
    snap = search.snapshot("law", search.k_due) if search.k_due <= search.last_tick("law") else None
    if snap is None:
        return False, None, None
    for landing in sorted(search.candidates(snap), reverse=True)[:3]:
        engine = search.look.after_step(snap, landing, search.end)
        if engine is None:
            continue
        start = (engine.t, engine.x, engine.mode, engine.u, engine.memory)
        k2 = max(snap.k + 1, math.ceil((snap.t + search.policy.min_step_interval) / search.h - 1e-9))
        results, _ = _scan(search, k2, search.last_tick("law", start), full=False, start=start, inputs=("law",))
        for k_second, r in sorted(results.items()):
            if r is not None:
                return True, (snap.t, landing), (k_second * search.h, r[2])
    return False, None, None
