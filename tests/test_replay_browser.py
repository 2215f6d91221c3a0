"""The Meshcat replay renders in a real headless browser and fits the window, and Meshcat binds to localhost only.

Meshcat's 2D view keeps its left edge and vertical range and shows as much of x as the window's
aspect allows (visualizer.VIEW); the screenshots are read in pixels through that mapping.
"""

import io
from pathlib import Path

import numpy as np
import pytest
from binaries import require_binary
from matplotlib import image

from drake_slip.scenarios import run_scenario
from drake_slip.screenshot import WINDOW, chromium_screenshot
from drake_slip.systems.visualizer import MIN_ASPECT, PANEL, PLOT, VIEW, make_local_meshcat

MIN_PIXELS = 400  # a drawn region or walker covers far more than this
SIZES = ((800, 600), (1280, 720), (1920, 1080), (1000, 800))  # [px]; 1000x800 is the narrowest aspect, 1.25
SLIDING_MS = 1270  # virtual time into the replay [ms]: the foot slides after the recovery step (forward slip)


@pytest.fixture(scope="module")
def replay(tmp_path_factory) -> Path:
    """replay.html of a 2.5 s paper-example run (the slip and the recovery step happen at 1.2 s)."""
    meshcat = make_local_meshcat()
    run_scenario("paper-example", duration=2.5, meshcat=meshcat)
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    path.write_text(meshcat.StaticHtml())
    return path


def _screenshot(html: Path, virtual_ms: int, out: Path, window=WINDOW) -> np.ndarray:
    """A headless Chromium screenshot after `virtual_ms` of virtual time (docs/drake.md §8), as RGB floats."""
    chromium_screenshot(html, out, virtual_ms=virtual_ms, window=window)
    return image.imread(out)[..., :3]


# The phase-plane card is a texture of plots.REGION_COLORS on a white card, which Meshcat's renderer
# shows a little darker (white as 0.886 grey); tell the regions apart by hue.
HUES = {
    "stable": lambda r, g, b: (g > r + 0.04) & (g > b + 0.04),
    "recoverable": lambda r, g, b: (r > b + 0.1) & (g > b + 0.1) & (np.abs(r - g) < 0.06),
    "fall_prone": lambda r, g, b: (r > g + 0.08) & (r > b + 0.08),
}
CARD_GREY = 0.886  # the card's white as rendered


def _count(pixels: np.ndarray, region: str) -> int:
    return int(HUES[region](pixels[..., 0], pixels[..., 1], pixels[..., 2]).sum())


def _px(width: int, height: int):
    """The scene (x, z) [m] -> screenshot (column, row) [px] of a width x height window."""
    (left, _), (bottom, top) = VIEW
    scale = height / (top - bottom)  # [px/m], the same across (the view keeps its vertical range)
    return lambda x, z: (int(round((x - left) * scale)), int(round((top - z) * scale)))


