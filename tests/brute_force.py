"""Independent brute force for the two-mass LIPM: Newton-Euler right-hand side and a vectorized RK4.

Nothing here imports drake_slip.analysis. The right-hand side is the force balance of docs/model.md
§1, eliminated by hand below; the integrator is a fixed-step classical RK4 over all states
at once, with per-trajectory event bookkeeping (C_s entry, forward progress, falling back).

Step size. All contact modes are affine, delta_ddot = lam (delta + c) with lam > 0. RK4 applied to
a linear (or affine) system is the matrix polynomial P(hA) of the system matrix A, so it keeps the
eigenvectors of A, the saddle and hence the stable manifold invariant *exactly* (up to round-off):
the divergent coordinate is multiplied by P(omega dt) > 0 every step. The sign of the margin, and
with it every long-run outcome, is therefore independent of the step size; dt only sets how
accurately the times and intermediate states are resolved. We take omega dt = H = 0.02, for which
the RK4 per-step relative error is about H^5/120 = 3e-11, and the event times are linearly
interpolated within a step.
"""

from __future__ import annotations

import numpy as np

from drake_slip.labels import Mode

H = 0.02  # omega * dt of the grid integrator [-] (see the module docstring)
T_MAX_H = 25.0  # horizon in units of 1/omega: a margin of 1e-10 m grows past 2 m within it (e^25 = 7e10)
ESCAPE = 2.0  # |delta| [m] at which an outcome is final (docs/model.md §6 uses +2 m); >> every pivot |c|


def newton_euler(delta, u_r, p, mode: Mode, mu):
    """(x_c_ddot [m/s^2], x_f_ddot [m/s^2], F_x [N]) from the force balance of docs/model.md §1.

    m1:  m1 x_c_ddot = F_leg_x,  0 = F_leg_z - m1 g
    leg: z_c F_leg_x = delta F_leg_z - tau                    (massless, moments about the ankle)
    foot: m2 x_f_ddot = F_x - F_leg_x,  0 = F_z - m2 g - F_leg_z,  (u - x_f) F_z - tau = 0
    contact: stick x_f_ddot = 0; forward slip F_x = -mu F_z; backward slip F_x = +mu F_z.
    """
    delta = np.asarray(delta, dtype=float)
    u_r = np.asarray(u_r, dtype=float)
    f_leg_z = p.m1 * p.g
    f_z = f_leg_z + p.m2 * p.g
    tau = -u_r * f_z  # u - x_f = -u_r
    f_leg_x = (delta * f_leg_z - tau) / p.z_c
    xc_dd = f_leg_x / p.m1
    if mode is Mode.STICK:
        xf_dd = np.zeros(np.broadcast(delta, u_r).shape)
        f_x = f_leg_x + p.m2 * xf_dd
    else:
        sign = -1.0 if mode is Mode.SLIP_FORWARD else 1.0
        f_x = sign * np.asarray(mu, dtype=float) * f_z + 0.0 * f_leg_x
        xf_dd = (f_x - f_leg_x) / p.m2
    return xc_dd, xf_dd, f_x


def delta_ddot(delta, u_r, p, mode: Mode, mu):
    """delta_ddot = x_c_ddot - x_f_ddot [m/s^2] from `newton_euler`."""
    xc_dd, xf_dd, _ = newton_euler(delta, u_r, p, mode, mu)
    return xc_dd - xf_dd


def stiffness_omega(p, mode: Mode, mu) -> float:
    """sqrt(d delta_ddot / d delta) [1/s], read off the right-hand side (used only to pick dt)."""
    lam = float(delta_ddot(1.0, 0.0, p, mode, mu) - delta_ddot(0.0, 0.0, p, mode, mu))
    return float(np.sqrt(lam))


def _rk4_step(d, v, u, dt, p, mode, mu):
    a1 = delta_ddot(d, u, p, mode, mu)
    d2, v2 = d + 0.5 * dt * v, v + 0.5 * dt * a1
    a2 = delta_ddot(d2, u, p, mode, mu)
    d3, v3 = d + 0.5 * dt * v2, v + 0.5 * dt * a2
    a3 = delta_ddot(d3, u, p, mode, mu)
    d4, v4 = d + dt * v3, v + dt * a3
    a4 = delta_ddot(d4, u, p, mode, mu)
    return d + dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4), v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)


def propagate(delta0, delta_dot0, p, mode: Mode, mu, u_r, duration, n_steps=2000):
    """State (delta, delta_dot) after `duration` [s] (per state) of constant u_r; RK4, n_steps steps."""
    d, v, u, dur = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (delta0, delta_dot0, u_r, duration)))
    d, v = d.copy(), v.copy()
    dt = dur / n_steps
    for _ in range(n_steps):
        d, v = _rk4_step(d, v, u, dt, p, mode, mu)
    return d, v


