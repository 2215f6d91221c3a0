"""Stage one's cross-check: the same standing slip in the LIPM and in the multibody walker.

A standing case is a `ScenarioConfig` without a gait: the walker stands on one foot from an
initial state (by default the nominal heel strike, (delta, delta_dot) = (-0.30, 1.28), the state
of the paper-example, stable-slip and ankle-only scenarios at their slip), on uniform ground of
friction mu, under either a constant CoP offset u_r (open loop) or the RecoveryController with
steps disabled. `compare_case` runs it in the LIPM (the exact engine, `exact.run_exact`) and in
the multibody walker (`builder.run_multibody`) and compares, slide by slide, the onset and end
times and the slide distances, and the outcome: the walker falls (the CoM leaves the leg's reach
behind the foot: the slip won), makes forward progress (it leaves the reach ahead of the foot,
moving forward: it passed over the foot, the paper's C_s, and its next step would catch it) or
still stands at the end. `standing_sweep` does this over a grid of mu and u_r.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from drake_slip.exact import run_exact
from drake_slip.hybrid import PROGRESS
from drake_slip.labels import Mode
from drake_slip.multibody.builder import run_multibody
from drake_slip.params import Terrain, WalkerParams
from drake_slip.policy import RecoveryPolicy
from drake_slip.scenarios import ScenarioConfig
from drake_slip.validation import require_finite, require_positive

HEEL_STRIKE = (0.0, 1.28, 0.3, 0.0)  # (x_c, x_c_dot, x_f, x_f_dot): the nominal gait's heel strike
ONSET_TOLERANCE = 5e-3  # [s] slip-onset (and slip-end) times agree within this (issue 14)
DISTANCE_TOLERANCE = 0.05  # [-] slide distances agree within this fraction (issue 14)
NEGLIGIBLE_SLIDE = 1e-4  # [m] a shorter slide is the foot at the friction cone's edge, not compared (see
#   compare_results)
OUTCOMES = ("fell-backward", "fell-forward", "forward-progress", "standing")


def standing_config(
    mu: float,
    u_r: float | None = None,
    *,
    initial_state: tuple[float, float, float, float] = HEEL_STRIKE,
    params: WalkerParams | None = None,
    duration: float = 1.5,
    max_reach: float = 0.6,
) -> ScenarioConfig:
    """A standing slip on ground of friction `mu`: open loop under the constant CoP offset `u_r`
    [m], or with u_r None the RecoveryController with recovery steps disabled."""
    mu = require_finite("mu", mu)
    extra = {"policy": RecoveryPolicy(steps_enabled=False)} if u_r is None else {"constant_ankle": u_r}
    label = "closed loop" if u_r is None else f"u_r = {u_r:g} m"
    return ScenarioConfig(
        name=f"standing mu={mu:g} " + ("closed-loop" if u_r is None else f"u_r={u_r:g}"),
        description=f"standing on mu = {mu:g} from {initial_state}, {label}, no steps",
        params=params if params is not None else WalkerParams(),
        terrain=Terrain(mu=mu),
        gait=None,
        initial_state=initial_state,
        duration=duration,
        max_reach=max_reach,
        **extra,
    )


class SlideSummary(NamedTuple):
    """One slide of a result: when [s], which way, how far the foot went [m]; `cut` if the run
    ended (a fall or the final time) while it slid."""

    t_start: float
    t_end: float
    mode: Mode
    distance: float
    cut: bool


def slides_of(result) -> list[SlideSummary]:
    """The slides of a SimulationResult (LIPM or multibody), from its events and logs."""
    times, states = result.logs["state"]
    modes = result.logs["contact_mode"][1][0]
    out, start = [], None  # start: (t, mode, x_f)
    if modes.size and Mode(int(modes[0])) is not Mode.STICK:
        start = (float(times[0]), Mode(int(modes[0])), float(states[2, 0]))
    for e in result.events:
        kind, t, x_f, after = e["kind"], e["t"], e["x_f"], Mode.parse(e["after"]["mode"])
        if kind == "slip_onset":
            start = (t, after, x_f)
        elif kind == "slip_end" and start is not None:
            out.append(SlideSummary(start[0], t, start[1], x_f - start[2], False))
            start = (t, after, x_f) if after is not Mode.STICK else None
        elif kind == "fall" and start is not None:
            out.append(SlideSummary(start[0], t, start[1], x_f - start[2], True))
            start = None
    if start is not None:  # cut by the end of the run: where it ended (interpolated), not the last sample
        t_end = min(float(result.summary["duration"]), float(times[-1]))
        out.append(SlideSummary(start[0], t_end, start[1], float(np.interp(t_end, times, states[2])) - start[2], True))
    return out


def outcome_of(result) -> tuple[str, float]:
    """('fell-backward' | 'fell-forward' | 'forward-progress' | 'standing', the time it fell or the
    run ended [s]): a fall record, else the run ended by the CoM leaving the reach ahead of the
    foot, moving forward (hybrid.leave_reach: the next step would catch it), else still standing."""
    falls = result.events_of("fall")
    if falls:
        return ("fell-backward" if falls[0]["delta"] < 0 else "fell-forward"), falls[0]["t"]
    if result.termination.startswith(PROGRESS):
        return "forward-progress", result.summary["duration"]
    return "standing", result.summary["duration"]


def passes_over_foot(result) -> float:
    """The first time [s] the CoM passes over the foot moving forward (delta rises through 0 with
    delta_dot >= 0: the paper's C_s), linearly interpolated in the state log; NaN if never."""
    t, x = result.logs["state"]
    delta = x[0] - x[2]
    k = np.nonzero((delta[:-1] < 0) & (delta[1:] >= 0))[0]
    if not k.size:
        return math.nan
    i = k[0]
    return float(t[i] + (t[i + 1] - t[i]) * -delta[i] / (delta[i + 1] - delta[i]))


def compare_results(lipm, multibody) -> dict:
    """One row: the outcomes, the slides paired in order (onset/end differences [s] and distances
    [m]) and whether they agree within ONSET_TOLERANCE and DISTANCE_TOLERANCE."""
    # A slide under NEGLIGIBLE_SLIDE is a foot at the cone's edge: the LIPM's Coulomb law slides it
    # for microseconds, Drake's regularized friction crosses the sliding speed or not; neither moves
    # the walker. Such blips are counted, not paired.
    all_a, all_b = slides_of(lipm), slides_of(multibody)
    a = [s for s in all_a if abs(s.distance) >= NEGLIGIBLE_SLIDE]
    b = [s for s in all_b if abs(s.distance) >= NEGLIGIBLE_SLIDE]
    (out_a, t_a), (out_b, t_b) = outcome_of(lipm), outcome_of(multibody)
    row = {
        "outcome_lipm": out_a,
        "outcome_multibody": out_b,
        "same_outcome": out_a == out_b,
        "end_time_lipm": t_a,
        "end_time_multibody": t_b,
        "passes_foot_lipm": passes_over_foot(lipm),
        "passes_foot_multibody": passes_over_foot(multibody),
        "slides_lipm": len(a),
        "slides_multibody": len(b),
        "blips_lipm": len(all_a) - len(a),
        "blips_multibody": len(all_b) - len(b),
        "same_slides": [s.mode for s in a] == [s.mode for s in b],
    }
    onset = end = distance = 0.0
    for s, m in zip(a, b, strict=False):
        if s.mode is not m.mode:
            break
        onset = max(onset, abs(m.t_start - s.t_start))
        if not (s.cut or m.cut):  # a slide cut by the end of the run (a fall) has no end of its own
            end = max(end, abs(m.t_end - s.t_end))
        if s.cut == m.cut:  # both ended, or both cut by the same outcome (the fall at |delta| = max_reach)
            distance = max(distance, abs(m.distance - s.distance) / max(abs(s.distance), 1e-12))
    row.update(
        max_onset_difference=onset,
        max_end_difference=end,
        max_distance_difference=distance,
        first_slide_lipm=a[0].distance if a else 0.0,
        first_slide_multibody=b[0].distance if b else 0.0,
    )
    row["agrees"] = bool(
        row["same_outcome"] and row["same_slides"] and onset <= ONSET_TOLERANCE and end <= ONSET_TOLERANCE
        and distance <= DISTANCE_TOLERANCE
    )  # fmt: skip
    return row


def compare_case(config: ScenarioConfig, *, lipm=run_exact, multibody=run_multibody, **multibody_options) -> dict:
    """`compare_results` of one standing config in the LIPM (`lipm(config)`: the exact engine, or
    scenarios.run_scenario for the Drake diagram of TwoMassLipmPlant, which agrees with it to 1e-6 s)
    and a multibody model (`multibody(config, **multibody_options)`: stage one's walker, or
    biped_builder.run_biped, the other foot hovering)."""
    return compare_results(lipm(config), multibody(config, **multibody_options))


def sweep_grid(n_mu: int = 20, n_u: int = 10, *, mu_range=(0.05, 0.30), params: WalkerParams | None = None):
    """The standing sweep's (mu, u_r) grid: n_mu frictions in mu_range times n_u CoP offsets in
    [-u_max, u_max], n_mu * n_u cases (200 by default)."""
    params = params if params is not None else WalkerParams()
    lo, hi = (require_positive("mu_range[0]", mu_range[0]), require_positive("mu_range[1]", mu_range[1]))
    mus = np.linspace(lo, hi, int(n_mu))
    u_rs = np.linspace(-params.u_max, params.u_max, int(n_u))
    return [(float(mu), float(u)) for mu in mus for u in u_rs]


MODELS = ("walker", "biped")  # stage one's walker (one foot), stage two's biped (the other foot hovering)


def standing_sweep(
    cases, *, initial_state=HEEL_STRIKE, duration: float = 1.5, workers: int = 1, model: str = "walker",
    **multibody_options,
) -> list[dict]:  # fmt: skip
    """compare_case for each (mu, u_r) of `cases` (open loop; u_r None: closed loop): one row each,
    mu and u_r first, in the order of `cases`, on the multibody `model` (MODELS); on `workers`
    processes (forked; the diagrams are built inside them)."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    jobs = [(float(mu), None if u_r is None else float(u_r), initial_state, duration, model, multibody_options)
            for mu, u_r in cases]  # fmt: skip
    if workers == 1 or len(jobs) < 2:
        return [_sweep_row(job) for job in jobs]
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(workers) as pool:
        return pool.map(_sweep_row, jobs, chunksize=max(1, len(jobs) // (4 * workers)))


def _sweep_row(job) -> dict:
    mu, u_r, initial_state, duration, model, options = job
    config = standing_config(mu, u_r, initial_state=initial_state, duration=duration)
    if model == "biped":
        from drake_slip.multibody.biped_builder import run_biped

        return {"mu": mu, "u_r": u_r, **compare_case(config, multibody=run_biped, **options)}
    return {"mu": mu, "u_r": u_r, **compare_case(config, **options)}


def summarize(rows: list[dict]) -> dict:
    """Counts over sweep rows: cases, same outcome, agreeing onsets/ends/distances, all agreeing."""
    n = len(rows)
    return {
        "cases": n,
        "same_outcome": sum(r["same_outcome"] for r in rows),
        "same_slides": sum(r["same_slides"] for r in rows),
        "onsets_within_tolerance": sum(r["max_onset_difference"] <= ONSET_TOLERANCE for r in rows),
        "ends_within_tolerance": sum(r["max_end_difference"] <= ONSET_TOLERANCE for r in rows),
        "distances_within_tolerance": sum(r["max_distance_difference"] <= DISTANCE_TOLERANCE for r in rows),
        "agree": sum(r["agrees"] for r in rows),
    }


def spreads(rows: list[dict]) -> dict:
    """The median and 95th percentile over sweep rows of the largest onset difference [s] and slide
    distance difference [-] of each case."""
    onset = np.array([r["max_onset_difference"] for r in rows], dtype=float)
    distance = np.array([r["max_distance_difference"] for r in rows], dtype=float)
    return {
        "onset_median": float(np.median(onset)), "onset_p95": float(np.percentile(onset, 95)),
        "distance_median": float(np.median(distance)), "distance_p95": float(np.percentile(distance, 95)),
    }  # fmt: skip
