"""Reproduce the paper's figures: Figs. 2-5 from the closed forms, and a Fig. 6-like panel (time
histories and phase-plane path) from a simulated paper-example run.

Writes the PNGs into --out (default drake_slip_out/reproduce_figures; Fig. 6 into its
fig6_paper_example/), never over existing files without --force.

Run: python examples/reproduce_figures.py [--out DIR] [--mu 0.15] [--short] [--force]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from drake_slip import plots
from drake_slip.outputs import check_writable, write_files
from drake_slip.scenarios import run_scenario


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="drake_slip_out/reproduce_figures", help="output folder (default %(default)s)")
    parser.add_argument("--mu", type=float, default=0.15, help="friction coefficient of Figs. 2-5 [-] (default 0.15)")
    parser.add_argument("--short", action="store_true", help="a 2 s paper-example run for Fig. 6 (for tests)")
    parser.add_argument("--force", action="store_true", help="overwrite existing figures")
    args = parser.parse_args(argv)
    out = Path(args.out)
    fig6 = out / "fig6_paper_example"
    try:
        targets = [*(out / n for n in plots.PAPER_FIGURES), *(fig6 / n for n in plots.RUN_FIGURES)]
        check_writable(targets, force=args.force)
        files = {out / name: png for name, png in plots.paper_figures(mu=args.mu).items()}
    except (FileExistsError, ValueError) as e:
        parser.error(str(e))
    result = run_scenario("paper-example", duration=2.0 if args.short else 6.0)
    files.update({fig6 / name: png for name, png in plots.run_figures(result).items()})
    for path in write_files(files):  # all rendered first, then written together
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
