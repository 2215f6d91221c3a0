"""The figures (drake_slip.plots) draw exactly what the closed-form analysis says.

Every check reads the artists back and compares them with drake_slip.analysis (or docs/model.md's
printed numbers), never with plots.py's own arithmetic. Plots are drawn on bare
matplotlib Figures, so no pyplot figure is ever opened unless a test asks for one.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")  # before pyplot: the tests are headless

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

from drake_slip import analysis, plots  # noqa: E402
from drake_slip.labels import Mode, Region  # noqa: E402
from drake_slip.params import WalkerParams  # noqa: E402

P = WalkerParams()
MUS = (0.15, 0.04)  # mu z_c > r1 u_max (nine sets in Q2) and mu z_c < r1 u_max (eight)
# A line is drawn through two exact points; fitting them back costs a few ulps of O(10) numbers.
FIT_TOL = 1e-9
# Closed-form point coordinates: a handful of float operations.
EXACT = 1e-12
# docs/model.md §3.7 prints x_st to three decimals: rounding error 5e-4.
TABLE_TOL = 1e-3
# Delta delta from resampled trajectories vs the square-root formula: linear interpolation on
# 8000 time samples of a smooth curve; measured worst error ~1e-8 m.
INTERP_TOL = 1e-6
# Rendered pixels: antialiasing touches only pixels within ~2 px of an edge; sample farther away.
PIXEL_CLEARANCE = 5.0  # [px]
COLOR_TOL = 2.0 / 255.0
MODEL_TABLE = {  # docs/model.md §3.7: state (-0.40, 0.50), x_st at t = 0, 0.05, 0.1, 0.2 s
    (Mode.STICK, 0.0): (0.240, 0.281, 0.329, 0.450),
    (Mode.STICK, P.u_max): (0.240, 0.272, 0.309, 0.403),
    (Mode.SLIP_FORWARD, 0.0): (0.207, 0.373, 0.669, 2.161),
    (Mode.SLIP_FORWARD, P.u_max): (0.207, 0.330, 0.549, 1.653),
}


def _axes(figsize=(6.4, 4.8)):
    """An Axes on a bare Figure (not registered with pyplot)."""
    return Figure(figsize=figsize).add_subplot()


def _fit(line):
    """(slope, intercept) of a Line2D's data."""
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    slope, intercept = np.polyfit(x, y, 1)
    assert np.allclose(slope * x + intercept, y, atol=FIT_TOL), "the line's points are not collinear"
    return slope, intercept


def _grid_points(xlim, ylim, n=41):
    """Sample states over the view, offset from round numbers so none sits on a line."""
    d = np.linspace(*xlim, n)[1:-1] + 1.234e-4
    v = np.linspace(*ylim, n)[1:-1] + 2.345e-4
    D, V = np.meshgrid(d, v)
    return D.ravel(), V.ravel()


def _polygon_of(fills, d, v):
    """For each state, the key of the filled polygon containing it (None if none)."""
    keys = np.full(d.size, None, dtype=object)
    for key, coll in fills.items():
        inside = MplPath(coll.get_paths()[0].vertices).contains_points(np.column_stack([d, v]))
        assert not np.any(inside & (keys != None)), "filled polygons overlap"  # noqa: E711
        keys[inside] = key
    return keys


def _tiles_the_view(fills, xlim, ylim):
    """The filled polygons' areas add up to the view's area (with no overlap: no gaps either)."""
    total = 0.0
    for coll in fills.values():
        x, y = coll.get_paths()[0].vertices.T
        total += abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0
    return total == pytest.approx((xlim[1] - xlim[0]) * (ylim[1] - ylim[0]), rel=1e-12)


@pytest.fixture(autouse=True)
def no_pyplot_leaks():
    """Every test starts and must end without open pyplot figures."""
    plt.close("all")
    yield
    leaked = plt.get_fignums()
    plt.close("all")
    assert not leaked, f"pyplot figures left open: {leaked}"


