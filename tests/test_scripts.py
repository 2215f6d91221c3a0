"""Every runnable script in diagrams/ and examples/ runs (short) and writes what it promises."""

import csv
import importlib.util
import io
import json
import sys
from pathlib import Path

import pytest
import tqdm

ROOT = Path(__file__).resolve().parent.parent


def _load(relative: str):
    spec = importlib.util.spec_from_file_location(Path(relative).stem, ROOT / relative)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    "name, outcome, says",
    [("closed_loop_walking", "walking", "closed-loop-walking: walked without slipping for 0.300 s: 0 steps (0 "
      "recovery steps), 0 slips, 0.30 m walked"),
     ("open_loop_ankle", "recovered", "open-loop-ankle: open loop (constant u_r = +0.030 m, no controller): did not "
      "fall in 0.300 s: 1 slip; the CoM moved"),
     ("standing_slip", "recovered", "standing-slip: standing (no gait), recovered (slipped, did not fall) in 0.300 s: "
      "1 recovery step")],
)  # fmt: skip
def test_diagram_script_simulates_and_writes_its_outputs(name, outcome, says, tmp_path, capsys):
    """Each diagrams/ script runs a short simulation, writes result.json and replay.html, and says what
    happened in words: only a walker with a gait walks, only one with a controller recovers."""
    script = _load(f"diagrams/{name}.py")
    assert script.main(["--short", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["summary"]["duration"] == pytest.approx(0.3)
    assert result["outcome"] == outcome  # 0.3 s: walking before the patch; both standing slips recover
    assert "<html" in (tmp_path / "replay.html").read_text()[:2000].lower()
    out = capsys.readouterr().out
    assert out.startswith(says.replace("closed-loop-walking", "paper-example")), out
    assert "{" not in out  # no raw dict
    if name != "closed_loop_walking":
        assert "walked" not in out and "steps (" not in out
    if name == "open_loop_ankle":
        assert "recovered" not in out


def test_diagram_scripts_default_to_their_own_folders(capsys):
    """Each diagram script's --out defaults to drake_slip_out/ and its own file name."""
    for name in ("closed_loop_walking", "open_loop_ankle", "standing_slip"):
        with pytest.raises(SystemExit):
            _load(f"diagrams/{name}.py").main(["--help"])
        assert f"(default drake_slip_out/{name})" in " ".join(capsys.readouterr().out.split())


def test_diagram_script_refuses_to_overwrite(tmp_path, capsys):
    """A second run into the same folder stops with one error line unless --force."""
    script = _load("diagrams/standing_slip.py")
    assert script.main(["--short", "--out", str(tmp_path)]) == 0
    with pytest.raises(SystemExit) as stop:
        script.main(["--short", "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert script.main(["--short", "--out", str(tmp_path), "--force"]) == 0


def test_standing_slip_script_recovers_with_a_step(tmp_path):
    """The standing configuration slips at once, steps, and stands (within its full second)."""
    script = _load("diagrams/standing_slip.py")
    assert script.main(["--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["outcome"] == "recovered"
    assert result["summary"]["recovery_steps"] == 1


def test_study_example_writes_its_table_and_map(tmp_path, capsys):
    """examples/study_reaction_delay.py --short writes a 4-row CSV and a PNG map; its progress bar
    writes nothing to a stderr that is not a terminal (no carriage returns in tests or logs)."""
    study = _load("examples/study_reaction_delay.py")
    assert study.main(["--short", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().err == ""
    lines = (tmp_path / "reaction_delay.csv").read_text().strip().splitlines()
    assert lines[0].startswith("mu,delay,outcome") and len(lines) == 5
    assert (tmp_path / "reaction_delay.png").read_bytes()[:4] == b"\x89PNG"


def test_forecast_example_writes_its_table_and_figure(tmp_path):
    """examples/forecast_patch_end.py --short: 6 patch lengths; the longest keeps the slide on the
    patch and steps like an endless patch (a delay after the onset), a shorter one slides off and
    steps later; a second run refuses to overwrite without --force."""
    example = _load("examples/forecast_patch_end.py")
    assert example.main(["--short", "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader((tmp_path / "forecast_patch_end.csv").open()))
    assert len(rows) == 6 and (tmp_path / "forecast_patch_end.png").read_bytes()[:4] == b"\x89PNG"
    endless = example.forecast_row(float("inf"), 0.064, 0.19)
    assert rows[-1]["left_patch"] == "False" and float(rows[-1]["step_t"]) == pytest.approx(endless["step_t"])
    late = [r for r in rows if r["left_patch"] == "True" and r["step_needed"] == "True"]
    assert late and all(float(r["step_t"]) > endless["step_t"] + 0.1 for r in late)
    with pytest.raises(SystemExit):
        example.main(["--short", "--out", str(tmp_path)])
    assert example.main(["--short", "--out", str(tmp_path), "--force"]) == 0


def test_interactive_example_uses_the_slider_values(capsys):
    """One run of the interactive example, and its re-run honours the patch friction it is given:
    mu = 0.23 slips stably (no recovery step), mu = 0.10 needs one."""
    interactive = _load("examples/interactive_meshcat.py")
    argv = ["--scenario", "paper_example", "--runs", "1", "--duration", "0.3", "--realtime-rate", "100"]
    assert interactive.main(argv) == 0  # today's spelling paper_example reads as paper-example
    out = capsys.readouterr().out
    assert "patch mu = 0.10, u_max = 0.050 m: paper-example: walked without slipping for 0.300 s" in out
    assert "{" not in out  # a sentence, not the summary dict
    from drake_slip.systems.visualizer import make_local_meshcat

    meshcat = make_local_meshcat()
    stable = interactive.rerun("paper-example", 0.23, 0.05, meshcat, 2.0, 100.0)
    steps = interactive.rerun("paper-example", 0.10, 0.05, meshcat, 2.0, 100.0)
    assert stable.summary["slips"] >= 1 and stable.summary["recovery_steps"] == 0
    assert steps.summary["recovery_steps"] == 1


def test_readme_images_are_made_by_the_project(tmp_path):
    """examples/readme_images.py writes the replay frame, the Fig. 4 reproduction and the forecast figure."""
    from binaries import require_binary

    require_binary("chromium", "chromium")
    script = _load("examples/readme_images.py")
    assert script.main(["--out", str(tmp_path), "--duration", "1.5"]) == 0
    for name in ("replay.png", "fig4_nine_sets.png", "forecast_patch_end.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


def test_figure_reproduction_example_writes_figs_2_to_6(tmp_path):
    """examples/reproduce_figures.py writes every paper figure and the Fig. 6-like run panel."""
    from drake_slip import plots

    script = _load("examples/reproduce_figures.py")
    assert script.main(["--out", str(tmp_path), "--short"]) == 0
    for name in plots.PAPER_FIGURES:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    for name in plots.RUN_FIGURES:
        assert (tmp_path / "fig6_paper_example" / name).read_bytes()[:4] == b"\x89PNG"


def test_custom_controller_example_recovers_where_the_uncontrolled_walker_falls(tmp_path, capsys):
    """examples/custom_controller.py (2.5 s): the user's capture-point stepper, driving add_walker's
    free ports, takes one recovery step after the slip and walks on; with no controller the same
    walk falls backward behind the sliding foot. A second run refuses to overwrite without --force."""
    example = _load("examples/custom_controller.py")
    assert example.main(["--duration", "2.5", "--out", str(tmp_path)]) == 0
    stepped = json.loads((tmp_path / "capture_point.json").read_text())
    fallen = json.loads((tmp_path / "uncontrolled.json").read_text())
    assert stepped["outcome"] == "recovered" and stepped["summary"]["duration"] == 2.5
    kinds = [e["kind"] for e in stepped["events"]]
    assert kinds.count("recovery_step") == 1 and "fall" not in kinds
    step = stepped["events"][kinds.index("recovery_step")]
    assert step["t"] - stepped["events"][kinds.index("slip_onset")]["t"] <= 1e-3  # at the first sample
    assert stepped["summary"]["heel_strikes"] > fallen["summary"]["heel_strikes"]  # it keeps walking
    assert fallen["outcome"] == "fell" and fallen["summary"]["recovery_steps"] == 0
    assert fallen["events"][-1]["kind"] == "fall" and fallen["events"][-1]["delta"] < 0  # behind the foot
    assert "slip_onset" in [e["kind"] for e in fallen["events"]]
    for name in example.OUTPUTS[2:]:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    before = (tmp_path / "capture_point.json").read_bytes()
    with pytest.raises(SystemExit) as stop:
        example.main(["--duration", "2.5", "--out", str(tmp_path)])
    assert stop.value.code == 2 and "pass --force" in capsys.readouterr().err
    assert (tmp_path / "capture_point.json").read_bytes() == before


WRITERS = sorted(p.relative_to(ROOT).as_posix() for p in [*ROOT.glob("examples/*.py"), *ROOT.glob("diagrams/*.py")]
                 if p.stem != "interactive_meshcat")  # fmt: skip  (it writes nothing: a live Meshcat session)


@pytest.mark.parametrize("relative", WRITERS)
def test_every_script_defaults_to_its_own_folder_and_offers_force(relative, capsys):
    """Each example and diagram script writes into drake_slip_out/<its name> by default and has --force."""
    with pytest.raises(SystemExit) as stop:
        _load(relative).main(["--help"])
    assert stop.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert f"(default drake_slip_out/{Path(relative).stem})" in text and "--force" in text, text


@pytest.mark.parametrize(
    ("relative", "existing", "argv"),
    [("examples/slip_verdict_map.py", "slip_verdict_map.png", ["--short"]),
     ("examples/study_reaction_delay.py", "reaction_delay.png", ["--short"]),
     ("examples/reproduce_figures.py", "fig6_paper_example/phase_plane.png", ["--short"]),
     ("examples/readme_images.py", "forecast_patch_end.png", []),
     ("examples/multibody_standing_sweep.py", "standing_sweep.csv", ["--short"])],
)  # fmt: skip
def test_scripts_refuse_to_overwrite_without_force(relative, existing, argv, tmp_path, capsys):
    """With one of its outputs already there, a script stops at once (exit 2, one error line naming
    --force) and writes nothing: the file is unchanged and nothing else appears."""
    (tmp_path / existing).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / existing).write_bytes(b"mine")
    with pytest.raises(SystemExit) as stop:
        _load(relative).main([*argv, "--out", str(tmp_path)])
    assert stop.value.code == 2 and "pass --force" in capsys.readouterr().err
    assert (tmp_path / existing).read_bytes() == b"mine"
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file()) == [existing]


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_long_examples_show_progress_per_case_on_a_terminal(tmp_path, monkeypatch):
    """On a terminal, the long study shows tqdm's bar: one update per case, up to all of them, on one line."""
    relative, argv, cases = "examples/study_reaction_delay.py", ["--short"], 4
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    seen = []
    real_update = tqdm.tqdm.update

    def update(self, n=1):
        seen.append(n)
        return real_update(self, n)

    monkeypatch.setattr(tqdm.tqdm, "update", update)
    assert _load(relative).main([*argv, "--out", str(tmp_path)]) == 0
    text = terminal.getvalue()
    assert f"{cases}/{cases}" in text and "100%" in text and text.count("\n") == 1 and "\r" in text
    assert seen == [1] * cases
