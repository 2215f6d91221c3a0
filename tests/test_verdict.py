"""The slip verdict when the slip can end (drake_slip.verdict) against docs/model.md §1 and the Drake plant."""

import json
import math

import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_slip import Mode, Region, Terrain, WalkerParams
from drake_slip.cli import main
from drake_slip.diagram import DEFAULT_ACCURACY
from drake_slip.hybrid import EventKind
from drake_slip.systems import TwoMassLipmPlant
from drake_slip.verdict import min_foot_speed, slip_end_time, slip_verdict

P = WalkerParams()
MU = 0.15  # the friction of docs/model.md §1's table (S8 exists: mu z_c > r1 u_max)
SPEED_TOL = 2e-3  # [m/s]: the table prints three decimals
EVENT_TOL = 1e-6  # [s]: Drake's event localization at the default accuracy


@pytest.mark.parametrize(
    "delta, delta_dot, speed",
    [(-0.12, 0.10, 0.299), (-0.08, 0.05, 0.207), (-0.15, 0.25, 0.257), (-0.10, -0.10, 0.452),
     (-0.20, 0.20, 0.303), (-0.05, 0.05, 0.108)],
)  # fmt: skip
def test_min_foot_speed_reproduces_the_model_table(delta, delta_dot, speed):
    """The slowest slide for which the slip-mode verdict holds equals docs/model.md §1's table."""
    assert min_foot_speed(delta, delta_dot, P, MU) == pytest.approx(speed, abs=SPEED_TOL)


def test_below_the_speed_the_walker_falls_back_and_above_it_holds():
    """S8 state (-0.12, 0.10): slip-mode stable; at 0.25 m/s the slide stops and u_r = 0 no longer
    saves it (the hybrid outcome is worse), at 0.35 m/s the verdict holds."""
    slow = slip_verdict(-0.12, 0.10, 0.25, P, MU)
    fast = slip_verdict(-0.12, 0.10, 0.35, P, MU)
    assert slow.slip_region is Region.STABLE and slow.hybrid_region is not Region.STABLE and not slow.holds
    assert fast.holds and fast.hybrid_region is Region.STABLE and fast.mode is Mode.SLIP_FORWARD
    assert 0.0 < slow.slip_end_time < fast.slip_end_time


@pytest.mark.parametrize("x_f_dot, delta, delta_dot", [(0.3, -0.12, 0.10), (0.5, -0.1, 0.5), (-0.3, 0.05, 0.3)])
def test_slip_end_time_equals_the_drake_plants_slip_end_event(x_f_dot, delta, delta_dot):
    """The closed-form time the foot stops equals the Drake plant's slip_end event time (u_r = 0)."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(TwoMassLipmPlant(params=P, terrain=Terrain(mu=MU)))
    source = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(source.get_output_port(), plant.GetInputPort("ankle_cop_offset"))
    simulator = Simulator(builder.Build())
    simulator.get_mutable_integrator().set_target_accuracy(DEFAULT_ACCURACY)
    simulator.get_mutable_context().SetAccuracy(DEFAULT_ACCURACY)
    context = plant.GetMyContextFromRoot(simulator.get_context())
    plant.set_state(context, x_c=delta, x_c_dot=delta_dot + x_f_dot, x_f=0.0, x_f_dot=x_f_dot)
    expected = slip_end_time(delta, delta_dot, x_f_dot, P, MU)
    assert math.isfinite(expected)
    simulator.AdvanceTo(expected + 0.01)
    ends = [e for e in plant.get_events(context) if e.kind is EventKind.SLIP_END]
    assert ends and ends[0].t == pytest.approx(expected, abs=EVENT_TOL)


def test_a_foot_at_rest_is_not_a_slip():
    """x_f_dot = 0 is refused with a ValueError naming it."""
    with pytest.raises(ValueError, match="x_f_dot must be nonzero"):
        slip_verdict(-0.1, 0.1, 0.0, P, MU)


def test_classify_foot_velocity_reports_the_verdict(capsys):
    """`classify --foot-velocity` adds the slip verdict to the JSON."""
    argv = ["classify", "--delta", "-0.12", "--delta-dot", "0.10", "--mode", "slip-forward", "--mu", "0.15"]
    assert main([*argv, "--foot-velocity", "0.25", "--json"]) == 0
    verdict = json.loads(capsys.readouterr().out)["slip_verdict"]
    assert verdict["slip_region"] == "stable" and verdict["holds"] is False
    assert verdict["min_foot_speed"] == pytest.approx(0.299, abs=SPEED_TOL)
    assert main([*argv, "--foot-velocity", "0"]) == 2


def test_slip_verdict_map_example_writes_its_figure(tmp_path):
    """examples/slip_verdict_map.py --short writes the map."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "examples" / "slip_verdict_map.py"
    spec = importlib.util.spec_from_file_location("slip_verdict_map", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--short", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "slip_verdict_map.png").read_bytes()[:4] == b"\x89PNG"


def test_a_slide_that_never_stops_has_no_end_time():
    """CoM far behind a fast forward slide: the foot keeps accelerating (docs/model.md §1), slip_end_time is inf."""
    assert slip_end_time(-0.25, 0.6, 0.8, P, MU) == math.inf
