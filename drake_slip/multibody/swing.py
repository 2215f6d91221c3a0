"""SwingFootController: the swing foot, swung along a planned trajectory and set down where a step lands.

Where and when the swing foot lands (a *plan*, re-made at every control sample):

- **recovery step**: when the RecoveryController's ``step_command`` asks for a step [now > 0.5,
  landing_delta], the foot is set down `duration` later, duration = max(min_duration,
  1.875 D / peak_speed) for the distance D it has to travel (1.875 D / T is a minimum-jerk move's
  peak speed), so that delta+ = landing_delta then: at x_c(t_land) - landing_delta, x_c(t_land)
  predicted by the LIPM's closed form in the current contact mode under the current CoP offset
  (`analysis.state_trajectory`), re-predicted at every sample until `freeze` before touchdown.
  The LIPM's own step lands at the commanded sample; the physical step lands `duration` later
  (the price of a swing), where the LIPM's step model says: at rest ("at_rest"), or ("paper",
  the stance foot sliding) moving with the stance foot's velocity (as it is at each sample until
  the freeze), as the paper's step keeps x_f_dot and delta_dot.
- **heel strike** (with a gait, no recovery step pending): the gait's rule of `PeriodicGait`: the
  foot lands when delta rises through +d (half the step length), at delta+ =
  `walking.regulating_landing(x_c_dot)`, at rest; the time and x_c are predicted as above.
- **hover** (otherwise: standing, or a CoM that will not reach +d within GAIT_HORIZON): the foot
  waits `clearance` above the ground under the CoM, ready.

How it gets there: horizontally a quintic (position, velocity and acceleration continuous) from
the reference's own state to the landing (or, hovering, to the CoM `hover_time` ahead), planned
again at every sample; vertically it rises to `clearance` after lift-off and, in the last
`descent` seconds, comes down to the ground at `touchdown_speed` (and goes on down until it
touches). The force from the world that drives it (the `biped` module: the LIPM's swing leg has
no mass, and its reaction on the body is left out) is m2 times the reference's acceleration plus
a PD on the error, plus its weight; a PD holds the foot level. Touchdown, and the stance passing
to the new foot, are Drake's contact (`stance.StanceAdapter`), not this controller's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_slip import analysis
from drake_slip.hybrid import STEP_MODELS, WalkerState, saturate
from drake_slip.labels import Mode
from drake_slip.multibody.biped import BipedPlant
from drake_slip.params import Terrain, WalkerParams
from drake_slip.validation import require_nonnegative, require_positive
from drake_slip.walking import GaitSpec, regulating_landing

NONE, HOVER, HEEL_STRIKE, RECOVERY = 0, 1, 2, 3  # plan kinds (the swing_plan output's first entry)
GAIT_HORIZON = 2.0  # [s] a heel strike further ahead than this is not planned (the foot hovers)
_GRID = 0.002  # [s] spacing of the predicted delta(t) on which the heel strike's time is found


@dataclass(frozen=True, kw_only=True)
class SwingSettings:
    """The swing foot's trajectory and tracking; units in brackets."""

    clearance: float = 0.02  # height of the sole above the ground in the swing [m], > 0
    peak_speed: float = 4.0  # a recovery swing's peak horizontal speed [m/s], > 0 (sets its duration)
    min_duration: float = 0.1  # the shortest recovery swing [s], >= descent
    descent: float = 0.06  # the final descent from the clearance to the ground [s], > 0; the lift-off rise too
    settle: float = 0.01  # the foot is over its landing point (moving as it lands) this long before touchdown [s], >= 0
    touchdown_speed: float = 0.1  # the sole's downward speed at touchdown [m/s], > 0
    freeze: float = 0.02  # the landing is no longer re-planned this long before touchdown [s], >= 0
    hover_time: float = 0.1  # hovering, the foot is steered to where the CoM will be this far ahead [s], > 0
    frequency: float = 60.0  # the tracking PD's natural frequency [rad/s], > 0
    damping_ratio: float = 1.0  # [-], >= 0

    def __post_init__(self):
        for name in ("clearance", "peak_speed", "min_duration", "descent", "touchdown_speed", "hover_time",
                     "frequency"):  # fmt: skip
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        for name in ("freeze", "settle", "damping_ratio"):
            object.__setattr__(self, name, require_nonnegative(name, getattr(self, name)))
        if self.min_duration < self.descent:
            raise ValueError(f"min_duration must be >= descent = {self.descent} s, got {self.min_duration}")
        if self.settle >= self.min_duration:
            raise ValueError(f"settle must be < min_duration = {self.min_duration} s, got {self.settle}")

    def recovery_duration(self, distance: float) -> float:
        """How long a recovery swing over `distance` [m] takes [s]."""
        return max(self.min_duration, 1.875 * abs(distance) / self.peak_speed)


