"""TwoMassLipmPlant: structure, derivatives against docs/model.md §1, closed-form tracking, hybrid events.

The references are docs/model.md's formulas written out here and the closed forms of `analysis`
(trajectory, state_trajectory), whose own correctness tests/test_analysis.py proves against
numerical integration. Event times come from a scalar root solve (brentq) on those closed forms.
Simulations use diagram.make_simulator (RK3, accuracy 1e-7 on the integrator and the Context).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem, PortDataType
from pydrake.systems.primitives import ConstantVectorSource
from scipy.optimize import brentq

from drake_slip import analysis, hybrid
from drake_slip.diagram import DEFAULT_ACCURACY, WalkerHandles, build_diagram, make_simulator
from drake_slip.hybrid import EventKind, EventLog, WalkerState
from drake_slip.labels import Mode
from drake_slip.params import Terrain, WalkerParams
from drake_slip.systems import TwoMassLipmPlant

P = WalkerParams()  # m1 = 65 kg, m2 = 5 kg, z_c = 1 m, g = 9.81 m/s^2, u_max = 0.05 m
R1 = (P.m1 + P.m2) / P.m1
W_N = math.sqrt(P.g / P.z_c)
PERIOD = 1e-3  # the plant's default control period [s]
MODES = (Mode.STICK, Mode.SLIP_FORWARD, Mode.SLIP_BACKWARD)

# --- Tolerances -------------------------------------------------------------------------------
# Derivatives: the plant and the hand formula evaluate the same few float operations in another
# order on O(1..100) numbers: a few ulps.
DERIV_RTOL = 1e-12
DERIV_ATOL = 1e-12  # [m/s^2]
# Tracking [m, m/s] (the brief's): with steps capped at the 1 ms control period, RK3 at 1e-7 makes
# ~1e-8 over 1 s sticking; on a slip mode's stable manifold only round-off (1e-16) is amplified,
# by e^(omega_s 1 s) ~ 1e5, to ~1e-11.
TRACK_TOL = 1e-6
# Witness event times [s] (the brief's): RK3's localization error is ~0.3 x accuracy (docs/drake.md §1),
# i.e. ~3e-8 s at the default 1e-7; 30x headroom.
EVENT_TOL = 1e-6
# Sample-time events [s]: the plant's periodic event runs at k * period exactly (float round-off ~1e-16).
TICK_TOL = 1e-9
# The state recorded at a witness event vs the closed form at the analytic time: tracking error
# plus the speed (< 2 m/s, < 5 m/s^2 here) times the event-time error.
EVENT_STATE_TOL = TRACK_TOL + 5.0 * EVENT_TOL
# Reset maps are one subtraction or a copy on O(1) numbers.
RESET_TOL = 1e-12
# Coulomb force [N]: masses ~1e2 kg times accelerations ~1e2 m/s^2, summed with cancellation: ~1e-11 N.
FORCE_TOL = 1e-9
ROOT_XTOL = 1e-14  # brentq on the closed forms [s]
# Ticks of Drake's periodic events are float multiples of the period; sources switch this much early.
TIME_EPS = 1e-12  # [s]
FAR = 1e9  # max_reach [m] for open-loop runs: no fall monitor
HUGE_MU = 1e6  # a friction coefficient no CoP offset or lean in these tests can exceed


def model_com_acc(delta, u_applied, p=P):
    """x_c_ddot = omega_n^2 (delta + r1 u_r) in every mode (docs/model.md §1)."""
    r1 = (p.m1 + p.m2) / p.m1
    return (p.g / p.z_c) * (delta + r1 * u_applied)


def model_foot_acc(delta, u_applied, mode, mu, p=P):
    """x_f_ddot: 0 sticking; -(m1 omega_n^2/m2)(delta + r1 u_r +- r1 mu z_c) sliding forward/backward
    (docs/model.md §1)."""
    r1 = (p.m1 + p.m2) / p.m1
    if mode is Mode.STICK:
        return 0.0
    sign = 1.0 if mode is Mode.SLIP_FORWARD else -1.0
    return -(p.m1 * (p.g / p.z_c) / p.m2) * (delta + r1 * u_applied + sign * r1 * mu * p.z_c)


def clip(u, p=P):
    return min(max(u, -p.u_max), p.u_max)


# --- Test systems -----------------------------------------------------------------------------


class ScheduledValue(LeafSystem):
    """A vector source: `during` for t_on <= t < t_off [s], `otherwise` else (a direct function of time)."""

    def __init__(self, otherwise, during, t_on, t_off=math.inf):
        super().__init__()
        self._values = (np.asarray(otherwise, dtype=float), np.asarray(during, dtype=float))
        self._window = (t_on - TIME_EPS, t_off - TIME_EPS)
        self.DeclareVectorOutputPort("value", len(otherwise), self._calc, prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, output):
        on = self._window[0] <= context.get_time() < self._window[1]
        output.SetFromVector(self._values[int(on)])


class HeldValue(LeafSystem):
    """A scalar zero-order hold: a periodic discrete update sets the held value to `after` from t_k on."""

    def __init__(self, before, after, t_k, period=PERIOD):
        super().__init__()
        self._after, self._t_k = after, t_k
        self._held = self.DeclareDiscreteState(BasicVector([before]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("value", self._held)

    def _update(self, context, discrete_state):
        if context.get_time() >= self._t_k - TIME_EPS:
            discrete_state.get_mutable_vector(0).SetAtIndex(0, self._after)


def open_loop(
    *,
    terrain,
    u_r=0.0,
    ankle=None,
    step=None,
    trigger=None,
    landing=None,
    step_model="paper",
    control_period=PERIOD,
    accuracy=DEFAULT_ACCURACY,
):
    """The plant with a constant (or given) ankle source and optional step inputs, simulated by
    diagram.make_simulator; returns (simulator, dut, dut_context)."""
    builder = DiagramBuilder()
    dut = builder.AddNamedSystem(
        "plant",
        TwoMassLipmPlant(
            params=P, terrain=terrain, step_model=step_model, control_period=control_period, max_reach=FAR
        ),
    )
    ankle = ankle if ankle is not None else ConstantVectorSource([u_r])
    builder.AddSystem(ankle)
    builder.Connect(ankle.GetOutputPort(_port_name(ankle)), dut.GetInputPort("ankle_cop_offset"))
    if step is not None:
        builder.AddSystem(step)
        builder.Connect(step.GetOutputPort(_port_name(step)), dut.GetInputPort("step_command"))
    if trigger is not None:
        for value, name in ((trigger, "step_trigger"), (landing, "step_landing")):
            source = builder.AddSystem(ConstantVectorSource([value]))
            builder.Connect(source.GetOutputPort("y0"), dut.GetInputPort(name))
    diagram = builder.Build()
    simulator = make_simulator(diagram, WalkerHandles(dut, None, None, None, {}), accuracy=accuracy)
    return simulator, dut, dut.GetMyContextFromRoot(simulator.get_context())


def _port_name(source):
    return "y0" if isinstance(source, ConstantVectorSource) else "value"


def kinds(events):
    return [e.kind for e in events]


# =============================================================================================
# Structure


def test_ports_by_name_size_and_type():
    """Inputs ankle_cop_offset 1, step_command 2, step_trigger 1, step_landing 1; vector outputs
    state 4, contact_mode 1, delta 2, applied_cop_offset 1, friction_coefficient 1; events abstract."""
    dut = TwoMassLipmPlant()
    inputs = {"ankle_cop_offset": 1, "step_command": 2, "step_trigger": 1, "step_landing": 1}
    outputs = {"state": 4, "contact_mode": 1, "delta": 2, "applied_cop_offset": 1, "friction_coefficient": 1}
    assert dut.num_input_ports() == len(inputs)
    assert dut.num_output_ports() == len(outputs) + 1
    for name, size in inputs.items():
        port = dut.GetInputPort(name)
        assert port.get_data_type() == PortDataType.kVectorValued, name
        assert port.size() == size, name
    for name, size in outputs.items():
        port = dut.GetOutputPort(name)
        assert port.get_data_type() == PortDataType.kVectorValued, name
        assert port.size() == size, name
    assert dut.GetOutputPort("events").get_data_type() == PortDataType.kAbstractValued
    assert isinstance(dut.GetOutputPort("events").Allocate(), AbstractValue)


@pytest.mark.parametrize("control_period", (PERIOD, None))
def test_state_layout_and_default_context(control_period):
    """4 continuous states, one 2-vector discrete group (mode, held u_r), one abstract event log;
    the default context is at rest at the origin, sticking, with no events."""
    dut = TwoMassLipmPlant(control_period=control_period)
    assert dut.num_continuous_states() == 4
    assert dut.num_discrete_state_groups() == 1
    assert dut.num_abstract_states() == 1
    context = dut.CreateDefaultContext()
    assert context.get_discrete_state(0).size() == 2
    assert dut.get_state(context) == WalkerState(0.0, 0.0, 0.0, 0.0)
    assert dut.get_mode(context) is Mode.STICK
    assert dut.get_events(context) == ()
    assert isinstance(dut.GetOutputPort("events").Eval(context), EventLog)


def test_defaults():
    """Defaults: paper step model, 1 ms control period, WalkerParams() and Terrain() (mu = 0.8)."""
    dut = TwoMassLipmPlant()
    assert dut.step_model == "paper"
    assert dut.control_period == 1e-3
    assert dut.params == WalkerParams()
    assert dut.terrain == Terrain() and dut.terrain.mu == 0.8


@pytest.mark.parametrize(
    "kwargs",
    [
        {"step_model": "teleport"},
        {"step_model": ""},
        {"control_period": 0.0},
        {"control_period": -1e-3},
        {"control_period": math.nan},
        {"control_period": math.inf},
        {"params": "heavy"},
        {"terrain": 0.8},
    ],
)
def test_constructor_rejects_bad_arguments(kwargs):
    """A bad step_model, a non-positive or non-finite control_period, or wrong types raise ValueError."""
    with pytest.raises(ValueError):
        TwoMassLipmPlant(**kwargs)


@pytest.mark.parametrize("control_period", (PERIOD, None))
def test_no_algebraic_loop_through_the_plant(control_period):
    """state and contact_mode never feed through from an input (so plant -> controller -> plant is
    loop-free); only the live applied_cop_offset (control_period None) depends on ankle_cop_offset."""
    dut = TwoMassLipmPlant(control_period=control_period)
    for out in ("state", "contact_mode", "delta", "friction_coefficient", "events"):
        for inp in ("ankle_cop_offset", "step_command", "step_trigger", "step_landing"):
            assert not dut.HasDirectFeedthrough(dut.GetInputPort(inp).get_index(), dut.GetOutputPort(out).get_index())
    applied = dut.GetOutputPort("applied_cop_offset").get_index()
    assert dut.HasDirectFeedthrough(dut.GetInputPort("ankle_cop_offset").get_index(), applied) == (
        control_period is None
    )


# --- set_state and outputs --------------------------------------------------------------------

PATCHY = Terrain(mu=0.8, patches=((1.0, 2.0, 0.1), (3.0, 4.0, 0.0)))  # mu 0.8, 0.1 on [1, 2), 0 on [3, 4)


@pytest.mark.parametrize(
    ("x_c", "x_f", "x_f_dot", "u_r", "expected"),
    [
        (0.0, 0.0, 0.2, 0.0, Mode.SLIP_FORWARD),  # sliding forward
        (0.0, 0.0, -0.2, 0.0, Mode.SLIP_BACKWARD),  # sliding backward
        (1.4, 1.5, 0.0, 0.0, Mode.STICK),  # |delta| = 0.1 <= r1 0.1 z_c = 0.1077 on the patch
        (1.38, 1.5, 0.0, 0.0, Mode.SLIP_FORWARD),  # delta = -0.12 < -0.1077: CoM far behind
        (1.62, 1.5, 0.0, 0.0, Mode.SLIP_BACKWARD),  # delta = +0.12 > 0.1077: CoM far ahead
        (1.4, 1.5, 0.0, -0.01, Mode.SLIP_FORWARD),  # the held u_r shifts the cone: -0.1 - 0.0108 < -0.1077
        (1.4, 1.5, 0.0, 0.05, Mode.STICK),  # ... and back inside: -0.1 + 0.0538
        (0.38, 0.5, 0.0, 0.0, Mode.STICK),  # the same lean off the patch (mu = 0.8): sticks
        (3.5001, 3.5, 0.0, 0.0, Mode.SLIP_BACKWARD),  # frictionless: any lean slides
        (3.5, 3.5, 0.0, 0.0, Mode.STICK),  # ... except none
    ],
)
def test_set_state_infers_the_consistent_mode(x_c, x_f, x_f_dot, u_r, expected):
    """mode=None: sliding in x_f_dot's direction, else the friction cone at x_f under the held u_r
    (docs/model.md §1)."""
    dut = TwoMassLipmPlant(terrain=PATCHY)
    context = dut.CreateDefaultContext()
    dut.set_state(context, x_c=x_c, x_c_dot=0.3, x_f=x_f, x_f_dot=x_f_dot, u_r=u_r)
    assert dut.get_mode(context) is expected
    assert dut.GetOutputPort("contact_mode").Eval(context)[0] == float(expected)
    mu = PATCHY.mu_at(x_f)
    if x_f_dot == 0.0:
        assert expected is analysis.mode_at_rest(x_c - x_f, u_r, P, mu)
    assert dut.GetOutputPort("applied_cop_offset").Eval(context)[0] == u_r


@pytest.mark.parametrize(
    ("mode", "x_f_dot"),
    [("stick", 0.1), ("stick", -0.1), ("slip-forward", -0.1), ("slip-backward", 0.1), (Mode.STICK, 1e-12)],
)
def test_set_state_rejects_a_mode_inconsistent_with_the_foot_velocity(mode, x_f_dot):
    """A sticking foot must be at rest, a forward (backward) slide needs x_f_dot >= 0 (<= 0): ValueError."""
    dut = TwoMassLipmPlant()
    context = dut.CreateDefaultContext()
    with pytest.raises(ValueError, match="inconsistent"):
        dut.set_state(context, x_c=0.0, x_c_dot=0.0, x_f=0.0, x_f_dot=x_f_dot, mode=mode)


@pytest.mark.parametrize("field", ("x_c", "x_c_dot", "x_f", "x_f_dot", "u_r"))
@pytest.mark.parametrize("bad", (math.nan, math.inf, -math.inf))
def test_set_state_rejects_non_finite_values(field, bad):
    """NaN or inf in any state field or in u_r raises ValueError and leaves the context untouched."""
    dut = TwoMassLipmPlant()
    context = dut.CreateDefaultContext()
    values = {"x_c": 0.1, "x_c_dot": 0.2, "x_f": 0.0, "x_f_dot": 0.0, "u_r": 0.0, field: bad}
    with pytest.raises(ValueError):
        dut.set_state(context, **values)
    assert dut.get_state(context) == WalkerState(0.0, 0.0, 0.0, 0.0)


def test_set_state_rejects_unknown_mode():
    """An unknown mode label raises ValueError."""
    dut = TwoMassLipmPlant()
    with pytest.raises(ValueError):
        dut.set_state(dut.CreateDefaultContext(), x_c=0.0, x_c_dot=0.0, x_f=0.0, mode="hover")


def test_set_state_rejects_a_slip_label_the_friction_cone_contradicts():
    """A foot at rest labelled slip-forward inside the cone (it sticks, docs/model.md §1) is inconsistent:
    ValueError."""
    dut = TwoMassLipmPlant(terrain=Terrain(mu=0.8))
    context = dut.CreateDefaultContext()
    assert analysis.mode_at_rest(0.05, 0.0, P, 0.8) is Mode.STICK
    with pytest.raises(ValueError):
        dut.set_state(context, x_c=0.05, x_c_dot=0.0, x_f=0.0, x_f_dot=0.0, mode="slip-forward")


@pytest.mark.parametrize("x_f", (0.5, 1.5, 3.5))
def test_outputs_report_state_delta_and_friction_under_the_foot(x_f):
    """state = [x_c, x_c_dot, x_f, x_f_dot], delta = [x_c - x_f, x_c_dot - x_f_dot], friction_coefficient
    = terrain.mu_at(x_f), applied_cop_offset = the held u_r clipped to u_max."""
    dut = TwoMassLipmPlant(terrain=PATCHY)
    context = dut.CreateDefaultContext()
    dut.set_state(context, x_c=x_f - 0.02, x_c_dot=0.7, x_f=x_f, x_f_dot=0.25, u_r=0.2)
    np.testing.assert_array_equal(dut.GetOutputPort("state").Eval(context), [x_f - 0.02, 0.7, x_f, 0.25])
    np.testing.assert_allclose(dut.GetOutputPort("delta").Eval(context), [-0.02, 0.45], rtol=0, atol=RESET_TOL)
    assert dut.GetOutputPort("friction_coefficient").Eval(context)[0] == PATCHY.mu_at(x_f)
    assert dut.GetOutputPort("applied_cop_offset").Eval(context)[0] == P.u_max
    assert dut.GetOutputPort("events").Eval(context).records == ()


# =============================================================================================
# Derivatives (docs/model.md §1) on a grid

U_GRID = (-0.2, -0.05, -0.013, 0.0, 0.031, 0.05, 0.2)  # [m]; +-0.2 saturate at u_max = 0.05
FOOT_GRID = (0.5, 1.5, 3.5)  # [m]: mu = 0.8, 0.1, 0.0 on PATCHY


def _grid_states(rng, mode, n=4):
    """(x_c, x_c_dot, x_f, x_f_dot) with the foot velocity of the mode's sign; x_f on each friction patch."""
    for x_f in FOOT_GRID:
        for _ in range(n):
            speed = rng.uniform(0.05, 1.5)
            x_f_dot = {Mode.STICK: 0.0, Mode.SLIP_FORWARD: speed, Mode.SLIP_BACKWARD: -speed}[mode]
            yield x_f + rng.uniform(-0.4, 0.4), rng.uniform(-1.5, 1.5), x_f, x_f_dot


