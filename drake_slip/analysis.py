"""Closed-form analysis of the two-mass LIPM under foot slip (paper sections II-IV).

Pure numpy, no Drake. Every formula is the corrected one of docs/model.md; equation numbers are the
paper's. Every function broadcasts over numpy arrays of states, friction coefficients and times;
given only scalars it returns Python scalars (or a Region / Mode), and takes a fast path fit for a
1 kHz control loop.

Notation [units]: delta = x_c - x_f [m], delta_dot [m/s], u_r = x_f - u the CoP offset behind the
foot point [m], a = r1 u_max [m], b = mu z_c [m]. In every mode

    delta_ddot = omega^2 (delta + k + r1 u_r),

with (omega, k) = (omega_n, 0) sticking, (omega_s, +mu z_c) slipping forward and
(omega_s, -mu z_c) slipping backward (eqs. 2 and 3, docs/model.md §1). Everything about recoverability
follows from the divergent margin m = delta + delta_dot/omega + k + r1 u_r [m], which obeys
m(t) = m(0) exp(omega t) exactly (docs/model.md §2).

The slip-mode results assume the slip persists; the contact logic at the end of this module says
when it does not (docs/model.md §1, caveat). A CoP offset u_r must be one the ankle can produce,
|u_r| <= u_max: ValueError otherwise (the plant saturates its input instead, hybrid.saturate).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from drake_slip.labels import Mode, Region
from drake_slip.params import WalkerParams
from drake_slip.validation import (
    real_array,
    require_finite,
    require_finite_array,
    require_nonnegative,
    require_nonnegative_array,
)

__all__ = [
    "Mode",
    "Region",
    "omega",
    "pivot_offset",
    "divergent_margin",
    "margins",
    "classify",
    "region_from_margin",
    "nine_set",
    "NINE_SET_PAIRS",
    "s8_exists",
    "boundary_lines",
    "intersection_points",
    "sigma",
    "trajectory",
    "state_trajectory",
    "time_to_safety",
    "TrackingControl",
    "tracking_control",
    "min_recovery_control",
    "bang_bang_control",
    "recovery_step",
    "step_after_delay",
    "one_step_recoverable",
    "latest_step_time",
    "friction_cone_margin",
    "mode_at_rest",
    "com_acceleration",
    "foot_acceleration",
    "friction_force",
]

# ---------------------------------------------------------------------------------------------
# Argument handling


def _is_scalar(x) -> bool:
    return isinstance(x, (float, int, np.floating, np.integer)) and not isinstance(x, bool)


def _params(p) -> WalkerParams:
    if not isinstance(p, WalkerParams):
        raise ValueError(f"p must be a WalkerParams, got {type(p).__name__}")
    return p


def _mode(mode):
    """A Mode, or an int array of Mode values."""
    if isinstance(mode, (Mode, str, int)) and not isinstance(mode, bool):
        return Mode.parse(mode)
    arr = np.asarray(mode)
    if arr.ndim == 0:
        return Mode.parse(arr.item())
    if arr.dtype.kind not in "iu" or not np.isin(arr, (0, 1, 2)).all():
        raise ValueError("mode must be a Mode or an integer array of Mode values 0, 1, 2")
    return arr


def _broadcast(**arrays) -> None:
    """ValueError naming the arguments unless their shapes broadcast together (numpy's own message
    names none of them)."""
    shapes = {}
    for name, a in arrays.items():
        shape = getattr(a, "shape", None)  # np.shape would make an array of every Python scalar
        shapes[name] = shape if shape is not None else (() if isinstance(a, (float, int)) else np.shape(a))
    if len(set(shapes.values()) - {()}) <= 1:  # the usual case, without numpy's slower general check
        return
    try:
        np.broadcast_shapes(*shapes.values())
    except ValueError:
        listed = ", ".join(f"{name} {shape}" for name, shape in shapes.items() if shape != ())
        raise ValueError(f"array arguments must have one shape (or broadcast together), got shapes {listed}") from None


def _mu(mu):
    return require_nonnegative("mu", mu) if _is_scalar(mu) else require_nonnegative_array("mu", mu)


def _real(name, x):
    return require_finite(name, x) if _is_scalar(x) else require_finite_array(name, x)


def _nonnegative(name, x):
    if _is_scalar(x):
        return require_nonnegative(name, x)
    return require_nonnegative_array(name, x)


def _cop(p: WalkerParams, u_r):
    """u_r [m] checked: finite and within [-u_max, u_max]. The closed forms hold for an ankle that can
    produce u_r; the plant saturates its input instead (hybrid.saturate)."""
    u = _real("u_r", u_r)
    if _is_scalar(u):
        if -p.u_max <= u <= p.u_max:
            return u
        bad = u
    else:
        outside = np.abs(u) > p.u_max
        if not outside.any():
            return u
        bad = u[outside].flat[0]
    raise ValueError(
        f"u_r must be within [-u_max, u_max] = [{-p.u_max}, {p.u_max}] m (the CoP stays under the foot), got {bad}"
    )


def _step_limit(max_step):
    """max_step [m]: >= 0, and +inf means unlimited."""
    if _is_scalar(max_step) and max_step == math.inf:
        return math.inf
    return _nonnegative("max_step", max_step)


def _scalars(*xs) -> bool:
    """True for plain finite floats: the control loop's hot path skips numpy for them."""
    for x in xs:
        if type(x) is not float:
            return False
    return math.isfinite(sum(xs))  # an overflowing sum only sends finite input the slow way


