"""Verification of the closed-form analysis layer (drake_slip.analysis) against docs/model.md and brute force.

The reference is never analysis.py itself: expected values are docs/model.md's formulas written out here,
or numerical integration (tests/brute_force.py: a Newton-Euler right-hand side from docs/model.md
§1, a vectorized RK4 over whole grids, and scipy's DOP853 with events for single
trajectories). Slip-mode results assume the slip persists (docs/model.md §1, caveat), so the
brute force holds the contact mode fixed.
"""

from __future__ import annotations

import functools
import math
import re

import brute_force as bf
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drake_slip import analysis
from drake_slip.labels import Mode, Region
from drake_slip.params import WalkerParams

P = WalkerParams()  # m1 = 65, m2 = 5, z_c = 1, g = 9.81, u_max = 0.05
A_MAX = P.r1 * P.u_max  # a = r1 u_max [m]
MUS = (0.15, 0.04)  # mu z_c > r1 u_max and mu z_c < r1 u_max
MODES = (Mode.STICK, Mode.SLIP_FORWARD, Mode.SLIP_BACKWARD)
PAPER_MODES = (Mode.STICK, Mode.SLIP_FORWARD)  # where the literal C_s definition is meaningful
STABLE, RECOVERABLE, FALL_PRONE = int(Region.STABLE), int(Region.RECOVERABLE), int(Region.FALL_PRONE)

# --- Tolerances -------------------------------------------------------------------------------
# Newton-Euler: a 7x7 LAPACK solve with entries up to ~1e3 N; its backward error is a few ulps of
# the largest entry, so 1e-11 relative to the force or acceleration scale is ~100x headroom.
NE_RTOL = 1e-11
# DOP853 at rtol = atol = 1e-13 over 1 s of e^(omega_s t) ~ 1e5 growth: measured worst error 3e-12
# relative to the trajectory's sup norm; docs/model.md §6 reports agreement to 1e-9.
TRAJ_RTOL = 1e-9
# sigma is a difference of squares of size omega^2 (delta + c)^2 + delta_dot^2: the same relative error.
SIGMA_RTOL = 1e-9
# Region band [m, margin units]: RK4 keeps the stable manifold invariant exactly (brute_force
# docstring), so only round-off (~1e-16 m per step, a few thousand steps) can flip a decision.
# docs/model.md §6 finds the disagreement band at |margin| <~ 1e-13 m; 1e-10 is a safe exclusion.
BAND = 1e-10
NEAR = 1e-8  # states are placed this far [m, margin units] on both sides of every line: 100 x BAND
# Closed-form coordinates and lines: a handful of float operations on O(1) numbers.
EXACT = 1e-12
# A landing offset [m] for the recovery-step and control tests, large against the band, small
# against every physical length (decides within ln(2/1e-7)/omega ~ 17/omega < the horizon 25/omega).
EPS = 1e-7
# Bisection on the brute-force outcome: bracket width / 2^iterations, plus the band.
BISECT_ITERS = 25
BISECT_TOL = 1e-6
# The printed table of docs/model.md §3.7 has three decimals: rounding error 5e-4.
TABLE_TOL = 1e-3
# Event times of DOP853 (rtol 1e-12) versus the closed forms [s]: the brief's 1e-7 s.
TIME_TOL = 1e-7
# One-step recoverability band [m]: the delay is integrated with 2000 RK4 steps (omega dt <= 6e-4,
# relative error ~1e-16 per step), far below this.
ONE_STEP_BAND = 1e-9
DT_LATE = 1e-4  # [s] before/after latest_step_time: moves the margin by ~omega |m| 1e-4 >= 1e-5 m
HYST = 1e-3  # bang-bang hysteresis [m]


def _mode_id(mode):
    return mode.label


# --- docs/model.md formulas written out (the ground truth) -------------------------------------------


def model_omega(p, mode):
    """omega_n = sqrt(g/z_c) sticking, omega_s = sqrt(r2 g/z_c) slipping (docs/model.md §1)."""
    r2 = (p.m1 + p.m2) / p.m2
    return math.sqrt(p.g / p.z_c) if mode is Mode.STICK else math.sqrt(r2 * p.g / p.z_c)


def model_k(p, mode, mu):
    """k = 0 sticking, +mu z_c forward slip, -mu z_c backward slip (docs/model.md §2)."""
    return {Mode.STICK: 0.0, Mode.SLIP_FORWARD: mu * p.z_c, Mode.SLIP_BACKWARD: -mu * p.z_c}[mode]


def model_margin(d, v, p, mode, mu, u_r=0.0):
    """m = delta + delta_dot/omega + k + r1 u_r (docs/model.md §2)."""
    r1 = (p.m1 + p.m2) / p.m1
    return d + v / model_omega(p, mode) + model_k(p, mode, mu) + r1 * u_r


def plane_grid(w, n, d_lim=(-0.5, 0.5), s_lim=(-0.5, 0.5)):
    """An n x n grid of delta [m] x delta_dot [m/s] = omega * s, shifted off the lines' rational points."""
    d = np.linspace(*d_lim, n) + 0.00371 * (d_lim[1] - d_lim[0])
    s = np.linspace(*s_lim, n) + 0.00613 * (s_lim[1] - s_lim[0])
    dd, ss = np.meshgrid(d, w * s)
    return dd.ravel(), ss.ravel()


def near_line_states(p, mode, mu, rng, n, offset, d_lim=(-0.5, 0.5)):
    """States at +-offset (margin units) from B^rs and B^rf of the mode, n per line and side."""
    w, k = model_omega(p, mode), model_k(p, mode, mu)
    ds, vs = [], []
    for line_m_rs in (0.0, -A_MAX):  # B^rs: m_rs = 0, B^rf: m_rs = -a
        for side in (-1.0, 1.0):
            d = rng.uniform(*d_lim, n)
            ds.append(d)
            vs.append(w * (line_m_rs + side * offset - d - k))
    return np.concatenate(ds), np.concatenate(vs)


def brute_runs(d, v, p, mode, mu, controls, **kw):
    """Simulate every state under each constant control; Outcome arrays reshaped (n_controls, n)."""
    n = d.size
    out = bf.simulate(np.tile(d, len(controls)), np.tile(v, len(controls)), p, mode, mu, np.repeat(controls, n), **kw)
    return {name: getattr(out, name).reshape(len(controls), n) for name in ("progress", "reached_cs", "undecided")}


def labels_from(ok_zero, ok_max):
    """stable iff u_r = 0 succeeds, recoverable iff only u_max does, fall_prone iff neither."""
    return np.where(ok_zero, STABLE, np.where(ok_max, RECOVERABLE, FALL_PRONE))


def in_band(d, v, p, mode, mu, band=BAND):
    m_rs, m_rf = analysis.margins(d, v, p, mode, mu)
    return (np.abs(m_rs) < band) | (np.abs(m_rf) < band)


def ivp_delta(d0, v0, p, mode, mu, u_r, t_end, events=()):
    """DOP853 of delta_ddot = (Newton-Euler RHS), rtol 1e-12, for one state."""
    alpha, beta = bf.affine_coefficients(p, mode, mu, u_r)
    return solve_ivp(
        lambda t, y: (y[1], alpha * y[0] + beta),
        (0.0, t_end),
        (d0, v0),
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        events=list(events),
    )


# =============================================================================================
# 1. Dynamics


