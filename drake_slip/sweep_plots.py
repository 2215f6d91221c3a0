"""Maps of a sweep over (patch mu x reaction delay): what the simulation did, the prediction on top.

matplotlib only, in the style of `plots`: the plot function takes `ax=None` and returns its
artists; the file writer draws on bare `matplotlib.figure.Figure`s and writes each PNG atomically.

A cell holds the cases whose (mu, reaction delay) fall in it, averaged over every other dimension
of the sweep. Its colour is a simulated fraction and the dot at its centre the predicted fraction
of the same thing, in the same colour scale; the dashed line is where the predicted fraction
crosses 50 %. A dot that matches its cell means the prediction matches the simulation there.
Grids use their own values as cells; random samples are binned. Two comparisons (COMPARISONS),
one file each:

- recovery_map.png: the walk's recovery rate (outcome != fell) against the paper's closed form
  (predicted_one_step: one-step recoverable, assuming the slip persists);
- first_step_map.png: the fraction whose first recovery step was long enough (one_step_observed)
  against the forecast from the slip onset (predicted_first_step).

The maps show the rows of the spec's first policy. A sweep with the oracle (--oracle) also writes
oracle_comparison.png: over every swept dimension, the fraction of slipped cases the oracle says one
(two) steps recover, the paper's closed form says one step recovers, and each policy recovered.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from drake_slip.hybrid import STEP_MODEL_NAMES
from drake_slip.outputs import atomic_write_bytes

__all__ = [
    "COMPARISONS",
    "FIRST_STEP_FIGURE",
    "MAP_FIGURE",
    "ORACLE_FIGURE",
    "Comparison",
    "MapData",
    "RecoveryMapArtists",
    "map_data",
    "map_figure",
    "plot_oracle_comparison",
    "plot_recovery_map",
    "write_sweep_figures",
]

MAP_FIGURE = "recovery_map.png"
ORACLE_FIGURE = "oracle_comparison.png"
FIRST_STEP_FIGURE = "first_step_map.png"
CMAP = "RdYlGn"  # red: falls, green: recovers
MAX_CATEGORIES = 24  # more distinct values than this on an axis are binned
MIN_PER_CELL = 5  # binning aims at this many cases per cell on average
TEXT_CELLS = 100  # cells are annotated with their rates up to this many
_LABELS = {
    "mu": r"patch friction $\mu$ [-]",
    "reaction_delay": "reaction delay [s]",
}
_OTHER = (  # (column, label, unit) of the dimensions the map averages over
    ("patch_offset", "patch offset", "m"),
    ("patch_length", "patch length", "m"),
    ("speed", "speed", "m/s"),
    ("step_length", "step length", "m"),
    ("u_max", "u_max", "m"),
    ("max_step", "max step", "m"),
)


class Comparison(NamedTuple):
    """What a map compares: a simulated fact of each row and the results.csv column predicting it."""

    figure: str  # file name
    simulated: str  # "survived" (outcome != fell) or a bool column
    predicted: str  # a bool column
    title: str
    cell_label: str
    dot_label: str


COMPARISONS = {
    "recovery": Comparison(
        MAP_FIGURE, "survived", "predicted_one_step", "Recovery rate",
        "cell colour: simulated recovery rate (outcome != fell)",
        "dot colour: predicted one-step recoverable fraction (paper closed form, the slip persists)",
    ),
    "first_step": Comparison(
        FIRST_STEP_FIGURE, "one_step_observed", "predicted_first_step", "First recovery step long enough",
        "cell colour: simulated fraction whose first step was long enough (or not needed)",
        "dot colour: forecast fraction (forecast_first_step from the slip onset)",
    ),
}  # fmt: skip


def _simulated(row: dict, column: str) -> bool:
    return row["outcome"] != "fell" if column == "survived" else bool(row[column])


class MapData(NamedTuple):
    """Cell centres and edges of both axes and per-cell statistics (arrays ny x nx, NaN where empty)."""

    x_centers: np.ndarray
    x_edges: np.ndarray
    y_centers: np.ndarray
    y_edges: np.ndarray
    rate: np.ndarray  # simulated fraction (the comparison's `simulated`)
    predicted: np.ndarray  # predicted fraction (its `predicted` column)
    count: np.ndarray  # cases per cell (int)
    binned: tuple[bool, bool]  # (x, y): binned (random sample) rather than one cell per value


class RecoveryMapArtists(NamedTuple):
    mesh: object  # QuadMesh of the simulated rate
    dots: object  # PathCollection of the predicted fraction
    contour: object | None  # the predicted 50 % line (None when it cannot be drawn)
    texts: list  # per-cell annotations
    data: MapData


def _axis(values: np.ndarray, n_cases: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """(centres, edges, cell index of each value, binned) of one map axis."""
    distinct = np.unique(values)
    if len(distinct) <= MAX_CATEGORIES:
        if len(distinct) == 1:
            half = 0.5 * (abs(distinct[0]) * 0.2 or 0.02)
            edges = np.array([distinct[0] - half, distinct[0] + half])
        else:
            mid = 0.5 * (distinct[1:] + distinct[:-1])
            edges = np.concatenate(
                [[distinct[0] - (mid[0] - distinct[0])], mid, [distinct[-1] + (distinct[-1] - mid[-1])]]
            )
        return distinct, edges, np.searchsorted(distinct, values), False
    bins = int(np.clip(math.sqrt(n_cases / MIN_PER_CELL), 3, 10))  # 10 x 10 cells still hold their numbers
    edges = np.linspace(distinct[0], distinct[-1], bins + 1)
    index = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1)
    return 0.5 * (edges[1:] + edges[:-1]), edges, index, True


def map_data(rows: list[dict], x: str = "mu", y: str = "reaction_delay", comparison: str = "recovery") -> MapData:
    """Per-cell simulated and predicted fractions (COMPARISONS[comparison]) over (x, y) of the rows
    that ran (not errors)."""
    c = COMPARISONS[comparison]
    rows = [r for r in rows if r["outcome"] != "error"]
    if not rows:
        raise ValueError("rows must hold at least one case that ran (every case failed)")
    xv = np.array([r[x] for r in rows], dtype=float)
    yv = np.array([r[y] for r in rows], dtype=float)
    survived = np.array([_simulated(r, c.simulated) for r in rows], dtype=float)
    predicted = np.array([bool(r[c.predicted]) for r in rows], dtype=float)
    xc, xe, xi, xb = _axis(xv, len(rows))
    yc, ye, yi, yb = _axis(yv, len(rows))
    shape = (len(yc), len(xc))
    count = np.zeros(shape, dtype=int)
    np.add.at(count, (yi, xi), 1)
    sums = np.zeros(shape)
    np.add.at(sums, (yi, xi), survived)
    psums = np.zeros(shape)
    np.add.at(psums, (yi, xi), predicted)
    with np.errstate(invalid="ignore", divide="ignore"):
        rate, pred = sums / count, psums / count
    return MapData(xc, xe, yc, ye, rate, pred, count, (xb, yb))


def plot_recovery_map(
    rows: list[dict], ax=None, *, title=True, colorbar: bool = True, comparison: str = "recovery"
) -> RecoveryMapArtists:
    """A simulated fraction over (patch mu x reaction delay), with its prediction on top
    (COMPARISONS[comparison]; the default: recovery rate against the paper's closed form)."""
    import matplotlib as mpl

    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.figure(figsize=(7.0, 5.2), layout="constrained").add_subplot()
    d = map_data(rows, comparison=comparison)
    # The middle of RdYlGn: light enough for black text on every cell.
    cmap = mpl.colors.ListedColormap(mpl.colormaps[CMAP](np.linspace(0.1, 0.9, 256)), name="sweep").with_extremes(
        bad="#dddddd"
    )
    norm = mpl.colors.Normalize(0.0, 1.0)
    mesh = ax.pcolormesh(
        d.x_edges, d.y_edges, np.ma.masked_invalid(d.rate), cmap=cmap, norm=norm, edgecolors="white", linewidth=0.8
    )
    X, Y = np.meshgrid(d.x_centers, d.y_centers)
    filled = d.count > 0
    n_cells = d.rate.size
    size = 110.0 if n_cells <= 60 else 55.0 if n_cells <= TEXT_CELLS else 18.0
    dots = ax.scatter(
        X[filled],
        Y[filled],
        c=d.predicted[filled],
        cmap=cmap,
        norm=norm,
        s=size,
        edgecolors="black",
        linewidths=0.8,
        zorder=3,
    )
    contour = None
    if len(d.x_centers) >= 2 and len(d.y_centers) >= 2 and filled.all():
        p = d.predicted
        if p.min() < 0.5 < p.max():
            contour = ax.contour(X, Y, p, levels=[0.5], colors="black", linestyles="--", linewidths=1.4, zorder=2)
    texts = []
    if n_cells <= TEXT_CELLS:
        # The simulated rate above the dot, the predicted fraction (in italics) below it.
        dy = np.diff(d.y_edges)
        for j, i in zip(*np.nonzero(filled), strict=True):
            x0, y0, h = d.x_centers[i], d.y_centers[j], dy[j]
            common = {"ha": "center", "va": "center", "color": "black", "zorder": 4}
            texts.append(ax.text(x0, y0 + 0.3 * h, f"{100 * d.rate[j, i]:.0f}%", fontsize=7.5, **common))
            texts.append(
                ax.text(x0, y0 - 0.3 * h, f"{100 * d.predicted[j, i]:.0f}%", fontsize=6.5, style="italic", **common)
            )
    ax.set_xlim(d.x_edges[0], d.x_edges[-1])
    ax.set_ylim(d.y_edges[0], d.y_edges[-1])
    ax.set_xlabel(_LABELS["mu"] + (" (binned)" if d.binned[0] else ""))
    ax.set_ylabel(_LABELS["reaction_delay"] + (" (binned)" if d.binned[1] else ""))
    for axis, centers, binned in ((ax.xaxis, d.x_centers, d.binned[0]), (ax.yaxis, d.y_centers, d.binned[1])):
        if not binned and len(centers) <= 12:
            axis.set_ticks(centers, [f"{c:g}" for c in centers])
    if title is True:
        ax.set_title(_default_title(rows, COMPARISONS[comparison]))
    elif title:
        ax.set_title(str(title))
    if colorbar:
        cb = ax.figure.colorbar(mesh, ax=ax, shrink=0.9)
        cb.set_label("fraction of cases: simulated (cells), predicted (dots)")
    return RecoveryMapArtists(mesh, dots, contour, texts, d)


def _default_title(rows: list[dict], c: Comparison) -> str:
    models = sorted({r["step_model"] for r in rows})
    return f"{c.title} over patch friction and reaction delay, step model {', '.join(models)}"


def _context(rows: list[dict]) -> str:
    """The other dimensions, fixed or averaged over, in one line."""
    parts = []
    for column, label, unit in _OTHER:
        values = sorted({r[column] for r in rows})
        if len(values) == 1:
            parts.append(f"{label} {values[0]:.3g} {unit}")
        else:
            parts.append(f"{label} {values[0]:.3g}-{values[-1]:.3g} {unit} (averaged)")
    return "; ".join(parts)


def _wrap(parts: list[str], width: int) -> str:
    """Join parts with "; " into lines of at most `width` characters, never breaking inside a part."""
    lines = [parts[0]]
    for part in parts[1:]:
        if len(lines[-1]) + 2 + len(part) > width:
            lines[-1] += ";"
            lines.append(part)
        else:
            lines[-1] += "; " + part
    return "\n".join(lines)


def _legend_handles(c: Comparison) -> list:
    return [
        Patch(facecolor="#9ccf7e", edgecolor="white", label=c.cell_label),
        Line2D(
            [],
            [],
            marker="o",
            linestyle="",
            markerfacecolor="#9ccf7e",
            markeredgecolor="black",
            markersize=8,
            label=c.dot_label,
        ),
        Line2D([], [], color="black", linestyle="--", label="dashed: where the predicted fraction is 50 %"),
        Line2D([], [], linestyle="", label="numbers: simulated fraction (top), predicted fraction (bottom, italic)"),
        Patch(facecolor="#dddddd", label="grey: no cases"),
    ]


def _save(fig: Figure, path: Path, dpi: float) -> Path:
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi)
    finally:
        fig.clear()
    return atomic_write_bytes(path, buf.getvalue())


