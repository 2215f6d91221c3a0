"""Audit of bad input across the public API: every refusal is a ValueError naming the field and the
allowed range, and a failing CLI command leaves no partial output behind.

The checks that other test files already make (WalkerParams fields out of range or NaN, malformed
patches, NaN states in classify, the classify CLI flags, the simulate option list) are not repeated;
this file covers the remaining entry points and the remaining kinds of bad value: wrong types and
shapes, unknown names, impossible limits, extreme-but-positive parameters, wrong objects and contexts.
"""

from __future__ import annotations

import dataclasses
import errno
import inspect
import math
import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drake_slip import Mode, Terrain, WalkerParams, analysis, hybrid, outputs, plots, verdict
from drake_slip.cli import main
from drake_slip.diagram import WalkerHandles, build_diagram, make_simulator
from drake_slip.hybrid import WalkerState
from drake_slip.policy import Memory, RecoveryPolicy, decide, recovery_landing
from drake_slip.scenarios import SCENARIOS, ScenarioConfig, build_for, run_scenario, scenario
from drake_slip.systems import PeriodicGait, RecoveryController, RegionClassifier, TwoMassLipmPlant
from drake_slip.walking import GaitSpec, regulating_landing

P = WalkerParams()
MODES_ALLOWED = "stick, slip-forward, slip-backward"
FINITE = "finite"
REAL = "real number"


def _refused(call, field: str, allowed: str | None):
    """Run `call`, expect a ValueError whose message names `field` (as a whole word) and `allowed`."""
    with pytest.raises(ValueError) as info:
        call()
    message = str(info.value)
    assert re.search(rf"(?<![\w.]){re.escape(field)}(?!\w)", message), f"{field!r} not named in: {message}"
    if allowed is not None:
        assert allowed in message, f"{allowed!r} not in: {message}"
    return message


# =============================================================================================
# analysis: every function, every argument, generated from the signatures

GOOD = {  # a valid value for every argument name the analysis functions use
    "delta": -0.1, "delta_dot": 0.3, "delta0": -0.1, "delta_dot0": 0.3, "t": 0.1, "p": P,
    "mode": Mode.SLIP_FORWARD, "mu": 0.15, "u_r": 0.0, "x_c": 0.0, "x_c_dot": 0.5, "x_f": 0.1,
    "x_f_dot": 0.2, "delta_d": 0.05, "delta_dot_d": 0.4, "m_rs": -0.01, "active": False,
    "hysteresis": 0.005, "margin": 0.0, "target": "rs", "delay": 0.05, "max_step": 0.3,
}  # fmt: skip
RAGGED = [[0.1], [0.1, 0.2]]
REAL_BAD = [(math.nan, FINITE), (math.inf, FINITE), (-math.inf, FINITE), ("0.1", REAL), (True, REAL),
            (1j, REAL), (RAGGED, REAL), (None, None), (np.array([0.1, math.nan]), FINITE)]  # fmt: skip
BAD = {  # argument name -> [(bad value, text the message must hold)]
    **{name: REAL_BAD for name in ("delta", "delta_dot", "delta0", "delta_dot0", "x_c", "x_c_dot",
                                   "x_f", "x_f_dot", "delta_d", "delta_dot_d", "m_rs", "margin")},
    "u_r": REAL_BAD + [(0.0501, "u_max"), (-1.0, "[-0.05, 0.05]"), (np.array([0.0, 0.06]), "u_max")],
    "t": [(math.nan, FINITE), ("1", REAL), (True, REAL)],
    "mu": [(-0.1, ">= 0"), (-1e-300, ">= 0"), (math.nan, ">= 0"), (math.inf, ">= 0"), ("0.1", REAL),
           (True, REAL), (np.array([0.1, -0.2]), ">= 0")],
    "mode": [("sideways", MODES_ALLOWED), (3, MODES_ALLOWED), (-1, MODES_ALLOWED), (True, MODES_ALLOWED),
             (1.0, MODES_ALLOWED), (None, MODES_ALLOWED), (np.array([0, 5]), "0, 1, 2"),
             (np.array([0.0, 1.0]), "0, 1, 2")],
    "p": [("heavy", "WalkerParams"), (None, "WalkerParams"), ({"m1": 65.0}, "WalkerParams")],
    "target": [("rx", "'rs'"), (None, "'rf'"), ("RS", "'rs'")],
    "delay": [(-0.1, ">= 0"), (math.nan, ">= 0"), (math.inf, ">= 0"), ("0", REAL)],
    "max_step": [(-1.0, ">= 0"), (math.nan, ">= 0"), (-math.inf, ">= 0"), (np.array([0.3, -0.1]), ">= 0")],
    "hysteresis": [(-1e-3, ">= 0"), (math.inf, ">= 0"), ("0", REAL)],
    "active": [("yes", "True or False"), (np.array([1, 0]), "True or False")],
}  # fmt: skip
NOT_REFUSED = {  # (function, argument): why a value that looks odd is a valid input there
    ("trajectory", "t"): "negative t is the closed form backwards in time",
}
# step_after_delay's delay must be >= 0 (a step cannot land before now); docs/model.md §3.7.
EXTRA = {"step_after_delay": {"t": [(-0.1, ">= 0"), (-math.inf, ">= 0")]}}
# region_from_margin takes +-inf (an overflowed margin keeps its sign); only NaN and non-reals are bad.
REPLACE = {("region_from_margin", "m_rs"): [(math.nan, "NaN"), (np.array([0.1, math.nan]), "NaN"), ("0.1", REAL),
                                            (True, REAL), (1j, REAL), (RAGGED, REAL), (None, None)]}  # fmt: skip


def _analysis_cases():
    cases = []
    for name in analysis.__all__:
        f = getattr(analysis, name)
        if not inspect.isfunction(f):
            continue
        params = list(inspect.signature(f).parameters)
        for arg in params:
            bads = REPLACE.get((name, arg), BAD.get(arg, []) + EXTRA.get(name, {}).get(arg, []))
            if (name, arg) in NOT_REFUSED:
                bads = [b for b in bads if not (isinstance(b[0], float) and b[0] < 0)]
            for i, (value, allowed) in enumerate(bads):
                kwargs = {a: GOOD[a] for a in params}
                kwargs[arg] = value
                cases.append(pytest.param(f, kwargs, arg, allowed, id=f"{name}-{arg}-{i}"))
    return cases


