"""The rigid-body walker (drake_slip.multibody): structure, contact physics, the adapter, and stage one's
cross-check against the LIPM."""

from __future__ import annotations

import csv
import dataclasses
import functools
import importlib.util
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import CalcContactFrictionFromSurfaceProperties, CoulombFriction
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_slip.exact import run_exact
from drake_slip.hybrid import WalkerState
from drake_slip.labels import Mode, Region
from drake_slip.multibody import (
    ContactSettings,
    HeightAndAnkleController,
    HeightGains,
    ModeThresholds,
    add_walker_plant,
    build_multibody_walker,
    run_multibody,
)
from drake_slip.multibody.adapter import estimate_mode
from drake_slip.multibody.biped import set_biped_state
from drake_slip.multibody.biped_builder import LOGGED, SWING_LEG, build_biped_walker, run_biped
from drake_slip.multibody.crosscheck import (
    DISTANCE_TOLERANCE,
    HEEL_STRIKE,
    ONSET_TOLERANCE,
    compare_results,
    slides_of,
    standing_config,
    standing_sweep,
    summarize,
    sweep_grid,
)
from drake_slip.multibody.events import slides, slip_records
from drake_slip.multibody.stance import StanceAdapter
from drake_slip.multibody.swing import RECOVERY, SwingSettings, evaluate, quintic, vertical_reference
from drake_slip.multibody.walker import coordinates, leapfrog_velocities, lipm_states, set_lipm_state, zone_friction
from drake_slip.multibody.walking_crosscheck import survives, walking_slides
from drake_slip.params import Terrain, WalkerParams
from drake_slip.policy import RecoveryPolicy
from drake_slip.scenarios import DIAGRAM_CONFIGURATIONS, SCENARIOS, run_scenario, scenario
from drake_slip.walking import GaitSpec

ROOT = Path(__file__).resolve().parent.parent
P = WalkerParams()
V_S = ContactSettings().stiction_tolerance
HEIGHT_BOUND = 1e-4  # [m] the body stays this close to z_c above the ankle, even in a violent slide
SLIDING_START = (0.0, 1.28, 0.3, 0.02)  # the heel strike with the foot landing at 2 cm/s (see below)


# -- Structure ---------------------------------------------------------------------------------


def test_diagram_has_the_named_systems_and_ports():
    """The closed-loop diagram wires plant, height-and-ankle controller, adapter and the unchanged
    RecoveryController by port name; the plant is planar with 5 coordinates and 2 actuators."""
    terrain = Terrain(mu=0.8, patches=((1.0, 1.5, 0.1), (2.0, 2.5, 0.3)))
    diagram, dut = build_multibody_walker(terrain=terrain)
    plant = dut.walker.plant
    assert plant.num_positions() == 5 and plant.num_velocities() == 5 and plant.num_actuators() == 2
    assert [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices()] == ["leg_x", "leg_z"]
    assert plant.time_step() == ContactSettings().time_step > 0  # a discrete plant
    assert len(dut.walker.ground) == len(terrain.zones()) == 5
    assert dut.adapter.GetOutputPort("state").size() == 4 and dut.adapter.GetOutputPort("contact_mode").size() == 1
    assert dut.low_level.GetOutputPort("actuation").size() == 2
    assert set(dut.loggers) == {"plant_state", "contact_mode", "applied_cop_offset"}
    names = {diagram.GetSystems()[i].get_name() for i in range(len(diagram.GetSystems()))}
    assert {"multibody_plant", "height_and_ankle", "adapter", "controller"} <= names
    open_loop, handles = build_multibody_walker(constant_ankle=0.01)
    assert handles.controller is None


def test_meshcat_shows_the_walker_and_its_contact_forces():
    """With a (localhost) Meshcat the diagram gets Drake's MeshcatVisualizer and ContactVisualizer
    and a short run draws the walker's geometry there."""
    from drake_slip.systems.visualizer import make_local_meshcat

    meshcat = make_local_meshcat()
    diagram, dut = build_multibody_walker(terrain=Terrain(mu=0.2), constant_ankle=0.0, meshcat=meshcat)
    assert dut.visualizer is not None
    simulator = Simulator(diagram)
    set_lipm_state(dut.walker, dut.walker.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()),
                   WalkerState(*HEEL_STRIKE))  # fmt: skip
    simulator.AdvanceTo(0.05)
    assert meshcat.HasPath("/drake/visualizer/body/body_visual") and meshcat.HasPath("/drake/visualizer/foot")
    assert meshcat.HasPath("/drake/contact_forces")


