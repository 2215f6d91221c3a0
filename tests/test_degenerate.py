"""Degenerate cases, each checked against the physics (docs/model.md), not only for "no crash":
mu z_c = r1 u_max, u_max = 0, ice (mu = 0), delta = delta_d in the tracking law, states exactly on a
boundary line, zero velocity and the equilibrium, a foot landing exactly on the cone's edge, a patch
edge under a sliding foot, a 100-step walk, and a reaction delay longer than the time to fall.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput
from scipy.optimize import brentq

from drake_slip import Mode, Region, Terrain, WalkerParams, analysis, hybrid
from drake_slip.diagram import WalkerHandles, make_simulator
from drake_slip.hybrid import EventKind, WalkerState
from drake_slip.policy import Memory, RecoveryPolicy, decide
from drake_slip.scenarios import run_scenario, scenario
from drake_slip.systems import TwoMassLipmPlant

P = WalkerParams()  # m1 = 65 kg, m2 = 5 kg, z_c = 1 m, g = 9.81 m/s^2, u_max = 0.05 m
A = P.r1 * P.u_max  # the ankle's reach in margin units, a = r1 u_max [m]
MODES = tuple(Mode)
PAPER_MODES = (Mode.STICK, Mode.SLIP_FORWARD)  # the paper's domain (delta <= 0) for C_s reachability

# --- Tolerances --------------------------------------------------------------------------------
# Closed forms are a handful of float operations on O(0.1..10) numbers: a few ulps.
ROUND = 1e-14
# Drake vs closed form [m, m/s] (the brief's): RK3 at accuracy 1e-7 with 1 ms steps makes ~1e-8 over
# the 0.1 s of the patch-edge run; the slip saddle amplifies it by at most e^(omega_s 0.1 s) ~ 3.
TRACK_TOL = 1e-6
# Where the integration stops at a patch edge [m]: witness localization to ~1e-10 s at a foot speed
# below 1 m/s, against an integration step of up to 1 ms that would otherwise straddle the edge
# (5e-4 m at 0.5 m/s).
EDGE_X_TOL = 1e-7
# Orbital energy over a stance [m^2/s^2]: each heel strike resets it to the nominal value to
# round-off (regulating_landing); within a 0.6 s stance RK3 at 1e-7 drifts by ~1e-8 on E ~ 0.75.
ENERGY_TOL = 1e-6
# Heel-strike spacing [s]: the touchdown witness localizes to ~1e-9 s (observed), 1000x headroom.
STRIKE_TOL = 1e-6
# Coulomb force on ice [N]: m1 * ~1 m/s^2 and m2 * ~10 m/s^2 cancelling: ~1e-13 N of round-off.
FORCE_TOL = 1e-10
# Momentum m1 x_c_dot + m2 x_f_dot while sliding on ice [kg m/s]: exactly conserved by the flow; RK3
# integrates the linear flow's invariant to round-off (~1e-13 on 83 kg m/s observed).
MOMENTUM_TOL = 1e-9


def _grid(n=161, d=(-0.8, 0.8), v=(-2.5, 2.5)):
    dd, vv = np.meshgrid(np.linspace(*d, n), np.linspace(*v, n))
    return dd.ravel(), vv.ravel()


def _regions_consistent(d, v, p, mu):
    """classify is total and exclusive in every mode, and nine_set is the lookup of its pair."""
    labels = {}
    for mode in MODES:
        r = analysis.classify(d, v, p, mode, mu)
        assert r.shape == d.shape and set(np.unique(r)) <= {0, 1, 2}
        labels[mode] = r
    s = analysis.nine_set(d, v, p, mu)
    assert set(np.unique(s)) <= set(range(1, 10))
    lookup = {pair: k for k, pair in analysis.NINE_SET_PAIRS.items()}
    expected = np.array([lookup[(n, f)] for n, f in zip(labels[Mode.STICK], labels[Mode.SLIP_FORWARD], strict=True)])
    np.testing.assert_array_equal(s, expected)
    return labels, s


# =============================================================================================
# mu z_c == r1 u_max exactly


@pytest.mark.parametrize("z_c", [1.0, 0.8, 1.3])
def test_mu_z_c_equal_to_r1_u_max_puts_p4_on_the_axis_and_removes_s8(z_c):
    """mu z_c == r1 u_max: P4 lies on delta_dot = 0, S8 misses the upper half-plane, classify stays total."""
    # With mu z_c = r1 u_max exactly, P4 = (-a, 0) to round-off, S8 does not meet delta_dot >= 0 (s8_exists False, and
    # no grid state there is in S8), P4 itself is S7 (on B_n^rf and B_sl^rs, the less safe sides), classify stays total;
    # a hair more friction brings S8 back just above P4.
    p = WalkerParams(z_c=z_c)
    a = p.r1 * p.u_max
    mu = a / p.z_c
    assert mu * p.z_c == a  # exactly the degenerate case
    d4, v4 = analysis.intersection_points(p, mu)["P4"]
    assert abs(v4) <= ROUND
    assert d4 == pytest.approx(-a, abs=ROUND)  # -r_omega (mu z_c - a/sqrt(r2)) = -a when mu z_c = a
    assert analysis.s8_exists(p, mu) is False
    # Upper half-plane, dense around P4 (whose neighbourhood is where S8 would start).
    d, v = _grid(241, (-4 * a, a), (0.0, 1.0))
    d = np.concatenate([d, d4 + np.linspace(-1e-3, 1e-3, 201)])
    v = np.concatenate([v, np.linspace(0.0, 1e-3, 201)])
    _, sets = _regions_consistent(d, v, p, mu)
    assert not (sets == 8).any()
    # P4 itself: on B_n^rf (normal: fall-prone) and on B_sl^rs (slip: recoverable) -> S7 = (f, r).
    assert analysis.classify(d4, 0.0, p, Mode.STICK, mu) is Region.FALL_PRONE
    assert analysis.classify(d4, 0.0, p, Mode.SLIP_FORWARD, mu) is Region.RECOVERABLE
    assert analysis.nine_set(d4, 0.0, p, mu) == 7
    # Just more friction: S8 exists, its top point P4 rises above the axis, and below P4 the wedge between
    # B_sl^rs (delta = -mu z_c - delta_dot/omega_s) and B_n^rf (delta = -a - delta_dot/omega_n) is S8.
    mu_up = mu * (1 + 1e-3)
    assert analysis.s8_exists(p, mu_up) is True
    _, v4u = analysis.intersection_points(p, mu_up)["P4"]
    assert v4u > 0.0
    v = v4u / 2
    left, right = -mu_up * p.z_c - v / p.omega_s, -a - v / p.omega_n
    assert left < right
    assert analysis.nine_set((left + right) / 2, v, p, mu_up) == 8


# =============================================================================================
# u_max == 0: no ankle


NO_ANKLE = WalkerParams(u_max=0.0)


@pytest.mark.parametrize("mu", [0.0, 0.05, 0.15, 0.8])
def test_without_ankle_torque_nothing_is_recoverable(mu):
    """u_max = 0: no state is recoverable, u* is finite and u* >= 0 exactly where fall-prone."""
    # u_max = 0: classify never says recoverable (B^rf = B^rs); min_recovery_control is finite and u* >= u_max = 0
    # exactly where the state is fall-prone; in the paper's domain (delta < 0) a state is stable iff it reaches C_s with
    # u_r = 0 in finite time.
    d, v = _grid()
    labels, _ = _regions_consistent(d, v, NO_ANKLE, mu)
    for mode in MODES:
        region = labels[mode]
        assert not (region == Region.RECOVERABLE).any()
        m_rs, m_rf = analysis.margins(d, v, NO_ANKLE, mode, mu)
        np.testing.assert_array_equal(m_rs, m_rf)
        u_star = analysis.min_recovery_control(d, v, NO_ANKLE, mode, mu)
        assert np.isfinite(u_star).all()
        np.testing.assert_array_equal(region == Region.FALL_PRONE, u_star >= NO_ANKLE.u_max)
    for mode in PAPER_MODES:
        behind = d < 0
        reach = np.isfinite(analysis.time_to_safety(d[behind], v[behind], NO_ANKLE, mode, mu))
        np.testing.assert_array_equal(labels[mode][behind] == Region.STABLE, reach)


def test_without_ankle_torque_the_controller_never_applies_any():
    """u_max = 0: the controller commands, and the Drake plant applies, exactly u_r = 0 throughout."""
    # u_max = 0: policy.decide commands u_r = 0 from every state and mode (bang-bang and tracking alike), and a closed-
    # loop Drake run (slip, recovery step, tracking law on) applies exactly 0 at every step.
    rng = np.random.default_rng(3)
    policy = RecoveryPolicy(desired_state=(0.05, 0.7))
    terrain = Terrain(mu=0.8, patches=((1.3, 1.8, 0.1),))
    for _ in range(300):
        x = WalkerState(0.0, float(rng.uniform(-1.0, 2.0)), float(rng.uniform(-0.4, 0.4)), 0.0)
        mode = Mode(int(rng.integers(0, 3)))
        memory = Memory(bool(rng.integers(0, 2)), math.nan, -math.inf)
        assert decide(policy, NO_ANKLE, terrain, "paper", x, mode, 0.0, memory).u_r == 0.0
    result = run_scenario("paper-example", params=NO_ANKLE, policy=policy, duration=2.0)
    applied = result.logs["applied_cop_offset"][1]
    assert applied.size > 1000 and (applied == 0.0).all()
    assert result.summary["slips"] >= 1  # the run did go through the slip that needs the most ankle


# =============================================================================================
# mu == 0: ice


def test_on_ice_any_off_centre_resting_foot_slips_at_once():
    """mu = 0: a resting foot slips at once unless delta + r1 u_r == 0, in the direction of the lean."""
    # mu = 0: a resting foot sticks only if delta + r1 u_r == 0 exactly; otherwise it slides forward when the CoM is
    # behind (delta + r1 u_r < 0) and backward when ahead; the cone margin is -|delta + r1 u_r|.
    rng = np.random.default_rng(5)
    d, u = rng.uniform(-0.5, 0.5, 2000), rng.uniform(-P.u_max, P.u_max, 2000)
    tiny = np.array([5e-324, -5e-324, 1e-300, -1e-300])  # the smallest offsets still slip
    d, u = np.concatenate([d, tiny]), np.concatenate([u, np.zeros(4)])
    s = d + P.r1 * u
    modes = analysis.mode_at_rest(d, u, P, 0.0)
    np.testing.assert_array_equal(modes, np.where(s < 0, Mode.SLIP_FORWARD, np.where(s > 0, Mode.SLIP_BACKWARD, 0)))
    assert (s != 0).all() and (modes != Mode.STICK).all()
    np.testing.assert_array_equal(analysis.friction_cone_margin(d, u, P, 0.0), -np.abs(s))
    for u_r in (0.0, 0.03, -0.05):  # exactly centred over the CoP: sticks
        delta = -(P.r1 * u_r)
        assert delta + P.r1 * u_r == 0.0
        assert analysis.mode_at_rest(delta, u_r, P, 0.0) is Mode.STICK
        assert analysis.friction_cone_margin(delta, u_r, P, 0.0) == 0.0


def test_on_ice_slip_lines_pass_through_their_pivots_at_zero():
    """mu = 0: both slip modes share lines through their pivots at 0, and the sliding foot feels no force."""
    # mu = 0: both slip modes have their saddle at 0 (k = 0), so forward and backward slip share their lines (B^rs
    # through the origin, B^rf through (-a, 0)) and labels, and the slipping foot feels no force.
    lines = analysis.boundary_lines(P, 0.0)
    w_s = P.omega_s
    assert lines["sl_rs"] == lines["slb_rs"] == pytest.approx((-w_s, 0.0), abs=ROUND)
    assert lines["sl_rf"] == lines["slb_rf"] == pytest.approx((-w_s, -w_s * A), abs=ROUND)
    for mode in MODES:
        assert analysis.pivot_offset(P, mode, 0.0) == 0.0
        for name, line in (("rs", lines["sl_rs"]), ("rf", lines["sl_rf"])):
            if mode is not Mode.STICK:
                slope, intercept = line
                pivot = -analysis.pivot_offset(P, mode, 0.0, u_r=P.u_max if name == "rf" else 0.0)
                assert slope * pivot + intercept == pytest.approx(0.0, abs=ROUND)  # each line meets its saddle
    d, v = _grid()
    np.testing.assert_array_equal(
        analysis.classify(d, v, P, Mode.SLIP_FORWARD, 0.0), analysis.classify(d, v, P, Mode.SLIP_BACKWARD, 0.0)
    )
    u = np.linspace(-P.u_max, P.u_max, d.size)
    for mode in (Mode.SLIP_FORWARD, Mode.SLIP_BACKWARD):
        np.testing.assert_allclose(analysis.friction_force(d, u, P, mode, 0.0), 0.0, atol=FORCE_TOL)


def test_drake_walk_onto_an_ice_patch_slips_at_the_heel_strike():
    """A heel strike on a mu = 0 patch slips at that instant and the slide conserves horizontal momentum."""
    # A heel strike on a mu = 0 patch slips forward at that very instant, the run completes, and while the foot slides
    # on the ice no horizontal force acts: m1 x_c_dot + m2 x_f_dot stays constant.
    patch = (1.3, 1.8)
    config = scenario("paper-example", terrain=Terrain(mu=0.8, patches=((*patch, 0.0),)), duration=2.0)
    result = run_scenario(config)
    assert result.outcome == "recovered"  # one recovery step, and it walks on
    strikes = [e for e in result.events if e["kind"] == "heel_strike" and patch[0] <= e["after"]["x_f"] < patch[1]]
    assert strikes, "no heel strike landed on the ice"
    onset = result.events[result.events.index(strikes[0]) + 1]
    assert onset["kind"] == "slip_onset" and onset["t"] == strikes[0]["t"]
    assert onset["after"]["mode"] == "slip-forward"  # the CoM is behind the new foot
    assert all(math.isfinite(e[k]) for e in result.events for k in ("t", "x_c", "x_f", "delta_dot"))
    t, x = result.logs["state"]
    mode = result.logs["contact_mode"][1][0]
    momentum = config.params.m1 * x[1] + config.params.m2 * x[3]
    on_ice = (mode != Mode.STICK) & (x[2] >= patch[0]) & (x[2] < patch[1])
    times = [e["t"] for e in result.events]
    checked = 0
    for t0, t1 in zip(times[:-1], times[1:], strict=True):  # between events (steps change the momentum)
        inside = on_ice & (t > t0) & (t < t1)
        if inside.sum() > 10:
            assert np.ptp(momentum[inside]) <= MOMENTUM_TOL
            checked += 1
    assert checked >= 1


# =============================================================================================
# delta == delta_d in the tracking law (14)/(15)


@pytest.mark.parametrize("mode", MODES)
def test_tracking_law_is_undefined_at_delta_d_and_says_so(mode):
    """delta == delta_d: tracking_control returns u_r NaN, reaches False, time inf (documented)."""
    # delta == delta_d: no constant u_r0 puts both states on one manifold unless they coincide, so tracking_control
    # returns u_r NaN, reaches False, time inf (documented), for floats and arrays alike.
    for d, v, v_d in ((-0.1, 0.8, 0.5), (0.0, 0.3, 0.3), (0.2, -0.1, 0.4)):
        c = analysis.tracking_control(d, v, d, v_d, P, mode, 0.2)
        assert math.isnan(c.u_r) and c.reaches is False and c.time == math.inf
    d = np.array([-0.1, -0.1, 0.05])
    c = analysis.tracking_control(d, np.full(3, 0.8), np.array([-0.1, -0.05, 0.05]), np.full(3, 0.5), P, mode, 0.2)
    np.testing.assert_array_equal(np.isnan(c.u_r), [True, False, True])
    np.testing.assert_array_equal(c.reaches[[0, 2]], [False, False])
    assert (c.time[[0, 2]] == math.inf).all()


def test_decide_falls_back_to_zero_when_the_state_sits_at_delta_d():
    """At delta == delta_d policy.decide commands u_r = 0 and no NaN reaches the Drake plant."""
    # policy.decide with desired_state (delta_d, .) for a stable state at delta == delta_d commands u_r = 0, never NaN;
    # a closed-loop Drake run starting exactly there applies 0 at t = 0 and only finite values.
    policy = RecoveryPolicy(desired_state=(-0.1, 0.5))
    x = WalkerState(0.0, 0.8, 0.1, 0.0)  # delta = -0.1 = delta_d, delta_dot = 0.8: stable sticking
    assert x.delta == policy.desired_state[0]
    assert analysis.classify(x.delta, x.delta_dot, P, Mode.STICK, 0.8) is Region.STABLE
    decision = decide(policy, P, Terrain(), "paper", x, Mode.STICK, 0.0, Memory())
    assert decision.u_r == 0.0 and decision.region is Region.STABLE
    result = run_scenario("walking", gait=None, initial_state=(0.0, 0.8, 0.1, 0.0), policy=policy, duration=0.2)
    times, applied = result.logs["applied_cop_offset"]
    assert times[0] == 0.0 and applied[0, 0] == 0.0
    assert np.isfinite(applied).all() and np.isfinite(result.logs["state"][1]).all()


# =============================================================================================
# States exactly on a boundary line


def _exactly_on(mode, mu, offset, rng, n=40):
    """(delta, delta_dot) in Q2 whose margin m_rs, as the package computes it, is exactly -offset."""
    w = float(analysis.omega(P, mode))
    k = float(analysis.pivot_offset(P, mode, mu))
    found = []
    while len(found) < n:
        v = float(rng.uniform(0.05, 2.0))
        d = -(v / w + k + offset)
        if d < 0 and analysis.divergent_margin(d, v, P, mode, mu) == -offset:
            found.append((d, v))
    return np.array(found).T


@pytest.mark.parametrize("mu", [0.05, 0.15])
@pytest.mark.parametrize("mode", MODES)
def test_states_on_a_boundary_line_take_the_less_safe_side(mode, mu):
    """States exactly on B^rs / B^rf take the less safe label and never reach C_s (time_to_safety inf)."""
    # On B^rs a state is recoverable (not stable), on B^rf fall-prone (not recoverable), as docs/model.md §3.2's
    # finite-time definition says; 1e-12 m to the safe side it is the safer label. In the paper's domain the on-line
    # state never reaches C_s (time_to_safety inf under u_r = 0 resp. u_max), the shifted one does.
    rng = np.random.default_rng(7)
    for offset, on_line, safer, u_r in ((0.0, Region.RECOVERABLE, Region.STABLE, 0.0),
                                        (A, Region.FALL_PRONE, Region.RECOVERABLE, P.u_max)):  # fmt: skip
        d, v = _exactly_on(mode, mu, offset, rng)
        regions = analysis.classify(d, v, P, mode, mu)
        assert (regions == on_line).all()
        assert all(analysis.classify(float(a), float(b), P, mode, mu) is on_line for a, b in zip(d, v, strict=True))
        assert (analysis.classify(d + 1e-12, v, P, mode, mu) == safer).all()
        if mode in PAPER_MODES:
            assert (analysis.time_to_safety(d, v, P, mode, mu, u_r=u_r) == math.inf).all()
            assert np.isfinite(analysis.time_to_safety(d + 1e-9, v, P, mode, mu, u_r=u_r)).all()


@pytest.mark.parametrize("mode", MODES)
def test_recovery_step_with_zero_margin_is_the_horizontal_distance_to_b_rs(mode):
    """recovery_step(margin=0) is exactly the horizontal distance to B^rs (0.0 on the line)."""
    # recovery_step(margin=0) is exactly -m_rs: 0.0 on B^rs (0.0 on B^rf with target rf), and in general the delta-
    # distance to the line delta_dot = slope delta + intercept of boundary_lines at that delta_dot.
    mu = 0.15
    rng = np.random.default_rng(8)
    d_on, v_on = _exactly_on(mode, mu, 0.0, rng)
    assert (analysis.recovery_step(d_on, v_on, P, mode, mu) == 0.0).all()
    d_rf, v_rf = _exactly_on(mode, mu, A, rng)
    assert (analysis.recovery_step(d_rf, v_rf, P, mode, mu, target="rf") == 0.0).all()
    d, v = rng.uniform(-0.6, 0.3, 500), rng.uniform(-1.5, 2.0, 500)
    x_st = analysis.recovery_step(d, v, P, mode, mu, margin=0.0)
    np.testing.assert_array_equal(x_st, -analysis.divergent_margin(d, v, P, mode, mu))
    key = {Mode.STICK: "n_rs", Mode.SLIP_FORWARD: "sl_rs", Mode.SLIP_BACKWARD: "slb_rs"}[mode]
    slope, intercept = analysis.boundary_lines(P, mu)[key]
    np.testing.assert_allclose(d + x_st, (v - intercept) / slope, rtol=0, atol=ROUND)


# =============================================================================================
# Zero velocity and the equilibrium


@pytest.mark.parametrize("mu", [0.0, 0.15])
@pytest.mark.parametrize("mode", MODES)
def test_states_at_rest_are_labelled_by_the_side_of_the_pivot(mode, mu):
    """delta_dot = 0 states are labelled by their side of the pivot, as their closed-form motion shows."""
    # delta_dot = 0: stable ahead of the pivot -k, recoverable within a = r1 u_max behind it (u_max pushes the CoM over
    # it), fall-prone farther behind; checked on the closed-form trajectories: with u_r = 0 a state behind the pivot
    # falls back, with u_max it moves forward iff recoverable.
    k = float(analysis.pivot_offset(P, mode, mu))
    d = np.concatenate([np.linspace(-0.6, 0.6, 241), [-k, -k - A, -k + 1e-9, -k - A + 1e-9]])
    v = np.zeros_like(d)
    region = analysis.classify(d, v, P, mode, mu)
    s = d + k  # position relative to the pivot
    expected = np.where(s > 0, Region.STABLE, np.where(s > -A, Region.RECOVERABLE, Region.FALL_PRONE))
    np.testing.assert_array_equal(region, expected)
    behind = s < 0
    d_free, _ = analysis.trajectory(d[behind], 0.0, 0.5, P, mode, mu, u_r=0.0)
    assert (d_free < d[behind]).all()  # falls back without the ankle
    d_ankle, _ = analysis.trajectory(d, 0.0, 0.5, P, mode, mu, u_r=P.u_max)
    forward = d_ankle > d
    np.testing.assert_array_equal(forward[behind], region[behind] == Region.RECOVERABLE)


def test_the_equilibrium_is_recoverable_although_already_in_c_s():
    """The equilibrium (0, 0) sticking is in C_s yet labelled recoverable (the docs/model.md §3.2 exception)."""
    # (0, 0) sticking is in C_s at t = 0 (time_to_safety 0) but stays at the saddle with u_r = 0 for ever; only the
    # ankle moves it forward: labelled recoverable (docs/model.md §3.2 exception). With forward slip its pivot is behind
    # the foot, so the same state is stable.
    assert analysis.classify(0.0, 0.0, P, Mode.STICK, 0.15) is Region.RECOVERABLE
    assert analysis.time_to_safety(0.0, 0.0, P, Mode.STICK, 0.15) == 0.0
    t = np.linspace(0.0, 5.0, 11)
    d0, v0 = analysis.trajectory(0.0, 0.0, t, P, Mode.STICK, 0.15, u_r=0.0)
    assert (d0 == 0.0).all() and (v0 == 0.0).all()
    d1, v1 = analysis.trajectory(0.0, 0.0, t[1:], P, Mode.STICK, 0.15, u_r=P.u_max)
    assert (d1 > 0).all() and (v1 > 0).all()
    assert analysis.classify(0.0, 0.0, P, Mode.SLIP_FORWARD, 0.15) is Region.STABLE
    assert analysis.classify(0.0, 0.0, WalkerParams(u_max=0.0), Mode.STICK, 0.15) is Region.FALL_PRONE  # no ankle


# =============================================================================================
# A foot landing exactly on the cone's edge


@pytest.mark.parametrize("mu", [0.0, 0.05, 0.15, 0.8])
def test_a_resting_foot_exactly_on_the_cone_edge_sticks(mu):
    """|delta + r1 u_r| == r1 mu z_c sticks (<=) in analysis and hybrid; one ulp outward slips."""
    # |delta + r1 u_r| == r1 mu z_c: |F_x| = mu F_z is still inside the Coulomb cone (<=), so mode_at_rest and
    # hybrid.step_reset + mode_at_rest say STICK with cone margin 0; one ulp outward it slips, outward.
    rng = np.random.default_rng(11)
    limit = P.r1 * mu * P.z_c
    hits = 0
    for u_r in rng.uniform(-P.u_max, P.u_max, 200):
        for side in (-1.0, 1.0):
            delta = side * limit - P.r1 * u_r
            if delta + P.r1 * u_r != side * limit:
                continue  # not exactly on the edge in floating point
            hits += 1
            assert analysis.mode_at_rest(delta, float(u_r), P, mu) is Mode.STICK
            assert analysis.friction_cone_margin(delta, float(u_r), P, mu) == 0.0
            before = WalkerState(0.0, 0.4, 0.3, 0.0)  # x_c = 0: the landing delta+ is exactly `delta`
            landed, mode = hybrid.step_reset(before, Mode.STICK, delta, "at_rest", recovery=True)
            assert landed.delta == delta and mode is Mode.STICK
            assert analysis.mode_at_rest(landed.delta, float(u_r), P, mu) is Mode.STICK
            outward = math.nextafter(delta, side * math.inf)
            if outward + P.r1 * u_r != side * limit:
                expected = Mode.SLIP_FORWARD if side < 0 else Mode.SLIP_BACKWARD
                assert analysis.mode_at_rest(outward, float(u_r), P, mu) is expected
    assert hits >= 100


class StepAt(LeafSystem):
    """A step_command source: [1, landing] at the control sample t_step only, [0, landing] otherwise."""

    def __init__(self, t_step, landing):
        super().__init__()
        self._t, self._landing = t_step, landing
        self.DeclareVectorOutputPort("value", 2, self._calc, prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, output):
        now = abs(context.get_time() - self._t) < 1e-9
        output.SetFromVector([1.0 if now else 0.0, self._landing])


def _step_from_rest(mu, landing, duration, t_step=0.005):
    """The plant at the equilibrium (x = 0, at rest, u_r = 0: derivatives exactly 0, so x_c stays exactly 0)
    takes one recovery step at t_step landing at delta+ = landing; returns the events and the final state."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(TwoMassLipmPlant(params=P, terrain=Terrain(mu=mu), step_model="at_rest", max_reach=1e9))
    ankle = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(ankle.get_output_port(), plant.GetInputPort("ankle_cop_offset"))
    step = builder.AddSystem(StepAt(t_step, landing))
    builder.Connect(step.get_output_port(), plant.GetInputPort("step_command"))
    simulator = make_simulator(builder.Build(), WalkerHandles(plant, None, None, None, {}))
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    plant.set_state(context, x_c=0.0, x_c_dot=0.0, x_f=0.0, x_f_dot=0.0)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    return plant.get_events(context), plant.get_state(context)


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_drake_recovery_step_landing_exactly_on_the_cone_edge_sticks(side):
    """A Drake recovery step landing exactly on the cone's edge sticks at the landing; one ulp out slips."""
    # A recovery step that lands with delta+ exactly +-r1 mu z_c sticks at the landing sample (no slip onset then); the
    # CoM, still accelerating outward, leaves the cone afterwards and the slip starts at a later sample. The same step
    # one ulp beyond the edge slips at the landing instant.
    mu, t_step = 0.15, 0.005
    edge = side * (P.r1 * mu * P.z_c)
    events, _ = _step_from_rest(mu, edge, 0.02, t_step)
    step = events[0]
    assert step.kind is EventKind.RECOVERY_STEP and step.t == pytest.approx(t_step, abs=1e-12)
    assert step.after.delta == edge and step.mode_after is Mode.STICK
    later = [e for e in events if e.kind is EventKind.SLIP_ONSET]
    assert later and later[0].t > t_step + 1e-4
    assert later[0].mode_after is (Mode.SLIP_FORWARD if side < 0 else Mode.SLIP_BACKWARD)
    events, _ = _step_from_rest(mu, math.nextafter(edge, side * math.inf), 0.02, t_step)
    assert [e.kind for e in events[:2]] == [EventKind.RECOVERY_STEP, EventKind.SLIP_ONSET]
    assert events[1].t == events[0].t


