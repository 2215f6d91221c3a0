"""Figures: the paper's Figs. 2-5 reproduced from the closed forms, and the Fig. 6-like figures of a run.

matplotlib only. pyplot is imported only when a plot function has to make its own figure
(`ax=None`), so importing this module selects no backend; headless, pyplot falls back to Agg by
itself, and nothing here calls `plt.show()`. The file writers (`write_paper_figures`,
`write_run_figures`) never touch pyplot: they draw on bare `matplotlib.figure.Figure`s, render
every PNG into memory (`paper_figures`, `run_figures`) and then write them together atomically.

Every public plot function takes `ax=None` (or `axes=None`) and returns a NamedTuple of the
artists it drew, so tests and callers can read them back. The regions are exact polygons: the
half-planes of `analysis.classify` (margin m_rs = delta + delta_dot/omega + k against 0 and
-r1 u_max) clipped to the axes, so the figures and the classifier cannot disagree.

Conventions [units]: delta = x_c - x_f [m] on the abscissa, delta_dot [m/s] on the ordinate.
Colours: stable green, recoverable yellow, fall-prone red (the paper's Fig. 3); B^rs lines dark
green, B^rf lines dark red; normal (stick) lines solid, forward-slip dashed, backward-slip
dash-dotted.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.text import Annotation, Text
from matplotlib.transforms import blended_transform_factory

from drake_slip import analysis
from drake_slip.labels import Mode, Region
from drake_slip.outputs import write_files
from drake_slip.params import WalkerParams

__all__ = [
    "PAPER_FIGURES",
    "RUN_FIGURES",
    "REGION_COLORS",
    "ManifoldArtists",
    "RegionArtists",
    "NineSetArtists",
    "StepGrowthArtists",
    "ProgressionArtists",
    "EventMark",
    "RunArtists",
    "PhaseArtists",
    "plot_manifolds",
    "plot_regions",
    "plot_nine_sets",
    "plot_step_growth",
    "progression_difference",
    "plot_progression_difference",
    "plot_run",
    "plot_run_phase",
    "paper_figures",
    "run_figures",
    "write_paper_figures",
    "write_run_figures",
]

# File names written by write_paper_figures and write_run_figures, in order (for check_writable).
PAPER_FIGURES = (
    "fig2_manifolds.png",
    "fig3_regions.png",
    "fig3_regions_slip_backward.png",
    "fig4_nine_sets.png",
    "fig5_progression_difference.png",
    "fig5_step_growth.png",
)
RUN_FIGURES = ("time_histories.png", "phase_plane.png")

REGION_COLORS = {
    Region.STABLE: "#b9e3b1",
    Region.RECOVERABLE: "#fbe79b",
    Region.FALL_PRONE: "#f3aca6",
}
_SAFE, _FALLING = "#2e7d32", "#c62828"  # Fig. 2 manifolds
_LINE_COLORS = {"rs": "#1b5e20", "rf": "#8e1b1b"}
_LINE_STYLES = {Mode.STICK: "-", Mode.SLIP_FORWARD: "--", Mode.SLIP_BACKWARD: "-."}
_PREFIX = {Mode.STICK: "n", Mode.SLIP_FORWARD: "sl", Mode.SLIP_BACKWARD: "slb"}
_MODE_NAMES = {
    Mode.STICK: "normal walking (stick)",
    Mode.SLIP_FORWARD: "forward slip",
    Mode.SLIP_BACKWARD: "backward slip",
}
_MODE_COLORS = {Mode.STICK: "#212121", Mode.SLIP_FORWARD: "#1f4e9c", Mode.SLIP_BACKWARD: "#7b3294"}
_REGION_NAMES = {Region.STABLE: "stable", Region.RECOVERABLE: "recoverable", Region.FALL_PRONE: "fall-prone"}
_REGION_SUP = {Region.STABLE: "s", Region.RECOVERABLE: "r", Region.FALL_PRONE: "f"}
_EVENT_STYLE = {  # colour, marker, line style
    "heel_strike": ("#616161", "o", ":"),
    "slip_onset": ("#ef6c00", "*", "--"),
    "slip_end": ("#00838f", "D", "--"),
    "recovery_step": ("#6a1b9a", "s", "--"),
    "fall": ("#000000", "X", "-."),
}
_EDGE_STYLE = ("#0277bd", "-.")  # a sliding foot crossing a friction-patch edge: colour, line style
_STEP_KINDS = ("heel_strike", "recovery_step")


def _event_style(kind: str) -> tuple[str, str, str]:
    """(colour, marker, line style) of an event kind."""
    return _EVENT_STYLE.get(kind, ("0.3", "o", "--"))


_DELTA_LABEL = r"$\delta = x_c - x_f$ [m]"
_DELTA_DOT_LABEL = r"$\dot\delta$ [m/s]"
_TABLE_DELAYS = (0.0, 0.05, 0.1, 0.2)  # [s], the delays of the docs/model.md §3.7 table


# ---------------------------------------------------------------------------------------------
# Artists returned by the plot functions


class ManifoldArtists(NamedTuple):
    """What `plot_manifolds` drew (Fig. 2)."""

    ax: object
    safe: list  # Line2D level sets with divergent margin m > 0 (they pass over the foot)
    falling: list  # Line2D level sets with m < 0 (they fall back behind it)
    separatrix: Line2D  # the stable manifold through the saddle, B (= B^rs of the mode for u_r = 0)
    unstable: list  # the two halves of the unstable manifold [safe half, falling half]
    saddle: Line2D  # marker at (-c, 0)
    arrows: list  # Annotation arrowheads giving the direction of the flow
    shading: dict  # 'safe' / 'falling' -> PolyCollection background half-planes


class RegionArtists(NamedTuple):
    """What `plot_regions` drew (Fig. 3)."""

    ax: object
    mode: Mode
    fills: dict  # Region -> PolyCollection (one exact polygon); absent if outside the view
    lines: dict  # boundary_lines key ('n_rs', 'sl_rf', ...) -> Line2D, gid 'B_n^rs', ...
    labels: dict  # Region -> Text
    legend: object


class NineSetArtists(NamedTuple):
    """What `plot_nine_sets` drew (Fig. 4)."""

    ax: object
    fills: dict  # S-number -> PolyCollection
    lines: dict  # 'n_rs', 'n_rf', 'sl_rs', 'sl_rf' -> Line2D
    points: dict  # 'P1'..'P4' -> Line2D marker (one point each)
    point_labels: dict  # 'P1'..'P4' -> Text (only for points inside the view)
    set_labels: dict  # S-number -> Text, placed inside its set in the second quadrant
    missing: tuple  # S-numbers with no area in the view's second quadrant (S8 when mu z_c <= r1 u_max)
    legend: object


class StepGrowthArtists(NamedTuple):
    """What `plot_step_growth` drew (docs/model.md §3.7, the closed form behind Fig. 5's claim)."""

    ax: object
    curves: dict  # (Mode, u_pre [m]) -> Line2D of x_st(t)
    marks: dict  # (Mode, u_pre [m]) -> Line2D markers at the docs/model.md §3.7 table delays
    legend: object


class ProgressionArtists(NamedTuple):
    """What `plot_progression_difference` drew (Fig. 5)."""

    ax: object
    curves: dict  # Delta delta_0 [m] -> Line2D of Delta delta(delta_dot) from the trajectories
    formula: dict  # Delta delta_0 [m] -> Line2D markers of the paper's closed form (corrected sign)
    legend: object


class EventMark(NamedTuple):
    """How one event of a run is marked."""

    index: int  # position in result.events
    kind: str
    t: float  # [s]
    lines: tuple = ()  # vertical Line2D at t, one per time-history axis
    label: Text | None = None  # the text naming it (events at almost the same time share one)
    marker: Line2D | None = None  # phase plane: the state just before the event
    jump: Annotation | None = None  # phase plane: arrow from the state before to the state after


class EdgeMark(NamedTuple):
    """A sliding stance foot crossing a friction-patch edge, as `plot_run` marks it."""

    t: float  # [s]
    x: float  # the edge [m]
    lines: tuple  # vertical Line2D at t, one per time-history axis
    label: Text | None = None


class PulseMark(NamedTuple):
    """An ankle input too brief to see at the figure's scale (a 1 ms u_max), marked by `plot_run`."""

    t_start: float  # [s]
    t_end: float  # [s]
    u_r: float  # [m]
    marker: Line2D  # a triangle pointing at it
    label: Text  # its duration


class RunArtists(NamedTuple):
    """What `plot_run` drew (Fig. 6-like time histories)."""

    axes: tuple
    lines: dict  # 'delta', 'delta_dot', 'x_f_dot', 'u_r' -> Line2D
    strips: dict  # 'region' / 'contact_mode' / 'ground' -> {Region, Mode or mu: PolyCollection of time intervals}
    events: list  # EventMark per event, in the order of result.events
    edges: list | tuple = ()  # EdgeMark per patch-edge crossing, in time order
    pulses: list | tuple = ()  # PulseMark per ankle input shorter than PULSE_FRACTION of the time span
    fall: tuple = ()  # the fall: an X at its state on the delta and delta_dot axes, and the shaded time after it


class PhaseArtists(NamedTuple):
    """What `plot_run_phase` drew (Fig. 6-like phase plane)."""

    ax: object
    background: RegionArtists  # the regions of `mode` at `mu`
    mode: Mode
    mu: float
    path: list  # Line2D per continuous piece between events, coloured by contact mode
    reference: dict  # normal-mode boundary lines drawn for reference (when the background is a slip mode)
    events: list  # EventMark per event, in the order of result.events


# ---------------------------------------------------------------------------------------------
# Helpers


def _params(p) -> WalkerParams:
    if p is None:
        return WalkerParams()
    if not isinstance(p, WalkerParams):
        raise ValueError(f"p must be a WalkerParams, got {type(p).__name__}")
    return p


def _mu(mu) -> float:
    mu = float(mu)
    if not (math.isfinite(mu) and mu >= 0.0):
        raise ValueError(f"mu must be finite and >= 0, got {mu}")
    return mu


def _limits(name, lim) -> tuple[float, float]:
    lo, hi = (float(v) for v in lim)
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ValueError(f"{name} must be (low, high) with finite low < high, got {lim!r}")
    return lo, hi


def _new_axes(figsize=(6.4, 4.8)):
    """A fresh pyplot Axes, for callers that passed no ax (pyplot picks Agg when headless)."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=figsize, layout="constrained")
    return fig.add_subplot()


def _set_title(ax, title, default: str) -> None:
    if title is True:
        ax.set_title(default)
    elif title:
        ax.set_title(str(title))


def _tex_sub(mode: Mode) -> str:
    return r"\mathrm{" + _PREFIX[mode] + "}"


def _line_label(mode: Mode, kind: str) -> str:
    """Legend text of a boundary line, e.g. B_n^rs in the paper's notation."""
    return r"$\mathcal{B}_{" + _tex_sub(mode) + r"}^{\mathrm{" + kind + "}}$"


def _region_patches(mode: Mode, regions) -> list:
    """Legend patches of the region fills, e.g. "R_sl^s stable"."""
    from matplotlib.patches import Patch

    labels = {r: f"{_region_label(mode, r)} {_REGION_NAMES[r]}" for r in regions}
    return [Patch(facecolor=REGION_COLORS[r], edgecolor="0.5", linewidth=0.5, label=labels[r]) for r in labels]


def _region_label(mode: Mode, region: Region) -> str:
    return r"$\mathcal{R}_{" + _tex_sub(mode) + r"}^{\mathrm{" + _REGION_SUP[region] + "}}$"


def _mode_constants(p: WalkerParams, mode: Mode, mu: float) -> tuple[float, float]:
    """(omega [1/s], k [m]) of the mode: m_rs = delta + delta_dot/omega + k."""
    return float(analysis.omega(p, mode)), float(analysis.pivot_offset(p, mode, mu))


# Region -> (lowest, highest) m_rs [m] in units of a = r1 u_max: stable m > 0, recoverable
# -a < m <= 0, fall-prone m <= -a (analysis.region_from_margin).
_REGION_BANDS = {Region.STABLE: (0.0, math.inf), Region.RECOVERABLE: (-1.0, 0.0), Region.FALL_PRONE: (-math.inf, -1.0)}


def _clip(poly: np.ndarray, w: float, k: float, bound: float, keep_above: bool) -> np.ndarray:
    """Sutherland-Hodgman: the part of a convex polygon where m = delta + delta_dot/w + k is >= bound
    (keep_above) or <= bound."""
    if len(poly) == 0 or not math.isfinite(bound):
        return poly
    s = poly[:, 0] + poly[:, 1] / w + k - bound
    if not keep_above:
        s = -s
    out = []
    n = len(poly)
    for i in range(n):
        j = (i + 1) % n
        if s[i] >= 0.0:
            out.append(poly[i])
        if (s[i] >= 0.0) != (s[j] >= 0.0):
            f = s[i] / (s[i] - s[j])
            out.append(poly[i] + f * (poly[j] - poly[i]))
    return np.array(out).reshape(-1, 2)


def _box(xlim, ylim) -> np.ndarray:
    (x0, x1), (y0, y1) = xlim, ylim
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def _cell(xlim, ylim, constraints) -> np.ndarray:
    """The convex polygon of the view where every (w, k, lo, hi) constraint lo <= m <= hi holds."""
    poly = _box(xlim, ylim)
    for w, k, lo, hi in constraints:
        poly = _clip(poly, w, k, lo, keep_above=True)
        poly = _clip(poly, w, k, hi, keep_above=False)
    return poly


def _area_centroid(poly: np.ndarray) -> tuple[float, np.ndarray]:
    """Shoelace area and centroid of a simple polygon."""
    if len(poly) < 3:
        return 0.0, np.full(2, np.nan)
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    if abs(area) < 1e-15:
        return 0.0, poly.mean(axis=0)
    cx = ((x + xn) * cross).sum() / (6.0 * area)
    cy = ((y + yn) * cross).sum() / (6.0 * area)
    return abs(area), np.array([cx, cy])


def _region_constraint(p: WalkerParams, mode: Mode, mu: float, region: Region):
    w, k = _mode_constants(p, mode, mu)
    a = p.r1 * p.u_max
    lo, hi = _REGION_BANDS[region]
    return w, k, lo * a, hi * a


def _fill(ax, poly: np.ndarray, color, **kw) -> PolyCollection:
    coll = PolyCollection([poly], facecolors=[color], edgecolors="none", zorder=kw.pop("zorder", 0), **kw)
    ax.add_collection(coll, autolim=False)
    return coll


def _segment(slope: float, intercept: float, xlim, ylim) -> tuple[np.ndarray, np.ndarray]:
    """End points of delta_dot = slope delta + intercept inside the view (at the view's x edges if
    the line misses the view), so the Line2D holds the exact line."""
    x0, x1 = xlim
    lo, hi = x0, x1
    if slope != 0.0:
        a, b = sorted(((ylim[0] - intercept) / slope, (ylim[1] - intercept) / slope))
        lo, hi = max(lo, a), min(hi, b)
    if not hi > lo:
        lo, hi = x0, x1
    x = np.array([lo, hi])
    return x, slope * x + intercept


def _boundary(ax, p: WalkerParams, mu: float, mode: Mode, kind: str, xlim, ylim, **kw) -> Line2D:
    key = f"{_PREFIX[mode]}_{kind}"
    slope, intercept = analysis.boundary_lines(p, mu)[key]
    x, y = _segment(float(slope), float(intercept), xlim, ylim)
    style = {"color": _LINE_COLORS[kind], "linestyle": _LINE_STYLES[mode], "linewidth": 2.0, "zorder": 3}
    style.update(kw)
    (line,) = ax.plot(x, y, label=_line_label(mode, kind), **style)
    line.set_gid(f"B_{_PREFIX[mode]}^{kind}")
    return line


def _phase_axes(ax, xlim, ylim, *, zero_lines=True) -> None:
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel(_DELTA_LABEL)
    ax.set_ylabel(_DELTA_DOT_LABEL)
    if zero_lines:
        if xlim[0] < 0.0 < xlim[1]:
            ax.axvline(0.0, color="0.35", linewidth=0.8, zorder=1)
        if ylim[0] < 0.0 < ylim[1]:
            ax.axhline(0.0, color="0.35", linewidth=0.8, zorder=1)


def _label_point(poly: np.ndarray, inside) -> np.ndarray | None:
    """A point well inside a convex polygon where `inside(point)` holds: the centroid, else the
    best-scoring vertex average found by shrinking towards it."""
    area, c = _area_centroid(poly)
    if area <= 0.0:
        return None
    if inside(c):
        return c
    for f in (0.5, 0.25, 0.1):  # shrink the polygon toward each vertex in turn
        for v in poly:
            q = c + f * (v - c)
            if inside(q):
                return q
    return None


# ---------------------------------------------------------------------------------------------
# Fig. 2: invariant manifolds


def plot_manifolds(
    p: WalkerParams,
    mu: float,
    mode,
    ax=None,
    *,
    xlim=(-0.4, 0.4),
    ylim=(-1.6, 1.6),
    n_levels: int = 5,
    u_r: float = 0.0,
    arrows: bool = True,
    shade: bool = True,
    legend: bool | str = True,
    title=True,
) -> ManifoldArtists:
    """Invariant manifolds (u_r = 0) of one contact mode in the delta-delta_dot plane (paper Fig. 2).

    The level sets of the orbital energy delta_dot^2 - omega^2 (delta + c)^2 (eqs. 4, 7; the
    sigma = 0 manifolds M_n and M_s) through initial states on the two axes of the saddle
    (-c, 0), drawn from the closed-form trajectories (`analysis.trajectory`, forward and
    backward in time). Green: safe, the divergent margin m > 0 (the CoM passes over the foot);
    red: falling, m < 0. The separatrix B, the saddle's stable manifold (= B^rs of the mode),
    is drawn thick; the unstable manifold's halves dashed. mu [-], u_r [m] constant.
    """
    p, mu, mode = _params(p), _mu(mu), Mode.parse(mode)
    xlim, ylim = _limits("xlim", xlim), _limits("ylim", ylim)
    if n_levels < 1:
        raise ValueError(f"n_levels must be >= 1, got {n_levels}")
    ax = ax if ax is not None else _new_axes()
    w = float(analysis.omega(p, mode))
    c = float(analysis.pivot_offset(p, mode, mu, u_r))
    shading = {}
    if shade:  # the safe and falling half-planes, m > 0 and m < 0
        for name, keep_above, color in (("safe", True, _SAFE), ("falling", False, _FALLING)):
            poly = _clip(_box(xlim, ylim), w, c, 0.0, keep_above)
            if len(poly) >= 3:
                shading[name] = _fill(ax, poly, color, alpha=0.07)
    # Initial states on the saddle's axes: (-c, +-v) gives the branches opening up and down
    # (energy > 0), (-c +- d, 0) those turning round on delta_dot = 0 (energy < 0).
    d_max = max(abs(xlim[0] + c), abs(xlim[1] + c))
    v_max = max(abs(ylim[0]), abs(ylim[1]))
    fractions = (np.arange(1, n_levels + 1) - 0.3) / n_levels  # the last level stays inside the view
    starts = [(-c, s * f * v_max) for f in fractions for s in (1.0, -1.0)]
    starts += [(-c + s * f * d_max, 0.0) for f in fractions for s in (1.0, -1.0)]
    pad_x, pad_y = 0.02 * (xlim[1] - xlim[0]), 0.02 * (ylim[1] - ylim[0])
    reach = 2.0 * max(d_max + pad_x, (v_max + pad_y) / w)
    safe, falling, arrow_artists = [], [], []
    for d0, v0 in starts:
        amp = max(abs(d0 + c), abs(v0) / w)
        t_end = math.log(2.0 * reach / amp) / w
        t = np.linspace(-t_end, t_end, 1201)
        d, v = analysis.trajectory(d0, v0, t, p, mode, mu, u_r)
        d, v = np.asarray(d, dtype=float), np.asarray(v, dtype=float)
        visible = (d >= xlim[0] - pad_x) & (d <= xlim[1] + pad_x) & (v >= ylim[0] - pad_y) & (v <= ylim[1] + pad_y)
        if visible.sum() < 2:
            continue
        d, v = np.where(visible, d, np.nan), np.where(visible, v, np.nan)
        m = float(analysis.divergent_margin(d0, v0, p, mode, mu, u_r))
        color = _SAFE if m > 0 else _FALLING
        (line,) = ax.plot(d, v, color=color, linewidth=1.1, zorder=2)
        (safe if m > 0 else falling).append(line)
        if arrows:
            arrow_artists += _flow_arrows(ax, d, v, color, xlim, ylim)
    sep_x, sep_y = _segment(-w, -w * c, xlim, ylim)
    (separatrix,) = ax.plot(
        sep_x,
        sep_y,
        color="black",
        linewidth=2.6,
        zorder=4,
        label=r"separatrix $\mathcal{B}$ (stable manifold, $" + _line_label(mode, "rs").strip("$") + "$)",
    )
    separatrix.set_gid(f"B_{_PREFIX[mode]}^rs")
    unstable = []
    for side, color in ((1.0, _SAFE), (-1.0, _FALLING)):  # delta_dot = +w (delta + c), on each side of the saddle
        x, y = _segment(w, w * c, xlim, ylim)
        x = np.clip(x, -c, None) if side > 0 else np.clip(x, None, -c)
        (half,) = ax.plot(x, w * (x + c), color=color, linewidth=2.0, linestyle="--", zorder=3)
        unstable.append(half)
    unstable[0].set_label("unstable manifold")
    (saddle,) = ax.plot(
        [-c],
        [0.0],
        "o",
        color="white",
        markeredgecolor="black",
        markersize=7,
        zorder=6,
        label=f"saddle ($\\delta = {-c + 0.0:.3f}$ m)",
    )
    _phase_axes(ax, xlim, ylim)
    if legend:
        ax.legend(
            handles=_manifold_handles(separatrix, unstable[0], saddle),
            fontsize=8,
            framealpha=0.9,
            loc=legend if isinstance(legend, str) else "lower right",
        )
    name = {
        Mode.STICK: r"normal walking $\mathcal{M}_\mathrm{n}$",
        Mode.SLIP_FORWARD: rf"forward slip $\mathcal{{M}}_\mathrm{{s}}$, $\mu = {mu:g}$",
        Mode.SLIP_BACKWARD: rf"backward slip, $\mu = {mu:g}$",
    }[mode]
    _set_title(ax, title, f"Invariant manifolds ($u_r = {u_r:g}$): {name}")
    return ManifoldArtists(ax, safe, falling, separatrix, unstable, saddle, arrow_artists, shading)


def _manifold_handles(separatrix=None, unstable=None, saddle=None) -> list:
    """Legend entries of Fig. 2 (generic when the artists are not given: for a figure legend)."""
    return [
        Line2D([], [], color=_SAFE, linewidth=1.5, label="safe manifolds"),
        Line2D([], [], color=_FALLING, linewidth=1.5, label="falling manifolds"),
        separatrix
        or Line2D(
            [],
            [],
            color="black",
            linewidth=2.6,
            label=r"separatrix $\mathcal{B}$ (stable manifold, $= \mathcal{B}^\mathrm{rs}$)",
        ),
        unstable or Line2D([], [], color=_SAFE, linewidth=2.0, linestyle="--", label="unstable manifold"),
        saddle
        or Line2D(
            [],
            [],
            marker="o",
            color="white",
            markeredgecolor="black",
            markersize=7,
            linestyle="none",
            label="saddle (pivot)",
        ),
    ]


def _flow_arrows(ax, d: np.ndarray, v: np.ndarray, color, xlim, ylim) -> list:
    """One arrowhead in the middle of each visible piece of a trajectory, pointing along the flow."""
    inside = (d >= xlim[0]) & (d <= xlim[1]) & (v >= ylim[0]) & (v <= ylim[1])
    idx = np.flatnonzero(inside)
    if idx.size < 4:
        return []
    pieces = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    out = []
    sx, sy = xlim[1] - xlim[0], ylim[1] - ylim[0]
    for piece in pieces:
        if piece.size < 4:
            continue
        # Arc length in view-normalized units, so the head sits at the visual middle.
        dx, dy = np.diff(d[piece]) / sx, np.diff(v[piece]) / sy
        s = np.concatenate([[0.0], np.cumsum(np.hypot(dx, dy))])
        if s[-1] < 0.08:
            continue
        i = int(np.searchsorted(s, s[-1] / 2.0))
        i = min(max(i, 1), piece.size - 2)
        a, b = piece[i - 1], piece[i + 1]
        out.append(
            ax.annotate(
                "",
                xy=(d[b], v[b]),
                xytext=(d[a], v[a]),
                zorder=3,
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": color,
                    "lw": 0.0,
                    "mutation_scale": 11,
                    "shrinkA": 0,
                    "shrinkB": 0,
                },
            )
        )
    return out