def _newton_euler_solve(delta, u_r, p, mode, mu):
    """Solve the linear system of docs/model.md §1: unknowns (x_c_ddot, x_f_ddot, F_leg_x, F_leg_z, tau, F_z, F_x)."""
    M = np.zeros((7, 7))
    b = np.zeros(7)
    M[0, [0, 2]] = p.m1, -1.0  # m1 x_c_ddot = F_leg_x
    M[1, 3], b[1] = 1.0, p.m1 * p.g  # 0 = F_leg_z - m1 g
    M[2, [2, 3, 4]] = p.z_c, -delta, 1.0  # z_c F_leg_x = delta F_leg_z - tau
    M[3, [1, 2, 6]] = p.m2, 1.0, -1.0  # m2 x_f_ddot = F_x - F_leg_x
    M[4, [3, 5]], b[4] = (-1.0, 1.0), p.m2 * p.g  # 0 = F_z - m2 g - F_leg_z
    M[5, [4, 5]] = -1.0, -u_r  # (u - x_f) F_z - tau = 0 with u - x_f = -u_r
    if mode is Mode.STICK:
        M[6, 1] = 1.0  # x_f_ddot = 0
    else:
        M[6, [5, 6]] = (mu if mode is Mode.SLIP_FORWARD else -mu), 1.0  # F_x = -+ mu F_z
    return np.linalg.solve(M, b)


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_newton_euler_matches_accelerations_and_friction(mode, mu):
    """The 7x7 Newton-Euler solve gives com/foot accelerations, F_x and delta_ddot = omega^2(delta + k + r1 u_r)."""
    rng = np.random.default_rng(1)
    params = [P] + [
        WalkerParams(
            m1=rng.uniform(30, 120),
            m2=rng.uniform(1, 20),
            z_c=rng.uniform(0.5, 1.5),
            g=rng.uniform(9.0, 10.5),
            u_max=rng.uniform(0.01, 0.1),
        )
        for _ in range(15)
    ]
    for p in params:
        acc_scale = p.g * (1.0 + p.m1 / p.m2)
        f_scale = (p.m1 + p.m2) * p.g
        for _ in range(10):
            d, u = rng.uniform(-0.6, 0.6), rng.uniform(-p.u_max, p.u_max)
            xc_dd, xf_dd, _, _, _, f_z, f_x = _newton_euler_solve(d, u, p, mode, mu)
            assert f_z == pytest.approx((p.m1 + p.m2) * p.g, rel=NE_RTOL)
            assert analysis.com_acceleration(d, u, p) == pytest.approx(xc_dd, abs=NE_RTOL * acc_scale)
            assert analysis.foot_acceleration(d, u, p, mode, mu) == pytest.approx(xf_dd, abs=NE_RTOL * acc_scale)
            assert analysis.friction_force(d, u, p, mode, mu) == pytest.approx(f_x, abs=NE_RTOL * f_scale)
            w = analysis.omega(p, mode)
            assert w == pytest.approx(model_omega(p, mode), rel=EXACT)
            dd = w**2 * (d + analysis.pivot_offset(p, mode, mu, u))
            assert dd == pytest.approx(xc_dd - xf_dd, abs=NE_RTOL * acc_scale)
            # The brute-force right-hand side (hand elimination) is the same system.
            bxc, bxf, bfx = bf.newton_euler(d, u, p, mode, mu)
            assert (float(bxc), float(bxf)) == pytest.approx((xc_dd, xf_dd), abs=NE_RTOL * acc_scale)
            assert float(bfx) == pytest.approx(f_x, abs=NE_RTOL * f_scale)
            # Corrected eq. (1): delta_ddot = (r2 g/z_c)(x_c - u) + (r1 g/z_c) u_r - F_x/m2, x_c - u = delta + u_r.
            eq1 = p.r2 * p.g / p.z_c * (d + u) + p.r1 * p.g / p.z_c * u - f_x / p.m2
            assert eq1 == pytest.approx(xc_dd - xf_dd, abs=NE_RTOL * acc_scale)


# =============================================================================================
# 2-3. Closed-form solutions and manifolds

U_VALUES = (0.0, P.u_max, -P.u_max, 0.0137)


@functools.cache
def _reference_solutions(mode, mu):
    """DOP853 (rtol = atol = 1e-13) of the full state (x_c, x_c_dot, x_f, x_f_dot) over 1 s."""
    rng = np.random.default_rng(2)
    t_eval = np.linspace(0.0, 1.0, 21)
    out = []
    for u in U_VALUES:
        for _ in range(3):
            d0, v0 = rng.uniform(-0.5, 0.5), rng.uniform(-1.0, 1.0)
            xc0, vf0 = rng.uniform(-1, 1), {Mode.STICK: 0.0, Mode.SLIP_FORWARD: 0.4, Mode.SLIP_BACKWARD: -0.4}[mode]
            y0 = (xc0, v0 + vf0, xc0 - d0, vf0)

            def rhs(t, y, u=u):
                xc_dd, xf_dd, _ = bf.newton_euler(y[0] - y[2], u, P, mode, mu)
                return (y[1], float(xc_dd), y[3], float(xf_dd))

            sol = solve_ivp(rhs, (0.0, 1.0), y0, method="DOP853", rtol=1e-13, atol=1e-13, t_eval=t_eval)
            assert sol.success
            out.append((u, y0, sol.t, sol.y))
    return out


def _rel_err(closed, ref):
    # Relative to the component's sup norm; a component that stays at 0 (the sticking foot's velocity)
    # is compared absolutely against 1e-3 (m or m/s).
    return np.max(np.abs(np.asarray(closed) - ref)) / max(np.max(np.abs(ref)), 1e-3)


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_trajectory_and_state_trajectory_match_integration(mode, mu):
    """trajectory and state_trajectory equal DOP853 integration of the Newton-Euler ODE over 1 s (incl. u_r != 0)."""
    worst = 0.0
    for u, (xc0, vc0, xf0, vf0), t, y in _reference_solutions(mode, mu):
        delta, delta_dot = analysis.trajectory(xc0 - xf0, vc0 - vf0, t, P, mode, mu, u_r=u)
        for closed, ref in ((delta, y[0] - y[2]), (delta_dot, y[1] - y[3])):
            worst = max(worst, _rel_err(closed, ref))
        full = analysis.state_trajectory(xc0, vc0, xf0, vf0, t, P, mode, mu, u_r=u)
        for closed, ref in zip(full, y, strict=True):
            worst = max(worst, _rel_err(closed, ref))
        # The scalar path agrees with the array path.
        scalar = analysis.trajectory(xc0 - xf0, vc0 - vf0, float(t[7]), P, mode, mu, u_r=u)
        assert scalar == pytest.approx((delta[7], delta_dot[7]), rel=EXACT, abs=EXACT)
    assert worst < TRAJ_RTOL, f"worst relative error {worst:.3g}"


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_sigma_vanishes_along_trajectories(mode, mu):
    """sigma of eqs. (4)/(7) is zero along integrated constant-u_r trajectories, and not zero off them."""
    w = model_omega(P, mode)
    for u, (xc0, vc0, xf0, vf0), _, y in _reference_solutions(mode, mu):
        d, v = y[0] - y[2], y[1] - y[3]
        d0, v0 = xc0 - xf0, vc0 - vf0
        c = model_k(P, mode, mu) + P.r1 * u
        # Per point: sigma is E(t) - E(0) with E = delta_dot^2 - omega^2 (delta + c)^2, each of this size.
        scale = w**2 * (d + c) ** 2 + v**2 + w**2 * (d0 + c) ** 2 + v0**2
        s = analysis.sigma(d, v, d0, v0, P, mode, mu, u_r=u)
        assert np.max(np.abs(s) / scale) < SIGMA_RTOL
        # Discriminating: moved off the level set by 1% of the scale, sigma changes by >= 1e-4 scale.
        step = 0.01 * np.sqrt(scale) / w * np.where(d + c >= 0, 1.0, -1.0)
        off = analysis.sigma(d + step, v, d0, v0, P, mode, mu, u_r=u)
        assert np.min(np.abs(off) / scale) > 1e3 * SIGMA_RTOL


# =============================================================================================
# 4. Classification against brute-force reachability


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_classify_matches_forward_progress_brute_force(mode, mu):
    """classify equals the whole-plane forward-progress outcome of u_r = 0 and u_r = u_max (docs/model.md §4)."""
    rng = np.random.default_rng(4)
    w = model_omega(P, mode)
    d, v = plane_grid(w, 61)
    dn, vn = near_line_states(P, mode, mu, rng, 100, NEAR)
    d, v = np.concatenate([d, dn]), np.concatenate([v, vn])
    runs = brute_runs(d, v, P, mode, mu, (0.0, P.u_max))
    ok0, okmax = runs["progress"]
    band = in_band(d, v, P, mode, mu)
    assert not (runs["undecided"].any(axis=0) & ~band).any(), "outcome undecided outside the band"
    assert not (ok0 & ~okmax & ~band).any(), "u_r = 0 recovers where u_max does not (contradicts Prop. 1)"
    expected = labels_from(ok0, okmax)
    got = analysis.classify(d, v, P, mode, mu)
    bad = (got != expected) & ~band
    assert bad.sum() == 0, f"{bad.sum()} mismatches out of {(~band).sum()} states outside |margin| < {BAND}"
    assert set(expected[~band]) == {STABLE, RECOVERABLE, FALL_PRONE}
    assert (~band[-dn.size :]).all(), "the near-line states must count"


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", PAPER_MODES, ids=_mode_id)
def test_classify_matches_literal_cs_reachability_in_q2(mode, mu):
    """In Q2, classify equals the paper's Definition 1: reach C_s = {delta = 0, delta_dot >= 0} in finite time."""
    rng = np.random.default_rng(5)
    w = model_omega(P, mode)
    dd, ss = np.meshgrid(np.linspace(-0.5, 0.0, 41), w * np.linspace(0.0, 0.5, 41))  # incl. both axes
    d, v = dd.ravel(), ss.ravel()
    dn, vn = near_line_states(P, mode, mu, rng, 150, NEAR, d_lim=(-0.5, -1e-3))
    q2 = vn >= 0.0
    d, v = np.concatenate([d, dn[q2]]), np.concatenate([v, vn[q2]])
    runs = brute_runs(d, v, P, mode, mu, (0.0, P.u_max))
    reach0, reachmax = runs["reached_cs"]
    band = in_band(d, v, P, mode, mu)
    assert not (runs["undecided"].any(axis=0) & ~band).any()
    expected = labels_from(reach0, reachmax)
    got = analysis.classify(d, v, P, mode, mu)
    bad = (got != expected) & ~band
    assert bad.sum() == 0, f"{bad.sum()} mismatches out of {(~band).sum()} Q2 states outside |margin| < {BAND}"
    assert set(expected[~band]) == {STABLE, RECOVERABLE, FALL_PRONE}
    assert q2.sum() > 200
    # The one exception of docs/model.md §3.2: (0, 0) sticking is in C_s at t = 0 but labelled recoverable.
    if mode is Mode.STICK:
        assert analysis.classify(0.0, 0.0, P, mode, mu) is Region.RECOVERABLE
    # A saddle (exactly on its line, it only creeps there) goes to the less safe side.
    k = model_k(P, mode, mu)
    assert analysis.classify(-k, 0.0, P, mode, mu) is Region.RECOVERABLE
    assert analysis.classify(-k - A_MAX, 0.0, P, mode, mu) is Region.FALL_PRONE
    assert (analysis.classify(np.array([-k, -k - A_MAX]), np.zeros(2), P, mode, mu) == [1, 2]).all()