def test_drake_foot_landing_under_the_com_on_ice_sticks_and_stays():
    """On ice a step landing exactly under the CoM sticks and the walker stays at rest."""
    # On ice the cone's edge is delta + r1 u_r = 0: a step landing exactly under the CoM sticks (<=), and with zero
    # force needed the walker then stays at rest: no further event, state unchanged.
    events, state = _step_from_rest(0.0, 0.0, 0.5)
    assert [e.kind for e in events] == [EventKind.RECOVERY_STEP]
    assert events[0].mode_after is Mode.STICK
    assert state == WalkerState(0.0, 0.0, 0.0, 0.0)


# =============================================================================================
# A patch edge under a sliding foot


EDGE, MU_BEFORE, MU_AFTER = 0.005, 0.3, 0.1


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_sliding_foot_stops_integration_exactly_at_a_patch_edge(direction):
    """A sliding foot's integration stops at a patch edge; each side follows its mu's closed form."""
    # A foot sliding across a friction edge: the plant's patch_edge witness makes the integration stop with x_f on the
    # edge (a logged sample there to 1e-7 m), and the trajectory on each side equals analysis.state_trajectory with that
    # side's mu (within 1e-6), the second from the analytic crossing.
    s = direction  # mirror image for a backward slide: x -> -x
    lo, hi = (EDGE, 5.0) if s > 0 else (-5.0, -EDGE)
    terrain = Terrain(mu=MU_BEFORE, patches=((lo, hi, MU_AFTER),))
    mode = Mode.SLIP_FORWARD if s > 0 else Mode.SLIP_BACKWARD
    k = float(analysis.pivot_offset(P, mode, MU_BEFORE))
    d0 = s * -0.2
    v0 = -P.omega_s * (d0 + k)  # on the slip saddle's stable manifold: delta stays moderate
    x0 = (d0, s * 0.6 + v0, 0.0, s * 0.6)  # the foot slides at 0.6 m/s toward the edge
    builder = DiagramBuilder()
    plant = builder.AddSystem(TwoMassLipmPlant(params=P, terrain=terrain, max_reach=1e9))
    ankle = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(ankle.get_output_port(), plant.GetInputPort("ankle_cop_offset"))
    logger = LogVectorOutput(plant.GetOutputPort("state"), builder)
    simulator = make_simulator(builder.Build(), WalkerHandles(plant, None, None, None, {}))
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    plant.set_state(context, x_c=x0[0], x_c_dot=x0[1], x_f=x0[2], x_f_dot=x0[3])
    simulator.Initialize()
    simulator.AdvanceTo(0.1)
    assert plant.get_events(context) == ()  # it slides all the way: no slip end, no other event
    log = logger.FindLog(simulator.get_context())
    t, x = log.sample_times(), log.data()
    edge = s * EDGE
    t_cross = brentq(lambda tau: analysis.state_trajectory(*x0, tau, P, mode, MU_BEFORE)[2] - edge, 0.0, 0.05,
                     xtol=1e-15)  # fmt: skip
    at_edge = np.argmin(np.abs(x[2] - edge))
    assert abs(x[2, at_edge] - edge) <= EDGE_X_TOL
    assert t[at_edge] == pytest.approx(t_cross, abs=1e-6)
    before = t <= t_cross
    first = np.array(analysis.state_trajectory(*x0, t[before], P, mode, MU_BEFORE))
    np.testing.assert_allclose(x[:, before], first, rtol=0, atol=TRACK_TOL)
    crossing = analysis.state_trajectory(*x0, t_cross, P, mode, MU_BEFORE)
    second = np.array(analysis.state_trajectory(*crossing, t[~before] - t_cross, P, mode, MU_AFTER))
    np.testing.assert_allclose(x[:, ~before], second, rtol=0, atol=TRACK_TOL)
    assert (~before).sum() > 20 and before.sum() > 5
    # The edge matters: the first side's flow continued past it would be far off.
    stale = np.array(analysis.state_trajectory(*x0, t[~before], P, mode, MU_BEFORE))
    assert np.abs(stale - x[:, ~before]).max() > 1e3 * TRACK_TOL


