"""Sweeps: specs expand to the right cases, rows match single runs, CSVs are deterministic and resumable."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from drake_slip import Mode, analysis, sweep, sweep_plots
from drake_slip.cli import main
from drake_slip.exact import run_exact
from drake_slip.scenarios import SCENARIOS, run_scenario
from drake_slip.sweep import Span, SweepSpec

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
DRAKE_TIME_TOL = 1e-6  # [s]: Drake localizes witnesses to ~1e-9 s plus the 1e-7 integration accuracy
SHORT = 0.8  # [s] after the heel strike on the patch: the slip, the recovery step and a step more
# A small exact-engine study with uneven chunks (the last one short), used by several tests.
SMALL = SweepSpec(
    mu=Span(0.04, 0.24, 6), reaction_delay=(0.0, 0.1), max_step=(0.3, math.inf), duration=SHORT, chunk_size=5
)


def _fork_pool(n: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("fork"))


def _bytes(out: Path) -> bytes:
    return (out / sweep.RESULTS).read_bytes()


def _chunk_mtimes(out: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in sorted((out / sweep.CHUNKS).iterdir())}


def _cli(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


# ---------------------------------------------------------------------------------------------
# Specs and cases


def test_grid_expands_to_the_cartesian_product_in_dimension_order():
    """A grid has one case per combination, the last dimension fastest, the rest at the paper-example's values."""
    spec = SweepSpec(mu=(0.1, 0.2), reaction_delay=Span(0.0, 0.1, 3), step_model=("paper", "at_rest"))
    cases = spec.cases()
    assert spec.n_cases == len(cases) == 12
    assert [c.index for c in cases] == list(range(12))
    assert [(c.mu, c.reaction_delay, c.step_model) for c in cases[:4]] == [
        (0.1, 0.0, "paper"),
        (0.1, 0.0, "at-rest"),
        (0.1, 0.05, "paper"),
        (0.1, 0.05, "at-rest"),
    ]
    assert {(c.mu, c.reaction_delay, c.step_model) for c in cases} == {
        (m, d, s) for m in (0.1, 0.2) for d in (0.0, 0.05, 0.1) for s in ("paper", "at-rest")
    }
    base = SCENARIOS["paper-example"]
    for c in cases:
        assert (c.speed, c.step_length, c.u_max, c.max_step) == (
            base.gait.speed,
            base.gait.step_length,
            base.params.u_max,
            base.policy.max_step_length,
        )


def test_random_sample_is_seeded_uniform_within_ranges_and_independent_per_dimension():
    """N draws, inside each range or among the listed values; the same seed repeats them, another
    seed does not, and changing one dimension's range leaves the other dimensions' draws alone."""
    spec = SweepSpec(samples=400, seed=3, mu=Span(0.05, 0.25), speed=Span(0.8, 1.2), step_model=("paper", "at_rest"))
    cases = spec.cases()
    assert len(cases) == spec.n_cases == 400
    mu = np.array([c.mu for c in cases])
    assert mu.min() >= 0.05 and mu.max() < 0.25
    assert abs(mu.mean() - 0.15) < 0.01  # 5 standard errors of a uniform mean (0.0029)
    assert {c.step_model for c in cases} == {"paper", "at-rest"}  # at_rest is read as at-rest
    assert {c.reaction_delay for c in cases} == {0.0}
    assert spec.cases() == cases
    assert SweepSpec(samples=400, seed=4, mu=Span(0.05, 0.25)).cases() != cases
    wider = dataclasses.replace(spec, speed=Span(0.5, 1.5)).cases()
    assert [c.mu for c in wider] == [c.mu for c in cases]
    assert [c.speed for c in wider] != [c.speed for c in cases]


def test_spec_round_trips_through_spec_json_and_its_hash_tracks_its_content():
    """from_dict(to_dict) is the same spec with the same hash; any change of content changes the hash."""
    for spec in (SMALL, SweepSpec(samples=20, seed=5, mu=Span(0.05, 0.25))):
        data = json.loads(spec.to_json())
        assert data["hash"] == spec.hash and data["cases"] == spec.n_cases
        assert set(data["columns"]) == set(sweep.HEADER)
        again = SweepSpec.from_dict(data["spec"])
        assert again == spec and again.hash == spec.hash
    assert dataclasses.replace(SMALL, duration=1.0).hash != SMALL.hash
    assert dataclasses.replace(SMALL, chunk_size=6).hash != SMALL.hash
    # A grid has no randomness: its seed is not part of its identity.
    assert dataclasses.replace(SMALL, seed=9).hash == SMALL.hash


def test_the_case_at_the_default_values_is_the_paper_example():
    """Every dimension at its default and 4.8 s after the heel strike gives exactly SCENARIOS['paper-example']."""
    spec = SweepSpec(duration=4.8)
    (case,) = spec.cases()
    config = sweep.case_config(spec, case)
    base = SCENARIOS["paper-example"]
    same = dataclasses.replace(config, name=base.name, description=base.description)
    assert same == base


def test_the_patch_lies_under_the_chosen_foothold_for_any_gait():
    """The heel strike onto the patch lands patch_offset past its start, at the nominal time, for other gaits too."""
    spec = SweepSpec(speed=(0.7, 1.3), step_length=(0.45, 0.7), patch_offset=(0.05, 0.3), mu=0.05, duration=0.3)
    for case in spec.cases():
        config = sweep.case_config(spec, case)
        result = run_exact(config)
        strikes = result.events_of("heel_strike")
        assert len(strikes) >= sweep.FOOTHOLD
        strike = strikes[sweep.FOOTHOLD - 1]
        ((x_start, _, mu),) = config.terrain.patches
        assert strike["after"]["x_f"] - x_start == pytest.approx(case.patch_offset, abs=1e-9)
        assert config.terrain.mu_at(strike["after"]["x_f"]) == mu == case.mu
        assert strike["t"] == pytest.approx(sweep.FOOTHOLD * case.step_length / case.speed, abs=1e-6)
        assert all(s["after"]["x_f"] < x_start for s in strikes[: sweep.FOOTHOLD - 1])