@pytest.mark.parametrize("f, kwargs, field, allowed", _analysis_cases())
def test_every_analysis_function_refuses_every_bad_argument(f, kwargs, field, allowed):
    """Every analysis.* function refuses every bad argument with a ValueError naming it and its range."""
    # Each analysis.* function raises a ValueError naming the bad argument and its range, for NaN, inf, wrong types
    # (str, bool, complex, ragged, None), out-of-range mu/delay/max_step, unknown modes/targets.
    _refused(lambda: f(**kwargs), field, allowed)


def _shape_cases():
    cases = []
    for name in analysis.__all__:
        f = getattr(analysis, name)
        if not inspect.isfunction(f):
            continue
        params = list(inspect.signature(f).parameters)
        arrays = [a for a in params if a in BAD and BAD[a] is REAL_BAD][:2]
        if name == "bang_bang_control":
            arrays = ["m_rs", "active"]
        if len(arrays) < 2:
            continue
        kwargs = {a: GOOD[a] for a in params}
        kwargs[arrays[0]] = np.full(3, GOOD[arrays[0]])
        kwargs[arrays[1]] = np.full(2, GOOD[arrays[1]])
        cases.append(pytest.param(f, kwargs, arrays, id=name))
    return cases


@pytest.mark.parametrize("f, kwargs, names", _shape_cases())
def test_arrays_of_different_shapes_are_refused_naming_both(f, kwargs, names):
    """Arrays that do not broadcast together raise a ValueError naming both arguments and their shapes."""
    message = _refused(lambda: f(**kwargs), names[0], "one shape")
    assert re.search(rf"\b{names[1]} \(2,\)", message), message
    assert re.search(rf"\b{names[0]} \(3,\)", message), message


@pytest.mark.parametrize("mode", list(Mode))
def test_mode_array_of_another_shape_is_refused(mode):
    """An int array of modes whose shape does not fit the states is refused, naming mode."""
    d = np.full(3, -0.1)
    _refused(lambda: analysis.classify(d, d, P, np.array([int(mode)] * 2), 0.1), "mode", "one shape")
    _refused(lambda: analysis.classify(d, d, P, mode, np.array([0.1, 0.2])), "mu", "one shape")


def test_classify_blocked_path_refuses_types_before_converting():
    """The large-array path of classify refuses complex and string arrays instead of casting them silently."""
    n = 2 * analysis._BLOCK + 1
    good = np.full(n, 0.1)
    for bad in (np.full(n, 0.1 + 0.5j), np.full(n, "0.1"), np.zeros(n, dtype=bool)):
        _refused(lambda bad=bad: analysis.classify(bad, good, P, Mode.STICK, 0.1), "delta", REAL)
        _refused(lambda bad=bad: analysis.classify(good, bad, P, Mode.STICK, 0.1), "delta_dot", REAL)


def test_region_from_margin_refuses_nan_on_both_paths():
    """A NaN margin would read as stable (NaN compares False): refused for a float and inside an array."""
    _refused(lambda: analysis.region_from_margin(math.nan, P), "m_rs", "NaN")
    _refused(lambda: analysis.region_from_margin(np.array([0.1, math.nan]), P), "m_rs", "NaN")
    # +-inf is a legitimate (overflowed) margin and keeps its sign.
    assert list(analysis.region_from_margin(np.array([math.inf, -math.inf]), P)) == [0, 2]


@pytest.mark.parametrize(
    "name, call",
    [
        ("classify", lambda p: analysis.classify(-0.1, 0.3, p, Mode.STICK, 0.1)),
        ("divergent_margin", lambda p: analysis.divergent_margin(-0.1, 0.3, p, Mode.STICK, 0.1)),
        ("region_from_margin", lambda p: analysis.region_from_margin(0.1, p)),
        ("friction_cone_margin", lambda p: analysis.friction_cone_margin(-0.1, 0.0, p, 0.1)),
        ("mode_at_rest", lambda p: analysis.mode_at_rest(-0.1, 0.0, p, 0.1)),
        ("com_acceleration", lambda p: analysis.com_acceleration(-0.1, 0.0, p)),
        ("foot_acceleration", lambda p: analysis.foot_acceleration(-0.1, 0.0, p, Mode.STICK, 0.1)),
        ("recovery_step", lambda p: analysis.recovery_step(-0.1, 0.3, p, Mode.STICK, 0.1)),
    ],
)
def test_scalar_fast_paths_refuse_a_wrong_params_object(name, call):
    """The float fast paths check p too: a wrong object is a ValueError, never an AttributeError or a value."""

    class Lookalike:  # duck-typed attributes would otherwise be used unchecked
        m1 = m2 = z_c = g = u_max = r1 = r2 = omega_n = omega_s = 1.0

    for bad in ("p", None, Lookalike()):
        _refused(lambda bad=bad: call(bad), "p", "WalkerParams")


# =============================================================================================
# Parameters, terrain, labels


@pytest.mark.parametrize(
    "kwargs, field, allowed",
    [
        ({"m1": 1e308, "m2": 1e308}, "m1 + m2", FINITE),
        ({"m1": 65.0, "m2": 1e-300}, "m1", "factor of about 1e15"),
        ({"m1": 1e-20, "m2": 5.0}, "m2", "factor of about 1e15"),
        ({"m1": 65.0, "m2": 1e20}, "m2", "factor of about 1e15"),
        ({"g": 1e-320, "z_c": 1e10}, "g/z_c", "> 0"),
        ({"g": 1e300, "z_c": 1e-300}, "g/z_c", FINITE),
        ({"m1": np.array([65.0])}, "m1", REAL),
        ({"u_max": "0.05"}, "u_max", REAL),
    ],
)
def test_params_whose_model_breaks_in_floating_point_are_refused(kwargs, field, allowed):
    """Positive but extreme parameters that break r1, r2, omega_n or r_omega in floats are refused."""
    # Positive but extreme parameters that would make r1, r2, omega_n or r_omega inf, 0 or a division by zero are
    # refused by WalkerParams itself, naming the fields.
    _refused(lambda: WalkerParams(**kwargs), field, allowed)


