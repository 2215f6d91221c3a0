"""The exact engine (drake_slip.exact) against the Drake diagram, against numerical integration, and its speed.

The Drake diagram (scenarios.run_scenario) is the reference semantics; the exact engine must
reproduce its outcome and event sequence, with the event times and states it computes in closed
form. Drake runs in a 2-process pool (fork; pydrake systems are built inside the worker).
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drake_slip import analysis, exact, hybrid
from drake_slip.errors import SimulationError
from drake_slip.hybrid import WalkerState
from drake_slip.labels import Mode
from drake_slip.params import Terrain, WalkerParams
from drake_slip.policy import RecoveryPolicy
from drake_slip.scenarios import DIAGRAM_CONFIGURATIONS, SCENARIOS, ScenarioConfig, run_scenario
from drake_slip.walking import GaitSpec

# --- Tolerances -------------------------------------------------------------------------------
# Event times [s] and states [m, m/s] (the brief's): Drake's RK3 at accuracy 1e-7 localizes witnesses
# to ~3e-8 s and tracks states to ~1e-8 over a run; 1e-6 leaves 30x headroom.
EVENT_TIME_TOL = 1e-6
STATE_TOL = 1e-6
# A disagreement at Drake's default accuracy is re-run at this accuracy: if it then agrees, it was
# Drake's integration error (a violent event, or a slip shorter than one integration step that
# Drake's witness, evaluated only at step ends, cannot see) and not a difference in semantics.
FINE_ACCURACY = 1e-10
# At most this fraction of random runs may need FINE_ACCURACY (measured: 1-2 % do).
MAX_FINE_FRACTION = 0.06
# policy.recovery_landing may put a resting foot exactly on its friction cone's edge (the lower end
# of its 'stick' interval is -r1 mu z_c - r1 u_r, and every 20th recovery step or so lands there):
# then hybrid.step_reset's x_c - (x_c - landing) rounds either way, and analysis.mode_at_rest says
# stick or slip by the last ulp. Runs that part after such an event [m] are excused (the report
# has the diagnosis and a one-line fix in policy._stable_landings); measured: 1 in 300.
KNIFE_EDGE = 1e-9
MAX_KNIFE_FRACTION = 0.05
# The engine's flow vs analysis.state_trajectory: the same closed form on floats vs numpy, and a
# sticking foot kept exactly instead of x_c - delta: a few ulps of O(10) numbers.
CLOSED_FORM_TOL = 1e-11
# The engine's flow vs a DOP853 integration at rtol 1e-12 (the brief's).
ODE_TOL = 1e-8
# coast=True vs coast=False: one closed-form jump vs one per tick; round-off only.
COAST_TOL = 1e-11

N_WALKING = 250  # random walking scenarios (the brief asks for at least 200)
N_OTHER = 50  # random standing (no gait) and open-loop scenarios
STATE_KEYS = ("x_c", "x_c_dot", "x_f", "x_f_dot")

# A sliding foot crosses a patch edge (mu 0.05 -> 0.3 at x = 0.25) and stops on the grippy side.
EDGE_CROSSING = ScenarioConfig(
    name="edge-crossing",
    description="open loop, the foot slides forward off a slippery patch",
    gait=None,
    constant_ankle=0.0,
    terrain=Terrain(mu=0.3, patches=((-1.0, 0.25, 0.05),)),
    initial_state=(0.0, 0.9, 0.2, 0.0),
    duration=1.0,
)
# Standing (no gait) and moving forward: the CoM passes the foot and leaves the leg's reach ahead of
# it, forward progress and not a fall; on grippy ground (nothing slips) and after a backward slip.
FORWARD_PROGRESS = ScenarioConfig(
    name="forward-progress",
    description="standing on mu = 0.8, moving forward out of the reach ahead of the foot",
    gait=None,
    terrain=Terrain(mu=0.8),
    initial_state=(0.0, 0.9, 0.1, 0.0),
    duration=2.0,
)
FORWARD_PROGRESS_SLIP = dataclasses.replace(
    FORWARD_PROGRESS,
    name="forward-progress-slip",
    description="standing on mu = 0.2, the foot slips backward, the CoM leaves the reach ahead of it",
    terrain=Terrain(mu=0.2),
    initial_state=(0.0, 1.5, 0.1, 0.0),
)
NAMED = {
    **SCENARIOS,
    **{c.name: c for c in DIAGRAM_CONFIGURATIONS.values()},
    **{c.name: c for c in (EDGE_CROSSING, FORWARD_PROGRESS, FORWARD_PROGRESS_SLIP)},
}


# --- Helpers ----------------------------------------------------------------------------------


def random_config(seed: int) -> ScenarioConfig:
    """A seeded random scenario: seeds < N_WALKING walk onto a random patch; the rest stand (no
    gait; closed loop for even seeds, a constant ankle otherwise)."""
    rng = np.random.default_rng(seed)
    params = WalkerParams(u_max=float(rng.uniform(0.0, 0.08)))
    step_model = str(rng.choice(["paper", "at_rest"]))
    policy = RecoveryPolicy(
        reaction_delay=float(rng.choice([0.0, 0.02, 0.05, 0.1])),
        max_step_length=float(rng.choice([math.inf, 0.2, 0.4])),
    )
    if seed < N_WALKING:
        gait = GaitSpec(step_length=float(rng.uniform(0.5, 0.7)), speed=float(rng.uniform(0.8, 1.3)))
        foothold = gait.half_step + int(rng.integers(1, 4)) * gait.step_length  # the 1st..3rd heel strike
        x0 = foothold - float(rng.uniform(0.02, 0.3))
        patch = (x0, x0 + float(rng.uniform(0.1, 0.8)), float(rng.uniform(0.03, 0.3)))
        return ScenarioConfig(
            name=f"random-{seed}", description="random walk onto a patch", params=params,
            terrain=Terrain(mu=0.8, patches=(patch,)), gait=gait, policy=policy, step_model=step_model,
            duration=float(rng.uniform(2.0, 3.0)),
        )  # fmt: skip
    x0 = float(rng.uniform(0.1, 0.5))
    terrain = Terrain(
        mu=float(rng.uniform(0.05, 0.3)),
        patches=((x0, x0 + float(rng.uniform(0.05, 0.5)), float(rng.uniform(0.03, 0.3))),),
    )
    start = (0.0, float(rng.uniform(0.2, 0.9)), float(rng.uniform(0.02, 0.3)), 0.0)
    common = dict(
        name=f"random-{seed}", description="random standing", params=params, terrain=terrain, gait=None,
        initial_state=start, step_model=step_model, duration=float(rng.uniform(1.0, 2.0)),
    )  # fmt: skip
    if seed % 2 == 0:
        return ScenarioConfig(policy=policy, **common)
    return ScenarioConfig(constant_ankle=float(rng.uniform(-0.1, 0.1)), **common)


def _drake(job):
    """(seed, accuracy) -> what the comparison needs of a Drake run (picklable)."""
    seed, accuracy = job
    config = dataclasses.replace(random_config(seed), accuracy=accuracy)
    return seed, _summary(run_scenario(config))


def _summary(r):
    """What `disagreements` compares of a Drake result (picklable): outcome, events, termination, end time."""
    return r.outcome, r.events, r.termination, r.summary["duration"]


def _pool_map(fn, jobs):
    with multiprocessing.get_context("fork").Pool(2) as pool:
        return pool.map(fn, jobs, chunksize=4)


def knife_edge(config, ex, event) -> bool:
    """True if the exact engine's `event` leaves a resting foot on its friction cone's edge (within
    KNIFE_EDGE): whether it then sticks or slips is decided by round-off (see KNIFE_EDGE)."""
    after = event["after"]
    if after["mode"] != "stick":
        return False
    times, us = ex.logs["applied_cop_offset"]
    u = float(us[0, np.searchsorted(times, event["t"], side="right") - 1])  # held from that instant on
    mu = config.terrain.mu_at(after["x_f"])
    return abs(analysis.friction_cone_margin(after["delta"], u, config.params, mu)) < KNIFE_EDGE


def disagreements(config, drake, ex) -> tuple[list[tuple[int, str]], int | None]:
    """How the exact result `ex` differs from a Drake run beyond the tolerances: [(event index,
    message)] ([] if it does not), and the index of the first knife-edge event (`knife_edge`) or None.
    `drake` is `_summary` of the Drake result."""
    drake_outcome, drake_events, drake_termination, drake_t_end = drake
    out = []  # (event index, message)
    knife = None
    for i, (a, b) in enumerate(zip(drake_events, ex.events, strict=False)):
        where = f"event {i} ({a['kind']} at t = {a['t']:.9f} s)"
        if (a["kind"], a["mode"], a["after"]["mode"]) != (b["kind"], b["mode"], b["after"]["mode"]):
            out.append((i, f"{where}: drake {a['mode']}->{a['after']['mode']}, exact {b['kind']} {b['mode']}->"
                           f"{b['after']['mode']} at {b['t']:.9f}"))  # fmt: skip
            break
        if abs(a["t"] - b["t"]) > EVENT_TIME_TOL:  # every event, the fall included (the plant's reach witness)
            out.append((i, f"{where}: exact at {b['t']:.9f} s"))
        pairs = [(a, b), (a["after"], b["after"])]
        worst = max(abs(s[k] - e[k]) for s, e in pairs for k in STATE_KEYS)
        if worst > STATE_TOL:
            out.append((i, f"{where}: states differ by {worst:.2e}"))
        if knife is None and knife_edge(config, ex, b):
            knife = i
    end = len(ex.events)
    if drake_outcome != ex.outcome:
        out.append((end, f"outcome: drake {drake_outcome}, exact {ex.outcome}"))
    if drake_termination.split(":")[0] != ex.termination.split(":")[0]:  # fell / forward progress / final time
        out.append((end, f"termination: drake {drake_termination!r}, exact {ex.termination!r}"))
    if drake_termination.startswith(hybrid.PROGRESS) and abs(drake_t_end - ex.summary["duration"]) > EVENT_TIME_TOL:
        out.append((end, f"forward progress: drake at {drake_t_end:.9f} s, exact at {ex.summary['duration']:.9f} s"))
    if len(drake_events) != len(ex.events):
        out.append((end, f"{len(drake_events)} events in drake, {len(ex.events)} exact"))
    return out, knife


def excused(problems, knife) -> bool:
    """Every difference comes after a knife-edge event: from there on the runs may legitimately part."""
    return knife is not None and min(i for i, _ in problems) > knife


def _ode_rhs(config, mode: Mode, u: float):
    """docs/model.md §1, written out: x_c_ddot = omega_n^2 (delta + r1 u); x_f_ddot = 0 sticking and
    -(m1 omega_n^2/m2)(delta + r1 u +- r1 mu(x_f) z_c) sliding forward/backward."""
    p, terrain = config.params, config.terrain
    r1, wn2 = (p.m1 + p.m2) / p.m1, p.g / p.z_c
    sign = {Mode.STICK: 0.0, Mode.SLIP_FORWARD: 1.0, Mode.SLIP_BACKWARD: -1.0}[mode]

    def rhs(_t, y):
        delta = y[0] - y[2]
        acc_f = (
            0.0
            if mode is Mode.STICK
            else -(p.m1 * wn2 / p.m2) * (delta + r1 * u + sign * r1 * terrain.mu_at(float(y[2])) * p.z_c)
        )
        return [y[1], wn2 * (delta + r1 * u), y[3], acc_f]

    return rhs


def _pieces(result, terrain):
    """Maximal runs of log samples joined by the flow under one mode, u and mu: each interval
    between samples i-1 and i (t_i > t_(i-1)) flows under sample i-1's mode, u and mu(x_f); a
    jump is two samples at one time. Yields index arrays (start .. end)."""
    t, x = result.logs["state"]
    modes = result.logs["contact_mode"][1][0]
    us = result.logs["applied_cop_offset"][1][0]
    mus = terrain.mu_at(x[2])
    s, n = 0, t.size
    while s < n - 1:
        e = s
        while e + 1 < n and t[e + 1] > t[e] and (modes[e], us[e], mus[e]) == (modes[s], us[s], mus[s]):
            e += 1
        if e > s:
            yield np.arange(s, e + 1)
        s = max(e, s + 1)


# --- Structure ----------------------------------------------------------------------------------


def test_continuous_control_is_refused():
    """run_exact needs a sampled controller: control_period None is a ValueError."""
    with pytest.raises(ValueError, match="control_period"):
        exact.run_exact(dataclasses.replace(SCENARIOS["walking"], control_period=None))


def test_result_has_the_drake_result_layout():
    """The exact result has the same JSON keys, summary keys and log names as the Drake one, a log
    sample at every control tick, and strict JSON."""
    config = dataclasses.replace(SCENARIOS["paper-example"], duration=1.5)
    d, e = run_scenario(config), exact.run_exact(config)
    assert e.to_dict().keys() == d.to_dict().keys()
    assert e.summary.keys() == d.summary.keys()
    assert e.logs.keys() == d.logs.keys()
    assert all(ev.keys() == dv.keys() for ev, dv in zip(e.events, d.events, strict=True))
    e.to_json()  # allow_nan=False: raises on NaN
    times = e.logs["state"][0]
    ticks = np.arange(int(round(config.duration / config.control_period))) * config.control_period
    assert np.isin(ticks, times).all()
    assert np.all(np.diff(times) >= 0.0) and times[-1] == config.duration
    for name, (t, data) in e.logs.items():
        assert t.shape == times.shape and data.shape[1] == times.size, name


def test_result_from_records_equals_build_result():
    """result_from_records on a Drake run's records, logs and final state gives build_result's result."""
    from drake_slip.diagram import make_simulator
    from drake_slip.result import build_result
    from drake_slip.scenarios import build_for

    for config in (dataclasses.replace(SCENARIOS["paper-example"], duration=2.0), SCENARIOS["no-recovery-step"]):
        diagram, handles = build_for(config)
        simulator = make_simulator(diagram, handles, accuracy=config.accuracy)
        context = simulator.get_mutable_context()
        plant_context = handles.plant.GetMyContextFromRoot(context)
        x_c, x_c_dot, x_f, x_f_dot = config.start()
        handles.plant.set_state(plant_context, x_c=x_c, x_c_dot=x_c_dot, x_f=x_f, x_f_dot=x_f_dot)
        simulator.Initialize()
        status = simulator.AdvanceTo(config.duration)
        ended = status.reason() == status.ReturnReason.kReachedTerminationCondition
        message = status.message() if ended else ""
        expected = build_result(config, handles, context, message=message)
        logs = {}
        for name, logger in handles.loggers.items():
            log = logger.FindLog(context)
            logs[name] = (log.sample_times().copy(), log.data().copy())
        got = exact.result_from_records(
            config, handles.plant.get_events(plant_context), logs, handles.plant.get_state(plant_context),
            context.get_time(), message=message,
        )  # fmt: skip
        assert got.to_json() == expected.to_json()
        np.testing.assert_array_equal(got.logs["region"][1], expected.logs["region"][1])


def test_chattering_fails_in_both_engines():
    """More than max_event_rate events within one simulated second is a SimulationError in both engines."""
    config = dataclasses.replace(SCENARIOS["walking"], duration=2.0, max_event_rate=1.0)
    from drake_slip.diagram import CHATTERING

    assert exact.CHATTERING == CHATTERING
    for engine in (run_scenario, exact.run_exact):
        with pytest.raises(SimulationError, match=CHATTERING):
            engine(config)


# --- Agreement with the Drake diagram -----------------------------------------------------------


@pytest.fixture(scope="module")
def named_drake():
    """Every named scenario and diagram configuration (and EDGE_CROSSING) run once with Drake."""
    return {name: run_scenario(config) for name, config in NAMED.items()}


@pytest.mark.parametrize("name", list(NAMED))
def test_named_scenario_agrees_with_drake(named_drake, name):
    """Each named scenario: the same outcome and event sequence (kinds, modes) as the Drake diagram,
    event times within 1e-6 s (the fall included), states before and after within 1e-6, the same termination."""
    config = NAMED[name]
    d, e = named_drake[name], exact.run_exact(config)
    assert disagreements(config, _summary(d), e)[0] == []
    assert e.summary["steps"] == d.summary["steps"] and e.summary["slips"] == d.summary["slips"]


@pytest.mark.parametrize(("name", "outcome"), [("forward-progress", "walking"), ("forward-progress-slip", "recovered")])
def test_leaving_the_reach_forward_is_progress_in_both_engines(named_drake, name, outcome):
    """A standing walker moving forward out of its reach: both engines end the run there as forward
    progress (no fall event, outcome walking or recovered) at the closed-form time delta = +max_reach,
    within 1e-6 s of each other."""
    config = NAMED[name]
    d, e = named_drake[name], exact.run_exact(config)
    for r in (d, e):
        assert r.outcome == outcome and not r.events_of("fall")
        assert r.termination.startswith(hybrid.PROGRESS), r.termination
    assert abs(d.summary["duration"] - e.summary["duration"]) < EVENT_TIME_TOL
    assert e.summary["duration"] < config.duration
    # analysis.trajectory from the last logged sample before the end (its mode, u and mu) reaches
    # +max_reach at the end time.
    t, x = e.logs["state"]
    i = int(np.flatnonzero(t < t[-1])[-1])
    mode, u = Mode(int(e.logs["contact_mode"][1][0, i])), float(e.logs["applied_cop_offset"][1][0, i])
    d0, v0 = x[0, i] - x[2, i], x[1, i] - x[3, i]
    delta = analysis.trajectory(d0, v0, t[-1] - t[i], config.params, mode, config.terrain.mu_at(x[2, i]), u)[0]
    assert abs(float(delta) - config.max_reach) < 1e-9


def test_edge_crossing_changes_mu_where_the_foot_crosses():
    """EDGE_CROSSING: the log has a sample exactly at the patch edge, where mu switches to the grippy side."""
    e = exact.run_exact(EDGE_CROSSING)
    x_f = e.logs["state"][1][2]
    edge = EDGE_CROSSING.terrain.patches[0][1]
    i = int(np.argmin(np.abs(x_f - edge)))
    assert abs(x_f[i] - edge) < 1e-12
    assert EDGE_CROSSING.terrain.mu_at(float(x_f[i])) == 0.3
    assert e.events_of("slip_end") and e.events_of("slip_end")[0]["x_f"] > edge


def test_random_scenarios_agree_with_drake():
    """At least 200 seeded random walking scenarios (plus standing and open-loop ones) agree with the
    Drake diagram as the named ones do (up to a knife-edge landing, see KNIFE_EDGE); a disagreement
    at Drake's default accuracy must vanish at FINE_ACCURACY (Drake's integration error); few may
    need either."""
    seeds = list(range(N_WALKING + N_OTHER))
    t0 = time.perf_counter()
    first = _pool_map(_drake, [(s, ScenarioConfig.accuracy) for s in seeds])
    t_drake = time.perf_counter() - t0
    results, t_exact = {}, 0.0
    for seed in seeds:
        t1 = time.perf_counter()
        results[seed] = exact.run_exact(random_config(seed))
        t_exact += time.perf_counter() - t1
    rough = {s: disagreements(random_config(s), drake, results[s]) for s, drake in first}
    rough = {s: found for s, found in rough.items() if found[0]}
    fine = _pool_map(_drake, [(s, FINE_ACCURACY) for s in rough]) if rough else []
    fine = {s: disagreements(random_config(s), drake, results[s]) for s, drake in fine}
    knives = {s: knife for s, (problems, knife) in fine.items() if problems and excused(problems, knife)}
    persistent = {s: problems for s, (problems, _) in fine.items() if problems and s not in knives}
    outcomes = [results[s].outcome for s in seeds]
    print(f"\n{len(seeds)} random scenarios: {outcomes.count('fell')} fell, {outcomes.count('recovered')} recovered, "
          f"{outcomes.count('walking')} walking; Drake {t_drake:.1f} s (2 workers), exact {t_exact:.2f} s")  # fmt: skip
    for s, (problems, _) in rough.items():
        if s in knives:
            e = results[s].events[knives[s]]
            verdict = f"parts after event {knives[s]} ({e['kind']} at t = {e['t']:.6f} s), a landing on the cone's edge"
        else:
            verdict = fine[s][0][0][1] if fine[s][0] else "agrees"
        print(f"  seed {s}: at accuracy 1e-7 {problems[0][1]}; at {FINE_ACCURACY:g}: {verdict}")
    assert persistent == {}
    assert len(rough) - len(knives) <= MAX_FINE_FRACTION * len(seeds)
    assert len(knives) <= MAX_KNIFE_FRACTION * len(seeds)
    assert {"fell", "recovered", "walking"} <= set(outcomes)  # the sample covers every outcome


# --- The flow -----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper-example", "ankle-only", "edge-crossing"])
def test_trajectory_is_the_closed_form_and_the_ode_solution(name):
    """Between events the engine's logged trajectory is analysis.state_trajectory (1e-11) and matches
    a DOP853 integration of docs/model.md's ODE through the whole scenario, restarted only at jumps (1e-8)."""
    config = NAMED[name]
    e = exact.run_exact(config)
    t, x = e.logs["state"]
    modes = e.logs["contact_mode"][1][0].astype(int)
    us = e.logs["applied_cop_offset"][1][0]
    worst_closed = worst_ode = 0.0
    checked = 0
    for piece in _pieces(e, config.terrain):
        i0 = piece[0]
        mode, u = Mode(int(modes[i0])), float(us[i0])
        mu = config.terrain.mu_at(float(x[2, i0]))
        closed = np.array(analysis.state_trajectory(*x[:, i0], t[piece] - t[i0], config.params, mode, mu, u))
        worst_closed = max(worst_closed, float(np.max(np.abs(closed - x[:, piece]))))
        sol = solve_ivp(_ode_rhs(config, mode, u), (t[i0], t[piece[-1]]), x[:, i0], method="DOP853",
                        t_eval=t[piece], rtol=1e-12, atol=1e-13)  # fmt: skip
        assert sol.success
        worst_ode = max(worst_ode, float(np.max(np.abs(sol.y - x[:, piece]))))
        checked += piece.size - 1
    assert checked == int(np.count_nonzero(np.diff(t) > 0.0))  # every flow interval of the log
    assert worst_closed < CLOSED_FORM_TOL
    assert worst_ode < ODE_TOL