def _expected_derivatives(x, u_applied, mode, mu):
    delta = x[0] - x[2]
    return [x[1], model_com_acc(delta, u_applied), x[3], model_foot_acc(delta, u_applied, mode, mu)]


def _assert_model_flow(dut, context, derivatives, x, u, mode, mu):
    """The plant's derivatives in `context` are docs/model.md §1's flow with u_r = clip(u)."""
    dut.CalcTimeDerivatives(context, derivatives)
    np.testing.assert_allclose(
        derivatives.CopyToVector(),
        _expected_derivatives(x, clip(u), mode, mu),
        rtol=DERIV_RTOL,
        atol=DERIV_ATOL,
        err_msg=f"docs/model.md §1 flow, mode {mode.label}, mu {mu}, u_r {u}, x {x}",
    )


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.label)
def test_derivatives_match_model_with_the_held_cop_offset(mode):
    """control_period set: the flow uses the HELD u_r (clipped to u_max), not the live input, and equals
    docs/model.md §1."""
    rng = np.random.default_rng(20240601)
    dut = TwoMassLipmPlant(terrain=PATCHY)
    context = dut.CreateDefaultContext()
    derivatives = dut.AllocateTimeDerivatives()
    for x in _grid_states(rng, mode):
        mu = PATCHY.mu_at(x[2])
        for u in U_GRID:
            dut.GetInputPort("ankle_cop_offset").FixValue(context, [-0.7 * u + 0.01])  # ignored: not sampled yet
            dut.set_state(context, x_c=x[0], x_c_dot=x[1], x_f=x[2], x_f_dot=x[3], mode=mode, u_r=u)
            _assert_model_flow(dut, context, derivatives, x, u, mode, mu)


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.label)
def test_derivatives_match_model_with_the_live_input(mode):
    """control_period None: the flow reads ankle_cop_offset live (clipped to u_max) and equals docs/model.md §1."""
    rng = np.random.default_rng(20240602)
    dut = TwoMassLipmPlant(terrain=PATCHY, control_period=None)
    context = dut.CreateDefaultContext()
    derivatives = dut.AllocateTimeDerivatives()
    for x in _grid_states(rng, mode):
        mu = PATCHY.mu_at(x[2])
        dut.set_state(context, x_c=x[0], x_c_dot=x[1], x_f=x[2], x_f_dot=x[3], mode=mode, u_r=0.0)
        for u in U_GRID:
            dut.GetInputPort("ankle_cop_offset").FixValue(context, [u])
            _assert_model_flow(dut, context, derivatives, x, u, mode, mu)
            assert dut.GetOutputPort("applied_cop_offset").Eval(context)[0] == clip(u)


