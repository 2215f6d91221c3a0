"""The README's pictures, made by the project's own commands: a frame of the paper-example replay
(headless Chromium), the Fig. 4 reproduction and the forecast_patch_end.py example's figure.

Writes replay.png, fig4_nine_sets.png and forecast_patch_end.png into --out (default
drake_slip_out/readme_images), never over existing files without --force; `make readme-images`
redraws the README's copies in docs/ (--out docs --force).

Run: python examples/readme_images.py [--out DIR] [--force]   (needs chromium: apt-get install chromium)
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

from drake_slip.cli import main as drake_slip
from drake_slip.outputs import check_writable, write_files
from drake_slip.screenshot import chromium_screenshot

REPLAY_TIME_MS = 1260  # virtual time into the replay [ms]: the foot sliding after the recovery step


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="drake_slip_out/readme_images", help="output folder (default %(default)s)")
    parser.add_argument(
        "--duration", type=float, default=3.0, help="simulated time of the replay [s] (default %(default)s)"
    )
    parser.add_argument("--force", action="store_true", help="overwrite existing pictures")
    args = parser.parse_args(argv)
    out = Path(args.out)
    names = ("replay.png", "fig4_nine_sets.png", "forecast_patch_end.png")
    try:
        check_writable([out / name for name in names], force=args.force)
    except (FileExistsError, ValueError) as e:
        parser.error(str(e))
    with tempfile.TemporaryDirectory() as work:
        status = drake_slip(["simulate", "--out", work, "--duration", str(args.duration)])
        if status:
            return status
        chromium_screenshot(Path(work) / "replay.html", Path(work) / "replay.png", virtual_ms=REPLAY_TIME_MS)
        status = drake_slip(["figures", "--out", work])
        if status:
            return status
        status = _example("forecast_patch_end").main(["--out", work])
        if status:
            return status
        written = write_files({out / name: (Path(work) / name).read_bytes() for name in names})  # together
    print("wrote " + ", ".join(map(str, written)))
    return 0


def _example(name: str):
    """The module of examples/NAME.py, beside this script."""
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


if __name__ == "__main__":
    sys.exit(main())
