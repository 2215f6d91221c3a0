"""Stage two's cross-check: walking slips in the LIPM and on the biped, and how well each LIPM verdict
predicts the biped's outcome.

A case is a `sweep.SweepSpec` case: the paper-example walk with the case's patch friction, reaction
delay, step model, ... (`sweep.case_config`), under the paper's or the hybrid policy. Per case:

- **closed form**: the paper's verdict at the LIPM's first slip onset, `analysis.one_step_recoverable`
  with the case's reaction delay and step limit (the sweep's ``predicted_one_step``, `sweep.case_row`);
- **LIPM simulation**: the exact engine's outcome (`exact.run_exact`), whose recovery step lands at the
  sample it is commanded;
- **oracle**: `oracle.recoverability` at the LIPM's first slip onset (``recoverable``: the ankle alone or
  one admissible step recovers; ``recoverable_2`` with two);
- **LIPM, swing-delayed**: the exact engine again with the reaction delay lengthened by the biped's
  swing time (command to touchdown of its first recovery step, or to its planned touchdown if the
  biped fell during the swing), the LIPM's account of a step that takes as long as the biped's;
- **LIPM, same start**: the exact engine from the biped's own state just after its heel strike onto
  the patch (the biped walks 0.2 % slower and reaches the patch 2 ms late, `biped_builder`): the
  LIPM's verdict and slide for the very state the biped slips from;
- **biped**: `biped_builder.run_biped`'s outcome (its steps a swing foot set down, its slips Drake's).

A verdict *agrees* when it says "recovers" exactly where the biped does not fall. The slides are
compared as in stage one (`crosscheck`): the first slide's onset time and distance; a slide ends at
its slip end, or is cut by a step, a fall or the end of the run (`walking_slides`), and the
distances are compared like for like only when both first slides end by a slip end.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os
import signal
from pathlib import Path
from typing import NamedTuple

import numpy as np

from drake_slip import sweep
from drake_slip.exact import run_exact
from drake_slip.labels import Mode
from drake_slip.multibody.biped_builder import run_biped
from drake_slip.multibody.swing import RECOVERY
from drake_slip.oracle import recoverability
from drake_slip.outputs import atomic_write_text, check_writable
from drake_slip.policy import STRATEGIES

STEP_KINDS = ("heel_strike", "recovery_step")
CROSSCHECK_CSV = "walking_sweep.csv"  # the table run_walking_sweep writes
# The table's columns (a row holds more: the LIPM's sweep row and the biped's result).
COLUMNS = (
    "case", *sweep.DIMENSIONS, "policy", "closed_form_recovers", "outcome_lipm",
    "oracle_recoverable", "oracle_recoverable_2", "outcome_lipm_delayed", "outcome_lipm_same_start", "outcome_biped",
    "agree_closed_form", "agree_lipm", "agree_oracle", "agree_lipm_delayed", "agree_lipm_same_start", "swing_time",
    "recovery_steps_lipm", "recovery_steps_biped", "slip_t_lipm", "slip_t_biped", "onset_difference",
    "first_slide_lipm", "first_slide_biped", "first_slide_end_lipm", "first_slide_end_biped", "slide_difference",
    "first_slide_lipm_same_start", "slide_difference_same_start", "termination_biped",
)  # fmt: skip
# (summary key, the LIPM verdict it counts) of summarize_walking, in the order they are printed.
VERDICTS = (
    ("agree_closed_form", "closed form (at the LIPM's onset)"),
    ("agree_lipm", "LIPM simulation"),
    ("agree_oracle", "oracle (at the LIPM's onset)"),
    ("agree_lipm_delayed", "LIPM simulation, swing-delayed"),
    ("agree_lipm_same_start", "LIPM from the biped's patch state"),
)


class Slide(NamedTuple):
    """One slide of a result's stance foot: [t_start, t_end] [s] in `mode`, the distance [m] the foot
    slid, and how it ended: "slip_end", a step ("heel_strike", "recovery_step"), "fall" or "end"."""

    t_start: float
    t_end: float
    mode: Mode
    distance: float
    ended_by: str


def walking_slides(result) -> list[Slide]:
    """The slides of a walking SimulationResult (LIPM or biped), from its events: a step ends the
    stance foot's slide, and starts one if the new foot lands sliding."""
    out, start = [], None  # start: (t, mode, x_f)
    modes = result.logs["contact_mode"][1][0]
    if modes.size and Mode(int(modes[0])) is not Mode.STICK:
        t0, x0 = result.logs["state"][0][0], result.logs["state"][1][2, 0]
        start = (float(t0), Mode(int(modes[0])), float(x0))
    for e in result.events:
        kind, t, x_f, after = e["kind"], e["t"], e["x_f"], Mode.parse(e["after"]["mode"])
        if kind == "slip_onset":
            start = (t, after, x_f)
            continue
        if start is not None and kind in ("slip_end", "fall", *STEP_KINDS):
            out.append(Slide(start[0], t, start[1], x_f - start[2], kind))
            start = None
        if kind in ("slip_end", *STEP_KINDS) and after is not Mode.STICK:
            start = (t, after, e["after"]["x_f"])
    if start is not None:
        t_end = float(result.summary["duration"])
        times, states = result.logs["state"]
        out.append(Slide(start[0], t_end, start[1], float(np.interp(t_end, times, states[2])) - start[2], "end"))
    return out