@pytest.mark.parametrize("mode", (Mode.SLIP_FORWARD, Mode.SLIP_BACKWARD), ids=lambda m: m.label)
def test_sliding_foot_feels_coulomb_friction(mode):
    """Sliding, the ground force F_x = m1 x_c_ddot + m2 x_f_ddot is -sgn(x_f_dot) mu (m1 + m2) g (Coulomb),
    whatever the lean and CoP offset: a law the flow formulas are not written in."""
    rng = np.random.default_rng(20240603)
    dut = TwoMassLipmPlant(terrain=PATCHY)
    context = dut.CreateDefaultContext()
    derivatives = dut.AllocateTimeDerivatives()
    for x in _grid_states(rng, mode):
        mu = PATCHY.mu_at(x[2])
        for u in U_GRID:
            dut.set_state(context, x_c=x[0], x_c_dot=x[1], x_f=x[2], x_f_dot=x[3], mode=mode, u_r=u)
            dut.CalcTimeDerivatives(context, derivatives)
            _, acc_c, _, acc_f = derivatives.CopyToVector()
            force = P.m1 * acc_c + P.m2 * acc_f
            assert force == pytest.approx(-np.sign(x[3]) * mu * (P.m1 + P.m2) * P.g, abs=FORCE_TOL)


def test_live_input_must_be_finite():
    """control_period None: a NaN ankle input raises ValueError instead of integrating NaN."""
    dut = TwoMassLipmPlant(control_period=None)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("ankle_cop_offset").FixValue(context, [math.nan])
    with pytest.raises(ValueError, match="finite"):
        dut.CalcTimeDerivatives(context, dut.AllocateTimeDerivatives())