# ---------------------------------------------------------------------------------------------
# Fig. 3: regions of one mode


def plot_regions(
    p: WalkerParams,
    mu: float,
    mode,
    ax=None,
    *,
    xlim=(-0.4, 0.05),
    ylim=(0.0, 1.6),
    labels: bool = True,
    legend: bool = True,
    title=True,
    alpha: float = 1.0,
) -> RegionArtists:
    """Stable / recoverable / fall-prone regions of one contact mode and its lines B^rs, B^rf (paper Fig. 3).

    Green R^s (reaches C_s with u_r = 0), yellow R^r (needs the ankle, Proposition 1: u_max),
    red R^f (needs a step), as exact polygons of `analysis.classify`'s half-planes clipped to the
    view; B^rs (eqs. 10, 13) and B^rf (eqs. 9, 12) as Line2D with gid 'B_n^rs', 'B_sl^rf', ...
    Works for 'stick', 'slip-forward' and 'slip-backward' (lines slb_rs, slb_rf, docs/model.md §3.1).
    mu [-]; xlim [m], ylim [m/s].
    """
    p, mu, mode = _params(p), _mu(mu), Mode.parse(mode)
    xlim, ylim = _limits("xlim", xlim), _limits("ylim", ylim)
    ax = ax if ax is not None else _new_axes()
    fills, texts = {}, {}
    for region in Region:
        poly = _cell(xlim, ylim, [_region_constraint(p, mode, mu, region)])
        area, _ = _area_centroid(poly)
        if area <= 0.0:
            continue
        fills[region] = _fill(ax, poly, REGION_COLORS[region], alpha=alpha)
        fills[region].set_label(_region_label(mode, region) + f" {_REGION_NAMES[region]}")
        if labels:
            spot = _label_point(poly, lambda q, r=region: analysis.classify(q[0], q[1], p, mode, mu) is r)
            view_area = (xlim[1] - xlim[0]) * (ylim[1] - ylim[0])
            if spot is not None and area > 0.01 * view_area:
                # The recoverable band is narrow: its label runs along the lines (angle given in data
                # space; transform_rotates_text turns it into the on-screen angle of the lines).
                angle = math.degrees(math.atan(-float(analysis.omega(p, mode)))) if region is Region.RECOVERABLE else 0
                texts[region] = ax.text(
                    spot[0],
                    spot[1],
                    _region_label(mode, region),
                    ha="center",
                    va="center",
                    fontsize=12 if angle else 14,
                    zorder=5,
                    rotation=angle,
                    rotation_mode="anchor",
                    transform_rotates_text=True,
                )
    lines = {}
    for kind in ("rs", "rf"):
        line = _boundary(ax, p, mu, mode, kind, xlim, ylim)
        lines[line.get_gid().replace("B_", "").replace("^", "_")] = line
    _phase_axes(ax, xlim, ylim)
    leg = None
    if legend:
        handles = _region_patches(mode, Region)
        leg = ax.legend(handles=handles + list(lines.values()), loc="upper right", fontsize=8, framealpha=0.9)
    where = "" if mode is Mode.STICK else rf", $\mu = {mu:g}$"
    _set_title(ax, title, f"Safe, recoverable and falling sets: {_MODE_NAMES[mode]}{where}")
    return RegionArtists(ax, mode, fills, lines, texts, leg)