def quintic(start: tuple[float, float, float], end: tuple[float, float, float], duration: float) -> np.ndarray:
    """Coefficients c0..c5 of the quintic in local time s in [0, duration] [s] from (position,
    velocity, acceleration) `start` to `end`."""
    (x0, v0, a0), (x1, v1, a1), T = start, end, duration
    c = np.zeros(6)
    c[:3] = x0, v0, 0.5 * a0
    # The last three from the end conditions: a 3x3 linear system in T.
    m = np.array([[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]])
    rhs = np.array([x1 - (x0 + v0 * T + 0.5 * a0 * T**2), v1 - (v0 + a0 * T), a1 - a0])
    c[3:] = np.linalg.solve(m, rhs)
    return c


def evaluate(c: np.ndarray, s: float) -> tuple[float, float, float]:
    """(position, velocity, acceleration) of the quintic `c` at local time s [s]."""
    c0, c1, c2, c3, c4, c5 = c
    return (
        c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5)))),
        c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5))),
        2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5)),
    )


def vertical_reference(
    t: float, t_liftoff: float, z_liftoff: float, t_land: float, s: SwingSettings
) -> tuple[float, float, float]:
    """(z, z_dot, z_ddot) [m, m/s, m/s^2] of the sole above the ground at time t [s]: from z_liftoff
    [m] at t_liftoff up to the clearance over `descent` (a quintic smooth step), down over the last
    `descent` before t_land (a cubic reaching the ground at -touchdown_speed), and on down at that
    speed after it; the lower of the rise and the descent (a short swing does not reach the clearance)."""
    c, T = s.clearance, s.descent
    u, h = min(max((t - t_liftoff) / T, 0.0), 1.0), s.clearance - z_liftoff
    rise = (z_liftoff + h * (10 * u**3 - 15 * u**4 + 6 * u**5), h * (30 * u**2 - 60 * u**3 + 30 * u**4) / T,
            h * (60 * u - 180 * u**2 + 120 * u**3) / T**2)  # fmt: skip
    tau = t_land - t
    if tau >= T:
        return rise
    if tau <= 0.0:  # past the planned touchdown and not yet down: on down at touchdown_speed
        return s.touchdown_speed * tau, -s.touchdown_speed, 0.0
    u, v = 1.0 - tau / T, s.touchdown_speed * T  # u: 0 at the descent's start, 1 at touchdown
    down = (c * (2 * u**3 - 3 * u**2 + 1) - v * (u**3 - u**2), (c * (6 * u**2 - 6 * u) - v * (3 * u**2 - 2 * u)) / T,
            (c * (12 * u - 6) - v * (6 * u - 2)) / T**2)  # fmt: skip
    return down if down[0] < rise[0] else rise


