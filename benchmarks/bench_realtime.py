"""Real-time factor of the Drake diagram (no Meshcat): simulated seconds per wall-clock second.

Rows: `paper-example` as `drake-slip simulate` runs it (1 ms sampled controller, RK3), beside
alternatives measured in the same run: continuous control, plain walking, the stand-in of
benchmarks/standin.py (the diagram's event structure with callbacks that compute nothing: the
floor for Python systems), the exact closed-form engine (drake_slip.exact.run_exact) and a plain
scipy baseline (scipy_baseline.run_scipy: solve_ivp RK45, one call per control tick, terminal
events). Each figure is the median over repeats of one whole call (for the Drake rows: diagram
build, simulation and result); the rows take turns within each repeat, so a change in the
machine's load shifts them alike and the ratios hold. Then the speed-ups (ratios of two rows'
wall medians) with their targets, and, from one separate measuring run each (under
sys.setprofile, so not timed), the Python calls per simulated millisecond: Drake calling a
Python callback, and Python calling into pydrake inside the callbacks. Targets are printed with
PASS/MISS; the exit status is 0 either way. The load average is printed before and after: on a
shared machine the absolute figures follow it, the ratios much less.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections import Counter

from scipy_baseline import run_scipy  # benchmarks/, beside this script
from standin import run_standin, witness_times

from drake_slip.exact import run_exact
from drake_slip.scenarios import run_scenario, scenario

RTF_TARGET = 12.0  # paper-example, without Meshcat, on this 2-core machine
DRAKE_OVER_SCIPY_TARGET = 1.7  # Drake at least this many times faster than the scipy baseline
EXACT_OVER_DRAKE_TARGET = 20.0  # the exact engine at least this many times faster than Drake

PAPER = "paper-example, 1 ms sampled control"
STANDIN = "paper-example, stand-in (the floor)"
EXACT = "paper-example, exact engine (run_exact)"
SCIPY = "paper-example, scipy solve_ivp RK45"


def _is_pydrake(function) -> bool:
    owner = getattr(function, "__self__", None)
    module = getattr(function, "__module__", None) or type(owner).__module__ or ""
    return module.startswith("pydrake")


def count_calls(run) -> tuple[Counter, Counter]:
    """Run `run()` under sys.setprofile; returns (callbacks, pydrake_calls) made inside AdvanceTo:
    Python functions that Drake called (a frame whose caller is in a pydrake call) and the pydrake
    functions that those called, by name."""
    callbacks, pydrake_calls = Counter(), Counter()
    calling = []  # the Python frames that are in a pydrake call now, innermost last

    def profile(frame, event, arg):
        if event == "c_call" and _is_pydrake(arg):
            if calling:
                pydrake_calls[arg.__name__] += 1
            if calling or arg.__name__ == "AdvanceTo":
                calling.append(frame)
        elif event in ("c_return", "c_exception") and calling and calling[-1] is frame and _is_pydrake(arg):
            calling.pop()
        elif event == "call" and calling and frame.f_back is calling[-1]:
            callbacks[frame.f_code.co_qualname] += 1

    sys.setprofile(profile)
    try:
        run()
    finally:
        sys.setprofile(None)
    return callbacks, pydrake_calls


def _status(value: float, target: float) -> tuple[str, str]:
    return f">= {target:g}", "PASS" if value >= target else "MISS"


def _load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()) + f" on {os.cpu_count()} cores"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per row [-]")
    parser.add_argument(
        "--duration", type=float, default=None, help="simulated time per run [s] (default: the scenario's)"
    )
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    extra = {} if args.duration is None else {"duration": args.duration}
    paper = scenario("paper-example", **extra)
    events = witness_times(paper)
    continuous = scenario("paper-example", control_period=None, **extra)
    walking = scenario("walking", **extra)
    rows = {
        PAPER: lambda: run_scenario(paper).summary["duration"],
        "paper-example, continuous control": lambda: run_scenario(continuous).summary["duration"],
        "walking, 1 ms sampled control": lambda: run_scenario(walking).summary["duration"],
        STANDIN: lambda: run_standin(paper, events),
        EXACT: lambda: run_exact(paper).summary["duration"],
        SCIPY: lambda: run_scipy(paper).summary["duration"],
    }
    print(f"bench_realtime: {_load()} (before)")
    print(
        f"median of {args.repeats} runs, the rows taking turns; real-time factor (RTF) = simulated s / wall s; "
        "us/ms = wall microseconds per simulated millisecond; ratio = RTF / the first row's"
    )
    walls = {label: [] for label in rows}
    simulated = {label: run() for label, run in rows.items()}  # warm-up: imports, first-call costs
    for _ in range(args.repeats):
        for label, run in rows.items():
            t0 = time.perf_counter()
            run()
            walls[label].append(time.perf_counter() - t0)
    wall = {label: statistics.median(w) for label, w in walls.items()}

    print(f"{'benchmark (median)':<42}  {'RTF':>7}  {'wall [s]':>8}  {'us/ms':>7}  {'ratio':>6}  target  status")
    print("-" * 96)
    base = simulated[PAPER] / wall[PAPER]
    for label in rows:
        rtf = simulated[label] / wall[label]
        target, status = _status(rtf, RTF_TARGET) if label == PAPER else ("", "")
        us_per_ms = wall[label] / simulated[label] * 1e3
        line = (
            f"{label:<42}  {rtf:7.2f}  {wall[label]:8.4f}  {us_per_ms:7.1f}  {rtf / base:6.2f}  {target:<6}  {status}"
        )
        print(line.rstrip())
    speedups = [
        ("speed-up Drake / scipy (paper-example)", wall[SCIPY] / wall[PAPER], DRAKE_OVER_SCIPY_TARGET),
        ("speed-up exact / Drake (paper-example)", wall[PAPER] / wall[EXACT], EXACT_OVER_DRAKE_TARGET),
        ("headroom: stand-in / Drake (paper-example)", wall[PAPER] / wall[STANDIN], None),
    ]
    for label, ratio, goal in speedups:
        target, status = _status(ratio, goal) if goal is not None else ("", "")
        print(f"{label:<42}  {'':>7}  {'':>8}  {'':>7}  {ratio:6.2f}  {target:<6}  {status}".rstrip())

    print(f"\nPython calls per simulated ms (one measuring run each, under sys.setprofile); {_load()} (after)")
    print(f"{'calls per simulated ms (one run)':<42}  {'Drake->Python':>13}  {'Python->pydrake':>15}  top callbacks")
    print("-" * 96)
    for label in (PAPER, STANDIN):
        callbacks, pydrake_calls = count_calls(rows[label])
        ms = simulated[label] * 1e3
        top = ", ".join(f"{name.split('.')[-1]} {n / ms:.2f}" for name, n in callbacks.most_common(6))
        name = f"calls: {label}"
        print(f"{name:<42}  {sum(callbacks.values()) / ms:13.2f}  {sum(pydrake_calls.values()) / ms:15.2f}  {top}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
