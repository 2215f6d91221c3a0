"""Real-time factor of the Drake diagram (no Meshcat): simulated seconds per wall-clock second.

Rows: `paper-example` as `drake-slip simulate` runs it (1 ms sampled controller, RK3), beside
alternatives measured in the same run: continuous control, the classifier logged at every step,
and plain walking. Each figure is the median over repeats of one whole run_scenario call
(diagram build, simulation and result). The target for paper-example is printed with PASS/MISS;
the exit status is 0 either way.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from drake_slip.scenarios import run_scenario, scenario

RTF_TARGET = 20.0  # paper-example, without Meshcat, on this 2-core machine


def _median_rtf(name: str, repeats: int, **overrides) -> tuple[float, float]:
    config = scenario(name, **overrides)
    run_scenario(config)  # warm-up: imports, first-call costs
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = run_scenario(config)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    return result.summary["duration"] / wall, wall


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
        ("paper-example, 1 ms sampled control", "paper-example", {}),
        ("paper-example, continuous control", "paper-example", {"control_period": None}),
        ("walking, 1 ms sampled control", "walking", {}),
    ]
    print(f"bench_realtime: median of {args.repeats} runs; real-time factor = simulated s / wall s")
    print(f"{'benchmark (median)':<40}  {'RTF':>7}  {'wall [s]':>8}  {'ratio':>6}  target  status")
    print("-" * 86)
    base = None
    for label, name, overrides in rows:
        rtf, wall = _median_rtf(name, args.repeats, **overrides, **extra)
        base = base or rtf
        target, status = ("", "")
        if label.startswith("paper-example, 1 ms"):
            target, status = f">= {RTF_TARGET:g}", "PASS" if rtf >= RTF_TARGET else "MISS"
        print(f"{label:<40}  {rtf:7.2f}  {wall:8.3f}  {rtf / base:6.2f}  {target:<6}  {status}".rstrip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
