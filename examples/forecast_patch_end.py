"""When and where must the recovery step land, by how much slippery ground is left ahead?

The paper-example heel strike (delta = -0.30 m, delta_dot = +1.28 m/s, the new foot at rest)
lands on a patch of friction --mu and slips forward, fall-prone. For each distance from the heel
to the patch's end, forecast.forecast_first_step gives the controller's first recovery step
(reaction delay --delay, feet landing at rest). A long patch keeps the slide going and the step
comes a delay after the onset; a short one lets the foot slide onto grippy ground (mu = 0.8),
where it soon sticks and the delay clock starts again: the step comes later and must be longer.
Very little patch ahead and the foot stops so soon that the ankle alone may do (no step: a gap in
the curves). Just short of the long-patch regime the foot reaches the grippy ground so fast that
the slip-mode verdict there says stable, the controller's clock stops, and the walker falls
before it steps again (marked x): a limit of reacting to the persisting-slip verdict. The paper's
closed form (docs/model.md §3.7, the slip persists) gives the long-patch answer for all.

Writes forecast_patch_end.csv and forecast_patch_end.png into --out.

Run: python examples/forecast_patch_end.py [--short] [--out DIR] [--mu MU] [--delay S]
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path

import numpy as np

from drake_slip.forecast import forecast_first_step
from drake_slip.outputs import atomic_write_bytes, atomic_write_text, check_writable
from drake_slip.params import Terrain
from drake_slip.policy import RecoveryPolicy
from drake_slip.scenarios import ScenarioConfig

HEEL_STRIKE = (-0.30, 1.2783)  # (delta [m], delta_dot [m/s]) of the paper-example's heel strikes
GROUND_MU = 0.8
MAX_STEP = 0.46  # [m] drawn for reference


def forecast_row(patch_end: float, mu: float, delay: float) -> dict:
    """The first recovery step with the patch ending patch_end [m] ahead of the heel (inf: never)."""
    delta, delta_dot = HEEL_STRIKE
    patches = () if patch_end == np.inf else ((-10.0, patch_end, mu),)
    config = ScenarioConfig(
        name="forecast-patch-end",
        description="a heel strike on a slippery patch of a given length ahead",
        terrain=Terrain(mu=GROUND_MU if patches else mu, patches=patches),
        gait=None,
        initial_state=(delta, delta_dot, 0.0, 0.0),
        policy=RecoveryPolicy(reaction_delay=delay),
        step_model="at-rest",
    )
    f = forecast_first_step(config, 0.0, config.initial_state, "slip-forward")
    return {
        "patch_end": patch_end,
        "step_needed": f.needed,
        "fell_first": f.fell,
        "step_t": f.t,
        "step_length": f.length,
        "slip_ended": f.slip_ended,
        "left_patch": f.edges_crossed > 0,
    }


def write_figure(rows: list[dict], persisting: dict, path: Path, mu: float, delay: float) -> None:
    from matplotlib.figure import Figure

    ends = np.array([r["patch_end"] for r in rows])
    fig = Figure(figsize=(6.4, 5.2), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    left = np.array([r["left_patch"] for r in rows])
    for ax, key, label in ((top, "step_t", "step time after the onset [s]"), (bottom, "step_length", "step [m]")):
        y = np.array([r[key] for r in rows])
        ax.plot(ends, y, "-", color="0.3", lw=1.2)
        ax.plot(ends[left], y[left], "o", ms=4, color="tab:red", label="the foot slides off the patch first")
        ax.plot(ends[~left], y[~left], "o", ms=4, color="tab:green", label="the slide stays on the patch")
        ax.axhline(persisting[key], ls="--", color="black", lw=1, label="the slip persists (endless patch)")
        ax.set_ylabel(label)
    bottom.axhline(MAX_STEP, ls=":", color="tab:blue", lw=1.2, label=f"a {MAX_STEP} m step limit")
    fell = np.array([r["fell_first"] for r in rows])
    bottom.plot(ends[fell], np.zeros(fell.sum()), "x", ms=6, color="black", label="falls before the step is due")
    bottom.plot([], [], " ", label="other gaps: no recovery step is needed")
    bottom.set_xlabel("slippery ground left ahead of the heel [m]")
    top.legend(*bottom.get_legend_handles_labels(), fontsize=7.5, loc="center right")  # the empty corner
    title = f"first recovery step after a heel strike on a mu = {mu} patch (delay {delay} s, feet land at rest)"
    top.set_title(title, fontsize=9)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=130)
    atomic_write_bytes(path, buffer.getvalue())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--short", action="store_true", help="6 patch lengths (for tests)")
    parser.add_argument(
        "--out", default="drake_slip_out/forecast_patch_end", help="output folder (default %(default)s)"
    )
    parser.add_argument("--mu", type=float, default=0.064, help="patch friction [-] (default 0.064)")
    parser.add_argument("--delay", type=float, default=0.19, help="reaction delay [s] (default 0.19)")
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    args = parser.parse_args(argv)
    out = Path(args.out)
    targets = [out / "forecast_patch_end.csv", out / "forecast_patch_end.png"]
    try:
        check_writable(targets, force=args.force)
        ends = np.linspace(0.05, 1.2, 6 if args.short else 47)
        rows = [forecast_row(float(e), args.mu, args.delay) for e in ends]
        persisting = forecast_row(np.inf, args.mu, args.delay)
    except (FileExistsError, ValueError) as e:
        parser.error(str(e))
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(targets[0], text.getvalue())
    write_figure(rows, persisting, targets[1], args.mu, args.delay)
    for r in [*rows, persisting]:
        head = f"{r['patch_end']:.3f} m of patch" if r["patch_end"] < np.inf else "endless patch"
        where = "slides off the patch" if r["left_patch"] else "stays on the patch"
        step = (
            f"step at {r['step_t']:.3f} s, {r['step_length']:.3f} m"
            if r["step_needed"]
            else ("falls before the step is due" if r["fell_first"] else "no step needed")
        )
        print(f"{head}: {step}; {where}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