@pytest.fixture(scope="module")
def run():
    """A short paper-example run on the Drake diagram (heel strikes, slip, recovery step)."""
    from drake_slip.scenarios import run_scenario

    return run_scenario("paper-example", duration=2.0)


# --- Fig. 3 -------------------------------------------------------------------------------------


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", list(Mode), ids=lambda m: m.label)
def test_region_lines_are_the_analysis_boundary_lines(mode, mu):
    """Fig. 3's B^rs and B^rf Line2Ds have analysis.boundary_lines' slope and intercept."""
    art = plots.plot_regions(P, mu, mode, _axes())
    prefix = {Mode.STICK: "n", Mode.SLIP_FORWARD: "sl", Mode.SLIP_BACKWARD: "slb"}[mode]
    assert set(art.lines) == {f"{prefix}_rs", f"{prefix}_rf"}
    expected = analysis.boundary_lines(P, mu)
    for key, line in art.lines.items():
        assert line.get_gid() == f"B_{prefix}^{key.split('_')[1]}"
        assert _fit(line) == pytest.approx(expected[key], abs=FIT_TOL)


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", list(Mode), ids=lambda m: m.label)
def test_region_polygons_match_classify(mode, mu):
    """Every sampled state lies in exactly the filled polygon of its analysis.classify region, in its colour."""
    xlim, ylim = (-0.4, 0.05), (0.0, 1.6)
    art = plots.plot_regions(P, mu, mode, _axes(), xlim=xlim, ylim=ylim)
    d, v = _grid_points(xlim, ylim)
    found = _polygon_of(art.fills, d, v)
    expected = analysis.classify(d, v, P, mode, mu)
    assert all(Region(e) is f for e, f in zip(expected, found, strict=True))
    assert _tiles_the_view(art.fills, xlim, ylim)
    for region, coll in art.fills.items():
        assert np.allclose(coll.get_facecolor()[0][:3], to_rgb(plots.REGION_COLORS[region]))


@pytest.mark.parametrize("mode", list(Mode), ids=lambda m: m.label)
def test_rendered_region_colours_match_classify(mode):
    """In the rendered PNG, the pixel at each sampled state (away from lines) has its region's colour."""
    mu, xlim, ylim = 0.15, (-0.4, 0.05), (0.0, 1.6)
    fig = Figure(figsize=(6.0, 4.5), dpi=100)
    ax = fig.add_subplot()
    art = plots.plot_regions(P, mu, mode, ax, xlim=xlim, ylim=ylim, labels=False, legend=False, title=False)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())[..., :3] / 255.0
    d, v = _grid_points(xlim, ylim, n=31)
    xy = ax.transData.transform(np.column_stack([d, v]))
    clear = np.ones(d.size, dtype=bool)
    for line in art.lines.values():  # pixel distance to each boundary line
        a, b = ax.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
        normal = np.array([a[1] - b[1], b[0] - a[0]]) / np.hypot(*(b - a))
        clear &= np.abs((xy - a) @ normal) > PIXEL_CLEARANCE
    x0 = ax.transData.transform([[0.0, 0.0]])[0, 0]  # the delta = 0 axis line
    clear &= np.abs(xy[:, 0] - x0) > PIXEL_CLEARANCE
    box = ax.bbox
    clear &= (xy[:, 0] > box.x0 + PIXEL_CLEARANCE) & (xy[:, 0] < box.x1 - PIXEL_CLEARANCE)
    clear &= (xy[:, 1] > box.y0 + PIXEL_CLEARANCE) & (xy[:, 1] < box.y1 - PIXEL_CLEARANCE)
    assert clear.sum() > 300
    regions = analysis.classify(d[clear], v[clear], P, mode, mu)
    rows = (image.shape[0] - xy[clear, 1]).astype(int)
    cols = xy[clear, 0].astype(int)
    got = image[rows, cols]
    want = np.array([to_rgb(plots.REGION_COLORS[Region(r)]) for r in regions])
    assert np.abs(got - want).max() <= COLOR_TOL
    assert len(set(regions.tolist())) == 3, "the view should show all three regions"


