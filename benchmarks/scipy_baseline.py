"""A plain scipy baseline of the Drake diagram's scenario semantics, for benchmarking only.

`run_scipy(config)` simulates a `scenarios.ScenarioConfig` (with a sampled controller) the way
docs/drake.md §7 timed "scipy solve_ivp RK45, one call per tick, terminal events": between two
control ticks it integrates `hybrid.flow` with `scipy.integrate.solve_ivp` (RK45, rtol 1e-8,
atol 1e-10, no dense output) over [t_k, t_{k+1}], with one terminal event function per guard of
the current mode:

- slip onset (sticking): the friction cone margin `analysis.friction_cone_margin` falls to 0;
- slip end (sliding): +-x_f_dot falls to 0;
- touchdown (with a gait): delta rises through the gait's half step;
- a patch edge crossed by the sliding foot (mu changes there; no reset);
- the leg's reach: |delta| rises through `config.max_reach` (a fall behind the foot, forward
  progress ahead of it: `hybrid.leave_reach`).

solve_ivp compares event signs only at its step ends, so a sliding foot that crosses a patch edge
and stops within one step would hide the crossing: the sign of the edge's guard at the first event
is re-checked and, if it changed, that stretch is integrated again with only that guard. A foot at
a located edge is put on its far side (to round-off) so that `terrain.mu_at` gives the new mu.

An event ends the call; it is handled with the project's own reset functions and the integration
resumes from there to the tick. The loop, the tick (`policy.decide`, `hybrid.saturate`, the plant's
sample update) and the event handlers are those of `drake_slip.exact` (its module docstring gives
the timing conventions: ticks at k h < duration, a witness event less than `exact.TIE` before a
tick handled just after it, a step landing beyond the reach a fall at that instant, the chattering
limit), only with numerical integration in place of the closed form, and no coasting: the
controller decides at every tick, as the Drake diagram's does. The result is the same
`SimulationResult` (via `exact.result_from_records`), with one log sample per tick.

This is not part of the package: it is here to measure what a plain Python integrator costs.
"""

from __future__ import annotations

import bisect
import math

from scipy.integrate import solve_ivp

from drake_slip import analysis, exact
from drake_slip.exact import TIE, result_from_records
from drake_slip.hybrid import (
    WalkerState,
    flow,
)
from drake_slip.labels import Mode
from drake_slip.result import SimulationResult

__all__ = ["METHOD", "RTOL", "ATOL", "run_scipy"]

METHOD, RTOL, ATOL = "RK45", 1e-8, 1e-10
_MAX_EVENTS_AT_ONCE = 1000  # a guard against an event loop that makes no progress

_ONSET, _SLIP_END, _TOUCHDOWN, _REACH, _EDGE = (
    exact._ONSET,
    exact._SLIP_END,
    exact._TOUCHDOWN,
    exact._REACH,
    exact._EDGE,
)
_PRIORITY = {_REACH: 0, _ONSET: 1, _SLIP_END: 1, _TOUCHDOWN: 1, _EDGE: 2}  # ties, as drake_slip.exact
_WITNESSES = (_ONSET, _SLIP_END, _TOUCHDOWN)  # deferred past a tick when less than TIE before it


def _terminal(fn, direction: float):
    fn.terminal, fn.direction = True, direction
    return fn


def _edge_event(e: float, direction: float):
    """x_f - e [m]: the sliding foot crossing the patch edge e forward (+1) or backward (-1)."""
    fn = _terminal(lambda t, y: y[2] - e, direction)
    fn.edge = e
    return fn