def _omega_k(p: WalkerParams, mode, mu):
    """(omega [1/s], k [m]) of the mode: delta_ddot = omega^2 (delta + k + r1 u_r)."""
    _cone(p, mu)  # mu z_c (and the cone) finite
    if isinstance(mode, Mode):
        if mode is Mode.STICK:
            return p.omega_n, 0.0 * mu
        sign = 1.0 if mode is Mode.SLIP_FORWARD else -1.0
        return p.omega_s, sign * mu * p.z_c
    w = np.where(mode == Mode.STICK, p.omega_n, p.omega_s)
    sign = np.select([mode == Mode.SLIP_FORWARD, mode == Mode.SLIP_BACKWARD], [1.0, -1.0], 0.0)
    return w, sign * np.asarray(mu) * p.z_c


def _cone(p: WalkerParams, mu):
    """r1 mu z_c [m], the friction cone's half-width in delta + r1 u_r; ValueError for a mu so large that
    it overflows (one rule for every function that takes mu)."""
    limit = p.r1 * mu * p.z_c
    if not (math.isfinite(limit) if _is_scalar(limit) else np.isfinite(limit).all()):
        top = np.finfo(float).max / (p.r1 * p.z_c)
        raise ValueError(f"mu must be < {top:.4g} for these parameters (r1 mu z_c must be finite), got {np.max(mu)}")
    return limit


def _finite(what: str, cause: str, *values):
    """ValueError unless every value is finite: `what` of finite input has left the float range."""
    for x in values:
        if not np.isfinite(x).all():
            raise ValueError(f"{what} overflows floating point: {cause}")


def _target_offset(p: WalkerParams, target: str) -> float:
    """How far the target line lies below B^rs in margin units [m]: 0 for 'rs', a for 'rf'."""
    if target == "rs":
        return 0.0
    if target == "rf":
        return p.r1 * p.u_max
    raise ValueError(f"target must be 'rs' (stable with u_r = 0) or 'rf' (u_max after), got {target!r}")


# ---------------------------------------------------------------------------------------------
# Per-mode constants and the divergent margin


def omega(p: WalkerParams, mode) -> float | np.ndarray:
    """Natural frequency of the mode [1/s]: omega_n sticking, omega_s slipping (eqs. 2, 3)."""
    w, _ = _omega_k(_params(p), _mode(mode), 0.0)
    return w


def pivot_offset(p: WalkerParams, mode, mu, u_r=0.0):
    """c = k + r1 u_r [m]: the mode's saddle (effective pivot) sits at delta = -c, delta_dot = 0."""
    p = _params(p)
    mode, mu, u = _mode(mode), _mu(mu), _cop(p, u_r)
    _broadcast(mode=mode, mu=mu, u_r=u)
    _, k = _omega_k(p, mode, mu)
    c = k + p.r1 * u
    _finite("pivot_offset", f"mu z_c + r1 u_r is too large (mu = {np.max(mu)})", c)
    return c


def divergent_margin(delta, delta_dot, p: WalkerParams, mode, mu, u_r=0.0):
    """m = delta + delta_dot/omega + k + r1 u_r [m], the capture point ahead of the pivot.

    m(t) = m(0) exp(omega t) under constant u_r (docs/model.md §2): m > 0 ends moving forward past the
    foot, m < 0 falls back behind it, m = 0 creeps to the saddle.
    """
    if (
        _scalars(delta, delta_dot, mu, u_r)
        and isinstance(mode, Mode)
        and mu >= 0.0
        and type(p) is WalkerParams
        and -p.u_max <= u_r <= p.u_max
    ):
        m = _margin(delta, delta_dot, p, mode, mu, u_r)  # the control loop
        if m - m == 0.0:  # else the general path: a huge mu is refused, a huge state's margin is +-inf
            return m
    p = _params(p)
    mode, mu = _mode(mode), _mu(mu)
    d, v, u = _real("delta", delta), _real("delta_dot", delta_dot), _cop(p, u_r)
    _broadcast(delta=d, delta_dot=v, mode=mode, mu=mu, u_r=u)
    w, k = _omega_k(p, mode, mu)
    return d + v / w + k + p.r1 * u


def _margin(delta: float, delta_dot: float, p: WalkerParams, mode: Mode, mu: float, u_r: float) -> float:
    """divergent_margin on checked floats, for the control loop."""
    if mode is Mode.STICK:
        return delta + delta_dot / p.omega_n + p.r1 * u_r
    k = mu * p.z_c if mode is Mode.SLIP_FORWARD else -mu * p.z_c
    return delta + delta_dot / p.omega_s + k + p.r1 * u_r


def margins(delta, delta_dot, p: WalkerParams, mode, mu):
    """(m_rs, m_rf) [m]: signed distances, in margin units, to B^rs and to B^rf of the mode.

    m_rs = m(u_r = 0) and m_rf = m(u_r = u_max) = m_rs + r1 u_max. Positive means on the safe
    side of that line (Proposition 1: u_max is the best admissible ankle control).
    """
    m_rs = divergent_margin(delta, delta_dot, p, mode, mu)
    return m_rs, m_rs + p.r1 * p.u_max


# ---------------------------------------------------------------------------------------------
# Regions (Definition 1, Proposition 1; docs/model.md §3.2 and §4)

_BLOCK = 1 << 15  # elements per block of the large-array path: keeps temporaries in L2 cache


def region_from_margin(m_rs, p: WalkerParams):
    """The region for a margin m_rs [m] (see `margins`): the one rule every classification uses.

    stable iff m_rs > 0, fall_prone iff m_rs <= -r1 u_max (i.e. m_rf <= 0), recoverable between.
    A Region for a scalar, an int8 array otherwise.
    """
    if type(m_rs) is float and type(p) is WalkerParams:  # the control loop
        a = p.r1 * p.u_max
        if m_rs <= -a:
            return Region.FALL_PRONE
        if m_rs <= 0.0:
            return Region.RECOVERABLE
        if m_rs > 0.0:
            return Region.STABLE
        raise ValueError("m_rs must not be NaN (it would read as stable)")  # NaN compares False
    p = _params(p)
    m_rs = real_array("m_rs", m_rs)
    if np.isnan(m_rs).any():
        raise ValueError("m_rs must not be NaN (it would read as stable)")
    return _region(m_rs, p.r1 * p.u_max)