@pytest.mark.parametrize(
    ("field", "change"),
    [
        ("mu", {"mu": -0.1}),
        ("mu", {"mu": Span(0.1, 0.2)}),  # a grid range needs a count
        ("patch_offset", {"patch_offset": (0.1, 0.5)}),  # not < patch_length: the heel would miss the patch
        ("patch_offset", {"patch_offset": 0.0}),  # on the patch edge: rounding may land the heel off it
        ("patch_length", {"patch_length": 0.0}),
        ("speed", {"speed": (1.0, 0.0)}),
        ("step_length", {"step_length": 1.3}),  # half a step beyond the leg reach
        ("reaction_delay", {"reaction_delay": Span(-0.1, 0.1, 3)}),
        ("u_max", {"u_max": math.nan}),
        ("max_step", {"max_step": 0.0}),
        ("step_model", {"step_model": ("paper", "sliding")}),
        ("step_model", {"step_model": Span(0.0, 1.0, 2)}),
        ("samples", {"samples": 0}),
        ("samples", {"samples": sweep.MAX_CASES + 1}),  # a sample, not a grid: the message names samples
        ("mu", {"samples": 4, "mu": Span(0.05, 0.2, 3)}),  # a count means nothing in a random sample
        ("seed", {"seed": -1}),
        ("duration", {"duration": 0.0}),
        ("engine", {"engine": "euler"}),
        ("chunk_size", {"chunk_size": 0}),
        ("mu", {"mu": ()}),
        ("speed", {"speed": "fast"}),
    ],
)
def test_bad_specs_raise_value_error_naming_the_field(field, change):
    """A bad value raises ValueError whose message starts with the field's name."""
    with pytest.raises(ValueError, match=rf"^{field}\b"):
        SweepSpec(**change)


# ---------------------------------------------------------------------------------------------
# Rows


def test_rows_report_the_slip_onset_and_the_labelled_prediction(tmp_path):
    """The paper-example case slips forward at the heel strike in the fall-prone region and recovers;
    its prediction is analysis' one_step_recoverable of that state; a grippy patch gives no slip."""
    spec = SweepSpec(mu=(0.10, 0.5), reaction_delay=(0.0, 0.2), max_step=0.3, duration=SHORT)
    rows = sweep.run_sweep(spec, tmp_path, workers=1, figures=False).rows
    slipped = rows[0]
    assert (slipped["mu"], slipped["reaction_delay"]) == (0.10, 0.0)
    assert slipped["outcome"] == "recovered" and slipped["recovery_steps"] >= 1
    assert slipped["slip_mode"] == "slip-forward" and slipped["slip_mu"] == 0.10
    assert slipped["slip_t"] == pytest.approx(slipped["t_patch"], abs=1e-9)
    assert slipped["predicted_region"] == "fall_prone"
    p = dataclasses.replace(SCENARIOS["paper-example"].params)
    for row in rows[:2]:
        expected = analysis.one_step_recoverable(
            row["slip_delta"],
            row["slip_delta_dot"],
            p,
            Mode.SLIP_FORWARD,
            row["mu"],
            delay=row["reaction_delay"],
            max_step=row["max_step"],
            u_r=p.u_max,
            margin=SCENARIOS["paper-example"].policy.step_margin,
        )
        assert row["predicted_one_step"] is expected
    assert rows[0]["predicted_one_step"] and not rows[1]["predicted_one_step"]  # the step grows with the delay
    for grippy in rows[2:]:
        assert grippy["outcome"] == "walking" and grippy["slips"] == 0
        assert grippy["slip_t"] is None and grippy["predicted_region"] is None
        assert grippy["predicted_one_step"] is True  # nothing to recover from


def test_drake_sweep_rows_equal_running_each_case_alone(tmp_path):
    """A tiny sweep with the Drake engine on two processes gives the rows of run_scenario on each case, one by one."""
    spec = SweepSpec(mu=(0.10, 0.16), duration=SHORT, engine="drake", chunk_size=1)
    result = sweep.run_sweep(spec, tmp_path, workers=2, figures=False)
    assert result.computed_chunks == (0, 1)
    alone = [sweep.case_row(spec, c, run_scenario(sweep.case_config(spec, c))) for c in spec.cases()]
    assert result.rows == [{name: row.get(name) for name in sweep.HEADER} for row in alone]
    assert [r["outcome"] for r in result.rows] == ["recovered", "recovered"]
    assert (tmp_path / sweep.RESULTS).read_text() == sweep._csv_lines(alone, header=True)
    # Cross-check: the exact engine tells the same story (event times agree to the integration accuracy).
    exact = sweep.run_sweep(dataclasses.replace(spec, engine="exact"), tmp_path / "exact", workers=1, figures=False)
    for d, e in zip(result.rows, exact.rows, strict=True):
        for key in ("outcome", "steps", "recovery_steps", "slips", "slip_mode", "predicted_region"):
            assert d[key] == e[key], key
        assert d["slip_t"] == pytest.approx(e["slip_t"], abs=DRAKE_TIME_TOL)


def test_case_failures_become_error_rows_not_a_failed_sweep():
    """A case whose engine raises is recorded with outcome 'error' and the message; the others still run."""
    (case,) = SweepSpec().cases()
    row = sweep.case_row(SweepSpec(), case, RuntimeError("event chattering"))
    assert row["outcome"] == "error" and row["termination"] == "RuntimeError: event chattering"
    text = sweep._csv_lines([row])
    assert text.count("\n") == 1 and ",error," in text