def test_flow_state_is_analysis_state_trajectory():
    """exact.flow_state (the engine's scalar flow) equals analysis.state_trajectory on random states,
    modes, CoP offsets, friction and times, keeping a sticking foot fixed."""
    rng = np.random.default_rng(7)
    p = WalkerParams()
    for _ in range(300):
        x = WalkerState(*rng.uniform(-1.0, 1.0, 2), rng.uniform(-1.0, 1.0), 0.0)
        mode = Mode(int(rng.integers(0, 3)))
        if mode is not Mode.STICK:
            x = x._replace(x_f_dot=float(rng.uniform(0.01, 1.0)) * (1.0 if mode is Mode.SLIP_FORWARD else -1.0))
        u, mu, tau = float(rng.uniform(-0.05, 0.05)), float(rng.uniform(0.0, 0.5)), float(rng.uniform(0.0, 0.5))
        got = exact.flow_state(x, mode, u, mu, tau, p)
        want = analysis.state_trajectory(*x, tau, p, mode, mu, u)
        np.testing.assert_allclose(got, want, rtol=0, atol=CLOSED_FORM_TOL)
        if mode is Mode.STICK:
            assert (got.x_f, got.x_f_dot) == (x.x_f, 0.0)


@pytest.mark.parametrize("name", list(NAMED))
def test_coasting_changes_nothing(name):
    """Jumping over quiescent ticks (coast=True) gives the events and logs of deciding at every tick."""
    config = NAMED[name]
    a, b = exact.run_exact(config), exact.run_exact(config, coast=False)
    assert [(e["kind"], e["mode"], e["after"]["mode"]) for e in a.events] == [
        (e["kind"], e["mode"], e["after"]["mode"]) for e in b.events
    ]
    for ea, eb in zip(a.events, b.events, strict=True):
        assert abs(ea["t"] - eb["t"]) < COAST_TOL
        assert max(abs(ea[k] - eb[k]) for k in STATE_KEYS) < COAST_TOL
    for log in a.logs:
        np.testing.assert_allclose(a.logs[log][0], b.logs[log][0], rtol=0, atol=COAST_TOL)
        np.testing.assert_allclose(a.logs[log][1], b.logs[log][1], rtol=0, atol=COAST_TOL)


