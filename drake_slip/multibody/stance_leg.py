"""StanceLegController: stage one's height-and-ankle law on whichever foot is the stance foot.

The law is `height_and_ankle.leg_force`: the leg's force F on the body holds the body z_c above
the stance ankle and applies the ankle torque tau_joint = u_r (m1 + m2) g, so that the body's
horizontal motion is the LIPM's, x_c'' = omega_n^2 (delta + r1 u_r), in every contact mode. The
massless leg passes F to the body and its reaction, -F and the torque -tau_joint, to the stance
foot (`biped` module); here they are the plant's generalized forces.
"""

from __future__ import annotations

import numpy as np

from drake_slip.multibody.biped import BipedPlant, stance_leg
from drake_slip.multibody.height_and_ankle import HeightGains, HeldAnkleInput, leg_force


class StanceLegController(HeldAnkleInput):
    """The stance leg: height regulation and ankle torque on the foot that `stance_foot` names.

    .. pydrake_system::

        name: StanceLegController
        input_ports:
        - plant_state
        - stance_foot
        - ankle_cop_offset
        output_ports:
        - generalized_force
        - ankle_torque_and_leg_force
        - applied_cop_offset

    ``plant_state`` is the MultibodyPlant's [q, v]; ``stance_foot`` 0 or 1 (`stance.StanceAdapter`);
    ``ankle_cop_offset`` u_r [m] (unconnected: 0), saturated at +-u_max and, with a
    ``control_period`` [s], held between samples (sampled in an unrestricted update, before the
    plant's step at the same instant), as in stage one's HeightAndAnkleController.
    ``generalized_force`` [N, N m] is the leg's force on the body and its reaction on the stance
    foot, for the plant's applied generalized force input (direct feedthrough of the plant state);
    ``ankle_torque_and_leg_force`` the same as a revolute ankle's torque [N m] and a telescopic
    leg's force [N] (for logs).
    """

    def __init__(self, biped: BipedPlant, *, gains: HeightGains | None = None, control_period: float | None = 1e-3):
        super().__init__(biped.params, gains, control_period)
        self._indices = biped.indices
        nq, nv = biped.plant.num_positions(), biped.plant.num_velocities()
        self._nv = nv
        self._state_in = self.DeclareVectorInputPort("plant_state", nq + nv)
        self._stance_in = self.DeclareVectorInputPort("stance_foot", 1)
        self.DeclareVectorOutputPort("generalized_force", nv, self._calc_force)
        self.DeclareVectorOutputPort("ankle_torque_and_leg_force", 2, self._calc_ankle_and_leg)
        self._declare_ankle_input()

    def _leg(self, context):
        stance = int(round(self._stance_in.Eval(context)[0]))
        leg = stance_leg(self._state_in.Eval(context), self._indices, stance)
        return stance, leg, leg_force(leg, self.applied(context), self.params, self.gains)

    def _calc_force(self, context, output):
        stance, leg, (f_x, f_z) = self._leg(context)
        tau, _ = leg.ankle_torque_and_leg_force(f_x, f_z)
        i, foot = self._indices, self._indices.feet[stance]
        force = np.zeros(self._nv)
        force[i.body_x_dot - i.nq], force[i.body_z_dot - i.nq] = f_x, f_z
        # The reaction on the foot: -F at the ankle and -tau about +y, i.e. +tau about the planar
        # joint's axis (world -y).
        force[foot.x_dot - i.nq], force[foot.z_dot - i.nq], force[foot.pitch_dot - i.nq] = -f_x, -f_z, tau
        output.SetFromVector(force)

    def _calc_ankle_and_leg(self, context, output):
        _, leg, force = self._leg(context)
        output.SetFromVector(leg.ankle_torque_and_leg_force(*force))
