"""StanceAdapter: which foot the biped stands on, from Drake's contact forces, and the LIPM state on it.

The LIPM's controllers read (x_c, x_c_dot, x_f, x_f_dot) and the contact mode of *the* stance foot.
The biped has two feet; which one is the stance foot is decided here, as a robot decides it, from
the feet's contact forces (the plant's ContactResults), at every sample:

- the swing foot (the other one) is *airborne* once Drake reports no contact on it;
- an airborne swing foot that Drake reports in contact with a normal force above
  `touchdown_force` has touched down: from this sample on it is the stance foot, and the other
  foot, still on the ground, the swing foot (it is not airborne until it lifts off).

The stance passes at once, as in the LIPM, whose step is instantaneous (no double support): the
stance leg's law acts on the new foot from the plant step at that sample on. The contact mode of
the stance foot is then estimated from its measured speed exactly as stage one's
`adapter.LipmStateAdapter` does (`adapter.estimate_mode`, hysteresis between
`ModeThresholds.stick_speed` and `slide_speed`), from STICK at touchdown, and the state's
velocities are extrapolated to the sample time the same way (1.5 v_k - 0.5 v_k-1).
"""

from __future__ import annotations

import math

from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import LeafSystem

from drake_slip.hybrid import WalkerState
from drake_slip.labels import Mode
from drake_slip.multibody.adapter import ModeThresholds, estimate_mode
from drake_slip.multibody.biped import BipedPlant
from drake_slip.validation import require_finite, require_nonnegative, require_positive

TOUCHDOWN_FORCE = 1.0  # [N] a swing foot pressing the ground harder than this has touched down

# The memory (discrete state), by index.
_STANCE, _AIRBORNE, _MODE, _X0, _X1, _XC_DOT, _XF_DOT, _N0, _N1 = range(9)


def foot_normal_forces(contact_results, feet) -> tuple[float, float]:
    """The ground's vertical force [N] on each of the two foot bodies `feet` (RigidBody) in a
    ContactResults of point contacts."""
    index = [foot.index() for foot in feet]
    force = [0.0, 0.0]
    for k in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(k)
        f_z = info.contact_force()[2]  # on body B
        for i in (0, 1):
            if info.bodyB_index() == index[i]:
                force[i] += f_z
            elif info.bodyA_index() == index[i]:
                force[i] -= f_z
    return force[0], force[1]


