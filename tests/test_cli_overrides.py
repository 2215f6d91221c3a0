"""The slippery patch as an override: `simulate --mu/--patch START:END`, `run_scenario(name, mu=, patch=)`."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from drake_slip.cli import main
from drake_slip.params import Terrain
from drake_slip.scenarios import SCENARIOS, run_scenario, scenario, with_patch


def _same_walk(a, b) -> bool:
    return a.terrain == b.terrain and dataclasses.replace(a, name=b.name, description=b.description) == b


def test_mu_is_the_patch_friction():
    """paper-example with mu = 0.16 is the ankle-only scenario (the same walk on a mu = 0.16 patch)."""
    assert _same_walk(scenario("paper-example", mu=0.16), SCENARIOS["ankle-only"])
    assert scenario("paper-example", mu=0.16).terrain.mu == 0.8  # the ground off the patch keeps its friction


def test_run_scenario_mu_gives_the_same_run_as_the_scenario_of_that_mu():
    """run_scenario("paper-example", mu=0.16) simulates what ankle-only does: the same events at the same times."""
    ours = run_scenario("paper-example", mu=0.16, duration=2.0)
    theirs = run_scenario("ankle-only", duration=2.0)
    assert [(e["kind"], e["t"]) for e in ours.events] == [(e["kind"], e["t"]) for e in theirs.events]
    assert ours.outcome == theirs.outcome == "recovered"


def test_patch_moves_the_patch_and_keeps_its_friction():
    """patch=(start, end) replaces the extent only; on walking (no patch) patch and mu together add one."""
    moved = scenario("paper-example", patch=(2.0, 2.5))
    assert moved.terrain.patches == ((2.0, 2.5, 0.10),)
    added = scenario("walking", mu=0.1, patch=(1.3, 1.8))
    assert added.terrain == SCENARIOS["paper-example"].terrain


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"mu": -0.1}, "mu (the patch's friction coefficient) must be finite and >= 0"),
        ({"mu": math.nan}, "mu (the patch's friction coefficient) must be finite"),
        ({"patch": (1.8, 1.3)}, "patch.x_end must be > patch.x_start"),
        ({"patch": (1.0, math.inf)}, "patch.x_end must be finite"),
        ({"patch": 1.3}, "patch must be (x_start, x_end)"),
        ({"patch": "1.3:1.8"}, "patch must be (x_start, x_end)"),
    ],
)
def test_bad_mu_and_patch_are_refused_naming_them(kwargs, words):
    """A bad mu or patch is a ValueError naming it."""
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
        scenario("paper-example", **kwargs)


def test_a_scenario_without_one_patch_refuses_an_ambiguous_override():
    """walking has no patch: mu alone is refused (where?); a two-patch terrain is refused (which?)."""
    with pytest.raises(ValueError, match="walking has no friction patch.*patch \\(where it lies\\) is missing"):
        scenario("walking", mu=0.1)
    two = dataclasses.replace(SCENARIOS["walking"], terrain=Terrain(patches=((1, 2, 0.1), (3, 4, 0.2))))
    with pytest.raises(ValueError, match="has 2: replace its terrain instead"):
        with_patch(two, mu=0.1)


def test_simulate_mu_and_patch_reach_result_json(tmp_path, capsys):
    """simulate --mu 0.16 writes ankle-only's events; --patch 1.3:1.35 misses the foothold at 1.5, nothing slips."""
    def run(*flags):
        out = tmp_path / "_".join(flags)
        argv = ["simulate", "--engine", "exact", "--duration", "2", "--out", str(out), *flags]
        assert main(argv) == 0, capsys.readouterr().err
        return json.loads((out / "result.json").read_text())

    patched = run("--mu", "0.16")
    assert patched["terrain"]["patches"][0]["mu"] == 0.16
    assert patched["events"] == run("--scenario", "ankle-only")["events"]
    missed = run("--patch", "1.3:1.35")
    assert missed["terrain"]["patches"] == [{"x_start": 1.3, "x_end": 1.35, "mu": 0.1}]
    assert missed["outcome"] == "walking" and missed["summary"]["slips"] == 0


@pytest.mark.parametrize(
    ("flags", "words"),
    [
        (["--patch", "1.8:1.3"], "--patch: END must be > START"),
        (["--patch", "1.3"], "--patch: must be START:END"),
        (["--patch", "a:b"], "--patch: not a number"),
        (["--mu", "inf"], "--mu: must be finite"),
        (["--scenario", "walking", "--mu", "0.1"], "walking has no friction patch"),
    ],
)
def test_simulate_refuses_bad_mu_and_patch_in_one_line(tmp_path, capsys, flags, words):
    """Bad --mu / --patch print one line `drake-slip: error: ...`, exit 2 and write nothing."""
    out = tmp_path / "out"
    assert main(["simulate", "--out", str(out), *flags]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("drake-slip: error:") and words in lines[0], lines
    assert not out.exists()