TINY_HEAVY = WalkerParams(m1=1e-300, m2=1e-300, z_c=1e-300, g=1e-150, u_max=1e300)  # accepted: omega = 1e75 1/s
WEAK = WalkerParams(z_c=10.0, g=0.1)  # omega_s < 1: a huge delta_dot/omega overflows


@pytest.mark.parametrize(
    "call, field, allowed",
    [
        (lambda: analysis.intersection_points(TINY_HEAVY, 0.1), "u_max", "overflows"),
        (lambda: analysis.boundary_lines(P, 1e308), "boundary_lines", "mu = 1e+308"),
        (lambda: analysis.trajectory(0.1, -0.05 * P.omega_n, 1000.0, P, Mode.STICK, 0.1), "trajectory", "1000 s"),
        (lambda: analysis.state_trajectory(0.0, 0.1, 0.2, 0.0, 1e3, P, Mode.STICK, 0.1), "state_trajectory", "1000 s"),
        (lambda: analysis.sigma(1e200, 0.0, 0.0, 0.0, P, Mode.STICK, 0.1), "sigma", "overflows"),
        (lambda: analysis.time_to_safety(-1.0, 1.7e308, WEAK, Mode.STICK, 0.1), "delta_dot", "too large"),
        (lambda: analysis.tracking_control(-1.0, -1.7e308, 0.0, 0.0, P, Mode.STICK, 0.1), "tracking_control", "u_r0"),
        (lambda: analysis.classify(np.array([-1.0]), np.array([-1e308]), WEAK, Mode.SLIP_FORWARD, 1e308), "mu", "<"),
        (lambda: analysis.classify(-1.0, -1e308, WEAK, Mode.SLIP_FORWARD, 1e308), "mu", "<"),
        (lambda: analysis.divergent_margin(-1.0, -1e308, WEAK, Mode.SLIP_BACKWARD, 1e308), "mu", "<"),
        (lambda: analysis.pivot_offset(WEAK, Mode.SLIP_FORWARD, 1e308), "mu", "<"),
        (lambda: analysis.friction_cone_margin(0.0, 0.0, P, 1.7e308), "mu", "<"),
        (lambda: analysis.mode_at_rest(0.0, 0.0, P, 1.7e308), "mu", "<"),
        (lambda: analysis.com_acceleration(1.7e308, 0.0, WalkerParams(g=100.0)), "com_acceleration", "overflows"),
        (lambda: analysis.foot_acceleration(1e307, 0.0, P, Mode.SLIP_FORWARD, 0.1), "foot_acceleration", "overflows"),
        (lambda: WalkerParams(u_max=1.7e308), "u_max", FINITE),
        (lambda: scenario("paper-example", gait=GaitSpec(step_length=1e200, speed=1e200, max_step_length=1e200)),
         "step_length", FINITE),
        (lambda: scenario("paper-example", params=WalkerParams(m1=1e6, m2=1e-6)), "control_period", "omega_s"),
        (lambda: scenario("paper-example", terrain=Terrain(mu=1.7e308)), "terrain.mu", FINITE),
        (lambda: scenario("walking", terrain=Terrain(patches=((1.0, 2.0, 1.7e308),))), "terrain.patches[0].mu",
         FINITE),
        (lambda: verdict.slip_verdict(-0.1, 0.1, 1e308, P, 0.15), "x_f_dot", "+-1e+06 m/s"),
        (lambda: verdict.slip_verdict(-0.1, -1e300, 0.2, P, 0.15), "delta_dot", "+-1e+06 m/s"),
        (lambda: verdict.slip_end_time(-0.1, 0.1, -2e6, P, 0.15), "x_f_dot", "+-1e+06 m/s"),
        (lambda: verdict.min_foot_speed(-0.1, 0.1, P, 0.15, v_max=1e7), "v_max", "<= 1e+06 m/s"),
        (lambda: verdict.verdict_grid(P, 0.15, 1e300, n=2), "foot_speed", "+-1e+06 m/s"),
        (lambda: GaitSpec(step_length=1e-320, speed=1e10).orbital_energy(P), "step_length / speed", "> 0"),
    ],
)  # fmt: skip
def test_results_that_leave_the_float_range_raise_a_named_error(call, field, allowed):
    """Accepted but extreme values whose results overflow (NaN or inf) raise a ValueError naming the cause."""
    _refused(call, field, allowed)


def test_run_exact_refuses_a_slide_that_overflows_within_a_control_period():
    """run_exact with m1 = 1e6, m2 = 1e-6 (omega_s = 3e6 1/s) is refused up front, not an OverflowError."""
    from drake_slip.exact import run_exact

    base = scenario("paper-example")
    with pytest.raises(ValueError, match="control_period must be <= 600/omega_s"):
        run_exact(dataclasses.replace(base, params=WalkerParams(m1=1e6, m2=1e-6)))


def test_params_within_a_factor_1e15_keep_the_model_finite():
    """The refusal above is sharp: masses 1e15 apart still give finite r1, r2, omega_s > omega_n, r_omega."""
    for m1, m2 in ((1.0, 1e15), (1e15, 1.0)):
        p = WalkerParams(m1=m1, m2=m2)
        assert p.r1 > 1.0 and p.r2 > 1.0 and p.omega_s > p.omega_n
        assert math.isfinite(p.r_omega) and p.r_omega > 1.0


@pytest.mark.parametrize(
    "x, field, allowed",
    [(math.nan, "x", "NaN"), (np.array([0.5, math.nan]), "x", "NaN"), ("0.5", "x", REAL), (True, "x", REAL),
     (np.array([1 + 1j]), "x", REAL), (None, "x", REAL)],
)  # fmt: skip
def test_mu_at_refuses_positions_that_are_not_positions(x, field, allowed):
    """Terrain.mu_at refuses NaN (it would read the default mu) and non-real positions."""
    terrain = Terrain(mu=0.8, patches=((0.0, 1.0, 0.1),))
    _refused(lambda: terrain.mu_at(x), field, allowed)