# ---------------------------------------------------------------------------------------------
# Fig. 4: the nine sets


def _blend(*colors) -> tuple:
    return tuple(np.mean([to_rgb(c) for c in colors], axis=0))


def plot_nine_sets(
    p: WalkerParams,
    mu: float,
    ax=None,
    *,
    xlim=(-0.4, 0.05),
    ylim=(0.0, 1.6),
    fills: bool = True,
    legend: bool = True,
    title=True,
) -> NineSetArtists:
    """Both modes' boundary lines overlaid, their crossings P1..P4 and the sets S1..S9 (paper Fig. 4).

    S_k is the (normal, forward-slip) label pair of `analysis.NINE_SET_PAIRS` (docs/model.md §3.4), filled
    with the mean of the two region colours and labelled at a point inside it in the second
    quadrant (checked with `analysis.nine_set`). The points use the corrected pairing of
    `analysis.intersection_points` (P1 = B_sl^rf x B_n^rs, ..., erratum 7). When
    mu z_c <= r1 u_max, S8 does not meet the second quadrant (only eight sets, erratum 8): it is
    then left unlabelled and listed in `missing`. mu [-]; xlim [m], ylim [m/s].
    """
    p, mu = _params(p), _mu(mu)
    xlim, ylim = _limits("xlim", xlim), _limits("ylim", ylim)
    ax = ax if ax is not None else _new_axes()
    q2 = ((xlim[0], min(xlim[1], 0.0)), (max(ylim[0], 0.0), ylim[1]))
    has_q2 = q2[0][1] > q2[0][0] and q2[1][1] > q2[1][0]
    view_area = (xlim[1] - xlim[0]) * (ylim[1] - ylim[0])
    fill_artists, set_labels, missing = {}, {}, []
    for s, (n_region, sl_region) in analysis.NINE_SET_PAIRS.items():
        cons = [
            _region_constraint(p, Mode.STICK, mu, n_region),
            _region_constraint(p, Mode.SLIP_FORWARD, mu, sl_region),
        ]
        poly = _cell(xlim, ylim, cons)
        if fills and _area_centroid(poly)[0] > 0.0:
            color = _blend(REGION_COLORS[n_region], REGION_COLORS[sl_region])
            fill_artists[s] = _fill(ax, poly, color)
        q2_poly = _cell(*q2, cons) if has_q2 else np.empty((0, 2))
        area, _ = _area_centroid(q2_poly)
        spot = None
        if area > 1e-6 * view_area:
            spot = _label_point(q2_poly, lambda q, s=s: analysis.nine_set(q[0], q[1], p, mu) == s)
        if spot is None:
            missing.append(s)
            continue
        set_labels[s] = ax.text(
            spot[0],
            spot[1],
            f"$S_{s}$",
            ha="center",
            va="center",
            fontsize=12,
            zorder=7,
            gid=f"S{s}",
            bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "edgecolor": "none", "alpha": 0.75},
        )
    lines = {}
    for mode in (Mode.STICK, Mode.SLIP_FORWARD):
        for kind in ("rs", "rf"):
            lines[f"{_PREFIX[mode]}_{kind}"] = _boundary(ax, p, mu, mode, kind, xlim, ylim)
    points, point_labels = {}, {}
    crossings = analysis.intersection_points(p, mu)
    center = np.mean([xy for xy in crossings.values()], axis=0)  # inside the parallelogram S6
    slopes = {"P1": ("sl_rf", "n_rs"), "P2": ("sl_rs", "n_rs"), "P3": ("sl_rf", "n_rf"), "P4": ("sl_rs", "n_rf")}
    all_lines = analysis.boundary_lines(p, mu)
    for name, (d, v) in crossings.items():
        (marker,) = ax.plot([d], [v], "o", color="black", markersize=5.5, zorder=8, gid=name)
        points[name] = marker
        if xlim[0] <= d <= xlim[1] and ylim[0] <= v <= ylim[1]:
            pair = [float(all_lines[key][0]) for key in slopes[name]]
            offset, ha, va = _label_offset(ax, pair, (d, v), center, xlim, ylim)
            point_labels[name] = ax.annotate(
                f"$P_{name[1]}$",
                xy=(d, v),
                xytext=offset,
                textcoords="offset points",
                ha=ha,
                va=va,
                fontsize=12,
                zorder=8,
                gid=name,
            )
    _phase_axes(ax, xlim, ylim)
    leg = None
    if legend:
        leg = ax.legend(handles=list(lines.values()), loc="upper right", fontsize=9, framealpha=0.9)
    no_s8 = r"(no $S_8$ in the upper half-plane: $\mu z_c \leq r_1 u_r^{\max}$)"
    s8 = "" if analysis.s8_exists(p, mu) else "\n" + no_s8
    _set_title(ax, title, rf"Normal and slip regions overlaid, $\mu = {mu:g}${s8}")
    return NineSetArtists(ax, fill_artists, lines, points, point_labels, set_labels, tuple(missing), leg)