def swing_time(result) -> float:
    """[s] from the first recovery step's command (the swing plan turning RECOVERY, logged a control
    period later) to its touchdown in a biped result, or to its planned touchdown if the run ended
    first (a fall during the swing); NaN if no step was commanded."""
    t, plan = result.logs["swing_plan"]
    commanded = np.nonzero(plan[0] == RECOVERY)[0]
    if not commanded.size:
        return math.nan
    t_command = t[commanded[0]] - result.config.control_period
    steps = [e["t"] for e in result.events_of("recovery_step") if e["t"] > t_command]
    return float((steps[0] if steps else plan[1, commanded[0]]) - t_command)


def survives(outcome: str) -> bool:
    """A run's outcome is a recovery (or walking on) rather than a fall."""
    return outcome != "fell"


def compare_walking_case(spec: sweep.SweepSpec, case: sweep.Case, policy: str = "paper", **biped_options) -> dict:
    """One row: the case's values, the four LIPM verdicts and the biped's outcome, whether each
    agrees, and the first slides' onsets [s] and distances [m] in both models."""
    config = sweep.case_config(spec, case, policy)
    lipm = run_exact(config)
    onsets = lipm.events_of("slip_onset")
    truth = True
    if onsets:
        a = onsets[0]["after"]
        truth = recoverability(config, onsets[0]["t"], (a["x_c"], a["x_c_dot"], a["x_f"], a["x_f_dot"]), a["mode"],
                               detail=False)  # fmt: skip
    lipm_row = sweep.case_row(spec, case, lipm, policy, truth)
    biped = run_biped(config, **biped_options)
    swing = swing_time(biped)
    delayed = lipm
    if math.isfinite(swing):
        delay = config.policy.reaction_delay + swing
        delayed = run_exact(dataclasses.replace(config, policy=dataclasses.replace(config.policy,
                                                                                   reaction_delay=delay)))  # fmt: skip
    same_start = _lipm_from(config, biped)
    row = {name: getattr(case, name) for name in sweep.DIMENSIONS}
    row.update(
        case=case.index,
        policy=policy,
        closed_form_recovers=bool(lipm_row["predicted_one_step"]),
        oracle_recoverable=bool(lipm_row["oracle_recoverable"]),
        oracle_recoverable_2=bool(lipm_row["oracle_recoverable_2"]),
        outcome_lipm=lipm.outcome,
        outcome_lipm_delayed=delayed.outcome,
        outcome_lipm_same_start=same_start.outcome if same_start is not None else "",
        outcome_biped=biped.outcome,
        swing_time=swing,
        recovery_steps_lipm=lipm.summary["recovery_steps"],
        recovery_steps_biped=biped.summary["recovery_steps"],
        termination_biped=biped.termination,
    )
    fine = survives(biped.outcome)
    row.update(
        agree_closed_form=row["closed_form_recovers"] == fine,
        agree_lipm=survives(lipm.outcome) == fine,
        agree_oracle=row["oracle_recoverable"] == fine,
        agree_lipm_delayed=survives(delayed.outcome) == fine,
        agree_lipm_same_start=survives(same_start.outcome) == fine if same_start is not None else None,
    )
    a, b = walking_slides(lipm), walking_slides(biped)
    first_a, first_b = (a[0] if a else None), (b[0] if b else None)
    row.update(
        slip_t_lipm=first_a.t_start if first_a else math.nan,
        slip_t_biped=first_b.t_start if first_b else math.nan,
        first_slide_lipm=first_a.distance if first_a else math.nan,
        first_slide_biped=first_b.distance if first_b else math.nan,
        first_slide_end_lipm=first_a.ended_by if first_a else "",
        first_slide_end_biped=first_b.ended_by if first_b else "",
    )
    row["onset_difference"] = abs(row["slip_t_biped"] - row["slip_t_lipm"])
    like = first_a and first_b and first_a.ended_by == first_b.ended_by == "slip_end"
    row["slide_difference"] = (
        abs(first_b.distance - first_a.distance) / max(abs(first_a.distance), 1e-12) if like else math.nan
    )
    first_s = walking_slides(same_start)[0] if same_start is not None and walking_slides(same_start) else None
    row["first_slide_lipm_same_start"] = first_s.distance if first_s else math.nan
    like = first_s and first_b and first_s.ended_by == first_b.ended_by == "slip_end"
    row["slide_difference_same_start"] = (
        abs(first_b.distance - first_s.distance) / max(abs(first_s.distance), 1e-12) if like else math.nan
    )
    return row


