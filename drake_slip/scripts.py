"""What the runnable scripts share: the body of diagrams/ (one script per diagram configuration)
and the one-line, human-readable summary of a run that they, the examples and `drake-slip simulate`
print."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path


def run_summary(result) -> str:
    """One line saying what a run did, in words that fit its configuration: a walker with a gait
    walks and recovers; one standing with the controller recovers; an open-loop plant (a constant
    ankle input, no controller) neither walks nor recovers: it slides or falls."""
    config, s = result.config, result.summary
    fall = next((e for e in reversed(result.events) if e["kind"] == "fall"), None)
    slips = _count(s["slips"], "slip")
    x0 = config.start()
    x_end = result.logs["state"][1][:, -1]
    if config.constant_ankle is not None:
        what = f"open loop (constant u_r = {config.constant_ankle:+.3f} m, no controller): " + (
            f"fell at t = {fall['t']:.3f} s" if fall else f"did not fall in {s['duration']:.3f} s"
        )
        did = f"{slips}; the CoM moved {x_end[0] - x0[0]:+.2f} m, the foot {x_end[2] - x0[2]:+.2f} m"
    else:
        outcome = {
            "fell": f"fell at t = {fall['t']:.3f} s" if fall else "fell",
            "recovered": f"recovered (slipped, did not fall) in {s['duration']:.3f} s",
            "walking": f"walked without slipping for {s['duration']:.3f} s",
        }[result.outcome]
        recovery = _count(s["recovery_steps"], "recovery step")
        if config.gait is None:
            what = f"standing (no gait), {outcome.replace('walked without slipping', 'stood without slipping')}"
            did = f"{recovery}, {slips}; the CoM moved {s['distance_walked']:+.2f} m"
        else:
            what = outcome
            did = f"{_count(s['steps'], 'step')} ({recovery}), {slips}, {s['distance_walked']:.2f} m walked"
    return f"{result.scenario}: {what}: {did}; {result.termination}"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'s' * (n != 1)}"


def diagram_script_main(configuration: str, description: str, argv=None) -> int:
    """Simulate one of scenarios.DIAGRAM_CONFIGURATIONS and write result.json, replay.html and
    (with --svg) the Graphviz picture of its Diagram into --out."""
    from drake_slip.diagram import render_svg
    from drake_slip.outputs import check_writable, write_files
    from drake_slip.scenarios import (
        DIAGRAM_CONFIGURATIONS,
        build_for,
        diagram_configuration,
        diagram_file_stem,
        run_scenario,
    )
    from drake_slip.systems.visualizer import make_local_meshcat

    configuration = diagram_configuration(configuration)
    config = DIAGRAM_CONFIGURATIONS[configuration]
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument(
        "--duration", type=float, default=config.duration, help="simulated time [s] (default %(default)s)"
    )
    parser.add_argument("--short", action="store_true", help="a 0.3 s run (for tests)")
    folder = f"drake_slip_out/{diagram_file_stem(configuration)}"
    parser.add_argument("--out", default=folder, help="output folder (default %(default)s)")
    parser.add_argument("--svg", action="store_true", help="also write the Diagram's Graphviz picture (needs dot)")
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    args = parser.parse_args(argv)
    duration = 0.3 if args.short else args.duration
    if not duration > 0:
        parser.error(f"--duration must be > 0 [s], got {duration}")
    out = Path(args.out)
    targets = [out / "result.json", out / "replay.html"] + ([out / "diagram.svg"] if args.svg else [])
    try:
        check_writable(targets, force=args.force)
    except FileExistsError as e:
        parser.error(str(e))
    meshcat = make_local_meshcat()
    result = run_scenario(dataclasses.replace(config, duration=duration), meshcat=meshcat)
    files = {targets[0]: result.to_json().encode("utf-8"), targets[1]: meshcat.StaticHtml().encode("utf-8")}
    if args.svg:
        files[targets[2]] = render_svg(build_for(config)[0])
    write_files(files)  # all rendered first, then written together: a failure writes none
    print(run_summary(result))
    print(f"wrote {', '.join(map(str, targets))}")
    return 0