class StanceAdapter(LeafSystem):
    """The biped's stance foot from its contact forces, and the LIPM state and mode on that foot.

    .. pydrake_system::

        name: StanceAdapter
        input_ports:
        - plant_state
        - contact_results
        output_ports:
        - state
        - contact_mode
        - stance_foot
        - foot_normal_forces

    ``state`` [x_c, x_c_dot, x_f, x_f_dot] [m, m/s, m, m/s] (the body and the stance ankle) and
    ``contact_mode`` (a Mode, as a float) are the ports of TwoMassLipmPlant and of stage one's
    LipmStateAdapter, so the RecoveryController connects to any of them; ``stance_foot`` is 0 or 1;
    ``foot_normal_forces`` [N] the feet's normal forces at the last sample. The memory is discrete
    state updated every `period` [s] (the plant's time step); it alone decides the stance, so no
    output depends on ``contact_results`` (which depends on the plant's actuation: no algebraic
    loop).
    """

    def __init__(
        self,
        biped: BipedPlant,
        *,
        thresholds: ModeThresholds | None = None,
        period: float | None = None,
        touchdown_force: float = TOUCHDOWN_FORCE,
    ):
        super().__init__()
        self.thresholds = thresholds if thresholds is not None else ModeThresholds()
        if not isinstance(self.thresholds, ModeThresholds):
            raise ValueError(f"thresholds must be a ModeThresholds, got {type(self.thresholds).__name__}")
        self.period = biped.contact.time_step if period is None else require_positive("period", period)
        self.touchdown_force = require_nonnegative("touchdown_force", touchdown_force)
        self._feet = biped.feet
        self._indices = biped.indices
        self._state_in = self.DeclareVectorInputPort("plant_state", biped.plant.num_multibody_states())
        self._contact_in = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        # stance, airborne, mode; the last sample's x of each foot, x_c_dot and x_f_dot (NaN: no
        # sample yet); the feet's normal forces
        memory = self.DeclareDiscreteState([0.0, 0.0, float(Mode.STICK), *[math.nan] * 4, 0.0, 0.0])
        self._memory = int(memory)
        needs = {self.input_port_ticket(self._state_in.get_index()), self.discrete_state_ticket(memory)}
        self.DeclareVectorOutputPort("state", 4, self._calc_state, prerequisites_of_calc=needs)
        self.DeclareVectorOutputPort(
            "contact_mode", 1, lambda c, out: out.SetAtIndex(0, float(self.estimate(c))), prerequisites_of_calc=needs
        )
        self.DeclareVectorOutputPort(
            "stance_foot", 1, lambda c, out: out.SetAtIndex(0, self.stance(c)),
            prerequisites_of_calc={self.discrete_state_ticket(memory)},
        )  # fmt: skip
        self.DeclareVectorOutputPort(
            "foot_normal_forces", 2, lambda c, out: out.SetFromVector(self._read(c)[_N0 : _N1 + 1]),
            prerequisites_of_calc={self.discrete_state_ticket(memory)},
        )  # fmt: skip
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._remember)

    def _read(self, context):
        return context.get_discrete_state(self._memory).get_value()

    def stance(self, context) -> int:
        """The stance foot (0 or 1) in `context`."""
        return int(self._read(context)[_STANCE])

    def set_initial(self, context, *, stance: int, airborne: bool, x_f_dot: float = 0.0) -> None:
        """Start on foot `stance` (0 or 1), the other foot airborne or not, the stance foot's mode
        read from its initial speed x_f_dot [m/s] (a foot set down sliding is known to slide)."""
        if stance not in (0, 1):
            raise ValueError(f"stance must be 0 or 1, got {stance!r}")
        mode = estimate_mode(Mode.STICK, require_finite("x_f_dot", x_f_dot), self.thresholds)
        context.SetDiscreteState(self._memory, [float(stance), float(bool(airborne)), float(mode),
                                                *[math.nan] * 4, 0.0, 0.0])  # fmt: skip

    def estimate(self, context) -> Mode:
        """The estimated contact mode of the stance foot for the input and memory in `context`."""
        memory = self._read(context)
        stance = int(memory[_STANCE])
        previous = _MODES[int(memory[_MODE])]
        last_x = memory[_X0 + stance]
        if math.isnan(last_x):
            return previous
        x_f = float(self._state_in.Eval(context)[self._indices.feet[stance].x])
        return estimate_mode(previous, (x_f - last_x) / self.period, self.thresholds)

    def _measured(self, context, stance: int) -> WalkerState:
        """The LIPM state on foot `stance` with the plant's (per-sample mean) velocities."""
        x, i = self._state_in.Eval(context), self._indices
        f = i.feet[stance]
        return WalkerState(x[i.body_x], x[i.body_x_dot], x[f.x], x[f.x_dot])

    def _calc_state(self, context, output):
        memory = self._read(context)
        x = self._measured(context, int(memory[_STANCE]))
        last_x_c_dot, last_x_f_dot = memory[_XC_DOT], memory[_XF_DOT]
        if not math.isnan(last_x_c_dot):
            x = x._replace(x_c_dot=1.5 * x.x_c_dot - 0.5 * last_x_c_dot, x_f_dot=1.5 * x.x_f_dot - 0.5 * last_x_f_dot)
        output.SetFromVector(list(x))

    def _remember(self, context, state):
        memory = self._read(context).copy()
        stance, airborne = int(memory[_STANCE]), memory[_AIRBORNE] > 0.5
        mode = self.estimate(context)
        normal = foot_normal_forces(self._contact_in.Eval(context), self._feet)
        swing = 1 - stance
        if airborne and normal[swing] > self.touchdown_force:  # touchdown: the swing foot takes the stance
            stance, airborne, mode = swing, False, Mode.STICK
        elif normal[swing] == 0.0:
            airborne = True
        x = self._state_in.Eval(context)
        measured = self._measured(context, stance)
        memory[:] = [float(stance), float(airborne), float(mode), x[self._indices.feet[0].x],
                     x[self._indices.feet[1].x], measured.x_c_dot, measured.x_f_dot, *normal]  # fmt: skip
        state.get_mutable_discrete_state(self._memory).SetFromVector(memory)


_MODES = tuple(Mode)