def test_zone_friction_inverts_drakes_combination_law():
    """Each ground zone's CoulombFriction, combined with the sole's by Drake's 2ab/(a+b) rule, gives
    the Terrain's coefficient; the registered geometries carry exactly those values."""
    sole = CoulombFriction(1.0, 1.0)
    for mu in (0.0, 0.05, 0.23, 0.8, 1.5):
        g = zone_friction(mu, 1.0)
        combined = CalcContactFrictionFromSurfaceProperties(sole, CoulombFriction(g, g))
        assert combined.static_friction() == pytest.approx(mu, abs=1e-15)
        assert combined.dynamic_friction() == pytest.approx(mu, abs=1e-15)
    terrain = Terrain(mu=0.8, patches=((1.0, 1.5, 0.1),))
    diagram, dut = build_multibody_walker(terrain=terrain)
    inspector = dut.walker.scene_graph.model_inspector()
    for geometry, (_, _, mu) in zip(dut.walker.ground, terrain.zones(), strict=True):
        friction = inspector.GetProximityProperties(geometry).GetProperty("material", "coulomb_friction")
        assert friction.static_friction() == friction.dynamic_friction() == pytest.approx(zone_friction(mu, 1.0))


def test_leg_force_is_an_ankle_torque_of_u_r_times_the_whole_weight():
    """For a held CoP offset u_r the leg's force on the body is, as a revolute ankle and a
    telescopic leg, the torque u_r (m1 + m2) g (docs/model.md section 1: -tau on the foot) and an
    axial force that carries the body's weight; the actuation is that force in the foot's axes."""
    diagram, dut = build_multibody_walker(constant_ankle=0.03)
    context = diagram.CreateDefaultContext()
    plant_context = dut.walker.plant.GetMyMutableContextFromRoot(context)
    set_lipm_state(dut.walker, plant_context, WalkerState(0.1, 0.4, 0.3, 0.0))
    low_level = dut.low_level.GetMyMutableContextFromRoot(context)
    low_level.SetDiscreteState([0.03])  # as the control sample at t = 0 holds it
    tau, f_leg = dut.low_level.GetOutputPort("ankle_torque_and_leg_force").Eval(low_level)
    assert tau == pytest.approx(0.03 * (P.m1 + P.m2) * P.g, rel=1e-12)
    delta, length = -0.2, math.hypot(0.2, P.z_c)
    # Vertical balance of the body: f_leg cos(a) - (tau / l) sin(a) = m1 g at z = z_c.
    assert f_leg * P.z_c / length - tau / length * delta / length == pytest.approx(P.m1 * P.g, rel=1e-12)
    f_x, f_z = dut.low_level.GetOutputPort("actuation").Eval(low_level)  # foot flat: foot axes = world axes
    assert f_z == pytest.approx(P.m1 * P.g, rel=1e-12) and f_x == pytest.approx((delta * f_z + tau) / P.z_c)


# -- Contact physics ------------------------------------------------------------------------------


def test_at_rest_with_no_cop_offset_nothing_moves():
    """Standing with the CoM over the ankle and u_r = 0: no horizontal load, so the regularized
    friction's creep, v_s phi/sqrt(1 - phi^2), is 0: foot and body stay put (to 1e-9) for 1 s."""
    result = run_multibody(standing_config(0.8, 0.0, initial_state=(0.0, 0.0, 0.0, 0.0), duration=1.0))
    _, x = result.logs["state"]
    assert np.abs(x).max() <= 1e-9
    assert np.abs(result.logs["body_height"][1] - P.z_c).max() <= 1e-9
    assert result.outcome == "walking" and result.events == []


def test_loaded_sticking_foot_creeps_below_the_stiction_tolerance_and_follows_the_lipm():
    """Sticking under a horizontal load (phi <= 0.31 of the cone, with u_r = 0.03 m): the foot
    creeps slower than v_s (the friction model's bound below phi = 0.71), and the CoM follows the
    LIPM's closed form (exact engine) to 1e-4 m over 0.6 s (the time step's O(h^2) error plus the creep)."""
    config = standing_config(0.8, 0.03, initial_state=(0.0, 0.9, 0.3, 0.0), duration=0.6)
    result, lipm = run_multibody(config), run_exact(config)
    assert not result.events and not lipm.events  # no slip in either
    t, x = result.logs["state"]
    assert np.abs(x[3]).max() < V_S
    assert np.abs(x[2] - 0.3).max() < V_S * t[-1]
    t_lipm, x_lipm = lipm.logs["state"]
    assert np.abs(np.interp(t, t_lipm, x_lipm[0]) - x[0]).max() < 1e-4


@pytest.mark.parametrize(("mu", "u_r"), [(0.05, 0.05), (0.10, -0.05)])
def test_height_regulator_holds_z_c_during_a_slide(mu, u_r):
    """In a slide that ends in a fall the body stays within HEIGHT_BOUND of z_c above the ankle,
    and the foot stays flat (pitch well under a degree)."""
    result = run_multibody(standing_config(mu, u_r))
    assert result.events_of("slip_onset") and result.outcome == "fell"
    assert np.abs(result.logs["body_height"][1] - P.z_c).max() < HEIGHT_BOUND
    assert np.abs(result.logs["foot_pitch"][1]).max() < 0.005


