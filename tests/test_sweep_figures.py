"""The sweep's maps: the title fits the figure, and the README's sweeps show falls, not an all-green map."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402

from drake_slip import sweep, sweep_plots  # noqa: E402
from drake_slip.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def two_models(tmp_path_factory):
    """A small random sweep with both step models and every dimension varied: the longest title."""
    spec = sweep.SweepSpec(samples=6, seed=3, mu=sweep.Span(0.03, 0.2), reaction_delay=sweep.Span(0.0, 0.2),
                           max_step=sweep.Span(0.2, 0.5), speed=sweep.Span(0.9, 1.1), duration=1.0,
                           step_model=("paper", "at-rest"))  # fmt: skip
    result = sweep.run_sweep(spec, tmp_path_factory.mktemp("sweep"), workers=1, figures=False)
    return spec, result.rows


@pytest.mark.parametrize("name", sorted(sweep_plots.COMPARISONS))
@pytest.mark.parametrize("models", [("paper",), ("paper", "at-rest")])
def test_map_title_lies_inside_the_figure(two_models, name, models):
    """Every line of the map's title is drawn inside the figure, for one and for two step-model panels."""
    spec, rows = two_models
    rows = [r for r in rows if r["step_model"] in models]
    fig = sweep_plots.map_figure(rows, rows, name, spec=spec)
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw_without_rendering()
    box = fig._suptitle.get_window_extent(renderer)
    assert 0.0 <= box.x0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height, (box, fig.bbox)
    assert fig._suptitle.get_text().count("\n") >= 2  # wrapped, not one long line


def _readme_sweep(out: str) -> list[str]:
    """The README's `drake-slip sweep --out OUT ...` command, as arguments."""
    readme = (ROOT / "README.md").read_text()
    (line,) = [c for c in re.findall(rf"^drake-slip sweep --out {out} .*$", readme, re.M) if "--scheduler" not in c]
    return shlex.split(line)[1:]


def test_the_readme_grid_sweep_shows_falls_and_recoveries(tmp_path, capsys):
    """The README's grid sweep (run here with the exact engine, whose outcomes are Drake's) has falls
    and recoveries, and the prediction misses some: its map is not all green."""
    argv = _readme_sweep("grid")
    argv[argv.index("--engine") + 1], argv[argv.index("--workers") + 1] = "exact", "1"
    argv[argv.index("--out") + 1] = str(tmp_path)
    assert main(argv) == 0, capsys.readouterr().err
    rows = sweep.load_results(tmp_path / sweep.RESULTS)
    fell = {(r["mu"], round(r["reaction_delay"], 3)) for r in rows if r["outcome"] == "fell"}
    assert fell == {(0.04, 0.15), (0.04, 0.2), (0.08, 0.2)}  # as the README says
    assert len(rows) == 15 and any(r["predicted_one_step"] != (r["outcome"] != "fell") for r in rows)


def test_the_readme_random_sweep_is_not_all_green(tmp_path, capsys):
    """The README's random sweep, at 200 of its 2000 samples, has falls and recoveries."""
    argv = _readme_sweep("study")
    argv[argv.index("--samples") + 1], argv[argv.index("--out") + 1] = "200", str(tmp_path)
    assert main([*argv, "--workers", "1"]) == 0, capsys.readouterr().err
    rows = sweep.load_results(tmp_path / sweep.RESULTS)
    fell = sum(r["outcome"] == "fell" for r in rows) / len(rows)
    assert 0.1 < fell < 0.4  # "about a fifth" at 2000 samples