def test_mu_at_accepts_infinity_and_integers():
    """+-inf are far left/right (the default mu) and integers are positions: not refused."""
    terrain = Terrain(mu=0.8, patches=((0.0, 1.0, 0.1),))
    assert terrain.mu_at(math.inf) == 0.8 and terrain.mu_at(-math.inf) == 0.8
    assert terrain.mu_at(0) == 0.1 and terrain.mu_at(np.int64(0)) == 0.1


def test_edges_between_refuses_nan_and_arrays():
    """Terrain.edges_between needs two single positions; NaN would silently find no edges."""
    terrain = Terrain(mu=0.8, patches=((0.0, 1.0, 0.1),))
    _refused(lambda: terrain.edges_between(math.nan, 2.0), "x_a", "not NaN")
    _refused(lambda: terrain.edges_between(0.5, [1.0, 2.0]), "x_b", "single")


@pytest.mark.parametrize(
    "data, field, allowed",
    [
        ([0.8], "terrain", "dict"),
        ({"mu": 0.5, "friction": 0.1}, "friction", "keys are mu, patches"),
        ({"mu": 0.5, "patches": {"x_start": 0}}, "patches", "list"),
        ({"patches": [{"x_start": 0.0, "x_end": 1.0}]}, "patches[0]", "x_start, x_end, mu"),
        ({"patches": [{"x_start": 0.0, "x_end": 1.0, "mu": 0.1, "muu": 0.2}]}, "patches[0]", "exactly the keys"),
        ({"patches": [[0.0, 1.0, 0.1]]}, "patches[0]", "x_start, x_end, mu"),
        ({"mu": -0.5}, "mu", ">= 0"),
        ({"patches": [{"x_start": 2.0, "x_end": 3.0, "mu": 0.1}, {"x_start": 0.0, "x_end": 1.0, "mu": 0.1}]},
         "patches[1].x_start", "non-overlapping"),
    ],
)  # fmt: skip
def test_terrain_from_dict_refuses_missing_unknown_and_malformed_entries(data, field, allowed):
    """Terrain.from_dict (JSON input) names the missing, unknown or bad key; nothing is silently dropped."""
    _refused(lambda: Terrain.from_dict(data), field, allowed)


@pytest.mark.parametrize(
    "patches, field, allowed",
    [
        (((0.0, 1.0, 0.1), (2.0, 3.0, 0.1), (2.5, 4.0, 0.1)), "patches[2].x_start", "non-overlapping"),
        (((0.0, 1.0, 0.1), (0.5, 0.7, 0.1)), "patches[1].x_start", "sorted"),
        ("abc", "patches[0]", "(x_start, x_end, mu)"),
        (((0.0, 1.0, math.inf),), "patches[0].mu", ">= 0"),
        ((("0", 1.0, 0.1),), "patches[0].x_start", REAL),
        (np.array([[0.0, 1.0, 0.1], [0.5, 2.0, 0.1]]), "patches[1].x_start", "non-overlapping"),
    ],
)
def test_terrain_refuses_overlap_anywhere_and_wrong_types(patches, field, allowed):
    """An overlap between later patches, a patch inside the previous one, strings, inf mu, numpy input: named."""
    _refused(lambda: Terrain(mu=0.8, patches=patches), field, allowed)


@pytest.mark.parametrize("value", ["hover", 3, -1, 1.0, True, None, np.int64(7), np.bool_(True)])
def test_mode_parse_refuses_unknown_modes(value):
    """Mode.parse names the allowed labels for unknown labels, out-of-range ints, floats, bools and None."""
    _refused(lambda: Mode.parse(value), "mode", MODES_ALLOWED)


def test_mode_parse_accepts_numpy_integers_and_any_spelling():
    """Numpy integers and label/name spellings are valid modes."""
    assert Mode.parse(np.int64(1)) is Mode.SLIP_FORWARD
    assert Mode.parse(" Slip_Backward ") is Mode.SLIP_BACKWARD


# =============================================================================================
# Policy, gait, hybrid


@pytest.mark.parametrize(
    "kwargs, field, allowed",
    [
        ({"desired_state": 0.3}, "desired_state", "(delta_d [m], delta_dot_d [m/s])"),
        ({"desired_state": "ab"}, "desired_state", "(delta_d [m], delta_dot_d [m/s])"),
        ({"desired_state": (0.1, 0.2, 0.3)}, "desired_state", "(delta_d [m], delta_dot_d [m/s])"),
        ({"desired_state": (math.nan, 0.2)}, "desired_state[0]", FINITE),
        ({"desired_state": (0.1, math.inf)}, "desired_state[1]", FINITE),
        ({"hysteresis": math.inf}, "hysteresis", ">= 0"),
        ({"step_margin": -0.01}, "step_margin", ">= 0"),
        ({"reaction_delay": math.inf}, "reaction_delay", ">= 0"),
        ({"reaction_delay": "0.1"}, "reaction_delay", REAL),
        ({"max_step_length": -1.0}, "max_step_length", "> 0"),
        ({"max_step_length": -math.inf}, "max_step_length", "> 0"),
        ({"max_step_length": math.nan}, "max_step_length", "> 0"),
        ({"max_step_length": "1"}, "max_step_length", REAL),
        ({"min_step_interval": -0.25}, "min_step_interval", ">= 0"),
        ({"steps_enabled": "no"}, "steps_enabled", "True or False"),
        ({"steps_enabled": np.bool_(True)}, "steps_enabled", "True or False"),
    ],
)
def test_recovery_policy_refuses_bad_fields(kwargs, field, allowed):
    """RecoveryPolicy names the field and its range for non-sequences, NaN, inf, negative values and non-bools."""
    _refused(lambda: RecoveryPolicy(**kwargs), field, allowed)


def test_recovery_policy_unlimited_step_is_a_plain_inf():
    """max_step_length = inf in any float spelling means unlimited and is stored as math.inf."""
    assert RecoveryPolicy(max_step_length=np.float64(np.inf)).max_step_length is math.inf


X_STABLE = WalkerState(0.0, 0.8, 0.1, 0.0)  # delta = -0.1, delta_dot = 0.8: stable sticking


