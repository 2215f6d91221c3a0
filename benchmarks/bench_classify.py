"""Speed of the region classifier: vectorized throughput against a memory copy, and scalar latency.

Throughput: analysis.classify on N random states (one mode, scalar mu) [states/s], beside a plain
np.copyto of the same two input arrays into preallocated ones, the memory-bandwidth limit a
one-pass classifier can approach. Latency: one scalar analysis.classify call, and the controller's
per-tick decision on scalars [us]. Every figure is the median over repeats; the process is pinned
to one thread (and one CPU where the OS allows). Targets are printed beside the figures with
PASS/MISS; the exit status is 0 either way (speed targets never fail a run).
"""

from __future__ import annotations

import os

# Pin the BLAS/OpenMP pools to one thread before numpy loads (OPENBLAS_CORETYPE is left alone).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
import report  # noqa: E402  (benchmarks/report.py, beside this script)
from report import Row  # noqa: E402

from drake_slip import Mode, Region, WalkerParams, analysis  # noqa: E402

CLASSIFY_TARGET = 1e8  # [states/s] on one core
TICK_TARGET_US = 5.0  # [us] per control tick (1 kHz loop, with room for the rest of the tick)
MODE = Mode.SLIP_FORWARD
MU = 0.1  # [-]
HYSTERESIS = 1e-3  # [m] of the bang-bang law
SCALAR_STATES = 1000  # distinct scalar states cycled through by the latency loops
BATCH_SECONDS = 0.01  # [s] length of one latency batch, as timeit's autorange sizes them


# ---------------------------------------------------------------------------------------------
# Throughput


def _median_seconds(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up: first-touch page faults, caches
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def throughput_rows(n: int, repeats: int, p: WalkerParams, rng: np.random.Generator) -> list[Row]:
    """classify and np.copyto of the same inputs, in states per second, and their ratio."""
    delta = rng.uniform(-0.6, 0.3, n)  # [m]
    delta_dot = rng.uniform(-1.0, 2.0, n)  # [m/s]
    delta_copy, delta_dot_copy = np.empty_like(delta), np.empty_like(delta_dot)

    def copy():
        np.copyto(delta_copy, delta)
        np.copyto(delta_dot_copy, delta_dot)

    t_classify = _median_seconds(lambda: analysis.classify(delta, delta_dot, p, MODE, MU), repeats)
    t_copy = _median_seconds(copy, repeats)
    rate, copy_rate = n / t_classify, n / t_copy
    return [
        Row(
            f"classify, vectorized ({n:.0e} states)",
            rate,
            "states/s",
            f">= {CLASSIFY_TARGET:.0e}",
            "PASS" if rate >= CLASSIFY_TARGET else "MISS",
        ),
        Row("memory copy of the inputs (limit)", copy_rate, "states/s", "", ""),
        Row("classify / copy", rate / copy_rate, "-", "", ""),
    ]


# ---------------------------------------------------------------------------------------------
# Scalar latency


def _scalar_classify(p: WalkerParams) -> Callable[[float, float], object]:
    def call(d: float, v: float):
        return analysis.classify(d, v, p, MODE, MU)

    return call


def _tick_classify_margins_bang_bang(p: WalkerParams) -> Callable[[float, float], object]:
    """What the controller does every tick today: region, margins, bang-bang ankle control."""
    active = [False]

    def tick(d: float, v: float):
        region = analysis.classify(d, v, p, MODE, MU)
        m_rs, m_rf = analysis.margins(d, v, p, MODE, MU)
        u_r, active[0] = analysis.bang_bang_control(m_rs, active[0], p, HYSTERESIS)
        return region is Region.FALL_PRONE, u_r, m_rf

    return tick


def _tick_policy_decide(p: WalkerParams) -> Callable[[float, float], object]:
    """The controller's whole per-tick decision, drake_slip.policy.decide, as RecoveryController calls it."""
    from drake_slip.hybrid import WalkerState
    from drake_slip.params import Terrain
    from drake_slip.policy import Memory, RecoveryPolicy, decide

    policy, terrain, memory = RecoveryPolicy(), Terrain(mu=MU), Memory()

    def tick(d: float, v: float):
        x = WalkerState(0.0, v + 0.2, -d, 0.2)  # sliding forward at 0.2 m/s
        return decide(policy, p, terrain, "paper", x, MODE, 1.0, memory)

    return tick


# (row name, target [us] or None, factory of a function of one scalar state (delta, delta_dot)).
# To time another decision (e.g. drake_slip.policy.decide), add one entry here.
LATENCY_CASES: list[tuple[str, float | None, Callable[[WalkerParams], Callable[[float, float], object]]]] = [
    ("classify, scalar call", None, _scalar_classify),
    ("per-tick decision: classify+margins+bang_bang", TICK_TARGET_US, _tick_classify_margins_bang_bang),
    ("per-tick decision: policy.decide (controller)", TICK_TARGET_US, _tick_policy_decide),
]


def _median_call_us(call: Callable[[float, float], object], states: list[tuple[float, float]], batches: int) -> float:
    """Median over batches of (batch time / calls in the batch) [us], batches sized like timeit's autorange."""

    def run(passes: int) -> float:
        t0 = time.perf_counter()
        for _ in range(passes):
            for d, v in states:
                call(d, v)
        return time.perf_counter() - t0

    passes = 1
    while run(passes) < BATCH_SECONDS:
        passes *= 2
    per_call = [run(passes) / (passes * len(states)) for _ in range(batches)]
    return statistics.median(per_call) * 1e6


def latency_rows(batches: int, p: WalkerParams, rng: np.random.Generator) -> list[Row]:
    states = [
        (float(d), float(v))
        for d, v in zip(rng.uniform(-0.6, 0.3, SCALAR_STATES), rng.uniform(-1.0, 2.0, SCALAR_STATES), strict=True)
    ]
    rows = []
    for name, target, factory in LATENCY_CASES:
        us = _median_call_us(factory(p), states, batches)
        if target is None:
            rows.append(Row(name, us, "us", "", ""))
        else:
            rows.append(Row(name, us, "us", f"<= {target:g}", "PASS" if us <= target else "MISS"))
    return rows


# ---------------------------------------------------------------------------------------------
# Report


def _value(r: Row) -> str:
    return f"{r.value:.3g}" if r.unit in ("-",) else f"{r.value:.3e}" if r.unit == "states/s" else f"{r.value:.3f}"


def format_table(rows: list[Row]) -> str:
    return report.format_table(rows, _value)


def _pin_to_one_cpu() -> str:
    if not hasattr(os, "sched_setaffinity"):
        return "no CPU affinity on this OS"
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return f"pinned to CPU {cpu}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=10**7, help="number of random states for the throughput [-]")
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats of each throughput run [-]")
    parser.add_argument("--batches", type=int, default=25, help="timed batches of each latency loop [-]")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random states [-]")
    args = parser.parse_args(argv)
    if args.n < 1 or args.repeats < 1 or args.batches < 1:
        parser.error("--n, --repeats and --batches must be >= 1")

    pinned = _pin_to_one_cpu()
    p = WalkerParams()
    rng = np.random.default_rng(args.seed)
    rows = throughput_rows(args.n, args.repeats, p, rng) + latency_rows(args.batches, p, rng)
    print(
        f"bench_classify: mode {MODE.label}, mu = {MU}, numpy {np.__version__}, Python "
        f"{sys.version.split()[0]}, {pinned}; throughput: median of {args.repeats}, latency: median of "
        f"{args.batches} batches"
    )
    print(format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
