"""Sweep throughput: cases per second in this process and on 2 worker processes, and the parallel efficiency.

One random-sample study (patch mu, reaction delay, speed, step length, u_max, maximum step, both
step models; 3 s after the heel strike on the patch) is run by `sweep.run_sweep` into a fresh
folder each time (nothing resumed, no map), serially (workers=1, in this process) and on a 'fork'
ProcessPoolExecutor with 2 workers, alternately in the same run. Times are wall-clock medians over
the repeats and include everything `run_sweep` does: pool start-up, chunk files, results.csv.
Parallel efficiency = (serial time / parallel time) / 2. CPU times (this process and its workers)
show the cost of going parallel whatever else runs on the machine. The project's target for the
exact engine is a 10^4-case sweep in <= 60 s on 2 cores at >= 80 % efficiency; the projected time
for 10^4 cases is 10^4 divided by the measured 2-process rate. Targets are printed with PASS/MISS;
the exit status is 0 either way (speed targets never fail a run).
"""

from __future__ import annotations

import os

# Pin the BLAS/OpenMP pools to one thread before numpy loads: the workers are the parallelism.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import multiprocessing  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import NamedTuple  # noqa: E402

import report  # noqa: E402  (benchmarks/report.py, beside this script)
from report import Row  # noqa: E402

from drake_slip.sweep import Span, SweepSpec, run_sweep  # noqa: E402

PROJECT_CASES = 10**4  # the target's sweep size [-]
TIME_TARGET = 60.0  # [s] for PROJECT_CASES exact cases on 2 cores
EFFICIENCY_TARGET = 0.8  # [-]
WORKERS = 2


def study(cases: int, engine: str, chunk_size: int, seed: int) -> SweepSpec:
    """The benchmark's study: a random sample over the ranges a researcher would scan."""
    return SweepSpec(
        samples=cases,
        seed=seed,
        mu=Span(0.03, 0.3),
        reaction_delay=Span(0.0, 0.2),
        speed=Span(0.8, 1.2),
        step_length=Span(0.5, 0.7),
        u_max=Span(0.02, 0.08),
        max_step=Span(0.25, 0.6),
        step_model=("paper", "at_rest"),
        duration=3.0,
        engine=engine,
        chunk_size=chunk_size,
    )


def _cpu(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def _timed(spec: SweepSpec, root: Path, label: str, **how) -> float:
    """Wall time [s] of one complete run_sweep into a fresh folder."""
    out = Path(tempfile.mkdtemp(prefix=f"{label}-", dir=root))
    t0 = time.perf_counter()
    result = run_sweep(spec, out, figures=False, **how)
    elapsed = time.perf_counter() - t0
    if len(result.computed_chunks) * spec.chunk_size < spec.n_cases:
        raise RuntimeError("the benchmark resumed chunks instead of computing them")
    return elapsed


class Timing(NamedTuple):
    wall: float  # [s]
    cpu: float  # [s] of this process and of its worker processes


def measure(spec: SweepSpec, repeats: int) -> tuple[Timing, Timing]:
    """Median (wall, CPU) times [s] of the serial and the 2-process runs, alternating so that drift hits both."""
    serial, parallel = [], []
    fork = multiprocessing.get_context("fork")
    with tempfile.TemporaryDirectory(prefix="bench_sweep-") as tmp:
        root = Path(tmp)
        for _ in range(repeats):
            cpu0 = _cpu(resource.RUSAGE_SELF)
            wall = _timed(spec, root, "serial", workers=1)
            serial.append(Timing(wall, _cpu(resource.RUSAGE_SELF) - cpu0))
            cpu0 = _cpu(resource.RUSAGE_SELF) + _cpu(resource.RUSAGE_CHILDREN)
            # A fresh pool per run: its start-up is part of what a user waits for. Workers' CPU time
            # is counted once they have exited, at the end of the `with`.
            with ProcessPoolExecutor(max_workers=WORKERS, mp_context=fork) as pool:
                wall = _timed(spec, root, "parallel", executor=pool, max_pending=4 * WORKERS)
            cpu = _cpu(resource.RUSAGE_SELF) + _cpu(resource.RUSAGE_CHILDREN) - cpu0
            parallel.append(Timing(wall, cpu))

    def median(runs: list[Timing]) -> Timing:
        return Timing(statistics.median(r.wall for r in runs), statistics.median(r.cpu for r in runs))

    return median(serial), median(parallel)


def rows_for(spec: SweepSpec, serial: Timing, parallel: Timing) -> list[Row]:
    n = spec.n_cases
    rate1, rate2 = n / serial.wall, n / parallel.wall
    efficiency = (serial.wall / parallel.wall) / WORKERS
    projected = PROJECT_CASES / rate2
    exact = spec.engine == "exact"

    def status(ok: bool) -> str:
        return ("PASS" if ok else "MISS") if exact else ""

    return [
        Row("throughput, serial (1 process)", rate1, "cases/s", "", ""),
        Row(f"throughput, {WORKERS} processes", rate2, "cases/s", "", ""),
        Row("speed-up", serial.wall / parallel.wall, "x", "", ""),
        Row(
            "parallel efficiency",
            efficiency,
            "-",
            f">= {EFFICIENCY_TARGET:g}" if exact else "",
            status(efficiency >= EFFICIENCY_TARGET),
        ),
        Row(
            f"projected time for {PROJECT_CASES:.0e} cases, {WORKERS} processes",
            projected,
            "s",
            f"<= {TIME_TARGET:g}" if exact else "",
            status(projected <= TIME_TARGET),
        ),
        Row("CPU per case, serial", 1e3 * serial.cpu / n, "ms", "", ""),
        Row(f"CPU per case, {WORKERS} processes (all of them)", 1e3 * parallel.cpu / n, "ms", "", ""),
        Row("CPU overhead of going parallel", parallel.cpu / serial.cpu - 1.0, "-", "", ""),
    ]


def _value(r: Row) -> str:
    return f"{r.value:.3f}" if r.unit in ("-", "x", "ms") else f"{r.value:.1f}"


def format_table(rows: list[Row]) -> str:
    return report.format_table(rows, _value)


def _load() -> str:
    return f"{os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else "n/a"


def _default_engine() -> str:
    try:
        import drake_slip.exact  # noqa: F401
    except ImportError:
        return "drake"
    return "exact"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--cases", type=int, default=2000, help="cases per sweep [-] (default 2000; 40 for a quick run)"
    )
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of each variant [-]")
    parser.add_argument(
        "--engine", choices=("exact", "drake"), default=None, help="simulation engine (default exact if available)"
    )
    parser.add_argument("--chunk-size", type=int, default=50, help="cases per chunk [-]")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random sample [-]")
    args = parser.parse_args(argv)
    if args.cases < 1 or args.repeats < 1 or args.chunk_size < 1:
        parser.error("--cases, --repeats and --chunk-size must be >= 1")
    engine = args.engine or _default_engine()
    spec = study(args.cases, engine, args.chunk_size, args.seed)
    load_before = _load()
    serial, parallel = measure(spec, args.repeats)
    print(
        f"bench_sweep: {spec.n_cases} cases ({engine} engine, chunks of {spec.chunk_size}), {os.cpu_count()} CPUs, "
        f"Python {sys.version.split()[0]}; wall-clock median of {args.repeats}; 1-min load average "
        f"{load_before} before, {_load()} after (other processes on the CPUs skew the parallel figures)"
    )
    print(format_table(rows_for(spec, serial, parallel)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
