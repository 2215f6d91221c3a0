"""The `drake-slip` command line: classify output against the analysis API and docs/model.md, and errors."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from drake_slip import Mode, Region, WalkerParams, analysis
from drake_slip.cli import main

# The CLI and the analysis compute the same float expressions; hand formulas differ by rounding.
HAND_ABS = 1e-12

REQUIRED_KEYS = {
    "region",
    "normal_region",
    "slip_region",
    "nine_set",
    "margins",
    "min_recovery_control",
    "recovery_step",
}
STATE = ["--delta", "-0.3", "--delta-dot", "1.2", "--mode", "slip-forward", "--mu", "0.1"]


def _reject_constant(token):
    raise AssertionError(f"JSON contains the non-standard token {token}")


def _strict_json(text: str):
    """Parse JSON that must not contain NaN, Infinity or -Infinity."""
    return json.loads(text, parse_constant=_reject_constant)


def _run(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


def _classify_json(capsys, argv):
    status, out, err = _run(capsys, ["classify", *argv, "--json"])
    assert status == 0, err
    assert err == ""
    return _strict_json(out)


# ---------------------------------------------------------------------------------------------
# classify --json


def test_classify_json_has_the_documented_keys(capsys):
    """classify --json prints exactly one JSON object holding every key docs/outputs.md promises."""
    status, out, err = _run(capsys, ["classify", *STATE, "--json"])
    assert status == 0 and err == ""
    report = _strict_json(out)  # one object: json.loads rejects trailing data
    assert isinstance(report, dict)
    assert REQUIRED_KEYS <= report.keys()
    assert set(report["margins"]) == {"stick", "slip-forward", "slip-backward"}
    assert report["region"] == "fall_prone"  # STATE: slip rs = -0.0976, rf = -0.0438


def test_classify_json_matches_the_analysis_api(capsys):
    """Every documented value of classify --json equals what drake_slip.analysis computes."""
    d, v, mode, mu = -0.3, 1.2, Mode.SLIP_FORWARD, 0.1
    p = WalkerParams()
    report = _classify_json(capsys, STATE)
    assert report["region"] == analysis.classify(d, v, p, mode, mu).label
    assert report["normal_region"] == analysis.classify(d, v, p, Mode.STICK, mu).label
    assert report["slip_region"] == analysis.classify(d, v, p, Mode.SLIP_FORWARD, mu).label
    assert report["nine_set"] == analysis.nine_set(d, v, p, mu)
    for m in Mode:
        rs, rf = analysis.margins(d, v, p, m, mu)
        assert report["margins"][m.label] == {"rs": pytest.approx(rs, rel=1e-15), "rf": pytest.approx(rf, rel=1e-15)}
    assert report["min_recovery_control"] == pytest.approx(analysis.min_recovery_control(d, v, p, mode, mu), rel=1e-15)
    assert report["recovery_step"] == pytest.approx(analysis.recovery_step(d, v, p, mode, mu), rel=1e-15)
    assert report["mode"] == "slip-forward"
    assert report["params"] == p.to_dict()


def test_classify_json_matches_the_hand_formulas(capsys):
    """Margins, u*, step and labels follow docs/model.md §3.2, §3.5, §3.6 written out by hand."""
    d, v, mu = -0.3, 1.2, 0.1
    m1, m2, z_c, g, u_max = 65.0, 5.0, 1.0, 9.81, 0.05
    r1, r2 = (m1 + m2) / m1, (m1 + m2) / m2
    w_n, w_s = math.sqrt(g / z_c), math.sqrt(r2 * g / z_c)
    report = _classify_json(capsys, STATE)
    slip_rs = d + v / w_s + mu * z_c
    normal_rs = d + v / w_n
    back_rs = d + v / w_s - mu * z_c
    margins = report["margins"]
    assert margins["slip-forward"]["rs"] == pytest.approx(slip_rs, abs=HAND_ABS)
    assert margins["slip-forward"]["rf"] == pytest.approx(slip_rs + r1 * u_max, abs=HAND_ABS)
    assert margins["stick"]["rs"] == pytest.approx(normal_rs, abs=HAND_ABS)
    assert margins["slip-backward"]["rs"] == pytest.approx(back_rs, abs=HAND_ABS)
    assert report["min_recovery_control"] == pytest.approx(-slip_rs / r1, abs=HAND_ABS)
    # Slip step x_st = -mu z_c - delta_dot/omega_s - delta (docs/model.md §3.6, erratum 11).
    assert report["recovery_step"] == pytest.approx(-mu * z_c - v / w_s - d, abs=HAND_ABS)
    # slip rs = -0.0976, rf = -0.0438: fall-prone in slip; normal rs = +0.0831: stable, so S3 = (s, f).
    assert slip_rs + r1 * u_max < 0.0 < normal_rs
    assert (report["region"], report["normal_region"], report["slip_region"]) == ("fall_prone", "stable", "fall_prone")
    assert report["nine_set"] == 3
    assert report["step_needed"] is True


def test_classify_json_writes_inf_as_null(capsys):
    """Unbounded quantities (max_step by default, latest_step_time here) are null, never Infinity."""
    report = _classify_json(capsys, STATE)
    assert report["max_step"] is None
    assert report["latest_step_time"] is None


def test_classify_json_overflowing_margins_are_null(capsys):
    """Margins that overflow to inf for huge finite inputs are written as null, even nested."""
    report = _classify_json(capsys, ["--delta", "1.7e308", "--delta-dot", "1.7e308", "--mu", "0.1"])
    assert report["margins"]["stick"]["rs"] is None
    assert report["region"] == "stable"


def test_classify_delay_grows_the_step(capsys):
    """With --delay, recovery_step is analysis.step_after_delay under u_max, larger than without delay."""
    d, v, mode, mu, delay = -0.3, 1.2, Mode.SLIP_FORWARD, 0.1, 0.05
    p = WalkerParams()
    report = _classify_json(capsys, [*STATE, "--delay", str(delay)])
    expected = analysis.step_after_delay(d, v, delay, p, mode, mu, u_r=p.u_max)
    assert report["recovery_step"] == pytest.approx(expected, rel=1e-15)
    assert report["recovery_step"] > analysis.recovery_step(d, v, p, mode, mu)
    assert report["delay"] == delay


def test_classify_uses_the_walker_flags(capsys):
    """--m1, --m2, --z-c, --g and --u-max reach the parameters used for the report."""
    argv = [*STATE, "--m1", "80", "--m2", "2.5", "--z-c", "0.9", "--g", "9.8", "--u-max", "0.07"]
    report = _classify_json(capsys, argv)
    p = WalkerParams(m1=80.0, m2=2.5, z_c=0.9, g=9.8, u_max=0.07)
    assert report["params"] == p.to_dict()
    rs, _ = analysis.margins(-0.3, 1.2, p, Mode.SLIP_FORWARD, 0.1)
    assert report["margins"]["slip-forward"]["rs"] == pytest.approx(rs, rel=1e-15)


@pytest.mark.parametrize("label, mode", [(m.label, m) for m in Mode] + [("SLIP_FORWARD", Mode.SLIP_FORWARD)])
def test_classify_accepts_every_mode_spelling(capsys, label, mode):
    """--mode accepts each label (and the enum name); region is the region in that mode."""
    d, v, mu = -0.05, 0.1, 0.2
    report = _classify_json(capsys, ["--delta", str(d), "--delta-dot", str(v), "--mode", label, "--mu", str(mu)])
    assert report["mode"] == mode.label
    assert report["region"] == analysis.classify(d, v, WalkerParams(), mode, mu).label


def test_classify_mode_defaults_to_stick(capsys):
    """Without --mode the state is classified in the sticking mode."""
    report = _classify_json(capsys, ["--delta", "-0.3", "--delta-dot", "1.2", "--mu", "0.1"])
    assert report["mode"] == "stick"
    assert report["region"] == report["normal_region"]


@pytest.mark.parametrize("delta", ["-1e-3", "-2E-2", "-.5", "-5"])
def test_classify_accepts_negative_numbers_in_any_notation(capsys, delta):
    """A negative value after a flag (scientific notation included) is read as a number, not a flag."""
    report = _classify_json(capsys, ["--delta", delta, "--delta-dot", "0.1", "--mu", "0.1"])
    assert report["delta"] == float(delta)


# ---------------------------------------------------------------------------------------------
# classify, text mode


@pytest.mark.parametrize(
    "delta, delta_dot, mode, mu",
    [(-0.3, 1.2, Mode.SLIP_FORWARD, 0.1), (-0.05, 0.1, Mode.STICK, 0.3), (-0.1, 0.05, Mode.STICK, 0.8)],
)
def test_classify_text_names_the_region(capsys, delta, delta_dot, mode, mu):
    """Text output has a region line with the label classify gives, and the normal/slip pair."""
    argv = ["classify", "--delta", str(delta), "--delta-dot", str(delta_dot), "--mode", mode.label, "--mu", str(mu)]
    status, out, err = _run(capsys, argv)
    assert status == 0 and err == ""
    p = WalkerParams()
    region = analysis.classify(delta, delta_dot, p, mode, mu)
    lines = {line.split()[0]: line for line in out.splitlines()}
    assert lines["region"].split()[1] == region.label
    assert f"normal {analysis.classify(delta, delta_dot, p, Mode.STICK, mu).label}" in lines["pair"]
    assert f"S{analysis.nine_set(delta, delta_dot, p, mu)}" in lines["pair"]
    assert ("(needed)" in out) == (region is Region.FALL_PRONE)


# ---------------------------------------------------------------------------------------------
# Errors: one line on stderr, exit status 2


def _without(argv, flag):
    i = argv.index(flag)
    return argv[:i] + argv[i + 2 :]


def _with(argv, flag, value):
    if flag in argv:
        i = argv.index(flag)
        return argv[: i + 1] + [value] + argv[i + 2 :]
    return [*argv, flag, value]


BAD_ARGUMENTS = [
    (_with(STATE, "--delta", "nan"), "--delta"),
    (_with(STATE, "--delta", "inf"), "--delta"),
    (_with(STATE, "--delta", "-inf"), "--delta"),
    (_with(STATE, "--delta-dot", "NaN"), "--delta-dot"),
    (_with(STATE, "--delta", "abc"), "--delta"),
    (_with(STATE, "--delta-dot", "1.2.3"), "--delta-dot"),
    (_with(STATE, "--mu", "-0.1"), "mu"),
    (_with(STATE, "--mu", "inf"), "--mu"),
    (_with(STATE, "--mode", "sliding"), "--mode"),
    (_without(STATE, "--delta"), "--delta"),
    (_without(STATE, "--delta-dot"), "--delta-dot"),
    (_without(STATE, "--mu"), "--mu"),
    (_with(STATE, "--delay", "-0.1"), "--delay"),
    (_with(STATE, "--max-step", "-1"), "--max-step"),
    (_with(STATE, "--step-margin", "-0.01"), "step_margin"),
    (_with(STATE, "--m1", "-65"), "m1"),
    (_with(STATE, "--m2", "0"), "m2"),
    (_with(STATE, "--z-c", "-1"), "z_c"),
    (_with(STATE, "--g", "0"), "g"),
    (_with(STATE, "--u-max", "-0.05"), "u_max"),
    (_with(STATE, "--m1", "nan"), "--m1"),
    ([*STATE, "--no-such-flag"], "--no-such-flag"),
]


@pytest.mark.parametrize("argv, name", BAD_ARGUMENTS, ids=[" ".join(a[-2:]) + "|" + n for a, n in BAD_ARGUMENTS])
def test_bad_input_is_one_error_line_and_status_2(capsys, argv, name):
    """A bad flag or value prints exactly one 'drake-slip: error:' line naming it, nothing on stdout, exit 2."""
    status, out, err = _run(capsys, ["classify", *argv, "--json"])
    assert status == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("drake-slip: error:"), err
    assert name in lines[0], err


@pytest.mark.parametrize("argv", [[], ["no-such-command"]])
def test_bad_subcommand_is_one_error_line(capsys, argv):
    """A missing or unknown subcommand is also one error line and exit status 2."""
    status, out, err = _run(capsys, argv)
    assert status == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith("drake-slip: error:")


# ---------------------------------------------------------------------------------------------
# The installed console script


def _console_script() -> str:
    here = Path(sys.executable).parent / "drake-slip"
    if here.exists():
        return str(here)
    found = shutil.which("drake-slip")
    if found is None:
        pytest.skip("the drake-slip console script is not installed (pip install -e .)")
    return found


def test_console_script_classify_json():
    """The installed drake-slip script prints the same JSON as main() and exits 0."""
    p = WalkerParams()
    done = subprocess.run(
        [_console_script(), "classify", *STATE, "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONWARNINGS": "error"},
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    report = _strict_json(done.stdout)
    assert report["region"] == analysis.classify(-0.3, 1.2, p, Mode.SLIP_FORWARD, 0.1).label
    assert report["slip_region"] == "fall_prone"


def test_console_script_error_exit_status():
    """The installed script turns a bad value into one error line and process exit status 2."""
    done = subprocess.run(
        [_console_script(), "classify", *_with(STATE, "--mu", "nan")], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("drake-slip: error:")
    assert "--mu" in done.stderr


# ---------------------------------------------------------------------------------------------
# classify --forecast

SLIDE = ["--delta", "-0.3", "--delta-dot", "1.2783", "--mode", "slip-forward", "--mu", "0.0643",
         "--delay", "0.19", "--max-step", "0.463", "--step-model", "at_rest", "--step-margin", "0.02"]  # fmt: skip


def _standing(terrain, delay=0.19, max_step=0.463):
    from drake_slip.policy import RecoveryPolicy
    from drake_slip.scenarios import ScenarioConfig

    return ScenarioConfig(
        name="cli-forecast-check", description="classify --forecast, simulated", terrain=terrain, gait=None,
        initial_state=(-0.3, 1.2783, 0.0, 0.0), step_model="at_rest", duration=1.5,
        policy=RecoveryPolicy(reaction_delay=delay, step_margin=0.02, max_step_length=max_step),
    )  # fmt: skip


@pytest.mark.parametrize("patch_end", [None, 0.3])
def test_classify_forecast_is_the_simulated_first_step(capsys, patch_end):
    """classify --forecast gives the first recovery step of the exact engine's simulation of the same
    standing walker (the foot at x = 0 now, ground of friction --mu up to --patch-end, then 0.8): its
    time and, unless the step is clipped, its length."""
    from drake_slip.exact import run_exact
    from drake_slip.params import Terrain

    extra = [] if patch_end is None else ["--patch-end", str(patch_end)]
    f = _classify_json(capsys, [*SLIDE, "--forecast", *extra])["forecast"]
    terrain = Terrain(mu=0.0643) if patch_end is None else Terrain(mu=0.8, patches=((-10.3, patch_end, 0.0643),))
    step = run_exact(_standing(terrain)).events_of("recovery_step")[0]
    assert f["step_needed"] and not f["fell_first"]
    assert f["t"] == pytest.approx(step["t"], abs=1e-9)
    assert f["delta"] == pytest.approx(step["delta"], abs=1e-9)
    assert f["edges_crossed"] == (0 if patch_end is None else 1)
    if patch_end is not None:  # off the patch, stuck, then a full delay: later, and too long
        assert f["slip_ended"] and f["t"] > 0.4 and not f["within_max_step"]
        assert abs(step["after"]["delta"] - step["delta"]) == pytest.approx(0.463, abs=1e-9)  # clipped
    else:
        assert f["t"] == pytest.approx(0.19, abs=1e-9)  # fall-prone now, so the step comes a delay later
        assert f["step_length"] == pytest.approx(abs(step["after"]["delta"] - step["delta"]), abs=1e-9)


def test_classify_forecast_text(capsys):
    status, out, err = _run(capsys, ["classify", *SLIDE, "--forecast", "--patch-end", "0.3"])
    assert status == 0, err
    (line,) = [x for x in out.splitlines() if x.startswith("forecast")]
    assert re.search(r"first recovery step at t = 0\.4\d\d s from delta = -0\.4\d+ m", line), line
    assert "BEYOND the max step" in line
    assert "the slip ends first" in line and "the foot leaves the patch" in line
    status, out, _ = _run(capsys, ["classify", "--delta", "-0.1", "--delta-dot", "0.5", "--mu", "0.5", "--forecast"])
    assert status == 0 and out.splitlines()[-1].endswith("no recovery step needed")


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--patch-end", "0.3"], "--patch-end needs --forecast"),
        (["--forecast", "--patch-end", "0"], "--patch-end must be > 0"),
        (["--forecast", "--patch-end", "nan"], "--patch-end"),
        (["--forecast", "--step-model", "rolling"], "--step-model"),
        (["--forecast", "--patch-end", "0.3", "--ground-mu", "-1"], "mu"),
        (["--forecast", "--max-step", "0"], "--max-step must be > 0"),
        (["--forecast", "--foot-velocity", "-0.2"], "--mode slip-forward is inconsistent with --foot-velocity -0.2"),
        (["--foot-velocity", "-0.5"], "--mode slip-forward is inconsistent with --foot-velocity -0.5"),
        (["--mode", "stick", "--foot-velocity", "0.5"], "--mode stick is inconsistent with --foot-velocity 0.5"),
        (["--foot-velocity", "1e308"], "--foot-velocity must be within +-1e+06 m/s"),
        (["--delta-dot", "1e308", "--foot-velocity", "0.5"], "delta_dot must be within"),
    ],
)
def test_classify_forecast_refuses_bad_flags_in_one_line(capsys, argv, words):
    """Contradicting, out-of-range and orphan flags of --forecast and --foot-velocity: one line, exit 2, no warning."""
    status, out, err = _run(capsys, ["classify", *SLIDE, *argv])
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and words in err, err


def test_classify_a_state_whose_ankle_margin_is_exactly_zero(capsys):
    """A state on B^rf at rest (m(u_max) = 0, the saddle of u_max): one JSON answer, no traceback."""
    p = WalkerParams()
    delta = -p.r1 * p.u_max  # -0.05384615384615385
    report = _classify_json(capsys, ["--delta", repr(delta), "--delta-dot", "0", "--mode", "stick", "--mu", "0.8"])
    assert report["region"] == "fall_prone"  # on B^rf: the less safe side
    assert report["latest_step_time"] is None  # inf: the required step never grows
    assert report["one_step_recoverable"] is True  # by any step longer than r1 u_max