class Outcome:
    """Per-trajectory result of `simulate`."""

    def __init__(self, n):
        self.progress = np.zeros(n, dtype=bool)  # delta crossed +ESCAPE moving forward
        self.fell = np.zeros(n, dtype=bool)  # delta crossed -ESCAPE moving backward
        self.reached_cs = np.zeros(n, dtype=bool)  # entered C_s = {delta = 0, delta_dot >= 0}
        self.t_cs = np.full(n, np.inf)  # first entry time into C_s [s] (interpolated)
        self.max_delta = np.full(n, -np.inf)  # largest delta seen [m]

    @property
    def undecided(self):
        return ~(self.progress | self.fell)


def simulate(delta0, delta_dot0, p, mode: Mode, mu, control, *, t_max=None, h=H, escape=ESCAPE):
    """Integrate many trajectories at once until each escapes to |delta| > escape or t_max passes.

    control: a constant u_r (scalar or one per trajectory) or a callable control(t, delta,
    delta_dot, idx) -> u_r for the still-running trajectories idx (zero-order hold over a step).
    C_s entry is counted when delta goes from < 0 to >= 0 (then delta_dot >= 0 necessarily), or
    at t = 0 for a state already in C_s.
    """
    d = np.array(delta0, dtype=float).reshape(-1)
    v = np.array(delta_dot0, dtype=float).reshape(-1)
    n = d.size
    w = stiffness_omega(p, mode, mu)
    dt = h / w
    t_max = T_MAX_H / w if t_max is None else t_max
    if callable(control):
        ctrl = control
    else:
        u_all = np.broadcast_to(np.asarray(control, dtype=float), (n,)).copy()

        def ctrl(t, dd, vv, idx):
            return u_all[idx]

    out = Outcome(n)
    start = (d == 0.0) & (v >= 0.0)
    out.reached_cs[start] = True
    out.t_cs[start] = 0.0
    out.max_delta[:] = d
    idx = np.arange(n)
    t = 0.0
    while idx.size and t < t_max:
        u = ctrl(t, d, v, idx)
        d_new, v_new = _rk4_step(d, v, u, dt, p, mode, mu)
        cross = (d < 0.0) & (d_new >= 0.0) & ~out.reached_cs[idx]
        if cross.any():
            j = idx[cross]
            out.reached_cs[j] = True
            out.t_cs[j] = t + dt * (-d[cross]) / (d_new[cross] - d[cross])
        d, v = d_new, v_new
        t += dt
        out.max_delta[idx] = np.maximum(out.max_delta[idx], d)
        prog = (d > escape) & (v > 0.0)
        fell = (d < -escape) & (v < 0.0)
        done = prog | fell
        if done.any():
            out.progress[idx[prog]] = True
            out.fell[idx[fell]] = True
            keep = ~done
            idx, d, v = idx[keep], d[keep], v[keep]
    return out


def min_step_bisect(delta, delta_dot, p, mode: Mode, mu, u_after, lo, hi, iters):
    """Smallest backward step x_st (delta -> delta + x_st) after which constant u_after makes forward
    progress, by bisection on the brute-force outcome (vectorized over states)."""
    delta = np.asarray(delta, dtype=float)
    v = np.asarray(delta_dot, dtype=float)
    lo = np.full(delta.shape, float(lo))
    hi = np.full(delta.shape, float(hi))
    assert simulate(delta + hi, v, p, mode, mu, u_after).progress.all(), "upper bracket must recover"
    assert not simulate(delta + lo, v, p, mode, mu, u_after).progress.any(), "lower bracket must fail"
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        ok = simulate(delta + mid, v, p, mode, mu, u_after).progress
        hi = np.where(ok, mid, hi)
        lo = np.where(ok, lo, mid)
    return 0.5 * (lo + hi), hi - lo


def affine_coefficients(p, mode: Mode, mu, u_r):
    """(alpha [1/s^2], beta [m/s^2]) with delta_ddot = alpha delta + beta, read off `delta_ddot`.

    The right-hand side is affine in delta (checked at a third point), so two evaluations give it
    exactly; this makes the scalar right-hand side for scipy's solve_ivp cheap.
    """
    beta = float(delta_ddot(0.0, u_r, p, mode, mu))
    alpha = float(delta_ddot(1.0, u_r, p, mode, mu)) - beta
    third = float(delta_ddot(-0.7, u_r, p, mode, mu))
    assert abs(third - (-0.7 * alpha + beta)) <= 1e-12 * (abs(alpha) + abs(beta)), "RHS must be affine"
    return alpha, beta
