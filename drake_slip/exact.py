"""The exact hybrid engine: the Drake diagram's semantics in closed form, with no numerical integration.

`run_exact(config)` returns the same `SimulationResult` as `scenarios.run_scenario(config)` (events,
summary, outcome, JSON), computed without Drake. Between control ticks the contact mode, the held
CoP offset u and the friction coefficient under the foot are constant, so the state follows the
closed form of `analysis.state_trajectory` (docs/model.md §2) exactly, and every guard of the plant is
solved for its crossing time:

- slip onset (sticking): |delta + r1 u| reaches r1 mu z_c, a quadratic in exp(omega_n t);
- touchdown (with a gait): delta rises through the gait's half step, a quadratic in exp(omega t);
- the leg's reach: delta falls through -`config.max_reach` (a fall) or rises through +max_reach
  (forward progress), a quadratic in exp(omega t);
- slip end (sliding): x_f_dot reaches 0, bracketed between the zeros of the foot acceleration
  (where delta reaches a level, again a quadratic) and bisected on the closed form;
- a sliding foot crossing a friction-patch edge: x_f is monotone between the zeros of x_f_dot, so
  the crossing is bisected too; mu changes there (the Drake plant evaluates mu(x_f) on the fly).

Every decision and reset is the project's own pure function, called as the Drake systems call it:
`policy.decide` at each tick, `hybrid.saturate`, `hybrid.step_reset`, `hybrid.slip_end_reset`,
`hybrid.slip_direction`, `analysis.mode_at_rest`, `walking.regulating_landing`. The tick logic is
the plant's `_on_sample` (all updates at one instant see the pre-update state, docs/drake.md §2) and
the witness handlers are `_on_slip_onset`, `_on_slip_end` and `_on_touchdown`: all of them call
the event rules of `drake_slip.hybrid` (`sample`, `start_slip`, `end_slip`, `take_step`) that this
engine calls, and both build their result with `result.result_from_records`.

Timing conventions, chosen to match the Drake diagram:

- Ticks at t_k = k * control_period for t_k < duration (Drake leaves the tick at the final time
  pending). The controller, when there is one, decides at every tick.
- Witness directions as Drake's: slip onset when the cone margin goes from > 0 to <= 0, slip end
  when +-x_f_dot goes from > 0 to <= 0 (a slide that starts at rest and turns the wrong way is
  ended by the next tick's check, `_slide_is_over`, as in the plant), touchdown when
  delta - trigger goes from < 0 to >= 0.
- A witness event less than `TIE` before a tick is handled just after that tick: Drake localizes
  witnesses a little late (its isolation window is 0.01 x accuracy = 1e-9 s, plus the integration
  error), so an exact coincidence (the nominal gait's heel strikes fall exactly on ticks) is
  resolved that way in Drake too. Events in the last `TIE` before the final time are not handled.
- The run ends where the CoM leaves the leg's reach during the flow (the plant's reach witness):
  behind the foot a fall, ahead of it forward progress (no fall event; `hybrid.leave_reach`). A
  step that lands beyond the reach (at a tick or a heel strike) is a fall at that instant, after
  the other updates of the instant; a state beyond the reach at a tick without a step (the initial
  state at t = 0) is a fall unless it is ahead of the foot and moving forward, as in the plant.
- More than `config.max_event_rate` events within one simulated second raise the SimulationError
  that `run_scenario` raises (the Drake plant's chattering check).

Speed: a quiescent stretch (no controller action: stable, bang-bang off, u = 0, no step, no
tracking law; or open loop) provably repeats the same decision at every tick until the next event,
because the divergent margin obeys m(t) = m(0) exp(omega t) (docs/model.md §2) and so keeps its sign.
Such stretches are jumped over in one closed-form step, their ticks logged with one vectorized
`analysis.state_trajectory` call; `coast=False` calls `decide` at every tick instead (same result).

Logs ('state', 'contact_mode', 'applied_cop_offset', 'region', as `result.build_result` makes
them): one sample per tick with the values *after* that tick's updates (the held u from then on;
Drake's loggers show the value before the update, docs/drake.md §0.9), the states just before and
just after every event (two samples at one time), one sample where a sliding foot crosses a patch
edge, and one at the end. Memory is bounded: beyond `LOG_SAMPLES_MAX` samples the tick samples are
thinned evenly (every 2nd, 4th, ...), keeping every event's samples, the first and the last.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from drake_slip import analysis, hybrid
from drake_slip.errors import CHATTERING, SimulationError
from drake_slip.hybrid import (
    EventKind,
    EventRecord,
    WalkerState,
    saturate,
)
from drake_slip.labels import Mode
from drake_slip.policy import Memory, decide
from drake_slip.result import SimulationResult, result_from_records
from drake_slip.walking import regulating_landing

__all__ = ["TIE", "Engine", "run_exact", "result_from_records", "flow_state"]

TIE = 1e-9  # [s] a witness event this close before a tick is handled just after it (see above)
_SKIP_MARGIN = 1e-12  # [m] divergent margin above which a quiescent stretch is coasted (round-off ~1e-16)
_TAU_MIN = 1e-12  # [s] zeros of the foot acceleration closer to a segment's start are round-off
_HORIZON = 20.0  # coast at most this many e-folding times 1/omega at once (keeps exp() far from overflow)
_MAX_EVENTS_AT_ONCE = 1000  # a guard against an event loop that makes no progress
LOG_SAMPLES_MAX = 1 << 19  # [-] samples the logs of one run keep (7 floats each: 29 MB); see _thinned
_ROWS_PER_FLUSH = 4096  # [-] samples held as Python tuples before they become a numpy block

_ONSET, _SLIP_END, _TOUCHDOWN, _REACH, _EDGE = "onset", "slip_end", "touchdown", "reach", "edge"


# ---------------------------------------------------------------------------------------------
# The closed-form flow of one segment (constant mode, u and mu)


class _Flow:
    """The state at time tau [s] after `x` under a constant mode, CoP offset u [m] and mu [-].

    The formulas are those of `analysis.state_trajectory` (docs/model.md §1-§2), on plain floats; a
    sticking foot keeps x_f and x_f_dot exactly, as the plant's integrator does (its derivatives
    are exactly 0 there).
    """

    __slots__ = ("x0", "mode", "u", "mu", "w", "k", "c", "A", "B", "P", "Q", "lin", "wn2", "slip", "sign")

    def __init__(self, x: WalkerState, mode: Mode, u: float, mu: float, p):
        self.x0, self.mode, self.u, self.mu = x, mode, u, mu
        if mode is Mode.STICK:
            self.w, self.k, self.slip, self.sign = p.omega_n, 0.0, False, 0.0
        else:
            self.w, self.slip = p.omega_s, True
            self.sign = 1.0 if mode is Mode.SLIP_FORWARD else -1.0
            self.k = self.sign * mu * p.z_c
        self.c = self.k + p.r1 * u
        self.A = x.x_c - x.x_f + self.c
        self.B = (x.x_c_dot - x.x_f_dot) / self.w
        # delta(tau) + c = P y + Q / y with y = exp(omega tau): P the divergent part, Q the convergent.
        self.P, self.Q = 0.5 * (self.A + self.B), 0.5 * (self.A - self.B)
        self.lin = p.r1 * u - self.c
        self.wn2 = p.omega_n**2

    def state(self, tau: float) -> WalkerState:
        x0, w, A, B, lin = self.x0, self.w, self.A, self.B, self.lin
        wt = w * tau
        ch, sh = math.cosh(wt), math.sinh(wt)
        int1 = (A * sh + B * (ch - 1.0)) / w + lin * tau
        int2 = (A * (ch - 1.0) + B * (sh - wt)) / w**2 + lin * tau * tau / 2.0
        xc = x0.x_c + x0.x_c_dot * tau + self.wn2 * int2
        vc = x0.x_c_dot + self.wn2 * int1
        if not self.slip:
            return WalkerState(xc, vc, x0.x_f, x0.x_f_dot)
        delta, delta_dot = A * ch + B * sh - self.c, A * w * sh + B * w * ch
        return WalkerState(xc, vc, xc - delta, vc - delta_dot)

    def foot_speed(self, tau: float) -> float:
        """x_f_dot(tau) [m/s] (sliding)."""
        w, A, B = self.w, self.A, self.B
        wt = w * tau
        ch, sh = math.cosh(wt), math.sinh(wt)
        vc = self.x0.x_c_dot + self.wn2 * ((A * sh + B * (ch - 1.0)) / w + self.lin * tau)
        return vc - (A * w * sh + B * w * ch)

    def foot_acceleration(self, tau: float) -> float:
        """x_f_ddot(tau) [m/s^2] (sliding): x_c_ddot - delta_ddot = omega_n^2 (delta + r1 u) - omega^2 (delta + c)."""
        d = self.delta(tau)
        return self.wn2 * (d + self.c + self.lin) - self.w * self.w * (d + self.c)

    def foot_position(self, tau: float) -> float:
        """x_f(tau) [m] (sliding)."""
        x0, w, A, B = self.x0, self.w, self.A, self.B
        wt = w * tau
        ch, sh = math.cosh(wt), math.sinh(wt)
        int2 = (A * (ch - 1.0) + B * (sh - wt)) / w**2 + self.lin * tau * tau / 2.0
        xc = x0.x_c + x0.x_c_dot * tau + self.wn2 * int2
        return xc - (A * ch + B * sh - self.c)

    def delta(self, tau: float) -> float:
        wt = self.w * tau
        return self.A * math.cosh(wt) + self.B * math.sinh(wt) - self.c

    def delta_range(self, lo: float, hi: float) -> tuple[float, float]:
        """(min, max) of delta [m] over [lo, hi] [s], padded by round-off: delta + c = P y + Q / y
        has at most one extremum, at y^2 = Q / P."""
        P, Q, w = self.P, self.Q, self.w
        y0, y1 = math.exp(w * lo), math.exp(w * hi)
        g0, g1 = P * y0 + Q / y0, P * y1 + Q / y1
        low, high = min(g0, g1), max(g0, g1)
        if P * Q > 0.0:
            y = math.sqrt(Q / P)
            if y0 < y < y1:
                g = P * y + Q / y
                low, high = min(low, g), max(high, g)
        pad = 1e-12 * (abs(low) + abs(high) + abs(self.c) + 1.0)
        return low - self.c - pad, high - self.c + pad

    def crossings(self, level: float) -> list[tuple[float, float]]:
        """Every time tau [s] (any sign) where delta(tau) = level [m], with the sign of delta_dot
        there: P y^2 - (level + c) y + Q = 0 in y = exp(omega tau) (docs/model.md §2), sorted."""
        L, P, Q = level + self.c, self.P, self.Q
        if P == 0.0:
            ys = (Q / L,) if L != 0.0 else ()
        else:
            disc = L * L - 4.0 * P * Q
            if disc < 0.0:
                return []
            q = 0.5 * (L + math.sqrt(disc)) if L >= 0.0 else 0.5 * (L - math.sqrt(disc))
            ys = (q / P, Q / q) if q != 0.0 else ()
        out = []
        for y in ys:
            if y > 0.0 and y < math.inf:
                out.append((math.log(y) / self.w, P * y - Q / y))
        out.sort()
        return out


def flow_state(x: WalkerState, mode: Mode, u: float, mu: float, tau: float, p) -> WalkerState:
    """The engine's flow: the state tau [s] after x in `mode` under a constant CoP offset u [m] and
    friction mu [-] (analysis.state_trajectory on floats; a sticking foot does not move)."""
    return _Flow(x, mode, u, mu, p).state(tau)


def _crossing(g, dg, level: float, a: float, b: float, far_above: bool) -> float:
    """The first time in (a, b] on the far side of g = level: the far side is g >= level
    (far_above) or g < level, false at a and true at b, and g crosses once in between.

    Newton steps on g (dg its derivative) from the near end, kept inside the bracket (a bisection
    step whenever a Newton step would leave it), so every evaluation shrinks the bracket; it ends
    on the far side once Newton has converged there (the root within rounding of it), else with
    adjacent floats. Where rounding makes g's sign flicker over a few ulps near the root, any of
    those floats may come out (plain bisection may pick another)."""
    # Start with a Newton step from the near end: far from the root these functions grow like
    # exponentials, and a step from the far end (or the middle) would crawl back.
    ga, slope = g(a) - level, dg(a)
    x = a - ga / slope if slope != 0.0 else 0.5 * (a + b)
    for _ in range(400):
        if not a < x < b:
            x = 0.5 * (a + b)
            if not a < x < b:
                break
        gx = g(x) - level
        far = (gx >= 0.0) if far_above else (gx < 0.0)
        if far:
            b = x
        else:
            a = x
        slope = dg(x)
        step = x - gx / slope if slope != 0.0 else x
        if abs(step - x) <= 4.0 * math.ulp(x):
            if far:  # converged on the far side: the root is within rounding of x
                break
            step = x + 8.0 * math.ulp(x) if b > x else x - 8.0 * math.ulp(x)
        x = step if a < step < b else 0.5 * (a + b)
    return b


def _thinned(block: np.ndarray, factor: int) -> np.ndarray:
    """The 7 x n log block with every `factor`-th tick sample: the samples of an event (two at one time),
    the first and the last are kept, so a long run's log keeps its events and its ends."""
    if factor == 1 or block.shape[1] <= 2:
        return block
    t = block[0]
    paired = np.zeros(t.size, dtype=bool)
    paired[1:] = t[1:] == t[:-1]
    paired[:-1] |= t[:-1] == t[1:]
    plain = ~paired
    keep = paired | ((np.cumsum(plain) - 1) % factor == 0)
    keep[0] = keep[-1] = True
    return block[:, keep]