def _lipm_from(config, biped):
    """The exact engine from the biped's state just after its first slipping heel strike (the walk
    so far left to the biped: its heel strikes come a little late, `biped_builder`), to the same
    end; None if nothing slipped. Its time starts at 0 there."""
    onsets = biped.events_of("slip_onset")
    strikes = [e for e in biped.events_of("heel_strike") if onsets and e["t"] <= onsets[0]["t"]]
    if not strikes:
        return None
    a, t0 = strikes[-1]["after"], strikes[-1]["t"]
    return run_exact(dataclasses.replace(config, initial_state=(a["x_c"], a["x_c_dot"], a["x_f"], 0.0),
                                         duration=config.duration - t0))  # fmt: skip


def walking_spec(n_mu: int = 10, n_delay: int = 10, **fields) -> sweep.SweepSpec:
    """The stage-two sweep: n_mu patch frictions in [0.02, 0.20] (one: 0.10) times n_delay reaction
    delays in [0, 0.27] s (one: 0) (100 cases by default), at_rest steps (a foot set down lands at
    rest), 2.5 s after the heel strike onto the patch; `fields` override any SweepSpec field."""
    delays = sweep.Span(0.0, 0.27, int(n_delay)) if n_delay != 1 else (0.0,)
    values = {"mu": sweep.Span(0.02, 0.20, int(n_mu)) if n_mu != 1 else (0.10,), "reaction_delay": delays,
              "step_model": "at_rest", "duration": 2.5, **fields}  # fmt: skip
    return sweep.SweepSpec(**values)


def walking_sweep(
    spec: sweep.SweepSpec, *, policies=("paper",), workers: int = 1, progress=None, **biped_options
) -> list[dict]:
    """compare_walking_case for every case of `spec` and policy, in case then policy order, on
    `workers` processes (forked, dying with this one; the diagrams are built inside them);
    `progress()` is called after each row."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    policies = tuple(policies)
    if not policies or any(p not in STRATEGIES for p in policies):
        raise ValueError(f"policies must be among {', '.join(STRATEGIES)}, got {policies!r}")
    jobs = [(spec, case, policy, biped_options) for case in spec.cases() for policy in policies]
    done = progress or (lambda: None)
    rows = []
    if workers == 1 or len(jobs) < 2:
        for job in jobs:
            rows.append(_row(job))
            done()
        return rows
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(workers, initializer=_init_worker, initargs=(os.getpid(),)) as pool:
        for row in pool.imap(_row, jobs, chunksize=1):
            rows.append(row)
            done()
    return rows


def _init_worker(parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    sweep.die_with(parent)


def run_walking_sweep(spec: sweep.SweepSpec, out, *, policies=("paper",), workers: int = 1, force: bool = False,
                      progress=None) -> tuple[Path, list[dict]]:  # fmt: skip
    """walking_sweep into the folder `out`: its rows as OUT/CROSSCHECK_CSV (COLUMNS), written at
    once when every row is done (a killed run leaves no partial table). The folder is locked as a
    sweep's is (a second run into it is refused); an existing table is kept unless `force`.
    Returns the table's path and the rows."""
    out = Path(out)
    target = out / CROSSCHECK_CSV
    check_writable([target], force=force)
    out.mkdir(parents=True, exist_ok=True)
    with sweep.folder_lock(out):
        check_writable([target], force=force)  # (another run may have finished in between)
        rows = walking_sweep(spec, policies=policies, workers=workers, progress=progress)
        atomic_write_text(target, csv_text(rows))
    return target, rows