@pytest.mark.parametrize(
    "change, field, allowed",
    [
        ({"policy": None}, "policy", "RecoveryPolicy"),
        ({"policy": {"hysteresis": 0.0}}, "policy", "RecoveryPolicy"),
        ({"p": None}, "p", "WalkerParams"),
        ({"terrain": 0.8}, "terrain", "Terrain"),
        ({"x": (0.0, 0.8, 0.1, 0.0)}, "x", "WalkerState"),
        ({"x": WalkerState(math.nan, 0.8, 0.1, 0.0)}, "delta", FINITE),
        ({"x": WalkerState(0.0, 0.8, math.nan, 0.0)}, "x", "NaN"),
        ({"memory": None}, "memory", "Memory"),
        ({"step_model": "hop"}, "step_model", "paper, at-rest"),  # refused although no step is due
        ({"mode": "sideways"}, "mode", MODES_ALLOWED),
        ({"t": math.nan}, "t", FINITE),
        ({"t": math.inf}, "t", FINITE),
        ({"t": "0"}, "t", REAL),
    ],
)
def test_decide_refuses_bad_arguments_at_every_tick(change, field, allowed):
    """policy.decide (the per-tick decision) checks its arguments even for a stable state that needs no step."""
    args = {"policy": RecoveryPolicy(), "p": P, "terrain": Terrain(), "step_model": "paper", "x": X_STABLE,
            "mode": Mode.STICK, "t": 0.0, "memory": Memory(), **change}  # fmt: skip
    _refused(lambda: decide(**args), field, allowed)


def test_recovery_landing_refuses_unknown_step_model():
    """policy.recovery_landing names the step models."""
    call = lambda: recovery_landing(RecoveryPolicy(), P, Terrain(), "hop", X_STABLE, Mode.STICK, 0.0)  # noqa: E731
    _refused(call, "step_model", "paper, at-rest")


@pytest.mark.parametrize(
    "kwargs, field, allowed",
    [
        ({"step_length": -0.6}, "step_length", "> 0"),
        ({"speed": math.inf}, "speed", "> 0"),
        ({"speed": "1"}, "speed", REAL),
        ({"max_step_length": 0.5}, "max_step_length", ">= step_length"),
    ],
)
def test_gait_spec_refuses_bad_fields(kwargs, field, allowed):
    """GaitSpec names the field and its range."""
    _refused(lambda: GaitSpec(**kwargs), field, allowed)


@pytest.mark.parametrize("spec", [GaitSpec(speed=1e-3), GaitSpec(step_length=300.0, max_step_length=600.0)])
def test_a_gait_too_slow_for_the_walker_is_refused_not_overflowed(spec):
    """A gait too slow for the walker is a ValueError naming speed and its bound, not an OverflowError."""
    # A stance hundreds of 1/omega_n long (sinh overflow, midstance speed underflow) is a ValueError naming speed and
    # its lower bound, from GaitSpec, PeriodicGait and ScenarioConfig alike.
    _refused(lambda: spec.orbital_energy(P), "speed", "step_length omega_n / 600")
    _refused(lambda: spec.heel_strike_state(P), "speed", "step_length omega_n / 600")
    _refused(lambda: PeriodicGait(params=P, spec=spec), "speed", "m/s")
    _refused(lambda: scenario("walking", gait=spec), "speed", "m/s")


def test_regulating_landing_refuses_nan_speed():
    """walking.regulating_landing names delta_dot for NaN (it would return NaN as the next foothold)."""
    _refused(lambda: regulating_landing(math.nan, P, GaitSpec()), "delta_dot", FINITE)


def test_hybrid_reset_maps_refuse_bad_values():
    """hybrid.saturate and hybrid.step_reset refuse NaN/non-real input and unknown step models."""
    _refused(lambda: hybrid.saturate("0.01", P), "ankle_cop_offset", REAL)
    _refused(lambda: hybrid.saturate(math.nan, P), "ankle_cop_offset", FINITE)
    x = WalkerState(0.0, 0.5, 0.1, 0.2)
    _refused(lambda: hybrid.step_reset(x, Mode.SLIP_FORWARD, math.nan, "paper", recovery=True), "landing_delta", FINITE)
    _refused(lambda: hybrid.step_reset(x, Mode.SLIP_FORWARD, -0.1, "hop", recovery=True), "step_model", "paper")


# =============================================================================================
# Scenarios


@pytest.mark.parametrize(
    "overrides, field, allowed",
    [
        ({"params": "heavy"}, "params", "WalkerParams"),
        ({"terrain": 0.8}, "terrain", "Terrain"),
        ({"gait": "walk"}, "gait", "GaitSpec or None"),
        ({"policy": None}, "policy", "RecoveryPolicy"),
        ({"step_model": "hop"}, "step_model", "paper, at-rest"),
        ({"control_period": 0.0}, "control_period", "> 0"),
        ({"control_period": "1e-3"}, "control_period", REAL),
        ({"duration": 0.0}, "duration", "> 0"),
        ({"duration": 1e-300}, "duration", ">= control_period = 0.001 s"),
        ({"duration": 9.99e-4}, "duration", ">= control_period = 0.001 s"),
        ({"duration": math.nan}, "duration", "> 0"),
        ({"duration": "6"}, "duration", REAL),
        ({"max_reach": -0.6}, "max_reach", "> 0"),
        ({"accuracy": 0.0}, "accuracy", "> 0"),
        ({"max_event_rate": -1.0}, "max_event_rate", "> 0"),
        ({"name": 3}, "name", "str"),
        ({"name": "  "}, "name", "non-empty"),
        ({"description": None}, "description", "str"),
        ({"initial_state": 1.0}, "initial_state", "(x_c, x_c_dot, x_f, x_f_dot)"),
        ({"initial_state": "abcd"}, "initial_state", "(x_c, x_c_dot, x_f, x_f_dot)"),
        ({"initial_state": (0.0, 1.0, 0.3)}, "initial_state", "(x_c, x_c_dot, x_f, x_f_dot)"),
        ({"initial_state": (0.0, 1.0, 0.3, math.inf)}, "initial_state.x_f_dot", FINITE),
        ({"initial_state": (0.0, None, 0.3, 0.0)}, "initial_state.x_c_dot", REAL),
        ({"gait": None}, "initial_state", "without a gait"),
        ({"constant_ankle": 0.01}, "constant_ankle", "gait=None"),
        ({"gait": None, "initial_state": (0.0, 0.0, 0.0, 0.0), "constant_ankle": math.nan}, "constant_ankle", FINITE),
        ({"no_such_field": 1}, "no_such_field", "fields are"),
    ],
)
def test_scenario_refuses_bad_overrides(overrides, field, allowed):
    """scenario(name, **overrides) validates every ScenarioConfig field before anything is built."""
    # scenario(name, **overrides) validates every ScenarioConfig field (types, ranges, initial_state shape) when the
    # configuration is made, before anything is built or run.
    _refused(lambda: scenario("paper-example", **overrides), field, allowed)