# =============================================================================================
# 5. Proposition 1


class RandomPiecewiseControl:
    """Piecewise-constant |u_r| <= u_max with random levels (biased to +-u_max) and random hold times."""

    def __init__(self, n, u_max, rng, mean_hold):
        self.rng, self.u_max, self.mean_hold = rng, u_max, mean_hold
        self.u = self._levels(n)
        self.next = rng.exponential(mean_hold, n)

    def _levels(self, n):
        pick = self.rng.random(n)
        level = self.rng.uniform(-self.u_max, self.u_max, n)
        return np.where(pick < 0.35, self.u_max, np.where(pick < 0.5, -self.u_max, level))

    def __call__(self, t, d, v, idx):
        due = self.next[idx] <= t
        if due.any():
            j = idx[due]
            self.u[j] = self._levels(j.size)
            self.next[j] = t + self.rng.exponential(self.mean_hold, j.size)
        return self.u[idx]


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_proposition1_random_controls_never_recover_fall_prone_states(mode, mu):
    """No random piecewise-constant |u_r| <= u_max recovers a fall-prone state (some within 1e-3 of B^rf)."""
    rng = np.random.default_rng(6)
    w = model_omega(P, mode)
    k = model_k(P, mode, mu)
    # A quarter right next to B^rf (m_rf in [-1e-3, -1e-9]), the rest anywhere fall-prone in a box.
    d_near = rng.uniform(-0.5, 0.5, 75)
    v_near = w * (-(10.0 ** rng.uniform(-9, -3, 75)) - d_near - k - A_MAX)
    d_box, v_box = rng.uniform(-0.5, 0.5, 4000), w * rng.uniform(-0.6, 0.3, 4000)
    fp = analysis.classify(d_box, v_box, P, mode, mu) == FALL_PRONE
    d0 = np.concatenate([d_near, d_box[fp][:225]])
    v0 = np.concatenate([v_near, v_box[fp][:225]])
    assert d0.size == 300
    assert (analysis.classify(d0, v0, P, mode, mu) == FALL_PRONE).all()
    n_ctrl = 4
    d, v = np.tile(d0, n_ctrl), np.tile(v0, n_ctrl)
    control = RandomPiecewiseControl(d.size, P.u_max, rng, mean_hold=0.5 / w)
    out = bf.simulate(d, v, P, mode, mu, control)
    assert out.progress.sum() == 0, f"{out.progress.sum()} of {d.size} random controls recovered"
    assert out.fell.all(), "every trajectory must fall back (delta < -2 m moving backward)"
    if mode in PAPER_MODES:
        behind = d < 0.0
        assert not out.reached_cs[behind].any(), "a fall-prone state behind the foot touched C_s"
    # u_max itself fails too (the best control, by Proposition 1).
    assert not bf.simulate(d0, v0, P, mode, mu, P.u_max).progress.any()


# =============================================================================================
# 6-7. Boundary lines and intersection points


def _model_points(p, mu):
    """P1..P4 as printed in docs/model.md §3.3."""
    wn = math.sqrt(p.g / p.z_c)
    ws = math.sqrt((p.m1 + p.m2) / p.m2 * p.g / p.z_c)
    r_w = ws / (ws - wn)
    r1, r2 = (p.m1 + p.m2) / p.m1, (p.m1 + p.m2) / p.m2
    b, a = mu * p.z_c, r1 * p.u_max
    return {
        "P1": (-r_w * (b + a), r_w * wn * (b + a)),
        "P2": (-r_w * b, r_w * wn * b),
        "P3": (-r_w * b - a, r_w * wn * b),
        "P4": (-r_w * (b - a / math.sqrt(r2)), r_w * wn * (b - a)),
    }


POINT_LINES = {"P1": ("sl_rf", "n_rs"), "P2": ("sl_rs", "n_rs"), "P3": ("sl_rf", "n_rf"), "P4": ("sl_rs", "n_rf")}


@pytest.mark.parametrize("mu", (0.15, 0.04, 0.3, 0.01))
def test_intersection_points_lie_on_their_lines_and_match_model(mu):
    """P1..P4 lie on their two boundary lines (docs/model.md pairing), equal docs/model.md §3.3, P1-P3 in open Q2."""
    pts = analysis.intersection_points(P, mu)
    lines = analysis.boundary_lines(P, mu)
    model = _model_points(P, mu)
    assert set(pts) == set(POINT_LINES)
    for name, (d, v) in pts.items():
        assert (d, v) == pytest.approx(model[name], abs=EXACT)
        for line in ("n_rs", "n_rf", "sl_rs", "sl_rf"):
            slope, intercept = lines[line]
            residual = abs(v - (slope * d + intercept))
            if line in POINT_LINES[name]:
                assert residual < EXACT, (name, line)
            else:
                assert residual > 1e-4, f"{name} must not lie on {line}"
    for name in ("P1", "P2", "P3"):
        d, v = pts[name]
        assert d < 0.0 < v, name


def test_p4_height_sign_follows_mu_z_c_minus_r1_u_max():
    """sign(delta_dot of P4) = sign(mu z_c - r1 u_max), and P4 sits on delta_dot = 0 at equality."""
    crit = A_MAX / P.z_c
    for mu in (0.01, 0.03, 0.05, 0.9 * crit, 1.1 * crit, 0.06, 0.1, 0.15, 0.5):
        _, v4 = analysis.intersection_points(P, mu)["P4"]
        assert np.sign(v4) == np.sign(mu * P.z_c - A_MAX), mu
        assert abs(v4) > 1e-4
    _, v4 = analysis.intersection_points(P, crit)["P4"]
    assert abs(v4) < EXACT


@pytest.mark.parametrize("mu", (0.15, 0.04, 0.0))
def test_boundary_lines_match_model_table(mu):
    """boundary_lines equal docs/model.md §3.1: delta_dot + omega delta = rhs, slope -omega, and the
    delta-intercepts."""
    wn, ws = model_omega(P, Mode.STICK), model_omega(P, Mode.SLIP_FORWARD)
    b, a = mu * P.z_c, A_MAX
    table = {  # name: (omega, right-hand side, delta-intercept)
        "n_rs": (wn, 0.0, 0.0),
        "n_rf": (wn, -wn * a, -a),
        "sl_rs": (ws, -ws * b, -b),
        "sl_rf": (ws, -ws * (b + a), -(a + b)),
        "slb_rs": (ws, ws * b, b),
        # delta-intercept b - a, from the line's own equation and the saddle at -c = mu z_c - r1 u_max
        # (docs/model.md §3.1, §4); a table printing a - b has a sign typo.
        "slb_rf": (ws, ws * (b - a), b - a),
    }
    lines = analysis.boundary_lines(P, mu)
    assert set(lines) == set(table)
    for name, (w, rhs, d_int) in table.items():
        slope, intercept = lines[name]
        assert slope == pytest.approx(-w, rel=EXACT)
        assert intercept == pytest.approx(rhs, abs=EXACT)
        assert -intercept / slope == pytest.approx(d_int, abs=EXACT)


# =============================================================================================
# 8-9. Nine sets

MODEL_NINE_TABLE = {1: ("s", "s"), 2: ("s", "r"), 3: ("s", "f"), 4: ("r", "f"), 5: ("f", "f"), 6: ("r", "r")}
MODEL_NINE_TABLE.update({7: ("f", "r"), 8: ("f", "s"), 9: ("r", "s")})
_LETTER = {"s": Region.STABLE, "r": Region.RECOVERABLE, "f": Region.FALL_PRONE}


def _cells_along(line_positions, right_end):
    """Midpoints of the cells cut by sorted crossing positions, right to left, ending at right_end."""
    xs = sorted(line_positions, reverse=True)
    pts = [0.5 * (right_end + xs[0])] if right_end is not None else [xs[0] + 0.1]
    pts += [0.5 * (x0 + x1) for x0, x1 in zip(xs[:-1], xs[1:], strict=True)]
    return pts + [xs[-1] - 0.1]


