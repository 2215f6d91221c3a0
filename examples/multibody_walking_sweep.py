"""Stage two of "does the LIPM's verdict hold for a rigid-body walker?": a walking sweep on the biped.

Each case walks the paper-example gait onto a slippery patch (drake_slip.sweep.case_config: the
patch under the third foothold) with a patch friction mu and a reaction delay from a grid, at_rest
steps, and compares, per case, four verdicts of the LIPM with the outcome of the rigid-body biped
(drake_slip.multibody.biped_builder.run_biped: Drake's MultibodyPlant, its slips from the contact
model, its steps a swing foot set down): the paper's closed form at the LIPM's slip onset, the
LIPM's simulation, the oracle at the LIPM's slip onset, and the LIPM simulated again with the
biped's swing time added to the reaction delay, and the LIPM from the biped's own state at the
patch (drake_slip.multibody.walking_crosscheck). It also compares the first slides' onsets and
distances. Writes the rows as a CSV table, prints the counts
and every case where the LIPM's simulation and the biped disagree.

Run: python examples/multibody_walking_sweep.py [--short] [--out DIR] [--workers N] [--policy paper,hybrid]
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path

from tqdm import tqdm

from drake_slip.multibody.walking_crosscheck import summarize_walking, walking_spec, walking_sweep
from drake_slip.outputs import atomic_write_text, check_writable
from drake_slip.policy import STRATEGIES

COLUMNS = (
    "case", "mu", "reaction_delay", "step_model", "policy", "closed_form_recovers", "outcome_lipm",
    "oracle_recoverable", "oracle_recoverable_2", "outcome_lipm_delayed", "outcome_lipm_same_start", "outcome_biped",
    "agree_closed_form", "agree_lipm", "agree_oracle", "agree_lipm_delayed", "agree_lipm_same_start", "swing_time",
    "recovery_steps_lipm", "recovery_steps_biped", "slip_t_lipm", "slip_t_biped", "onset_difference",
    "first_slide_lipm", "first_slide_biped", "first_slide_end_lipm", "first_slide_end_biped", "slide_difference",
    "first_slide_lipm_same_start", "slide_difference_same_start", "termination_biped",
)  # fmt: skip


VERDICTS = (
    ("agree_closed_form", "closed form (at the LIPM's onset)"),
    ("agree_lipm", "LIPM simulation"),
    ("agree_oracle", "oracle (at the LIPM's onset)"),
    ("agree_lipm_delayed", "LIPM simulation, swing-delayed"),
    ("agree_lipm_same_start", "LIPM from the biped's patch state"),
)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n-mu", type=int, default=10, help="patch frictions in [0.02, 0.20] [-] (10)")
    parser.add_argument("--n-delay", type=int, default=10, help="reaction delays in [0, 0.27] s [-] (10)")
    parser.add_argument("--duration", type=float, default=2.5, help="simulated time after the patch heel strike [s]")
    parser.add_argument("--policy", default="paper", help="paper and/or hybrid, comma-separated (paper)")
    parser.add_argument("--workers", type=int, default=1, help="processes [-] (1)")
    parser.add_argument("--short", action="store_true", help="one case (mu 0.10, no delay), 0.5 s after the patch")
    parser.add_argument(
        "--out", default="drake_slip_out/multibody_walking_sweep", help="output folder (default %(default)s)"
    )
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    args = parser.parse_args(argv)
    n_mu, n_delay, duration = (1, 1, 0.5) if args.short else (args.n_mu, args.n_delay, args.duration)
    policies = tuple(p.strip() for p in args.policy.split(","))
    if any(p not in STRATEGIES for p in policies):
        parser.error(f"--policy must be among {', '.join(STRATEGIES)}, got {args.policy!r}")
    if n_mu < 1 or n_delay < 1 or args.workers < 1:
        parser.error(f"--n-mu, --n-delay and --workers must be >= 1, got {n_mu}, {n_delay}, {args.workers}")
    target = Path(args.out) / "walking_sweep.csv"
    try:
        check_writable([target], force=args.force)
        spec = walking_spec(n_mu, n_delay, duration=duration)
        total = len(spec.cases()) * len(policies)
        # Progress per case on a terminal (nothing elsewhere).
        with tqdm(total=total, desc="walking sweep", unit="case", disable=None) as bar:
            rows = walking_sweep(spec, policies=policies, workers=args.workers, progress=lambda: bar.update(1))
    except (FileExistsError, ValueError) as e:
        parser.error(str(e))
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(target, text.getvalue())
    for policy in policies:
        mine = [r for r in rows if r["policy"] == policy]
        s = summarize_walking(mine)
        n = s["cases"]
        print(f"policy {policy}: {n} cases; the biped fell in {s['biped_fell']}, the LIPM in {s['lipm_fell']}")
        for key, label in VERDICTS:
            print(f"  {label:<36} agrees with the biped {s[key]:>4} / {n}  ({100.0 * s[key] / n:5.1f} %)")
        (m, p95, mx), (sm, sp95, smx) = s["onset_difference"], s["slide_difference"]
        print(f"  first slip onset difference: median {1e3 * m:.2f} ms, p95 {1e3 * p95:.2f} ms, max {1e3 * mx:.2f} ms")
        print(f"  first slide distance difference ({s['slides_compared']} slides ended by a slip end in both): "
              f"median {100 * sm:.2f} %, p95 {100 * sp95:.2f} %, max {100 * smx:.2f} %")  # fmt: skip
        sm, sp95, smx = s["slide_difference_same_start"]
        print(f"  ... against the LIPM from the biped's patch state ({s['slides_compared_same_start']} slides): "
              f"median {100 * sm:.2f} %, p95 {100 * sp95:.2f} %, max {100 * smx:.2f} %")  # fmt: skip
        for r in mine:
            if not r["agree_lipm"]:
                print(f"  LIPM and biped disagree: mu={r['mu']:.3f} delay={r['reaction_delay']:.3f} s: LIPM "
                      f"{r['outcome_lipm']} ({r['recovery_steps_lipm']} steps), biped {r['outcome_biped']} "
                      f"({r['recovery_steps_biped']} steps, swing {1e3 * r['swing_time']:.0f} ms), swing-delayed LIPM "
                      f"{r['outcome_lipm_delayed']}, oracle recoverable: {r['oracle_recoverable']}")  # fmt: skip
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