# =============================================================================================
# A very long walk


def test_a_hundred_step_walk_keeps_the_nominal_orbital_energy():
    """A 101-step walk keeps every stance's orbital energy nominal, one strike per period, linear memory."""
    # scenario('walking') for 101 steps: exactly one heel strike per step period, every stance's orbital energy E =
    # delta_dot^2 - omega_n^2 delta^2 (after each strike, just before the next, and at every logged sample) equals
    # GaitSpec.orbital_energy, and the event log and the logs grow linearly.
    # (Its speed is measured by benchmarks/bench_realtime.py, not asserted here.)
    config = scenario("walking", duration=101 * 0.6 + 0.3)
    result = run_scenario(config)
    spec, p = config.gait, config.params
    w, e_nominal, period = p.omega_n, spec.orbital_energy(p), spec.step_period
    assert result.outcome == "walking"
    strikes = result.events_of("heel_strike")
    assert len(strikes) == 101 == result.summary["steps"]
    times = np.array([e["t"] for e in strikes])
    np.testing.assert_allclose(np.diff(times), period, rtol=0, atol=STRIKE_TOL)
    assert times[0] == pytest.approx(period, abs=STRIKE_TOL)
    after = np.array([e["after"]["delta_dot"] ** 2 - w**2 * e["after"]["delta"] ** 2 for e in strikes])
    before = np.array([e["delta_dot"] ** 2 - w**2 * e["delta"] ** 2 for e in strikes])
    np.testing.assert_allclose(after, e_nominal, rtol=0, atol=ENERGY_TOL)
    np.testing.assert_allclose(before, e_nominal, rtol=0, atol=ENERGY_TOL)
    _, x = result.logs["state"]
    delta, delta_dot = x[0] - x[2], x[1] - x[3]
    np.testing.assert_allclose(delta_dot**2 - w**2 * delta**2, e_nominal, rtol=0, atol=ENERGY_TOL)
    # Memory: one event per step, and at most one logged sample per control period plus the few extra
    # integration steps of each witness isolation (~6 observed): linear in the number of steps.
    assert len(result.events) == len(strikes)
    assert x.shape[1] <= config.duration / config.control_period + 10 * len(result.events) + 10