# =============================================================================================
# The plant alone under a constant u_r tracks the closed form (analysis.state_trajectory)

U_TRACK = 0.02  # [m]
MU_SLIP = 0.1


def _on_stable_manifold(mode, mu, u_r, offset, foot_speed):
    """A state (x_c, x_c_dot, x_f, x_f_dot) converging to the slip saddle delta = -c: divergent margin 0,
    delta - (-c) = offset [m]. A divergent part would grow by e^(omega_s 1 s) ~ 1e5 (docs/model.md §2)."""
    w_s = math.sqrt(((P.m1 + P.m2) / P.m2) * P.g / P.z_c)
    k = mu * P.z_c if mode is Mode.SLIP_FORWARD else -mu * P.z_c
    c = k + R1 * u_r
    delta0 = -c + offset
    delta_dot0 = -w_s * offset  # m = delta + delta_dot/omega_s + c = 0
    return (0.0, delta_dot0 + foot_speed, -delta0, foot_speed)


TRACK_CASES = {
    # A sticking walker falling forward, friction it can never exceed.
    "stick": (Mode.STICK, HUGE_MU, (0.0, 0.4, 0.1, 0.0)),
    # Sliding forward (backward) with a convergent lean transient; the foot speed keeps its sign.
    "slip-forward": (Mode.SLIP_FORWARD, MU_SLIP, _on_stable_manifold(Mode.SLIP_FORWARD, MU_SLIP, U_TRACK, -0.1, 1.5)),
    "slip-backward": (
        Mode.SLIP_BACKWARD,
        MU_SLIP,
        _on_stable_manifold(Mode.SLIP_BACKWARD, MU_SLIP, U_TRACK, 0.1, -1.5),
    ),
}


