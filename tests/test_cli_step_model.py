"""classify --step-model: the step lines and the forecast use the same step model and agree."""

from __future__ import annotations

import json

import pytest

from drake_slip.cli import main

README_STATE = ["--delta", "-0.3", "--delta-dot", "1.28", "--mode", "slip-forward", "--mu", "0.064",
                "--delay", "0.19", "--max-step", "0.46", "--step-margin", "0.02"]  # fmt: skip


def _report(capsys, argv):
    assert main(["classify", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("step_model", ["paper", "at-rest"])
def test_the_step_lines_agree_with_the_forecast_on_the_readme_state(capsys, step_model):
    """With the slide persisting, classify's recovery step and one-step verdict are the forecast's, in either model."""
    r = _report(capsys, [*README_STATE, "--step-model", step_model, "--forecast"])
    f = r["forecast"]
    assert r["step_model"] == f["step_model"] == step_model and not f["slip_ended"] and f["edges_crossed"] == 0
    assert abs(r["recovery_step"]) == pytest.approx(f["step_length"], abs=1e-9)
    assert r["one_step_recoverable"] == f["within_max_step"]
    # the two models disagree here (a 0.75 m step sliding, 0.35 m at rest): the option matters
    assert r["one_step_recoverable"] is (step_model == "at-rest")


@pytest.mark.parametrize(
    ("delta", "delta_dot", "mu", "delay", "foot", "max_step", "fits"),
    [(-0.3, 1.2, 0.1, 0.0, 0.0, 0.4, True), (-0.3, 1.28, 0.064, 0.19, 0.0, 0.3, False),
     (-0.35, 1.3, 0.05, 0.05, 0.4, 0.4, True), (-0.3, 1.1, 0.1, 0.1, 0.3, 0.05, False),
     (-0.4, 1.5, 0.04, 0.0, 1.0, 0.4, True)],
)  # fmt: skip
def test_at_rest_step_is_the_controllers_landing_after_the_delay(capsys, delta, delta_dot, mu, delay, foot, max_step,
                                                                 fits):  # fmt: skip
    """classify --step-model at-rest gives the forecast's first step (foot at --foot-velocity), slide persisting."""
    argv = ["--delta", str(delta), "--delta-dot", str(delta_dot), "--mode", "slip-forward", "--mu", str(mu),
            "--delay", str(delay), "--max-step", str(max_step), "--step-model", "at-rest", "--forecast"]  # fmt: skip
    if foot:
        argv += ["--foot-velocity", str(foot)]
    r = _report(capsys, argv)
    f = r["forecast"]
    assert r["region"] == "fall_prone" and f["step_needed"] and not f["slip_ended"]
    assert f["t"] == pytest.approx(delay, abs=1e-9)
    assert abs(r["recovery_step"]) == pytest.approx(f["step_length"], abs=1e-9)
    assert r["one_step_recoverable"] == f["within_max_step"] == fits
    assert r["latest_step_time"] is None  # a closed form of the paper step model only


def test_text_names_the_step_model_of_the_step_lines(capsys):
    """The text output says which step model its step lines use, and no latest time for at-rest."""
    assert main(["classify", *README_STATE, "--step-model", "at_rest"]) == 0
    text = capsys.readouterr().out
    assert "step model at-rest (the foot lands at rest)" in text
    assert "one step        recovers (max step 0.46 m); latest step time: a closed form of the paper step model " \
        "only" in text
    assert main(["classify", *README_STATE]) == 0
    text = capsys.readouterr().out
    assert "step model paper (the foot lands sliding" in text and "does not recover" in text
