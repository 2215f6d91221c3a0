"""Interactive Meshcat: sliders for the patch friction and u_max; each change re-runs the scenario.

Open the printed URL, expand "Open Controls" and move a slider: the scenario is simulated again
with the new values, the phase-plane regions are redrawn for them, and the run replays at real
time (the recording stays loaded, so the time slider scrubs it). Press "Stop" to quit.

Run: python examples/interactive_meshcat.py [--scenario paper-example] [--port 7000]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

from drake_slip.labels import spelling
from drake_slip.scenarios import SCENARIOS, run_scenario, scenario
from drake_slip.scripts import run_summary
from drake_slip.systems.visualizer import make_local_meshcat


def rerun(name: str, mu_patch: float, u_max: float, meshcat, duration: float | None, realtime_rate: float):
    """Run scenario `name` with its patch's friction set to mu_patch [-] (the ground's, if it has no
    patch) and u_max [m]."""
    config = scenario(name)
    if config.terrain.patches:
        config = scenario(name, mu=mu_patch)
    else:
        config = dataclasses.replace(config, terrain=dataclasses.replace(config.terrain, mu=mu_patch))
    config = dataclasses.replace(
        config, params=dataclasses.replace(config.params, u_max=u_max), duration=duration or config.duration
    )
    return run_scenario(config, meshcat=meshcat, realtime_rate=realtime_rate)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--scenario", default="paper-example", type=spelling, choices=list(SCENARIOS), help="scenario to explore"
    )
    parser.add_argument("--port", type=int, default=None, help="Meshcat port (default: the first free from 7000)")
    parser.add_argument("--duration", type=float, default=None, help="simulated time per run [s]")
    parser.add_argument("--realtime-rate", type=float, default=1.0, help="playback speed of each run [-]")
    parser.add_argument("--runs", type=int, default=None, help="stop after this many runs (default: until Stop)")
    args = parser.parse_args(argv)

    meshcat = make_local_meshcat(port=args.port)
    config = scenario(args.scenario)
    mu0 = config.terrain.patches[0][2] if config.terrain.patches else config.terrain.mu
    meshcat.AddSlider("patch mu", 0.0, 0.8, 0.01, mu0)
    meshcat.AddSlider("u_max [m]", 0.0, 0.12, 0.005, config.params.u_max)
    meshcat.AddButton("Stop")
    print(f"Meshcat: {meshcat.web_url()} (Open Controls: sliders 'patch mu' and 'u_max [m]', button 'Stop')")
    shown, runs = None, 0
    while meshcat.GetButtonClicks("Stop") == 0 and (args.runs is None or runs < args.runs):
        values = (meshcat.GetSliderValue("patch mu"), meshcat.GetSliderValue("u_max [m]"))
        if values != shown:
            result = rerun(args.scenario, *values, meshcat, args.duration, args.realtime_rate)
            shown, runs = values, runs + 1
            print(f"patch mu = {values[0]:.2f}, u_max = {values[1]:.3f} m: {run_summary(result)}")
        else:
            time.sleep(0.1)
    meshcat.DeleteAddedControls()
    return 0


if __name__ == "__main__":
    sys.exit(main())