@pytest.mark.parametrize("case", TRACK_CASES)
def test_plant_tracks_closed_form_for_one_second(case):
    """Under a constant u_r the Drake plant (make_simulator defaults) stays within 1e-6 m, m/s of
    analysis.state_trajectory for 1 s in each mode, with no contact event."""
    mode, mu, x0 = TRACK_CASES[case]
    times = np.linspace(0.0, 1.0, 201)
    reference = np.array(analysis.state_trajectory(*x0, times, P, mode, mu, U_TRACK))
    # The chosen start stays in its mode for the whole second (else the comparison is meaningless).
    if mode is Mode.STICK:
        assert np.all(analysis.friction_cone_margin(reference[0] - reference[2], U_TRACK, P, mu) > 0)
    else:
        assert np.all(np.sign(reference[3]) == np.sign(x0[3]))
    simulator, dut, context = open_loop(terrain=Terrain(mu=mu), u_r=U_TRACK)
    dut.set_state(context, x_c=x0[0], x_c_dot=x0[1], x_f=x0[2], x_f_dot=x0[3], u_r=U_TRACK)
    assert dut.get_mode(context) is mode
    for i, t in enumerate(times[1:], start=1):
        simulator.AdvanceTo(t)
        np.testing.assert_allclose(
            dut.get_state(context),
            reference[:, i],
            rtol=0,
            atol=TRACK_TOL,
            err_msg=f"closed form (docs/model.md §2) vs plant at t = {t} s, {mode.label}",
        )
    assert dut.get_mode(context) is mode
    assert dut.get_events(context) == ()


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.label)
def test_plant_tracks_closed_form_from_random_states(mode):
    """From seeded random states (divergent part included) the plant tracks state_trajectory over a
    short horizon (e^(omega t) = 10) in each mode, with the applied u_r clipped to u_max."""
    rng = np.random.default_rng(7 + int(mode))
    w = W_N if mode is Mode.STICK else math.sqrt(((P.m1 + P.m2) / P.m2) * P.g / P.z_c)
    horizon = math.log(10.0) / w
    mu = HUGE_MU if mode is Mode.STICK else 0.2
    for u in (rng.uniform(-P.u_max, P.u_max), rng.uniform(-P.u_max, P.u_max), 0.3):  # 0.3 m saturates
        if mode is Mode.STICK:
            x0 = (rng.uniform(-0.2, 0.2), rng.uniform(-1.0, 1.0), 0.0, 0.0)
        else:
            # Leaning (and falling) away from the slide's direction: the foot accelerates the way it slides.
            s = 1.0 if mode is Mode.SLIP_FORWARD else -1.0
            delta0, delta_dot0 = -s * rng.uniform(0.25, 0.4), -s * rng.uniform(0.0, 0.5)
            x_f_dot = s * rng.uniform(0.1, 1.0)
            x0 = (delta0, delta_dot0 + x_f_dot, 0.0, x_f_dot)
        times = np.linspace(0.0, horizon, 41)
        reference = np.array(analysis.state_trajectory(*x0, times, P, mode, mu, clip(u)))
        if mode is not Mode.STICK:
            assert np.all(np.sign(reference[3]) == np.sign(x0[3])), "the chosen slide must not end"
        simulator, dut, context = open_loop(terrain=Terrain(mu=mu), u_r=u)
        dut.set_state(context, x_c=x0[0], x_c_dot=x0[1], x_f=x0[2], x_f_dot=x0[3], mode=mode, u_r=u)
        simulator.AdvanceTo(horizon)
        np.testing.assert_allclose(dut.get_state(context), reference[:, -1], rtol=0, atol=TRACK_TOL)
        assert dut.get_events(context) == ()


# =============================================================================================
# Events at analytic times, and the state after each equals its reset map


@pytest.mark.parametrize(
    ("delta_dot0", "u_r", "expected"),
    [(0.3, 0.01, Mode.SLIP_BACKWARD), (-0.3, 0.01, Mode.SLIP_FORWARD), (-0.25, -0.04, Mode.SLIP_FORWARD)],
)
def test_slip_onset_at_the_analytic_time(delta_dot0, u_r, expected):
    """Sticking, the CoM drifts until |delta + r1 u_r| = r1 mu z_c: one slip_onset within 1e-6 s of the
    closed-form time, continuous state unchanged, sliding away from the CoM (docs/model.md §1 table)."""
    mu = 0.2
    limit = R1 * mu * P.z_c

    def cone(t):
        return abs(analysis.trajectory(0.0, delta_dot0, t, P, Mode.STICK, mu, u_r)[0] + R1 * u_r) - limit

    t_star = brentq(cone, 0.0, 2.0, xtol=ROOT_XTOL)
    simulator, dut, context = open_loop(terrain=Terrain(mu=mu), u_r=u_r)
    dut.set_state(context, x_c=0.0, x_c_dot=delta_dot0, x_f=0.0, u_r=u_r)
    assert dut.get_mode(context) is Mode.STICK
    simulator.AdvanceTo(t_star + 0.02)
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.SLIP_ONSET]
    (onset,) = events
    assert onset.t == pytest.approx(t_star, abs=EVENT_TOL)
    assert (onset.mode_before, onset.mode_after) == (Mode.STICK, expected)
    assert onset.after == onset.before  # no jump at a slip onset
    assert onset.mu == mu
    expected_state = analysis.state_trajectory(0.0, delta_dot0, 0.0, 0.0, t_star, P, Mode.STICK, mu, u_r)
    np.testing.assert_allclose(onset.before, expected_state, rtol=0, atol=EVENT_STATE_TOL)
    assert dut.get_mode(context) is expected


# Sliding forward, decelerating (delta + r1 u_r > -r1 mu z_c): (x0, u_r, mode the foot stops in).
SLIP_END_CASES = {
    "sticks": ((0.0, 0.2, 0.1, 0.3), 0.01, Mode.STICK),  # stops inside the cone
    "sticks-backward": ((0.0, -0.2, -0.1, -0.3), -0.01, Mode.STICK),  # the mirror image
    "reverses": ((0.3, 0.2, 0.0, 0.2), 0.0, Mode.SLIP_BACKWARD),  # stops with delta = 0.3 > r1 mu z_c
}