def _push_onset(terrain: Terrain, x_f: float, mu: float) -> float:
    """Ramp a horizontal push on the standing foot from 0 to 2 mu (m1 + m2) g over 1 s; the push [N]
    when the foot first slides faster than the contact model's sliding speed."""
    builder = DiagramBuilder()
    walker = add_walker_plant(builder, params=P, terrain=terrain)
    control = builder.AddSystem(HeightAndAnkleController(walker))
    builder.Connect(walker.plant.get_state_output_port(), control.GetInputPort("plant_state"))
    builder.Connect(control.GetOutputPort("actuation"), walker.plant.get_actuation_input_port())
    c = coordinates(walker)
    threshold = mu * (P.m1 + P.m2) * P.g
    push = np.zeros((walker.plant.num_velocities(), 2))
    push[c.x_f, 1] = 2.0 * threshold  # the generalized force of the foot's x: a horizontal force on the foot
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold([0.0, 1.0], push)))
    builder.Connect(source.get_output_port(), walker.plant.get_applied_generalized_force_input_port())
    log = LogVectorOutput(walker.plant.get_state_output_port(), builder)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    set_lipm_state(walker, walker.plant.GetMyContextFromRoot(simulator.get_mutable_context()),
                   WalkerState(x_f, 0.0, x_f, 0.0))  # fmt: skip
    simulator.AdvanceTo(1.0)
    data = log.FindLog(simulator.get_context())
    t, x = data.sample_times(), lipm_states(data.data(), c)
    sliding = np.abs(x[3]) > walker.contact.sliding_speed
    assert sliding.any()
    return 2.0 * threshold * t[np.argmax(sliding)]


@pytest.mark.parametrize(
    ("terrain", "x_f", "mu"),
    [
        (Terrain(mu=0.1), 0.0, 0.1),
        (Terrain(mu=0.5), 0.0, 0.5),
        (Terrain(mu=0.8, patches=((-0.5, 0.5, 0.2),)), 0.0, 0.2),  # on the patch
        (Terrain(mu=0.8, patches=((-0.5, 0.5, 0.2),)), 1.0, 0.8),  # beside it
    ],
)
def test_slip_threshold_is_mu_times_the_whole_weight(terrain, x_f, mu):
    """A slowly ramped horizontal push slides the foot at mu (m1 + m2) g within 1 %, with mu the
    friction of the patch under the foot (the regularized friction reaches 99.5 % of mu N at the
    sliding speed; the ramp moves 0.2 % per step)."""
    assert _push_onset(terrain, x_f, mu) == pytest.approx(mu * (P.m1 + P.m2) * P.g, rel=0.01)


# -- Adapter and events -----------------------------------------------------------------------------


def test_mode_estimate_has_hysteresis_and_follows_reversals():
    """estimate_mode: sticking until |x_f_dot| exceeds slide_speed, sliding until it falls below
    stick_speed, and a sign change beyond the band is a reversal."""
    th = ModeThresholds(slide_speed=1e-3, stick_speed=5e-4)
    assert estimate_mode(Mode.STICK, 0.9e-3, th) is Mode.STICK
    assert estimate_mode(Mode.STICK, 1.1e-3, th) is Mode.SLIP_FORWARD
    assert estimate_mode(Mode.STICK, -1.1e-3, th) is Mode.SLIP_BACKWARD
    assert estimate_mode(Mode.SLIP_FORWARD, 0.7e-3, th) is Mode.SLIP_FORWARD  # inside the band: no change
    assert estimate_mode(Mode.SLIP_FORWARD, 0.4e-3, th) is Mode.STICK
    assert estimate_mode(Mode.SLIP_FORWARD, -2e-3, th) is Mode.SLIP_BACKWARD
    assert estimate_mode(Mode.SLIP_BACKWARD, -0.7e-3, th) is Mode.SLIP_BACKWARD


def test_adapter_reads_the_state_and_detects_the_slide_one_sample_after_it_starts():
    """The adapter's state equals the plant's LIPM state; a slide starting at t = 0 from rest reads
    as sticking before the first sample (no measurement yet) and as sliding forward from the next."""
    config = standing_config(0.16, None)  # the ankle-only condition, foot at rest outside the cone
    result = run_multibody(config)
    modes = result.logs["contact_mode"][1][0]
    assert Mode(int(modes[0])) is Mode.STICK and Mode(int(modes[1])) is Mode.SLIP_FORWARD
    diagram, dut = build_multibody_walker(terrain=config.terrain, policy=config.policy)
    context = diagram.CreateDefaultContext()
    set_lipm_state(dut.walker, dut.walker.plant.GetMyMutableContextFromRoot(context), WalkerState(*HEEL_STRIKE))
    state = dut.adapter.GetOutputPort("state").Eval(dut.adapter.GetMyContextFromRoot(context))
    np.testing.assert_allclose(state, HEEL_STRIKE, atol=1e-15)


