"""Where does the forward-slip verdict hold? The (delta, delta_dot) map for a few foot speeds.

The slip-mode regions assume the slip persists; a slow slide ends (the foot sticks) and the
normal-mode physics takes over. Red cells: the slip-mode label differs from the hybrid model's
outcome (drake_slip.verdict, the exact hybrid engine). docs/model.md §1 lists such S8 states.

Writes slip_verdict_map.png into --out (default drake_slip_out/slip_verdict_map), never over an
existing file without --force.

Run: python examples/slip_verdict_map.py [--out DIR] [--mu 0.15] [--short] [--force]
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

from drake_slip import WalkerParams, plots
from drake_slip.outputs import check_writable, write_files

SPEEDS = (0.1, 0.3, 0.6)  # foot speeds at the state [m/s]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="drake_slip_out/slip_verdict_map", help="output folder (default %(default)s)")
    parser.add_argument("--mu", type=float, default=0.15, help="friction coefficient [-]")
    parser.add_argument("--n", type=int, default=25, help="grid points per axis [-]")
    parser.add_argument("--short", action="store_true", help="a 6 x 6 grid (for tests)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing map")
    args = parser.parse_args(argv)
    target = Path(args.out) / "slip_verdict_map.png"
    try:
        check_writable([target], force=args.force)
    except (FileExistsError, ValueError) as e:
        parser.error(str(e))
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.0 * len(SPEEDS), 4.6), layout="constrained")
    axes = fig.subplots(1, len(SPEEDS))
    for ax, speed in zip(axes, SPEEDS, strict=True):
        plots.plot_slip_verdict(
            WalkerParams(), args.mu, speed, ax=ax, n=6 if args.short else args.n, legend=ax is axes[0]
        )
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=130)
    (path,) = write_files({target: buffer.getvalue()})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