def _label_offset(ax, slopes, point, center, xlim, ylim, distance: float = 8.0):
    """Offset [points] and alignment for a label at the crossing of two lines of these data slopes:
    along the bisector of the widest angle between them that does not face `center` (so the label
    sits off both lines and outside the parallelogram S6)."""
    box = ax.get_position()
    w_in, h_in = ax.figure.get_size_inches()
    sx, sy = box.width * w_in / (xlim[1] - xlim[0]), box.height * h_in / (ylim[1] - ylim[0])
    rays = sorted(
        {math.atan2(s * sy, sx) % (2 * math.pi) for s in slopes}
        | {(math.atan2(s * sy, sx) + math.pi) % (2 * math.pi) for s in slopes}
    )
    inward = math.atan2((center[1] - point[1]) * sy, (center[0] - point[0]) * sx) % (2 * math.pi)
    outward = (inward + math.pi) % (2 * math.pi)
    best = None
    for i, a in enumerate(rays):
        b = rays[(i + 1) % len(rays)] + (2 * math.pi if i + 1 == len(rays) else 0.0)
        if (inward - a) % (2 * math.pi) < b - a:  # this gap faces S6
            continue
        mid = (a + b) / 2.0
        miss = abs((mid - outward + math.pi) % (2 * math.pi) - math.pi)
        score = (round(b - a, 6), -miss)
        if best is None or score > best[0]:
            best = (score, mid)
    phi = best[1] if best is not None else outward
    cx, cy = math.cos(phi), math.sin(phi)
    ha = "left" if cx > 0.3 else ("right" if cx < -0.3 else "center")
    va = "bottom" if cy > 0.3 else ("top" if cy < -0.3 else "center")
    return (distance * cx, distance * cy), ha, va