def test_unknown_scenario_names_are_refused_with_the_list():
    """An unknown name (any type) is refused naming every scenario; the name cannot be overridden away."""
    for name in ("Paper-Example", "", None, 3):
        message = _refused(lambda name=name: scenario(name), "scenario", "paper-example")
        assert all(n in message for n in SCENARIOS)


def test_run_scenario_refuses_bad_overrides_of_a_config_and_bad_realtime_rate():
    """run_scenario(config, **overrides) refuses unknown fields and a negative or NaN realtime_rate, before running."""
    config = scenario("walking", duration=0.05)
    _refused(lambda: run_scenario(config, speed=2.0), "speed", "fields are")
    _refused(lambda: run_scenario(config, realtime_rate=-1.0), "realtime_rate", ">= 0")
    _refused(lambda: run_scenario(config, realtime_rate=math.nan), "realtime_rate", ">= 0")
    _refused(lambda: run_scenario("walking", duration=-0.1), "duration", "> 0")
    _refused(lambda: build_for("walking"), "config", "ScenarioConfig")


def test_scenario_config_made_directly_is_validated_too():
    """ScenarioConfig(...) itself (not only scenario()) refuses bad fields."""
    _refused(lambda: ScenarioConfig(name="x", description="y", duration=-1.0), "duration", "> 0")
    _refused(lambda: ScenarioConfig(name="x", description="y", terrain=Terrain(mu=0.8).to_dict()), "terrain", "Terrain")


def test_result_events_of_refuses_unknown_kinds():
    """SimulationResult.events_of names the event kinds; a misspelt kind would silently find nothing."""
    result = run_scenario("walking", duration=0.05)
    _refused(lambda: result.events_of("slip"), "kind", "heel_strike, slip_onset, slip_end, recovery_step, fall")
    assert result.events_of("heel_strike") == []


# =============================================================================================
# Drake systems and the diagram


@pytest.mark.parametrize(
    "make, field, allowed",
    [
        (lambda: TwoMassLipmPlant(control_period="1e-3"), "control_period", REAL),
        (lambda: TwoMassLipmPlant(control_period=True), "control_period", REAL),
        (lambda: TwoMassLipmPlant(step_model=None), "step_model", "paper, at-rest"),
        (lambda: TwoMassLipmPlant(terrain=Terrain(mu=0.8).to_dict()), "terrain", "Terrain"),
        (lambda: RecoveryController(params="p", terrain=Terrain()), "params", "WalkerParams"),
        (lambda: RecoveryController(params=P, terrain=None), "terrain", "Terrain"),
        (lambda: RecoveryController(params=P, terrain=Terrain(), policy="bang-bang"), "policy", "RecoveryPolicy"),
        (lambda: RecoveryController(params=P, terrain=Terrain(), control_period=math.inf), "control_period", "> 0"),
        (lambda: RegionClassifier(params=None, terrain=Terrain()), "params", "WalkerParams"),
        (lambda: RegionClassifier(params=P, terrain=[0.8]), "terrain", "Terrain"),
        (lambda: PeriodicGait(params=None), "params", "WalkerParams"),
        (lambda: PeriodicGait(params=P, spec={"speed": 1.0}), "spec", "GaitSpec"),
        (lambda: build_diagram(policy="bang-bang"), "policy", "RecoveryPolicy"),
        (lambda: build_diagram(gait="walk"), "gait", "GaitSpec"),
        (lambda: build_diagram(params={"m1": 65.0}), "params", "WalkerParams"),
        (lambda: build_diagram(step_model="teleport"), "step_model", "paper, at-rest"),
        (lambda: build_diagram(control_period=-1e-3), "control_period", "> 0"),
        (lambda: build_diagram(constant_ankle="0.01"), "constant_ankle", REAL),
        (lambda: build_diagram(constant_ankle=0.01, gait=GaitSpec()), "constant_ankle", "excludes"),
    ],
)
def test_system_constructors_refuse_bad_arguments(make, field, allowed):
    """Every LeafSystem constructor and build_diagram names the bad argument and what it must be."""
    _refused(make, field, allowed)


@pytest.fixture(scope="module")
def built():
    return build_diagram()


@pytest.mark.parametrize(
    "kwargs, field, allowed",
    [
        ({"accuracy": "1e-7"}, "accuracy", REAL),
        ({"accuracy": -1e-7}, "accuracy", "> 0"),
        ({"max_step": 0.0}, "max_step", "> 0"),
        ({"max_step": math.inf}, "max_step", "> 0"),
        ({"max_reach": math.nan}, "max_reach", "> 0"),
        ({"max_event_rate": 0.0}, "max_event_rate", "> 0"),
    ],
)
def test_make_simulator_refuses_bad_settings(built, kwargs, field, allowed):
    """make_simulator names the setting and its range (beyond the zero/NaN cases of test_systems)."""
    diagram, handles = built
    _refused(lambda: make_simulator(diagram, handles, **kwargs), field, allowed)


def test_make_simulator_refuses_wrong_or_mismatched_objects(built):
    """make_simulator needs a Drake System and the WalkerHandles whose plant is inside that diagram."""
    diagram, handles = built
    _, other = build_diagram()
    _refused(lambda: make_simulator("diagram", handles), "diagram", "Drake System")
    _refused(lambda: make_simulator(diagram, (handles.plant,)), "handles", "WalkerHandles")
    _refused(lambda: make_simulator(diagram, WalkerHandles("plant", None, None, None, {})), "handles", "WalkerHandles")
    _refused(lambda: make_simulator(diagram, other), "handles.plant", "subsystem of diagram")