def test_slides_are_found_at_interpolated_crossings_and_reversals_are_one_event():
    """events.slides interpolates the sliding-speed crossings; slip_records makes a slide that turns
    within the gap one SLIP_END whose mode after is the new direction, as the LIPM plant does."""
    t = np.arange(0.0, 0.011, 0.001)
    v = np.array([0, 0, 2, 4, 2, 0.5, -0.5, -3, -1, 0, 0]) * 1e-3
    found = slides(t, v, 1e-3)
    assert [s.mode for s in found] == [Mode.SLIP_FORWARD, Mode.SLIP_BACKWARD]
    assert found[0].t_start == pytest.approx(0.0015) and found[0].t_end == pytest.approx(0.0047, abs=1e-4)
    assert found[1].t_start == pytest.approx(0.0062) and found[1].t_end == pytest.approx(0.008)
    states = np.vstack([np.zeros_like(t), np.zeros_like(t), np.cumsum(v) * 1e-3, v])
    records = slip_records(t, states, 1e-3, Terrain(), reversal_gap=0.002)
    assert [(r.kind.label, r.mode_after) for r in records] == [
        ("slip_onset", Mode.SLIP_FORWARD), ("slip_end", Mode.SLIP_BACKWARD), ("slip_end", Mode.STICK),
    ]  # fmt: skip
    assert len(slip_records(t, states, 1e-3, Terrain(), reversal_gap=0.0005)) == 4  # too slow to be a reversal


def test_leapfrog_velocities_are_the_means_of_consecutive_half_step_samples():
    """A log of v(t_k - h/2) for v = t^2 is read back at the step times to O(h^2)."""
    t = np.arange(0.0, 0.01, 0.001)
    back = leapfrog_velocities(t, ((t - 0.0005) ** 2).reshape(1, -1))
    np.testing.assert_allclose(back[0, :-1], t[:-1] ** 2, atol=0.3e-6)


# -- Stage one's cross-check ------------------------------------------------------------------------


def _assert_agrees(row: dict) -> None:
    assert row["same_outcome"] and row["same_slides"], row
    assert row["max_onset_difference"] <= ONSET_TOLERANCE, row
    assert row["max_end_difference"] <= ONSET_TOLERANCE, row
    assert row["max_distance_difference"] <= DISTANCE_TOLERANCE, row


@pytest.mark.parametrize("name", ["stable-slip", "ankle-only"])
def test_named_slips_as_standing_slips_match_the_lipm_in_closed_loop(name):
    """The stable-slip and ankle-only heel strikes as standing slips under the unchanged
    RecoveryController (steps disabled), in the LIPM plant's Drake diagram and the multibody
    walker, the foot landing at 2 cm/s so the estimator knows it slides from the start: slip
    onsets and ends within 5 ms of the LIPM's (the first slide's within 2 ms), slide distances
    within 1 %, the same outcome and the same ankle action (bang-bang u_max released within 2 ms)."""
    mu = SCENARIOS[name].terrain.patches[0][2]
    config = standing_config(mu, None, initial_state=SLIDING_START)
    lipm, multibody = run_scenario(config), run_multibody(config)  # the LIPM plant's Drake diagram
    row = compare_results(lipm, multibody)
    _assert_agrees(row)
    assert row["max_distance_difference"] < 0.01
    first_lipm, first_multibody = slides_of(lipm)[0], slides_of(multibody)[0]
    assert abs(first_lipm.t_start - first_multibody.t_start) < 2e-3
    assert abs(first_lipm.t_end - first_multibody.t_end) < 2e-3
    releases = []
    for result in (lipm, multibody):
        t, u = result.logs["applied_cop_offset"]
        on = np.nonzero(u[0] > 0.5 * P.u_max)[0]
        releases.append(t[on[-1]] if on.size else math.nan)
    if name == "stable-slip":
        assert all(math.isnan(r) for r in releases)  # stable in the slip mode: the ankle stays idle
    else:
        assert abs(releases[0] - releases[1]) <= 2e-3


def test_standing_sweep_cases_agree_with_the_lipm():
    """A handful of the 200-case standing sweep (open loop, from rest at the heel strike): the same
    outcome, onsets and ends within 5 ms, distances within 5 %."""
    cases = [(0.05, 0.05), (0.15, 0.05), (0.2, 0.0), (0.25, -0.05), (0.3, 0.05)]
    rows = standing_sweep(cases)
    for row in rows:
        _assert_agrees(row)
    assert {r["outcome_lipm"] for r in rows} == {"fell-backward", "forward-progress", "standing"}
    assert summarize(rows)["agree"] == len(cases)
    assert len(sweep_grid()) == 200


def test_slides_of_a_lipm_result_start_at_rest_outside_the_cone():
    """slides_of reads a LIPM run that starts sliding (no onset event) as a slide from t = 0 whose
    distance is the foot's travel to the slip end."""
    lipm = run_exact(standing_config(0.23, 0.0))
    first = slides_of(lipm)[0]
    end = lipm.events_of("slip_end")[0]
    assert first.t_start == 0.0 and first.t_end == end["t"] and first.mode is Mode.SLIP_FORWARD
    assert first.distance == pytest.approx(end["x_f"] - HEEL_STRIKE[2])


# -- Refused input ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"time_step": 0.0}, "time_step"),
        ({"stiction_tolerance": -1e-4}, "stiction_tolerance"),
        ({"point_stiffness": math.nan}, "point_stiffness"),
        ({"dissipation": -1.0}, "dissipation"),
        ({"foot_length": math.inf}, "foot_length"),
        ({"approximation": "tamsi"}, "approximation"),
    ],
)
def test_bad_contact_settings_are_refused(kwargs, field):
    """ContactSettings refuses bad values with a ValueError naming the field."""
    with pytest.raises(ValueError, match=field):
        ContactSettings(**kwargs)