def _region(m_rs: np.ndarray, a: float):
    """region_from_margin on a checked margin array (+-inf allowed: an overflowed margin keeps its sign)."""
    region = np.less_equal(m_rs, 0.0).astype(np.int8)
    region += np.less_equal(m_rs, -a)
    return Region(int(region)) if region.ndim == 0 else region  # a Region for 0-d input


def classify(delta, delta_dot, p: WalkerParams, mode, mu):
    """Region of each state in the given contact mode: Region values (int8 array, or a Region).

    stable iff m_rs > 0, recoverable iff m_rs <= 0 < m_rf, fall_prone iff m_rf <= 0, with the
    margins of `margins` (`region_from_margin`). For delta <= 0 (sticking and forward slip) this
    is exactly the paper's Definition 1 (reach C_s = {delta = 0, delta_dot >= 0} in finite time
    with u_r = 0 / some |u_r| <= u_max / none); a point on a line goes to the less safe side. For
    delta > 0 it is the forward-progress meaning of docs/model.md §4. The slip modes assume the slip
    persists.

    delta [m], delta_dot [m/s], mu [-] broadcast together; mode is a Mode (or a label) or an int
    array of Mode values.
    """
    if _scalars(delta, delta_dot, mu) and isinstance(mode, Mode) and mu >= 0.0 and type(p) is WalkerParams:
        m = _margin(delta, delta_dot, p, mode, mu, 0.0)
        if m - m == 0.0:  # else the general path, as in divergent_margin
            return region_from_margin(m, p)
    p = _params(p)
    mode = _mode(mode)
    mu = _mu(mu)
    d = real_array("delta", delta)
    v = real_array("delta_dot", delta_dot)
    _broadcast(delta=d, delta_dot=v, mode=mode, mu=mu)
    w, k = _omega_k(p, mode, mu)
    if isinstance(mode, Mode) and np.ndim(mu) == 0 and d.shape == v.shape and d.size > _BLOCK:
        return _classify_blocked(d, v, float(w), float(k), p.r1 * p.u_max)
    d = require_finite_array("delta", d)
    v = require_finite_array("delta_dot", v)
    with np.errstate(over="ignore"):  # a huge finite state overflows to a margin of +-inf: still its sign
        return _region(d + v / w + k, p.r1 * p.u_max)


def _classify_blocked(d: np.ndarray, v: np.ndarray, w: float, k: float, a: float) -> np.ndarray:
    """`classify` block by block with preallocated buffers (no big temporaries), with the same
    floating-point operations as the scalar path: m_rs = (delta + delta_dot/omega) + k."""
    shape = d.shape
    d, v = d.reshape(-1), v.reshape(-1)
    out = np.empty(d.size, dtype=np.int8)
    m = np.empty(_BLOCK)
    lo = np.empty(_BLOCK, dtype=bool)
    hi = np.empty(_BLOCK, dtype=bool)
    for start in range(0, d.size, _BLOCK):
        stop = min(start + _BLOCK, d.size)
        n = stop - start
        mb, lob, hib = m[:n], lo[:n], hi[:n]
        np.divide(v[start:stop], w, out=mb)
        np.add(mb, d[start:stop], out=mb)
        if k != 0.0:
            np.add(mb, k, out=mb)
        # NaN or inf anywhere makes the block's sum non-finite: a cheap check on the hot path,
        # made exact (the sum of huge finite margins may overflow) only when it fires.
        with np.errstate(over="ignore"):
            total = mb.sum()
        if not math.isfinite(total):
            require_finite_array("delta", d[start:stop])
            require_finite_array("delta_dot", v[start:stop])
        np.less_equal(mb, 0.0, out=lob)
        np.less_equal(mb, -a, out=hib)
        np.add(lob.view(np.int8), hib.view(np.int8), out=out[start:stop])
    return out.reshape(shape)


# S-number of each (normal, forward-slip) label pair, docs/model.md §3.4: S1-S5 reach delta_dot -> inf
# right to left, S6 is the parallelogram P1-P3-P4-P2, S7-S9 touch delta_dot = 0 left to right.
NINE_SET_PAIRS = {
    1: (Region.STABLE, Region.STABLE),
    2: (Region.STABLE, Region.RECOVERABLE),
    3: (Region.STABLE, Region.FALL_PRONE),
    4: (Region.RECOVERABLE, Region.FALL_PRONE),
    5: (Region.FALL_PRONE, Region.FALL_PRONE),
    6: (Region.RECOVERABLE, Region.RECOVERABLE),
    7: (Region.FALL_PRONE, Region.RECOVERABLE),
    8: (Region.FALL_PRONE, Region.STABLE),
    9: (Region.RECOVERABLE, Region.STABLE),
}
_NINE_LOOKUP = np.zeros(9, dtype=np.int8)
for _s, (_n, _sl) in NINE_SET_PAIRS.items():
    _NINE_LOOKUP[3 * _n + _sl] = _s


