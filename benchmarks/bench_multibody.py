"""Real-time factor of the multibody walker (drake_slip.multibody) beside the LIPM diagram's.

Every row simulates the same standing slip: the ankle-only heel strike, (delta, delta_dot) =
(-0.30, 1.28) on mu = 0.16, the foot landing at 2 cm/s, under the unchanged RecoveryController
with recovery steps disabled (closed loop) or a constant CoP offset (open loop), for --duration
simulated seconds (it passes its reach ahead of the foot at about 0.97 s); the last rows walk the
nominal gait for the same time, on stage two's biped (two feet, physical heel strikes) and in the
LIPM diagram. Each figure is the median over --repeats of
one whole run (diagram build, simulation and result), as simulated s / wall s. The ratio rows
divide two rows' wall medians measured in this same run. No targets: the figures are printed for
comparison.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from drake_slip.exact import run_exact
from drake_slip.multibody import ContactSettings, run_biped, run_multibody
from drake_slip.multibody.crosscheck import standing_config
from drake_slip.scenarios import run_scenario, scenario

SLIDING_START = (0.0, 1.28, 0.3, 0.02)


def _median_wall(run, config, repeats: int) -> float:
    run(config)  # warm-up: imports, first-call costs
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(config)
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per row [-] (5)")
    parser.add_argument("--duration", type=float, default=0.9, help="simulated time per run [s] (0.9)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    if not args.duration > 0:
        parser.error("--duration must be > 0 [s]")
    closed = standing_config(0.16, None, initial_state=SLIDING_START, duration=args.duration)
    opened = standing_config(0.16, 0.05, initial_state=SLIDING_START, duration=args.duration)
    fine = ContactSettings(time_step=5e-4)
    walk = scenario("walking", duration=args.duration)
    rows = [
        ("multibody walker, closed loop, h = 1 ms", lambda c: run_multibody(c), closed),
        ("multibody walker, closed loop, h = 0.5 ms", lambda c: run_multibody(c, contact=fine), closed),
        ("multibody walker, open loop, h = 1 ms", lambda c: run_multibody(c), opened),
        ("LIPM diagram (run_scenario), closed loop", run_scenario, closed),
        ("LIPM exact engine (run_exact), closed loop", run_exact, closed),
        ("biped walker, walking, h = 1 ms", run_biped, walk),
        ("LIPM diagram (run_scenario), walking", run_scenario, walk),
    ]
    print(f"bench_multibody: median of {args.repeats} runs of {args.duration:g} simulated s; RTF = simulated / wall s")
    print(f"{'benchmark (median)':<44}  {'RTF':>8}  {'wall [s]':>8}")
    print("-" * 64)
    walls = {}
    for label, run, config in rows:
        walls[label] = _median_wall(run, config, args.repeats)
        print(f"{label:<44}  {args.duration / walls[label]:8.2f}  {walls[label]:8.4f}")
    multibody = walls[rows[0][0]]
    for label, other in (("LIPM / multibody (diagram wall ratio)", rows[3][0]),
                         ("LIPM exact / multibody (wall ratio)", rows[4][0])):  # fmt: skip
        print(f"{label:<44}  {multibody / walls[other]:8.2f}")
    print(f"{'LIPM / biped, walking (diagram wall ratio)':<44}  {walls[rows[5][0]] / walls[rows[6][0]]:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