def test_bad_configurations_are_refused():
    """Refused with a ValueError naming what is wrong: a sole too short for u_max, a friction
    Drake's combination cannot reach, inverted thresholds, bad gains, a gait, recovery steps, and
    an open loop with a policy."""
    with pytest.raises(ValueError, match="foot_length"):
        build_multibody_walker(contact=ContactSettings(foot_length=0.08))
    with pytest.raises(ValueError, match="mu must be < 2"):
        build_multibody_walker(terrain=Terrain(mu=2.5))
    with pytest.raises(ValueError, match="slide_speed"):
        ModeThresholds(slide_speed=1e-4, stick_speed=1e-3)
    with pytest.raises(ValueError, match="frequency"):
        HeightGains(frequency=0.0)
    with pytest.raises(ValueError, match="gait"):
        run_multibody(scenario("stable-slip"))
    with pytest.raises(ValueError, match="steps_enabled"):
        build_multibody_walker(policy=RecoveryPolicy())
    with pytest.raises(ValueError, match="constant_ankle"):
        build_multibody_walker(policy=RecoveryPolicy(steps_enabled=False), constant_ankle=0.0)
    with pytest.raises(ValueError, match="config"):
        run_multibody("stable-slip")
    assert isinstance(GaitSpec(), GaitSpec)


# -- Scripts --------------------------------------------------------------------------------------


def test_standing_sweep_script_writes_its_table(tmp_path):
    """examples/multibody_standing_sweep.py --short writes a 4-row CSV, prints the counts, and
    refuses to overwrite it without --force."""
    spec = importlib.util.spec_from_file_location("sweep_script", ROOT / "examples" / "multibody_standing_sweep.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["--short", "--out", str(tmp_path)]) == 0
    lines = (tmp_path / "standing_sweep.csv").read_text().strip().splitlines()
    assert lines[0].startswith("mu,u_r,outcome_lipm") and len(lines) == 5
    with pytest.raises(SystemExit):
        script.main(["--short", "--out", str(tmp_path)])


def test_benchmark_prints_its_table():
    """benchmarks/bench_multibody.py --repeats 1 --duration 0.2 exits 0 and prints both real-time
    factors and their ratio."""
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "bench_multibody.py"), "--repeats", "1", "--duration", "0.2"],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    for name in ("multibody walker", "LIPM diagram", "LIPM / multibody", "biped walker", "LIPM / biped"):
        assert name in done.stdout, done.stdout


# -- Stage two: two feet, physical steps --------------------------------------------------------------

LANDING_TOLERANCE = 1.5e-3  # [m] a swing foot lands this close to where its plan put it (delta+ = landing_delta)
TOUCHDOWN_TOLERANCE = 2e-3  # [s] ... and within this of the planned touchdown (one plant step and the descent)


@functools.cache
def _biped(name: str, duration: float, **overrides):
    """run_biped of a named scenario (cached: several tests read the same runs)."""
    return run_biped(scenario(name, duration=duration, **overrides))


def _policy(name: str, **changes) -> RecoveryPolicy:
    return dataclasses.replace(SCENARIOS[name].policy, **changes)


def test_biped_has_two_feet_and_massless_legs_wired_by_port_name():
    """The biped is a body and two feet, each on its own joints to the world (8 coordinates, no joint
    actuators: the legs are the generalized forces of the stance leg and the swing foot, added),
    wired with the StanceAdapter and the unchanged RecoveryController; the adapter's ports are the
    LIPM plant's."""
    diagram, dut = build_biped_walker(terrain=Terrain(mu=0.8, patches=((1.0, 1.5, 0.1),)), gait=GaitSpec())
    plant = dut.biped.plant
    assert plant.num_positions() == plant.num_velocities() == 8 and plant.num_actuators() == 0
    assert [f.name() for f in dut.biped.feet] == ["foot_0", "foot_1"] and len(dut.biped.ground) == 3
    names = {diagram.GetSystems()[i].get_name() for i in range(len(diagram.GetSystems()))}
    assert {"multibody_plant", "adapter", "stance_leg", "swing", "legs", "controller"} <= names
    assert dut.adapter.GetOutputPort("state").size() == 4 and dut.adapter.GetOutputPort("contact_mode").size() == 1
    assert dut.swing.GetOutputPort("generalized_force").size() == dut.stance_leg.GetOutputPort(
        "generalized_force").size() == 8  # fmt: skip
    assert set(dut.loggers) == set(LOGGED)
    _, open_loop = build_biped_walker(constant_ankle=0.01)
    assert open_loop.controller is None


