"""Speed of forecasting the first recovery step from a slip onset, against the control period.

For the slip onsets of a seeded random sweep sample (drake_slip.sweep: patch friction, reaction
delay, step limit and step model varied), times forecast.forecast_first_step as the sweep calls
it (ticks that repeat a decision jumped over) beside the same forecast deciding at every tick
(every_tick=True), and reports both per forecast [us] and as a fraction of the 1 ms control period a
controller would have to fit it in. Medians over repeats of the whole set; the exit status is 0
whether or not the target is met.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import report  # benchmarks/report.py, beside this script
from report import Row

from drake_slip.exact import run_exact
from drake_slip.forecast import forecast_first_step
from drake_slip.sweep import Span, SweepSpec, case_config

PERIOD_US = 1000.0  # [us] the scenarios' control period: the real-time budget of one forecast


def onsets(n: int, seed: int) -> list[tuple]:
    """(config, t, state, mode) of the first slip onset of each of n random sweep cases that slip."""
    spec = SweepSpec(
        samples=n, seed=seed, mu=Span(0.03, 0.3), reaction_delay=Span(0.0, 0.2), max_step=Span(0.15, 0.5),
        step_model=("paper", "at_rest"), duration=1.5,
    )  # fmt: skip
    out = []
    for case in spec.cases():
        config = case_config(spec, case)
        events = run_exact(config).events_of("slip_onset")
        if events:
            a = events[0]["after"]
            out.append((config, events[0]["t"], (a["x_c"], a["x_c_dot"], a["x_f"], a["x_f_dot"]), a["mode"]))
    return out


def median_us(jobs: list[tuple], repeats: int, **kwargs) -> float:
    """Median over repeats of (time for every job / jobs) [us]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for job in jobs:
            forecast_first_step(*job, **kwargs)
        times.append((time.perf_counter() - t0) / len(jobs))
    return statistics.median(times) * 1e6


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", type=int, default=300, help="random sweep cases (those that slip are timed)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    jobs = onsets(args.cases, args.seed)
    if not jobs:
        print("no case slipped: nothing to time", file=sys.stderr)
        return 1
    median_us(jobs[:10], 1)  # warm-up
    fast = median_us(jobs, args.repeats)
    every_tick = median_us(jobs, args.repeats, every_tick=True)
    rows = [
        Row(
            f"forecast_first_step ({len(jobs)} slip onsets)", fast, "us", f"<= {PERIOD_US:.0f}",
            "PASS" if fast <= PERIOD_US else "MISS",
        ),
        Row("the same, deciding at every tick (every_tick=True)", every_tick, "us", "", ""),
        Row("speed-up from jumping repeated ticks", every_tick / fast, "x", "", ""),
        Row("fraction of the 1 ms control period", fast / PERIOD_US, "-", "", ""),
    ]  # fmt: skip
    print(report.format_table(rows, lambda r: f"{r.value:.3g}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
