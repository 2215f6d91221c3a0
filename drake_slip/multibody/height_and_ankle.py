"""HeightAndAnkleController: the low-level control that makes the rigid-body walker a LIPM.

The body is a point mass at (delta, z) from the ankle, pushed by the leg with a force
F = (F_x, F_z) (`walker`: its reaction on the foot is -F at the ankle plus the ankle torque
-tau_joint, tau_joint = z F_x - delta F_z). The controller asks for

    F_z = m1 (g + k_p (z_c - z) - k_d z'),    F_x = (delta F_z + tau_joint) / z,
    tau_joint = u_r (m1 + m2) g,

that is, the vertical force that holds the body's height above the ankle at z_c (weight plus a
PD correction) and the horizontal force that the leg's moment balance about the ankle gives for
that ankle torque. With z = z_c this is x_c'' = (g/z_c)(delta + r1 u_r) = omega_n^2 (delta +
r1 u_r), docs/model.md section 1 (whose tau, the torque on the foot, is -tau_joint = -u_r F_z
with F_z = (m1 + m2) g), whatever the foot does: while the height holds, the horizontal motion is
exactly the LIPM's in every contact mode, and slip is left to Drake's contact model. The leg
force, F . e_leg, follows.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.systems.framework import DiscreteStateIndex, LeafSystem

from drake_slip.hybrid import saturate
from drake_slip.multibody.walker import LegGeometry, WalkerPlant, coordinates, leg_geometry
from drake_slip.params import WalkerParams
from drake_slip.validation import require_nonnegative, require_positive


@dataclass(frozen=True, kw_only=True)
class HeightGains:
    """The body-height regulator: a critically damped (by default) PD on top of the exact
    feedforward; units in brackets."""

    frequency: float = 20.0  # natural frequency of the height error [rad/s], > 0
    damping_ratio: float = 1.0  # [-], >= 0

    def __post_init__(self):
        object.__setattr__(self, "frequency", require_positive("frequency", self.frequency))
        object.__setattr__(self, "damping_ratio", require_nonnegative("damping_ratio", self.damping_ratio))


def leg_force(leg: LegGeometry, u_r: float, params: WalkerParams, gains: HeightGains) -> tuple[float, float]:
    """The world force (F_x, F_z) [N] of the leg on the body that holds the body z_c above the
    ankle and applies the ankle torque tau_joint = u_r (m1 + m2) g, the CoP u_r [m] behind the ankle."""
    tau = u_r * (params.m1 + params.m2) * params.g
    w = gains.frequency
    f_z = params.m1 * (params.g + w * w * (params.z_c - leg.height) - 2.0 * gains.damping_ratio * w * leg.height_dot)
    return (leg.delta * f_z + tau) / leg.height, f_z


class HeldAnkleInput(LeafSystem):
    """The ankle input of a multibody leg controller: the input port ``ankle_cop_offset`` u_r [m]
    (unconnected: 0), saturated at +-u_max and, with a ``control_period`` [s], held between samples
    (sampled in an unrestricted update, which Drake runs before the plant's discrete step at the
    same instant), and the output port ``applied_cop_offset``, the value the ankle applies now.
    Subclasses call `_declare_ankle_input()` after their own ports and read `applied(context)`."""

    def __init__(self, params: WalkerParams, gains: HeightGains | None, control_period: float | None):
        super().__init__()
        self.params = params
        self.gains = gains if gains is not None else HeightGains()
        if not isinstance(self.gains, HeightGains):
            raise ValueError(f"gains must be a HeightGains, got {type(self.gains).__name__}")
        self.control_period = None if control_period is None else require_positive("control_period", control_period)

    def _declare_ankle_input(self) -> None:
        self._u_in = self.DeclareVectorInputPort("ankle_cop_offset", 1)
        if self.control_period:
            self._held = int(self.DeclareDiscreteState(1))
            self.DeclareStateOutputPort("applied_cop_offset", DiscreteStateIndex(self._held))
            self.DeclarePeriodicUnrestrictedUpdateEvent(self.control_period, 0.0, self._sample)
        else:
            self.DeclareVectorOutputPort(
                "applied_cop_offset", 1, lambda c, out: out.SetAtIndex(0, self._commanded(c)),
                prerequisites_of_calc={self.all_input_ports_ticket()},
            )  # fmt: skip

    def _commanded(self, context) -> float:
        if not self._u_in.HasValue(context):
            return 0.0
        return saturate(float(self._u_in.Eval(context)[0]), self.params)

    def applied(self, context) -> float:
        """The CoP offset u_r [m] the ankle applies now."""
        if self.control_period:
            return context.get_discrete_state(self._held).GetAtIndex(0)
        return self._commanded(context)

    def _sample(self, context, state):
        state.get_mutable_discrete_state(self._held).SetAtIndex(0, self._commanded(context))


class HeightAndAnkleController(HeldAnkleInput):
    """Holds the body at z_c above the ankle and turns the CoP offset u_r into ankle torque.

    .. pydrake_system::

        name: HeightAndAnkleController
        input_ports:
        - plant_state
        - ankle_cop_offset
        output_ports:
        - actuation
        - ankle_torque_and_leg_force
        - applied_cop_offset

    ``plant_state`` is the MultibodyPlant's state [q, v]; ``ankle_cop_offset`` u_r = x_f - u [m]
    (unconnected: 0), saturated at +-u_max like the LIPM plant's input. With a ``control_period``
    [s] the controller holds u_r between samples, as TwoMassLipmPlant does: it samples the input
    in an unrestricted update, which Drake runs before the plant's discrete step at the same
    instant, so the step at a sample already uses the new value. ``applied_cop_offset`` is the
    held (or, with ``control_period=None``, the current) value. ``actuation`` is the leg's force on the
    body along the foot's x and z axes [N] (the plant's actuators leg_x, leg_z), computed from the current plant state
    (direct feedthrough; the discrete plant samples it once per time step).
    ``ankle_torque_and_leg_force`` is the same force as a revolute ankle's torque on the leg
    [N m] and a telescopic leg's force [N] (for logs; nothing needs it).
    """

    def __init__(self, walker: WalkerPlant, *, gains: HeightGains | None = None, control_period: float | None = 1e-3):
        super().__init__(walker.params, gains, control_period)
        self._coordinates = coordinates(walker)
        nx = walker.plant.num_multibody_states()
        self._state_in = self.DeclareVectorInputPort("plant_state", nx)
        self.DeclareVectorOutputPort("actuation", 2, self._calc_actuation)
        self.DeclareVectorOutputPort("ankle_torque_and_leg_force", 2, self._calc_ankle_and_leg)
        self._declare_ankle_input()

    def _force(self, context):
        leg = leg_geometry(self._state_in.Eval(context), self._coordinates)
        return leg, leg_force(leg, self.applied(context), self.params, self.gains)

    def _calc_actuation(self, context, output):
        leg, force = self._force(context)
        output.SetFromVector(leg.to_foot(*force))

    def _calc_ankle_and_leg(self, context, output):
        leg, force = self._force(context)
        output.SetFromVector(leg.ankle_torque_and_leg_force(*force))