@pytest.mark.parametrize("mu", MUS)
def test_nine_set_numbering_geometry(mu):
    """S1..S5 right to left at large delta_dot, S6 holds the P-centroid, S7..S9 along delta_dot = 0+
    (docs/model.md §3.4)."""
    assert {s: (_LETTER[n], _LETTER[sl]) for s, (n, sl) in MODEL_NINE_TABLE.items()} == analysis.NINE_SET_PAIRS
    assert len(set(analysis.NINE_SET_PAIRS.values())) == 9
    wn, ws = model_omega(P, Mode.STICK), model_omega(P, Mode.SLIP_FORWARD)
    b, a = mu * P.z_c, A_MAX
    seen = {}

    def crossings(v):  # delta where each line of the two modes crosses the level delta_dot = v
        return [-v / wn, -v / wn - a, -v / ws - b, -v / ws - b - a]

    high = 20.0  # [m/s], far above P1..P4
    pts = _cells_along(crossings(high), right_end=-1e-3)
    assert all(x < 0 for x in pts)  # the whole sweep is in Q2
    right_to_left = [analysis.nine_set(x, high, P, mu) for x in pts]
    assert right_to_left == [1, 2, 3, 4, 5]
    seen.update({s: (x, high) for s, x in zip(right_to_left, pts, strict=True)})
    centroid = np.mean([analysis.intersection_points(P, mu)[k] for k in ("P1", "P2", "P3", "P4")], axis=0)
    assert analysis.nine_set(centroid[0], centroid[1], P, mu) == 6
    seen[6] = tuple(centroid)
    low = 1e-6
    pts = _cells_along(crossings(low), right_end=-1e-9)[::-1]  # left to right
    left_to_right = [analysis.nine_set(x, low, P, mu) for x in pts]
    # The last cell is the sliver -low/omega_n < delta < 0 of S1, which vanishes as delta_dot -> 0+.
    assert left_to_right == ([5, 7, 8, 9, 1] if b > a else [5, 7, 6, 9, 1])
    seen.update({s: (x, low) for s, x in zip(left_to_right, pts, strict=True)})
    for s, (x, v) in seen.items():
        pair = (analysis.classify(x, v, P, Mode.STICK, mu), analysis.classify(x, v, P, Mode.SLIP_FORWARD, mu))
        assert pair == analysis.NINE_SET_PAIRS[s], s
    assert set(seen) == (set(range(1, 10)) if b > a else set(range(1, 10)) - {8})


# r1 u_max / z_c = 0.0538 lies between 0.05 and 0.06; A_MAX / z_c is the equality itself (no S8: P4 on the axis).
S8_MUS = (0.02, 0.04, 0.05, A_MAX / P.z_c, 0.06, 0.08, 0.15, 0.3)


@pytest.mark.parametrize("mu", S8_MUS)
def test_s8_exists_iff_brute_force_finds_s8_in_upper_q2(mu):
    """Brute force finds (normal fall_prone, slip stable) states with delta_dot >= 0 iff s8_exists (mu z_c > a)."""
    dd, vv = np.meshgrid(np.linspace(-0.3, 0.0, 151), np.linspace(0.0, 0.3, 76))  # 2 mm x 4 mm/s
    d, v = dd.ravel(), vv.ravel()
    normal_fails = ~bf.simulate(d, v, P, Mode.STICK, mu, P.u_max).progress
    slip_stable = bf.simulate(d, v, P, Mode.SLIP_FORWARD, mu, 0.0).progress
    s8 = normal_fails & slip_stable
    band = in_band(d, v, P, Mode.STICK, mu) | in_band(d, v, P, Mode.SLIP_FORWARD, mu)
    exists = analysis.s8_exists(P, mu)
    assert isinstance(exists, bool)
    assert exists == (mu * P.z_c > A_MAX)
    assert bool(s8[~band].any()) == exists, f"brute force found {s8[~band].sum()} S8 states"
    labelled = analysis.nine_set(d, v, P, mu) == 8
    assert not (labelled != s8)[~band].any()
    if exists:
        assert v[s8].max() <= analysis.intersection_points(P, mu)["P4"][1] + EXACT  # P4 is its highest point
    assert (analysis.s8_exists(P, np.array(S8_MUS)) == (np.array(S8_MUS) * P.z_c > A_MAX)).all()


# =============================================================================================
# 10-11. Recovery steps


def _after_control(target):
    return 0.0 if target == "rs" else P.u_max


@pytest.mark.parametrize("target", ("rs", "rf"))
@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_recovery_step_lands_on_target_line(mode, mu, target):
    """recovery_step lands on B^rs / B^rf; with +EPS the brute force recovers, with -EPS it does not."""
    rng = np.random.default_rng(10)
    w, k = model_omega(P, mode), model_k(P, mode, mu)
    d, v = rng.uniform(-0.5, 0.2, 40), w * rng.uniform(-0.3, 0.6, 40)
    x_st = analysis.recovery_step(d, v, P, mode, mu, margin=0.0, target=target)
    expected = -v / w - d - k - (A_MAX if target == "rf" else 0.0)  # docs/model.md §3.6 (delta_dot/omega_s in slip)
    np.testing.assert_allclose(x_st, expected, rtol=0, atol=EXACT)
    m_rs, m_rf = analysis.margins(d + x_st, v, P, mode, mu)
    np.testing.assert_allclose(m_rs if target == "rs" else m_rf, 0.0, atol=EXACT)
    u_after = _after_control(target)
    plus = analysis.recovery_step(d, v, P, mode, mu, margin=EPS, target=target)
    minus = analysis.recovery_step(d, v, P, mode, mu, margin=-EPS, target=target)
    np.testing.assert_allclose(plus - x_st, EPS, rtol=1e-6)
    out = bf.simulate(np.concatenate([d + plus, d + minus]), np.concatenate([v, v]), P, mode, mu, u_after)
    ok_plus, ok_minus = out.progress[: d.size], out.progress[d.size :]
    assert ok_plus.all(), f"{(~ok_plus).sum()} states not recovered by x_st + eps"
    assert not ok_minus.any(), f"{ok_minus.sum()} states recovered by x_st - eps"
    assert not out.undecided.any()
    scalar = analysis.recovery_step(float(d[0]), float(v[0]), P, mode, mu, target=target)
    assert scalar == pytest.approx(x_st[0], abs=EXACT)


@pytest.mark.parametrize("mu", MUS)
def test_slip_recovery_step_is_the_brute_force_infimum_not_the_printed_formula(mu):
    """Forward slip: the brute-force minimal step is -mu z_c - delta_dot/omega_s - delta, not the printed one (E11)."""
    rng = np.random.default_rng(11)
    mode = Mode.SLIP_FORWARD
    ws = model_omega(P, mode)
    # delta_dot > delta + 0.1 (Q2) and delta_dot < delta - 0.1: the printed delta/omega_s errs both ways.
    d = np.concatenate([rng.uniform(-0.5, -0.05, 8), rng.uniform(-0.3, 0.3, 8)])
    v = np.concatenate([rng.uniform(0.2, 1.5, 8), rng.uniform(-1.5, -0.6, 8)])
    assert (np.abs(v - d) > 0.1).all()
    found, width = bf.min_step_bisect(d, v, P, mode, mu, 0.0, lo=-2.0, hi=2.0, iters=BISECT_ITERS)
    assert (width < BISECT_TOL).all()
    closed = analysis.recovery_step(d, v, P, mode, mu)
    printed = -mu * P.z_c - d / ws - d
    np.testing.assert_allclose(closed, found, rtol=0, atol=BISECT_TOL)
    assert (np.abs(printed - found) > 100 * BISECT_TOL).all()
    # Where delta_dot < delta, the printed step is too short: it does not recover even with a margin.
    short = v < d
    assert not bf.simulate(d[short] + printed[short] + EPS, v[short], P, mode, mu, 0.0).progress.any()


def test_step_after_delay_reproduces_model_table():
    """step_after_delay at (-0.40, 0.50) reproduces the docs/model.md §3.7 table (mu = 0.15)."""
    table = {
        (Mode.STICK, 0.0): (0.240, 0.281, 0.329, 0.450),
        (Mode.STICK, P.u_max): (0.240, 0.272, 0.309, 0.403),
        (Mode.SLIP_FORWARD, 0.0): (0.207, 0.373, 0.669, 2.161),
        (Mode.SLIP_FORWARD, P.u_max): (0.207, 0.330, 0.549, 1.653),
    }
    times = np.array([0.0, 0.05, 0.1, 0.2])
    for (mode, u_pre), row in table.items():
        got = analysis.step_after_delay(-0.40, 0.50, times, P, mode, 0.15, u_r=u_pre)
        np.testing.assert_allclose(got, row, rtol=0, atol=TABLE_TOL, err_msg=f"{mode.label}, u_pre={u_pre}")
        x0 = analysis.recovery_step(-0.40, 0.50, P, mode, 0.15)
        grow = P.r1 * u_pre + (x0 - P.r1 * u_pre) * np.exp(model_omega(P, mode) * times)  # docs/model.md §3.7
        np.testing.assert_allclose(got, grow, rtol=EXACT)


@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_step_after_delay_matches_simulated_minimal_step(mode):
    """Integrate u_pre for t, then the brute-force minimal step (bisection) equals step_after_delay."""
    mu = 0.15
    rng = np.random.default_rng(12)
    d0 = np.array([-0.40, *rng.uniform(-0.3, -0.1, 2)])
    v0 = np.array([0.50, *rng.uniform(0.0, 0.3, 2)])
    cases = [(i, u, t) for i in range(d0.size) for u in (0.0, P.u_max, -P.u_max) for t in (0.0, 0.05, 0.1, 0.2)]
    idx, u_pre, t = (np.array(x) for x in zip(*cases, strict=True))
    d1, v1 = bf.propagate(d0[idx], v0[idx], P, mode, mu, u_pre, t)
    found, width = bf.min_step_bisect(d1, v1, P, mode, mu, 0.0, lo=-4.0, hi=10.0, iters=BISECT_ITERS)
    assert (width < BISECT_TOL).all()
    closed = analysis.step_after_delay(d0[idx], v0[idx], t, P, mode, mu, u_r=u_pre)
    np.testing.assert_allclose(closed, found, rtol=0, atol=BISECT_TOL)
    # The required step grows with the delay wherever the state is falling under u_pre.
    falling = model_margin(d0[idx], v0[idx], P, mode, mu, u_pre) < 0
    grows = np.diff(found.reshape(d0.size, 3, 4), axis=2) > 0
    assert (grows == falling.reshape(d0.size, 3, 4)[:, :, 1:]).all()


