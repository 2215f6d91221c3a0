"""When does the slip-mode verdict hold? The slip-mode regions assume the slip persists; the foot's
velocity is not part of (delta, delta_dot), and most slips end (docs/model.md §1, caveat; erratum 14).

Given a state (delta, delta_dot) with the foot sliding at x_f_dot, `slip_verdict` says when the
slide stops under a constant ankle input (closed form), what the true hybrid outcome is (the exact
hybrid engine, foot velocity as state, no steps), and whether the slip-mode label was right.
`min_foot_speed` finds the slowest slide for which it is.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from drake_slip import analysis
from drake_slip.hybrid import PROGRESS
from drake_slip.labels import Mode, Region
from drake_slip.params import Terrain, WalkerParams
from drake_slip.validation import require_finite, require_nonnegative, require_positive

HORIZON = 6.0  # [s] of hybrid simulation before the outcome is read off the divergent margin
REACH = 3.0  # [m] |delta| at which the outcome is certain (no steps are taken)
SPEED_LIMIT = 1e6  # [m/s] for |x_f_dot|, |delta_dot|: x_c_dot = delta_dot + x_f_dot keeps delta_dot to 1e-10 m/s


class SlipVerdict(NamedTuple):
    slip_region: Region  # analysis.classify in the slip mode: assumes the slip persists
    hybrid_region: Region  # the hybrid model's answer: stable with u_r = 0, recoverable with u_max, else fall_prone
    holds: bool  # slip_region == hybrid_region
    slip_end_time: float  # [s] when the foot stops with u_r = 0 (inf if it never does), from the closed form
    mode: Mode  # the slip mode the state is in


def _speed(name: str, value) -> float:
    """A speed [m/s] the hybrid simulation can hold in floating point: finite, |value| <= SPEED_LIMIT."""
    v = require_finite(name, value)
    if not abs(v) <= SPEED_LIMIT:
        raise ValueError(f"{name} must be within +-{SPEED_LIMIT:g} m/s (a state the simulation can hold), got {v}")
    return v


def _mode_of(x_f_dot: float) -> Mode:
    if x_f_dot > 0:
        return Mode.SLIP_FORWARD
    if x_f_dot < 0:
        return Mode.SLIP_BACKWARD
    raise ValueError("x_f_dot must be nonzero [m/s]: a foot at rest is not slipping")


def slip_end_time(delta, delta_dot, x_f_dot, p: WalkerParams, mu, u_r=0.0, horizon=HORIZON, mode=None) -> float:
    """First time [s] the sliding foot's velocity reaches 0 under constant u_r (inf within `horizon`).

    `mode` (a slip mode) may be given for a slide that is just starting, at x_f_dot = 0.

    x_f_dot(t) = x_f_dot0 + (omega_n^2/omega_s - omega_s)(A sinh + B (cosh - 1)) - omega_n^2 k t
    (analysis.state_trajectory), a sum of exponentials and a ramp: at most two zeros, found by
    scanning at a fraction of 1/omega_s and bisecting.
    """
    delta, delta_dot = require_finite("delta", delta), _speed("delta_dot", delta_dot)
    x_f_dot, mu = _speed("x_f_dot", x_f_dot), require_nonnegative("mu", mu)
    mode = _mode_of(x_f_dot) if mode is None else Mode.parse(mode)
    if mode is Mode.STICK:
        raise ValueError("mode must be a slip mode: a sticking foot has no slip to end")
    sign = 1.0 if mode is Mode.SLIP_FORWARD else -1.0

    def speed(t: float) -> float:
        _, _, _, v = analysis.state_trajectory(0.0, delta_dot + x_f_dot, -delta, x_f_dot, t, p, mode, mu, u_r)
        return sign * float(v)

    dt = 0.05 / p.omega_s
    t0 = 0.0
    while t0 < horizon:
        t1 = min(t0 + dt, horizon)
        if speed(t1) <= 0.0:
            for _ in range(60):
                mid = 0.5 * (t0 + t1)
                if speed(mid) <= 0.0:
                    t1 = mid
                else:
                    t0 = mid
            return t1
        t0 = t1
    return math.inf


def _hybrid_progress(delta, delta_dot, x_f_dot, p: WalkerParams, mu: float, u_r: float) -> bool:
    """True if, with constant u_r and no steps, the CoM ends up moving forward past the foot."""
    from drake_slip.exact import run_exact
    from drake_slip.scenarios import ScenarioConfig

    config = ScenarioConfig(
        name="slip-verdict",
        description="a free slide under a constant ankle input",
        params=p,
        terrain=Terrain(mu=mu),
        gait=None,
        constant_ankle=u_r,
        initial_state=(0.0, delta_dot + x_f_dot, -delta, x_f_dot),
        duration=HORIZON,
        max_reach=REACH,
    )
    result = run_exact(config)
    if result.termination.startswith(PROGRESS):  # the CoM left the reach ahead of the foot, moving forward
        return True
    if result.outcome == "fell":  # it left the reach behind the foot
        return False
    # Not decided within the horizon: the margin of the final mode decides (m(t) = m(0) e^{wt}).
    x_c, x_c_dot, x_f, x_f_dot = result.logs["state"][1][:, -1]
    mode = Mode(int(result.logs["contact_mode"][1][0, -1]))
    return analysis.divergent_margin(x_c - x_f, x_c_dot - x_f_dot, p, mode, mu, u_r) > 0.0


def slip_verdict(delta, delta_dot, x_f_dot, p: WalkerParams, mu) -> SlipVerdict:
    """The slip-mode label of (delta [m], delta_dot [m/s]) against the hybrid model's outcome for a
    foot sliding at x_f_dot [m/s] on ground of friction mu: stable if it progresses with u_r = 0,
    recoverable if only with u_max, fall_prone otherwise (docs/model.md §3.2, with the slip allowed to end)."""
    if not isinstance(p, WalkerParams):
        raise ValueError(f"p must be a WalkerParams, got {type(p).__name__}")
    delta, delta_dot = require_finite("delta", delta), _speed("delta_dot", delta_dot)
    mode = _mode_of(_speed("x_f_dot", x_f_dot))
    mu = require_nonnegative("mu", mu)
    slip_region = analysis.classify(float(delta), float(delta_dot), p, mode, mu)
    if _hybrid_progress(delta, delta_dot, x_f_dot, p, mu, 0.0):
        hybrid = Region.STABLE
    elif p.u_max > 0 and _hybrid_progress(delta, delta_dot, x_f_dot, p, mu, p.u_max):
        hybrid = Region.RECOVERABLE
    else:
        hybrid = Region.FALL_PRONE
    end = slip_end_time(delta, delta_dot, x_f_dot, p, mu)
    return SlipVerdict(slip_region, hybrid, slip_region is hybrid, end, mode)


def min_foot_speed(delta, delta_dot, p: WalkerParams, mu, *, direction=1.0, v_max=5.0, tol=1e-4) -> float:
    """Slowest foot speed [m/s] (sliding in `direction`) for which the slip-mode verdict holds; inf
    if not even v_max does. Bisection on slip_verdict(...).holds, which is monotone in the speed
    for the states of docs/model.md §1's table (a faster slide lasts longer)."""
    v_max, tol = require_positive("v_max", v_max), require_positive("tol", tol)
    if v_max > SPEED_LIMIT:
        raise ValueError(f"v_max must be <= {SPEED_LIMIT:g} m/s (see slip_verdict), got {v_max}")
    sign = 1.0 if require_finite("direction", direction) > 0 else -1.0
    if not slip_verdict(delta, delta_dot, sign * v_max, p, mu).holds:
        return math.inf
    lo, hi = 0.0, v_max
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if mid > 0 and slip_verdict(delta, delta_dot, sign * mid, p, mu).holds:
            hi = mid
        else:
            lo = mid
    return hi


def verdict_grid(p: WalkerParams, mu, foot_speed, *, xlim=(-0.35, 0.05), ylim=(-0.3, 1.2), n=25):
    """(delta [m], delta_dot [m/s], slip_region, hybrid_region) on an n x n grid, for a foot sliding
    forward at foot_speed [m/s]: the map of where the slip-mode verdict holds."""
    import numpy as np

    n = int(require_positive("n", n))
    speed = _speed("foot_speed", require_positive("foot_speed", foot_speed))
    d, v = np.meshgrid(np.linspace(*xlim, n), np.linspace(*ylim, n))
    slip = np.empty(d.shape, dtype=np.int8)
    hybrid = np.empty(d.shape, dtype=np.int8)
    for index in np.ndindex(d.shape):
        verdict = slip_verdict(float(d[index]), float(v[index]), speed, p, mu)
        slip[index], hybrid[index] = verdict.slip_region, verdict.hybrid_region
    return d, v, slip, hybrid


__all__ = ["SlipVerdict", "min_foot_speed", "slip_end_time", "slip_verdict", "verdict_grid"]
