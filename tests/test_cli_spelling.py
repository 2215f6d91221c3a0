"""One spelling of named values (at-rest, closed-loop-walking, slip-forward), and today's other
spellings (at_rest, closed_loop_walking) read the same wherever they were accepted."""

from __future__ import annotations

import json

import pytest

from drake_slip import sweep
from drake_slip.cli import main
from drake_slip.hybrid import STEP_MODEL_NAMES, STEP_MODELS, parse_step_model
from drake_slip.labels import Mode, spelling
from drake_slip.scenarios import (
    DIAGRAM_CONFIGURATIONS,
    SCENARIOS,
    ScenarioConfig,
    diagram_configuration,
    diagram_file_stem,
    scenario,
)


def test_every_name_is_spelled_in_lower_case_with_hyphens():
    """Step models, scenarios, diagram configurations and modes all have the one spelling."""
    names = [*STEP_MODEL_NAMES, *SCENARIOS, *DIAGRAM_CONFIGURATIONS, *(m.label for m in Mode)]
    assert all(spelling(n) == n and "_" not in n for n in names), names
    assert STEP_MODEL_NAMES == ("paper", "at-rest")
    assert set(STEP_MODEL_NAMES) < set(STEP_MODELS)  # the plant's own check also takes "at_rest"


@pytest.mark.parametrize("text", ["at-rest", "at_rest"])
def test_parse_step_model_reads_every_spelling_as_at_rest(text):
    """parse_step_model gives the one spelling for today's and the new spelling."""
    assert parse_step_model(text) == "at-rest"


@pytest.mark.parametrize("bad", ["sideways", "", None, 1, "at rest", "AT_REST", "Paper"])
def test_parse_step_model_refuses_other_values_naming_the_field(bad):
    """Anything else is a ValueError naming step_model and the allowed names."""
    with pytest.raises(ValueError, match=r"step_model must be one of paper, at-rest"):
        parse_step_model(bad)


def test_scenario_config_stores_the_one_spelling():
    """ScenarioConfig(step_model="at_rest") stores "at-rest", so result.json and the sweep write one spelling."""
    old = dict(name="x", description="y", step_model="at_rest")
    assert ScenarioConfig(**old).step_model == "at-rest"
    assert scenario("paper-example", step_model="at_rest") == scenario("paper-example", step_model="at-rest")
    assert scenario("paper_example") == SCENARIOS["paper-example"]


def test_diagram_configurations_read_both_spellings():
    """closed_loop_walking is closed-loop-walking; its files keep the Python file name."""
    assert diagram_configuration("closed_loop_walking") == "closed-loop-walking"
    assert diagram_file_stem("standing-slip") == "standing_slip"
    with pytest.raises(ValueError, match="configuration must be one of closed-loop-walking"):
        diagram_configuration("walking")


def test_sweep_spec_reads_at_rest_as_at_rest():
    """A sweep of step_model at_rest is the same spec (same hash) as one of at-rest."""
    old, new = sweep.SweepSpec(step_model=("paper", "at_rest")), sweep.SweepSpec(step_model=("paper", "at-rest"))
    assert old.step_model == ("paper", "at-rest") and old.hash == new.hash


def test_results_csv_writes_at_rest_and_reads_old_files(tmp_path):
    """results.csv spells the step model at-rest; a results.csv of an older format (at_rest) loads as at-rest."""
    spec = sweep.SweepSpec(step_model=("at_rest",), mu=(0.3,))
    result = sweep.run_sweep(spec, tmp_path, workers=1, figures=False)
    text = (tmp_path / "results.csv").read_text()
    assert ",at-rest," in text and "at_rest" not in text
    assert [r["step_model"] for r in result.rows] == ["at-rest"]
    old = tmp_path / "old.csv"
    old.write_text(text.replace(",at-rest,", ",at_rest,"))
    assert sweep.load_results(old) == sweep.load_results(tmp_path / "results.csv")


def test_simulate_reads_both_spellings_and_writes_one(tmp_path, capsys):
    """simulate --step-model at_rest and --step-model at-rest write the same result.json, with "at-rest"."""
    results = []
    for text in ("at_rest", "at-rest"):
        out = tmp_path / text
        argv = ["simulate", "--engine", "exact", "--duration", "1.0", "--step-model", text, "--out", str(out)]
        assert main(argv) == 0, capsys.readouterr().err
        results.append(json.loads((out / "result.json").read_text()))
    assert results[0] == results[1] and results[0]["step_model"] == "at-rest"


def test_classify_and_sweep_flags_read_both_spellings(tmp_path, capsys):
    """classify --step-model at_rest --json reports "at-rest", like --step-model at-rest."""
    state = ["classify", "--delta", "-0.3", "--delta-dot", "1.2", "--mode", "slip-forward", "--mu", "0.1",
             "--forecast", "--max-step", "0.5", "--json"]  # fmt: skip
    reports = []
    for text in ("at_rest", "at-rest"):
        assert main([*state, "--step-model", text]) == 0
        reports.append(json.loads(capsys.readouterr().out))
    assert reports[0] == reports[1] and reports[0]["forecast"]["step_model"] == "at-rest"


def test_help_shows_the_one_spelling(capsys):
    """--help of simulate and diagram offers at-rest and closed-loop-walking, not the old spellings."""
    for command in ("simulate", "diagram"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        assert "at_rest" not in text and "closed_loop" not in text
    with pytest.raises(SystemExit):
        main(["diagram", "--help"])
    assert "closed-loop-walking" in capsys.readouterr().out