@pytest.mark.parametrize(
    "kwargs, field, allowed",
    [
        ({"x_c": "0.1"}, "x_c", REAL),
        ({"x_c_dot": True}, "x_c_dot", REAL),
        ({"x_f": None}, "x_f", REAL),
        ({"x_f_dot": [0.0]}, "x_f_dot", REAL),
        ({"u_r": "0.01"}, "u_r", REAL),
        ({"u_r": math.nan}, "u_r", FINITE),
        ({"mode": 5}, "mode", MODES_ALLOWED),
        ({"mode": Mode.STICK, "x_f_dot": -0.1}, "mode", "inconsistent"),
    ],
)
def test_set_state_refuses_non_real_values(kwargs, field, allowed):
    """TwoMassLipmPlant.set_state names the field: strings, bools, None and lists are not converted silently."""
    plant = TwoMassLipmPlant()
    context = plant.CreateDefaultContext()
    values = {"x_c": 0.0, "x_c_dot": 0.3, "x_f": 0.05, "x_f_dot": 0.0, **kwargs}
    _refused(lambda: plant.set_state(context, **values), field, allowed)
    assert plant.get_state(context) == WalkerState(0.0, 0.0, 0.0, 0.0)  # untouched


def test_set_state_refuses_a_context_that_is_not_the_plants(built):
    """set_state refuses any Context but the plant's own and leaves the root Context untouched."""
    # set_state on the root Context (which would write other systems' discrete state), another plant's Context or None
    # is refused, pointing to GetMyContextFromRoot; the root context stays untouched.
    diagram, handles = built
    root = diagram.CreateDefaultContext()
    groups = [root.get_discrete_state(i).CopyToVector() for i in range(root.num_discrete_state_groups())]
    for context in (root, TwoMassLipmPlant().CreateDefaultContext(), None):
        call = lambda c=context: handles.plant.set_state(c, x_c=0.0, x_c_dot=1.0, x_f=0.2)  # noqa: E731
        _refused(call, "context", "GetMyContextFromRoot")
    after = [root.get_discrete_state(i).CopyToVector() for i in range(root.num_discrete_state_groups())]
    for a, b in zip(groups, after, strict=True):
        np.testing.assert_array_equal(a, b)
    plant_context = handles.plant.GetMyContextFromRoot(root)
    handles.plant.set_state(plant_context, x_c=0.0, x_c_dot=1.0, x_f=0.2)  # the right one works
    assert handles.plant.get_state(plant_context).x_f == 0.2


# =============================================================================================
# Output files


@pytest.mark.parametrize(
    "paths, force, field, allowed",
    [
        ("result.json", False, "paths", "wrap a single path in a list"),
        (Path("result.json"), True, "paths", "wrap a single path in a list"),
        (None, False, "paths", "iterable of paths"),
        ([None], False, "paths", "str or os.PathLike"),
        (["a.json"], "no", "force", "True or False"),
        (["a.json"], 1, "force", "True or False"),
    ],
)
def test_check_writable_refuses_bad_arguments(tmp_path, paths, force, field, allowed):
    """outputs.check_writable refuses a bare path (read as characters), non-paths and a non-bool force."""
    _refused(lambda: outputs.check_writable(paths, force=force), field, allowed)


@pytest.mark.parametrize("force", [False, True])
def test_check_writable_refuses_what_force_cannot_fix(tmp_path, force):
    """A directory in a file's place, or a file in a folder's place, is refused even with force."""
    (tmp_path / "folder").mkdir()
    (tmp_path / "plain").write_text("x")
    _refused(lambda: outputs.check_writable([tmp_path / "folder"], force=force), str(tmp_path / "folder"), "directory")
    target = tmp_path / "plain" / "sub" / "a.json"
    _refused(lambda: outputs.check_writable([target], force=force), str(target), "not a directory")


def test_check_writable_refuses_existing_files_only_without_force(tmp_path):
    """An existing file is a FileExistsError naming it and --force (the documented exception), unless force."""
    existing = tmp_path / "a.json"
    existing.write_text("{}")
    with pytest.raises(FileExistsError, match=re.escape(str(existing)) + ".*--force"):
        outputs.check_writable([tmp_path / "new.json", existing], force=False)
    outputs.check_writable([tmp_path / "new.json", existing], force=True)


# =============================================================================================
# CLI: a failing command leaves no partial output


def _fails_cleanly(capsys, argv) -> str:
    status = main(argv)
    out, err = capsys.readouterr()
    assert status == 2, (status, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("drake-slip: error: "), err
    return lines[0]


def _tree(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


def test_simulate_with_an_unwritable_json_path_writes_nothing(tmp_path, capsys):
    """simulate --json under a plain file is refused before the run: no replay.html or result.json is left."""
    (tmp_path / "plain").write_text("x")
    before = _tree(tmp_path)
    line = _fails_cleanly(capsys, ["simulate", "--out", str(tmp_path / "out"), "--duration", "0.2",
                                   "--json", str(tmp_path / "plain" / "r.json")])  # fmt: skip
    assert "not a directory" in line
    assert _tree(tmp_path) == before


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--duration", "0.2", "--out", "{plain}/sub"],
        ["figures", "--out", "{plain}/figs"],
        ["diagram", "--out", "{plain}/d.svg"],
        ["diagram", "--all", "{plain}/all"],
    ],
)
def test_outputs_under_a_plain_file_are_refused_before_writing(tmp_path, capsys, argv):
    """An output folder that is an existing file: one error line, exit 2, nothing written (no traceback)."""
    (tmp_path / "plain").write_text("x")
    before = _tree(tmp_path)
    line = _fails_cleanly(capsys, [a.replace("{plain}", str(tmp_path / "plain")) for a in argv])
    assert "not a directory" in line
    assert _tree(tmp_path) == before


def test_simulate_with_one_existing_output_writes_none_of_the_others(tmp_path, capsys):
    """If any one output exists (here a run figure), simulate refuses before writing any other file."""
    out = tmp_path / "out"
    out.mkdir()
    (out / plots.RUN_FIGURES[-1]).write_bytes(b"old")
    before = _tree(tmp_path)
    line = _fails_cleanly(capsys, ["simulate", "--out", str(out), "--duration", "0.2"])
    assert plots.RUN_FIGURES[-1] in line and "--force" in line
    assert _tree(tmp_path) == before