@pytest.mark.parametrize("case", SLIP_END_CASES)
def test_slip_end_at_the_analytic_time(case):
    """A slide ends when x_f_dot reaches 0 (closed-form root, within 1e-6 s); after it x_f_dot = 0 and the
    mode is mode_at_rest: sticking inside the cone, reversing into a backward slide beyond it (docs/model.md §1)."""
    x0, u_r, expected = SLIP_END_CASES[case]
    mu = 0.1
    mode0 = Mode.SLIP_FORWARD if x0[3] > 0 else Mode.SLIP_BACKWARD

    def foot_speed(t):
        return analysis.state_trajectory(*x0, t, P, mode0, mu, u_r)[3]

    t_star = brentq(foot_speed, 0.0, 1.0, xtol=ROOT_XTOL)
    simulator, dut, context = open_loop(terrain=Terrain(mu=mu), u_r=u_r)
    dut.set_state(context, x_c=x0[0], x_c_dot=x0[1], x_f=x0[2], x_f_dot=x0[3], u_r=u_r)
    assert dut.get_mode(context) is mode0
    t_after = t_star + 0.02
    simulator.AdvanceTo(t_after)
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.SLIP_END]
    (end,) = events
    assert end.t == pytest.approx(t_star, abs=EVENT_TOL)
    expected_before = analysis.state_trajectory(*x0, t_star, P, mode0, mu, u_r)
    np.testing.assert_allclose(end.before, expected_before, rtol=0, atol=EVENT_STATE_TOL)
    # hybrid.slip_end_reset: the foot stops, nothing else jumps; the cone picks the next mode.
    assert end.after == end.before._replace(x_f_dot=0.0)
    assert end.mode_before is mode0
    assert end.mode_after is expected
    assert end.mode_after is analysis.mode_at_rest(end.after.delta, u_r, P, mu)
    assert (end.after, end.mode_after) == hybrid.slip_end_reset(end.before, u_r, P, mu)
    # And then it carries on in that mode: sticking in place, or sliding backward.
    x = dut.get_state(context)
    assert dut.get_mode(context) is expected
    if expected is Mode.STICK:
        assert (x.x_f, x.x_f_dot) == (end.after.x_f, 0.0)
    else:
        reference = analysis.state_trajectory(*end.after, t_after - end.t, P, expected, mu, u_r)
        np.testing.assert_allclose(x, reference, rtol=0, atol=EVENT_STATE_TOL)
        assert x.x_f_dot < 0.0


@pytest.mark.parametrize(
    ("x0", "mu", "landing"),
    [((0.0, 1.28, 0.3, 0.0), 0.8, -0.25), ((0.0, 0.5, -0.2, -0.5), 0.1, -0.1)],
    ids=("from-stick", "from-backward-slide"),
)
def test_heel_strike_at_the_analytic_time(x0, mu, landing):
    """delta rising through step_trigger lands the new foot (within 1e-6 s of the closed form): x_f+ =
    x_c - step_landing at rest, CoM unchanged, mode by the cone at the new foot; exactly one event."""
    trigger = 0.3
    mode0 = Mode.STICK if x0[3] == 0.0 else Mode.SLIP_BACKWARD
    delta0, delta_dot0 = x0[0] - x0[2], x0[1] - x0[3]

    def to_trigger(t):
        return analysis.trajectory(delta0, delta_dot0, t, P, mode0, mu)[0] - trigger

    t_star = brentq(to_trigger, 0.0, 1.0, xtol=ROOT_XTOL)
    simulator, dut, context = open_loop(terrain=Terrain(mu=mu), trigger=trigger, landing=landing)
    dut.set_state(context, x_c=x0[0], x_c_dot=x0[1], x_f=x0[2], x_f_dot=x0[3])
    assert dut.get_mode(context) is mode0
    simulator.AdvanceTo(t_star + 0.05)  # well before delta climbs from `landing` back to the trigger
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.HEEL_STRIKE]
    (strike,) = events
    assert strike.t == pytest.approx(t_star, abs=EVENT_TOL)
    assert strike.before.delta == pytest.approx(trigger, abs=EVENT_STATE_TOL)
    assert strike.mode_before is mode0
    b, a = strike.before, strike.after
    assert (a.x_c, a.x_c_dot) == (b.x_c, b.x_c_dot)
    assert a.x_f == pytest.approx(b.x_c - landing, abs=RESET_TOL)
    assert a.x_f_dot == 0.0  # a gait foot lands at rest in both step models
    assert strike.mode_after is Mode.STICK is analysis.mode_at_rest(landing, 0.0, P, mu)
    assert (a, strike.mode_after) == hybrid.step_reset(b, mode0, landing, "paper", recovery=False)


def test_heel_strike_from_beyond_the_trigger_waits_for_delta_to_rise_through_it():
    """A sticking foot that starts with delta past step_trigger and moving back strikes only when
    delta, having turned round below the trigger, rises through it (the closed form's second
    crossing, within 1e-6 s): the touchdown guard is armed once delta is below the trigger."""
    trigger, landing, mu = 0.3, -0.2, 0.8
    delta0, delta_dot0 = 0.35, -0.8  # turns round at delta = 0.24 (orbital energy < 0)

    def to_trigger(t):
        return analysis.trajectory(delta0, delta_dot0, t, P, Mode.STICK, mu)[0] - trigger

    t_turn = math.atanh(-delta_dot0 / (W_N * delta0)) / W_N  # delta_dot = 0
    t_down = brentq(to_trigger, 0.0, t_turn, xtol=ROOT_XTOL)
    t_up = brentq(to_trigger, t_turn, 2.0, xtol=ROOT_XTOL)
    simulator, dut, context = open_loop(terrain=Terrain(mu=mu), trigger=trigger, landing=landing)
    dut.set_state(context, x_c=delta0, x_c_dot=delta_dot0, x_f=0.0)
    simulator.AdvanceTo(t_up + 0.05)
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.HEEL_STRIKE]
    assert t_down < t_turn < events[0].t
    assert events[0].t == pytest.approx(t_up, abs=EVENT_TOL)
    assert events[0].before.delta == pytest.approx(trigger, abs=EVENT_STATE_TOL)