# ---------------------------------------------------------------------------------------------
# Determinism, resuming, executors


def test_results_are_byte_identical_for_any_worker_count(tmp_path):
    """The same spec gives the same results.csv bytes in this process, on 1 and on 2 worker processes."""
    spec = SweepSpec(
        samples=23, seed=11, mu=Span(0.03, 0.3), reaction_delay=Span(0.0, 0.2), duration=SHORT, chunk_size=4
    )
    sweep.run_sweep(spec, tmp_path / "serial", workers=1, figures=False)
    with _fork_pool(1) as pool:
        sweep.run_sweep(spec, tmp_path / "one", executor=pool, figures=False)
    with _fork_pool(2) as pool:
        sweep.run_sweep(spec, tmp_path / "two", executor=pool, figures=False)
    sweep.run_sweep(spec, tmp_path / "default", figures=False)  # os.cpu_count() processes
    reference = _bytes(tmp_path / "serial")
    assert reference.count(b"\n") == 24
    for name in ("one", "two", "default"):
        assert _bytes(tmp_path / name) == reference, name


def test_resume_recomputes_only_the_missing_chunk(tmp_path, monkeypatch):
    """After deleting one chunk file, a rerun computes that chunk alone (one call, the other files
    untouched) and writes the same results.csv."""
    first = sweep.run_sweep(SMALL, tmp_path, workers=2, figures=False)
    n_chunks = math.ceil(SMALL.n_cases / SMALL.chunk_size)
    assert first.computed_chunks == tuple(range(n_chunks)) and first.resumed_chunks == ()
    reference, mtimes = _bytes(tmp_path), _chunk_mtimes(tmp_path)
    missing = sweep.chunk_path(tmp_path, SMALL, 2)
    missing.unlink()

    calls = []
    original = sweep.run_chunk

    def counting(spec, cases):
        calls.append([c.index for c in cases])
        return original(spec, cases)

    monkeypatch.setattr(sweep, "run_chunk", counting)
    again = sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
    assert calls == [list(range(10, 15))]
    assert again.computed_chunks == (2,)
    assert again.resumed_chunks == tuple(k for k in range(n_chunks) if k != 2)
    after = _chunk_mtimes(tmp_path)
    assert {k: v for k, v in after.items() if k != missing.name} == {
        k: v for k, v in mtimes.items() if k != missing.name
    }
    assert _bytes(tmp_path) == reference


def _edit_row(path: Path, index: int, column: str, edit) -> None:
    """Rewrite one cell of the row of case `index` in a chunk file, in place, leaving every other byte alone."""
    lines = path.read_text().split("\n")
    (i,) = [i for i, line in enumerate(lines) if line.startswith(f"{index},")]
    cells = next(csv.reader([lines[i]]))
    cells[sweep.HEADER.index(column)] = edit(cells[sweep.HEADER.index(column)])
    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow(cells)
    lines[i] = buf.getvalue()
    path.write_text("\n".join(lines))


