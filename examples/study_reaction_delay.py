"""A small study: does the walker recover from the paper-example slip, by patch friction and
reaction delay, with a limited recovery step? Simulated (Drake) against the closed-form prediction.

For each (mu, delay) the Drake diagram runs paper-example with that patch friction, reaction
delay and a maximum recovery step; the prediction is analysis.one_step_recoverable for the state
at slip onset, with u_max applied during the delay (docs/model.md §3.7). Writes a CSV table and a map.

The prediction assumes the slip persists (the slip-mode regions do; docs/model.md §1, caveat). Where
the simulation recovers although the prediction says a single step cannot, the foot stopped
sliding in time and the normal-mode verdict took over: exactly the gap that study shows.

Writes reaction_delay.csv and reaction_delay.png into --out (default drake_slip_out/study_reaction_delay),
never over existing files without --force.

Run: python examples/study_reaction_delay.py [--short] [--out DIR] [--force]
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drake_slip import Mode, analysis
from drake_slip.outputs import check_writable, write_files
from drake_slip.params import Terrain
from drake_slip.policy import RecoveryPolicy
from drake_slip.scenarios import run_scenario, scenario

MAX_STEP = 0.3  # longest recovery step [m]


def run_case(mu: float, delay: float, duration: float) -> dict:
    """Simulate one case and predict it; returns one row of the table."""
    base = scenario("paper-example")
    terrain = Terrain(mu=base.terrain.mu, patches=tuple((a, b, mu) for a, b, _ in base.terrain.patches))
    policy = RecoveryPolicy(reaction_delay=delay, max_step_length=MAX_STEP)
    result = run_scenario(dataclasses.replace(base, terrain=terrain, policy=policy, duration=duration))
    onset = result.events_of("slip_onset")[0]["after"]
    p = base.params
    predicted = analysis.one_step_recoverable(
        onset["delta"],
        onset["delta_dot"],
        p,
        Mode.SLIP_FORWARD,
        mu,
        delay=delay,
        max_step=MAX_STEP - policy.step_margin,
        u_r=p.u_max,
    )
    return {
        "mu": mu,
        "delay": delay,
        "outcome": result.outcome,
        "predicted_recoverable": predicted,
        "recovery_steps": result.summary["recovery_steps"],
    }


def render_map(rows: list[dict]) -> bytes:
    """The map (PNG bytes): simulated outcome by patch friction and delay, with the prediction marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mus = sorted({r["mu"] for r in rows})
    delays = sorted({r["delay"] for r in rows})
    grid = np.array(
        [[next(r for r in rows if r["mu"] == m and r["delay"] == d)["outcome"] != "fell" for m in mus] for d in delays],
        dtype=float,
    )
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    ax.pcolormesh(mus, delays, grid, cmap="RdYlGn", vmin=0, vmax=1, shading="nearest")
    for r in rows:
        ax.plot(r["mu"], r["delay"], "k^" if r["predicted_recoverable"] else "kx", ms=6)
    ax.set_xlabel("patch friction mu [-]")
    ax.set_ylabel("reaction delay [s]")
    ax.set_title(
        f"simulated: green recovered, red fell\npredicted: ^ one step recovers, x it cannot (step <= {MAX_STEP} m)",
        fontsize=9,
    )
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--short", action="store_true", help="a 2 x 2 grid of 2.5 s runs (for tests)")
    parser.add_argument(
        "--out", default="drake_slip_out/study_reaction_delay", help="output folder (default %(default)s)"
    )
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    args = parser.parse_args(argv)
    out = Path(args.out)
    targets = [out / "reaction_delay.csv", out / "reaction_delay.png"]
    try:
        check_writable(targets, force=args.force)
    except (FileExistsError, ValueError) as e:
        parser.error(str(e))
    if args.short:
        mus, delays, duration = [0.06, 0.12], [0.0, 0.2], 2.5
    else:
        mus, delays, duration = [0.04, 0.06, 0.08, 0.10, 0.12, 0.14], [0.0, 0.05, 0.1, 0.15, 0.2, 0.25], 4.0
    cases = [(mu, delay) for mu in mus for delay in delays]
    # one case per update on a terminal, nothing elsewhere (disable=None)
    rows = [run_case(mu, delay, duration) for mu, delay in tqdm(cases, desc="study", unit="case", disable=None)]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_files({targets[0]: text.getvalue().encode("utf-8"), targets[1]: render_map(rows)})
    agree = sum((r["outcome"] != "fell") == r["predicted_recoverable"] for r in rows)
    for r in rows:
        print(
            f"mu {r['mu']:.2f}  delay {r['delay']:.2f} s  {r['outcome']:9s}  predicted "
            f"{'recoverable' if r['predicted_recoverable'] else 'falls'}"
        )
    print(f"prediction agrees with the simulation in {agree} of {len(rows)} cases; wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
