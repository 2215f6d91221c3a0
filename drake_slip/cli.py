"""The `drake-slip` command line.

Every bad argument, bad value or refused output prints one line `drake-slip: error: ...` on
stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import os
import re
import sys

from drake_slip import __version__, analysis
from drake_slip.errors import SimulationError
from drake_slip.hybrid import STEP_MODEL_NAMES, parse_step_model
from drake_slip.labels import Mode, Region
from drake_slip.params import Terrain, WalkerParams
from drake_slip.policy import STRATEGIES


class UsageError(Exception):
    """A bad command line: reported in one line, exit status 2."""


# Python 3.11's argparse takes only -5 and -.5 for negative numbers, so `--delta -1e-3` (and
# `--delta -inf`, which should get the "must be finite" message) would read as a missing value.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class _HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless the help says it already or there is none."""

    def _get_help_string(self, action):
        text = action.help or ""
        silent = action.default is None or action.default is False or action.default is argparse.SUPPRESS
        silent = silent or action.required or not action.option_strings
        if silent or "default" in text:
            return text
        return f"{text} (default %(default)s)"


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):  # argparse's default prints the whole usage block
        raise UsageError(message)


def _finite(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return x


def _folder(text: str) -> str:
    if not text:
        raise argparse.ArgumentTypeError("must name a folder, got an empty string")
    return text


def _file(text: str) -> str:
    if not text:
        raise argparse.ArgumentTypeError("must name a file, got an empty string")
    if text.endswith("/"):
        raise argparse.ArgumentTypeError(f"must name a file, got {text!r} (a trailing slash names a folder)")
    return text


def _span(text: str) -> tuple[float, float]:
    """START:END [m], two finite numbers with START < END."""
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"must be START:END [m], got {text!r}")
    start, end = (_finite(p) for p in parts)
    if not end > start:
        raise argparse.ArgumentTypeError(f"END must be > START [m], got {text!r}")
    return start, end


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 1024 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"must be within 1024-65535 (a port a user may open), got {port}")
    return port