# =============================================================================================
# A reaction delay longer than the time to fall


def test_a_reaction_delay_longer_than_the_time_to_fall_ends_in_a_fall():
    """A reaction delay longer than the time to fall ends in a fall, with a fall event and no step."""
    # paper-example with a 1 s reaction delay: the walker falls before the delay has passed since it became fall-prone,
    # so no recovery step is ever taken; outcome 'fell' with a final fall event. With a delay well below that time the
    # same slip is recovered.
    delay = 1.0
    result = run_scenario("paper-example", policy=RecoveryPolicy(reaction_delay=delay), duration=4.0)
    assert result.outcome == "fell"
    assert result.events[-1]["kind"] == "fall" and not result.events_of("recovery_step")
    t, region = result.logs["region"][0], result.logs["region"][1][0]
    onset = result.events_of("slip_onset")[0]["t"]
    t_fall_prone = t[(t >= onset) & (region == Region.FALL_PRONE)][0]
    t_fall = result.events[-1]["t"]
    assert t_fall - t_fall_prone < delay
    assert abs(result.events[-1]["delta"]) > scenario("paper-example").max_reach  # it really left the leg's reach
    quick = run_scenario("paper-example", policy=RecoveryPolicy(reaction_delay=0.05), duration=2.5)
    assert quick.outcome == "recovered" and quick.events_of("recovery_step")