def test_dynamics_is_bit_identical_to_flow_and_cone_margin():
    """hybrid.Dynamics (the plant's hot path) returns exactly hybrid.flow and analysis.friction_cone_margin,
    bit for bit, on random states, inputs, modes and friction, for two walkers."""
    rng = np.random.default_rng(13)
    for p in (P, WalkerParams(m1=50.0, m2=7.3, z_c=0.87, g=9.7, u_max=0.04)):
        dynamics = hybrid.Dynamics(p)
        for _ in range(3000):
            x = WalkerState(*rng.uniform(-3.0, 3.0, 4).tolist())
            u, mu = float(rng.uniform(-p.u_max, p.u_max)), float(rng.choice([0.0, 0.1, rng.uniform(0.0, 1.0)]))
            mode = MODES[int(rng.integers(3))]
            assert dynamics.flow(x.x_c_dot, x.x_f_dot, x.x_c - x.x_f, u, float(mode), mu) == hybrid.flow(
                x, u, p, mode, mu
            )
            assert dynamics.cone_margin(x.x_c - x.x_f, u, mu) == analysis.friction_cone_margin(x.delta, u, p, mu)


# =============================================================================================
# Transitions that no witness can see: input jumps and steps at control samples

T_TICK = 0.011  # a control sample [s]
MU_JUMP = 0.1  # r1 mu z_c = 0.1077 m


def test_cop_jump_at_a_sample_starts_the_slip_at_that_instant():
    """u_r jumping at a sample (0 -> u_max) so that delta + r1 u_r leaves the cone starts the slip at
    that very sample (to 1e-9 s), not later: the witness cannot see the jump (docs/drake.md §0.3)."""
    delta0 = 0.08  # inside the cone with u_r = 0, outside once r1 u_max = 0.054 is added
    assert analysis.mode_at_rest(delta0, 0.0, P, MU_JUMP) is Mode.STICK
    simulator, dut, context = open_loop(terrain=Terrain(mu=MU_JUMP), ankle=ScheduledValue([0.0], [P.u_max], T_TICK))
    dut.set_state(context, x_c=delta0, x_c_dot=0.0, x_f=0.0)
    simulator.AdvanceTo(T_TICK + 0.5 * PERIOD)
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.SLIP_ONSET]
    (onset,) = events
    assert onset.t == pytest.approx(T_TICK, abs=TICK_TOL)
    assert (onset.mode_before, onset.mode_after) == (Mode.STICK, Mode.SLIP_BACKWARD)
    assert onset.after == onset.before
    # Before the jump the cone held; with the new u_r it does not.
    assert analysis.friction_cone_margin(onset.before.delta, 0.0, P, MU_JUMP) > 0
    assert analysis.friction_cone_margin(onset.before.delta, P.u_max, P, MU_JUMP) < 0
    assert dut.GetOutputPort("applied_cop_offset").Eval(context)[0] == P.u_max


def test_held_input_jump_slips_when_the_plant_samples_it():
    """A zero-order-hold source updated at t_k is sampled by the plant one period later (updates at one
    instant all read the pre-update Context, docs/drake.md §2); the slip starts exactly then, with the
    applied u_r, not a period after."""
    simulator, dut, context = open_loop(terrain=Terrain(mu=MU_JUMP), ankle=HeldValue(0.0, P.u_max, T_TICK))
    dut.set_state(context, x_c=0.08, x_c_dot=0.0, x_f=0.0)
    simulator.AdvanceTo(T_TICK + 0.5 * PERIOD)
    assert dut.get_events(context) == ()
    assert dut.GetOutputPort("applied_cop_offset").Eval(context)[0] == 0.0
    simulator.AdvanceTo(T_TICK + 1.5 * PERIOD)
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.SLIP_ONSET]
    assert events[0].t == pytest.approx(T_TICK + PERIOD, abs=TICK_TOL)
    assert dut.GetOutputPort("applied_cop_offset").Eval(context)[0] == P.u_max


@pytest.mark.xfail(
    strict=True,
    reason="BUG: with control_period=None the per-step cone check (_on_sample) runs in the unrestricted-update "
    "phase, before other systems' discrete updates at the same instant, so a ZOH input jump that violates the "
    "cone is integrated as sticking for a whole step (here 1 ms) before the slip starts; the onset witness "
    "cannot fire because its value is already negative after the jump.",
)
def test_continuous_control_starts_the_slip_at_a_held_input_jump():
    """control_period None: the ankle input acts at once, so a ZOH jump out of the cone starts the slip at the jump."""
    simulator, dut, context = open_loop(
        terrain=Terrain(mu=MU_JUMP), ankle=HeldValue(0.0, P.u_max, T_TICK), control_period=None
    )
    dut.set_state(context, x_c=0.08, x_c_dot=0.0, x_f=0.0)
    simulator.AdvanceTo(T_TICK + 1.5 * PERIOD)
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.SLIP_ONSET]
    assert events[0].t == pytest.approx(T_TICK, abs=TICK_TOL)


def test_ankle_release_by_the_controller_starts_the_slip_at_that_tick():
    """Closed loop: bang-bang u_max holds a leaning walker inside the cone; the tick where the controller
    releases it (m_rs > hysteresis, closed form m(t) = m(0) e^(omega_n t)) is the slip onset, to 1e-9 s."""
    mu = 0.1
    a = R1 * P.u_max
    h = 0.005  # RecoveryPolicy().hysteresis [m]
    delta0, m0 = -0.147, -0.01  # recoverable: m_rs <= 0 < m_rs + a; inside the cone only with u_max
    delta_dot0 = W_N * (m0 - delta0)
    # Under u_max the margin m(u_max) = m_rs + a grows as e^(omega_n t); release at the first tick past m_rs = h.
    t_release = math.log((a + h) / (m0 + a)) / W_N
    t_tick = math.ceil(t_release / PERIOD) * PERIOD
    diagram, handles = build_diagram(params=P, terrain=Terrain(mu=mu))
    simulator = make_simulator(diagram, handles)
    dut = handles.plant
    context = dut.GetMyContextFromRoot(simulator.get_context())
    dut.set_state(context, x_c=delta0, x_c_dot=delta_dot0, x_f=0.0, u_r=P.u_max)
    assert dut.get_mode(context) is Mode.STICK
    simulator.AdvanceTo(t_tick + 0.5 * PERIOD)
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.SLIP_ONSET]
    (onset,) = events
    assert onset.t == pytest.approx(t_tick, abs=TICK_TOL)
    assert onset.mode_after is Mode.SLIP_FORWARD
    assert analysis.friction_cone_margin(onset.before.delta, P.u_max, P, mu) > 0  # held by the ankle ...
    assert analysis.friction_cone_margin(onset.before.delta, 0.0, P, mu) < 0  # ... until released
    assert dut.GetOutputPort("applied_cop_offset").Eval(context)[0] == 0.0


