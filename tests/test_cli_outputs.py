"""The output-writing commands: simulate, figures, diagram (in-process, through cli.main)."""

import json
import os
from pathlib import Path

import pytest
from binaries import require_binary

from drake_slip import plots
from drake_slip.cli import main


def _error_lines(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


def test_simulate_writes_replay_figures_and_json(tmp_path, capsys):
    """`simulate` (default paper-example) writes replay.html, result.json and the run's figures."""
    extra = tmp_path / "copy.json"
    assert main(["simulate", "--out", str(tmp_path / "out"), "--duration", "2.0", "--json", str(extra)]) == 0
    out = tmp_path / "out"
    result = json.loads((out / "result.json").read_text())
    assert result["scenario"] == "paper-example" and result["outcome"] == "recovered"
    assert json.loads(extra.read_text()) == result
    said = capsys.readouterr().out
    assert said.startswith("paper-example: recovered (slipped, did not fall) in 2.000 s: ") and "{" not in said
    for name in plots.RUN_FIGURES:
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    html = (out / "replay.html").read_text()
    assert "<html" in html[:2000].lower() and len(html) > 100_000  # three.js and the recording inline


def test_simulate_never_overwrites_without_force(tmp_path, capsys):
    """A second simulate into the same folder refuses in one line (exit 2) and leaves the files as they were."""
    out = tmp_path / "out"
    assert main(["simulate", "--out", str(out), "--duration", "0.5"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert main(["simulate", "--out", str(out), "--duration", "0.7"]) == 2
    lines = _error_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("drake-slip: error:") and "--force" in lines[0]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert main(["simulate", "--out", str(out), "--duration", "0.7", "--force"]) == 0
    assert json.loads((out / "result.json").read_text())["summary"]["duration"] == pytest.approx(0.7)


@pytest.mark.parametrize(
    "argv",
    [["--scenario", "nope"], ["--duration", "-1"], ["--duration", "nan"], ["--duration", "1e-300"],
     ["--reaction-delay", "-0.1"], ["--max-step", "0"], ["--step-model", "sideways"], ["--realtime-rate", "0"]],
)  # fmt: skip
def test_simulate_refuses_bad_options_in_one_line(tmp_path, capsys, argv):
    """Bad simulate options print one error line, exit 2, and write nothing."""
    out = tmp_path / "out"
    assert main(["simulate", "--out", str(out), *argv]) == 2
    lines = _error_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("drake-slip: error:"), lines
    assert not out.exists()


def test_figures_writes_every_paper_figure(tmp_path, capsys):
    """`figures --out DIR` writes the paper's figures as PNG files."""
    assert main(["figures", "--out", str(tmp_path), "--mu", "0.04"]) == 0
    for name in plots.PAPER_FIGURES:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    assert main(["figures", "--out", str(tmp_path), "--mu", "-1", "--force"]) == 2


def test_diagram_renders_every_configuration(tmp_path):
    """`diagram --all DIR` writes each configuration's Graphviz SVG naming its systems and ports."""
    require_binary("dot", "graphviz")
    assert main(["diagram", "--all", str(tmp_path)]) == 0
    svg = (tmp_path / "closed_loop_walking.svg").read_text()
    for name in ("TwoMassLipmPlant", "RecoveryController", "PeriodicGait", "RegionClassifier", "ankle_cop_offset"):
        assert name in svg
    assert "RecoveryController" not in (tmp_path / "open_loop_ankle.svg").read_text()
    assert "PeriodicGait" not in (tmp_path / "standing_slip.svg").read_text()
    assert main(["diagram", "--out", str(tmp_path / "one.svg"), "--configuration", "standing_slip"]) == 0
    assert main(["diagram", "--out", str(tmp_path / "x.svg"), "--configuration", "nope"]) == 2


def test_simulate_meshcat_serves_live_on_localhost_until_interrupted(tmp_path):
    """`simulate --meshcat` prints its localhost URL, serves the scene there after the run, and
    stops on Ctrl-C (SIGINT) with one line."""
    import shutil
    import signal
    import subprocess
    import sys
    import time
    import urllib.request

    command = [shutil.which("drake-slip") or str(Path(sys.executable).parent / "drake-slip")]
    out = tmp_path / "live"
    proc = subprocess.Popen(
        [*command, "simulate", "--meshcat", "--duration", "0.5", "--realtime-rate", "5", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        url = None
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if line.startswith("serving the replay at "):
                url = line.split()[4]
                break
        assert url is not None and url.startswith("http://localhost:"), url
        page = urllib.request.urlopen(url, timeout=10).read().decode(errors="replace")
        assert "meshcat" in page.lower()
        assert (out / "replay.html").exists()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 130
        assert proc.stderr.read().strip().splitlines()[-1] == "drake-slip: interrupted"
    finally:
        if proc.poll() is None:
            proc.kill()


def test_simulate_with_the_exact_engine_matches_drake(tmp_path):
    """`simulate --engine exact` writes the same outcome and event sequence as the Drake diagram, and a replay."""
    assert main(["simulate", "--engine", "exact", "--duration", "2.0", "--out", str(tmp_path / "exact")]) == 0
    assert main(["simulate", "--duration", "2.0", "--out", str(tmp_path / "drake")]) == 0
    exact = json.loads((tmp_path / "exact" / "result.json").read_text())
    drake = json.loads((tmp_path / "drake" / "result.json").read_text())
    assert exact["outcome"] == drake["outcome"] == "recovered"
    assert [(e["kind"], e["mode"]) for e in exact["events"]] == [(e["kind"], e["mode"]) for e in drake["events"]]
    for a, b in zip(exact["events"], drake["events"], strict=True):
        assert a["t"] == pytest.approx(b["t"], abs=1e-6)
    assert "<html" in (tmp_path / "exact" / "replay.html").read_text()[:2000].lower()
    assert main(["simulate", "--engine", "exact", "--meshcat", "--out", str(tmp_path / "x")]) == 2


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--duration", "1e308"], "years"),
        (["--duration", "1e6"], "GB of logs and replay"),
        (["--engine", "exact", "--duration", "1e6"], "out of proportion"),
        (["--meshcat", "--duration", "7200"], "2 h"),  # live at real time
        (["--model", "multibody", "--duration", "5000"], "simulate --model multibody would take about 1.39 h"),
    ],
)
def test_simulate_refuses_a_duration_out_of_proportion_with_the_estimate(tmp_path, capsys, argv, words):
    """A --duration whose estimated time or memory is out of proportion is refused up front in one line that gives
    the estimate (it used to allocate until memory ran out, or run for hours); nothing is written."""
    out = tmp_path / "out"
    assert main(["simulate", "--out", str(out), *argv]) == 2
    lines = _error_lines(capsys)
    assert len(lines) == 1 and "out of proportion" in lines[0] and "about" in lines[0] and words in lines[0], lines
    assert not out.exists()


def test_simulate_notes_a_long_run_with_its_estimate(tmp_path, capsys, monkeypatch):
    """A run longer than NOTE_WALL (here lowered to 1 ms) gets one note with the estimate on stderr, and runs."""
    from drake_slip import cli

    monkeypatch.setattr(cli, "NOTE_WALL", 1e-3)
    assert main(["simulate", "--engine", "exact", "--duration", "0.3", "--out", str(tmp_path / "o")]) == 0
    (line,) = _error_lines(capsys)
    assert line.startswith("drake-slip: note: --duration 0.3 s will take about ")


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--meshcat", "--port", "-1"], "1024-65535"),
        (["--meshcat", "--port", "3"], "1024-65535"),
        (["--meshcat", "--port", "80"], "1024-65535"),
        (["--meshcat", "--port", "70000"], "1024-65535"),
        (["--meshcat", "--port", "7e3"], "not a port number"),
        (["--port", "7001"], "--port needs --meshcat"),
        (["--engine", "exact", "--port", "7001"], "--port needs --meshcat"),
    ],
)
def test_simulate_port_is_checked_up_front(tmp_path, capsys, argv, words):
    """--port outside 1024-65535 (a Drake assertion before) or without --meshcat: one line, exit 2, nothing written."""
    out = tmp_path / "out"
    assert main(["simulate", "--out", str(out), "--duration", "0.1", *argv]) == 2
    lines = _error_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("drake-slip: error:") and words in lines[0], lines
    assert not out.exists()


def test_simulate_on_a_busy_port_is_one_line(tmp_path, capsys):
    """A --port another program holds is reported in one line with exit 2 (not Meshcat's RuntimeError)."""
    import socket

    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        out = tmp_path / "out"
        assert main(["simulate", "--meshcat", "--port", str(port), "--duration", "0.1", "--out", str(out)]) == 2
    lines = _error_lines(capsys)
    assert len(lines) == 1 and f"--port {port} cannot be opened" in lines[0], lines
    assert not out.exists()


def test_os_errors_are_one_line_and_status_2(tmp_path, capsys):
    """An output the OS refuses (here a name longer than the file system allows) exits 2 like every refused
    command, in one line, before anything is simulated or written."""
    long_name = tmp_path / ("x" * 300)
    assert main(["simulate", "--engine", "exact", "--duration", "0.1", "--out", str(long_name)]) == 2
    lines = _error_lines(capsys)
    assert len(lines) == 1 and "File name too long" in lines[0], lines
    assert main(["figures", "--out", str(long_name / "figs")]) == 2
    assert os.listdir(tmp_path) == []


def _simulated(tmp_path, capsys, name, *argv) -> dict:
    out = tmp_path / name
    assert main(["simulate", "--out", str(out), *argv]) == 0, capsys.readouterr().err
    capsys.readouterr()
    return json.loads((out / "result.json").read_text())


def test_readme_simulate_command_runs_with_its_overrides(tmp_path, capsys):
    """The README's `drake-slip simulate --scenario ankle-only --step-model at-rest --reaction-delay 0.05` runs
    (Drake engine) and its result.json is the ankle-only recovery under the at-rest step model."""
    result = _simulated(tmp_path, capsys, "run1", "--scenario", "ankle-only", "--step-model", "at-rest",
                        "--reaction-delay", "0.05")  # fmt: skip
    assert result["scenario"] == "ankle-only" and result["step_model"] == "at-rest"
    assert result["outcome"] == "recovered" and result["summary"]["recovery_steps"] == 0


def test_each_simulate_override_changes_result_json_as_it_should(tmp_path, capsys):
    """On paper-example (exact engine, 2 s): --reaction-delay moves the recovery step a delay after the tick that
    first sees the slip, --max-step clips its length, --step-model at_rest lands it at rest, --no-recovery-steps
    removes it (the walker falls); without them the step comes at the next tick with the default length."""
    run = ["--engine", "exact", "--duration", "2.0"]

    def step(result):
        (onset, *_) = [e for e in result["events"] if e["kind"] == "slip_onset"]
        (first, *_) = [e for e in result["events"] if e["kind"] == "recovery_step"]
        return onset, first

    base = _simulated(tmp_path, capsys, "base", *run)
    onset, first = step(base)
    t_react = first["t"]  # the first tick after the onset sees the state fall-prone and steps at once
    assert base["step_model"] == "paper" and t_react == pytest.approx(onset["t"] + 1e-3, abs=1e-9)
    assert first["after"]["x_f_dot"] > 0.0  # the paper's step keeps the sliding foot's velocity
    length = abs(first["after"]["delta"] - first["delta"])
    assert length > 0.105

    late = _simulated(tmp_path, capsys, "late", *run, "--reaction-delay", "0.05")
    _, first = step(late)
    assert first["t"] == pytest.approx(t_react + 0.05, abs=1e-9)

    short = _simulated(tmp_path, capsys, "short", *run, "--max-step", "0.1")
    _, first = step(short)
    assert abs(first["after"]["delta"] - first["delta"]) == pytest.approx(0.1, abs=1e-12)

    at_rest = _simulated(tmp_path, capsys, "at_rest", *run, "--step-model", "at_rest")
    _, first = step(at_rest)
    assert at_rest["step_model"] == "at-rest" and first["after"]["x_f_dot"] == 0.0

    none = _simulated(tmp_path, capsys, "none", *run, "--no-recovery-steps")
    assert none["summary"]["recovery_steps"] == 0 and none["outcome"] == "fell"