def heel_strike_time(x: WalkerState, mode: Mode, u_r: float, p: WalkerParams, mu: float, gait: GaitSpec) -> float:
    """When [s from now] delta rises through +d (the gait's heel strike) in the LIPM's closed form
    from `x` in `mode` under u_r [m] on friction mu; 0 if it already has, inf if not within GAIT_HORIZON."""
    d = gait.half_step
    if x.delta >= d:
        return 0.0
    t = np.arange(1, int(GAIT_HORIZON / _GRID) + 1) * _GRID
    delta, _ = analysis.trajectory(x.delta, x.delta_dot, t, p, mode, mu, u_r)
    above = np.nonzero(delta >= d)[0]
    if not above.size:
        return math.inf
    k = above[0]
    d0, t0 = (x.delta, 0.0) if k == 0 else (delta[k - 1], t[k - 1])
    return float(t0 + (t[k] - t0) * (d - d0) / (delta[k] - d0))


def predict(x: WalkerState, tau: float, mode: Mode, u_r: float, p: WalkerParams, mu: float) -> WalkerState:
    """The LIPM state tau [s] from now (closed form in `mode`, valid while it lasts)."""
    if tau <= 0.0:
        return x
    return WalkerState(*(float(v) for v in analysis.state_trajectory(*x, tau, p, mode, mu, u_r)))


# The plan (discrete state), by index: the foot it is for, its kind, lift-off [s] and the height
# then [m], touchdown [s], the commanded landing_delta [m], the landing x [m] and velocity [m/s], when
# the quintic starts [s], its coefficients, and whether it is frozen.
_FOOT, _KIND, _LIFTOFF, _Z_LIFTOFF, _LAND, _DELTA, _X_LAND, _V_LAND, _T0 = range(9)
_C = slice(9, 15)
_FROZEN = 15