def _truncate_last_row(path: Path, last_index: int) -> None:
    """Cut the chunk file in the middle of the row of its last case (what a copy cut short leaves)."""
    text = path.read_text()
    start = text.index(f"\n{last_index},") + 1
    path.write_text(text[: (start + text.index("\n", start)) // 2])


def _swap(a: Path, b: Path) -> None:
    tmp = a.with_suffix(".swap")
    a.rename(tmp)
    b.rename(a)
    tmp.rename(b)


@pytest.mark.parametrize(
    ("damage", "rejected"),
    [
        ("truncated", (2,)),
        ("nan", (2,)),
        ("flipped_outcome", (2,)),
        ("swapped", (1, 2)),
        ("foreign", (2,)),
    ],
)
def test_resume_recomputes_damaged_chunks_and_writes_the_clean_bytes(tmp_path, damage, rejected):
    """A chunk cut mid-line, edited (a field set to nan, an outcome flipped), swapped with another or
    taken from another sweep fails its integrity check on resume: it is recomputed, the summary says
    so, and results.csv is byte for byte a clean run's."""
    clean = sweep.run_sweep(SMALL, tmp_path / "clean", workers=1, figures=False)
    out = tmp_path / "damaged"
    sweep.run_sweep(SMALL, out, workers=1, figures=False)
    chunk = sweep.chunk_path(out, SMALL, 2)  # cases 10-14
    if damage == "truncated":
        _truncate_last_row(chunk, 14)
    elif damage == "nan":
        _edit_row(chunk, 12, "distance_walked", lambda _: "nan")
    elif damage == "flipped_outcome":
        _edit_row(chunk, 12, "outcome", lambda old: "recovered" if old == "fell" else "fell")
    elif damage == "swapped":
        _swap(sweep.chunk_path(out, SMALL, 1), chunk)
    else:  # the same chunk of a sweep of another spec, under this sweep's name
        other = dataclasses.replace(SMALL, duration=0.6)
        sweep.run_sweep(other, tmp_path / "other", workers=1, figures=False)
        chunk.write_bytes(sweep.chunk_path(tmp_path / "other", other, 2).read_bytes())
    again = sweep.run_sweep(SMALL, out, workers=1, figures=False)
    assert tuple(k for k, _ in again.rejected_chunks) == rejected
    assert again.computed_chunks == rejected
    assert again.resumed_chunks == tuple(k for k in range(5) if k not in rejected)
    summary = sweep.format_summary(again)
    assert f"recomputed {len(rejected)} damaged chunk" in summary
    assert all(f"chunk {k} (" in summary for k in rejected)
    assert again.rows == clean.rows
    assert _bytes(out) == _bytes(tmp_path / "clean")
    assert sweep.run_sweep(SMALL, out, workers=1, figures=False).rejected_chunks == ()  # repaired for good


def test_a_chunk_file_without_its_checksum_line_is_not_finished(tmp_path):
    """Every row of a chunk intact but its last line (the checksum, written last) missing: recomputed."""
    sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
    chunk = sweep.chunk_path(tmp_path, SMALL, 4)
    lines = chunk.read_text().splitlines(keepends=True)
    assert lines[-1].startswith("#")
    chunk.write_text("".join(lines[:-1]))
    again = sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
    assert again.rejected_chunks == ((4, "no checksum line: cut short?"),)


def test_a_chunk_with_a_valid_checksum_must_still_hold_its_cases(tmp_path):
    """A chunk file whose checksum line is right for its bytes is still refused when it lacks a row,
    a field, or holds another case's index or inputs."""
    sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
    path, cases = sweep.chunk_path(tmp_path, SMALL, 2), SMALL.cases()[10:15]
    body = path.read_text().split("\n", 1)[1].rsplit("#end", 1)[0]
    rows = body.splitlines(keepends=True)
    assert len(rows) == 5
    assert sweep._verified_body(path, SMALL, 2, cases) == (body, None)
    short_row = rows[1].rsplit(",", 1)[0] + "\n"
    other_mu = rows[1].replace(f",{cases[1].mu!r},", ",0.5,", 1)
    for edited, why in [
        (rows[:4], "4 rows, expected 5"),
        ([rows[0], short_row, *rows[2:]], f"a row of {len(sweep.HEADER) - 1} fields, expected {len(sweep.HEADER)}"),
        ([rows[0], "99" + rows[1][2:], *rows[2:]], "case 11: case = '99', expected '11'"),
        ([rows[0], other_mu, *rows[2:]], f"case 11: mu = '0.5', expected '{cases[1].mu!r}'"),
    ]:
        path.write_text(sweep._chunk_text(SMALL, 2, "".join(edited)))
        assert sweep._verified_body(path, SMALL, 2, cases) == (None, why)


def test_a_sweep_resumed_after_the_code_changed_recomputes_every_chunk(tmp_path, monkeypatch):
    """Chunk files carry the code fingerprint: rerun with other code (a changed fingerprint), no
    finished chunk is reused, and spec.json records the fingerprint."""
    first = sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
    n_chunks = len(first.computed_chunks)
    assert json.loads((tmp_path / sweep.SPEC).read_text())["code"] == sweep.code_fingerprint()
    assert sweep.code_fingerprint() in sweep.chunk_path(tmp_path, SMALL, 0).name
    monkeypatch.setattr(sweep, "code_fingerprint", lambda: "0123456789ab")
    again = sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
    assert again.computed_chunks == tuple(range(n_chunks)) and again.resumed_chunks == ()
    assert again.rows == first.rows  # (the code did not really change)
    assert json.loads((tmp_path / sweep.SPEC).read_text())["code"] == "0123456789ab"


def test_code_fingerprint_follows_the_source(tmp_path):
    """The fingerprint of a copy of the package is the installed one's; editing a byte of any
    module, adding a module or another Drake version changes it."""
    import shutil

    package = Path(sweep.__file__).resolve().parent
    copy = tmp_path / "drake_slip"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    import importlib.metadata

    drake = importlib.metadata.version("drake")
    assert sweep.source_fingerprint(copy, drake) == sweep.code_fingerprint()
    assert sweep.source_fingerprint(copy, "1.0.0") != sweep.code_fingerprint()
    target = copy / "systems" / "plant.py"
    target.write_bytes(target.read_bytes().replace(b"1e-3", b"2e-3", 1))
    edited = sweep.source_fingerprint(copy, drake)
    assert edited != sweep.code_fingerprint()
    (copy / "extra.py").write_text("")
    assert sweep.source_fingerprint(copy, drake) != edited


def test_an_interrupted_sweep_keeps_its_finished_chunks_and_resumes(tmp_path, monkeypatch):
    """Ctrl-C after two chunks leaves those two chunk files and no results.csv; the rerun computes
    only the rest and gives the bytes of an uninterrupted run."""
    sweep.run_sweep(SMALL, tmp_path / "whole", workers=1, figures=False)
    original, calls = sweep.run_chunk, []

    def interrupted(spec, cases):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(cases[0].index)
        return original(spec, cases)

    monkeypatch.setattr(sweep, "run_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(SMALL, tmp_path / "cut", workers=1, figures=False)
    assert len(list((tmp_path / "cut" / sweep.CHUNKS).iterdir())) == 2
    assert not (tmp_path / "cut" / sweep.RESULTS).exists()
    monkeypatch.setattr(sweep, "run_chunk", original)
    resumed = sweep.run_sweep(SMALL, tmp_path / "cut", workers=2, figures=False)
    assert resumed.resumed_chunks == (0, 1)
    assert _bytes(tmp_path / "cut") == _bytes(tmp_path / "whole")


def test_dask_local_cluster_gives_the_identical_csv(tmp_path, capsys):
    """A Dask LocalCluster (2 worker processes, bound to 127.0.0.1) writes the bytes of a local run,
    through the API and through `drake-slip sweep --scheduler ADDRESS`."""
    from distributed import Client, LocalCluster

    sweep.run_sweep(SMALL, tmp_path / "local", workers=1, figures=False)
    cli_spec = SweepSpec(mu=(0.05, 0.1), reaction_delay=(0.0, 0.1), duration=0.5, chunk_size=1)
    sweep.run_sweep(cli_spec, tmp_path / "cli-local", workers=1, figures=False)
    with (
        LocalCluster(
            processes=True, n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        assert all(address.startswith("tcp://127.0.0.1:") for address in client.nthreads())
        result = sweep.run_sweep(SMALL, tmp_path / "dask", executor=client.get_executor(), figures=False)
        argv = ["sweep", "--out", str(tmp_path / "cli-dask"), "--mu", "0.05,0.1", "--delay", "0,0.1"]
        argv += ["--duration", "0.5", "--chunk-size", "1", "--scheduler", cluster.scheduler_address]
        status, stdout, err = _cli(capsys, argv)
    assert len(result.computed_chunks) == math.ceil(SMALL.n_cases / SMALL.chunk_size)
    assert _bytes(tmp_path / "dask") == _bytes(tmp_path / "local")
    assert status == 0, err
    assert "4 cases (4 computed" in stdout
    assert _bytes(tmp_path / "cli-dask") == _bytes(tmp_path / "cli-local")


def test_losing_the_dask_scheduler_mid_run_is_one_line_and_exit_2(tmp_path):
    """`drake-slip sweep --scheduler ADDRESS` whose scheduler closes mid-run prints one line naming
    the scheduler and the resume, exits 2, and keeps its finished chunks intact."""
    import dask
    from distributed import LocalCluster

    out = tmp_path / "lost"
    argv = ["sweep", "--out", str(out), "--samples", "3000", "--mu", "0.03:0.3", "--chunk-size", "5"]
    with (
        dask.config.set({"distributed.comm.timeouts.connect": "2s"}),  # the cluster's own close, scheduler gone
        LocalCluster(
            processes=True, n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
        ) as cluster,
    ):
        address = cluster.scheduler_address
        sweeping = subprocess.Popen(
            [sys.executable, "-m", "drake_slip.cli", *argv, "--scheduler", address],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert _wait_for(lambda: any((out / sweep.CHUNKS).glob("*.csv")) or sweeping.poll() is not None, 60)
            assert sweeping.poll() is None, "the sweep ended before its scheduler could be lost"
            cluster.sync(cluster.scheduler.close)
            stdout, err = sweeping.communicate(timeout=30)
        finally:
            sweeping.kill()
    assert sweeping.returncode == 2 and stdout == "", (sweeping.returncode, err)
    assert err.count("\n") == 1 and err.startswith("drake-slip: error: "), err
    assert address in err and "rerun the same command to resume" in err, err
    spec = SweepSpec(samples=3000, mu=Span(0.03, 0.3), chunk_size=5)
    finished = sorted((out / sweep.CHUNKS).glob("*.csv"))
    assert 0 < len(finished) < 600
    for path in finished:
        k = int(path.stem.rsplit("-", 1)[1])
        assert sweep._verified_body(path, spec, k, spec.cases()[5 * k : 5 * k + 5])[1] is None


def _worker_dies(spec, cases):
    """A run_chunk whose worker process dies (as if killed by the OOM killer); picklable by reference."""
    os._exit(1)


def test_a_local_worker_that_dies_stops_the_sweep_with_executor_lost(tmp_path, monkeypatch):
    """A worker process dying mid-chunk raises sweep.ExecutorLost naming the broken pool (the CLI's
    one line), not a BrokenProcessPool traceback; no results.csv is written."""
    monkeypatch.setattr(sweep, "run_chunk", _worker_dies)
    with pytest.raises(sweep.ExecutorLost, match="BrokenProcessPool.*rerun to resume"):
        sweep.run_sweep(SMALL, tmp_path, workers=2, figures=False)
    assert not (tmp_path / sweep.RESULTS).exists() and not (tmp_path / sweep.LOCK).exists()


def _pretend_other_code() -> None:
    """Pool initializer: this worker's drake_slip (or Drake) differs from the parent's."""
    sweep.code_fingerprint = lambda: "0123456789ab"


def test_rows_from_workers_running_other_code_are_refused(tmp_path):
    """An executor whose workers run another drake_slip or Drake (another code fingerprint, as on a
    cluster installed apart) stops the sweep with SweepError before any of their rows is written."""
    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"), initializer=_pretend_other_code)
    with pool, pytest.raises(sweep.SweepError, match="0123456789ab.*same drake_slip and Drake"):
        sweep.run_sweep(SMALL, tmp_path, executor=pool, figures=False)
    assert list((tmp_path / sweep.CHUNKS).iterdir()) == []


def test_a_finished_sweep_of_another_spec_is_never_overwritten_without_force(tmp_path):
    """Rerunning the same spec is fine; another spec into the same folder raises FileExistsError
    unless force, which replaces results.csv and spec.json."""
    sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
    sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
    other = dataclasses.replace(SMALL, mu=(0.1,))
    with pytest.raises(FileExistsError, match="different sweep.*--force"):
        sweep.run_sweep(other, tmp_path, workers=1, figures=False)
    assert json.loads((tmp_path / sweep.SPEC).read_text())["hash"] == SMALL.hash
    sweep.run_sweep(other, tmp_path, workers=1, figures=False, force=True)
    assert json.loads((tmp_path / sweep.SPEC).read_text())["hash"] == other.hash
    assert len(sweep.load_results(tmp_path / sweep.RESULTS)) == other.n_cases


def test_a_second_sweep_into_a_busy_folder_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    """While a sweep runs in OUT, a sweep of another spec (CLI) or of the same one (API) into OUT is
    refused (one line, exit 2) and writes nothing; the first finishes with its own rows and leaves
    no lock file; a lock file left by a dead process does not block."""
    original, started, release = sweep.run_chunk, threading.Event(), threading.Event()

    def held_up(spec, cases):
        if threading.current_thread() is first:
            started.set()
            release.wait(30)
        return original(spec, cases)

    monkeypatch.setattr(sweep, "run_chunk", held_up)
    done = {}
    first = threading.Thread(target=lambda: done.update(result=sweep.run_sweep(SMALL, tmp_path, workers=1)))
    first.start()
    try:
        assert started.wait(30)
        before = sorted(p.name for p in tmp_path.rglob("*"))
        argv = ["sweep", "--out", str(tmp_path), "--mu", "0.1", "--duration", "0.5", "--workers", "1"]
        status, stdout, err = _cli(capsys, argv)
        with pytest.raises(sweep.SweepError, match="in use by another sweep"):
            sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
        after = sorted(p.name for p in tmp_path.rglob("*"))
    finally:
        release.set()
        first.join(60)
    assert status == 2 and stdout == "", (status, err)
    assert err.startswith("drake-slip: error: ") and err.count("\n") == 1 and "in use by another sweep" in err, err
    assert after == before
    assert json.loads((tmp_path / sweep.SPEC).read_text())["hash"] == SMALL.hash
    assert sweep.load_results(tmp_path / sweep.RESULTS) == done["result"].rows
    assert len(done["result"].rows) == SMALL.n_cases
    assert not (tmp_path / sweep.LOCK).exists()
    (tmp_path / sweep.LOCK).write_text("999999999\n")  # no process holds it
    assert sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False).resumed_chunks == (0, 1, 2, 3, 4)


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie (a killed orphan may wait for a reaper that never comes)."""
    try:
        os.kill(pid, 0)
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (ProcessLookupError, FileNotFoundError):
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def _children(pid: int) -> list[int]:
    """The pids whose parent is `pid` (from /proc/*/stat)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _wait_for(condition, timeout: float, step: float = 0.02) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(step)
    return True


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_workers_die_with_a_killed_sweep_and_the_rerun_resumes(tmp_path):
    """SIGKILL of `drake-slip sweep --workers 2` mid-run leaves no worker alive (within 5 s), and
    the lock of the dead sweep does not stop the rerun, which resumes from the finished chunks."""
    out = tmp_path / "killed"
    spec = SweepSpec(samples=400, seed=1, mu=Span(0.03, 0.3), duration=1.0, chunk_size=10)
    argv = ["sweep", "--out", str(out), "--samples", "400", "--seed", "1", "--mu", "0.03:0.3", "--duration", "1"]
    argv += ["--chunk-size", "10", "--workers", "2"]
    parent = subprocess.Popen([sys.executable, "-m", "drake_slip.cli", *argv], stdout=subprocess.DEVNULL)
    workers = []
    try:
        assert _wait_for(lambda: any((out / sweep.CHUNKS).glob("*.csv")) or parent.poll() is not None, 60)
        workers = _children(parent.pid)
        assert parent.poll() is None and len(workers) == 2, "the sweep ended before it could be killed"
        parent.kill()
        parent.wait(10)
        survived = not _wait_for(lambda: not any(_alive(w) for w in workers), 5)
        assert not survived, [w for w in workers if _alive(w)]
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        for w in workers:
            if _alive(w):
                os.kill(w, signal.SIGKILL)
    again = sweep.run_sweep(spec, out, workers=2, figures=False)
    assert again.resumed_chunks and again.rejected_chunks == ()
    assert len(again.rows) == 400


_ORPHAN = """
import os, time
from drake_slip import sweep
sweep._PR_SET_PDEATHSIG = -1  # prctl refuses it, as where there is no prctl: the polling thread takes over
if os.fork() == 0:
    sweep.die_with(os.getppid(), poll=0.05)
    print(os.getpid(), flush=True)  # armed
    time.sleep(60)
    os._exit(0)
time.sleep(60)
"""


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_without_prctl_a_worker_still_dies_with_its_parent():
    """Where the parent-death signal cannot be armed, the thread polling os.getppid() ends the
    child within a few polls of its parent's SIGKILL."""
    parent = subprocess.Popen([sys.executable, "-c", _ORPHAN], stdout=subprocess.PIPE, text=True)
    child = None
    try:
        child = int(parent.stdout.readline())
        assert _alive(child)
        parent.kill()
        parent.wait(10)
        assert _wait_for(lambda: not _alive(child), 5)
    finally:
        parent.kill()
        parent.wait()
        if child is not None and _alive(child):
            os.kill(child, signal.SIGKILL)


def test_a_finished_sweep_of_an_older_format_is_named_as_such(tmp_path):
    """results.csv of an older results format is not overwritten without force, and the message says why."""
    sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
    data = json.loads((tmp_path / sweep.SPEC).read_text())
    data["spec"]["format"] = sweep.FORMAT - 1
    (tmp_path / sweep.SPEC).write_text(json.dumps(data))
    with pytest.raises(FileExistsError, match=rf"another drake-slip version \(results format {sweep.FORMAT - 1}, "):
        sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False)
    assert sweep.run_sweep(SMALL, tmp_path, workers=1, figures=False, force=True).resumed_chunks == (0, 1, 2, 3, 4)


# ---------------------------------------------------------------------------------------------
# Map, progress, CLI


def test_map_cells_average_outcomes_and_predictions_over_the_other_dimensions():
    """Each (mu, delay) cell holds the fraction of its rows that did not fall and that were predicted recoverable."""

    def row(mu, delay, outcome, predicted):
        return {"mu": mu, "reaction_delay": delay, "outcome": outcome, "predicted_one_step": predicted}

    rows = [
        row(0.1, 0.0, "recovered", True),
        row(0.1, 0.0, "fell", True),
        row(0.1, 0.1, "fell", False),
        row(0.2, 0.0, "walking", True),
        row(0.2, 0.1, "recovered", False),
        row(0.2, 0.1, "error", None),  # not counted
    ]
    d = sweep_plots.map_data(rows)
    np.testing.assert_array_equal(d.x_centers, [0.1, 0.2])
    np.testing.assert_array_equal(d.y_centers, [0.0, 0.1])
    np.testing.assert_array_equal(d.count, [[2, 1], [1, 1]])
    np.testing.assert_array_equal(d.rate, [[0.5, 1.0], [0.0, 1.0]])
    np.testing.assert_array_equal(d.predicted, [[1.0, 1.0], [0.0, 0.0]])
    assert d.binned == (False, False)


def test_first_step_map_compares_the_observed_step_with_the_forecast():
    def row(mu, observed, predicted):
        return {"mu": mu, "reaction_delay": 0.1, "outcome": "recovered", "one_step_observed": observed,
                "predicted_first_step": predicted, "predicted_one_step": False}  # fmt: skip

    rows = [row(0.1, True, True), row(0.1, False, True), row(0.2, False, False)]
    d = sweep_plots.map_data(rows, comparison="first_step")
    np.testing.assert_array_equal(d.rate, [[0.5, 0.0]])
    np.testing.assert_array_equal(d.predicted, [[1.0, 0.0]])
    np.testing.assert_array_equal(sweep_plots.map_data(rows).rate, [[1.0, 1.0]])  # recovery: none fell


def test_map_png_is_written_with_the_prediction_on_top(tmp_path):
    """run_sweep writes recovery_map.png and first_step_map.png (PNGs); a map has one dot per cell
    and the predicted 50 % line."""
    spec = SweepSpec(mu=Span(0.03, 0.15, 5), reaction_delay=(0.0, 0.1, 0.2), max_step=0.35, duration=SHORT)
    result = sweep.run_sweep(spec, tmp_path, workers=1)
    for name in (sweep_plots.MAP_FIGURE, sweep_plots.FIRST_STEP_FIGURE):
        path = tmp_path / name
        assert path in result.files and path.read_bytes().startswith(PNG_MAGIC)
    from matplotlib.figure import Figure

    artists = sweep_plots.plot_recovery_map(result.rows, Figure().add_subplot())
    assert len(artists.dots.get_offsets()) == 15
    assert artists.contour is not None
    np.testing.assert_array_equal(artists.data.count, np.ones((3, 5)))


def test_progress_bar_is_one_updating_line_on_a_tty_and_silent_otherwise():
    """tqdm's bar: on a TTY updates rewrite one line (carriage returns, one newline at close), from the
    resumed count to the total; elsewhere (a log file, a test's captured stderr) nothing at all."""
    import io

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty, log = Tty(), io.StringIO()
    for stream in (tty, log):
        bar = sweep.ProgressBar(stream)
        for done in (10, 20, 40):
            bar(done, 40)
        bar.close()
    assert log.getvalue() == ""
    text = tty.getvalue()
    assert text.startswith("\r") and text.count("\n") == 1 and text.endswith("\n")
    assert "10/40" in text.split("\r")[1] and "40/40" in text.split("\r")[-1] and "100%" in text


def test_cli_writes_results_spec_and_map_and_prints_a_summary(tmp_path, capsys):
    """drake-slip sweep writes results.csv (one row per case), spec.json and the map, and prints the summary."""
    out = tmp_path / "study"
    argv = ["sweep", "--out", str(out), "--mu", "0.05:0.2:4", "--delay", "0,0.1", "--max-step", "0.3,inf"]
    status, stdout, err = _cli(capsys, [*argv, "--duration", str(SHORT), "--workers", "2"])
    assert status == 0, err
    rows = sweep.load_results(out / sweep.RESULTS)
    assert len(rows) == 16
    spec = json.loads((out / sweep.SPEC).read_text())
    assert spec["spec"]["dimensions"]["max_step"] == [0.3, "inf"] and spec["cases"] == 16
    assert (out / sweep_plots.MAP_FIGURE).read_bytes().startswith(PNG_MAGIC)
    for words in ("16 cases", "recovery rate", "forecast from the slip onset", "agree", "cases/s", "results.csv"):
        assert words in stdout
    status, stdout, _ = _cli(capsys, [*argv, "--duration", str(SHORT), "--workers", "1"])
    assert status == 0 and "0 computed, 16 resumed" in stdout


def test_cli_random_sample_needs_a_seed_only_with_samples(tmp_path, capsys):
    """--samples N --seed S draws N cases; the same command twice gives the same CSV."""
    argv = ["sweep", "--samples", "12", "--seed", "4", "--mu", "0.03:0.3", "--delay", "0:0.2", "--duration", "0.5"]
    for name in ("a", "b"):
        status, _, err = _cli(capsys, [*argv, "--out", str(tmp_path / name), "--workers", "1"])
        assert status == 0, err
    assert _bytes(tmp_path / "a") == _bytes(tmp_path / "b")
    assert len(sweep.load_results(tmp_path / "a" / sweep.RESULTS)) == 12


@pytest.mark.parametrize(
    "argv",
    [
        ["--mu", "-0.1"],
        ["--mu", "0.1:0.2"],  # a grid range needs a count
        ["--mu", "a,b"],
        ["--delay", "0:0.1:x"],
        ["--speed", "0"],
        ["--step-model", "paper,skate"],
        ["--patch-offset", "0.5"],
        ["--samples", "0"],
        ["--samples", "4", "--mu", "0.05:0.2:3"],  # a grid count in a random sample
        ["--seed", "1"],  # without --samples
        ["--grid", "--samples", "5"],
        ["--workers", "0"],
        ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
        ["--engine", "rk4"],
        ["--duration", "nan"],
        ["--chunk-size", "0"],
        ["--frobnicate"],
    ],
)
def test_cli_refuses_bad_input_in_one_line(tmp_path, capsys, argv):
    """Every bad value prints one line `drake-slip: error: ...`, exits 2 and writes nothing."""
    out = tmp_path / "never"
    status, stdout, err = _cli(capsys, ["sweep", "--out", str(out), *argv])
    assert status == 2
    assert stdout == ""
    assert err.startswith("drake-slip: error: ") and err.count("\n") == 1, err
    assert not out.exists()


def test_cli_names_what_is_wrong_with_a_random_sample(tmp_path, capsys):
    """A grid count in a random sample is refused as such; too many samples are reported as samples, not a grid."""
    argv = ["sweep", "--out", str(tmp_path / "never"), "--samples", "4", "--mu", "0.05:0.2:3"]
    status, _, err = _cli(capsys, argv)
    assert status == 2 and "mu:" in err and "count" in err and "random sample" in err, err
    status, _, err = _cli(capsys, ["sweep", "--out", str(tmp_path / "never"), "--samples", str(10**8)])
    assert status == 2 and "samples must be" in err and "grid" not in err, err


def test_cli_refuses_to_overwrite_a_different_sweep_without_force(tmp_path, capsys):
    """A second, different sweep into the same --out fails in one line; --force replaces it."""
    base = ["sweep", "--out", str(tmp_path), "--duration", "0.5", "--workers", "1"]
    assert _cli(capsys, [*base, "--mu", "0.1,0.2"])[0] == 0
    status, _, err = _cli(capsys, [*base, "--mu", "0.1"])
    assert status == 2 and "--force" in err and err.count("\n") == 1
    status, _, err = _cli(capsys, [*base, "--mu", "0.1", "--force"])
    assert status == 0, err
    assert len(sweep.load_results(tmp_path / sweep.RESULTS)) == 1


def test_bench_sweep_prints_its_table():
    """benchmarks/bench_sweep.py with a tiny --cases exits 0 and prints every row, PASS/MISS on the targets."""
    script = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_sweep.py"
    done = subprocess.run(
        [sys.executable, str(script), "--cases", "24", "--repeats", "1", "--chunk-size", "6"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert any(line.startswith("benchmark (median)") for line in lines), done.stdout
    for name in ("throughput, serial", "throughput, 2 processes", "speed-up", "parallel efficiency", "projected time"):
        (row,) = [line for line in lines if line.startswith(name)]
        if name in ("parallel efficiency", "projected time"):
            assert row.split()[-1] in ("PASS", "MISS"), row


def test_predictions_agree_with_the_simulation_and_every_miss_is_explained(tmp_path):
    """Over a random sample with short patches (feet slide off them) and both step models, the
    forecast of the first recovery step agrees with the simulated step in every case, at the same
    tick; the paper's closed form misses more, each miss under a MISS_REASONS key other than
    'other', and the reasons are the row's own facts."""
    spec = sweep.SweepSpec(
        samples=400, seed=5, mu=sweep.Span(0.03, 0.3), reaction_delay=sweep.Span(0.0, 0.2),
        max_step=sweep.Span(0.15, 0.5), step_model=("paper", "at_rest"), patch_length=sweep.Span(0.22, 0.6),
        duration=1.5,
    )  # fmt: skip
    result = sweep.run_sweep(spec, tmp_path, workers=1, figures=False)
    rows = [r for r in result.rows if r["outcome"] != "error"]
    assert sum(not r["predicted_first_step"] for r in rows) > 10  # the sample does reach the step limit
    assert sum(bool(r["slip_ended_first"]) for r in rows) >= 3  # and slips that end before the step
    summary = result.summary()
    assert summary["first_step_agreement"] == 1.0 and summary["first_step_disagreements"] == 0
    assert summary["first_step_time_agreement"] == 1.0
    assert summary["agreement"] < 1.0  # the closed form that assumes the slip persists does miss
    assert summary["misses"]["other"] == 0 and summary["misses"]["forecast"] == 0
    assert summary["misses"]["hybrid"] > 10  # where the forecast is right and the paper's closed form is not
    assert sum(summary["misses"].values()) == sum(r["predicted_one_step"] != (r["outcome"] != "fell") for r in rows)
    for r in rows:
        reason = r["one_step_miss"]
        if reason == "hybrid":
            assert r["predicted_first_step"] != r["predicted_one_step"] == (r["outcome"] == "fell")
        elif reason == "more_steps":
            assert r["recovery_steps"] > 1
        elif reason == "short_step_recovered":
            assert r["first_step_clipped"] and r["recovery_steps"] == 1 and r["outcome"] != "fell"
        else:
            assert reason in (None, "fell_later"), r


def test_summary_counts_first_step_misses_near_the_step_limit():
    """A forecast miss whose forecast step is within BOUNDARY_BAND of max_step is a boundary case;
    step times are compared only where both the forecast and the simulation stepped."""

    def row(predicted, observed, length, t_forecast, t_step, miss=None):
        return {"outcome": "recovered", "policy": "paper", "slips": 1, "predicted_first_step": predicted,
                "one_step_observed": observed,
                "forecast_step_length": length, "max_step": 0.4, "forecast_step_t": t_forecast,
                "first_step_t": t_step, "predicted_one_step": True, "one_step_miss": miss}  # fmt: skip

    rows = [
        row(True, False, 0.4 - 1e-8, 1.2, 1.2),  # a miss at the boundary
        row(False, True, 0.45, 1.3, 1.3),  # a miss well past it
        row(True, True, 0.3, 1.4, 1.401),  # agrees, but a tick apart
        row(True, True, None, None, None),  # no step either way
    ]
    result = sweep.SweepResult(SweepSpec(), Path("."), rows, (), (), (), 1.0)
    s = result.summary()
    assert s["first_step_disagreements"] == 2 and s["first_step_near_boundary"] == 1
    assert s["first_step_agreement"] == 0.5
    assert s["first_step_time_agreement"] == pytest.approx(2 / 3)
    assert s["misses"] == dict.fromkeys(sweep.MISS_REASONS, 0)
