"""The README's pictures, made by the project's own commands: a frame of the paper-example replay
(headless Chromium) and the Fig. 4 reproduction.

Run: python examples/readme_images.py [--out docs]   (needs chromium: apt-get install chromium)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from drake_slip.cli import main as drake_slip
from drake_slip.screenshot import chromium_screenshot

REPLAY_TIME_MS = 1260  # virtual time into the replay [ms]: the foot sliding after the recovery step


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="docs", help="output folder")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated time of the replay [s]")
    args = parser.parse_args(argv)
    out = Path(args.out)
    with tempfile.TemporaryDirectory() as work:
        status = drake_slip(["simulate", "--out", work, "--duration", str(args.duration)])
        if status:
            return status
        chromium_screenshot(Path(work) / "replay.html", out / "replay.png", virtual_ms=REPLAY_TIME_MS)
        status = drake_slip(["figures", "--out", work])
        if status:
            return status
        (out / "fig4_nine_sets.png").write_bytes((Path(work) / "fig4_nine_sets.png").read_bytes())
    print(f"wrote {out / 'replay.png'}, {out / 'fig4_nine_sets.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