# --- Fig. 4 -------------------------------------------------------------------------------------


@pytest.mark.parametrize("mu", MUS)
def test_nine_set_lines_and_points_match_analysis(mu):
    """Fig. 4's four lines fit analysis.boundary_lines and its P1..P4 markers are analysis.intersection_points."""
    art = plots.plot_nine_sets(P, mu, _axes())
    expected = analysis.boundary_lines(P, mu)
    assert set(art.lines) == {"n_rs", "n_rf", "sl_rs", "sl_rf"}
    for key, line in art.lines.items():
        assert _fit(line) == pytest.approx(expected[key], abs=FIT_TOL)
    points = analysis.intersection_points(P, mu)
    assert set(art.points) == set(points) == {"P1", "P2", "P3", "P4"}
    for name, (d, v) in points.items():
        marker = art.points[name]
        assert marker.get_xdata()[0] == pytest.approx(d, abs=EXACT)
        assert marker.get_ydata()[0] == pytest.approx(v, abs=EXACT)
        in_view = -0.4 <= d <= 0.05 and 0.0 <= v <= 1.6
        assert (name in art.point_labels) == in_view
        if in_view:
            label = art.point_labels[name]
            assert label.get_text() == f"$P_{name[1]}$" and label.get_gid() == name
            assert label.xy == pytest.approx((d, v), abs=EXACT)


@pytest.mark.parametrize("mu", MUS)
def test_set_labels_sit_inside_their_sets(mu):
    """Each S_k label sits at a Q2 state whose analysis.nine_set is k; S8 is missing iff mu z_c <= r1 u_max."""
    art = plots.plot_nine_sets(P, mu, _axes())
    for s, text in art.set_labels.items():
        d, v = text.get_position()
        assert d <= 0.0 and v >= 0.0
        assert analysis.nine_set(d, v, P, mu) == s
        assert text.get_text() == f"$S_{s}$" and text.get_gid() == f"S{s}"
    if analysis.s8_exists(P, mu):
        assert art.missing == () and sorted(art.set_labels) == list(range(1, 10))
    else:
        assert art.missing == (8,) and sorted(art.set_labels) == [1, 2, 3, 4, 5, 6, 7, 9]


def test_s8_vanishes_exactly_when_p4_drops_below_the_axis():
    """With mu z_c = r1 u_max (P4 on delta_dot = 0) S8 has no area in the upper half-plane: eight labels."""
    mu = P.r1 * P.u_max / P.z_c
    art = plots.plot_nine_sets(P, mu, _axes())
    assert 8 in art.missing and len(art.set_labels) == 8


@pytest.mark.parametrize("mu", MUS)
def test_nine_set_fills_match_nine_set(mu):
    """Every sampled state lies in the filled polygon of its analysis.nine_set number."""
    xlim, ylim = (-0.4, 0.05), (0.0, 1.6)
    art = plots.plot_nine_sets(P, mu, _axes(), xlim=xlim, ylim=ylim)
    d, v = _grid_points(xlim, ylim)
    found = _polygon_of(art.fills, d, v)
    assert np.array_equal(found.astype(int), analysis.nine_set(d, v, P, mu))
    assert _tiles_the_view(art.fills, xlim, ylim)


