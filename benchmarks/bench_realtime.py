"""Real-time factor of the Drake diagram (no Meshcat): simulated seconds per wall-clock second.

Rows: `paper-example` as `drake-slip simulate` runs it (1 ms sampled controller, RK3), beside
alternatives measured in the same run: continuous control, the classifier logged at every step,
and plain walking. Each figure is the median over repeats of one whole run_scenario call
(diagram build, simulation and result). The target for paper-example is printed with PASS/MISS;
the exit status is 0 either way.

Then paper-example with the two other engines of the same semantics (DRAKE_NOTES 7): the exact
closed-form engine (drake_slip.exact.run_exact) and a plain scipy baseline (scipy_baseline.run_scipy:
solve_ivp RK45, one call per control tick, terminal events), each a median over the same repeats of
one whole call, and the speed-ups Drake / scipy and exact / Drake (ratios of those medians), with
their targets.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from scipy_baseline import run_scipy  # benchmarks/, beside this script

from drake_slip.exact import run_exact
from drake_slip.scenarios import run_scenario, scenario

RTF_TARGET = 20.0  # paper-example, without Meshcat, on this 2-core machine
DRAKE_OVER_SCIPY_TARGET = 2.0  # Drake at least this many times faster than the scipy baseline
EXACT_OVER_DRAKE_TARGET = 20.0  # the exact engine at least this many times faster than Drake


def _median_rtf(name: str, repeats: int, engine=run_scenario, **overrides) -> tuple[float, float]:
    config = scenario(name, **overrides)
    engine(config)  # warm-up: imports, first-call costs
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = engine(config)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    return result.summary["duration"] / wall, wall


def _status(value: float, target: float) -> tuple[str, str]:
    return f">= {target:g}", "PASS" if value >= target else "MISS"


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

    rows = [
        ("paper-example, 1 ms sampled control", "paper-example", run_scenario, {}),
        ("paper-example, continuous control", "paper-example", run_scenario, {"control_period": None}),
        ("walking, 1 ms sampled control", "walking", run_scenario, {}),
        ("paper-example, exact engine (run_exact)", "paper-example", run_exact, {}),
        ("paper-example, scipy solve_ivp RK45", "paper-example", run_scipy, {}),
    ]
    print(
        f"bench_realtime: median of {args.repeats} runs; real-time factor = simulated s / wall s; "
        "ratio = RTF / the first row's (speed-up rows: the ratio of two rows' wall medians)"
    )
    print(f"{'benchmark (median)':<40}  {'RTF':>7}  {'wall [s]':>8}  {'ratio':>6}  target  status")
    print("-" * 86)
    base = None
    walls = {}
    for label, name, engine, overrides in rows:
        rtf, wall = _median_rtf(name, args.repeats, engine, **overrides, **extra)
        walls[label] = wall
        base = base or rtf
        target, status = ("", "")
        if label.startswith("paper-example, 1 ms"):
            target, status = _status(rtf, RTF_TARGET)
        print(f"{label:<40}  {rtf:7.2f}  {wall:8.4f}  {rtf / base:6.2f}  {target:<6}  {status}".rstrip())
    drake = walls["paper-example, 1 ms sampled control"]
    speedups = [
        ("speed-up Drake / scipy (paper-example)", walls["paper-example, scipy solve_ivp RK45"] / drake,
         DRAKE_OVER_SCIPY_TARGET),
        ("speed-up exact / Drake (paper-example)", drake / walls["paper-example, exact engine (run_exact)"],
         EXACT_OVER_DRAKE_TARGET),
    ]  # fmt: skip
    for label, ratio, goal in speedups:
        target, status = _status(ratio, goal)
        print(f"{label:<40}  {'':>7}  {'':>8}  {ratio:6.2f}  {target:<6}  {status}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
