"""The Meshcat replay renders in a real headless browser, and Meshcat binds to localhost only."""

from pathlib import Path

import numpy as np
import pytest
from binaries import require_binary
from matplotlib import image

from drake_slip.scenarios import run_scenario
from drake_slip.screenshot import WINDOW, chromium_screenshot
from drake_slip.systems.visualizer import make_local_meshcat

MIN_PIXELS = 400  # a drawn region or walker covers far more than this


@pytest.fixture(scope="module")
def replay(tmp_path_factory) -> Path:
    """replay.html of a 2.5 s paper-example run (the slip and the recovery step happen at 1.2 s)."""
    meshcat = make_local_meshcat()
    run_scenario("paper-example", duration=2.5, meshcat=meshcat)
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    path.write_text(meshcat.StaticHtml())
    return path


def _screenshot(html: Path, virtual_ms: int, out: Path) -> np.ndarray:
    """A headless Chromium screenshot after `virtual_ms` of virtual time (DRAKE_NOTES 8), as RGB floats."""
    chromium_screenshot(html, out, virtual_ms=virtual_ms)
    return image.imread(out)[..., :3]


# Lit, half-transparent meshes over white change the shade, not the hue: test by hue.
HUES = {
    "stable": lambda r, g, b: (g > r + 0.1) & (g > b + 0.1),
    "recoverable": lambda r, g, b: (r > 0.6) & (g > 0.55) & (b < r - 0.2) & (np.abs(r - g) < 0.15),
    "fall_prone": lambda r, g, b: (r > g + 0.2) & (r > b + 0.2),
}


def _count(pixels: np.ndarray, region: str) -> int:
    return int(HUES[region](pixels[..., 0], pixels[..., 1], pixels[..., 2]).sum())


def test_replay_shows_the_walker_and_the_coloured_regions_and_plays(replay, tmp_path):
    """Two playback times: both frames show the walker (left) and the green/yellow/red phase-plane
    regions (right), and the frames differ (the recording animates)."""
    require_binary("chromium", "chromium")
    early = _screenshot(replay, 800, tmp_path / "early.png")
    late = _screenshot(replay, 2200, tmp_path / "late.png")
    assert early.shape[:2] == (WINDOW[1], WINDOW[0])
    split = early.shape[1] // 2
    for frame in (early, late):
        walker, phase = frame[:, :split], frame[:, split:]
        dark_blue = np.all((walker[..., 2] > walker[..., 0] + 0.15, walker[..., 2] > 0.3), axis=0).sum()
        assert dark_blue > MIN_PIXELS, "no walker drawn"
        for region in HUES:
            assert _count(phase, region) > MIN_PIXELS, f"no {region} region drawn"
            assert _count(walker, region) < _count(phase, region), f"{region} colour is not the phase plane's"
    assert np.abs(early - late).mean() > 1e-3, "the two playback times show the same frame"


def test_meshcat_binds_to_localhost_only():
    """make_local_meshcat listens on 127.0.0.1, never on every interface (DRAKE_NOTES 4)."""
    meshcat = make_local_meshcat()
    port = meshcat.port()
    listening = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.rsplit(":", 1)
            if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                listening.append(address)
    assert listening, f"nothing listens on port {port}"
    assert set(listening) == {"0100007F"}, f"port {port} is bound to {listening} (0100007F is 127.0.0.1)"


def test_exact_engine_replay_renders_the_same_scene(tmp_path):
    """drake_slip.replay draws an exact-engine result with the same walker and regions, and it plays."""
    require_binary("chromium", "chromium")
    from drake_slip.exact import run_exact
    from drake_slip.replay import replay_html
    from drake_slip.scenarios import scenario

    html = tmp_path / "exact.html"
    html.write_text(replay_html(run_exact(scenario("paper-example", duration=2.5)), make_local_meshcat()))
    early = _screenshot(html, 800, tmp_path / "early.png")
    late = _screenshot(html, 2200, tmp_path / "late.png")
    split = early.shape[1] // 2
    for region in HUES:
        assert _count(late[:, split:], region) > MIN_PIXELS, f"no {region} region drawn"
    assert np.abs(early - late).mean() > 1e-3