# --- Fig. 2 -------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", [Mode.STICK, Mode.SLIP_FORWARD], ids=lambda m: m.label)
def test_manifolds_are_level_sets_coloured_by_their_margin(mode):
    """Each Fig. 2 curve keeps sigma = 0 (eq. 4/7) through its own first point, safe curves have margin > 0,
    falling ones < 0, and the separatrix is the mode's B^rs line."""
    mu = 0.15
    art = plots.plot_manifolds(P, mu, mode, _axes())
    assert len(art.safe) >= 4 and len(art.falling) >= 4
    for lines, sign in ((art.safe, 1.0), (art.falling, -1.0)):
        for line in lines:
            d, v = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
            ok = np.isfinite(d)
            d, v = d[ok], v[ok]
            scale = np.max(v**2 + analysis.omega(P, mode) ** 2 * (d + analysis.pivot_offset(P, mode, mu)) ** 2)
            sig = analysis.sigma(d, v, d[0], v[0], P, mode, mu)
            assert np.max(np.abs(sig)) <= 1e-9 * scale
            assert np.all(sign * analysis.divergent_margin(d, v, P, mode, mu) > 0.0)
    key = {Mode.STICK: "n_rs", Mode.SLIP_FORWARD: "sl_rs"}[mode]
    assert _fit(art.separatrix) == pytest.approx(analysis.boundary_lines(P, mu)[key], abs=FIT_TOL)
    c = analysis.pivot_offset(P, mode, mu)
    assert art.saddle.get_xdata()[0] == pytest.approx(-c, abs=EXACT) and art.saddle.get_ydata()[0] == 0.0


# --- Fig. 5 -------------------------------------------------------------------------------------


def test_step_growth_curves_are_step_after_delay_and_match_the_model_table():
    """Fig. 5's x_st(t) curves are analysis.step_after_delay, and equal docs/model.md §3.7's table at its delays."""
    delays = np.linspace(0.0, 0.2, 81)
    art = plots.plot_step_growth(P, 0.15, (-0.40, 0.50), _axes(), delays=delays)
    assert set(art.curves) == set(MODEL_TABLE)
    for (mode, u), line in art.curves.items():
        want = analysis.step_after_delay(-0.40, 0.50, delays, P, mode, 0.15, u_r=u)
        assert np.allclose(line.get_ydata(), want, rtol=0, atol=EXACT)
        marks = art.marks[(mode, u)]
        assert list(marks.get_xdata()) == [0.0, 0.05, 0.1, 0.2]
        assert np.allclose(marks.get_ydata(), MODEL_TABLE[(mode, u)], atol=TABLE_TOL)


@pytest.mark.parametrize("mode", [Mode.STICK, Mode.SLIP_FORWARD], ids=lambda m: m.label)
def test_progression_difference_matches_the_corrected_formula(mode):
    """Delta delta from the two trajectories equals the paper's formula with the corrected sign: +Delta delta_0
    at delta_dot_0, positive, and growing as delta_dot falls (docs/model.md §3.7)."""
    state = {Mode.STICK: (-0.40, 0.50), Mode.SLIP_FORWARD: (-0.35, 1.60)}[mode]  # both falling in their mode
    dd0 = 0.04
    v, traj, formula = plots.progression_difference(P, 0.15, state, dd0, mode=mode)
    assert np.max(np.abs(traj - formula)) <= INTERP_TOL
    assert traj[-1] == pytest.approx(dd0, abs=INTERP_TOL) and v[-1] == state[1]
    assert np.all(traj > 0.0) and np.all(np.diff(traj) < 0.0)
    # The paper's printed definition delta_{x0} - delta_{x0+Dx0} would be the negative of this.
    d1, _ = analysis.trajectory(state[0], state[1], 0.0, P, mode, 0.15)
    d2, _ = analysis.trajectory(state[0] + dd0, state[1], 0.0, P, mode, 0.15)
    assert d2 - d1 == pytest.approx(traj[-1], abs=INTERP_TOL)


def test_progression_difference_refuses_a_state_that_is_not_falling():
    """A shifted start past the pivot (margin >= 0) is outside the formula's branch: ValueError."""
    with pytest.raises(ValueError, match="falling"):
        plots.progression_difference(P, 0.15, (-0.35, 1.60), 0.3)


def test_progression_plot_draws_progression_difference():
    """plot_progression_difference's lines are progression_difference's arrays."""
    art = plots.plot_progression_difference(P, 0.15, (-0.35, 1.60), _axes(), d_delta0=(0.02, 0.05))
    assert set(art.curves) == {0.02, 0.05}
    for dd0, line in art.curves.items():
        v, traj, formula = plots.progression_difference(P, 0.15, (-0.35, 1.60), dd0)
        assert np.array_equal(line.get_xdata(), v) and np.array_equal(line.get_ydata(), traj)
        fx, fy = art.formula[dd0].get_xdata(), art.formula[dd0].get_ydata()
        assert np.allclose(fy, np.interp(fx, v, formula), atol=EXACT)


