"""Run every benchmarks/bench_*.py script in turn, with this interpreter, and print their tables.

Each script runs in its own process (so one script's memory and threads cannot skew the next).
The exit status is 1 if a script crashed, 0 otherwise: a missed speed target is not a failure.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def scripts() -> list[Path]:
    """Every benchmark script, in name order."""
    return sorted(HERE.glob("bench_*.py"))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--list", action="store_true", help="only list the benchmark scripts")
    args = parser.parse_args(argv)
    found = scripts()
    if args.list:
        print("\n".join(s.name for s in found))
        return 0
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    failed = []
    for script in found:
        print(f"== {script.name}", flush=True)
        t0 = time.perf_counter()
        status = subprocess.run([sys.executable, str(script)], env=env, check=False).returncode
        print(f"== {script.name}: exit {status}, {time.perf_counter() - t0:.1f} s\n", flush=True)
        if status != 0:
            failed.append(script.name)
    if failed:
        print("crashed: " + ", ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