def _mode(text: str) -> Mode:
    try:
        return Mode.parse(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _step_model(text: str) -> str:
    try:
        return parse_step_model(text)  # "at_rest" reads as "at-rest"
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _configuration(text: str) -> str:
    from drake_slip.scenarios import diagram_configuration

    try:
        return diagram_configuration(text)  # "closed_loop_walking" reads as "closed-loop-walking"
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _add_params(parser: argparse.ArgumentParser) -> None:
    d = WalkerParams()
    group = parser.add_argument_group("walker parameters")
    group.add_argument("--m1", type=_finite, default=d.m1, help=f"body mass [kg] (default {d.m1})")
    group.add_argument("--m2", type=_finite, default=d.m2, help=f"foot mass [kg] (default {d.m2})")
    group.add_argument("--z-c", type=_finite, default=d.z_c, help=f"CoM height [m] (default {d.z_c})")
    group.add_argument("--g", type=_finite, default=d.g, help=f"gravity [m/s^2] (default {d.g})")
    group.add_argument("--u-max", type=_finite, default=d.u_max, help=f"CoP offset bound [m] (default {d.u_max})")


def _params(args) -> WalkerParams:
    return WalkerParams(m1=args.m1, m2=args.m2, z_c=args.z_c, g=args.g, u_max=args.u_max)


def _version() -> str:
    """drake-slip's version and the Drake wheel's it runs on."""
    import importlib.metadata

    try:
        drake = importlib.metadata.version("drake")
    except importlib.metadata.PackageNotFoundError:
        drake = "not installed"
    return f"drake-slip {__version__} (drake {drake}, Python {sys.version.split()[0]})"


def _command(sub, name: str, summary: str, description: str) -> argparse.ArgumentParser:
    """A subcommand: `summary` in `drake-slip --help`, `description` at the top of its own --help."""
    return sub.add_parser(name, help=summary, description=description)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="drake-slip",
        description="Recoverability of a two-mass LIPM walker whose stance foot slips: the paper's closed "
        "forms, the hybrid Drake model, sweeps and figures. `drake-slip COMMAND --help` describes each command.",
    )
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")

    c = _command(
        sub,
        "classify",
        "recoverability of one state (regions, margins, control, step)",
        "The closed forms for one state (delta, delta_dot) in one contact mode: its region, the normal/slip pair "
        "and nine set, the margins, the minimal control u*, the recovery step and whether one step recovers "
        "after --delay. --foot-velocity also asks whether the slip-mode verdict survives the slip ending; "
        "--forecast follows the hybrid model to the controller's first recovery step.",
    )
    c.add_argument("--delta", type=_finite, required=True, help="delta = x_c - x_f [m]")
    c.add_argument("--delta-dot", type=_finite, required=True, help="d(delta)/dt [m/s]")
    c.add_argument("--mode", type=_mode, default=Mode.STICK, help="stick | slip-forward | slip-backward")
    c.add_argument("--mu", type=_finite, required=True, help="friction coefficient under the foot [-]")
    c.add_argument("--step-margin", type=_finite, default=0.0, help="margin added to the recovery step [m]")
    c.add_argument("--delay", type=_finite, default=0.0, help="reaction delay before a step [s]")
    c.add_argument("--max-step", type=_finite, default=math.inf, help="longest possible step [m] (default: none)")
    c.add_argument(
        "--foot-velocity",
        type=_finite,
        default=None,
        help="x_f_dot [m/s] of a sliding foot: also say whether the slip-mode verdict holds once the slip can end",
    )
    c.add_argument(
        "--forecast",
        action="store_true",
        help="also forecast the controller's first recovery step (when, where, how long) with the hybrid closed "
        "forms: the slide may end or leave the patch (see --patch-end); the controller decides now and every 1 ms",
    )
    c.add_argument(
        "--step-model",
        type=_step_model,
        choices=STEP_MODEL_NAMES,
        default="paper",
        help="the recovery step's landing, for the step lines and --forecast: paper (the foot lands sliding, the "
        "paper's closed forms) or at-rest (it lands at rest, sliding at --foot-velocity now, else 0)",
    )
    c.add_argument(
        "--patch-end",
        type=_finite,
        default=None,
        help="for --forecast: the ground of friction --mu ends this far ahead of the foot [m] (default: it does not)",
    )
    c.add_argument(
        "--ground-mu", type=_finite, default=0.8, help="for --forecast: friction past --patch-end [-] (default 0.8)"
    )
    c.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    _add_params(c)
    c.set_defaults(run=_classify)

    sc = _command(
        sub,
        "scenarios",
        "list the named scenarios",
        "The named scenarios of `simulate --scenario` (drake_slip.scenarios.SCENARIOS), one line each.",
    )
    sc.set_defaults(run=_scenarios)

    sim = _command(
        sub,
        "simulate",
        "simulate a scenario with the Drake diagram (headless by default)",
        "Simulate a named scenario, with the overrides given, and write into --out: replay.html (a "
        "self-contained Meshcat replay), time_histories.png, phase_plane.png and result.json. Never "
        "overwrites a file without --force.",
    )
    sim.add_argument("--scenario", default="paper-example", help="scenario name (see `drake-slip scenarios`)")
    sim.add_argument("--out", type=_folder, default="drake_slip_out", help="output folder (default ./drake_slip_out)")
    sim.add_argument(
        "--json", dest="json_file", type=_file, default=None, help="also write the result JSON to this file"
    )
    sim.add_argument(
        "--engine",
        choices=("drake", "exact"),
        default="drake",
        help="drake: the Drake diagram; exact: the closed-form hybrid engine (its replay is drawn from the logs)",
    )
    sim.add_argument(
        "--model",
        choices=("lipm", "multibody"),
        default="lipm",
        help="lipm: the paper's two-mass LIPM; multibody: the rigid-body biped in Drake's MultibodyPlant (its foot "
        "slips under Drake's contact, its steps are a swing foot set down)",
    )
    sim.add_argument("--duration", type=_finite, default=None, help="simulated time [s] (default: the scenario's)")
    sim.add_argument(
        "--mu",
        type=_finite,
        default=None,
        help="friction coefficient of the scenario's slippery patch [-] (default: the scenario's, 0.10 for "
        "paper-example; a scenario without a patch needs --patch too)",
    )
    sim.add_argument(
        "--patch",
        type=_span,
        default=None,
        metavar="START:END",
        help="where the slippery patch lies, in ground x [m] (the CoM starts at 0; default: the scenario's, "
        "1.3:1.8 under the third foothold x = 1.5)",
    )
    sim.add_argument(
        "--step-model",
        type=_step_model,
        choices=STEP_MODEL_NAMES,
        default=None,
        help="paper: a recovery step keeps the foot velocity; at-rest: every new foot lands at rest "
        "(default: the scenario's, paper)",
    )
    sim.add_argument(
        "--reaction-delay", type=_finite, default=None, help="recovery step delay [s] (default: the scenario's)"
    )
    sim.add_argument(
        "--max-step", type=_finite, default=None, help="longest recovery step [m] (default: the scenario's)"
    )
    sim.add_argument("--no-recovery-steps", action="store_true", help="never take a recovery step")
    sim.add_argument(
        "--policy",
        choices=STRATEGIES,
        default=None,
        help="the controller's strategy: paper (step when fall-prone, the paper's closed forms; default) or "
        "hybrid (react to the slip onset, step where the exact hybrid model says the step recovers)",
    )
    sim.add_argument("--force", action="store_true", help="overwrite existing output files")
    sim.add_argument(
        "--meshcat", action="store_true", help="serve the scene live in Meshcat and keep serving until Ctrl-C"
    )
    sim.add_argument(
        "--port",
        type=_port,
        default=None,
        help="with --meshcat: its port, 1024-65535 (default: the first free from 7000)",
    )
    sim.add_argument("--realtime-rate", type=_finite, default=1.0, help="with --meshcat: simulated s per wall s")
    sim.set_defaults(run=_simulate)

    fg = _command(
        sub,
        "figures",
        "the paper's figures (Figs. 2-5), reproduced as PNG",
        "The paper's Figs. 2-5 from the closed forms (with the corrected P1/P4 pairing), as PNG files in --out.",
    )
    fg.add_argument("--out", type=_folder, default="drake_slip_out/figures", help="output folder")
    fg.add_argument("--mu", type=_finite, default=0.15, help="friction coefficient of the slip figures [-]")
    fg.add_argument("--force", action="store_true", help="overwrite existing files")
    _add_params(fg)
    fg.set_defaults(run=_figures)

    dg = _command(
        sub,
        "diagram",
        "render the wired Diagram with Graphviz (SVG)",
        "The Graphviz picture (SVG, needs `dot`) of the wired Drake Diagram of one configuration (--out FILE), "
        "or of all three (--all DIR, named like the scripts in diagrams/).",
    )
    target = dg.add_mutually_exclusive_group(required=True)
    target.add_argument("--out", type=_file, default=None, help="SVG file to write")
    target.add_argument(
        "--all", dest="all_dir", type=_folder, default=None, help="write every configuration's SVG into DIR"
    )
    dg.add_argument(
        "--configuration",
        type=_configuration,
        default="closed-loop-walking",
        help="closed-loop-walking | open-loop-ankle | standing-slip (default closed-loop-walking)",
    )
    dg.add_argument("--force", action="store_true", help="overwrite existing files")
    dg.set_defaults(run=_diagram)

    sw = _command(
        sub,
        "sweep",
        "a recoverability study over many slip conditions (CSV, spec, maps)",
        "Run the paper-example walk over many slip conditions: one row per case in results.csv, "
        "the spec in spec.json, the maps in recovery_map.png and first_step_map.png. Rerunning into --out resumes.",
    )
    sw.add_argument(
        "--out", type=_folder, required=True, help="output folder: results.csv, spec.json, the two maps, chunks/"
    )
    from drake_slip import sweep

    base = {f.name: f.default for f in dataclasses.fields(sweep.SweepSpec)}  # the paper-example's values
    design = sw.add_mutually_exclusive_group()
    design.add_argument("--grid", action="store_true", help="every combination of the values (the default)")
    design.add_argument(
        "--samples", type=int, default=None, help="a seeded random sample of N cases instead (default: the grid)"
    )
    sw.add_argument("--seed", type=int, default=None, help=f"seed of --samples (default {base['seed']})")
    values = "V or V1,V2,... or LOW:HIGH:NUM (LOW:HIGH with --samples)"
    for flags, meaning in (
        (("--mu",), "patch friction coefficient [-]"),
        (("--delay", "--reaction-delay"), "reaction delay [s]"),
        (("--speed",), "walking speed [m/s]"),
        (("--step-length",), "nominal step length [m]"),
        (("--u-max",), "ankle CoP offset bound [m]"),
        (("--max-step",), "longest recovery step [m], inf for none"),
        (("--patch-offset",), "how far past the patch start the heel lands [m]"),
        (("--patch-length",), "patch length [m]"),
    ):
        name = "reaction_delay" if flags[0] == "--delay" else flags[0][2:].replace("-", "_")
        sw.add_argument(*flags, dest=name, metavar="V", help=f"{meaning}: {values} (default {base[name]:g})")
    sw.add_argument(
        "--step-model", metavar="V", help=f"paper and/or at-rest, comma-separated (default {base['step_model']})"
    )
    sw.add_argument(
        "--duration",
        type=_finite,
        default=None,
        help=f"time after the heel strike on the patch [s] (default {base['duration']:g})",
    )
    sw.add_argument(
        "--engine", choices=("exact", "drake"), default=None, help="closed form (default) or Drake (the LIPM's engine)"
    )
    sw.add_argument(
        "--model",
        choices=("lipm", "multibody"),
        default="lipm",
        help="lipm: the LIPM study (default); multibody: the rigid-body cross-check, each case in the LIPM (closed "
        "form, exact simulation, oracle) and on the biped in Drake's MultibodyPlant, one row per case and policy in "
        "walking_sweep.csv, written when all are done (no chunks, no resume; the biped walks at about real time)",
    )
    sw.add_argument(
        "--policy",
        default="paper",
        metavar="P",
        help="the controller strategies to run each case with, comma-separated: paper (the paper's, default) "
        "and/or hybrid (reacts to the slip onset, steps where the hybrid model says it recovers); one row each",
    )
    sw.add_argument(
        "--oracle",
        action="store_true",
        help="also compute the ground truth (oracle.recoverability) at each case's slip onset: oracle_* columns, "
        "each policy's recovery efficiency and the paper closed form's confusion table in the summary",
    )
    sw.add_argument(
        "--chunk-size", type=int, default=None, help=f"cases per chunk file [-] (default {base['chunk_size']})"
    )
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per CPU)")
    where.add_argument("--scheduler", default=None, help="run on this Dask scheduler (ADDRESS, e.g. tcp://host:8786)")
    sw.add_argument("--force", action="store_true", help="overwrite a finished sweep of a different spec in --out")
    sw.set_defaults(run=_sweep)
    return parser


