"""RegionClassifier: the recoverability region of the current state, as loggable outputs."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem

from drake_slip import analysis
from drake_slip.labels import Mode
from drake_slip.params import Terrain, WalkerParams


class RegionClassifier(LeafSystem):
    """A thin system over `analysis`: what the walker's state means in each contact mode.

    .. pydrake_system::

        name: RegionClassifier
        input_ports:
        - state
        - contact_mode
        output_ports:
        - region
        - region_pair
        - nine_set
        - margins

    region: Region value in the current mode; region_pair: (normal, forward-slip) Region values;
    nine_set: S-number 1..9; margins: (m_rs, m_rf) [m] in the current mode (positive is safe).
    The friction coefficient is the terrain's under the stance foot. All direct feedthrough.
    """

    def __init__(self, *, params: WalkerParams, terrain: Terrain):
        super().__init__()
        if not isinstance(params, WalkerParams):
            raise ValueError(f"params must be a WalkerParams, got {type(params).__name__}")
        if not isinstance(terrain, Terrain):
            raise ValueError(f"terrain must be a Terrain, got {type(terrain).__name__}")
        self.params, self.terrain = params, terrain
        self._state_in = self.DeclareVectorInputPort("state", 4)
        self._mode_in = self.DeclareVectorInputPort("contact_mode", 1)
        self.DeclareVectorOutputPort("region", 1, self._calc_region)
        self.DeclareVectorOutputPort("region_pair", 2, self._calc_pair)
        self.DeclareVectorOutputPort("nine_set", 1, self._calc_nine_set)
        self.DeclareVectorOutputPort("margins", 2, self._calc_margins)

    def _inputs(self, context):
        x_c, x_c_dot, x_f, x_f_dot = self._state_in.Eval(context).tolist()
        mode = Mode(int(self._mode_in.Eval(context)[0]))
        return x_c - x_f, x_c_dot - x_f_dot, mode, self.terrain.mu_at(x_f)

    def _calc_region(self, context, output):
        delta, delta_dot, mode, mu = self._inputs(context)
        output.SetAtIndex(0, float(analysis.classify(delta, delta_dot, self.params, mode, mu)))

    def _calc_pair(self, context, output):
        delta, delta_dot, _, mu = self._inputs(context)
        output.SetFromVector(
            [
                float(analysis.classify(delta, delta_dot, self.params, Mode.STICK, mu)),
                float(analysis.classify(delta, delta_dot, self.params, Mode.SLIP_FORWARD, mu)),
            ]
        )

    def _calc_nine_set(self, context, output):
        delta, delta_dot, _, mu = self._inputs(context)
        output.SetAtIndex(0, float(analysis.nine_set(delta, delta_dot, self.params, mu)))

    def _calc_margins(self, context, output):
        delta, delta_dot, mode, mu = self._inputs(context)
        output.SetFromVector(list(analysis.margins(delta, delta_dot, self.params, mode, mu)))