class SwingFootController(LeafSystem):
    """Swings the foot that is not the stance foot and sets it down where the next step lands.

    .. pydrake_system::

        name: SwingFootController
        input_ports:
        - plant_state
        - stance_foot
        - state
        - contact_mode
        - step_command
        - applied_cop_offset
        output_ports:
        - generalized_force
        - swing_plan

    ``plant_state`` [q, v] and ``stance_foot`` (0 or 1) as StanceLegController's; ``state`` and
    ``contact_mode`` the LIPM state and mode of the stance foot (`stance.StanceAdapter`);
    ``step_command`` the RecoveryController's [now, landing_delta [m]] (unconnected: no recovery
    steps); ``applied_cop_offset`` the held u_r [m] (unconnected: 0), for the predictions.
    ``generalized_force`` [N, N m] drives the swing foot (the plant's applied generalized force
    input; add the stance leg's); ``swing_plan`` is [kind (NONE, HOVER, HEEL_STRIKE, RECOVERY),
    t_land [s] (inf hovering), x_land [m], landing_delta [m] (NaN but for a recovery step)]. The
    plan is discrete state, made at every ``control_period`` [s] in an unrestricted update (see the
    module docstring); the force is direct feedthrough of the plant state.
    """

    def __init__(
        self,
        biped: BipedPlant,
        *,
        gait: GaitSpec | None = None,
        step_model: str = "paper",
        control_period: float = 1e-3,
        settings: SwingSettings | None = None,
    ):
        super().__init__()
        if step_model not in STEP_MODELS:
            raise ValueError(f"step_model must be one of {', '.join(STEP_MODELS)}, got {step_model!r}")
        if gait is not None and not isinstance(gait, GaitSpec):
            raise ValueError(f"gait must be a GaitSpec or None, got {type(gait).__name__}")
        self.settings = settings if settings is not None else SwingSettings()
        if not isinstance(self.settings, SwingSettings):
            raise ValueError(f"settings must be a SwingSettings, got {type(self.settings).__name__}")
        self.params: WalkerParams = biped.params
        self.terrain: Terrain = biped.terrain
        self.gait, self.step_model = gait, step_model
        self.control_period = require_positive("control_period", control_period)
        self._indices = biped.indices
        self._nv = biped.plant.num_velocities()
        self._time_step = biped.contact.time_step
        p, length = biped.params, biped.contact.foot_length
        self._pitch_inertia = p.m2 * (length**2 + 0.02**2) / 12.0  # the foot's box, SpatialInertia.SolidBoxWithMass
        self._state_in = self.DeclareVectorInputPort("plant_state", biped.plant.num_multibody_states())
        self._stance_in = self.DeclareVectorInputPort("stance_foot", 1)
        self._lipm_in = self.DeclareVectorInputPort("state", 4)
        self._mode_in = self.DeclareVectorInputPort("contact_mode", 1)
        self._step_in = self.DeclareVectorInputPort("step_command", 2)
        self._u_in = self.DeclareVectorInputPort("applied_cop_offset", 1)
        plan = [-1.0, float(NONE), 0.0, 0.0, math.inf, math.nan, 0.0, 0.0, 0.0, *[0.0] * 6, 0.0]
        plan_index = self.DeclareDiscreteState(plan)
        self._plan = int(plan_index)
        self.DeclareVectorOutputPort(
            "generalized_force", self._nv, self._calc_force,
            prerequisites_of_calc={self.input_port_ticket(self._state_in.get_index()),
                                   self.input_port_ticket(self._stance_in.get_index()),
                                   self.discrete_state_ticket(plan_index), self.time_ticket()},
        )  # fmt: skip
        self.DeclareVectorOutputPort(
            "swing_plan", 4, lambda c, out: out.SetFromVector(self._read(c)[[_KIND, _LAND, _X_LAND, _DELTA]]),
            prerequisites_of_calc={self.discrete_state_ticket(plan_index)},
        )  # fmt: skip
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.control_period, 0.0, self._replan)

    def _read(self, context) -> np.ndarray:
        return context.get_discrete_state(self._plan).get_value()

    def _foot(self, x: np.ndarray, foot: int) -> tuple[float, float, float, float, float, float]:
        f = self._indices.feet[foot]
        return x[f.x], x[f.z], x[f.pitch], x[f.x_dot], x[f.z_dot], x[f.pitch_dot]

    def reference(self, plan: np.ndarray, t: float) -> tuple[tuple, tuple]:
        """((x, x_dot, x_ddot), (z, z_dot, z_ddot)) of the swing foot's ankle at time t [s] in `plan`."""
        s = self.settings
        t_land = plan[_LAND]
        if plan[_KIND] in (HEEL_STRIKE, RECOVERY) and t >= t_land - s.settle:  # over the landing: on at its velocity
            horizontal = (plan[_X_LAND] + plan[_V_LAND] * (t - t_land), plan[_V_LAND], 0.0)
        else:
            horizontal = evaluate(plan[_C], t - plan[_T0])
        # The sole reaches the ground half a plant step before t_land, so that the first plant state
        # in contact (where Drake reports the touchdown) is the one at t_land.
        return horizontal, vertical_reference(t, plan[_LIFTOFF], plan[_Z_LIFTOFF], t_land - 0.5 * self._time_step, s)

    # -- The plan ----------------------------------------------------------------------------------

    def _replan(self, context, state):
        t = context.get_time()
        s, p = self.settings, self.params
        plan = self._read(context).copy()
        swing = 1 - int(round(self._stance_in.Eval(context)[0]))
        if int(plan[_FOOT]) != swing:  # a new swing: from where the foot is, lifting off now
            x_w, z_w, _, v_w, _, _ = self._foot(self._state_in.Eval(context), swing)
            start = (x_w, v_w, 0.0)
            plan[:] = [float(swing), float(NONE), t, max(z_w, 0.0), math.inf, math.nan, x_w, 0.0, t,
                       *quintic(start, start, 1.0), 0.0]  # fmt: skip
        else:
            start = self.reference(plan, t)[0]
        x = WalkerState(*self._lipm_in.Eval(context).tolist())
        mode = Mode(int(self._mode_in.Eval(context)[0]))
        u_r = saturate(float(self._u_in.Eval(context)[0]), p) if self._u_in.HasValue(context) else 0.0
        mu = self.terrain.mu_at(x.x_f)
        command = self._step_in.Eval(context) if self._step_in.HasValue(context) else (0.0, 0.0)
        kind = int(plan[_KIND])
        if command[0] > 0.5:  # a recovery step: its touchdown time is set now, once
            kind, plan[_DELTA], plan[_FROZEN] = RECOVERY, float(command[1]), 0.0
            plan[_LAND] = t + s.recovery_duration(x.x_c - command[1] - start[0])
        elif kind != RECOVERY and not (kind == HEEL_STRIKE and plan[_FROZEN]):
            tau = heel_strike_time(x, mode, u_r, p, mu, self.gait) if self.gait is not None else math.inf
            if math.isfinite(tau):
                kind, plan[_DELTA], plan[_LAND] = HEEL_STRIKE, math.nan, t + tau
            else:
                kind, plan[_LAND], plan[_DELTA] = HOVER, math.inf, math.nan
        plan[_KIND] = float(kind)
        if plan[_FROZEN]:
            state.get_mutable_discrete_state(self._plan).SetFromVector(plan)
            return
        if kind == HOVER:
            ahead = predict(x, s.hover_time, mode, u_r, p, mu)
            end, t_end = (ahead.x_c, ahead.x_c_dot, 0.0), t + s.hover_time
        else:
            t_end = plan[_LAND]
            at_land = predict(x, t_end - t, mode, u_r, p, mu)
            if kind == RECOVERY:
                x_land = at_land.x_c - plan[_DELTA]
                # "paper": the new foot takes over the stance foot's velocity (as it is now: the
                # closed form's slide would not see it stop or leave a patch).
                v_land = x.x_f_dot if self.step_model == "paper" and mode is not Mode.STICK else 0.0
            else:  # the gait's heel strike lands at rest
                x_land, v_land = at_land.x_c - regulating_landing(at_land.x_c_dot, p, self.gait), 0.0
            plan[_X_LAND], plan[_V_LAND] = x_land, v_land
            # Over the landing point `settle` before touchdown, moving as it lands.
            t_end = max(t_end - s.settle, t)
            end = (x_land - v_land * (plan[_LAND] - t_end), v_land, 0.0)
            plan[_FROZEN] = float(plan[_LAND] - t <= s.freeze + 0.5 * self.control_period)
        if t_end - t > 0.5 * self.control_period:
            plan[_T0], plan[_C] = t, quintic(start, end, t_end - t)
        state.get_mutable_discrete_state(self._plan).SetFromVector(plan)

    # -- The force ---------------------------------------------------------------------------------

    def _calc_force(self, context, output):
        force = np.zeros(self._nv)
        plan = self._read(context)
        swing = 1 - int(round(self._stance_in.Eval(context)[0]))
        x_w, z_w, pitch, v_w, vz_w, pitch_dot = self._foot(self._state_in.Eval(context), swing)
        t = context.get_time()
        if int(plan[_FOOT]) == swing:
            (x_r, _, a_r), (z_r, _, az_r) = self.reference(plan, t)
            # The discrete plant's velocities are half a step old (symplectic Euler, `walker`): the
            # damping compares them with the reference's then.
            (_, v_r, _), (_, vz_r, _) = self.reference(plan, t - 0.5 * self._time_step)
        else:  # the stance has just passed to the other foot, and its swing is not planned yet: hold
            (x_r, v_r, a_r), (z_r, vz_r, az_r) = (x_w, 0.0, 0.0), (z_w, 0.0, 0.0)
        s, m2 = self.settings, self.params.m2
        kp, kd = s.frequency**2, 2.0 * s.damping_ratio * s.frequency
        i, f = self._indices, self._indices.feet[swing]
        force[f.x_dot - i.nq] = m2 * (a_r + kp * (x_r - x_w) + kd * (v_r - v_w))
        force[f.z_dot - i.nq] = m2 * (az_r + kp * (z_r - z_w) + kd * (vz_r - vz_w) + self.params.g)
        force[f.pitch_dot - i.nq] = -self._pitch_inertia * (kp * pitch + kd * pitch_dot)
        output.SetFromVector(force)