def _box(frame: np.ndarray, px, box, inset: int = 0) -> np.ndarray:
    """The pixels of a scene rectangle ((x0, x1), (z0, z1)) [m], shrunk by `inset` px."""
    (x0, x1), (z0, z1) = box
    (c0, r1), (c1, r0) = px(x0, z0), px(x1, z1)
    return frame[r0 + inset : r1 - inset, c0 + inset : c1 - inset]


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_walker_and_whole_phase_plane_fit_the_window(replay, tmp_path, size):
    """At 800x600, 1280x720, 1920x1080 (and 1000x800): the card ends inside the window, its grey up to
    its right edge and white beyond; strips along the plot's left and right edges are region-coloured
    (the plane is drawn to both edges, not cut), with all three regions inside; tick labels and axis
    labels (dark pixels) below and left of the plot; the legend's three region swatches above it;
    the walker left of the card."""
    require_binary("chromium", "chromium")
    width, height = size
    assert width / height >= MIN_ASPECT
    frame = _screenshot(replay, SLIDING_MS, tmp_path / "shot.png", window=size)
    assert frame.shape[:2] == (height, width)
    px = _px(width, height)
    (x0, x1), (z0, z1) = PANEL
    (a0, a1), (b0, b1) = PLOT
    right, top = px(x1, z1)
    _, bottom = px(x1, z0)
    assert right + 6 < width, "the card's right edge is out of the window"
    inside, beyond = frame[top + 5 : bottom - 5, right - 4], frame[top + 5 : bottom - 5, right + 4]
    assert np.mean(np.abs(inside - CARD_GREY) < 0.03) > 0.9, "the card does not reach its right edge"
    assert np.all(beyond > 0.97), "something is drawn right of the card"
    plot = _box(frame, px, PLOT, inset=3)
    strip = max(plot.shape[1] // 12, 4)
    for edge, pixels in (("left", plot[:, :strip]), ("right", plot[:, -strip:])):
        coloured = sum(_count(pixels, region) for region in HUES)
        assert coloured > 0.85 * pixels.shape[0] * pixels.shape[1], f"the plane's {edge} edge is cut or missing"
    for region in HUES:  # whichever contact's card is shown at this playback time
        assert _count(plot, region) > 0.01 * plot.shape[0] * plot.shape[1], f"no {region} region in the plane"
    dark = frame.max(axis=2) < 0.45  # text and tick marks
    below = _box(dark, px, ((a0, a1), (z0, b0)))
    left_of = _box(dark, px, ((x0, a0), (b0, b1)))
    assert below.sum() > 0.01 * below.size and left_of.sum() > 0.01 * left_of.size, "no ticks or axis labels"
    legend = _box(frame, px, ((x0, x1), (b1, z1)))
    for region in HUES:
        assert _count(legend, region) > 20, f"no {region} swatch in the legend"
    walker = frame[:, : px(x0, 0.0)[0]]
    dark_blue = np.all((walker[..., 2] > walker[..., 0] + 0.15, walker[..., 2] > 0.3), axis=0).sum()
    assert dark_blue > MIN_PIXELS, "no walker drawn"


def test_replay_plays(replay, tmp_path):
    """Two playback times differ (the recording animates), and both show the phase plane's regions."""
    require_binary("chromium", "chromium")
    early = _screenshot(replay, 800, tmp_path / "early.png")
    late = _screenshot(replay, 2200, tmp_path / "late.png")
    px = _px(*WINDOW)
    for frame in (early, late):
        card = _box(frame, px, PLOT, inset=3)
        for region in HUES:
            assert _count(card, region) > MIN_PIXELS, f"no {region} region drawn"
    assert np.abs(early - late).mean() > 1e-3, "the two playback times show the same frame"


def test_meshcat_binds_to_localhost_only():
    """make_local_meshcat listens on 127.0.0.1, never on every interface (docs/drake.md §4)."""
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
    plot = _box(late, _px(*WINDOW), PLOT, inset=3)
    for region in HUES:
        assert _count(plot, region) > MIN_PIXELS, f"no {region} region drawn"
    assert np.abs(early - late).mean() > 1e-3


def test_phase_card_axes_sit_exactly_on_the_plot_rectangle():
    """phase_panel_png draws its axes frame on PLOT within PANEL (the scene's state marker uses that
    mapping, visualizer._phase_xy): the four spines are dark lines at the expected texture pixels,
    and the card is PANEL's size at INCHES_PER_M and TEXTURE_DPI."""
    from drake_slip.labels import Mode
    from drake_slip.params import WalkerParams
    from drake_slip.systems.visualizer import INCHES_PER_M, TEXTURE_DPI, phase_panel_png

    window = ((-0.6, 0.4), (-0.6, 2.2))
    png = phase_panel_png(WalkerParams(), Mode.SLIP_FORWARD, 0.1, window)
    card = image.imread(io.BytesIO(png))[..., :3].max(axis=2)
    (x0, x1), (z0, z1) = PANEL
    (a0, a1), (b0, b1) = PLOT
    per_m = INCHES_PER_M * TEXTURE_DPI  # [px/m]
    assert card.shape == (round((z1 - z0) * per_m), round((x1 - x0) * per_m))
    left, right = (int(round((x - x0) * per_m)) for x in (a0, a1))  # texture columns of the spines
    top, bottom = (int(round((z1 - z) * per_m)) for z in (b1, b0))  # and rows
    rows, cols = slice(top + 10, bottom - 10), slice(left + 10, right - 10)
    for name, line in {
        "left": card[rows, left - 2 : left + 3].min(axis=1),
        "right": card[rows, right - 2 : right + 3].min(axis=1),
        "bottom": card[bottom - 2 : bottom + 3, cols].min(axis=0),
        "top": card[top - 2 : top + 3, cols].min(axis=0),
    }.items():
        assert np.mean(line < 0.3) > 0.95, f"the {name} spine is not where PLOT says"