# ---------------------------------------------------------------------------------------------
# Fig. 5: growth of the required step with the reaction delay; the progression difference


def plot_step_growth(
    p: WalkerParams,
    mu: float,
    state=(-0.40, 0.50),
    ax=None,
    *,
    delays=None,
    u_pre=None,
    modes=(Mode.STICK, Mode.SLIP_FORWARD),
    legend: bool = True,
    title=True,
) -> StepGrowthArtists:
    """Required recovery step x_st(t) [m] against the reaction delay t [s] (docs/model.md §3.7; paper IV.A.3, Fig. 5).

    x_st(t) = r1 u_pre + (x_st(0) - r1 u_pre) exp(omega t) from `analysis.step_after_delay`, for
    each mode and each constant ankle offset u_pre [m] held during the delay (default 0 and
    u_max). Markers at t = 0, 0.05, 0.1, 0.2 s, the delays of the docs/model.md table for the state
    (-0.40 m, 0.50 m/s). The e-folding times 1/omega_n = 0.32 s and 1/omega_s = 0.085 s show why
    the step is taken at once.
    """
    p, mu = _params(p), _mu(mu)
    d0, v0 = (float(x) for x in state)
    ax = ax if ax is not None else _new_axes()
    delays = np.linspace(0.0, 0.2, 201) if delays is None else np.asarray(delays, dtype=float)
    u_pre = (0.0, p.u_max) if u_pre is None else tuple(float(u) for u in u_pre)
    palette = {Mode.STICK: "#1565c0", Mode.SLIP_FORWARD: "#e65100", Mode.SLIP_BACKWARD: "#6a1b9a"}
    dashes = ["-", "--", ":", "-."]
    curves, marks = {}, {}
    marked = [t for t in _TABLE_DELAYS if delays.min() <= t <= delays.max()]
    for mode in (Mode.parse(m) for m in modes):
        w = float(analysis.omega(p, mode))
        for j, u in enumerate(u_pre):
            x = np.asarray(analysis.step_after_delay(d0, v0, delays, p, mode, mu, u_r=u), dtype=float)
            if not np.isfinite(x).all():
                raise ValueError(
                    f"the required step overflows floating point within the delays plotted (up to {delays.max():g} "
                    f"s) for omega = {w:.4g} 1/s: g/z_c or m1/m2 is too large for this figure"
                )
            u_text = "0" if u == 0.0 else (r"u_r^{\max}" if u == p.u_max else f"{u:g}" + r"\,\mathrm{m}")
            sub = "n" if mode is Mode.STICK else "s"
            label = (
                f"{_MODE_NAMES[mode].split(' (')[0]}, $u_\\mathrm{{pre}} = {u_text}$ "
                f"($1/\\omega_\\mathrm{{{sub}}} = {1 / w:.3f}$ s)"
            )
            (line,) = ax.plot(
                delays, x, color=palette[mode], linestyle=dashes[j % len(dashes)], linewidth=2.0, label=label
            )
            curves[(mode, u)] = line
            if marked:
                y = np.asarray(analysis.step_after_delay(d0, v0, np.array(marked), p, mode, mu, u_r=u), dtype=float)
                (mk,) = ax.plot(
                    marked, y, "o", color=palette[mode], markersize=5, markerfacecolor="white", zorder=4, clip_on=False
                )
                marks[(mode, u)] = mk
    ax.set_xlim(delays.min(), delays.max())
    ax.set_xlabel("reaction delay before the step $t$ [s]")
    ax.set_ylabel("required step $x_\\mathrm{st}(t)$ [m]")
    ax.grid(True, color="0.9")
    leg = ax.legend(loc="upper left", fontsize=8, framealpha=0.9) if legend else None
    _set_title(ax, title, rf"Required step vs delay, $(\delta, \dot\delta) = ({d0:g}$ m, ${v0:g}$ m/s), $\mu = {mu:g}$")
    return StepGrowthArtists(ax, curves, marks, leg)


def progression_difference(
    p: WalkerParams, mu: float, state, d_delta0: float, *, mode=Mode.SLIP_FORWARD, u_r0: float = 0.0, n: int = 400
):
    """Delta delta(delta_dot) = delta_{x0+Dx0} - delta_{x0} [m] between two manifolds (paper Fig. 5,
    docs/model.md §3.7).

    Both trajectories (from x0 = state and from x0 + (d_delta0, 0)) are computed in closed form
    (`analysis.trajectory`) up to their turning point delta_dot = 0, and their delta [m] compared
    at the same delta_dot [m/s]. Returns (delta_dot, from_trajectories, paper_formula), the last
    being the paper's square-root expression, whose printed sign is reversed (erratum 12). Both
    states must be falling under u_r0 on the left branch (delta_dot0 > 0, m(x0 + Dx0) < 0).
    """
    p, mu, mode = _params(p), _mu(mu), Mode.parse(mode)
    d0, v0 = (float(x) for x in state)
    dd0 = float(d_delta0)
    if not (v0 > 0.0 and dd0 > 0.0):
        raise ValueError(f"need delta_dot0 > 0 and d_delta0 > 0, got {v0} and {dd0}")
    w = float(analysis.omega(p, mode))
    c = float(analysis.pivot_offset(p, mode, mu, u_r0))
    margin = float(analysis.divergent_margin(d0 + dd0, v0, p, mode, mu, u_r0))
    if not margin < 0.0:
        raise ValueError(f"x0 + (d_delta0, 0) must be falling under u_r0 (divergent margin < 0), got {margin:.4g} m")
    vgrid = np.linspace(0.0, v0, n)
    deltas = []
    for start in (d0, d0 + dd0):
        amp = start + c  # < 0: the left branch
        t_turn = math.atanh(v0 / (-amp * w)) / w  # delta_dot(t_turn) = 0
        # delta_dot falls monotonically from v0 to 0; sample the time densely, then resample on vgrid.
        t = t_turn * (1.0 - np.linspace(0.0, 1.0, 20 * n) ** 2)[::-1]
        d, v = analysis.trajectory(start, v0, t, p, mode, mu, u_r0)
        v = np.asarray(v, dtype=float)
        v[-1] = 0.0
        deltas.append(np.interp(vgrid, v[::-1], np.asarray(d, dtype=float)[::-1]))
    from_traj = deltas[1] - deltas[0]
    q = (vgrid**2 - v0**2) / w**2
    formula = np.sqrt((d0 + c) ** 2 + q) - np.sqrt((d0 + dd0 + c) ** 2 + q)
    return vgrid, from_traj, formula


def plot_progression_difference(
    p: WalkerParams,
    mu: float,
    state=(-0.35, 1.60),
    ax=None,
    *,
    d_delta0=(0.02, 0.04, 0.06),
    mode=Mode.SLIP_FORWARD,
    u_r0: float = 0.0,
    legend: bool = True,
    title=True,
) -> ProgressionArtists:
    """Progression difference Delta delta [m] against delta_dot [m/s] for step lengths Delta delta_0 (paper Fig. 5).

    Delta delta = delta_{x0+Dx0} - delta_{x0} (the corrected sign, docs/model.md §3.7) from the two
    closed-form trajectories (lines), with the paper's square-root formula as markers. It
    decreases with delta_dot and delta_dot decreases with time in R_sl^f, so the step needed
    grows from Delta delta_0 as the walker waits: take the recovery step at once. The default
    x0 = (-0.35 m, 1.60 m/s) is fall-prone in forward slip at mu = 0.15, and stays falling
    (divergent margin < 0) for every default Delta delta_0.
    """
    p, mu, mode = _params(p), _mu(mu), Mode.parse(mode)
    ax = ax if ax is not None else _new_axes()
    colors = ["#1565c0", "#2e7d32", "#e65100", "#6a1b9a", "#37474f"]
    curves, formula = {}, {}
    d0, v0 = (float(x) for x in state)
    for j, dd0 in enumerate(float(x) for x in d_delta0):
        vgrid, traj, form = progression_difference(p, mu, state, dd0, mode=mode, u_r0=u_r0)
        color = colors[j % len(colors)]
        (line,) = ax.plot(vgrid, traj, color=color, linewidth=2.0, label=rf"$\Delta\delta_0 = {dd0:g}$ m")
        every = max(1, len(vgrid) // 16)
        (mk,) = ax.plot(
            vgrid[::every],
            form[::every],
            "o",
            color=color,
            markersize=4.5,
            markerfacecolor="white",
            linestyle="none",
            clip_on=False,
            zorder=4,
        )
        ax.axhline(dd0, color=color, linewidth=0.8, linestyle=":")
        curves[dd0], formula[dd0] = line, mk
    handles = list(curves.values()) + [
        Line2D([], [], color="0.3", linewidth=2.0, label="from the closed-form trajectories"),
        Line2D(
            [],
            [],
            marker="o",
            color="0.3",
            markerfacecolor="white",
            linestyle="none",
            label=r"paper's formula, sign corrected ($\delta_{x_0+\Delta x_0} - \delta_{x_0}$)",
        ),
        Line2D([], [], color="0.3", linestyle=":", linewidth=0.8, label=r"$\Delta\delta_0$ (step taken at $t = 0$)"),
    ]
    ax.set_xlim(0.0, v0)
    ax.set_ylim(0.0, None)
    ax.set_xlabel(_DELTA_DOT_LABEL)
    ax.set_ylabel(r"progression difference $\Delta\delta$ [m]")
    ax.grid(True, color="0.9")
    leg = None
    if legend:
        leg = ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.13),
            ncol=2,
            fontsize=8,
            frameon=False,
            title_fontsize=8,
            title=rf"$x_0 = ({d0:g}$ m, ${v0:g}$ m/s); time runs from right to left",
        )
    where = "" if mode is Mode.STICK else rf", $\mu = {mu:g}$"
    _set_title(ax, title, f"Distance between two manifolds ({_MODE_NAMES[mode]}{where})")
    return ProgressionArtists(ax, curves, formula, leg)


