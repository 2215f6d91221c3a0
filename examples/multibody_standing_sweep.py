"""Stage one of "does the LIPM's verdict hold for a rigid-body walker?": a standing sweep over mu and u_r.

Each case stands the walker on one foot from the nominal heel strike, (delta, delta_dot) =
(-0.30, 1.28), on uniform ground of friction mu under a constant CoP offset u_r, and simulates it
in the LIPM (the exact engine) and in the multibody walker (Drake's MultibodyPlant, the foot's
slip from its contact model). It compares, per case, the outcome (falls backward, falls forward
past the foot, or stands), the slides paired in order (onset and end times, distances) and
whether they agree within 5 ms and 5 % (drake_slip.multibody.crosscheck). Writes the rows as a
CSV table and prints the counts and every disagreement.

`--model biped` runs the same grid on stage two's two-footed walker (the other foot hovering).

Run: python examples/multibody_standing_sweep.py [--short] [--out DIR] [--workers N] [--model walker|biped]
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path

from tqdm import tqdm

from drake_slip.multibody.crosscheck import MODELS, spreads, standing_sweep, summarize, sweep_grid
from drake_slip.multibody.walker import ContactSettings
from drake_slip.outputs import atomic_write_text, check_writable

COLUMNS = (
    "mu", "u_r", "outcome_lipm", "outcome_multibody", "same_outcome", "slides_lipm", "slides_multibody",
    "blips_lipm", "blips_multibody", "same_slides", "max_onset_difference", "max_end_difference",
    "max_distance_difference", "first_slide_lipm", "first_slide_multibody", "end_time_lipm", "end_time_multibody",
    "passes_foot_lipm", "passes_foot_multibody", "agrees",
)  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n-mu", type=int, default=20, help="frictions in [mu-min, mu-max] [-] (20)")
    parser.add_argument("--n-u", type=int, default=10, help="CoP offsets in [-u_max, u_max] [-] (10)")
    parser.add_argument("--mu-min", type=float, default=0.05, help="lowest friction coefficient [-] (0.05)")
    parser.add_argument("--mu-max", type=float, default=0.30, help="highest friction coefficient [-] (0.30)")
    parser.add_argument("--duration", type=float, default=1.5, help="simulated time per case [s] (1.5)")
    parser.add_argument("--time-step", type=float, default=1e-3, help="the multibody plant's time step [s] (1e-3)")
    parser.add_argument("--workers", type=int, default=1, help="processes [-] (1)")
    parser.add_argument(
        "--model", choices=MODELS, default="walker", help="walker: stage one's; biped: stage two's, the other foot up"
    )
    parser.add_argument("--short", action="store_true", help="a 2 x 2 grid of 0.4 s cases (for tests)")
    parser.add_argument(
        "--out", default="drake_slip_out/multibody_standing_sweep", help="output folder (default %(default)s)"
    )
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    args = parser.parse_args(argv)
    n_mu, n_u, duration = (2, 2, 0.4) if args.short else (args.n_mu, args.n_u, args.duration)
    if n_mu < 1 or n_u < 1:
        parser.error(f"--n-mu and --n-u must be >= 1, got {n_mu}, {n_u}")
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    target = Path(args.out) / "standing_sweep.csv"
    try:
        check_writable([target], force=args.force)
        contact = ContactSettings(time_step=args.time_step)
        cases = sweep_grid(n_mu, n_u, mu_range=(args.mu_min, args.mu_max))
        rows = []
        # Progress per case on a terminal (nothing elsewhere); with workers, a few cases per worker at a time.
        batch = 1 if args.workers == 1 else 4 * args.workers
        with tqdm(total=len(cases), desc="standing sweep", unit="case", disable=None) as bar:
            for i in range(0, len(cases), batch):
                part = cases[i : i + batch]
                rows += standing_sweep(part, duration=duration, workers=args.workers, model=args.model, contact=contact)
                bar.update(len(part))
    except (FileExistsError, ValueError) as e:
        parser.error(str(e))
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(target, text.getvalue())
    counts = summarize(rows)
    n = counts["cases"]
    for key, value in counts.items():
        print(f"{key:<28} {value:>5} / {n}  ({100.0 * value / n:5.1f} %)")
    d = spreads(rows)
    onset = (1e3 * d["onset_median"], 1e3 * d["onset_p95"])
    distance = (100 * d["distance_median"], 100 * d["distance_p95"])
    print(
        f"onset difference: median {onset[0]:.2f} ms, p95 {onset[1]:.2f} ms; slide distance difference: median "
        f"{distance[0]:.2f} %, p95 {distance[1]:.2f} %"
    )
    for r in rows:
        if not r["agrees"]:
            print(
                f"disagrees: mu={r['mu']:.4f} u_r={r['u_r']:+.4f}  {r['outcome_lipm']} / {r['outcome_multibody']}, "
                f"slides {r['slides_lipm']} / {r['slides_multibody']}, onset {1e3 * r['max_onset_difference']:.2f} ms, "
                f"end {1e3 * r['max_end_difference']:.2f} ms, distance {100 * r['max_distance_difference']:.2f} %, "
                f"first slide {1e3 * r['first_slide_lipm']:.2f} / {1e3 * r['first_slide_multibody']:.2f} mm"
            )
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