def write_sweep_figures(rows: list[dict], out_dir, *, spec=None, dpi: float = 150) -> list[Path]:
    """Write one map per COMPARISONS entry into out_dir (one panel per step model); returns the
    paths. Nothing is written when no case ran (every case failed)."""
    first = spec.policies[0] if spec is not None else rows[0]["policy"] if rows else "paper"
    primary = [r for r in rows if r["policy"] == first]
    ran = [r for r in primary if r["outcome"] != "error"]
    if not ran:
        return []
    paths = [_write_map(primary, ran, name, Path(out_dir), spec, dpi) for name in COMPARISONS]
    if spec is not None and spec.oracle:
        fig = Figure(figsize=(12.0, 7.5), layout="constrained")
        plot_oracle_comparison([r for r in rows if r["outcome"] != "error"], fig=fig, spec=spec)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        paths.append(atomic_write_bytes(Path(out_dir) / ORACLE_FIGURE, buf.getvalue()))
    return paths


_SERIES = (  # (label, how a slipped case's rows give 0/1, style)
    ("oracle: one step recovers", lambda rows: rows[0]["oracle_recoverable"], dict(color="black", lw=2.2)),
    ("oracle: two steps recover", lambda rows: rows[0]["oracle_recoverable_2"], dict(color="black", ls=":")),
    ("paper closed form (slip persists)", lambda rows: rows[0]["predicted_one_step"], dict(color="purple", ls="--")),
)
_POLICY_STYLE = {"paper": dict(color="tab:red", marker="o", ms=4), "hybrid": dict(color="tab:green", marker="s", ms=4)}