class _Baseline(exact.Engine):
    """drake_slip.exact's engine with solve_ivp in place of the closed-form segments (no coasting)."""

    def __init__(self, config):
        super().__init__(config, coast=False)
        self.pending: str | None = None  # a witness event found less than TIE before the last tick
        self.mu = self.terrain.mu_at(float(config.start()[2]))  # [-] under the foot, constant over a segment
        self._event_fn = None  # of the last terminal event
        self.calls = 0  # solve_ivp calls
        self.evaluations = 0  # derivative evaluations

        # Event functions of y = [x_c, x_c_dot, x_f, x_f_dot]; the segment's u and mu are read from self.
        p, trigger, reach = self.p, self.trigger, self.reach
        self._ev_onset = _terminal(lambda t, y: analysis.friction_cone_margin(y[0] - y[2], self.u, p, self.mu), -1.0)
        self._ev_end_forward = _terminal(lambda t, y: y[3], -1.0)
        self._ev_end_backward = _terminal(lambda t, y: -y[3], -1.0)
        self._ev_touchdown = _terminal(lambda t, y: y[0] - y[2] - trigger, 1.0)
        self._ev_reach = _terminal(lambda t, y: abs(y[0] - y[2]) - reach, 1.0)

    # -- integration ---------------------------------------------------------------------------

    def _rhs(self, t, y):
        self.evaluations += 1
        return flow(WalkerState._make(y.tolist()), self.u, self.p, self.mode, self.mu)

    def _events(self) -> list[tuple[str, object]]:
        """The guards of the current mode, as (kind, event function)."""
        x, mode = self.x, self.mode
        events = [(_REACH, self._ev_reach)]
        if mode is Mode.STICK:
            events.append((_ONSET, self._ev_onset))
        else:
            sign = 1.0 if mode is Mode.SLIP_FORWARD else -1.0
            # Drake's slip-end witness goes from > 0 to <= 0: a slide starting at rest the wrong way
            # is not its event (the next tick ends it, _slide_is_over).
            acc = analysis.foot_acceleration(x.delta, self.u, self.p, mode, self.mu)
            if not (x.x_f_dot == 0.0 and sign * acc < 0.0):
                events.append((_SLIP_END, self._ev_end_forward if sign > 0 else self._ev_end_backward))
            i = bisect.bisect_right(self.edges, x.x_f)  # edges[i - 1] <= x_f < edges[i]
            if i > 0:  # backward across edges[i - 1]: x_f - e from >= 0 to < 0
                events.append((_EDGE, _edge_event(self.edges[i - 1], -1.0)))
            if i < len(self.edges):  # forward across edges[i]: x_f - e from < 0 to >= 0
                events.append((_EDGE, _edge_event(self.edges[i], 1.0)))
        if self.trigger is not None:
            events.append((_TOUCHDOWN, self._ev_touchdown))
        return events

    def _integrate(self, target: float, events):
        """solve_ivp over [self.t, target]: (state at the first event or at target, its time, kind or None)."""
        self.calls += 1
        sol = solve_ivp(
            self._rhs, (self.t, target), list(self.x), method=METHOD, rtol=RTOL, atol=ATOL,
            events=[fn for _, fn in events],
        )  # fmt: skip
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at t = {self.t} s: {sol.message}")
        if sol.status == 1:  # a terminal event: the earliest (ties by the exact engine's priority)
            found = [
                (float(te[0]), _PRIORITY[kind], j)
                for j, ((kind, _), te) in enumerate(zip(events, sol.t_events, strict=True))
                if te.size
            ]
            t_ev, _, j = min(found)
            x = WalkerState(*(float(v) for v in sol.y_events[j][0]))
            self._event_fn = events[j][1]
            return x, t_ev, events[j][0]
        return WalkerState(*(float(v) for v in sol.y[:, -1])), target, None

    def _missed_edge(self, events, x_new: WalkerState, t_ev: float, kind):
        """solve_ivp only compares an event function's signs at step ends: a foot that crosses a
        patch edge and stops within one step (x_f then goes back, as mu was not switched) hides
        the crossing. x_f is monotone until the foot stops, so a crossing shows in the signs at
        the start and at the first event; if it does, integrate to that event again with only the
        edge's guard, which then changes sign over the last step and is located."""
        y0, y1 = list(self.x), list(x_new)
        for k, fn in events:
            if k is not _EDGE:
                continue
            # forward edges start with x_f - e < 0, backward ones with x_f - e >= 0 (see _events)
            crossed = fn(t_ev, y1) >= 0.0 if fn.direction > 0 else fn(t_ev, y1) < 0.0
            if crossed and fn(self.t, y0) != 0.0:
                found = self._integrate(t_ev, [(k, fn)])
                if found[2] is _EDGE:
                    return found
        return x_new, t_ev, kind

    def _snap_to_edge(self, x: WalkerState, fn) -> WalkerState:
        """Put a foot that has just crossed a patch edge (event function `fn`) on its far side, so
        that mu_at(x_f) is the new mu: the root is located to round-off, on either side."""
        e = fn.edge
        if fn.direction > 0:  # forward: crossed e when x_f >= e (mu_at takes the right side at e)
            return x if x.x_f >= e else x._replace(x_f=e)
        return x if x.x_f < e else x._replace(x_f=math.nextafter(e, -math.inf))  # backward: x_f < e

    def _advance(self, target: float) -> bool:
        """Integrate to `target` [s], handling every event before it; False if the run ended.

        A witness event less than TIE before `target` is deferred: the integration goes on to the
        tick without that guard, and the event is handled just after the tick (`_still_pending`).
        """
        pending, self.pending = self.pending, None  # deferred by the previous call, before this tick
        deferred = None
        for _ in range(_MAX_EVENTS_AT_ONCE):
            if self.ended:  # a step landed beyond the reach (exact.Engine._tick, _handle)
                return False
            if target - self.t <= 0.0:
                self.pending = deferred
                return True
            x = self.x
            self.mu = self.terrain.mu_at(x.x_f)
            if pending is not None:
                kind, pending = pending, None
                if self._still_pending(kind):
                    self._handle(kind, self.t, x)
                    continue
            events = self._events()
            if deferred is not None:
                events = [(k, fn) for k, fn in events if k not in _WITNESSES]
            x_new, t_ev, kind = self._integrate(target, events)
            if self.mode is not Mode.STICK and kind is not _EDGE:
                x_new, t_ev, kind = self._missed_edge(events, x_new, t_ev, kind)
            if kind is None:
                self.t, self.x, self.pending = target, x_new, deferred
                return True
            if kind in _WITNESSES and t_ev > target - TIE:
                deferred = kind
                self.t, self.x = t_ev, x_new
                continue
            if kind is _REACH:
                self._leave_reach(t_ev, x_new, reset=False)
                return False
            if kind is _EDGE:
                x_new = self._snap_to_edge(x_new, self._event_fn)
            self._handle(kind, t_ev, x_new)
        raise RuntimeError(f"no progress at t = {self.t} s: more than {_MAX_EVENTS_AT_ONCE} events at once")

    def _still_pending(self, kind: str) -> bool:
        """A witness crossed less than TIE before the tick and still on its far side after it."""
        x, mode = self.x, self.mode
        if kind is _TOUCHDOWN:
            g = x.delta - self.trigger
            return 0.0 <= g <= 1e-6 and x.delta_dot > 0.0  # not moved away by a step at the tick
        if kind is _ONSET:
            return mode is Mode.STICK and analysis.friction_cone_margin(x.delta, self.u, self.p, self.mu) <= 0.0
        sign = {Mode.SLIP_FORWARD: 1.0, Mode.SLIP_BACKWARD: -1.0}.get(mode, 0.0)
        return sign != 0.0 and sign * x.x_f_dot <= 0.0


def run_scipy(config, *, stats: dict | None = None) -> SimulationResult:
    """Simulate a scenario (a `scenarios.ScenarioConfig` with a sampled controller) with solve_ivp.

    The same `SimulationResult` as `exact.run_exact(config)`, event times to the integrator's
    accuracy. `stats`, if given, receives the number of solve_ivp calls and derivative evaluations.
    """
    engine = _Baseline(config)
    engine.run()
    if stats is not None:
        stats.update(calls=engine.calls, evaluations=engine.evaluations)
    return result_from_records(config, engine.records, engine.logs(), engine.x, engine.t, message=engine.message)