def classify_report(
    delta,
    delta_dot,
    p: WalkerParams,
    mode: Mode,
    mu: float,
    *,
    step_margin=0.0,
    delay=0.0,
    max_step=math.inf,
    step_model="paper",
    foot_velocity=0.0,
) -> dict:
    """Everything `drake-slip classify` reports about one state, as a JSON-ready dict.

    The step (recovery_step, one_step_recoverable, latest_step_time) is taken after `delay` with
    u_max meanwhile (bang-bang) and the slip persisting, in `step_model`: "paper", the paper's closed
    forms (the foot lands sliding, delta_dot continuous); "at-rest", the controller's landing
    (`policy.recovery_landing`) for a foot that lands at rest, from the state after the delay, with
    the foot sliding at `foot_velocity` [m/s] now; it has no closed-form latest step time (None).
    """
    if step_margin < 0:
        raise ValueError(f"step_margin must be >= 0 [m], got {step_margin}")
    step_model = parse_step_model(step_model)
    region = analysis.classify(delta, delta_dot, p, mode, mu)
    margins = {}
    for m in Mode:
        m_rs, m_rf = analysis.margins(delta, delta_dot, p, m, mu)
        margins[m.label] = {"rs": m_rs, "rf": m_rf}
    # The step is taken after the reaction delay, with u_max applied meanwhile (bang-bang).
    u_pre = p.u_max if region is not Region.STABLE else 0.0
    if step_model == "paper":
        step = analysis.step_after_delay(delta, delta_dot, delay, p, mode, mu, u_r=u_pre, margin=step_margin)
        one_step = analysis.one_step_recoverable(
            delta, delta_dot, p, mode, mu, delay=delay, max_step=max_step, u_r=u_pre, margin=step_margin
        )
        latest = analysis.latest_step_time(
            delta, delta_dot, p, mode, mu, max_step=max_step, u_r=u_pre, margin=step_margin
        )
    else:
        step = _step_at_rest(delta, delta_dot, foot_velocity, p, mode, mu, delay, u_pre, step_margin)
        one_step = region is not Region.FALL_PRONE or abs(step) < max_step  # as the closed form: < max_step
        latest = None
    return {
        "delta": delta,
        "delta_dot": delta_dot,
        "mode": mode.label,
        "mu": mu,
        "params": p.to_dict(),
        "region": region.label,
        "normal_region": analysis.classify(delta, delta_dot, p, Mode.STICK, mu).label,
        "slip_region": analysis.classify(delta, delta_dot, p, Mode.SLIP_FORWARD, mu).label,
        "slip_backward_region": analysis.classify(delta, delta_dot, p, Mode.SLIP_BACKWARD, mu).label,
        "nine_set": analysis.nine_set(delta, delta_dot, p, mu),
        "s8_exists": analysis.s8_exists(p, mu),
        "margins": margins,
        "min_recovery_control": analysis.min_recovery_control(delta, delta_dot, p, mode, mu),
        "step_model": step_model,
        "recovery_step": step,
        "step_needed": region is Region.FALL_PRONE,
        "one_step_recoverable": one_step,
        "latest_step_time": latest,
        "time_to_safety": analysis.time_to_safety(delta, delta_dot, p, mode, mu, u_r=u_pre),
        "delay": delay,
        "max_step": max_step,
    }