def plot_oracle_comparison(rows: list[dict], *, fig=None, spec=None, bins: int = 8):
    """The oracle, the paper's closed form and each policy side by side over the swept dimensions:
    one panel per dimension that varies, the fraction of slipped cases (binned along it) that each
    says is recoverable (the oracle with one and two steps, the closed form) or that each policy
    recovered. Returns the figure."""
    if fig is None:
        fig = Figure(figsize=(12.0, 7.5), layout="constrained")
    by_case: dict[int, list[dict]] = {}
    for r in rows:
        if r["slips"] and r["oracle_recoverable"] is not None:
            by_case.setdefault(r["case"], []).append(r)
    cases = list(by_case.values())
    policies = sorted({r["policy"] for r in rows}, key=lambda p: (p != "paper", p))
    dims = [d for d in _DIMENSION_LABELS if len({c[0][d] for c in cases}) > 1]
    if not dims or not cases:
        ax = fig.subplots()
        ax.text(0.5, 0.5, "no slipped case varies along a dimension", ha="center", va="center")
        ax.set_axis_off()
        return fig
    ncols = min(3, len(dims))
    nrows = math.ceil(len(dims) / ncols)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False).ravel())
    for ax, dim in zip(axes, dims, strict=False):
        if dim == "step_model":
            keys = sorted({c[0][dim] for c in cases})
            groups = [[c for c in cases if c[0][dim] == k] for k in keys]
            xs, ticks = np.arange(len(keys), dtype=float), keys
        else:
            values = np.array([c[0][dim] for c in cases], dtype=float)
            finite = np.isfinite(values)
            lo, hi = values[finite].min(), values[finite].max()
            edges = np.linspace(lo, hi, bins + 1)
            index = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1)
            groups = [[c for c, i in zip(cases, index, strict=True) if i == b] for b in range(bins)]
            xs, ticks = 0.5 * (edges[:-1] + edges[1:]), None
        keep = [i for i, g in enumerate(groups) if g]
        for label, value, style in _SERIES:
            ax.plot(xs[keep], [np.mean([bool(value(c)) for c in groups[i]]) for i in keep], label=label, **style)
        for policy in policies:
            rate = [np.mean([next(r for r in c if r["policy"] == policy)["outcome"] != "fell" for c in groups[i]])
                    for i in keep]  # fmt: skip
            ax.plot(xs[keep], rate, label=f"policy {policy}: recovered", **_POLICY_STYLE.get(policy, {}))
        if ticks is not None:
            ax.set_xticks(xs, ticks)
        ax.set_xlabel(_DIMENSION_LABELS[dim])
        ax.set_ylim(-0.03, 1.03)
        ax.set_ylabel("fraction of slipped cases")
        ax.grid(alpha=0.3)
    for ax in axes[len(dims) :]:
        ax.set_axis_off()
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=8.5, frameon=False)
    head = f"How good are the paper's estimate and its controller? {len(cases)} slipped cases"
    if spec is not None:
        design = "grid" if spec.is_grid else f"random sample, seed {spec.seed}"
        head += f" of {spec.n_cases} ({design}), {spec.engine} engine"
    fig.suptitle(head, fontsize=10)
    return fig