def nine_set(delta, delta_dot, p: WalkerParams, mu):
    """S-number 1..9 of each state: its (normal, forward-slip) label pair (docs/model.md §3.4).

    Defined on the whole plane (every pair exists somewhere); compare with other software by the
    pair (NINE_SET_PAIRS), not by the number.
    """
    n = classify(delta, delta_dot, p, Mode.STICK, mu)
    s = classify(delta, delta_dot, p, Mode.SLIP_FORWARD, mu)
    if isinstance(n, Region):
        return int(_NINE_LOOKUP[3 * n + s])
    return _NINE_LOOKUP[3 * n + s]


def s8_exists(p: WalkerParams, mu):
    """True where S8 = R_n^f and R_sl^s meets the closed upper half-plane: mu z_c > r1 u_max.

    Its highest point is then P4; otherwise the second quadrant holds only eight of the sets.
    """
    p = _params(p)
    result = _mu(mu) * p.z_c > p.r1 * p.u_max
    return bool(result) if np.ndim(result) == 0 else result


# ---------------------------------------------------------------------------------------------
# Boundary lines and their intersections (eqs. 9, 10, 12, 13; docs/model.md §3.1 and §3.3)


def boundary_lines(p: WalkerParams, mu) -> dict:
    """(slope [1/s], intercept [m/s]) of each boundary, as delta_dot = slope delta + intercept.

    Keys: n_rs (10), n_rf (9), sl_rs (13), sl_rf (12), slb_rs, slb_rf (backward slip). Each is the
    stable manifold of its mode's saddle at delta = -c: delta_dot = -omega (delta + c).
    """
    p = _params(p)
    mu = _mu(mu)
    a = p.r1 * p.u_max
    lines = {}
    for name, mode in (("n", Mode.STICK), ("sl", Mode.SLIP_FORWARD), ("slb", Mode.SLIP_BACKWARD)):
        w, k = _omega_k(p, mode, mu)
        lines[f"{name}_rs"] = (-w, -w * k)
        lines[f"{name}_rf"] = (-w, -w * (k + a))
    _finite(
        "boundary_lines",
        f"omega (mu z_c + r1 u_max) is too large (mu = {np.max(mu)})",
        *(x for line in lines.values() for x in line),
    )
    return lines


def intersection_points(p: WalkerParams, mu) -> dict:
    """The points P1..P4 [(m, m/s)] where the normal and forward-slip lines cross (docs/model.md §3.3).

    P1 = B_sl^rf x B_n^rs, P2 = B_sl^rs x B_n^rs, P3 = B_sl^rf x B_n^rf, P4 = B_sl^rs x B_n^rf
    (the pairing of the printed coordinates; the paper's definition list swaps P1 and P4).
    """
    lines = boundary_lines(p, mu)

    def cross(first, second):
        (s1, i1), (s2, i2) = lines[first], lines[second]
        d = (i2 - i1) / (s1 - s2)
        return d, s1 * d + i1

    points = {
        "P1": cross("sl_rf", "n_rs"),
        "P2": cross("sl_rs", "n_rs"),
        "P3": cross("sl_rf", "n_rf"),
        "P4": cross("sl_rs", "n_rf"),
    }
    _finite(
        "intersection_points",
        f"r_omega (mu z_c + r1 u_max) is too large (mu = {np.max(mu)})",
        *(x for point in points.values() for x in point),
    )
    return points


# ---------------------------------------------------------------------------------------------
# Solutions and manifolds (eqs. 4, 7, 8, 11; docs/model.md §2)


def sigma(delta, delta_dot, delta0, delta_dot0, p: WalkerParams, mode, mu, u_r=0.0):
    """sigma of eq. (4) (sticking) or eq. (7) (slipping) [m^2/s^2]; zero on the manifold.

    sigma = (delta^2 - delta0^2) omega^2 + delta_dot0^2 - delta_dot^2
            + 2 omega^2 (delta - delta0)(k + r1 u_r)
    vanishes exactly along every constant-u_r trajectory through (delta0, delta_dot0). It is a
    level-set value, not a distance.
    """
    p = _params(p)
    mode, mu = _mode(mode), _mu(mu)
    w, k = _omega_k(p, mode, mu)
    d, v = _real("delta", delta), _real("delta_dot", delta_dot)
    d0, v0, u = _real("delta0", delta0), _real("delta_dot0", delta_dot0), _cop(p, u_r)
    _broadcast(delta=d, delta_dot=v, delta0=d0, delta_dot0=v0, mode=mode, mu=mu, u_r=u)
    c = k + p.r1 * u
    value = (d * d - d0 * d0) * w**2 + v0 * v0 - v * v + 2.0 * w**2 * (d - d0) * c
    _finite("sigma", "the states are too large (their squares times omega^2 leave the float range)", value)
    return value


def trajectory(delta0, delta_dot0, t, p: WalkerParams, mode, mu, u_r=0.0):
    """(delta(t) [m], delta_dot(t) [m/s]) under constant u_r while the mode persists.

    delta(t) = (delta0 + c) cosh(omega t) + (delta_dot0/omega) sinh(omega t) - c, c = k + r1 u_r
    (the corrected solutions after eqs. 2 and 6: the paper omits r1 u_r0 in the cosh term).
    """
    p = _params(p)
    mode, mu = _mode(mode), _mu(mu)
    w, k = _omega_k(p, mode, mu)
    d0, v0, t, u = _real("delta0", delta0), _real("delta_dot0", delta_dot0), _real("t", t), _cop(p, u_r)
    _broadcast(delta0=d0, delta_dot0=v0, t=t, mode=mode, mu=mu, u_r=u)
    c = k + p.r1 * u
    with np.errstate(over="ignore", invalid="ignore"):
        ch, sh = np.cosh(w * t), np.sinh(w * t)
        delta, delta_dot = (d0 + c) * ch + (v0 / w) * sh - c, (d0 + c) * w * sh + v0 * ch
    _finite("trajectory", _too_long(w, t), delta, delta_dot)
    return delta, delta_dot


