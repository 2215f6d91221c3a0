"""The README's pictures, made by the project's own commands: a frame of the paper-example replay
(headless Chromium), the Fig. 4 reproduction and the forecast_patch_end.py example's figure.

Run: python examples/readme_images.py [--out docs]   (needs chromium: apt-get install chromium)
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

from drake_slip.cli import main as drake_slip
from drake_slip.outputs import atomic_write_bytes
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
        atomic_write_bytes(out / "fig4_nine_sets.png", (Path(work) / "fig4_nine_sets.png").read_bytes())
        status = _example("forecast_patch_end").main(["--out", work])
        if status:
            return status
        atomic_write_bytes(out / "forecast_patch_end.png", (Path(work) / "forecast_patch_end.png").read_bytes())
    print(f"wrote {out / 'replay.png'}, {out / 'fig4_nine_sets.png'}, {out / 'forecast_patch_end.png'}")
    return 0


def _example(name: str):
    """The module of examples/NAME.py, beside this script."""
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


if __name__ == "__main__":
    sys.exit(main())