# --- Runs ---------------------------------------------------------------------------------------


def test_plot_run_marks_every_event(run):
    """Every event of a real run is a vertical line at its time on all five axes, with a label naming its kind."""
    assert {"heel_strike", "slip_onset", "recovery_step", "slip_end"} <= {e["kind"] for e in run.events}
    fig = Figure(figsize=(9, 9))
    axes = fig.subplots(5, 1, sharex=True)
    art = plots.plot_run(run, axes)
    assert len(art.events) == len(run.events)
    for mark, event in zip(art.events, run.events, strict=True):
        assert mark.kind == event["kind"] and mark.t == event["t"]
        assert len(mark.lines) == 5
        for line, ax in zip(mark.lines, axes, strict=True):
            assert line.axes is ax and list(line.get_xdata()) == [event["t"], event["t"]]
        assert event["kind"].replace("_", " ") in mark.label.get_text()
    t, x = run.logs["state"]
    assert np.array_equal(art.lines["delta"].get_ydata(), x[0] - x[2])
    assert np.array_equal(art.lines["x_f_dot"].get_ydata(), x[3])


def test_plot_run_strips_cover_the_logged_modes_and_regions(run):
    """The contact-mode and region strips hold exactly the values that were logged."""
    art = plots.plot_run(run, Figure().subplots(5, 1))
    modes = set(run.logs["contact_mode"][1][0].astype(int))
    regions = set(run.logs["region"][1][0].astype(int))
    assert {int(m) for m in art.strips["contact_mode"]} == modes
    assert {int(r) for r in art.strips["region"]} == regions
    assert Region.FALL_PRONE in art.strips["region"], "the 1 ms fall-prone moment at slip onset is drawn"


def test_plot_run_phase_marks_every_event_and_jumps(run):
    """Each event is a marker at its state before; steps are arrows from the state before to the state after;
    the background is the slip-onset mode's regions at the patch friction."""
    art = plots.plot_run_phase(run, _axes())
    assert art.mode is Mode.SLIP_FORWARD and art.mu == pytest.approx(0.10)
    assert set(art.background.lines) == {"sl_rs", "sl_rf"}
    assert len(art.events) == len(run.events)
    for mark, event in zip(art.events, run.events, strict=True):
        assert mark.kind == event["kind"]
        assert mark.marker.get_xdata()[0] == event["delta"] and mark.marker.get_ydata()[0] == event["delta_dot"]
        if event["kind"] in ("heel_strike", "recovery_step"):
            assert mark.jump is not None
            assert mark.jump.xyann == (event["delta"], event["delta_dot"])
            assert mark.jump.xy == (event["after"]["delta"], event["after"]["delta_dot"])
    for mark in art.events:  # the step at the slip is a horizontal jump (paper step model)
        if mark.kind == "recovery_step":
            assert mark.jump.xy[1] == mark.jump.xyann[1]


def test_phase_path_pieces_join_the_event_states(run):
    """The path breaks only at events: each piece starts at an event's state after and ends at the next state before."""
    art = plots.plot_run_phase(run, _axes())
    events = run.events
    starts = [(ln.get_xdata()[0], ln.get_ydata()[0]) for ln in art.path]
    ends = [(ln.get_xdata()[-1], ln.get_ydata()[-1]) for ln in art.path]
    for e in events:
        assert (e["delta"], e["delta_dot"]) in ends
        assert (e["after"]["delta"], e["after"]["delta_dot"]) in starts
    for line in art.path:  # no jump inside a piece: consecutive points are close
        d = np.asarray(line.get_xdata())
        assert np.max(np.abs(np.diff(d)), initial=0.0) < 0.01


# --- Files and figure hygiene -------------------------------------------------------------------


