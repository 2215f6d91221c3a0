"""The scipy solve_ivp baseline (benchmarks/scipy_baseline.py) reproduces the exact engine on paper-example.

The baseline exists only to be timed by benchmarks/bench_realtime.py; this checks that what it
times is the same simulation: the same outcome, event sequence (kinds, modes before and after) and
event times within 1e-6 s as drake_slip.exact.run_exact.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

from drake_slip.exact import run_exact
from drake_slip.scenarios import SCENARIOS

EVENT_TIME_TOL = 1e-6  # [s]
STATE_TOL = 1e-6  # [m, m/s]
STATE_KEYS = ("x_c", "x_c_dot", "x_f", "x_f_dot")
_PATH = Path(__file__).resolve().parent.parent / "benchmarks" / "scipy_baseline.py"


def _baseline():
    spec = importlib.util.spec_from_file_location("scipy_baseline", _PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_paper_example_matches_the_exact_engine():
    """3 s of paper-example (heel strikes, a slip, a recovery step, slip end, a push-off slip):
    the same outcome and events as run_exact, times and states within 1e-6."""
    config = dataclasses.replace(SCENARIOS["paper-example"], duration=3.0)
    stats = {}
    s, e = _baseline().run_scipy(config, stats=stats), run_exact(config)
    assert s.outcome == e.outcome == "recovered"
    sequence = [(ev["kind"], ev["mode"], ev["after"]["mode"]) for ev in s.events]
    assert sequence == [(ev["kind"], ev["mode"], ev["after"]["mode"]) for ev in e.events]
    kinds = {kind for kind, _, _ in sequence}
    assert {"heel_strike", "slip_onset", "recovery_step", "slip_end"} <= kinds, sequence
    for a, b in zip(s.events, e.events, strict=True):
        assert abs(a["t"] - b["t"]) <= EVENT_TIME_TOL, (a, b)
        for key in STATE_KEYS:
            assert abs(a[key] - b[key]) <= STATE_TOL, (key, a, b)
            assert abs(a["after"][key] - b["after"][key]) <= STATE_TOL, (key, a, b)
    assert s.summary.keys() == e.summary.keys()
    for key, value in e.summary.items():
        assert abs(s.summary[key] - value) <= STATE_TOL, (key, s.summary, e.summary)
    assert stats["calls"] >= round(config.duration / config.control_period)  # one solve_ivp call per tick at least
