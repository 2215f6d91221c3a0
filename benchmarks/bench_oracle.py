"""Speed of the ground truth (oracle.recoverability) and of the hybrid policy's decision per tick.

For the first slip onsets of a seeded random sweep sample that varies every dimension, times:

- oracle.recoverability as the sweep calls it (detail=False), per case, and the same with the window
  and the recovering landings (detail=True), beside a brute force of the same question (every tick
  before the oracle's step time, every pre-step input, landings on a 1 cm grid; on a few cases, as
  a ratio);
- the hybrid policy's decision at every control tick of those walks (exact engine), median and
  worst, beside the paper policy's `policy.decide`;
- the study itself: `run_sweep` with the oracle and both policies on `--study-cases` cases of the
  same distribution on 2 processes, timed end to end and extrapolated linearly to 10^4 cases (the
  README quotes a real 10^4 run).

Medians; the exit status is 0 whether or not a target is met.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import statistics
import sys
import tempfile
import time
from pathlib import Path

import report  # benchmarks/report.py, beside this script
from report import Row

from drake_slip import exact
from drake_slip.exact import run_exact
from drake_slip.oracle import recoverability
from drake_slip.sweep import Span, SweepSpec, case_config, run_sweep

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import oracle_brute_force  # noqa: E402  (tests/oracle_brute_force.py)

ORACLE_TARGET_MS = 50.0
TICK_MEDIAN_TARGET_MS = 0.5
TICK_WORST_TARGET_MS = 5.0
STUDY_TARGET_S = 600.0  # 10^4 cases with the oracle on 2 processes


def _spec(n: int, seed: int) -> SweepSpec:
    """n random cases that vary every dimension (the README's study draws from the same ranges)."""
    return SweepSpec(
        samples=n, seed=seed, mu=Span(0.02, 0.3), reaction_delay=Span(0, 0.25), max_step=Span(0.1, 0.6),
        patch_length=Span(0.25, 1.0), patch_offset=Span(0.05, 0.24), speed=Span(0.8, 1.2),
        step_length=Span(0.5, 0.7), u_max=Span(0, 0.08), step_model=("paper", "at_rest"),
    )  # fmt: skip


def situations(n: int, seed: int) -> list[tuple]:
    """(config, t, state, mode) of the first slip onset of random sweep cases, all dimensions varied."""
    spec, out = _spec(n, seed), []
    for case in spec.cases():
        config = case_config(spec, case)
        onsets = run_exact(config).events_of("slip_onset")
        if onsets:
            a = onsets[0]["after"]
            out.append((config, onsets[0]["t"], (a["x_c"], a["x_c_dot"], a["x_f"], a["x_f_dot"]), a["mode"]))
    return out


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


class _TimedStrategy:
    """Wraps a HybridStrategy's decide to time every call, with Python's garbage collector paused
    (a collection of the whole benchmark's heap would be charged to whichever tick it falls in; a
    controller process keeps its heap small or collects between ticks)."""

    def __init__(self, strategy, times: list):
        self.strategy, self.times = strategy, times

    def decide(self, *args):
        gc.disable()
        try:
            t0 = time.perf_counter()
            out = self.strategy.decide(*args)
            self.times.append(time.perf_counter() - t0)
        finally:
            gc.enable()
        return out


def tick_times(jobs: list[tuple]) -> list[float]:
    """The hybrid policy's decision time [s] at every tick it decided in the walks of `jobs`."""
    times: list[float] = []
    for config, *_ in jobs:
        hybrid = dataclasses.replace(config, policy=dataclasses.replace(config.policy, strategy="hybrid"))
        engine = exact.Engine(hybrid, coast=False)
        engine.strategy = _TimedStrategy(engine.strategy, times)
        engine.run()
    return times


def study_seconds(n: int, seed: int) -> float:
    """Wall-clock seconds of the study sweep (the oracle, both policies, 2 processes) on n cases."""
    spec = dataclasses.replace(_spec(n, seed), policies=("paper", "hybrid"), oracle=True)
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        run_sweep(spec, Path(out) / "study", workers=2, figures=False)
        return time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", type=int, default=200, help="random sweep cases (those that slip are timed)")
    parser.add_argument("--brute-force", type=int, default=3, help="cases that need a step timed by brute force")
    parser.add_argument("--tick-cases", type=int, default=40, help="walks whose hybrid decisions are timed")
    parser.add_argument("--study-cases", type=int, default=400, help="cases of the timed study sweep (2 processes)")
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args(argv)
    jobs = situations(args.cases, args.seed)
    if not jobs:
        print("no case slipped: nothing to time", file=sys.stderr)
        return 1
    lean, full, needs = [], [], []
    for job in jobs:
        result, dt = _timed(recoverability, *job, detail=False)
        lean.append(dt)
        if result.needs_step:
            needs.append((job, result, dt))
        full.append(_timed(recoverability, *job)[1])
    brute, ratio = [], []
    for job, result, dt in needs[: args.brute_force]:
        _, t_brute = _timed(oracle_brute_force.check, *job, result, grid=0.01)
        brute.append(t_brute)
        ratio.append(t_brute / dt)
    ticks = tick_times(jobs[: args.tick_cases])
    paper_tick = []
    for config, *_ in jobs[: args.tick_cases]:
        engine = exact.Engine(config, coast=False)
        t0 = time.perf_counter()
        engine.run()
        paper_tick.append((time.perf_counter() - t0) / max(engine.ticks_decided, 1))
    study = 1e4 / args.study_cases * study_seconds(args.study_cases, args.seed)
    med = statistics.median
    needs_ms = med([dt for _, _, dt in needs]) * 1e3 if needs else float("nan")
    rows = [
        Row(f"oracle per slip onset, detail=False ({len(jobs)} cases)", med(lean) * 1e3, "ms",
            f"<= {ORACLE_TARGET_MS:g}", "PASS" if med(lean) * 1e3 <= ORACLE_TARGET_MS else "MISS"),
        Row(f"  the {len(needs)} cases that need a step", needs_ms, "ms", "", ""),
        Row("  worst case", max(lean) * 1e3, "ms", "", ""),
        Row("oracle with the window and landings (detail=True)", med(full) * 1e3, "ms", "", ""),
        Row(f"brute force, 1 cm grid, / oracle ({len(ratio)} cases)", med(ratio) if ratio else float("nan"), "x",
            "", ""),
        Row(f"hybrid decision per tick ({len(ticks)} ticks)", med(ticks) * 1e3, "ms",
            f"<= {TICK_MEDIAN_TARGET_MS:g}", "PASS" if med(ticks) * 1e3 <= TICK_MEDIAN_TARGET_MS else "MISS"),
        Row("  worst tick", max(ticks) * 1e3, "ms", f"<= {TICK_WORST_TARGET_MS:g}",
            "PASS" if max(ticks) * 1e3 <= TICK_WORST_TARGET_MS else "MISS"),
        Row("  paper policy per tick (engine included), for scale", med(paper_tick) * 1e3, "ms", "", ""),
        Row(f"10^4-case study, 2 processes (oracle + both policies; {args.study_cases} cases timed)", study, "s",
            f"<= {STUDY_TARGET_S:g}", "PASS" if study <= STUDY_TARGET_S else "MISS"),
    ]  # fmt: skip
    print(report.format_table(rows, lambda r: f"{r.value:.3g}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
