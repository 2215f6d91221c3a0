"""A Meshcat replay of any SimulationResult (e.g. the exact engine's), from its logs."""

from __future__ import annotations

import numpy as np


def replay_html(result, meshcat) -> str:
    """Play `result`'s logged state, contact mode and CoP offset through a WalkerVisualizer and
    return Meshcat's self-contained replay page. Between log samples the state is interpolated
    linearly (at an event the post-event sample is kept, so a step shows as a 1-tick move)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from drake_slip.systems.visualizer import WalkerVisualizer

    times, states = result.logs["state"]
    _, modes = result.logs["contact_mode"]
    _, cops = result.logs["applied_cop_offset"]
    keep = np.r_[np.diff(times) > 0.0, True]  # strictly increasing breaks: the last sample at each time
    t = times[keep]
    if t.size < 2:
        raise ValueError("the result has fewer than two log samples: nothing to replay")
    builder = DiagramBuilder()
    sources = {
        "state": PiecewisePolynomial.FirstOrderHold(t, states[:, keep]),
        "contact_mode": PiecewisePolynomial.ZeroOrderHold(t, modes[:, keep]),
        "applied_cop_offset": PiecewisePolynomial.ZeroOrderHold(t, cops[:, keep]),
    }
    config = result.config
    vis = builder.AddSystem(WalkerVisualizer(meshcat=meshcat, params=config.params, terrain=config.terrain))
    for name, trajectory in sources.items():
        source = builder.AddSystem(TrajectorySource(trajectory))
        builder.Connect(source.get_output_port(), vis.GetInputPort(name))
    simulator = Simulator(builder.Build())
    vis.start_recording()
    simulator.AdvanceTo(float(t[-1]))
    vis.finish_recording(simulator.get_context())
    return vis.replay_html()