# ---------------------------------------------------------------------------------------------
# Fig. 6-like figures of one run


def _run_data(result):
    t, x = result.logs["state"]
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    return t, x[0] - x[2], x[1] - x[3], x[3]


def _event_groups(events, span: float, gap: float = 0.015) -> list[list[int]]:
    """Indices of events grouped where they are closer than `gap` of the time span (one label each)."""
    groups: list[list[int]] = []
    for i, e in enumerate(events):
        if groups and e["t"] - events[groups[-1][0]]["t"] <= gap * span:
            groups[-1].append(i)
        else:
            groups.append([i])
    return groups


def _intervals(times: np.ndarray, values: np.ndarray) -> dict:
    """value -> list of (start, width) runs of a piecewise-constant log."""
    out: dict = {}
    if times.size == 0:
        return out
    change = np.flatnonzero(np.diff(values) != 0) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [times.size - 1]])
    for s, e in zip(starts, ends, strict=True):
        out.setdefault(int(values[s]), []).append((times[s], max(times[e] - times[s], 0.0)))
    return out


PULSE_FRACTION = 0.01  # an ankle input shorter than this fraction of the time span gets a marker


def edge_crossings(result) -> list[tuple[float, float]]:
    """(t [s], x [m]) of every friction-patch edge x that the stance foot slides across, from the
    state log: x_f passes the edge between two samples and moved no faster than it was sliding
    (a step moves the foot in no time: it jumps, it does not slide across). The time is interpolated
    linearly (the Drake plant has a witness at the crossing, so a sample lies on it)."""
    t, x = result.logs["state"]
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    x_f, speed = x[2], np.abs(x[3])
    out = set()
    for edge in sorted({v for a, b, _ in result.config.terrain.patches for v in (a, b)}):
        off = x_f - edge
        nonzero = np.flatnonzero(off != 0.0)  # a sample on the edge: look at its neighbours
        for i, j in zip(nonzero[:-1], nonzero[1:], strict=True):
            moved, dt = abs(x_f[j] - x_f[i]), t[j] - t[i]
            slid = moved <= 1.5 * max(speed[i : j + 1].max(), 1e-12) * dt + 1e-12
            if off[i] * off[j] < 0.0 and slid:
                on = np.flatnonzero(off[i:j] == 0.0)
                out.add((float(t[i + on[0]]) if on.size else float(t[i] - off[i] * dt / (off[j] - off[i])), edge))
    return sorted(out)


def _pulses(t_u: np.ndarray, u: np.ndarray, span: float) -> list[tuple[float, float, float]]:
    """(t_start, t_end, u_r) of each run of the held (steps-post) ankle input away from 0 that lasts
    less than PULSE_FRACTION of span [s]."""
    runs = _intervals(t_u, (u != 0.0).astype(int)).get(1, [])
    return [(float(start), float(start + width), float(u[np.searchsorted(t_u, start)]))
            for start, width in runs if 0.0 < width < PULSE_FRACTION * span]  # fmt: skip