def test_write_paper_figures_writes_the_named_pngs(tmp_path):
    """write_paper_figures writes non-empty PNGs named PAPER_FIGURES, and nothing else."""
    paths = plots.write_paper_figures(tmp_path / "figs", dpi=60)
    assert [p.name for p in paths] == list(plots.PAPER_FIGURES)
    for path in paths:
        data = path.read_bytes()
        assert len(data) > 5000 and data[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == sorted(plots.PAPER_FIGURES)


def test_write_run_figures_writes_the_named_pngs(run, tmp_path):
    """write_run_figures writes non-empty PNGs named RUN_FIGURES, and nothing else."""
    paths = plots.write_run_figures(run, tmp_path, dpi=50)
    assert [p.name for p in paths] == list(plots.RUN_FIGURES)
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(plots.RUN_FIGURES)


def test_plot_functions_return_artists_and_open_no_figure_when_given_axes(run):
    """With axes given, every plot function returns its NamedTuple of artists and opens no pyplot figure."""
    calls = [
        (plots.ManifoldArtists, lambda ax: plots.plot_manifolds(P, 0.15, "stick", ax)),
        (plots.RegionArtists, lambda ax: plots.plot_regions(P, 0.15, "slip-backward", ax)),
        (plots.NineSetArtists, lambda ax: plots.plot_nine_sets(P, 0.15, ax)),
        (plots.StepGrowthArtists, lambda ax: plots.plot_step_growth(P, 0.15, (-0.4, 0.5), ax)),
        (plots.ProgressionArtists, lambda ax: plots.plot_progression_difference(P, 0.15, ax=ax)),
        (plots.PhaseArtists, lambda ax: plots.plot_run_phase(run, ax)),
    ]
    for kind, call in calls:
        ax = _axes()
        art = call(ax)
        assert isinstance(art, kind) and art.ax is ax
    art = plots.plot_run(run, Figure().subplots(5, 1))
    assert isinstance(art, plots.RunArtists)
    assert plt.get_fignums() == []


def test_ax_none_makes_one_pyplot_figure():
    """Without ax, a plot function draws on a new pyplot figure (the one open figure, closed here)."""
    art = plots.plot_regions(P, 0.15, Mode.STICK)
    assert plt.get_fignums() == [art.ax.figure.number]
    plt.close(art.ax.figure)


def test_bad_arguments_are_value_errors():
    """Bad friction, limits or modes raise ValueError naming the argument."""
    with pytest.raises(ValueError, match="mu"):
        plots.plot_regions(P, -0.1, Mode.STICK, _axes())
    with pytest.raises(ValueError, match="xlim"):
        plots.plot_regions(P, 0.1, Mode.STICK, _axes(), xlim=(0.1, -0.1))
    with pytest.raises(ValueError, match="mode"):
        plots.plot_regions(P, 0.1, "skating", _axes())
    with pytest.raises(ValueError, match="WalkerParams"):
        plots.write_paper_figures("/nonexistent-never-written", p={"m1": 65.0})
    assert not math.isnan(P.r1)


# --- Run annotations: patch edges, brief ankle inputs, the fall ------------------------------------


def _slide_off():
    """A foot sliding forward off a mu = 0.05 patch onto grippy ground (open loop, exact engine)."""
    from drake_slip.exact import run_exact
    from drake_slip.params import Terrain
    from drake_slip.scenarios import ScenarioConfig

    config = ScenarioConfig(name="slide-off", description="a foot sliding off a patch", gait=None, constant_ankle=0.0,
                            terrain=Terrain(mu=0.8, patches=((-1.0, 0.05, 0.05),)),
                            initial_state=(-0.3, 1.5, 0.0, 1.0), duration=0.5)  # fmt: skip
    return run_exact(config)


def test_edge_crossing_is_the_closed_form_time_the_foot_reaches_the_edge():
    """The sliding foot reaches the patch edge x = 0.05 at the time analysis.state_trajectory gives
    (the slip persists until then), and plot_run draws it on every axis, named and in the legend."""
    from scipy.optimize import brentq

    result = _slide_off()
    (crossing,) = plots.edge_crossings(result)
    x0 = result.config.initial_state

    def foot(t):
        return analysis.state_trajectory(*x0, t, P, Mode.SLIP_FORWARD, 0.05)[2] - 0.05

    t_edge = brentq(foot, 0.0, result.events[0]["t"], xtol=1e-14)
    assert crossing[1] == 0.05 and crossing[0] == pytest.approx(t_edge, abs=1e-9)
    assert all(e["t"] > t_edge for e in result.events)  # nothing else happened before
    art = plots.plot_run(result, Figure(figsize=(9, 9)).subplots(5, 1, sharex=True))
    (mark,) = art.edges
    assert mark.t == crossing[0] and len(mark.lines) == 5 and "patch edge" in mark.label.get_text()
    assert all(list(line.get_xdata()) == [mark.t, mark.t] for line in mark.lines)
    legend = art.axes[4].get_legend()
    assert "patch edge" in [t.get_text() for t in legend.get_texts()]
    assert set(art.strips["ground"]) == {0.05, 0.8}  # the strip of the friction under the foot


def test_steps_across_a_patch_edge_are_not_crossings(run):
    """paper-example's heel strikes put the foot on and off the patch; the foot never slides across an edge."""
    assert plots.edge_crossings(run) == []
    art = plots.plot_run(run, Figure().subplots(5, 1))
    assert art.edges == [] and set(art.strips["ground"]) == {0.1, 0.8}


def test_a_one_millisecond_ankle_pulse_is_pointed_at(run):
    """paper-example's u_max at the slip onset lasts one control period or so: plot_run points at it and writes its
    duration; the pulse is the logged nonzero run of the held input."""
    art = plots.plot_run(run, Figure(figsize=(9, 9)).subplots(5, 1, sharex=True))
    t_u, u = run.logs["applied_cop_offset"]
    on = np.flatnonzero(np.asarray(u)[0] != 0.0)
    assert on.size and np.all(np.diff(on) == 1)  # one run of samples
    (pulse,) = art.pulses
    assert pulse.t_start == t_u[on[0]] and pulse.t_end == t_u[on[-1] + 1] and pulse.u_r == P.u_max
    assert pulse.t_end - pulse.t_start < 2e-3  # [s]: about one control period
    assert pulse.t_start <= pulse.marker.get_xdata()[0] <= pulse.t_end and pulse.marker.get_ydata()[0] > P.u_max
    assert pulse.label.get_text() == f"{1e3 * (pulse.t_end - pulse.t_start):.2g} ms"


def test_a_fall_ends_the_curves_with_a_mark_not_a_jump():
    """A fall is an X on the delta and delta_dot curves at its state, the time after it shaded, its line not solid
    (a solid black line on the delta axis looked like a zero-length step); the curves end there; long inputs get no
    pulse mark."""
    from drake_slip.exact import run_exact
    from drake_slip.scenarios import SCENARIOS

    result = run_exact(SCENARIOS["no-recovery-step"])
    fall = result.events[-1]
    assert fall["kind"] == "fall"
    art = plots.plot_run(result, Figure(figsize=(9, 9)).subplots(5, 1, sharex=True))
    x_delta, x_rate, *shades = art.fall
    assert (x_delta.get_xdata()[0], x_delta.get_ydata()[0]) == (fall["t"], fall["delta"])
    assert (x_rate.get_xdata()[0], x_rate.get_ydata()[0]) == (fall["t"], fall["delta_dot"])
    assert x_delta.get_marker() == "X" and len(shades) == 5
    assert all(shade.get_x() == fall["t"] for shade in shades)  # axvspan: a Rectangle from the fall on
    line = art.events[-1].lines[0]
    assert line.get_linestyle() != "-"
    assert np.max(art.lines["delta"].get_xdata()) <= fall["t"]
    assert art.pulses == []  # u_max for 0.2 s and more: visible as it is