def test_figures_with_one_existing_output_writes_none_of_the_others(tmp_path, capsys):
    """figures refuses before drawing anything when one of its files exists."""
    (tmp_path / plots.PAPER_FIGURES[-1]).write_bytes(b"old")
    before = _tree(tmp_path)
    _fails_cleanly(capsys, ["figures", "--out", str(tmp_path)])
    assert _tree(tmp_path) == before


def test_diagram_onto_a_directory_is_refused_even_with_force(tmp_path, capsys):
    """diagram --out DIR --force cannot replace a folder: refused, folder untouched."""
    (tmp_path / "d.svg").mkdir()
    (tmp_path / "d.svg" / "keep").write_text("k")
    before = _tree(tmp_path)
    line = _fails_cleanly(capsys, ["diagram", "--out", str(tmp_path / "d.svg"), "--force"])
    assert "directory" in line
    assert _tree(tmp_path) == before


@pytest.mark.parametrize(
    "argv", [["--scenario", "Walking"], ["--duration", "0"], ["--max-step", "-0.1"], ["--reaction-delay", "inf"]]
)
def test_simulate_refused_options_leave_the_out_folder_absent(tmp_path, capsys, argv):
    """Bad simulate values are refused in one line before the output folder is even created."""
    out = tmp_path / "out"
    _fails_cleanly(capsys, ["simulate", "--out", str(out), *argv])
    assert not out.exists()


def test_check_writable_refuses_special_files_slashes_and_empty_paths(tmp_path):
    """Only a regular file is ever replaced: a FIFO (or device, socket, broken link), a name ending in a slash and
    an empty name are refused even with force, and the FIFO stays a FIFO."""
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    (tmp_path / "gone").symlink_to(tmp_path / "nowhere")
    for force in (False, True):
        _refused(lambda f=force: outputs.check_writable([fifo], force=f), str(fifo), "not a regular file")
        _refused(lambda f=force: outputs.check_writable([tmp_path / "gone"], force=f), "gone", "not a regular file")
        _refused(lambda f=force: outputs.check_writable([f"{tmp_path}/t.json/"], force=f), "t.json/", "slash")
        _refused(lambda f=force: outputs.check_writable([""], force=f), "path", "empty")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--engine", "exact", "--duration", "0.1", "--out", "{tmp}/o", "--json", "{fifo}", "--force"],
        ["simulate", "--engine", "exact", "--duration", "0.1", "--out", "{fifo}", "--force"],
        ["diagram", "--out", "{fifo}", "--force"],
        ["figures", "--out", "{fifo}", "--force"],
        ["simulate", "--engine", "exact", "--duration", "0.1", "--out", "{tmp}/o", "--json", "{tmp}/t.json/"],
        ["diagram", "--out", "{tmp}/d.svg/"],
        ["simulate", "--out", ""],
        ["figures", "--out", ""],
        ["diagram", "--all", ""],
        ["sweep", "--out", "", "--mu", "0.1"],
    ],
)
def test_cli_targets_that_are_not_a_file_or_folder_are_refused(tmp_path, capsys, argv):
    """--out / --json naming a FIFO (even with --force), a file name with a trailing slash, or an empty name: one
    error line, exit 2, nothing written and the FIFO untouched."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    before = sorted(os.listdir(tmp_path))
    cwd_before = sorted(os.listdir())
    _fails_cleanly(capsys, [a.replace("{tmp}", str(tmp_path)).replace("{fifo}", str(fifo)) for a in argv])
    assert sorted(os.listdir(tmp_path)) == before and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(os.listdir()) == cwd_before  # '' is not read as the current folder


def test_figures_with_a_value_one_figure_cannot_draw_writes_none(tmp_path, capsys):
    """figures --mu 100 fails in the fifth figure: exit 2 in one line and not one file or folder written."""
    _fails_cleanly(capsys, ["figures", "--out", str(tmp_path / "figs"), "--mu", "100"])
    assert not (tmp_path / "figs").exists()


def test_a_write_that_fails_midway_leaves_no_partial_outputs(tmp_path, capsys, monkeypatch):
    """A disk that fills up while simulate writes its files: exit 2 in one line; no folder, file or temporary file
    is left, and with --force the existing outputs keep their old contents."""
    written = []
    real_fdopen = outputs.os.fdopen

    class FullDisk:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def write(self, data):
            written.append(len(data))
            if len(written) == 3:  # the third file: some are on disk (as temporary files), the rest not yet
                self.f.write(data[: len(data) // 2])
                raise OSError(errno.ENOSPC, "No space left on device")
            return self.f.write(data)

    monkeypatch.setattr(outputs.os, "fdopen", lambda fd, mode: FullDisk(real_fdopen(fd, mode)))
    out = tmp_path / "deep" / "out"
    argv = ["simulate", "--engine", "exact", "--duration", "0.2", "--out", str(out), "--json", str(tmp_path / "r.json")]
    line = _fails_cleanly(capsys, argv)
    assert "No space left" in line
    assert os.listdir(tmp_path) == []  # not even the folders simulate made
    out.mkdir(parents=True)
    for name in ("replay.html", "result.json", *plots.RUN_FIGURES):
        (out / name).write_bytes(b"old")
    written.clear()
    _fails_cleanly(capsys, [*argv, "--force"])
    assert {p.name: p.read_bytes() for p in out.iterdir()} == {n: b"old" for n in os.listdir(out)}
    assert sorted(os.listdir(out)) == sorted(["replay.html", "result.json", *plots.RUN_FIGURES])


def test_atomic_write_that_fails_midway_keeps_the_old_file_and_no_temporary(tmp_path):
    """A write cut off by the file-size limit (EFBIG) leaves the old file intact and no temporary file beside it;
    a plain open() would have truncated it. Run in a child process, which sets the limit."""
    target = tmp_path / "result.json"
    target.write_text("old contents")
    code = (
        "import resource, signal, sys\n"
        "from drake_slip.outputs import atomic_write_bytes\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))\n"
        "try:\n"
        "    atomic_write_bytes(sys.argv[1], b'x' * 100000)\n"
        "except OSError as e:\n"
        "    print(e.errno)\n"
    )
    done = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == str(errno.EFBIG), done.stderr
    assert target.read_text() == "old contents"
    assert os.listdir(tmp_path) == ["result.json"]
