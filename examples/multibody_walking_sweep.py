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
import sys

from tqdm import tqdm

from drake_slip.multibody.walking_crosscheck import format_walking_summary, run_walking_sweep, walking_spec
from drake_slip.policy import STRATEGIES
from drake_slip.sweep import SweepError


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
    try:
        spec = walking_spec(n_mu, n_delay, duration=duration)
        # Progress per case on a terminal (nothing elsewhere).
        with tqdm(total=len(spec.cases()) * len(policies), desc="walking sweep", unit="case", disable=None) as bar:
            target, rows = run_walking_sweep(spec, args.out, policies=policies, workers=args.workers, force=args.force,
                                             progress=lambda: bar.update(1))  # fmt: skip
    except (FileExistsError, ValueError, SweepError) as e:  # SweepError: --out is in use by another run
        parser.error(str(e))
    print(format_walking_summary(rows))
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
