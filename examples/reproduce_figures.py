"""Reproduce the paper's figures: Figs. 2-5 from the closed forms, and a Fig. 6-like panel (time
histories and phase-plane path) from a simulated paper-example run.

Run: python examples/reproduce_figures.py [--out DIR] [--mu 0.15] [--short]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from drake_slip import plots
from drake_slip.scenarios import run_scenario


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="drake_slip_out/paper_figures", help="output folder")
    parser.add_argument("--mu", type=float, default=0.15, help="friction coefficient of Figs. 2-5 [-]")
    parser.add_argument("--short", action="store_true", help="a 2 s paper-example run for Fig. 6 (for tests)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    written = plots.write_paper_figures(out, mu=args.mu)
    result = run_scenario("paper-example", duration=2.0 if args.short else 6.0)
    written += plots.write_run_figures(result, out / "fig6_paper_example")
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