def plot_run(result, axes=None, *, title=True) -> RunArtists:
    """Time histories of one run with its events marked (the paper's Fig. 6 story, as plots).

    Five axes, top to bottom: delta [m], delta_dot [m/s], foot velocity x_f_dot [m/s], applied
    CoP offset u_r [m], and strips of the contact mode, the region (in the logged mode) and the
    friction under the foot (patches darker). Each event of `result.events` is a vertical line on
    every axis in its kind's colour, named above the top axis (events closer than 1.5 % of the span
    share a label); so is each crossing of a patch edge by the sliding foot (`edge_crossings`). An
    ankle input shorter than PULSE_FRACTION of the span (a 1 ms u_max at a slip onset) is pointed
    at and its duration written beside it. A fall ends the curves with an X, and the time after it
    is shaded. `axes`: five Axes, or None.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(9.0, 9.0), layout="constrained")
        axes = fig.subplots(5, 1, sharex=True, height_ratios=[1, 1, 1, 0.8, 0.6])
    axes = tuple(axes)
    if len(axes) != 5:
        raise ValueError(f"plot_run needs 5 axes, got {len(axes)}")
    t, delta, delta_dot, x_f_dot = _run_data(result)
    t_u, u = result.logs["applied_cop_offset"]
    lines = {}
    (lines["delta"],) = axes[0].plot(t, delta, color="#212121", linewidth=1.4)
    axes[0].set_ylabel(r"$\delta$ [m]")
    (lines["delta_dot"],) = axes[1].plot(t, delta_dot, color="#1565c0", linewidth=1.4)
    axes[1].set_ylabel(r"$\dot\delta$ [m/s]")
    (lines["x_f_dot"],) = axes[2].plot(t, x_f_dot, color="#6a1b9a", linewidth=1.4)
    axes[2].set_ylabel(r"$\dot x_f$ [m/s]")
    (lines["u_r"],) = axes[3].plot(
        np.asarray(t_u), np.asarray(u)[0], color="#e65100", linewidth=1.4, drawstyle="steps-post"
    )
    axes[3].set_ylabel(r"$u_r$ [m]")
    u_max = result.config.params.u_max
    axes[3].set_ylim(-1.25 * u_max if np.min(u) < 0 else -0.15 * u_max, 1.25 * u_max)
    for ax in axes[:4]:
        ax.grid(True, color="0.92")
        ax.axhline(0.0, color="0.6", linewidth=0.7, zorder=0)

    strip = axes[4]
    strips = {"region": {}, "contact_mode": {}, "ground": {}}
    t_m, modes = result.logs["contact_mode"]
    t_r, regions = result.logs["region"]
    t_s, states = result.logs["state"]
    mus = np.asarray(result.config.terrain.mu_at(np.asarray(states, dtype=float)[2]), dtype=float).reshape(1, -1)
    frictions = sorted(set(mus[0].tolist()))
    for row, (key, times, values, member_of, colors) in enumerate(
        (
            ("contact_mode", t_m, modes, Mode, {m: _MODE_COLORS[m] for m in Mode}),
            ("region", t_r, regions, Region, REGION_COLORS),
            ("ground", t_s, np.searchsorted(frictions, mus), frictions.__getitem__,
             {mu: _friction_color(mu) for mu in frictions}),
        )
    ):  # fmt: skip
        for value, spans in _intervals(np.asarray(times, dtype=float), np.asarray(values)[0].astype(int)).items():
            member = member_of(value)
            # Edges in the face colour keep intervals shorter than a pixel (a 1 ms fall-prone
            # moment at slip onset) visible as hairlines; above the event lines.
            coll = strip.broken_barh(
                spans, (row + 0.15, 0.7), facecolors=colors[member], edgecolors=colors[member], linewidths=0.8, zorder=2
            )
            strips[key][member] = coll
    strip.set_ylim(0.0, 3.0)
    strip.set_yticks([0.5, 1.5, 2.5], ["contact\nmode", "region", "under\nfoot"])
    strip.tick_params(axis="y", length=0)
    strip.set_xlabel("time $t$ [s]")
    strip_handles = [Patch(color=_MODE_COLORS[m], label=m.label) for m in Mode if m in strips["contact_mode"]]
    strip_handles += [Patch(color=REGION_COLORS[r], label=_REGION_NAMES[r]) for r in Region if r in strips["region"]]
    strip_handles += [Patch(color=_friction_color(mu), label=f"$\\mu = {mu:g}$") for mu in frictions]
    t0 = float(t[0]) if t.size else 0.0
    t_end = float(t[-1]) if t.size else 1.0
    span = max(t_end - t0, 1e-9)
    late = any(e["t"] >= t_end - 1e-3 * span for e in result.events)  # e.g. a fall ends the run
    strip.set_xlim(t0, t_end + (0.015 * span if late else 0.0))

    crossings = edge_crossings(result)
    # Events and patch-edge crossings in time order, labelled together above the top axis.
    named = [*(dict(e, index=i) for i, e in enumerate(result.events)),
             *({"t": t_x, "kind": "patch_edge", "x": x} for t_x, x in crossings)]  # fmt: skip
    named.sort(key=lambda e: e["t"])
    events = result.events
    marks = []
    labels: dict[int, Text] = {}
    top = axes[0]
    trans = blended_transform_factory(top.transData, top.transAxes)
    for group in _event_groups(named, span):
        kinds = []
        for i in group:
            kind = named[i]["kind"]
            if kind not in kinds:
                kinds.append(kind)
        first = named[group[0]]
        text = "\n".join(k.replace("_", " ") for k in kinds)
        color = "0.15" if len(kinds) > 1 else _EDGE_STYLE[0] if kinds == ["patch_edge"] else _event_style(kinds[0])[0]
        label = top.text(
            first["t"], 1.03, text, transform=trans, rotation=90, ha="center", va="bottom", fontsize=7.5, color=color
        )
        for i in group:
            labels[i] = label
    labels = {named[i].get("index", ("edge", named[i]["t"])): label for i, label in labels.items()}
    for i, e in enumerate(events):
        color, _, style = _event_style(e["kind"])
        vlines = tuple(
            ax.axvline(e["t"], color=color, linestyle=style, linewidth=1.0, zorder=1.5, gid=e["kind"]) for ax in axes
        )
        marks.append(EventMark(i, e["kind"], e["t"], vlines, labels.get(i)))
    edges = []
    for t_x, x in crossings:
        vlines = tuple(ax.axvline(t_x, color=_EDGE_STYLE[0], linestyle=_EDGE_STYLE[1], linewidth=0.9, zorder=1.4,
                                  gid="patch_edge") for ax in axes)  # fmt: skip
        edges.append(EdgeMark(t_x, x, vlines, labels.get(("edge", t_x))))
    pulses = []
    t_u, u_row = np.asarray(t_u, dtype=float), np.asarray(u, dtype=float)[0]
    for start, end, value in _pulses(t_u, u_row, span):
        (marker,) = axes[3].plot([0.5 * (start + end)], [value + 0.12 * u_max * np.sign(value)], "v" if value > 0
                                 else "^", color="#e65100", markersize=7, zorder=4, gid="pulse")  # fmt: skip
        text = axes[3].annotate(f"{1e3 * (end - start):.2g} ms", (0.5 * (start + end), value), xytext=(8, -4),
                                textcoords="offset points", fontsize=7.5, color="#e65100", va="top")  # fmt: skip
        pulses.append(PulseMark(start, end, value, marker, text))
    fall = ()
    falls = [e for e in events if e["kind"] == "fall"]
    if falls:  # the curves end here: an X on them, and the time after it shaded (not a jump of delta)
        e = falls[-1]
        fall = tuple(ax.plot([e["t"]], [e[key]], "X", color="black", markersize=8, markeredgecolor="white",
                             zorder=6, gid="fall")[0] for ax, key in ((axes[0], "delta"), (axes[1], "delta_dot")))
        fall += tuple(ax.axvspan(e["t"], t_end + 0.015 * span, color="0.85", alpha=0.6, lw=0, zorder=0.5, gid="fell")
                      for ax in axes)  # fmt: skip
    kinds_present = list(dict.fromkeys(e["kind"] for e in events))
    event_handles = [
        Line2D([], [], color=_event_style(k)[0], linestyle=_event_style(k)[2], label=k.replace("_", " "))
        for k in kinds_present
    ]
    if crossings:
        event_handles.append(Line2D([], [], color=_EDGE_STYLE[0], linestyle=_EDGE_STYLE[1], label="patch edge"))
    handles = event_handles + strip_handles
    strip.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.5),
        ncol=min(len(handles), 5),
        fontsize=8,
        frameon=False,
    )
    if title:
        fig = axes[0].figure
        counts = ", ".join(
            _count(result.summary.get(key, 0), noun)
            for key, noun in (("steps", "step"), ("slips", "slip"), ("recovery_steps", "recovery step"))
        )
        text = title if isinstance(title, str) else f"{result.scenario}: {result.outcome} ({counts})"
        fig.suptitle(text)
    return RunArtists(axes, lines, strips, marks, edges, pulses, fall)


def _friction_color(mu: float) -> str:
    """Ground colour by friction, as the Meshcat replay's: darker blue where more slippery."""
    from matplotlib.colors import to_hex

    shade = min(max(mu / 0.8, 0.0), 1.0)  # 0 (ice) .. 1 (mu >= 0.8, dry ground)
    slippery, dry = np.array([0.33, 0.62, 0.80]), np.array([0.93, 0.93, 0.93])  # not the slip-mode blues
    return to_hex(slippery + shade * (dry - slippery))


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _background(result) -> tuple[Mode, float]:
    """The mode and friction of the first slip onset (just after it), else stick at the start."""
    terrain = result.config.terrain
    for e in result.events:
        if e["kind"] == "slip_onset":
            return Mode.parse(e["after"]["mode"]), float(terrain.mu_at(e["after"]["x_f"]))
    t, x = result.logs["state"]
    return Mode.STICK, float(terrain.mu_at(float(np.asarray(x)[2, 0])))


def _pieces(result):
    """The logged path split at every event: (mode, delta, delta_dot) per piece, with each event's
    exact states before and after joined to the pieces they end and begin."""
    t, delta, delta_dot, _ = _run_data(result)
    _, modes = result.logs["contact_mode"]
    modes = np.asarray(modes)[0].astype(int)
    events = result.events
    times = [e["t"] for e in events]
    tol = 1e-12  # samples logged at an event instant carry either side's value: use the event's own
    bounds = [-math.inf] + times + [math.inf]
    pieces = []
    for j in range(len(bounds) - 1):
        lo, hi = bounds[j], bounds[j + 1]
        keep = (t > lo + tol) & (t < hi - tol)
        d, v = list(delta[keep]), list(delta_dot[keep])
        if j > 0:
            a = events[j - 1]["after"]
            d.insert(0, a["delta"])
            v.insert(0, a["delta_dot"])
            mode = Mode.parse(a["mode"])
        else:
            mode = Mode(int(modes[0])) if modes.size else Mode.STICK
        if j < len(events):
            d.append(events[j]["delta"])
            v.append(events[j]["delta_dot"])
        if len(d) >= 2:
            pieces.append((mode, np.array(d), np.array(v)))
    return pieces