# --- Memory (the speed against Drake is benchmarks/bench_realtime.py's "speed-up exact / Drake") --------


def test_a_long_run_keeps_bounded_logs_with_every_event(monkeypatch):
    """Beyond LOG_SAMPLES_MAX samples the tick samples are thinned evenly: the log stays bounded and keeps the
    first and last samples and both samples of every event, each equal to the unthinned run's."""
    import tracemalloc

    config = dataclasses.replace(SCENARIOS["paper-example"], duration=40.0)
    runs, peaks = [], []
    for budget in (exact.LOG_SAMPLES_MAX, 1500):
        monkeypatch.setattr(exact, "LOG_SAMPLES_MAX", budget)
        tracemalloc.start()
        runs.append(exact.run_exact(config))
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    full, thin = runs
    t_full, x_full = full.logs["state"]
    t, x = thin.logs["state"]
    assert t_full.size > 40000 and t.size <= 1500
    assert peaks[1] < peaks[0] / 3  # [B]: the samples are gone, not just hidden
    assert thin.events == full.events and thin.summary == full.summary
    event_times = {e["t"] for e in full.events}
    for name in ("state", "contact_mode", "applied_cop_offset", "region"):
        assert thin.logs[name][1].shape == (full.logs[name][1].shape[0], t.size)
    samples = set(map(tuple, np.vstack([t_full, x_full]).T))
    assert all(tuple(column) in samples for column in np.vstack([t, x]).T)
    assert t[0] == t_full[0] and t[-1] == t_full[-1]
    for s in event_times:
        assert (t == s).sum() == (t_full == s).sum() >= 1
    gaps = np.diff(t[np.isin(t, list(event_times), invert=True)])
    assert gaps.max() < 20 * np.median(gaps)  # thinned evenly, not just cut off