def test_swing_trajectories_meet_their_boundary_conditions():
    """The quintic meets position, velocity and acceleration at both ends; the vertical reference
    rises from the lift-off height to the clearance, reaches the ground at t_land moving down at
    touchdown_speed and goes on down after it."""
    c = quintic((0.1, 0.5, -2.0), (0.7, 0.2, 1.0), 0.3)
    np.testing.assert_allclose(evaluate(c, 0.0), (0.1, 0.5, -2.0), atol=1e-12)
    np.testing.assert_allclose(evaluate(c, 0.3), (0.7, 0.2, 1.0), atol=1e-9)
    s = SwingSettings()
    assert vertical_reference(0.0, 0.0, 0.005, 1.0, s)[0] == pytest.approx(0.005)
    assert vertical_reference(0.5, 0.0, 0.0, 1.0, s) == pytest.approx((s.clearance, 0.0, 0.0))
    z, z_dot, _ = vertical_reference(1.0, 0.0, 0.0, 1.0, s)
    assert z == pytest.approx(0.0, abs=1e-12) and z_dot == pytest.approx(-s.touchdown_speed)
    assert vertical_reference(1.01, 0.0, 0.0, 1.0, s)[0] == pytest.approx(-0.01 * s.touchdown_speed)
    assert s.recovery_duration(0.01) == s.min_duration and s.recovery_duration(0.8) == pytest.approx(0.375)


@pytest.mark.parametrize(("mu", "u_r"), [(0.15, 0.02), (0.221, -0.0278)])
def test_standing_biped_slides_as_the_lipm(mu, u_r):
    """Standing on one foot, the other hovering, the biped (legs as forces on Cartesian bodies: the
    mechanics of stage one's leg joints) slides as the LIPM does: the same outcome and slides, onsets
    within 2.5 ms and distances within 0.3 % (1.5 s; (0.221, -0.028) is stage one's one disagreement,
    6.2 ms there: the separate bodies regularize the friction on their own, not with the body)."""
    config = standing_config(mu, u_r)
    row = compare_results(run_exact(config), run_biped(config))
    _assert_agrees(row)
    assert row["max_onset_difference"] <= 2.5e-3 and row["max_distance_difference"] <= 3e-3


def test_heel_strikes_are_physical_and_land_where_the_gait_says():
    """Walking on grippy ground: each heel strike is the swing foot touching down (the stance passes
    to it, from the contact forces) within 3 ms of the LIPM's heel strike (the first exactly: the
    plan puts the sole on the ground at the plant step of the predicted heel strike; then the biped
    walks 0.2 % slower: the new stance foot sinks under the load and the body with it), at delta+
    within 2 mm of the LIPM's, at rest; nothing slides and the body stays within 1 mm of z_c above
    the ankle."""
    result, lipm = _biped("walking", 1.3), run_exact(scenario("walking", duration=1.3))
    strikes, lipm_strikes = result.events_of("heel_strike"), lipm.events_of("heel_strike")
    assert len(strikes) == len(lipm_strikes) == 2 and result.outcome == "walking"
    for a, b in zip(strikes, lipm_strikes, strict=True):
        assert abs(a["t"] - b["t"]) <= 3e-3 and abs(a["after"]["delta"] - b["after"]["delta"]) <= 2e-3
        assert a["after"]["mode"] == "stick"
    assert not result.events_of("slip_onset") and not result.events_of("slip_end")
    stance = result.logs["stance_foot"][1][0]
    assert list(stance[np.r_[True, np.diff(stance) != 0]]) == [0, 1, 0]  # it alternates feet
    assert np.abs(result.logs["body_height"][1] - P.z_c).max() < 1e-3


def test_recovery_step_lands_where_and_when_its_plan_says():
    """Standing on mu = 0.1 with the CoM behind the foot: the controller's step_command makes the
    hovering swing foot land, within TOUCHDOWN_TOLERANCE of its planned touchdown and with delta+
    within LANDING_TOLERANCE of the commanded landing_delta; the event is at the first plant state
    in which Drake reports that foot in contact."""
    result = run_biped(dataclasses.replace(DIAGRAM_CONFIGURATIONS["standing-slip"], duration=0.3))
    (step,) = result.events_of("recovery_step")
    t, plan = result.logs["swing_plan"]
    kind, t_land, _, landing_delta = plan[:, np.searchsorted(t, step["t"])]
    assert kind == RECOVERY and abs(step["t"] - t_land) <= TOUCHDOWN_TOLERANCE
    assert abs(step["after"]["delta"] - landing_delta) <= LANDING_TOLERANCE
    commanded = t[np.argmax(plan[0] == RECOVERY)] - result.config.control_period  # logged a sample later
    assert step["t"] - commanded >= SwingSettings().min_duration - 1e-9  # it swung
    t_n, normal = result.logs["foot_normal_forces"]  # the adapter's reading of the state a sample before
    new_foot = int(result.logs["stance_foot"][1][0, -1])
    first = t_n[np.argmax(normal[new_foot] > 0.0)] - result.config.control_period
    assert step["t"] == pytest.approx(first, abs=1e-9)