_DIMENSION_LABELS = {
    "mu": r"patch friction $\mu$ [-]",
    "patch_offset": "patch offset [m]",
    "patch_length": "patch length [m]",
    "speed": "walking speed [m/s]",
    "step_length": "step length [m]",
    "reaction_delay": "reaction delay [s]",
    "u_max": r"$u_{max}$ [m]",
    "max_step": "max step [m]",
    "step_model": "step model",
}


def _write_map(rows: list[dict], ran: list[dict], name: str, out_dir: Path, spec, dpi: float) -> Path:
    return _save(map_figure(rows, ran, name, spec=spec), out_dir / COMPARISONS[name].figure, dpi)


TITLE_CHARACTERS_PER_INCH = 13.0  # at the title's 9.5 pt, with room to spare: lines are wrapped to fit


def map_figure(rows: list[dict], ran: list[dict], name: str = "recovery", *, spec=None) -> Figure:
    """The figure of `write_sweep_figures` for one comparison: a panel per step model of the cases
    that ran (`ran`, of `rows`), a shared colour bar, a title wrapped to the figure's width and the legend."""
    c = COMPARISONS[name]
    models = [m for m in STEP_MODEL_NAMES if any(r["step_model"] == m for r in ran)]
    width = 6.4 * len(models) + 1.2  # [in]
    fig = Figure(figsize=(width, 6.6 if len(models) == 1 else 6.0), layout="constrained")
    axes = fig.subplots(1, len(models), squeeze=False)[0]
    for ax, model in zip(axes, models, strict=True):
        subset = [r for r in ran if r["step_model"] == model]
        artists = plot_recovery_map(
            subset, ax, title=f"step model {model} ({len(subset)} cases)", colorbar=False, comparison=name
        )
    fig.colorbar(
        artists.mesh, ax=list(axes), shrink=0.9, label="fraction of cases: simulated (cells), predicted (dots)"
    )
    parts = _context(ran).split("; ")
    if spec is not None:
        design = "grid" if spec.is_grid else f"random sample, seed {spec.seed}"
        parts = [f"{len(rows)} cases ({design}), {spec.engine} engine",
                 f"{spec.duration:g} s simulated after the heel strike on the patch", *parts]  # fmt: skip
    columns = int(TITLE_CHARACTERS_PER_INCH * width)
    fig.suptitle(f"{c.title} over patch friction x reaction delay\n" + _wrap(parts, columns), fontsize=9.5)
    ncol = 1 if len(models) == 1 else 2
    fig.legend(handles=_legend_handles(c), loc="outside lower center", ncol=ncol, fontsize=8, frameon=False)
    return fig