def _too_long(w, t) -> str:
    top = np.max(np.abs(t))
    return f"the state grows like exp(omega |t|), omega = {np.max(w):.4g} 1/s: |t| up to {top:.4g} s is too long"


def state_trajectory(x_c, x_c_dot, x_f, x_f_dot, t, p: WalkerParams, mode, mu, u_r=0.0):
    """Full state (x_c, x_c_dot, x_f, x_f_dot) [m, m/s, m, m/s] at time t [s] (docs/model.md §1).

    x_c_ddot = omega_n^2 (delta + r1 u_r) in every mode; the foot keeps its velocity sticking
    (x_f_dot should then be 0) and follows x_f = x_c - delta slipping. Valid while the mode
    persists, i.e. until the next contact event.
    """
    p = _params(p)
    mode, mu = _mode(mode), _mu(mu)
    w, k = _omega_k(p, mode, mu)
    xc0, vc0 = _real("x_c", x_c), _real("x_c_dot", x_c_dot)
    xf0, vf0 = _real("x_f", x_f), _real("x_f_dot", x_f_dot)
    t, u = _real("t", t), _cop(p, u_r)
    _broadcast(x_c=xc0, x_c_dot=vc0, x_f=xf0, x_f_dot=vf0, t=t, mode=mode, mu=mu, u_r=u)
    c = k + p.r1 * u
    A, B = xc0 - xf0 + c, (vc0 - vf0) / w
    with np.errstate(over="ignore", invalid="ignore"):
        ch, sh = np.cosh(w * t), np.sinh(w * t)
        delta, delta_dot = A * ch + B * sh - c, A * w * sh + B * w * ch
        wn2 = p.omega_n**2
        # Integrals of delta(s) + r1 u_r from 0 to t, once and twice.
        int1 = (A * sh + B * (ch - 1.0)) / w + (p.r1 * u - c) * t
        int2 = (A * (ch - 1.0) + B * (sh - w * t)) / w**2 + (p.r1 * u - c) * t * t / 2.0
        xc = xc0 + vc0 * t + wn2 * int2
        vc = vc0 + wn2 * int1
        x_f, x_f_dot = xc - delta, vc - delta_dot
    _finite("state_trajectory", _too_long(w, t) + " (or the state too large)", xc, vc, x_f, x_f_dot)
    return xc, vc, x_f, x_f_dot


def time_to_safety(delta, delta_dot, p: WalkerParams, mode, mu, u_r=0.0):
    """First time [s] at which the state enters C_s = {delta = 0, delta_dot >= 0} under constant u_r.

    0 if it is already there, inf if it never gets there (including a state on a separatrix,
    which only creeps to the saddle). Meaningful in the paper's domain delta <= 0. With
    y = exp(omega t), delta(t) = 0 is the quadratic m y^2 - 2 c y + n = 0, where m and n are the
    divergent and convergent components (m = divergent_margin, n = delta + c - delta_dot/omega).
    At a root delta_dot = omega (m y - c), so only the root m y = c + sqrt(c^2 - m n) rises
    through 0; for delta < 0 and c >= 0 (u_r >= 0 sticking or slipping forward) it lies ahead iff
    m > 0, i.e. iff `classify` says stable (u_r = 0) or not fall-prone (u_r = u_max).
    """
    p = _params(p)
    mode, mu = _mode(mode), _mu(mu)
    w, k = _omega_k(p, mode, mu)
    d, v, u = _real("delta", delta), _real("delta_dot", delta_dot), _cop(p, u_r)
    _broadcast(delta=d, delta_dot=v, mode=mode, mu=mu, u_r=u)
    d, v, k, u, w = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (d, v, k, p.r1 * u, w)))
    # Scaled by a power of two (exact, unless a term becomes subnormal): the quadratic neither over- nor
    # underflows, at 1e-300 m or 1e300 m, and m has the sign divergent_margin's (and classify's) operations give it.
    with np.errstate(over="ignore"):
        v_w = v / w
    _finite("time_to_safety", "delta_dot / omega is too large", v_w)
    with np.errstate(divide="ignore"):
        _, e = np.frexp(np.maximum.reduce([np.abs(d), np.abs(v_w), np.abs(k), np.abs(u)]))
    d, v_w, k, u = (np.ldexp(x, -e) for x in (d, v_w, k, u))
    m = d + v_w + k + u
    c = k + u
    n = d + c - v_w
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(c * c - m * n)
        # y = num / den, each without cancellation: (c + root) / m, or n / (c - root) for c < 0 (Vieta).
        num = np.where(c >= 0.0, c + root, n)
        den = np.where(c >= 0.0, m, c - root)
        linear = m == 0.0  # -2 c y + n = 0, rising iff n <= 0
        num, den = np.where(linear, n, num), np.where(linear, 2.0 * c, den)
        t = (np.log(np.abs(num)) - np.log(np.abs(den))) / w
        ok = (np.sign(num) * np.sign(den) > 0.0) & np.isfinite(t) & (~linear | (n <= 0.0))
        ahead = np.where((d < 0.0) & (c >= 0.0), m > 0.0, ok & (t >= 0.0))
        best = np.where(ahead, np.maximum(t, 0.0), np.inf)
    best = np.where((d == 0.0) & (v >= 0.0), 0.0, best)
    return float(best) if best.ndim == 0 else best


# ---------------------------------------------------------------------------------------------
# Control laws (paper section IV.A; docs/model.md §3.5)


class TrackingControl(NamedTuple):
    """Constant control of eq. (14)/(15) and whether it reaches the target."""

    u_r: float | np.ndarray  # [m]; NaN where delta == delta_d (no constant control exists)
    reaches: bool | np.ndarray  # the target lies ahead on the same trajectory branch
    time: float | np.ndarray  # [s] until the target is reached; inf where it is not