def test_paper_example_recovers_with_a_physical_step():
    """paper-example on the biped: the heel strike onto the patch slips, the controller's recovery step
    is a swing that lands after the slip onset by at least the shortest swing, on the other foot
    (sliding, as the paper's step model says), and the walker recovers: at 2 s it stands on a foot,
    stable, its CoM ahead of the foot and moving forward; with recovery steps disabled it falls."""
    result = _biped("paper-example", 2.0)
    assert result.outcome == "recovered" and not result.events_of("fall")
    onset, step = result.events_of("slip_onset")[0], result.events_of("recovery_step")[0]
    assert step["t"] - onset["t"] >= SwingSettings().min_duration
    assert step["after"]["x_f"] != step["x_f"] and step["after"]["mode"] == step["mode"] == "slip-forward"
    _, x = result.logs["state"]
    assert x[1, -1] > 0.3 and x[0, -1] > x[2, -1] and result.logs["region"][1][0, -1] == int(Region.STABLE)
    fell = _biped("no-recovery-step", 2.0)
    assert fell.outcome == "fell" and not fell.events_of("recovery_step")


def test_hybrid_policy_closes_the_loop_on_the_biped():
    """RecoveryController(strategy="hybrid"), with the gait and the reach, drives the biped's swing
    foot on paper-example's slip (at_rest steps): it steps, and the walker recovers."""
    result = run_biped(scenario("paper-example", duration=1.7, step_model="at_rest",
                                policy=_policy("paper-example", strategy="hybrid")))  # fmt: skip
    assert result.outcome == "recovered" and result.events_of("recovery_step")


def test_biped_result_json_has_the_lipm_schema():
    """run_biped's result has the LIPM run's JSON schema: the same keys, the same keys per event,
    finite numbers (allow_nan=False), the events in time order."""
    result, lipm = _biped("paper-example", 2.0), run_exact(scenario("paper-example", duration=2.0))
    a, b = json.loads(result.to_json()), json.loads(lipm.to_json())
    assert a.keys() == b.keys() and a["summary"].keys() == b["summary"].keys()
    assert {tuple(e) for e in a["events"]} == {tuple(e) for e in b["events"]}
    assert {tuple(e["after"]) for e in a["events"]} == {tuple(e["after"]) for e in b["events"]}
    times = [e["t"] for e in a["events"]]
    assert times == sorted(times)