# =============================================================================================
# 12. Control laws


def _recoverable_q2(mode, mu, rng, n):
    w = model_omega(P, mode)
    d, v = rng.uniform(-0.5, -0.01, 20 * n), w * rng.uniform(0.0, 0.5, 20 * n)
    m_rs, m_rf = analysis.margins(d, v, P, mode, mu)
    keep = (m_rs < -1e-4) & (m_rf > 1e-4)
    assert keep.sum() >= n
    return d[keep][:n], v[keep][:n]


def test_paper_minimum_control_never_reaches_cs():
    """The printed "minimum control" (eq. 14 with x^d = 0) fails from every recoverable Q2 state (erratum 10)."""
    rng = np.random.default_rng(13)
    mode, mu = Mode.STICK, 0.15
    wn = model_omega(P, mode)
    d, v = _recoverable_q2(mode, mu, rng, 300)
    printed = (v**2 - d**2 * wn**2) / (2 * wn**2 * d * P.r1)
    tc = analysis.tracking_control(d, v, 0.0, 0.0, P, mode, mu)
    np.testing.assert_allclose(tc.u_r, printed, rtol=1e-12)
    assert not tc.reaches.any()
    assert np.isinf(tc.time).all()
    u_star = analysis.min_recovery_control(d, v, P, mode, mu)
    ratio = printed / u_star  # docs/model.md §3.5: (x + v)/(2x), between 0.5 and 1
    assert ((ratio >= 0.5) & (ratio < 1.0)).all()
    assert (np.abs(printed) <= P.u_max).all()  # admissible, so the failure is not a saturation effect
    out = bf.simulate(d, v, P, mode, mu, printed)
    assert out.reached_cs.sum() == 0, f"{out.reached_cs.sum()} of {d.size} reached C_s"
    assert out.fell.all()


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_min_recovery_control_is_the_infimum(mode, mu):
    """u* = -m_rs/r1: constant u* + EPS recovers and u* - EPS does not (C_s in Q2 for the paper's modes)."""
    rng = np.random.default_rng(14)
    d, v = _recoverable_q2(mode, mu, rng, 60)
    u_star = analysis.min_recovery_control(d, v, P, mode, mu)
    np.testing.assert_allclose(u_star, -model_margin(d, v, P, mode, mu) / P.r1, atol=EXACT)
    assert ((u_star > 0) & (u_star < P.u_max)).all()  # recoverable: some ankle action, within the bound
    out = bf.simulate(np.tile(d, 2), np.tile(v, 2), P, mode, mu, np.concatenate([u_star + EPS, u_star - EPS]))
    success = out.reached_cs if mode in PAPER_MODES else out.progress
    assert success[: d.size].all(), f"{(~success[: d.size]).sum()} not recovered by u* + eps"
    assert not out.progress[d.size :].any(), f"{out.progress[d.size :].sum()} recovered by u* - eps"
    if mode in PAPER_MODES:
        assert not out.reached_cs[d.size :].any()


def _sim_reach(d0, v0, dd, vd, mode, mu, u):
    """Simulated first time the constant-u trajectory from (d0, v0) passes through (dd, vd), or inf."""
    alpha, beta = bf.affine_coefficients(P, mode, mu, u)
    c = beta / alpha  # the saddle sits at delta = -c
    w = math.sqrt(alpha)
    radius = 10.0 * (abs(d0 + c) + abs(dd + c)) + 1.0

    def hit(t, y):
        return y[0] - dd

    def escape(t, y):  # beyond this |delta + c| only grows: the target can no longer be met
        return abs(y[0] + c) - radius

    escape.terminal = True
    sol = ivp_delta(d0, v0, P, mode, mu, u, 40.0 / w, events=(hit, escape))
    for t, y in zip(sol.t_events[0], sol.y_events[0], strict=True):
        if abs(y[1] - vd) < 1e-6 * (1.0 + abs(vd)):
            return t
    return math.inf


@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_tracking_control_reach_and_time_match_simulation(mode):
    """tracking_control's u_r, reaches and time agree with integrating that constant control."""
    mu = 0.15
    rng = np.random.default_rng(15)
    w = model_omega(P, mode)
    pairs = []  # (d, v, d_target, v_target, known u or None)
    while len(pairs) < 30:
        d, v = rng.uniform(-0.4, 0.3), w * rng.uniform(-0.3, 0.4)
        kind = len(pairs) % 3
        if kind < 2:  # target ahead (kind 0) or behind (kind 1) on a constant-u trajectory
            u, tau = rng.uniform(-P.u_max, P.u_max), rng.uniform(0.1, 1.0) / w
            dd, vd = (float(x) for x in bf.propagate(d, v, P, mode, mu, u, tau if kind == 0 else -tau))
        else:
            u, dd, vd = None, rng.uniform(-0.4, 0.3), w * rng.uniform(-0.3, 0.4)
        if abs(dd - d) > 0.05 and abs(vd) > 0.05 and abs(dd) < 1.0:
            pairs.append((d, v, dd, vd, u))
    reached = 0
    for d, v, dd, vd, u in pairs:
        tc = analysis.tracking_control(d, v, dd, vd, P, mode, mu)
        if u is not None:
            assert tc.u_r == pytest.approx(u, abs=1e-9)  # eq. (14)/(15) recovers the control used
        t_sim = _sim_reach(d, v, dd, vd, mode, mu, tc.u_r)
        assert tc.reaches == math.isfinite(t_sim), (d, v, dd, vd)
        if tc.reaches:
            reached += 1
            assert tc.time == pytest.approx(t_sim, abs=TIME_TOL)
        else:
            assert tc.time == math.inf
    assert 10 <= reached <= 25