def tracking_control(delta, delta_dot, delta_d, delta_dot_d, p: WalkerParams, mode, mu):
    """The constant u_r0 of eq. (14) (sticking) or (15) (slipping) that puts the state and the
    desired state x^d = (delta_d, delta_dot_d) on one manifold, and whether it gets there.

    u_r0 = [delta_dot^2 - delta_dot_d^2 - (delta^2 - delta_d^2) omega^2]
           / (2 omega^2 (delta - delta_d) r1) - k / r1.
    Sharing a level set is not enough: x^d must lie ahead on the same branch. With A and A_d the
    divergent margins of x and x^d under u_r0, it is reached iff A_d/A >= 1, after
    ln(A_d/A)/omega (docs/model.md §3.5). The result is not clipped to u_max.
    """
    p = _params(p)
    mode, mu = _mode(mode), _mu(mu)
    w, k = _omega_k(p, mode, mu)
    d, v = _real("delta", delta), _real("delta_dot", delta_dot)
    dd, vd = _real("delta_d", delta_d), _real("delta_dot_d", delta_dot_d)
    _broadcast(delta=d, delta_dot=v, delta_d=dd, delta_dot_d=vd, mode=mode, mu=mu)
    gap = np.asarray(d - dd, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        u = (v * v - vd * vd - (d * d - dd * dd) * w**2) / (2.0 * w**2 * gap * p.r1) - k / p.r1
    _finite("tracking_control", "the states are too large (u_r0 leaves the float range)", u[gap != 0.0])
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        u = np.where(gap == 0.0, np.nan, u)
        c = k + p.r1 * u
        ratio = (dd + vd / w + c) / (d + v / w + c)
        reaches = np.isfinite(ratio) & (ratio >= 1.0)
        time = np.where(reaches, np.log(np.where(reaches, ratio, 1.0)) / w, np.inf)
    if u.ndim == 0:
        return TrackingControl(float(u), bool(reaches), float(time))
    return TrackingControl(u, reaches, time)


def min_recovery_control(delta, delta_dot, p: WalkerParams, mode, mu):
    """The infimum u* [m] of constant ankle controls that recover: u* = -m_rs / r1 (docs/model.md §3.5).

    Any constant u_r > u* reaches safety, u_r = u* only creeps to the saddle. (The paper's
    "minimum admissible control", eq. (14) with x^d = 0, never recovers: erratum 10.) u* <= 0
    means no ankle action is needed; u* >= u_max means the state is fall-prone.
    """
    return -divergent_margin(delta, delta_dot, p, mode, mu) / p.r1


def bang_bang_control(m_rs, active, p: WalkerParams, hysteresis: float):
    """Bang-bang ankle control with hysteresis: (u_r [m], active) (paper IV.A.2, docs/model.md §3.5).

    Switches u_max on when the state is not stable (m_rs <= 0) and off only once m_rs exceeds
    `hysteresis` [m]; releasing exactly on B^rs would leave the state on the separatrix.
    """
    p = _params(p)
    h = require_nonnegative("hysteresis", hysteresis)
    if _is_scalar(m_rs) and (type(active) is bool or isinstance(active, np.bool_)):
        if not math.isfinite(m_rs):  # NaN compares False: it would silently read as "stable"
            raise ValueError(f"m_rs must be finite, got {m_rs}")
        on = m_rs <= h if active else m_rs <= 0.0
        return (p.u_max if on else 0.0), on
    m_rs = require_finite_array("m_rs", m_rs)
    flags = np.asarray(active)
    if flags.dtype != np.bool_:
        raise ValueError(f"active must be True or False (or a bool array), got {active!r}")
    _broadcast(m_rs=m_rs, active=flags)
    on = np.where(flags, m_rs <= h, m_rs <= 0.0)
    return np.where(on, p.u_max, 0.0), on


# ---------------------------------------------------------------------------------------------
# Recovery steps (paper IV.A.3; docs/model.md §3.6, §3.7)


def recovery_step(delta, delta_dot, p: WalkerParams, mode, mu, margin=0.0, target="rs"):
    """Step length x_st [m] behind the current foot that recovers: delta+ = delta + x_st.

    target 'rs': land on B^rs (u_r = 0 afterwards), x_st = -(delta + delta_dot/omega + k):
    -delta_dot/omega_n - delta sticking, -mu z_c - delta_dot/omega_s - delta slipping (the paper
    prints delta/omega_s: erratum 11). target 'rf': land on B^rf with u_max afterwards, x_st less
    r1 u_max. delta_dot is continuous across the step (the paper's step model); both are infima
    (a step of exactly x_st lands on the line, which belongs to the less safe side), so add a
    positive `margin` [m]. A negative x_st means no backward step is needed. It is
    `step_after_delay` at t = 0 with u_r = 0, to the last bit.
    """
    m_rs = divergent_margin(delta, delta_dot, p, mode, mu)
    if type(margin) is not float or not math.isfinite(margin):
        margin = _real("margin", margin)
        _broadcast(state=m_rs, margin=margin)
    return margin - _target_offset(p, target) - m_rs


def _grown(m_u, w, t):
    """m_u exp(omega t) [m] for checked arrays, never NaN: 0 where m_u = 0 (exp may overflow), and
    +-inf only where the product itself leaves the float range (exp alone may overflow first)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        growth = np.exp(w * t)
        grown = m_u * growth
        wide = np.isinf(growth) & (m_u != 0.0)
        if wide.any():
            grown = np.where(wide, np.sign(m_u) * np.exp(np.log(np.abs(m_u)) + w * t), grown)
        return np.where(m_u == 0.0, 0.0, grown)


def _step_terms(delta, delta_dot, p, mode, mu, u_r, margin, target):
    """(omega [1/s], m(u_r) [m], the constant part r1 u_r + margin - offset [m]) of the required step."""
    p = _params(p)
    w, _ = _omega_k(p, _mode(mode), 0.0)
    u = _cop(p, u_r)
    m_u = divergent_margin(delta, delta_dot, p, mode, mu, u)
    margin = _real("margin", margin)
    _broadcast(state=m_u, margin=margin)
    return w, np.asarray(m_u, dtype=float), margin - _target_offset(p, target) + p.r1 * u


def step_after_delay(delta, delta_dot, t, p: WalkerParams, mode, mu, u_r=0.0, margin=0.0, target="rs"):
    """Required step x_st(t) [m] when it lands t >= 0 [s] later while a constant u_r acts meanwhile.

    x_st(t) = r1 u_r + (x_st(0) - r1 u_r) exp(omega t) (docs/model.md §3.7): it grows iff the state is
    falling under u_r, with e-folding time 1/omega_n = 0.32 s sticking but 1/omega_s = 0.085 s
    slipping, so the step is best taken at once. Where the step leaves the float range it is
    +inf (no leg is that long) or -inf (no step is needed), never NaN.
    """
    w, m_u, constant = _step_terms(delta, delta_dot, p, mode, mu, u_r, margin, target)
    t = _nonnegative("t", t)
    _broadcast(state=m_u, t=t)
    need = constant - _grown(m_u, w, t)
    return float(need) if need.ndim == 0 else need


def one_step_recoverable(
    delta, delta_dot, p: WalkerParams, mode, mu, *, delay, max_step, u_r=0.0, margin=0.0, target="rs"
):
    """True where at most one step recovers: the state is not falling under u_r (m(u_r) > 0),
    or the step required after the reaction `delay` [s] is shorter than `max_step` [m] (a step of
    exactly the required length lands on the target line: the less safe side, as in `classify`).

    During the delay the constant u_r acts and the mode persists; the step then lands on the
    target line plus `margin` (see `recovery_step`). The set is the open half-plane
    m(u_r) > (r1 u_r + margin - offset - max_step) exp(-omega delay), bounded by a line parallel
    to the mode's boundary lines. With delay = 0 and max_step = 0 it is `classify`'s stable set
    (u_r = 0, target 'rs') or its complement of fall-prone (u_r = u_max, target 'rf'); it is
    True exactly where delay < `latest_step_time`. An unlimited step (max_step = inf) always
    recovers.
    """
    delay = _nonnegative("delay", delay)
    max_step = _step_limit(max_step)
    w, m_u, constant = _step_terms(delta, delta_dot, p, mode, mu, u_r, margin, target)
    _broadcast(state=m_u, delay=delay, max_step=max_step)
    result = (m_u > 0.0) | (np.asarray(max_step) == math.inf) | (constant - _grown(m_u, w, delay) < max_step)
    return bool(result) if np.ndim(result) == 0 else result


_FLOAT_BITS_MAX = np.float64(np.finfo(float).max).view(np.int64)


def latest_step_time(delta, delta_dot, p: WalkerParams, mode, mu, *, max_step, u_r=0.0, margin=0.0, target="rs"):
    """Latest moment [s] from now at which a step of at most `max_step` [m] still recovers.

    inf where the state is not falling under u_r (the required step never grows); negative where
    it was already too late that long ago; -inf where no step of that length ever sufficed.
    Inverts `step_after_delay`: ln((max_step - r1 u_r - margin + offset) / -m(u_r)) / omega. The
    moment itself is too late (the step then lands on the line); for delays t >= 0 it is the
    exact float boundary: `one_step_recoverable` is True iff t < latest_step_time.
    """
    max_step = np.asarray(_step_limit(max_step), dtype=float)
    w, m_u, constant = _step_terms(delta, delta_dot, p, mode, mu, u_r, margin, target)
    _broadcast(state=m_u, max_step=max_step)
    m_u, constant, max_step = np.broadcast_arrays(m_u, constant, max_step)
    room = max_step - constant
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        t = np.log(room / -m_u) / w
    falling = m_u < 0.0
    t = np.where(falling, np.where(room > 0, t, -np.inf), np.where((m_u > 0) | (room > 0), np.inf, -np.inf))
    t = np.where(falling & (max_step == math.inf), np.inf, t)
    # The closed form is a few ulps off the boundary of `one_step_recoverable` (step_after_delay's floats):
    # where a step now is still short enough, bisect on the float bit patterns (monotone for t >= 0) for
    # the first delay whose step is not. Where even a step now is too long, it is at most 0.
    late_now = falling & (constant - m_u >= max_step)
    t = np.where(late_now, np.minimum(t, 0.0), t)
    search = falling & ~late_now & np.isfinite(max_step)
    if search.any():
        m_s, c_s, s_s = m_u[search], constant[search], max_step[search]

        def too_late(bits):
            return c_s - _grown(m_s, w, bits.view(np.float64)) >= s_s

        # A bracket [lo, hi] of bit patterns with a step short enough at lo and too long at hi: 2^12 ulps
        # around the closed form, else everything from 0 to the largest float (where the step is inf).
        guess = np.clip(np.nan_to_num(t[search], posinf=0.0), 0.0, None).view(np.int64)
        lo, hi = np.maximum(guess - 4096, 0), np.minimum(guess + 4096, _FLOAT_BITS_MAX)
        wide = too_late(lo) | ~too_late(hi)
        lo, hi = np.where(wide, 0, lo), np.where(wide, _FLOAT_BITS_MAX, hi)
        while (hi - lo > 1).any():
            mid = lo + (hi - lo) // 2
            late = too_late(mid)
            hi, lo = np.where(late, mid, hi), np.where(late, lo, mid)
        t = t.copy()
        t[search] = hi.view(np.float64)
    return float(t) if t.ndim == 0 else t


# ---------------------------------------------------------------------------------------------
# Contact logic (docs/model.md §1): the pure functions the plant's guards and flows call


def friction_cone_margin(delta, u_r, p: WalkerParams, mu):
    """r1 mu z_c - |delta + r1 u_r| [m]: >= 0 iff a resting foot sticks (|F_x| <= mu F_z)."""
    if _scalars(delta, u_r, mu) and mu >= 0.0 and type(p) is WalkerParams and -p.u_max <= u_r <= p.u_max:
        margin = p.r1 * mu * p.z_c - abs(delta + p.r1 * u_r)
        if margin - margin == 0.0:
            return margin
    p = _params(p)
    mu, d, u = _mu(mu), _real("delta", delta), _cop(p, u_r)
    _broadcast(delta=d, u_r=u, mu=mu)
    margin = _cone(p, mu) - np.abs(d + p.r1 * u)
    _finite("friction_cone_margin", "delta + r1 u_r is too large", margin)
    return margin


def mode_at_rest(delta, u_r, p: WalkerParams, mu):
    """Contact mode of a foot at rest (slip onset, or the end of a slip; docs/model.md §1 table).

    STICK inside the cone; SLIP_FORWARD if delta + r1 u_r < -r1 mu z_c (CoM far behind, heel
    strike); SLIP_BACKWARD if delta + r1 u_r > r1 mu z_c (CoM far ahead, push-off). A Mode for
    scalar input, an int8 array of Mode values otherwise.
    """
    fast = _scalars(delta, u_r, mu) and mu >= 0.0 and type(p) is WalkerParams and -p.u_max <= u_r <= p.u_max
    if fast:
        limit = p.r1 * mu * p.z_c
    if not fast or limit - limit != 0.0:
        p = _params(p)
        mu = _mu(mu)
        delta, u_r = _real("delta", delta), _cop(p, u_r)
        _broadcast(delta=delta, u_r=u_r, mu=mu)
        limit = _cone(p, mu)
    s = delta + p.r1 * u_r  # +-inf for a huge delta: still the side it is on
    # Plain floats (the plant's samples) first: np.ndim on a float costs more than the rest.
    if (type(s) is float and type(limit) is float) or (np.ndim(s) == 0 and np.ndim(limit) == 0):
        if s < -limit:
            return Mode.SLIP_FORWARD
        return Mode.SLIP_BACKWARD if s > limit else Mode.STICK
    modes = np.select([s < -limit, s > limit], [Mode.SLIP_FORWARD, Mode.SLIP_BACKWARD], Mode.STICK)
    return modes.astype(np.int8)


def com_acceleration(delta, u_r, p: WalkerParams):
    """x_c_ddot = omega_n^2 (delta + r1 u_r) [m/s^2], in every contact mode (docs/model.md §1)."""
    if _scalars(delta, u_r) and type(p) is WalkerParams and -p.u_max <= u_r <= p.u_max:
        acc = p.g / p.z_c * (delta + p.r1 * u_r)
        if acc - acc == 0.0:
            return acc
    p = _params(p)
    delta, u_r = _real("delta", delta), _cop(p, u_r)
    _broadcast(delta=delta, u_r=u_r)
    acc = p.g / p.z_c * (delta + p.r1 * u_r)
    _finite("com_acceleration", f"delta + r1 u_r is too large for omega_n^2 = {p.g / p.z_c:.4g} 1/s^2", acc)
    return acc


def foot_acceleration(delta, u_r, p: WalkerParams, mode, mu):
    """x_f_ddot [m/s^2]: 0 sticking, -(m1 omega_n^2/m2)(delta + r1 u_r + r1 k) slipping.

    Kinetic friction F_x = -mu F_z sgn(x_f_dot) opposes the slide (erratum 2: not +mu F_z).
    """
    if (
        _scalars(delta, u_r, mu)
        and mu >= 0.0
        and isinstance(mode, Mode)
        and type(p) is WalkerParams
        and -p.u_max <= u_r <= p.u_max
    ):
        if mode is Mode.STICK:
            return 0.0
        k = mu * p.z_c if mode is Mode.SLIP_FORWARD else -mu * p.z_c
        acc = -(p.m1 * p.g / (p.m2 * p.z_c)) * (delta + p.r1 * (u_r + k))
        if acc - acc == 0.0:
            return acc
    p = _params(p)
    mode, mu = _mode(mode), _mu(mu)
    _, k = _omega_k(p, mode, mu)
    d, u = _real("delta", delta), _cop(p, u_r)
    _broadcast(delta=d, u_r=u, mode=mode, mu=mu)
    s = d + p.r1 * u
    acc = -(p.m1 * p.omega_n**2 / p.m2) * (s + p.r1 * k)
    _finite("foot_acceleration", "delta + r1 (u_r + k) is too large for m1 omega_n^2 / m2", acc)
    if isinstance(mode, Mode):
        return 0.0 * acc if mode is Mode.STICK else acc
    return np.where(mode == Mode.STICK, 0.0, acc)


def friction_force(delta, u_r, p: WalkerParams, mode, mu):
    """Horizontal ground force on the foot F_x = m1 x_c_ddot + m2 x_f_ddot [N]."""
    p = _params(p)
    return p.m1 * com_acceleration(delta, u_r, p) + p.m2 * foot_acceleration(delta, u_r, p, mode, mu)
