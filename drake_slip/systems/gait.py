"""PeriodicGait: nominal LIPM walking as heel-strike commands."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem

from drake_slip.hybrid import WalkerState
from drake_slip.params import WalkerParams
from drake_slip.walking import GaitSpec, regulating_landing


class PeriodicGait(LeafSystem):
    """Heel strikes of nominal walking: when delta reaches +d, the next foot lands at -d_new.

    .. pydrake_system::

        name: PeriodicGait
        input_ports:
        - state
        output_ports:
        - step_trigger
        - step_landing

    For the plant's heel-strike inputs: ``step_trigger`` is d, half the nominal step length (a
    constant, so the plant's touchdown witness costs no gait evaluation), and ``step_landing``
    is delta+ from walking.regulating_landing for the current x_c_dot (the new foot lands at
    rest). The plant reads the landing at touchdown, so it is computed for the state then, and
    each new stance starts with the nominal orbital energy (back to the nominal gait within a
    step or two after a disturbance). The gait applies no ankle torque.
    """

    def __init__(self, *, params: WalkerParams, spec: GaitSpec | None = None):
        super().__init__()
        self.params = params
        self.spec = spec if spec is not None else GaitSpec()
        if not isinstance(params, WalkerParams):
            raise ValueError(f"params must be a WalkerParams, got {type(params).__name__}")
        if not isinstance(self.spec, GaitSpec):
            raise ValueError(f"spec must be a GaitSpec, got {type(self.spec).__name__}")
        self.spec.orbital_energy(params)  # ValueError if this walker cannot walk this gait
        self._state_in = self.DeclareVectorInputPort("state", 4)
        self.DeclareVectorOutputPort(
            "step_trigger",
            1,
            lambda c, out: out.SetAtIndex(0, self.spec.half_step),
            prerequisites_of_calc={self.nothing_ticket()},
        )
        self.DeclareVectorOutputPort("step_landing", 1, self._calc_landing)

    def _calc_landing(self, context, output):
        x = WalkerState(*self._state_in.Eval(context).tolist())
        # The new foot lands at rest, so the next stance's delta_dot is the CoM's velocity.
        output.SetAtIndex(0, regulating_landing(x.x_c_dot, self.params, self.spec))