# ---------------------------------------------------------------------------------------------
# The engine


class Engine:
    """The closed-form hybrid simulation of one scenario, tick by tick (run_exact's engine), for the
    modules that simulate continuations from any situation (forecast, oracle, hybrid_strategy).

    Its situation is public (t [s], x, mode, u [m], memory, t_end [s]; records, fell, ended,
    decision); `run(k, until=, stop_before=)` ticks from tick k; `apply(t, decision)` performs
    one tick with a given decision (a scripted step). `hold` [m]: instead of the controller, a
    constant CoP offset and no recovery steps, with the scenario's gait still stepping;
    `log=False` keeps no logs (for the oracle's many short continuations).
    """

    def __init__(self, config, *, coast: bool, hold: float | None = None, log: bool = True):
        if config.control_period is None:
            raise ValueError("run_exact needs a sampled controller: config.control_period must not be None")
        self.config = c = config
        self.p, self.terrain = c.params, c.terrain
        self.r1 = c.params.r1
        self.h, self.t_end, self.reach = c.control_period, c.duration, c.max_reach
        self.closed = c.constant_ankle is None and hold is None
        self.policy, self.step_model = c.policy, c.step_model
        self.gait = c.gait if c.constant_ankle is None else None
        self.trigger = self.gait.half_step if self.gait is not None else None
        self.u_open = None if self.closed else saturate(c.constant_ankle if hold is None else hold, self.p)
        self.coast_enabled = coast and (not self.closed or c.policy.desired_state is None)
        self.strategy = None  # RecoveryPolicy(strategy="hybrid")'s decider, which looks ahead with this engine
        if self.closed and c.policy.strategy == "hybrid":
            from drake_slip.hybrid_strategy import HybridStrategy

            self.strategy = HybridStrategy(
                policy=c.policy, params=self.p, terrain=self.terrain, step_model=self.step_model,
                control_period=self.h, gait=self.gait, max_reach=self.reach,
            )  # fmt: skip
        self.logging = log
        if not log:
            self._log = self._log_nothing
        self.edges = [float(e) for e in self.terrain.edges]
        self.memory = Memory()
        self.decision = None
        self.records: list[EventRecord] = []
        self._times: list[float] = []  # of the records [s]
        self.max_event_rate = c.max_event_rate
        self.ended = False  # the CoM left the leg's reach (hybrid.leave_reach): a fall or forward progress
        self.fell = False
        self.message = ""
        # Log: per-sample Python tuples, flushed into 7 x n numpy chunks (t, state, mode, u) every
        # _ROWS_PER_FLUSH samples and around vectorized stretches; at most LOG_SAMPLES_MAX kept (_keep).
        self._chunks: list[np.ndarray] = []
        self._rows: list[tuple] = []
        self._stored = 0  # samples in _chunks
        self._stride = 1  # keep every stride-th tick sample
        self.ticks_decided = 0
        self.ticks_coasted = 0
        self.edges_crossed = 0  # by a sliding foot

        # The plant's set_state(mode=None) with the held u_r = 0: sliding in the direction of
        # x_f_dot, else stick or slip by the friction cone.
        x = WalkerState(*(float(v) for v in c.start()))
        mode = hybrid.consistent_mode(x, 0.0, self.p, self.terrain)
        self.t, self.x, self.mode, self.u = 0.0, x, mode, 0.0

    # -- logging ---------------------------------------------------------------------------------

    def _log(self, t, x: WalkerState, mode: Mode, u: float) -> None:
        self._rows.append((t, x.x_c, x.x_c_dot, x.x_f, x.x_f_dot, float(mode), u))
        if len(self._rows) >= _ROWS_PER_FLUSH:
            self._flush()

    def _log_nothing(self, t, x, mode, u) -> None:
        pass

    def _flush(self) -> None:
        if self._rows:
            self._keep(np.array(self._rows, dtype=float).T)
            self._rows = []

    def _keep(self, block: np.ndarray) -> None:
        """Store a 7 x n block of samples; beyond LOG_SAMPLES_MAX, thin the tick samples by two (again)."""
        block = _thinned(block, self._stride)
        self._chunks.append(block)
        self._stored += block.shape[1]
        while self._stored > LOG_SAMPLES_MAX and self._stride < 2**62:
            self._stride *= 2
            merged = _thinned(np.concatenate(self._chunks, axis=1), 2)
            self._chunks, self._stored = [merged], merged.shape[1]

    def logs(self) -> dict:
        self._flush()
        a = np.concatenate(self._chunks, axis=1)
        t = a[0].copy()
        return {"state": (t, a[1:5]), "contact_mode": (t.copy(), a[5:6]), "applied_cop_offset": (t.copy(), a[6:7])}

    # -- the plant's rules ---------------------------------------------------------------------

    def _add_records(self, records: list) -> None:
        """Keep the records; fail like the Drake plant on event chattering (where it writes its records)."""
        self.records.extend(records)
        self._times.extend(r.t for r in records)
        t = self._times[-1]
        recent = len(self._times) - bisect.bisect_right(self._times, t - 1.0)
        if recent > self.max_event_rate:
            last = self.records[-1]
            raise SimulationError(
                f"scenario {self.config.name}: {CHATTERING}: {recent} hybrid events in the last simulated second "
                f"(more than {self.max_event_rate:g}); last: {last.kind.label} at t = {last.t:.6f} s"
            )

    def _tick(self, t: float):
        """TwoMassLipmPlant._on_sample together with RecoveryController's decision and memory."""
        decision = None
        if self.strategy is not None:
            decision = self.strategy.decide(self.x, self.mode, t, self.memory)
        elif self.closed:
            decision = decide(self.policy, self.p, self.terrain, self.step_model, self.x, self.mode, t, self.memory)
        return self.apply(t, decision)

    def apply(self, t: float, decision):
        """The tick at t with this decision (None: open loop), as the plant's sample applies it."""
        x, mode, u_before = self.x, self.mode, self.u
        self.decision = decision  # the last tick's (forecast reads its landing)
        if decision is not None:
            u = saturate(decision.u_r, self.p)
            request = decision.step
            self.ticks_decided += 1
        else:
            u, request = self.u_open, None
        records: list[EventRecord] = []
        x, mode = hybrid.sample(t, x, mode, u, request, self.p, self.terrain, self.step_model, records)
        if decision is not None:
            self.memory = decision.memory
        if records:
            self._log(t, records[0].before, records[0].mode_before, u_before)
            for r in records:
                self._log(t, r.after, r.mode_after, u)
            self._add_records(records)
        else:
            self._log(t, x, mode, u)
        self.x, self.mode, self.u = x, mode, u
        if abs(x.delta) > self.reach:  # a step landed there, or the initial state is there (the plant's _on_sample)
            self._leave_reach(t, x, reset=any(r.kind is EventKind.RECOVERY_STEP for r in records))
        return decision

    def _handle(self, kind, t, x: WalkerState) -> None:
        """The plant's witness handlers (and the mu switch at a patch edge)."""
        mode, u = self.mode, self.u
        records: list[EventRecord] = []
        if kind is _ONSET:  # TwoMassLipmPlant._on_slip_onset
            new_mode = hybrid.start_slip(t, x, u, self.p, self.terrain, records)
            x_new = x
        elif kind is _SLIP_END:  # TwoMassLipmPlant._on_slip_end
            x_new, new_mode = hybrid.end_slip(t, x, mode, u, self.p, self.terrain, records)
        elif kind is _TOUCHDOWN:  # TwoMassLipmPlant._on_touchdown with PeriodicGait's landing
            landing = regulating_landing(x.x_c_dot, self.p, self.gait)
            x_new, new_mode = hybrid.take_step(
                t, x, mode, landing, EventKind.HEEL_STRIKE, u, self.p, self.terrain, self.step_model, records
            )
        else:  # a patch edge: no event, the flow continues with the new mu
            self.edges_crossed += 1
            self._log(t, x, mode, u)
            self.t, self.x = t, x
            return
        self._log(t, x, mode, u)
        for r in records:
            self._log(t, r.after, r.mode_after, u)
        self._add_records(records)
        self.t, self.x, self.mode = t, x_new, new_mode
        if kind is _TOUCHDOWN and abs(x_new.delta) > self.reach:  # a heel strike landed beyond the reach
            self._leave_reach(t, x_new, reset=True)

    # -- event search ----------------------------------------------------------------------------

    def _foot_speed_roots(self, f: _Flow, hi: float) -> list[tuple[float, float]]:
        """Zeros of x_f_dot in (0, hi] as (far-side time, sign of x_f_dot before it); x_f_dot is
        monotone between the zeros of the foot acceleration, i.e. where delta = -r1 (u + k)."""
        cuts = [tau for tau, _ in f.crossings(-self.p.r1 * (f.u + f.k)) if _TAU_MIN < tau < hi]
        roots = []
        a, va = 0.0, f.x0.x_f_dot
        for b in cuts + [hi]:
            vb = f.foot_speed(b)
            if va > 0.0 and vb <= 0.0:
                slowing = lambda tau: -f.foot_speed(tau)  # noqa: E731
                roots.append((_crossing(slowing, lambda tau: -f.foot_acceleration(tau), 0.0, a, b, True), 1.0))
            elif va < 0.0 and vb >= 0.0:
                roots.append((_crossing(f.foot_speed, f.foot_acceleration, 0.0, a, b, True), -1.0))
            a, va = b, vb
        return roots

    def _edge_crossing(self, f: _Flow, hi: float, speed_roots) -> float | None:
        """First time in (0, hi] at which the sliding foot crosses a patch edge (x_f is monotone
        between the zeros of x_f_dot), on the far side of the edge: mu_at(x_f) is the new mu there."""
        if not self.edges:
            return None
        a, xa = 0.0, f.x0.x_f
        for b in [tau for tau, _ in speed_roots if tau < hi] + [hi]:
            xb = f.foot_position(b)
            if xb > xa:  # forward: crosses e when x_f >= e (mu_at takes the right side at e)
                i = bisect.bisect_right(self.edges, xa)
                if i < len(self.edges) and self.edges[i] <= xb:
                    e = self.edges[i]
                    return _crossing(f.foot_position, f.foot_speed, e, a, b, True)
            elif xb < xa:  # backward: crosses e when x_f < e
                i = bisect.bisect_right(self.edges, xa) - 1
                if i >= 0 and self.edges[i] > xb:
                    e = self.edges[i]
                    return _crossing(f.foot_position, f.foot_speed, e, a, b, False)
            a, xa = b, xb
        return None

    def _next_event(self, f: _Flow, tau_event: float, tau_fall: float):
        """The first (tau, kind) of the segment: witness events with tau in [-TIE, tau_event], the
        reach and patch edges with tau in [0, tau_fall]; None if there is none."""
        found = []
        if f.slip:
            roots = self._foot_speed_roots(f, tau_fall)
            for tau, before in roots:  # slip end: +-x_f_dot from > 0 to <= 0
                if before == f.sign:
                    if tau <= tau_event:
                        found.append((tau, 1, _SLIP_END))
                    break
            edge = self._edge_crossing(f, tau_fall, roots)
            if edge is not None:
                found.append((edge, 2, _EDGE))
                tau_fall = min(tau_fall, edge)
        # Every other guard is delta reaching a level: only levels that delta reaches in the window.
        low, high = f.delta_range(-TIE, max(tau_fall, 0.0))
        if not f.slip:
            r1u, limit = self.r1 * f.u, self.r1 * f.mu * self.p.z_c
            for level, rising in ((limit - r1u, True), (-limit - r1u, False)):  # |delta + r1 u| reaches r1 mu z_c
                if low <= level <= high:
                    for tau, slope in f.crossings(level):
                        if -TIE <= tau <= tau_event and (slope > 0.0 if rising else slope < 0.0):
                            found.append((tau, 1, _ONSET))
                            break
        trigger = self.trigger
        if trigger is not None and low <= trigger <= high:  # delta rises through the gait's trigger
            for tau, slope in f.crossings(trigger):
                if -TIE <= tau <= tau_event and slope > 0.0:
                    found.append((tau, 1, _TOUCHDOWN))
                    break
        for level, outward in ((self.reach, 1.0), (-self.reach, -1.0)):  # delta leaves [-reach, reach]
            if low <= level <= high:
                for tau, slope in f.crossings(level):
                    if 0.0 <= tau <= tau_fall and slope * outward > 0.0:
                        found.append((tau, 0, _REACH))
                        break
        if not found:
            return None
        tau, _, kind = min(found)
        return tau, kind

    def _flow(self) -> _Flow:
        return _Flow(self.x, self.mode, self.u, self.terrain.mu_at(self.x.x_f), self.p)

    def _advance(self, target: float) -> bool:
        """Flow to `target` [s], handling every event before it; False if the run ended (`ended`)."""
        for _ in range(_MAX_EVENTS_AT_ONCE):
            if self.ended:
                return False
            span = target - self.t
            if span <= 0.0:
                return True
            f = self._flow()
            event = self._next_event(f, span - TIE, span)
            if event is None:
                self.x, self.t = f.state(span), target
                return True
            tau, kind = event
            tau = max(tau, 0.0)
            x = f.state(tau) if tau > 0.0 else self.x
            t = self.t + tau
            if kind is _REACH:
                self._leave_reach(t, x, reset=False)
                return False
            self._handle(kind, t, x)
        raise RuntimeError(f"no progress at t = {self.t} s: more than {_MAX_EVENTS_AT_ONCE} events at once")

    def _leave_reach(self, t, x: WalkerState, *, reset: bool) -> None:
        """The CoM is out of the leg's reach at t: the run ends, a fall or forward progress
        (hybrid.leave_reach, as the plant's reach witness and reset checks)."""
        records: list[EventRecord] = []
        self.message = hybrid.leave_reach(t, x, self.mode, self.reach, self.terrain, records, reset=reset)
        self.records.extend(records)  # the run ends: no chattering check (the Drake plant's neither)
        self._log(t, x, self.mode, self.u)
        self.t, self.x, self.ended, self.fell = t, x, True, bool(records)

    # -- quiescent stretches ---------------------------------------------------------------------

    def _quiescent(self, decision, *, clock: bool = True) -> bool:
        """True if every tick until the next event repeats this one with no effect (`clock=False`:
        the policy's reaction clock is ignored, as steps are off)."""
        x, mode, u = self.x, self.mode, self.u
        mu = self.terrain.mu_at(x.x_f)
        if self.closed:
            m = decision.memory
            if u != 0.0 or m.ankle_active or (clock and not math.isnan(m.fall_prone_since)):
                return False
            # decide's margin (u_r = 0) is the flow's own divergent margin here: it keeps its sign,
            # so the region stays stable and bang-bang stays off.
            if analysis.divergent_margin(x.delta, x.delta_dot, self.p, mode, mu) <= _SKIP_MARGIN:
                return False
        return self._plant_quiet()

    def _plant_quiet(self) -> bool:
        """True if the plant's tick changes nothing until the next event."""
        x, mode = self.x, self.mode
        if mode is Mode.STICK:  # the tick's cone check finds nothing before the onset witness does
            return analysis.friction_cone_margin(x.delta, self.u, self.p, self.terrain.mu_at(x.x_f)) > 0.0
        return x.x_f_dot * (1.0 if mode is Mode.SLIP_FORWARD else -1.0) > 0.0  # nor the backwards check

    def _repeats_until(self, decision) -> float:
        """A time [s] before which every tick repeats `decision` with no effect, the next event
        aside (inf: until the next event); -inf if the next tick may decide differently.

        The paper policy: see _law_repeats_until. The hybrid strategy follows the ankle law while
        its lookahead's verdict holds (memory.safe_until); otherwise only a quiescent sticking state
        (no alert) repeats."""
        if self.strategy is None:
            return self._law_repeats_until(decision, steps=self.closed and self.policy.steps_enabled)
        m = decision.memory
        if m.safe_until > self.t and decision.step.now <= 0.5:
            return min(self._law_repeats_until(decision, steps=False), m.safe_until)
        return math.inf if self.mode is Mode.STICK and self._quiescent(decision) else -math.inf

    def _law_repeats_until(self, decision, *, steps: bool) -> float:
        """_repeats_until for the paper policy (its steps on or off).

        Quiescent (stable, u = 0): until the next event. Bang-bang holding u_max: the margin under
        u_max, m_u = m_rs + r1 u_max, grows as exp(omega t) (docs/model.md §2), so a fall-prone state
        (m_u <= 0) stays fall-prone, and a recoverable one releases u_max once m_rs exceeds the
        hysteresis, at a closed-form time; a due recovery step ends the stretch too.
        """
        if self._quiescent(decision, clock=steps):
            return math.inf
        if not self.closed:
            return -math.inf
        p, m = self.p, decision.memory
        if not m.ankle_active or self.u != p.u_max or decision.step.now > 0.5 or not self._plant_quiet():
            return -math.inf
        x, mode = self.x, self.mode
        m_u = analysis._margin(x.delta, x.delta_dot, p, mode, self.terrain.mu_at(x.x_f), self.u)
        omega = p.omega_n if mode is Mode.STICK else p.omega_s
        if m_u > 0.0:
            return self.t + math.log((self.policy.hysteresis + p.r1 * self.u) / m_u) / omega
        if not steps:
            return math.inf
        due = m.fall_prone_since + self.policy.reaction_delay  # NaN only if not yet fall-prone: decide
        if m.last_step_at != -math.inf:
            due = max(due, m.last_step_at + self.policy.min_step_interval)
        return due - 1e-9 if due == due else -math.inf  # policy.decide's tolerance

    def _coast(self, k: int, bound: float = math.inf, k_max: int | None = None) -> int:
        """Jump over the ticks k, k+1, ... that repeat the last decision: before the next event and
        a tick before `bound` [s] (a closed-form time: a tick early is safe), and before tick k_max;
        the next tick's index."""
        f = self._flow()
        horizon = min(self.t_end - self.t, _HORIZON / f.w)
        event = self._next_event(f, horizon - TIE, horizon)
        stop = min(self.t + (event[0] if event is not None else horizon), self.t_end)
        h = self.h
        if bound < math.inf:
            stop = min(stop, bound - h)
        j = max(int(math.ceil(stop / h)), k)  # the first tick index with j h >= stop
        while j > k and (j - 1) * h >= stop:
            j -= 1
        while j * h < stop:
            j += 1
        if k_max is not None:
            j = min(j, k_max)
        if j <= k:
            return k
        n = j - k
        self.ticks_coasted += n
        if not self.logging:
            self.x, self.t = f.state((j - 1) * h - self.t), (j - 1) * h
            return j
        ticks = np.arange(k, j) * h  # the same floats as k * h
        xs = analysis.state_trajectory(*self.x, ticks - self.t, self.p, self.mode, f.mu, self.u)
        states = np.array(xs, dtype=float)
        if self.mode is Mode.STICK:
            states[2], states[3] = self.x.x_f, self.x.x_f_dot
        self._flush()
        self._keep(np.vstack([ticks, states, np.full(n, float(self.mode)), np.full(n, self.u)]))
        self.t = (j - 1) * h
        self.x = WalkerState(*(float(v) for v in states[:, -1]))
        return j

    # -- the run -----------------------------------------------------------------------------------

    def run(self, k: int = 0, until=None, stop_before: int | None = None) -> None:
        """Tick k, k+1, ... to the end (or the fall); `until(engine)`, asked after every tick,
        True ends the run early there; `stop_before`: stop at that tick's time, before its update."""
        h, t_end = self.h, self.t_end
        while True:
            t_k = k * h
            if not self._advance(min(t_k, t_end)):
                return
            if k == stop_before and t_k < t_end:
                return
            if t_k >= t_end:
                break
            decision = self._tick(t_k)
            if self.ended:
                return
            k += 1
            if until is not None and until(self):
                return
            if self.coast_enabled:
                bound = self._repeats_until(decision)
                if bound > self.t:
                    k = self._coast(k, bound, stop_before)
        self._log(self.t, self.x, self.mode, self.u)


# ---------------------------------------------------------------------------------------------
# Result


def run_exact(config, *, coast: bool = True) -> SimulationResult:
    """Simulate a scenario (a `scenarios.ScenarioConfig` with a sampled controller) in closed form.

    The same `SimulationResult` as `scenarios.run_scenario(config)`; event times are exact (the
    Drake diagram's agree to its integration accuracy). `coast=False` evaluates the controller at
    every tick even where it provably repeats itself (slower; the same result).
    """
    engine = Engine(config, coast=coast)
    engine.run()
    return result_from_records(
        config,
        engine.records,
        engine.logs(),
        engine.x,
        engine.t,
        message=engine.message,
    )