def test_cli_simulate_model_multibody_writes_the_result_json(tmp_path, capsys):
    """drake-slip simulate --model multibody writes result.json (the LIPM's schema, the multibody's
    events), the replay and the figures; --engine exact with it is refused in one line, exit 2."""
    from drake_slip.cli import main

    out = tmp_path / "run"
    assert main(["simulate", "--model", "multibody", "--scenario", "walking", "--duration", "0.65",
                 "--out", str(out)]) == 0  # fmt: skip
    data = json.loads((out / "result.json").read_text())
    assert data.keys() == json.loads(run_exact(scenario("walking", duration=0.65)).to_json()).keys()
    assert data["scenario"] == "walking" and data["outcome"] == "walking"
    assert [e["kind"] for e in data["events"]] == ["heel_strike"] and data["events"][0]["t"] == pytest.approx(0.6)
    assert (out / "replay.html").stat().st_size > 0 and (out / "phase_plane.png").exists()
    capsys.readouterr()
    assert main(["simulate", "--model", "multibody", "--engine", "exact", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("drake-slip: error:") and "--model multibody" in err[0]


def test_biped_meshcat_shows_drakes_visualizers_beside_the_phase_plane():
    """With a localhost Meshcat: Drake's MeshcatVisualizer (the body and both feet), its
    ContactVisualizer, the project's phase plane and the drawn swing leg."""
    from drake_slip.systems.visualizer import make_local_meshcat

    meshcat = make_local_meshcat()
    result = run_biped(scenario("walking", duration=0.1), meshcat=meshcat)
    assert result.outcome == "walking"
    for path in ("/drake/visualizer/body", "/drake/visualizer/foot_0", "/drake/visualizer/foot_1",
                 "/drake/contact_forces", "/drake_slip/phase", SWING_LEG):  # fmt: skip
        assert meshcat.HasPath(path), path


def test_bad_biped_input_is_refused():
    """Refused with a ValueError naming the field: inconsistent swing settings, a stance foot that is
    not 0 or 1, a config that is not a ScenarioConfig or has continuous control, a negative touchdown force."""
    with pytest.raises(ValueError, match="min_duration"):
        SwingSettings(min_duration=0.01)
    with pytest.raises(ValueError, match="clearance"):
        SwingSettings(clearance=-0.01)
    diagram, dut = build_biped_walker()
    context = dut.biped.plant.GetMyMutableContextFromRoot(diagram.CreateDefaultContext())
    with pytest.raises(ValueError, match="stance"):
        set_biped_state(dut.biped, context, WalkerState(0.0, 0.0, 0.0, 0.0), stance=2)
    with pytest.raises(ValueError, match="config"):
        run_biped("paper-example")
    with pytest.raises(ValueError, match="control_period"):
        run_biped(scenario("walking", control_period=None))
    with pytest.raises(ValueError, match="touchdown_force"):
        StanceAdapter(dut.biped, touchdown_force=-1.0)


def test_walking_slides_end_at_a_step_and_restart_on_the_new_foot():
    """walking_slides: the paper-example heel strike's slide (LIPM, at_rest steps) is cut by the recovery
    step a tick later, its distance the old foot's travel; the new foot's slide starts at its onset
    and ends at its slip end; survives() reads outcomes."""
    result = run_exact(scenario("paper-example", duration=1.6, step_model="at_rest"))
    first, second = walking_slides(result)[:2]
    step, end = result.events_of("recovery_step")[0], result.events_of("slip_end")[0]
    assert (first.t_start, first.t_end, first.ended_by) == (pytest.approx(1.2), step["t"], "recovery_step")
    assert first.distance == pytest.approx(step["x_f"] - 1.5) and first.mode is Mode.SLIP_FORWARD
    assert (second.t_start, second.t_end, second.ended_by) == (step["t"], end["t"], "slip_end")
    assert second.distance == pytest.approx(end["x_f"] - step["after"]["x_f"])
    assert survives("recovered") and survives("walking") and not survives("fell")


def test_walking_sweep_script_writes_its_table(tmp_path, capsys):
    """examples/multibody_walking_sweep.py --short writes one row (mu 0.10: a recovery step in both
    models) with the four verdicts and the biped's outcome, prints the agreement counts, and refuses to
    overwrite its table without --force."""
    spec = importlib.util.spec_from_file_location("walking_script", ROOT / "examples" / "multibody_walking_sweep.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["--short", "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader((tmp_path / "walking_sweep.csv").open()))
    assert len(rows) == 1 and rows[0]["mu"] == "0.1" and rows[0]["outcome_biped"] == "recovered"
    assert int(rows[0]["recovery_steps_biped"]) >= 1 and float(rows[0]["swing_time"]) >= SwingSettings().min_duration
    assert "LIPM simulation                      agrees with the biped    1 / 1" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        script.main(["--short", "--out", str(tmp_path)])


def test_cli_sweep_model_multibody_writes_the_crosscheck_table(tmp_path, capsys):
    """`drake-slip sweep --model multibody` runs each case and policy in the LIPM and on the biped:
    one row each in walking_sweep.csv, the LIPM's outcome that of the exact engine on the same case,
    each verdict's agreement that of its outcome with the biped's; the summary per policy; a second
    run into the folder without --force is refused in one line and leaves the table as it was."""
    from drake_slip.cli import main
    from drake_slip.sweep import SweepSpec, case_config

    out = tmp_path / "mb"
    argv = ["sweep", "--model", "multibody", "--out", str(out), "--mu", "0.1,0.04", "--delay", "0.2",
            "--step-model", "at-rest", "--duration", "0.8", "--policy", "paper,hybrid", "--workers", "2"]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "policy paper: 2 cases" in printed and "policy hybrid: 2 cases" in printed
    table = (out / "walking_sweep.csv").read_bytes()
    rows = list(csv.DictReader(io.StringIO(table.decode())))
    assert [(r["mu"], r["policy"]) for r in rows] == [("0.1", "paper"), ("0.1", "hybrid"), ("0.04", "paper"),
                                                      ("0.04", "hybrid")]  # fmt: skip
    spec = SweepSpec(mu=(0.1, 0.04), reaction_delay=0.2, step_model="at_rest", duration=0.8)
    for case, pair in zip(spec.cases(), (rows[:2], rows[2:]), strict=True):
        for row in pair:
            assert row["outcome_lipm"] == run_exact(case_config(spec, case, row["policy"])).outcome
            biped_survives = survives(row["outcome_biped"])
            assert row["agree_lipm"] == str(survives(row["outcome_lipm"]) == biped_survives)
            assert row["agree_oracle"] == str((row["oracle_recoverable"] == "True") == biped_survives)
    assert main(argv) == 2
    assert "pass --force" in capsys.readouterr().err and (out / "walking_sweep.csv").read_bytes() == table


@pytest.mark.parametrize(
    ("extra", "words"),
    [(["--engine", "drake"], "leave out --engine"), (["--chunk-size", "5"], "no chunks"),
     (["--scheduler", "tcp://127.0.0.1:1"], "not on a Dask scheduler"),
     (["--samples", "100000", "--mu", "0.02:0.3"], "out of proportion: about")],
)  # fmt: skip
def test_cli_sweep_model_multibody_refuses_what_it_cannot_do(tmp_path, capsys, extra, words):
    """What a multibody sweep cannot do (another engine, chunks, a Dask cluster) or a sweep of days is
    refused up front in one line, exit 2, with nothing written."""
    from drake_slip.cli import main

    out = tmp_path / "mb"
    assert main(["sweep", "--model", "multibody", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not out.exists()


def test_cli_sweep_model_multibody_refuses_a_folder_in_use(tmp_path, capsys):
    """While another sweep holds the folder's lock, a multibody sweep into it is refused in one line."""
    from drake_slip.cli import main
    from drake_slip.sweep import folder_lock

    with folder_lock(tmp_path):
        assert main(["sweep", "--model", "multibody", "--out", str(tmp_path), "--duration", "0.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "in use by another sweep" in err[0], err
    assert not (tmp_path / "walking_sweep.csv").exists()