def plot_run_phase(
    result,
    ax=None,
    *,
    mode=None,
    mu=None,
    xlim=None,
    ylim=None,
    reference: bool = True,
    legend: bool = True,
    title=True,
) -> PhaseArtists:
    """The run's path in the delta-delta_dot plane over the regions of the slip-onset mode (paper Fig. 6 (b)-(f)).

    Background: `plot_regions` of `mode` at `mu` (default: the mode and friction just after the
    first slip onset, stick at the start friction if nothing slips), with the normal-mode lines
    dashed grey for reference. The path is coloured by contact mode; steps (heel strikes,
    recovery steps) are arrows from the state before to the state after, horizontal jumps when
    delta_dot is continuous; every event is a marker at the state just before it.
    xlim [m], ylim [m/s] default to the path's extent.
    """
    bg_mode, bg_mu = _background(result)
    mode = bg_mode if mode is None else Mode.parse(mode)
    mu = bg_mu if mu is None else _mu(mu)
    p = result.config.params
    ax = ax if ax is not None else _new_axes((7.0, 5.4))
    pieces = _pieces(result)
    all_d = np.concatenate([d for _, d, _ in pieces] + [[e["after"]["delta"] for e in result.events] or [0.0]])
    all_v = np.concatenate([v for _, _, v in pieces] + [[e["after"]["delta_dot"] for e in result.events] or [0.0]])
    if xlim is None:
        lo, hi = float(np.min(all_d)), float(np.max(all_d))
        pad = 0.08 * max(hi - lo, 0.05)
        xlim = (lo - pad, hi + pad)
    if ylim is None:
        lo, hi = float(np.min(all_v)), float(np.max(all_v))
        pad = 0.1 * max(hi - lo, 0.1)
        ylim = (min(lo - pad, 0.0) if lo < 0.25 * hi else lo - pad, hi + pad)
    xlim, ylim = _limits("xlim", xlim), _limits("ylim", ylim)
    background = plot_regions(
        p, mu, mode, ax, xlim=xlim, ylim=ylim, labels=False, legend=False, title=False, alpha=0.85
    )
    ref = {}
    if reference and mode is not Mode.STICK:
        for kind in ("rs", "rf"):
            ref[f"n_{kind}"] = _boundary(ax, p, mu, Mode.STICK, kind, xlim, ylim, linewidth=1.1, alpha=0.6, zorder=2.5)
    path, seen = [], set()
    for piece_mode, d, v in pieces:
        label = f"path: {piece_mode.label}" if piece_mode not in seen else "_nolegend_"
        seen.add(piece_mode)
        (line,) = ax.plot(
            d, v, color=_MODE_COLORS[piece_mode], linewidth=1.8, zorder=5, label=label, solid_capstyle="round"
        )
        path.append(line)
    marks, kinds_seen = [], set()
    for i, e in enumerate(result.events):
        color, marker, _ = _event_style(e["kind"])
        label = e["kind"].replace("_", " ") if e["kind"] not in kinds_seen else "_nolegend_"
        kinds_seen.add(e["kind"])
        size = 11 if marker == "*" else 6.5
        (mk,) = ax.plot(
            [e["delta"]],
            [e["delta_dot"]],
            marker,
            color=color,
            markersize=size,
            markeredgecolor="white",
            markeredgewidth=0.6,
            zorder=7,
            linestyle="none",
            label=label,
            gid=e["kind"],
        )
        jump = None
        after = e["after"]
        if e["kind"] in _STEP_KINDS or abs(after["delta"] - e["delta"]) > 1e-9:
            jump = ax.annotate(
                "",
                xy=(after["delta"], after["delta_dot"]),
                xytext=(e["delta"], e["delta_dot"]),
                zorder=6,
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": color,
                    "linestyle": "--",
                    "linewidth": 1.1,
                    "shrinkA": 3,
                    "shrinkB": 0,
                    "mutation_scale": 12,
                },
            )
        marks.append(EventMark(i, e["kind"], e["t"], marker=mk, jump=jump))
    if legend:
        fill_handles = _region_patches(mode, [r for r in Region if r in background.fills])
        handles = fill_handles + list(background.lines.values()) + list(ref.values())
        handles += [h for h in path + [m.marker for m in marks] if not h.get_label().startswith("_")]
        ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    where = "" if mode is Mode.STICK else rf" at $\mu = {mu:g}$"
    name = result.scenario if result.outcome == result.scenario else f"{result.scenario} ({result.outcome})"
    _set_title(ax, title, f"{name}: path over the regions of {mode.label}{where}")
    return PhaseArtists(ax, background, mode, mu, path, ref, marks)


# ---------------------------------------------------------------------------------------------
# Files


def _png(fig: Figure, dpi: float) -> bytes:
    """The figure rendered as PNG bytes, in memory."""
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi)
    finally:
        fig.clear()  # a bare Figure is not registered with pyplot: nothing else holds it
    return buf.getvalue()


def write_paper_figures(out_dir, p: WalkerParams | None = None, mu: float = 0.15, dpi: float = 200) -> list[Path]:
    """Write `paper_figures` as PNGs in out_dir (all rendered first, then written together atomically: a
    failure writes none); returns their paths (PAPER_FIGURES order)."""
    out = Path(out_dir)
    return write_files({out / name: png for name, png in paper_figures(p, mu, dpi).items()})


def paper_figures(p: WalkerParams | None = None, mu: float = 0.15, dpi: float = 200) -> dict[str, bytes]:
    """The paper's Figs. 2-5, reproduced: {file name: PNG bytes} in PAPER_FIGURES order.

    fig2 manifolds (normal above, forward slip below), fig3 regions (normal above, forward slip
    below) and the backward-slip regions (not in the paper), fig4 the nine sets, fig5 the
    progression difference (the paper's Fig. 5) and the step growth with delay for the state
    (-0.40 m, 0.50 m/s) of the docs/model.md §3.7 table. mu [-] is the friction of the slip figures.
    No Drake.
    """
    p, mu = _params(p), _mu(mu)
    pngs = []

    fig = Figure(figsize=(6.4, 9.0), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    plot_manifolds(p, mu, Mode.STICK, top, legend=False)
    plot_manifolds(p, mu, Mode.SLIP_FORWARD, bottom, legend=False)
    top.set_xlabel("")
    fig.legend(handles=_manifold_handles(), loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    pngs.append(_png(fig, dpi))

    fig = Figure(figsize=(6.4, 9.0), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    plot_regions(p, mu, Mode.STICK, top, title="Safe, recoverable and falling sets for the non-slip case")
    plot_regions(
        p, mu, Mode.SLIP_FORWARD, bottom, title=rf"Safe, recoverable and falling sets for the slip case, $\mu = {mu:g}$"
    )
    top.set_xlabel("")
    pngs.append(_png(fig, dpi))

    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    ax = fig.add_subplot()
    plot_regions(
        p,
        mu,
        Mode.SLIP_BACKWARD,
        ax,
        xlim=(-0.4, 0.4),
        ylim=(-1.6, 1.6),
        title=rf"Backward slip (not in the paper), $\mu = {mu:g}$",
    )
    pngs.append(_png(fig, dpi))

    fig = Figure(figsize=(6.4, 5.6), layout="constrained")
    plot_nine_sets(p, mu, fig.add_subplot())
    pngs.append(_png(fig, dpi))

    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    plot_progression_difference(p, mu, ax=fig.add_subplot())
    pngs.append(_png(fig, dpi))

    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    plot_step_growth(p, mu, ax=fig.add_subplot())
    pngs.append(_png(fig, dpi))
    return dict(zip(PAPER_FIGURES, pngs, strict=True))


def write_run_figures(result, out_dir, *, dpi: float = 150) -> list[Path]:
    """Write `run_figures` as PNGs in out_dir (together, atomically); returns the paths."""
    out = Path(out_dir)
    return write_files({out / name: png for name, png in run_figures(result, dpi=dpi).items()})


def run_figures(result, *, dpi: float = 150) -> dict[str, bytes]:
    """One run's figures (RUN_FIGURES: time histories, phase plane): {file name: PNG bytes}."""
    fig = Figure(figsize=(9.0, 9.5), layout="constrained")
    axes = fig.subplots(5, 1, sharex=True, height_ratios=[1, 1, 1, 0.8, 0.8])
    plot_run(result, axes)
    pngs = [_png(fig, dpi)]
    fig = Figure(figsize=(8.0, 5.6), layout="constrained")
    plot_run_phase(result, fig.add_subplot())
    pngs.append(_png(fig, dpi))
    return dict(zip(RUN_FIGURES, pngs, strict=True))


class SlipVerdictArtists(NamedTuple):
    ax: object
    mesh: object  # QuadMesh: 1 where the slip-mode verdict holds, 0 where the hybrid outcome differs
    lines: dict  # boundary lines of the forward-slip mode, keyed like analysis.boundary_lines
    legend: object


def plot_slip_verdict(p: WalkerParams, mu: float, foot_speed: float, ax=None, *, xlim=(-0.35, 0.05),
                      ylim=(-0.3, 1.2), n=25, legend=True, title=True) -> SlipVerdictArtists:  # fmt: skip
    """Where the forward-slip verdict holds for a foot sliding at foot_speed [m/s] (docs/model.md §1 caveat):
    grey where the slip-mode label equals the hybrid model's outcome, red where the slip ends too
    soon and the label is wrong; the forward-slip boundary lines drawn over it. Costs n^2 hybrid runs."""
    from matplotlib.patches import Patch

    from drake_slip.verdict import verdict_grid

    p, mu = _params(p), _mu(mu)
    ax = ax if ax is not None else _new_axes()
    d, v, slip, hybrid = verdict_grid(p, mu, foot_speed, xlim=xlim, ylim=ylim, n=n)
    holds = (slip == hybrid).astype(float)
    mesh = ax.pcolormesh(d, v, holds, cmap=_verdict_cmap(), vmin=0.0, vmax=1.0, shading="nearest", zorder=0)
    lines = {f"sl_{kind}": _boundary(ax, p, mu, Mode.SLIP_FORWARD, kind, xlim, ylim) for kind in ("rs", "rf")}
    _phase_axes(ax, xlim, ylim)
    leg = None
    if legend:
        patches = [Patch(color="#d9d9d9", label="slip-mode verdict holds"),
                   Patch(color="#e57373", label="the slip ends: verdict wrong")]  # fmt: skip
        leg = ax.legend(handles=[*patches, *lines.values()], loc="upper right", fontsize=8, framealpha=0.9)
    _set_title(ax, title, rf"Forward slip at $\dot x_f = {foot_speed:g}$ m/s, $\mu = {mu:g}$")
    return SlipVerdictArtists(ax, mesh, lines, leg)


def _verdict_cmap():
    from matplotlib.colors import ListedColormap

    return ListedColormap(["#e57373", "#d9d9d9"])
