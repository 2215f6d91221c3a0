"""The benchmark scripts run and print their tables (no timing assertions: speed is not a unit test)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
CLASSIFY_ROWS = (
    "classify, vectorized",
    "memory copy of the inputs",
    "classify / copy",
    "classify, scalar call",
    "per-tick decision: classify+margins",
    "per-tick decision: policy.decide",
)

REALTIME_ROWS = (
    "paper-example, 1 ms sampled control",
    "paper-example, continuous control",
    "walking, 1 ms sampled control",
    "paper-example, exact engine (run_exact)",
    "paper-example, scipy solve_ivp RK45",
    "paper-example, stand-in (the floor)",
    "speed-up Drake / scipy (paper-example)",
    "speed-up exact / Drake (paper-example)",
    "headroom: stand-in / Drake (paper-example)",
    "calls: paper-example, 1 ms sampled control",
    "calls: paper-example, stand-in (the floor)",
)


def _value(rest: str) -> float:
    """The first number of a row after its name, skipping parenthesized remarks like "(2e+03 states)"."""
    for token in rest.split(")")[-1].split():
        try:
            return float(token)
        except ValueError:
            continue
    raise AssertionError(f"no number in {rest!r}")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300, check=False)


def test_bench_classify_prints_its_table():
    """bench_classify.py with a tiny --n exits 0 and prints every row with a value, and PASS/MISS where targeted."""
    done = _run(str(BENCHMARKS / "bench_classify.py"), "--n", "2000", "--repeats", "1", "--batches", "2")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert any(line.startswith("benchmark (median)") for line in lines), done.stdout
    for name in CLASSIFY_ROWS:
        row = [line for line in lines if line.startswith(name)]
        assert len(row) == 1, f"row {name!r} missing or repeated in:\n{done.stdout}"
        assert _value(row[0][len(name) :]) > 0.0, row[0]
        if name.startswith(("classify, vectorized", "per-tick decision")):
            assert row[0].split()[-1] in ("PASS", "MISS"), row[0]


def test_bench_realtime_prints_the_engine_rows():
    """bench_realtime.py with one short run exits 0 and prints one table with every row (the exact
    engine, the scipy baseline, the stand-in, the speed-ups among them and the Python calls per
    simulated ms), each with a value, and PASS/MISS on the targeted ones."""
    done = _run(str(BENCHMARKS / "bench_realtime.py"), "--repeats", "1", "--duration", "0.5")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert sum(line.startswith("benchmark (median)") for line in lines) == 1, done.stdout
    for name in REALTIME_ROWS:
        row = [line for line in lines if line.startswith(name)]
        assert len(row) == 1, f"row {name!r} missing or repeated in:\n{done.stdout}"
        assert _value(row[0][len(name) :]) > 0.0, row[0]
        if name.startswith(("speed-up", "paper-example, 1 ms")):
            assert row[0].split()[-1] in ("PASS", "MISS"), row[0]


def test_run_all_lists_every_bench_script():
    """run_all.py --list names every benchmarks/bench_*.py script, bench_classify.py among them."""
    done = _run(str(BENCHMARKS / "run_all.py"), "--list")
    assert done.returncode == 0, done.stderr
    expected = sorted(p.name for p in BENCHMARKS.glob("bench_*.py"))
    assert done.stdout.split() == expected
    assert "bench_classify.py" in expected


def test_bench_forecast_prints_its_table():
    """bench_forecast.py on a few cases exits 0 and prints each row once with a positive value,
    and PASS/MISS on the forecast row."""
    done = _run(str(BENCHMARKS / "bench_forecast.py"), "--cases", "12", "--repeats", "1")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    for name in ("forecast_first_step (", "the same, deciding at every tick", "speed-up from jumping", "fraction of"):
        row = [line for line in lines if line.startswith(name)]
        assert len(row) == 1, f"row {name!r} missing or repeated in:\n{done.stdout}"
        assert _value(row[0][len(name) :]) > 0.0, row[0]
    (row,) = [line for line in lines if line.startswith("forecast_first_step (")]
    assert row.split()[-1] in ("PASS", "MISS"), row


ORACLE_ROWS = (
    "oracle per slip onset, detail=False",
    "oracle with the window and landings",
    "brute force, 1 cm grid, / oracle",
    "hybrid decision per tick",
    "  worst tick",
    "10^4-case study, 2 processes",
)


def test_bench_oracle_prints_its_table():
    """bench_oracle.py on a few cases exits 0 and prints every row with a value, PASS/MISS where targeted."""
    done = _run(
        str(BENCHMARKS / "bench_oracle.py"),
        "--cases",
        "30",
        "--brute-force",
        "1",
        "--tick-cases",
        "3",
        "--study-cases",
        "8",
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    for name in ORACLE_ROWS:
        row = [line for line in lines if line.startswith(name)]
        assert len(row) == 1, f"row {name!r} missing or repeated in:\n{done.stdout}"
        assert _value(row[0][len(name) :]) > 0.0, row[0]
        if name.startswith(("oracle per", "hybrid decision", "  worst", "10^4")):
            assert row[0].split()[-1] in ("PASS", "MISS"), row[0]