def test_recovery_step_outside_the_cone_slips_at_the_same_sample():
    """A recovery step [1, landing] at a sample lands x_f+ = x_c - landing; landing outside the new foot's
    cone starts the slip at that same instant: recovery_step then slip_onset, both at the sample."""
    landing = -0.3  # |landing| > r1 mu z_c = 0.1077
    step = ScheduledValue([0.0, 0.0], [1.0, landing], 0.007, 0.0075)  # requested at the 7 ms sample only
    simulator, dut, context = open_loop(terrain=Terrain(mu=MU_JUMP), step=step)
    dut.set_state(context, x_c=0.0, x_c_dot=0.9, x_f=0.0)
    simulator.AdvanceTo(0.0095)
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.RECOVERY_STEP, EventKind.SLIP_ONSET]
    step_event, onset = events
    assert step_event.t == pytest.approx(0.007, abs=TICK_TOL)
    assert onset.t == step_event.t
    b, a = step_event.before, step_event.after
    assert (a.x_c, a.x_c_dot, a.x_f_dot) == (b.x_c, b.x_c_dot, 0.0)
    assert a.x_f == pytest.approx(b.x_c - landing, abs=RESET_TOL)
    assert (step_event.mode_before, step_event.mode_after) == (Mode.STICK, Mode.STICK)
    assert onset.before == a and onset.after == a
    assert (onset.mode_before, onset.mode_after) == (Mode.STICK, Mode.SLIP_FORWARD)


def test_recovery_step_inside_the_cone_sticks():
    """A recovery step landing inside the cone is one event; the foot then stays put (sticking)."""
    landing = -0.05
    step = ScheduledValue([0.0, 0.0], [1.0, landing], 0.004, 0.0045)
    simulator, dut, context = open_loop(terrain=Terrain(mu=MU_JUMP), step=step)
    dut.set_state(context, x_c=0.0, x_c_dot=0.3, x_f=0.0)
    simulator.AdvanceTo(0.02)
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.RECOVERY_STEP]
    assert events[0].t == pytest.approx(0.004, abs=TICK_TOL)
    assert events[0].mode_after is Mode.STICK
    x = dut.get_state(context)
    assert (x.x_f, x.x_f_dot) == (events[0].after.x_f, 0.0)


@pytest.mark.parametrize("step_model", ("paper", "at_rest"))
def test_recovery_step_while_sliding_follows_the_step_model(step_model):
    """paper: a sliding foot lands sliding (x_f_dot, hence delta_dot, continuous, same mode); at_rest: it
    lands at rest and the cone at the new foot decides (docs/model.md §3.6)."""
    landing = -0.2
    step = ScheduledValue([0.0, 0.0], [1.0, landing], 0.003, 0.0035)
    simulator, dut, context = open_loop(terrain=Terrain(mu=MU_JUMP), step=step, step_model=step_model)
    dut.set_state(context, x_c=-0.3, x_c_dot=1.0, x_f=0.0, x_f_dot=0.8)  # sliding forward, accelerating
    simulator.AdvanceTo(0.0045)
    events = dut.get_events(context)
    step_event = events[0]
    assert step_event.kind is EventKind.RECOVERY_STEP
    assert step_event.t == pytest.approx(0.003, abs=TICK_TOL)
    b, a = step_event.before, step_event.after
    assert a.x_f == pytest.approx(b.x_c - landing, abs=RESET_TOL)
    assert (a.x_c, a.x_c_dot) == (b.x_c, b.x_c_dot)
    if step_model == "paper":
        assert kinds(events) == [EventKind.RECOVERY_STEP]
        assert a.x_f_dot == b.x_f_dot and a.delta_dot == pytest.approx(b.delta_dot, abs=RESET_TOL)
        assert step_event.mode_after is Mode.SLIP_FORWARD
    else:
        # At rest with delta+ = -0.2 < -r1 mu z_c: the new foot slides forward at once.
        assert kinds(events) == [EventKind.RECOVERY_STEP, EventKind.SLIP_ONSET]
        assert a.x_f_dot == 0.0 and step_event.mode_after is Mode.STICK
        assert events[1].t == step_event.t and events[1].mode_after is Mode.SLIP_FORWARD


def test_heel_strike_outside_the_cone_slips_at_touchdown():
    """A gait heel strike onto a slippery patch (landing outside r1 mu z_c there) starts the slip at the
    touchdown instant: heel_strike then slip_onset at the same t, with mu of the new foot."""
    trigger, landing = 0.3, -0.3
    x_c0, delta_dot0 = 0.0, 1.28
    t_star = brentq(
        lambda t: analysis.trajectory(-0.3, delta_dot0, t, P, Mode.STICK, 0.8)[0] - trigger, 0.0, 1.0, xtol=ROOT_XTOL
    )
    x_land = float(analysis.state_trajectory(x_c0, delta_dot0, 0.3, 0.0, t_star, P, Mode.STICK, 0.8)[0]) - landing
    terrain = Terrain(mu=0.8, patches=((x_land - 0.1, x_land + 0.1, 0.1),))
    simulator, dut, context = open_loop(terrain=terrain, trigger=trigger, landing=landing)
    dut.set_state(context, x_c=x_c0, x_c_dot=delta_dot0, x_f=0.3)
    simulator.AdvanceTo(t_star + 0.01)
    events = dut.get_events(context)
    assert kinds(events) == [EventKind.HEEL_STRIKE, EventKind.SLIP_ONSET]
    strike, onset = events
    assert strike.t == pytest.approx(t_star, abs=EVENT_TOL)
    assert onset.t == strike.t
    assert strike.after.x_f == pytest.approx(x_land, abs=EVENT_STATE_TOL)
    assert strike.mu == onset.mu == 0.1
    assert (onset.mode_before, onset.mode_after) == (Mode.STICK, Mode.SLIP_FORWARD)
    assert onset.before == strike.after == onset.after