def csv_text(rows: list[dict]) -> str:
    """The rows as CSV text, the COLUMNS in order."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return text.getvalue()


def format_walking_summary(rows: list[dict]) -> str:
    """Per policy: how often each LIPM verdict agrees with the biped, the onset and slide-distance
    differences, and every case where the LIPM's simulation and the biped disagree."""
    lines = []
    for policy in dict.fromkeys(r["policy"] for r in rows):
        mine = [r for r in rows if r["policy"] == policy]
        s = summarize_walking(mine)
        n = s["cases"]
        lines.append(f"policy {policy}: {n} cases; the biped fell in {s['biped_fell']}, the LIPM in {s['lipm_fell']}")
        for key, label in VERDICTS:
            lines.append(f"  {label:<36} agrees with the biped {s[key]:>4} / {n}  ({100.0 * s[key] / n:5.1f} %)")
        lines.append("  first slip onset difference: " + _spread(s["onset_difference"], 1e3, "ms"))
        lines.append(f"  first slide distance difference ({s['slides_compared']} slides ended by a slip end in both): "
                     + _spread(s["slide_difference"], 100.0, "%"))  # fmt: skip
        lines.append(f"  ... against the LIPM from the biped's patch state ({s['slides_compared_same_start']} slides): "
                     + _spread(s["slide_difference_same_start"], 100.0, "%"))  # fmt: skip
        for r in mine:
            if not r["agree_lipm"]:
                swing = f", swing {1e3 * r['swing_time']:.0f} ms" if math.isfinite(r["swing_time"]) else ""
                lines.append(
                    f"  LIPM and biped disagree: mu={r['mu']:.3f} delay={r['reaction_delay']:.3f} s: LIPM "
                    f"{r['outcome_lipm']} ({r['recovery_steps_lipm']} steps), biped {r['outcome_biped']} "
                    f"({r['recovery_steps_biped']} steps{swing}), swing-delayed LIPM "
                    f"{r['outcome_lipm_delayed']}, oracle recoverable: {r['oracle_recoverable']}"
                )
    return "\n".join(lines)


def _spread(values: tuple, scale: float, unit: str) -> str:
    """'median M unit, p95 P unit, max X unit' of (median, p95, max), or 'none' when there were none."""
    if not all(math.isfinite(v) for v in values):
        return "none"
    m, p95, mx = (scale * v for v in values)
    return f"median {m:.2f} {unit}, p95 {p95:.2f} {unit}, max {mx:.2f} {unit}"


def _row(job) -> dict:
    spec, case, policy, options = job
    return compare_walking_case(spec, case, policy, **options)


def summarize_walking(rows: list[dict]) -> dict:
    """Counts and differences over walking rows: cases; how many biped runs fell; how often each LIPM
    verdict agrees with the biped's outcome; the onset differences [s] (median, 95th percentile, max)
    and the like-for-like slide-distance differences [-] (how many, median, 95th percentile, max),
    against the LIPM's walk and against the LIPM from the biped's state at the patch."""
    onset = np.array([r["onset_difference"] for r in rows if math.isfinite(r["onset_difference"])])
    slide = np.array([r["slide_difference"] for r in rows if math.isfinite(r["slide_difference"])])
    same = np.array([r["slide_difference_same_start"] for r in rows if math.isfinite(r["slide_difference_same_start"])])

    def spread(x):
        return (float(np.median(x)), float(np.percentile(x, 95)), float(x.max())) if x.size else (math.nan,) * 3

    return {
        "cases": len(rows),
        "biped_fell": sum(not survives(r["outcome_biped"]) for r in rows),
        "lipm_fell": sum(not survives(r["outcome_lipm"]) for r in rows),
        "agree_closed_form": sum(r["agree_closed_form"] for r in rows),
        "agree_lipm": sum(r["agree_lipm"] for r in rows),
        "agree_oracle": sum(r["agree_oracle"] for r in rows),
        "agree_lipm_delayed": sum(r["agree_lipm_delayed"] for r in rows),
        "agree_lipm_same_start": sum(bool(r["agree_lipm_same_start"]) for r in rows),
        "onset_difference": spread(onset),
        "slides_compared": int(slide.size),
        "slide_difference": spread(slide),
        "slides_compared_same_start": int(same.size),
        "slide_difference_same_start": spread(same),
    }