# =============================================================================================
# 13. Time to safety


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_time_to_safety_matches_event_times(mode, mu):
    """time_to_safety equals the first upward delta = 0 crossing of DOP853 (or inf when there is none)."""
    rng = np.random.default_rng(16)
    w = model_omega(P, mode)
    n = 24  # half in Q2, half anywhere in the box
    d = np.concatenate([rng.uniform(-0.5, 0.0, n // 2), rng.uniform(-0.5, 0.5, n // 2)])
    v = w * np.concatenate([rng.uniform(0.0, 0.5, n // 2), rng.uniform(-0.5, 0.5, n // 2)])
    u = rng.choice([0.0, P.u_max, -P.u_max, 0.021], n)
    closed = analysis.time_to_safety(d, v, P, mode, mu, u_r=u)
    finite = 0
    for i in range(n):
        alpha, beta = bf.affine_coefficients(P, mode, mu, u[i])
        c = beta / alpha

        def cs(t, y):
            return y[0]

        cs.terminal, cs.direction = True, 1.0

        def gone(t, y, c=c):  # |delta + c| > 5 m moving outward: never back to delta = 0
            return abs(y[0] + c) - 5.0

        gone.terminal = True
        sol = ivp_delta(d[i], v[i], P, mode, mu, u[i], 40.0 / w, events=(cs, gone))
        assert sol.status == 1, "every trajectory must end in an event"
        t_sim = sol.t_events[0][0] if sol.t_events[0].size else math.inf
        if math.isfinite(t_sim):
            finite += 1
            assert closed[i] == pytest.approx(t_sim, abs=TIME_TOL), i
        else:
            assert closed[i] == math.inf, i
        assert analysis.time_to_safety(float(d[i]), float(v[i]), P, mode, mu, u_r=float(u[i])) == closed[i]
    assert 4 <= finite <= n - 4
    # Already in C_s: zero; on delta = 0 moving backward: not zero.
    assert analysis.time_to_safety(0.0, 0.3, P, mode, mu) == 0.0
    assert analysis.time_to_safety(0.0, 0.0, P, mode, mu) == 0.0
    assert analysis.time_to_safety(0.0, -0.3, P, mode, mu) != 0.0


# =============================================================================================
# 14. Bang-bang feedback


class BangBangLoop:
    """Closed loop through analysis.bang_bang_control, remembering each trajectory's switch state."""

    def __init__(self, n, p, mode, mu, hysteresis):
        self.active = np.zeros(n, dtype=bool)
        self.p, self.mode, self.mu, self.h = p, mode, mu, hysteresis

    def __call__(self, t, d, v, idx):
        m_rs, _ = analysis.margins(d, v, self.p, self.mode, self.mu)
        u, on = analysis.bang_bang_control(m_rs, self.active[idx], self.p, self.h)
        self.active[idx] = on
        return u


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_bang_bang_feedback_recovers_every_recoverable_state(mode, mu):
    """Closed-loop bang-bang with hysteresis recovers every recoverable grid state (and never a fall-prone one)."""
    rng = np.random.default_rng(17)
    w, k = model_omega(P, mode), model_k(P, mode, mu)
    d, v = plane_grid(w, 41)
    on_rs = rng.uniform(-0.5, 0.5, 60)  # exactly on B^rs: the release must not leave them on the separatrix
    near_rf = rng.uniform(-0.5, 0.5, 60)  # just inside the recoverable side of B^rf
    d = np.concatenate([d, on_rs, near_rf])
    v = np.concatenate([v, -w * (on_rs + k), w * (NEAR - near_rf - k - A_MAX)])
    label = analysis.classify(d, v, P, mode, mu)
    m_rs, m_rf = analysis.margins(d, v, P, mode, mu)
    loop = BangBangLoop(d.size, P, mode, mu, HYST)
    out = bf.simulate(d, v, P, mode, mu, loop)
    ok = np.abs(m_rf) >= BAND
    rec = (label == RECOVERABLE) & ok
    assert rec.sum() > 150
    assert (rec & (np.abs(m_rs) < BAND)).sum() > 20, "states on B^rs must be among them"
    assert out.progress[rec].all(), f"{(~out.progress[rec]).sum()} of {rec.sum()} recoverable states not recovered"
    # A state rounded to the stable side of B^rs (|m_rs| < BAND) only creeps along it, as it should.
    assert out.progress[(label == STABLE) & (np.abs(m_rs) >= BAND)].all()
    assert not out.progress[(label == FALL_PRONE) & ok].any()
    if mode in PAPER_MODES:
        q2 = rec & (d <= 0) & (v >= 0)
        assert out.reached_cs[q2].all()


def test_bang_bang_control_hysteresis_logic():
    """On at m_rs <= 0, held while m_rs <= h, released above h; scalar and array paths agree; NaN is rejected."""
    h = HYST
    table = [  # (m_rs, active) -> on
        (-1e-3, False, True),
        (0.0, False, True),
        (1e-4, False, False),
        (5e-4, True, True),
        (h, True, True),
        (2e-3, True, False),
        (-0.2, True, True),
    ]
    for m, active, on in table:
        u, got = analysis.bang_bang_control(m, active, P, h)
        assert bool(got) == on and u == (P.u_max if on else 0.0), (m, active)
    m = np.array([row[0] for row in table])
    act = np.array([row[1] for row in table])
    u, got = analysis.bang_bang_control(m, act, P, h)
    assert (got == np.array([row[2] for row in table])).all()
    assert (u == np.where(got, P.u_max, 0.0)).all()
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError, match="m_rs"):
            analysis.bang_bang_control(bad, False, P, h)
        with pytest.raises(ValueError, match="m_rs"):
            analysis.bang_bang_control(np.array([0.1, bad]), np.array([False, False]), P, h)


# =============================================================================================
# 15. Contact logic


@pytest.mark.parametrize("mu", MUS)
def test_mode_at_rest_and_friction_cone_margin_table(mu):
    """mode_at_rest and friction_cone_margin follow docs/model.md §1, exact cone edges included, and match
    Newton-Euler."""
    limit = P.r1 * mu * P.z_c
    above, below = np.nextafter(limit, np.inf), np.nextafter(-limit, -np.inf)
    rows = [  # delta with u_r = 0, so delta + r1 u_r is exactly the value
        (0.0, Mode.STICK, limit),
        (limit, Mode.STICK, 0.0),
        (-limit, Mode.STICK, 0.0),
        (above, Mode.SLIP_BACKWARD, None),
        (below, Mode.SLIP_FORWARD, None),
        (-0.5, Mode.SLIP_FORWARD, limit - 0.5),
        (0.5, Mode.SLIP_BACKWARD, limit - 0.5),
    ]
    for s, mode, margin in rows:
        assert analysis.mode_at_rest(s, 0.0, P, mu) is mode, s
        fcm = analysis.friction_cone_margin(s, 0.0, P, mu)
        if margin is None:
            assert fcm < 0.0
        else:
            assert fcm == pytest.approx(margin, abs=EXACT)
            assert (fcm == 0.0) == (abs(s) == limit)
    arr = np.array([row[0] for row in rows])
    assert (analysis.mode_at_rest(arr, 0.0, P, mu) == np.array([int(row[1]) for row in rows])).all()
    # Random states: against the sticking friction force of the Newton-Euler solve.
    rng = np.random.default_rng(18)
    d, u = rng.uniform(-0.6, 0.6, 500), rng.uniform(-P.u_max, P.u_max, 500)
    f_cap = mu * (P.m1 + P.m2) * P.g
    f_stick = np.array([_newton_euler_solve(di, ui, P, Mode.STICK, mu)[6] for di, ui in zip(d, u, strict=True)])
    clear = np.abs(np.abs(f_stick) - f_cap) > 1e-6 * f_cap
    expected = np.where(f_stick < -f_cap, int(Mode.SLIP_FORWARD), np.where(f_stick > f_cap, 2, int(Mode.STICK)))
    assert (analysis.mode_at_rest(d, u, P, mu) == expected)[clear].all()
    fcm = analysis.friction_cone_margin(d, u, P, mu)
    assert ((fcm >= 0) == (np.abs(f_stick) <= f_cap))[clear].all()
    np.testing.assert_allclose(fcm, limit - np.abs(d + P.r1 * u), atol=EXACT)
    assert analysis.mode_at_rest(float(d[0]), float(u[0]), P, mu) == expected[0]


@pytest.mark.parametrize("mu", MUS)
def test_foot_acceleration_sign_during_slip(mu):
    """Forward slip decelerates iff delta + r1 u_r > -r1 mu z_c (backward: mirror); a stopped slide never goes on."""
    rng = np.random.default_rng(19)
    limit = P.r1 * mu * P.z_c
    d, u = rng.uniform(-0.6, 0.6, 2000), rng.uniform(-P.u_max, P.u_max, 2000)
    s = d + P.r1 * u
    clear = (np.abs(s + limit) > 1e-9) & (np.abs(s - limit) > 1e-9)
    fwd = analysis.foot_acceleration(d, u, P, Mode.SLIP_FORWARD, mu)
    bwd = analysis.foot_acceleration(d, u, P, Mode.SLIP_BACKWARD, mu)
    assert ((fwd < 0) == (s > -limit))[clear].all()  # x_f_dot > 0 decelerates
    assert ((bwd > 0) == (s < limit))[clear].all()  # x_f_dot < 0 decelerates
    _, ne_fwd, _ = bf.newton_euler(d, u, P, Mode.SLIP_FORWARD, mu)
    assert (np.sign(fwd) == np.sign(ne_fwd))[clear].all()
    assert (np.abs(analysis.foot_acceleration(d, u, P, Mode.STICK, mu)) == 0).all()
    # Forward slip ends (x_f_dot -> 0+) only where x_f_ddot <= 0: the foot then sticks or reverses.
    ends = fwd <= 0
    assert ends.sum() > 100
    assert (analysis.mode_at_rest(d[ends], u[ends], P, mu) != Mode.SLIP_FORWARD).all()
    both = (analysis.mode_at_rest(d, u, P, mu) == Mode.SLIP_FORWARD) & clear
    assert (fwd[both] > 0).all()  # a heel-strike slip accelerates the foot forward


# =============================================================================================
# 16. One-step recoverability

ONE_STEP_CASES = [  # (delay [s], max_step [m], u_r during the delay [units of u_max], target)
    (0.0, 0.10, 0.0, "rs"),
    (0.10, 0.20, 0.0, "rs"),
    (0.05, 0.15, 1.0, "rs"),
    (0.10, 0.05, -1.0, "rf"),
    (0.05, 0.02, 1.0, "rs"),  # a step too short to matter: only "keep u_max for ever" recovers
]


@pytest.mark.parametrize("case", ONE_STEP_CASES, ids=lambda c: f"delay{c[0]}-step{c[1]}-u{c[2]}-{c[3]}")
@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_one_step_recoverable_matches_brute_force(mode, mu, case):
    """one_step_recoverable equals: keep u_r for ever recovers, or after the delay a step of max_step does."""
    delay, max_step, u_frac, target = case
    u_r = u_frac * P.u_max
    w = model_omega(P, mode)
    d, v = plane_grid(w, 41, s_lim=(-0.6, 0.6))
    zero_steps = bf.simulate(d, v, P, mode, mu, u_r).progress
    d1, v1 = bf.propagate(d, v, P, mode, mu, u_r, delay) if delay > 0 else (d, v)
    one_step = bf.simulate(d1 + max_step, v1, P, mode, mu, _after_control(target)).progress
    brute = zero_steps | one_step
    got = analysis.one_step_recoverable(d, v, P, mode, mu, delay=delay, max_step=max_step, u_r=u_r, target=target)
    need = analysis.step_after_delay(d, v, delay, P, mode, mu, u_r=u_r, target=target)
    m_u = analysis.divergent_margin(d, v, P, mode, mu, u_r)
    band = (np.abs(m_u) < ONE_STEP_BAND) | (np.abs(need - max_step) < ONE_STEP_BAND)
    bad = (got != brute) & ~band
    assert bad.sum() == 0, f"{bad.sum()} mismatches out of {(~band).sum()}"
    assert 100 < brute.sum() < brute.size - 100
    # Each case must exercise the rule: the step, or the step-free alternative, decides some states.
    assert (brute & ~zero_steps).sum() > 10 or (brute & ~one_step).sum() > 10
    assert analysis.one_step_recoverable(
        float(d[5]), float(v[5]), P, mode, mu, delay=delay, max_step=max_step, u_r=u_r, target=target
    ) == bool(got[5])


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_latest_step_time_is_sharp(mode, mu):
    """A step of max_step taken DT_LATE before latest_step_time recovers, DT_LATE after it does not."""
    rng = np.random.default_rng(20)
    w = model_omega(P, mode)
    max_step = 0.3
    d_all, v_all = rng.uniform(-0.5, 0.2, 3000), w * rng.uniform(-0.3, 0.4, 3000)
    for u_r, target in ((0.0, "rs"), (P.u_max, "rs"), (-P.u_max, "rf")):
        t_late = analysis.latest_step_time(d_all, v_all, P, mode, mu, max_step=max_step, u_r=u_r, target=target)
        pick = np.flatnonzero((t_late > 0.02) & (t_late < 1.0))[:20]
        assert pick.size == 20
        d, v, T = d_all[pick], v_all[pick], t_late[pick]
        # Consistency with step_after_delay: at T the required step is exactly max_step.
        need = analysis.step_after_delay(d, v, T, P, mode, mu, u_r=u_r, target=target)
        np.testing.assert_allclose(need, max_step, atol=EXACT)
        times = np.concatenate([T - DT_LATE, T + DT_LATE])
        d1, v1 = bf.propagate(np.tile(d, 2), np.tile(v, 2), P, mode, mu, u_r, times)
        ok = bf.simulate(d1 + max_step, v1, P, mode, mu, _after_control(target)).progress
        assert ok[:20].all(), f"u_r={u_r}: {(~ok[:20]).sum()} early steps failed"
        assert not ok[20:].any(), f"u_r={u_r}: {ok[20:].sum()} late steps recovered"
    # Not falling: never too late; a step that was never long enough: -inf.
    assert analysis.latest_step_time(0.5, 1.0, P, mode, mu, max_step=0.1) == math.inf
    assert analysis.latest_step_time(-1.0, 0.0, P, mode, mu, max_step=0.0, u_r=P.u_max) == -math.inf


# =============================================================================================
# 17. Scalar, array and blocked paths; bad input


def _small_chunks(x):
    """Pieces no larger than the block size, so that each goes through the general array path."""
    return np.array_split(x, -(-x.size // (analysis._BLOCK // 2)))


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_classify_and_nine_set_paths_agree(mode, mu):
    """classify/nine_set agree between the scalar, small-array and blocked (> block) paths, on-line states included."""
    rng = np.random.default_rng(21)
    w, k = model_omega(P, mode), model_k(P, mode, mu)
    n = 2 * analysis._BLOCK + 1234  # several blocks and a partial last one (the path starts above 16384)
    assert n > 16384
    d = rng.uniform(-0.6, 0.6, n)
    v = w * rng.uniform(-0.6, 0.6, n)
    v[:3000] = -w * (d[:3000] + k)  # on B^rs (up to round-off)
    v[3000:6000] = -w * (d[3000:6000] + k + A_MAX)  # on B^rf
    d[6000:6100] = 1e307  # huge but finite: a block of them sums past the float range
    v[6000:6100] = 0.0
    blocked = analysis.classify(d, v, P, mode, mu)
    pieces = np.concatenate(
        [analysis.classify(dc, vc, P, mode, mu) for dc, vc in zip(_small_chunks(d), _small_chunks(v), strict=True)]
    )
    assert blocked.dtype == np.int8 and blocked.shape == (n,)
    assert (blocked == pieces).all()
    assert (blocked[6000:6100] == STABLE).all()
    n2 = n - n % 200  # a 2-D array through the blocked path keeps its shape
    shaped = analysis.classify(d[:n2].reshape(-1, 200), v[:n2].reshape(-1, 200), P, mode, mu)
    assert (shaped == blocked[:n2].reshape(-1, 200)).all()
    sub = np.r_[0:300, 3000:3300, 6000:6010, 10000:10300, n - 300 : n]
    scalar = np.array([analysis.classify(float(d[i]), float(v[i]), P, mode, mu) for i in sub])
    assert (scalar == blocked[sub]).all()
    assert isinstance(analysis.classify(float(d[0]), float(v[0]), P, mode, mu), Region)
    assert analysis.classify(float(d[0]), float(v[0]), P, mode.label, mu) == blocked[0]
    # Array mu and an int array of modes go through the general path.
    assert (analysis.classify(d[:500], v[:500], P, np.full(500, int(mode)), np.full(500, mu)) == blocked[:500]).all()
    m_rs, m_rf = analysis.margins(d, v, P, mode, mu)
    assert (blocked == np.where(m_rs > 0, 0, np.where(m_rf > 0, 1, 2)))[6100:].all()
    assert (analysis.region_from_margin(m_rs, P) == blocked).all()
    assert all(analysis.region_from_margin(float(m_rs[i]), P) == blocked[i] for i in sub)
    # nine_set
    ns_blocked = analysis.nine_set(d, v, P, mu)
    ns_pieces = np.concatenate(
        [analysis.nine_set(dc, vc, P, mu) for dc, vc in zip(_small_chunks(d), _small_chunks(v), strict=True)]
    )
    assert (ns_blocked == ns_pieces).all()
    ns_scalar = np.array([analysis.nine_set(float(d[i]), float(v[i]), P, mu) for i in sub])
    assert (ns_scalar == ns_blocked[sub]).all()
    assert set(np.unique(ns_blocked[6100:])) == set(range(1, 10))  # whole plane: all nine pairs exist


@pytest.mark.parametrize("bad", (math.nan, math.inf, -math.inf))
def test_nonfinite_input_raises_naming_the_field(bad):
    """NaN/inf in delta, delta_dot or mu raises ValueError naming that field, on every path of classify and nine_set."""
    n_big = 2 * analysis._BLOCK + 7
    for field in ("delta", "delta_dot"):
        pattern = re.compile(rf"^{field} must")
        for size, where in ((None, None), (10, -1), (n_big, 0), (n_big, -1)):
            if size is None:
                d, v = 0.1, 0.2
                if field == "delta":
                    d = bad
                else:
                    v = bad
            else:
                d, v = np.full(size, -0.1), np.full(size, 0.2)
                (d if field == "delta" else v)[where] = bad  # first block, or the partial last one
            for mode in MODES:
                with pytest.raises(ValueError, match=pattern):
                    analysis.classify(d, v, P, mode, 0.15)
            with pytest.raises(ValueError, match=pattern):
                analysis.nine_set(d, v, P, 0.15)
    for size in (None, 10, n_big):
        d = -0.1 if size is None else np.full(size, -0.1)
        for mu in (bad, -0.1):
            with pytest.raises(ValueError, match=r"^mu must"):
                analysis.classify(d, d, P, Mode.STICK, mu)
            with pytest.raises(ValueError, match=r"^mu must"):
                analysis.nine_set(d, d, P, mu)


U_OF_X = P.u_max / 0.3  # x in [-0.3, 0.3] as a CoP offset in [-u_max, u_max]
SCALAR_FUNCS = {  # name: call(d, x, mode, mu), x a delta_dot or (scaled) a u_r
    "divergent_margin": lambda d, x, mode, mu: analysis.divergent_margin(d, x, P, mode, mu),
    "divergent_margin_u": lambda d, x, mode, mu: analysis.divergent_margin(d, 0.3, P, mode, mu, u_r=x * U_OF_X),
    "margins_rf": lambda d, x, mode, mu: analysis.margins(d, x, P, mode, mu)[1],
    "min_recovery_control": lambda d, x, mode, mu: analysis.min_recovery_control(d, x, P, mode, mu),
    "recovery_step": lambda d, x, mode, mu: analysis.recovery_step(d, x, P, mode, mu, target="rf"),
    "friction_cone_margin": lambda d, x, mode, mu: analysis.friction_cone_margin(d, x * U_OF_X, P, mu),
    "mode_at_rest": lambda d, x, mode, mu: analysis.mode_at_rest(d, x * U_OF_X, P, mu),
    "com_acceleration": lambda d, x, mode, mu: analysis.com_acceleration(d, x * U_OF_X, P),
    "foot_acceleration": lambda d, x, mode, mu: analysis.foot_acceleration(d, x * U_OF_X, P, mode, mu),
    "friction_force": lambda d, x, mode, mu: analysis.friction_force(d, x * U_OF_X, P, mode, mu),
}


@pytest.mark.parametrize("name", sorted(SCALAR_FUNCS))
def test_scalar_fast_paths_equal_array_paths_and_validate(name):
    """Each control-loop function gives the same value for floats as for arrays, and rejects bad mu/NaN on both."""
    f = SCALAR_FUNCS[name]
    rng = np.random.default_rng(22)
    d, x = rng.uniform(-0.5, 0.5, 200), rng.uniform(-0.3, 0.3, 200)
    for mode in MODES:
        for mu in MUS:
            arr = np.asarray(f(d, x, mode, mu))
            scal = np.array([f(float(di), float(xi), mode, mu) for di, xi in zip(d, x, strict=True)])
            np.testing.assert_allclose(scal, arr, rtol=1e-14, atol=1e-14)
            # numpy scalars take the general path: same answer again.
            pairs = zip(d[:20], x[:20], strict=True)
            npscal = np.array([f(np.float64(di), np.float64(xi), mode, mu) for di, xi in pairs])
            np.testing.assert_allclose(npscal, arr[:20], rtol=1e-14, atol=1e-14)
        for bad_mu in (-0.1, math.nan, math.inf):
            if name == "com_acceleration":
                continue  # has no mu
            for args in ((0.1, 0.01), (d[:3], x[:3])):
                with pytest.raises(ValueError, match="mu"):
                    f(*args, mode, bad_mu)
        for args in ((math.nan, 0.01), (0.1, math.nan), (np.array([0.1, math.nan]), x[:2])):
            with pytest.raises(ValueError):
                f(*args, mode, 0.15)


# =============================================================================================
# 18. Ordinary values on the lines, and overflow


def test_latest_step_time_on_a_pivot_line_is_a_number_on_every_path():
    """A capture point exactly on the pivot (upright at rest under u_r) gives the same answer for floats and arrays."""
    # m(u_r) = 0: the state creeps to the saddle, the required step never grows, so any longer step recovers.
    for u_r, d in ((0.0, 0.0), (P.u_max, -A_MAX)):
        assert analysis.divergent_margin(d, 0.0, P, Mode.STICK, 0.8, u_r) == 0.0
        scalar = analysis.latest_step_time(d, 0.0, P, Mode.STICK, 0.8, max_step=0.3, u_r=u_r)
        array = analysis.latest_step_time(np.array([d]), np.array([0.0]), P, Mode.STICK, 0.8, max_step=0.3, u_r=u_r)
        assert scalar == math.inf and array.tolist() == [math.inf]


@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_step_after_delay_and_one_step_recoverable_survive_exp_overflow(mode):
    """Once exp(omega delay) overflows: no NaN, no flipped answer, and a tiny margin still grows to a finite step."""
    w, k = model_omega(P, mode), model_k(P, mode, 0.15)
    delay = 800.0 / w  # exp(800) overflows; omega delay is still an ordinary number
    d_on = -k  # at rest on the mode's pivot line with u_r = 0: m = 0 exactly, the step never grows
    assert analysis.divergent_margin(d_on, 0.0, P, mode, 0.15) == 0.0
    d = np.array([d_on, d_on - 0.1, d_on + 0.1])
    need = analysis.step_after_delay(d, np.zeros(3), delay, P, mode, 0.15)
    assert need.tolist() == [0.0, math.inf, -math.inf]
    assert analysis.step_after_delay(d_on, 0.0, delay, P, mode, 0.15) == 0.0
    ok = analysis.one_step_recoverable(d, np.zeros(3), P, mode, 0.15, delay=delay, max_step=0.3)
    assert ok.tolist() == [True, False, True]
    assert analysis.one_step_recoverable(d_on - 0.1, 0.0, P, mode, 0.15, delay=delay, max_step=math.inf)
    # m = -1e-320 (mu = 0) grows by e^800 to 1e-320 e^800 = 2.7e27: the product is finite although exp is not.
    tiny = analysis.step_after_delay(-1e-320, 0.0, delay, P, mode, 0.0)
    assert tiny == pytest.approx(math.exp(math.log(1e-320) + 800.0), rel=1e-9)


def _states_on_and_around_the_lines(mode, mu, rng, n=400):
    """Random states, states at rest on the pivots of u_r = 0 and u_r = u_max (margins exactly 0), and states
    a few ulps from B^rs and B^rf: where a closed test and an open one tell apart."""
    w, k = model_omega(P, mode), model_k(P, mode, mu)
    d, v = [rng.uniform(-0.5, 0.2, n)], [w * rng.uniform(-0.3, 0.6, n)]
    at_rest = np.concatenate([-k + np.arange(-3, 4) * np.spacing(k), -k - A_MAX + np.arange(-3, 4) * np.spacing(A_MAX),
                              [-A_MAX, 0.0]])  # fmt: skip
    d += [at_rest]
    v += [np.zeros(at_rest.size)]
    for line in (0.0, A_MAX):
        base = rng.uniform(-0.5, 0.2, n // 4)
        for ulps in range(-3, 4):
            on = -(base + k + line)  # delta_dot / omega on the line, up to round-off
            d.append(base)
            v.append(w * (on + ulps * np.spacing(on)))
    return np.concatenate(d), np.concatenate(v)


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("mode", MODES, ids=_mode_id)
def test_analysis_functions_agree_bit_for_bit_on_the_lines(mode, mu):
    """classify, one_step_recoverable, step_after_delay, recovery_step, latest_step_time, time_to_safety and
    bang_bang_control give one answer for every state, lines included: a point on a line is on the less safe side."""
    rng = np.random.default_rng(30)
    d, v = _states_on_and_around_the_lines(mode, mu, rng)
    region = analysis.classify(d, v, P, mode, mu)
    m_rs, m_rf = analysis.margins(d, v, P, mode, mu)
    # The lines themselves are in the sample (B^rf to the last bit where d + k can land on -a: sticking).
    assert (m_rs == 0.0).any()
    assert (m_rf == 0.0).any() or mode is not Mode.STICK
    assert (np.abs(m_rf) <= np.spacing(A_MAX)).any()
    stable, fall_prone = region == STABLE, region == FALL_PRONE
    # No step allowed and no delay: one_step_recoverable is classify's stable set (u_r = 0 then the step lands on
    # B^rs) or its not-fall-prone set (u_max, B^rf).
    none = {"delay": 0.0, "max_step": 0.0}
    assert (analysis.one_step_recoverable(d, v, P, mode, mu, **none) == stable).all()
    ok_rf = analysis.one_step_recoverable(d, v, P, mode, mu, **none, u_r=P.u_max, target="rf")
    assert (ok_rf == ~fall_prone).all()
    # The ankle alone: bang-bang switches on exactly off the stable set; u_r = 0 reaches C_s exactly on it, u_max
    # exactly off the fall-prone set (the paper's domain delta <= 0).
    assert (analysis.bang_bang_control(m_rs, np.zeros(d.size, bool), P, 0.0)[1] == ~stable).all()
    if mode in PAPER_MODES:
        left = d < 0.0  # at delta = 0 a state is in C_s already (the equilibrium too: docs/model.md §3.2)
        assert ((analysis.time_to_safety(d, v, P, mode, mu) < math.inf) == stable)[left].all()
        assert ((analysis.time_to_safety(d, v, P, mode, mu, u_r=P.u_max) < math.inf) == ~fall_prone)[left].all()
    for u_r, target, margin in ((0.0, "rs", 0.0), (P.u_max, "rs", 0.01), (P.u_max, "rf", 0.0), (-P.u_max, "rf", 0.02)):
        kw = {"u_r": u_r, "target": target, "margin": margin}
        m_u = analysis.divergent_margin(d, v, P, mode, mu, u_r)
        step_now = analysis.step_after_delay(d, v, 0.0, P, mode, mu, **kw)
        if u_r == 0.0:
            assert (step_now == analysis.recovery_step(d, v, P, mode, mu, margin=margin, target=target)).all()
        # max_step exactly the step needed now (a landing on the line), and the limits either side of it.
        for max_step in (step_now, np.nextafter(step_now, np.inf), np.nextafter(step_now, -np.inf), 0.2):
            max_step = np.maximum(max_step, 0.0)
            late = analysis.latest_step_time(d, v, P, mode, mu, max_step=max_step, **kw)
            just_before = np.where(late > 0, np.nextafter(late, -np.inf), 0.0)
            for delay in (0.0, 0.05, 1e3, np.where(np.isfinite(late), np.maximum(late, 0.0), 0.0), just_before):
                ok = analysis.one_step_recoverable(d, v, P, mode, mu, delay=delay, max_step=max_step, **kw)
                need = analysis.step_after_delay(d, v, delay, P, mode, mu, **kw)
                assert (ok == ((m_u > 0) | (need < max_step))).all()
                assert (ok == (delay < late)).all()
        # A step of exactly the length needed lands on the line: not recovered.
        exact = analysis.one_step_recoverable(d, v, P, mode, mu, delay=0.0, max_step=np.maximum(step_now, 0.0), **kw)
        assert not exact[(m_u <= 0) & (step_now >= 0)].any()


@pytest.mark.parametrize("scale", [1e-300, 1e-160, 1e-17, 1.0, 1e100, 1e200])
@pytest.mark.parametrize("mode", PAPER_MODES, ids=_mode_id)
def test_time_to_safety_agrees_with_classify_at_every_scale(mode, scale):
    """For delta < 0, time_to_safety is finite iff the state recovers (u_r = 0: stable, u_max: not fall-prone), from
    states 1e-300 m behind the foot (upright at rest, up to round-off) to 1e200 m: no under- or overflow."""
    rng = np.random.default_rng(31)
    d = -np.abs(rng.standard_normal(4000)) * scale
    v = 3.0 * rng.standard_normal(4000) * scale
    region = analysis.classify(d, v, P, mode, 0.04)
    for u_r, recovers in ((0.0, region == STABLE), (P.u_max, region != FALL_PRONE)):
        t = analysis.time_to_safety(d, v, P, mode, 0.04, u_r=u_r)
        assert ((t < math.inf) == recovers).all()
        assert (t >= 0.0).all()
    if mode is Mode.STICK:  # c = 0: the time is the same for the state scaled to unit size
        t = analysis.time_to_safety(d, v, P, mode, 0.04)
        np.testing.assert_allclose(t, analysis.time_to_safety(d / scale, v / scale, P, mode, 0.04), rtol=1e-12)