def _step_at_rest(delta, delta_dot, foot_velocity, p, mode, mu, delay, u_r, margin) -> float:
    """The at-rest recovery step x_st = delta+ - delta [m] after `delay` [s] under u_r [m], the mode
    persisting: the controller's landing on ground of friction mu for a new foot that lands at rest."""
    from drake_slip.hybrid import WalkerState
    from drake_slip.policy import RecoveryPolicy, recovery_landing

    v = foot_velocity
    after = WalkerState(*(float(c) for c in analysis.state_trajectory(delta, delta_dot + v, 0.0, v, delay, p, mode, mu,
                                                                     u_r=u_r)))  # fmt: skip
    policy = RecoveryPolicy(step_margin=margin, max_step_length=math.inf)
    return recovery_landing(policy, p, Terrain(mu=mu), "at-rest", after, mode, u_r) - after.delta


def _json_number(x):
    """JSON has no inf: unbounded times and lengths are written as null, in nested values too."""
    if isinstance(x, dict):
        return {k: _json_number(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_number(v) for v in x]
    return x if not isinstance(x, float) or math.isfinite(x) else None


def _classify(args) -> int:
    if args.delay < 0:
        raise UsageError(f"--delay must be >= 0 [s], got {args.delay}")
    if args.max_step < 0:
        raise UsageError(f"--max-step must be >= 0 [m], got {args.max_step}")
    if args.foot_velocity is not None:
        from drake_slip.verdict import SPEED_LIMIT

        v = args.foot_velocity
        if v == 0:
            raise UsageError("--foot-velocity must be nonzero [m/s]: a foot at rest is not slipping")
        if not abs(v) <= SPEED_LIMIT:
            raise UsageError(f"--foot-velocity must be within +-{SPEED_LIMIT:g} m/s, got {v}")
        sliding = Mode.SLIP_FORWARD if v > 0 else Mode.SLIP_BACKWARD
        if args.mode is not sliding:
            raise UsageError(
                f"--mode {args.mode.label} is inconsistent with --foot-velocity {v} (a foot sliding "
                f"{'forward' if v > 0 else 'backward'} is in {sliding.label})"
            )
    if args.foot_velocity is not None:
        from drake_slip.verdict import min_foot_speed, slip_verdict

        p, v = _params(args), args.foot_velocity
        verdict = slip_verdict(args.delta, args.delta_dot, v, p, args.mu)
        slip_verdict_report = {
            "foot_velocity": v,
            "mode": verdict.mode.label,
            "slip_region": verdict.slip_region.label,
            "hybrid_region": verdict.hybrid_region.label,
            "holds": verdict.holds,
            "slip_end_time": verdict.slip_end_time,
            "min_foot_speed": min_foot_speed(args.delta, args.delta_dot, p, args.mu, direction=v),
        }
    report = classify_report(
        args.delta,
        args.delta_dot,
        _params(args),
        args.mode,
        args.mu,
        step_margin=args.step_margin,
        delay=args.delay,
        max_step=args.max_step,
        step_model=args.step_model,
        foot_velocity=0.0 if args.foot_velocity is None else args.foot_velocity,
    )
    if args.foot_velocity is not None:
        report["slip_verdict"] = slip_verdict_report
    if args.forecast:
        report["forecast"] = forecast_report(args)
    elif args.patch_end is not None:
        raise UsageError("--patch-end needs --forecast")
    if args.json:
        print(json.dumps(_json_number(report), indent=2, allow_nan=False))
        return 0
    m = report["margins"]
    lines = [
        f"state           delta = {args.delta:+.4f} m, delta_dot = {args.delta_dot:+.4f} m/s, "
        f"mode {report['mode']}, mu = {args.mu}",
        f"region          {report['region']} (in {report['mode']})",
        f"pair            normal {report['normal_region']}, slip {report['slip_region']} -> S{report['nine_set']}",
        "margins [m]     " + ", ".join(f"{k}: rs {v['rs']:+.4f} rf {v['rf']:+.4f}" for k, v in m.items()),
        f"min control     u* = {report['min_recovery_control']:+.4f} m (u_max = {args.u_max})",
        f"recovery step   {report['recovery_step']:+.4f} m behind the foot"
        + (" (needed)" if report["step_needed"] else " (not needed)")
        + (f", after a {args.delay} s delay" if args.delay else "")
        + f"; step model {report['step_model']} ({_LANDS[report['step_model']]})",
        f"one step        {'recovers' if report['one_step_recoverable'] else 'does not recover'}"
        f" (max step {args.max_step} m); "
        + (
            f"latest step at t = {report['latest_step_time']:.4f} s"
            if report["latest_step_time"] is not None
            else "latest step time: a closed form of the paper step model only"
        ),
    ]
    if "slip_verdict" in report:
        sv = report["slip_verdict"]
        lines.append(
            f"slip verdict    {sv['slip_region']} if the slip persists; with the foot at {sv['foot_velocity']} m/s "
            f"the slide stops after {sv['slip_end_time']:.4f} s and the hybrid outcome is {sv['hybrid_region']}: "
            f"{'holds' if sv['holds'] else 'does NOT hold'} (holds from |x_f_dot| >= {sv['min_foot_speed']:.4f} m/s)"
        )
    if "forecast" in report:
        lines.append(_forecast_line(report["forecast"], args.max_step))
    print("\n".join(lines))
    return 0


_LANDS = {"paper": "the foot lands sliding, the paper's closed forms", "at-rest": "the foot lands at rest"}


def forecast_report(args) -> dict:
    """`classify --forecast`: forecast.forecast_first_step for the state with the foot at x_f = 0 now,
    on ground of friction --mu (up to --patch-end ahead, then --ground-mu), as a JSON-ready dict."""
    from drake_slip.forecast import forecast_first_step
    from drake_slip.policy import RecoveryPolicy
    from drake_slip.scenarios import ScenarioConfig

    if not args.max_step > 0:
        raise UsageError(f"--max-step must be > 0 [m] with --forecast, got {args.max_step}")
    v = 0.0 if args.foot_velocity is None else args.foot_velocity
    if args.patch_end is None:
        terrain = Terrain(mu=args.mu)
    else:
        if args.patch_end <= 0:
            raise UsageError(f"--patch-end must be > 0 [m] (the foot is on the patch), got {args.patch_end}")
        reach = 10.0 + abs(args.delta)  # [m] the patch starts well behind anything the forecast can reach
        terrain = Terrain(mu=args.ground_mu, patches=((-reach, args.patch_end, args.mu),))
    config = ScenarioConfig(
        name="classify-forecast",
        description="drake-slip classify --forecast",
        params=_params(args),
        terrain=terrain,
        gait=None,
        initial_state=(args.delta, args.delta_dot + v, 0.0, v),
        policy=RecoveryPolicy(reaction_delay=args.delay, step_margin=args.step_margin, max_step_length=args.max_step),
        step_model=args.step_model,
    )
    f = forecast_first_step(config, 0.0, config.initial_state, args.mode, decide_now=True)
    return {
        "step_needed": f.needed,
        "fell_first": f.fell,
        "t": f.t,
        "delta": None if f.state is None else f.state.delta,
        "delta_dot": None if f.state is None else f.state.delta_dot,
        "mode": None if f.mode is None else f.mode.label,
        "landing_delta": f.landing,
        "step_length": f.length,
        "within_max_step": f.within(args.max_step),
        "slip_ended": f.slip_ended,
        "edges_crossed": f.edges_crossed,
        "step_model": args.step_model,
    }


def _forecast_line(f: dict, max_step: float) -> str:
    if not f["step_needed"]:
        return "forecast        " + ("falls before any recovery step" if f["fell_first"] else "no recovery step needed")
    hybrid = [w for w, on in (("the slip ends first", f["slip_ended"]), ("the foot leaves the patch",
                                                                          f["edges_crossed"] > 0)) if on]  # fmt: skip
    return (
        f"forecast        first recovery step at t = {f['t']:.3f} s from delta = {f['delta']:+.4f} m, delta_dot = "
        f"{f['delta_dot']:+.4f} m/s ({f['mode']}), landing delta+ = {f['landing_delta']:+.4f} m: a "
        f"{f['step_length']:.4f} m step, {'within' if f['within_max_step'] else 'BEYOND'} the max step {max_step} m"
        + (f"; {', '.join(hybrid)}" if hybrid else "")
    )


def _scenarios(args) -> int:
    from drake_slip.scenarios import describe

    for name, description in describe():
        print(f"{name:18s} {description}")
    return 0


def _simulate(args) -> int:
    import dataclasses
    import time
    from pathlib import Path

    from drake_slip import plots
    from drake_slip.outputs import check_writable, write_files
    from drake_slip.scenarios import run_scenario, scenario
    from drake_slip.scripts import run_summary

    config = scenario(args.scenario, mu=args.mu, patch=args.patch)
    overrides = {}
    if args.duration is not None:
        overrides["duration"] = args.duration
    if args.step_model is not None:
        overrides["step_model"] = args.step_model
    policy_changes = {}
    if args.reaction_delay is not None:
        policy_changes["reaction_delay"] = args.reaction_delay
    if args.max_step is not None:
        policy_changes["max_step_length"] = args.max_step
    if args.no_recovery_steps:
        policy_changes["steps_enabled"] = False
    if args.policy is not None:
        policy_changes["strategy"] = args.policy
    if policy_changes:
        overrides["policy"] = dataclasses.replace(config.policy, **policy_changes)
    config = dataclasses.replace(config, **overrides)
    if args.realtime_rate <= 0:
        raise UsageError(f"--realtime-rate must be > 0, got {args.realtime_rate}")
    if args.meshcat and args.engine == "exact":
        raise UsageError("--meshcat needs --engine drake (the exact engine runs no Drake diagram to show live)")
    if args.model == "multibody" and args.engine == "exact":
        raise UsageError("--model multibody needs --engine drake (the exact engine is the LIPM's closed form)")
    if args.port is not None and not args.meshcat:
        raise UsageError("--port needs --meshcat (it is the port of the live Meshcat server)")
    _check_cost(config.duration, args)

    out = Path(args.out)
    replay, result_json = out / "replay.html", out / "result.json"
    figures = [out / name for name in plots.RUN_FIGURES]
    json_files = [result_json]
    if args.json_file and Path(args.json_file).resolve() != result_json.resolve():
        json_files.append(Path(args.json_file))
    check_writable([replay, *figures, *json_files], force=args.force)
    meshcat = _meshcat(args)
    if args.model == "multibody":
        from drake_slip.multibody.biped_builder import run_biped

        if args.meshcat:
            print(f"Meshcat (live): {meshcat.web_url()}", flush=True)
        result = run_biped(config, meshcat=meshcat, realtime_rate=args.realtime_rate if args.meshcat else 0.0)
        html = meshcat.StaticHtml()
    elif args.engine == "exact":
        from drake_slip.exact import run_exact
        from drake_slip.replay import replay_html

        result = run_exact(config)
        html = replay_html(result, meshcat)
    else:
        if args.meshcat:
            print(f"Meshcat (live): {meshcat.web_url()}", flush=True)
        result = run_scenario(config, meshcat=meshcat, realtime_rate=args.realtime_rate if args.meshcat else 0.0)
        html = meshcat.StaticHtml()
    # Everything rendered first, then written together: a failure writes none of them.
    files = {replay: html.encode("utf-8"), **{path: result.to_json().encode("utf-8") for path in json_files}}
    files.update({out / name: png for name, png in plots.run_figures(result).items()})
    written = write_files(files)
    print(run_summary(result))
    print("wrote " + ", ".join(str(p) for p in written))
    if args.meshcat:
        print(f"serving the replay at {meshcat.web_url()} (its time slider is under Open Controls); Ctrl-C to stop")
        while True:
            time.sleep(1.0)
    return 0


# What `simulate` costs per simulated second with its replay, measured on a 2-core machine and rounded in
# the user's favour (faster, smaller): (wall-clock s, bytes of logs and replay). Drake runs at 8-9x real
# time (README); the exact engine is faster, but the replay it draws from its logs costs about as much.
# The biped (--model multibody) walks at about 0.67x real time.
SIMULATE_COST = {"drake": (1.0 / 8.0, 5e5), "exact": (1.0 / 20.0, 5e5), "multibody": (1.0, 5e5)}
MAX_WALL, MAX_BYTES, NOTE_WALL = 3600.0, 4e9, 60.0  # [s], [B], [s]: refused above, a note above


def _check_cost(duration: float, args) -> None:
    """Refuse a --duration whose estimated cost is out of proportion, with the estimate; note a long one."""
    what = "--model multibody" if args.model == "multibody" else f"--engine {args.engine}"
    per_second, per_byte = SIMULATE_COST["multibody" if args.model == "multibody" else args.engine]
    wall = duration * per_second
    if args.meshcat:
        wall = max(wall, duration / args.realtime_rate)
    size = duration * per_byte
    estimate = f"about {_human_time(wall)} and {size / 1e9:.3g} GB of logs and replay"
    if not (wall <= MAX_WALL and size <= MAX_BYTES):
        raise UsageError(
            f"--duration {duration:g} s is out of proportion: simulate {what} would take {estimate} "
            f"(refused above {_human_time(MAX_WALL)} or {MAX_BYTES / 1e9:g} GB); give a shorter --duration"
        )
    if wall > NOTE_WALL:
        print(f"drake-slip: note: --duration {duration:g} s will take {estimate}", file=sys.stderr, flush=True)


def _human_time(seconds: float) -> str:
    for unit, size in (("years", 365.25 * 86400.0), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def _meshcat(args):
    """The Meshcat server of simulate (bound to localhost); a --port it cannot open is a refused command."""
    from drake_slip.systems.visualizer import make_local_meshcat

    try:
        return make_local_meshcat(port=args.port, quiet=not args.meshcat)
    except RuntimeError as e:
        if args.port is None:
            raise
        reason = str(e).strip().splitlines()[0] if str(e).strip() else "it is in use"
        raise UsageError(
            f"--port {args.port} cannot be opened ({reason}); choose another or leave --port out"
        ) from None


def _figures(args) -> int:
    from pathlib import Path

    from drake_slip import plots
    from drake_slip.outputs import check_writable

    p = _params(args)
    if not args.mu >= 0:
        raise UsageError(f"--mu must be >= 0, got {args.mu}")
    out = Path(args.out)
    check_writable([out / name for name in plots.PAPER_FIGURES], force=args.force)
    for path in plots.write_paper_figures(out, p=p, mu=args.mu):  # all rendered before any is written
        print(f"wrote {path}")
    return 0


def _diagram(args) -> int:
    from pathlib import Path

    from drake_slip.diagram import render_svg
    from drake_slip.outputs import check_writable, write_files
    from drake_slip.scenarios import DIAGRAM_CONFIGURATIONS, build_for, diagram_file_stem

    if args.all_dir is not None:  # named like the scripts beside them in diagrams/
        jobs = [(name, Path(args.all_dir) / f"{diagram_file_stem(name)}.svg") for name in DIAGRAM_CONFIGURATIONS]
    else:
        jobs = [(args.configuration, Path(args.out))]
    check_writable([path for _, path in jobs], force=args.force)
    svgs = {path: render_svg(build_for(DIAGRAM_CONFIGURATIONS[name])[0]) for name, path in jobs}
    for path in write_files(svgs):  # rendered first, then written together
        print(f"wrote {path}")
    return 0


def _drop_record(record: logging.LogRecord) -> bool:
    return False


def _sweep(args) -> int:
    from drake_slip import sweep

    if args.seed is not None and args.samples is None:
        raise UsageError("--seed needs --samples N (a grid has no randomness)")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    fields = {}
    for name in sweep.DIMENSIONS:
        text = getattr(args, name)
        if text is not None:
            flag = "--" + ("delay" if name == "reaction_delay" else name.replace("_", "-"))
            fields[name] = sweep.parse_values(text, name=flag, strings=name == "step_model")
    options = {"duration": args.duration, "chunk_size": args.chunk_size, "seed": args.seed}
    policies = sweep.parse_values(args.policy, name="--policy", strings=True)
    if args.model == "multibody":
        if args.scheduler is not None:
            raise UsageError("--model multibody runs on local processes (--workers), not on a Dask scheduler")
        if args.engine == "drake":
            raise UsageError("--model multibody compares the biped with the exact LIPM engine: leave out --engine")
        if args.chunk_size is not None:
            raise UsageError("--chunk-size: a --model multibody sweep has no chunks (it writes its table at the end)")
    spec = sweep.SweepSpec(
        **fields, **{k: v for k, v in options.items() if v is not None}, samples=args.samples,
        engine=args.engine or "exact", policies=policies, oracle=args.oracle,
    )  # fmt: skip
    if args.model == "multibody":
        return _multibody_sweep(spec, args)
    client = executor = None
    if args.scheduler is not None:
        try:
            from distributed import Client
        except ImportError:
            raise UsageError("--scheduler needs Dask: pip install 'drake-slip[dask]'") from None
        try:
            client = Client(args.scheduler, timeout=10)
        except (OSError, TimeoutError) as e:
            raise UsageError(f"cannot reach the Dask scheduler {args.scheduler}: {e}") from None
        executor = client.get_executor(pure=False)
    progress = sweep.ProgressBar(sys.stderr)
    # The client logs a lost scheduler (with tracebacks) from its own threads; we report it in one line.
    dask_handlers = logging.getLogger("distributed").handlers if client is not None else []
    for handler in dask_handlers:
        handler.addFilter(_drop_record)
    try:
        result = sweep.run_sweep(
            spec, args.out, executor=executor, workers=args.workers, force=args.force, progress=progress
        )
    except KeyboardInterrupt:
        progress.close()
        print("drake-slip: finished chunks are kept; rerun the same command to resume", file=sys.stderr)
        raise
    except sweep.ExecutorLost as e:
        what = f"lost the Dask scheduler {args.scheduler}" if client is not None else "the worker processes failed"
        raise UsageError(f"{what} ({e.cause}); finished chunks are kept: rerun the same command to resume") from None
    except sweep.SweepError as e:  # a busy --out: one line
        raise UsageError(str(e)) from None
    finally:
        progress.close()
        if client is not None:
            client.close()
        for handler in dask_handlers:
            handler.removeFilter(_drop_record)
    print(sweep.format_summary(result))
    return 0


MAX_MULTIBODY_WALL = 86400.0  # [s] a --model multibody sweep estimated to take longer is refused


def _multibody_sweep(spec, args) -> int:
    """sweep --model multibody: walking_crosscheck.run_walking_sweep over the spec's cases and policies."""
    from drake_slip import sweep
    from drake_slip.multibody.walking_crosscheck import format_walking_summary, run_walking_sweep

    cases = spec.cases()
    workers = args.workers or os.cpu_count() or 1
    simulated = sum(sweep.case_config(spec, case).duration for case in cases) * len(spec.policies)
    wall = simulated * SIMULATE_COST["multibody"][0] / min(workers, max(len(cases) * len(spec.policies), 1))
    estimate = f"about {_human_time(wall)} for {len(cases) * len(spec.policies)} biped walks on {workers} processes"
    if wall > MAX_MULTIBODY_WALL:
        raise UsageError(
            f"this --model multibody sweep is out of proportion: {estimate} (refused above "
            f"{_human_time(MAX_MULTIBODY_WALL)}); give fewer cases or policies"
        )
    if wall > NOTE_WALL:
        print(f"drake-slip: note: this sweep will take {estimate}", file=sys.stderr, flush=True)
    progress, done = sweep.ProgressBar(sys.stderr), [0]
    total = len(cases) * len(spec.policies)

    def one_more():
        done[0] += 1
        progress(done[0], total)

    try:
        target, rows = run_walking_sweep(
            spec, args.out, policies=spec.policies, workers=workers, force=args.force, progress=one_more
        )
    except sweep.SweepError as e:  # a busy --out: one line
        raise UsageError(str(e)) from None
    finally:
        progress.close()
    print(format_walking_summary(rows))
    print(f"wrote {target}")
    return 0


def main(argv=None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        return args.run(args)
    except (UsageError, ValueError, FileExistsError) as e:
        print(f"drake-slip: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("drake-slip: interrupted", file=sys.stderr)
        return 130
    except OSError as e:  # permission denied, disk full, a name too long: refused like any other command
        print(f"drake-slip: error: {e}", file=sys.stderr)
        return 2
    except SimulationError as e:  # the run itself went wrong, not the input
        print(f"drake-slip: simulation failed: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
