"""WalkerParams and Terrain: defaults, derived constants, validation, friction lookup, round trip."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from drake_slip import Terrain, WalkerParams

# Derived constants are one or two float operations from the fields: a few ulps.
REL = 1e-14

POSITIVE_FIELDS = ("m1", "m2", "z_c", "g")
BAD_VALUES = (math.nan, math.inf, -math.inf, True, False, "1.0", None)


# ---------------------------------------------------------------------------------------------
# WalkerParams: structure and derived values


def test_defaults_are_the_paper_walker():
    """The defaults are m1 = 65 kg, m2 = 5 kg, z_c = 1 m, g = 9.81 m/s^2, u_max = 0.05 m."""
    p = WalkerParams()
    assert (p.m1, p.m2, p.z_c, p.g, p.u_max) == (65.0, 5.0, 1.0, 9.81, 0.05)
    assert p.to_dict() == {"m1": 65.0, "m2": 5.0, "z_c": 1.0, "g": 9.81, "u_max": 0.05}


def test_default_derived_values_match_the_formulas():
    """r1, r2, omega_n, omega_s and r_omega of the defaults equal their closed forms (docs/model.md §1, §3.3)."""
    p = WalkerParams()
    assert p.r1 == pytest.approx(70.0 / 65.0, rel=REL)
    assert p.r2 == pytest.approx(14.0, rel=REL)
    assert p.omega_n == pytest.approx(math.sqrt(9.81), rel=REL)
    assert p.omega_s == pytest.approx(math.sqrt(14.0 * 9.81), rel=REL)
    assert p.r_omega == pytest.approx(math.sqrt(14.0) / (math.sqrt(14.0) - 1.0), rel=REL)
    # docs/model.md §3.7 quotes the e-folding times 1/omega_n = 0.319 s and 1/omega_s = 0.0853 s.
    assert 1.0 / p.omega_n == pytest.approx(0.319, abs=5e-4)
    assert 1.0 / p.omega_s == pytest.approx(0.0853, abs=5e-5)


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"m1": 80.0, "m2": 2.5}, {"m1": 1.0, "m2": 1.0}, {"m1": 0.3, "m2": 70.0, "z_c": 0.4, "g": 1.62}],
)
def test_mass_ratio_identities(kwargs):
    """1/r1 + 1/r2 = 1 and r1 r2 = r1 + r2 for any masses; r1, r2 > 1; omega_s = sqrt(r2) omega_n."""
    p = WalkerParams(**kwargs)
    assert 1.0 / p.r1 + 1.0 / p.r2 == pytest.approx(1.0, rel=REL)
    assert p.r1 * p.r2 == pytest.approx(p.r1 + p.r2, rel=REL)
    assert p.r1 > 1.0 and p.r2 > 1.0
    assert p.omega_s == pytest.approx(math.sqrt(p.r2) * p.omega_n, rel=REL)
    assert p.omega_n == pytest.approx(math.sqrt(p.g / p.z_c), rel=REL)
    assert p.r_omega > 1.0


def test_params_are_frozen():
    """Assigning a field of WalkerParams raises FrozenInstanceError."""
    p = WalkerParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.m1 = 70.0


def test_params_are_keyword_only():
    """WalkerParams takes no positional arguments."""
    with pytest.raises(TypeError):
        WalkerParams(65.0, 5.0, 1.0, 9.81, 0.05)


def test_params_store_floats():
    """Integer and numpy scalar inputs are stored as Python floats."""
    p = WalkerParams(m1=70, m2=np.float32(4.0), z_c=np.int64(1), g=9.81, u_max=0)
    for name in ("m1", "m2", "z_c", "g", "u_max"):
        assert type(getattr(p, name)) is float, name
    assert p.u_max == 0.0


def test_zero_u_max_is_allowed():
    """u_max = 0 (no ankle torque) is a valid walker."""
    assert WalkerParams(u_max=0.0).u_max == 0.0


# ---------------------------------------------------------------------------------------------
# WalkerParams: validation


@pytest.mark.parametrize("name", POSITIVE_FIELDS)
@pytest.mark.parametrize("value", (0.0, -0.0, -1.0, -1e-300) + BAD_VALUES)
def test_positive_fields_reject_bad_values(name, value):
    """m1, m2, z_c and g reject non-positive, non-finite and non-numeric values, naming field and range."""
    with pytest.raises(ValueError) as info:
        WalkerParams(**{name: value})
    message = str(info.value)
    assert message.startswith(f"{name} "), message
    assert "> 0" in message, message


@pytest.mark.parametrize("value", (-1e-9, -0.05) + BAD_VALUES)
def test_u_max_rejects_bad_values(value):
    """u_max rejects negative, non-finite and non-numeric values, naming the field and the range >= 0."""
    with pytest.raises(ValueError) as info:
        WalkerParams(u_max=value)
    message = str(info.value)
    assert message.startswith("u_max "), message
    assert ">= 0" in message, message


# ---------------------------------------------------------------------------------------------
# Terrain: friction lookup


def _terrain():
    return Terrain(mu=0.8, patches=((1.0, 2.0, 0.1), (2.0, 3.0, 0.3), (5.0, 5.5, 0.0)))


@pytest.mark.parametrize(
    "x, mu",
    [
        (-100.0, 0.8),
        (0.999, 0.8),
        (1.0, 0.1),  # x_start is inside the patch
        (1.5, 0.1),
        (np.nextafter(2.0, 0.0), 0.1),
        (2.0, 0.3),  # x_end of one patch is the x_start of the next
        (np.nextafter(3.0, 0.0), 0.3),
        (3.0, 0.8),  # x_end is outside the patch
        (4.0, 0.8),
        (5.0, 0.0),
        (5.25, 0.0),
        (5.5, 0.8),
        (1e9, 0.8),
    ],
)
def test_mu_at_scalar_is_half_open(x, mu):
    """mu_at(x) is the patch coefficient on [x_start, x_end) and the default elsewhere, as a float."""
    got = _terrain().mu_at(x)
    assert type(got) is float
    assert got == mu


def test_mu_at_vectorized_matches_scalar():
    """mu_at on an array (any shape) equals mu_at on each element, edges included."""
    t = _terrain()
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-1.0, 7.0, 500), [1.0, 2.0, 3.0, 5.0, 5.5], np.nextafter([2.0, 3.0, 5.5], 0.0)])
    got = t.mu_at(x)
    assert got.shape == x.shape
    np.testing.assert_array_equal(got, [t.mu_at(float(xi)) for xi in x])
    grid = x[:500].reshape(20, 25)
    np.testing.assert_array_equal(t.mu_at(grid), got[:500].reshape(20, 25))
    np.testing.assert_array_equal(t.mu_at([1.0, 3.0]), [0.1, 0.8])


def test_mu_at_without_patches_is_constant():
    """A terrain without patches has its default coefficient everywhere."""
    t = Terrain(mu=0.3)
    assert t.mu_at(-5.0) == 0.3 and t.mu_at(0.0) == 0.3
    np.testing.assert_array_equal(t.mu_at(np.linspace(-10, 10, 11)), np.full(11, 0.3))
    assert t.edges.size == 0


def test_edges_and_edges_between():
    """edges lists every patch edge sorted; edges_between keeps those strictly between, in either order."""
    t = _terrain()
    np.testing.assert_array_equal(t.edges, [1.0, 2.0, 2.0, 3.0, 5.0, 5.5])
    np.testing.assert_array_equal(t.edges_between(0.0, 10.0), t.edges)
    np.testing.assert_array_equal(t.edges_between(1.0, 3.0), [2.0, 2.0])  # endpoints excluded
    np.testing.assert_array_equal(t.edges_between(4.0, 1.5), [2.0, 2.0, 3.0])
    assert t.edges_between(3.1, 4.9).size == 0
    assert t.edges_between(2.0, 2.0).size == 0


def test_edges_is_a_copy():
    """Mutating the array returned by edges does not change the terrain."""
    t = _terrain()
    e = t.edges
    e[:] = 0.0
    assert t.mu_at(1.5) == 0.1
    np.testing.assert_array_equal(t.edges, [1.0, 2.0, 2.0, 3.0, 5.0, 5.5])


# ---------------------------------------------------------------------------------------------
# Terrain: structure and validation


def test_terrain_is_frozen_keyword_only_and_normalizes_patches():
    """Terrain is frozen and keyword-only; patches given as lists become a tuple of float triples."""
    t = Terrain(mu=1, patches=[[0, 1, 0.2]])
    assert t.patches == ((0.0, 1.0, 0.2),)
    assert all(type(v) is float for v in t.patches[0]) and type(t.mu) is float
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.mu = 0.5
    with pytest.raises(TypeError):
        Terrain(0.8, ())


@pytest.mark.parametrize("value", (-0.1, math.nan, math.inf, True, "0.5"))
def test_terrain_mu_rejects_bad_values(value):
    """The default mu rejects negative, non-finite and non-numeric values, naming mu and the range."""
    with pytest.raises(ValueError) as info:
        Terrain(mu=value)
    message = str(info.value)
    assert message.startswith("mu "), message
    assert ">= 0" in message, message


@pytest.mark.parametrize(
    "patches, expected",
    [
        (((2.0, 3.0, 0.1), (0.0, 1.0, 0.1)), "patches[1].x_start must be >= patches[0].x_end"),  # unordered
        (((0.0, 2.0, 0.1), (1.0, 3.0, 0.2)), "patches[1].x_start must be >= patches[0].x_end"),  # overlapping
        (((1.0, 1.0, 0.1),), "patches[0].x_end must be > x_start"),  # empty
        (((0.0, 1.0, 0.1), (3.0, 2.0, 0.1)), "patches[1].x_end must be > x_start"),  # reversed
        (((0.0, 1.0),), "patches[0] must be (x_start, x_end, mu)"),
        (((0.0, 1.0, 0.1, 0.2),), "patches[0] must be (x_start, x_end, mu)"),
        (((0.0, 1.0, -0.1),), "patches[0].mu must be finite and >= 0"),
        (((0.0, 1.0, math.nan),), "patches[0].mu must be finite and >= 0"),
        (((math.nan, 1.0, 0.1),), "patches[0].x_start must be finite"),
        (((0.0, math.nan, 0.1),), "patches[0].x_end must be finite"),
        (((-math.inf, 1.0, 0.1),), "patches[0].x_start must be finite"),
        (((0.0, 1.0, 0.1), (2.0, math.inf, 0.1)), "patches[1].x_end must be finite"),
        (((0.0, 1.0, True),), "patches[0].mu must be a real number"),
        ((1.0,), "patches must be a sequence"),
        (None, "patches must be a sequence"),
    ],
)
def test_bad_patches_are_rejected(patches, expected):
    """Unordered, overlapping, empty, malformed, negative-mu or non-finite patches raise a naming ValueError."""
    with pytest.raises(ValueError) as info:
        Terrain(mu=0.8, patches=patches)
    assert expected in str(info.value)


def test_touching_patches_are_allowed():
    """A patch may start exactly where the previous one ends."""
    t = Terrain(patches=((0.0, 1.0, 0.1), (1.0, 2.0, 0.2)))
    assert t.mu_at(1.0) == 0.2


# ---------------------------------------------------------------------------------------------
# Terrain: serialization


def test_terrain_dict_round_trip():
    """Terrain.from_dict(t.to_dict()) == t, also through JSON, with the schema of docs/outputs.md."""
    t = _terrain()
    d = t.to_dict()
    assert d == {
        "mu": 0.8,
        "patches": [
            {"x_start": 1.0, "x_end": 2.0, "mu": 0.1},
            {"x_start": 2.0, "x_end": 3.0, "mu": 0.3},
            {"x_start": 5.0, "x_end": 5.5, "mu": 0.0},
        ],
    }
    assert Terrain.from_dict(d) == t
    back = Terrain.from_dict(json.loads(json.dumps(d)))
    assert back == t
    np.testing.assert_array_equal(back.mu_at(np.linspace(0, 6, 61)), t.mu_at(np.linspace(0, 6, 61)))
    assert Terrain.from_dict(Terrain(mu=0.25).to_dict()) == Terrain(mu=0.25)


def test_terrain_from_dict_validates():
    """from_dict applies the same validation as the constructor."""
    with pytest.raises(ValueError, match=r"patches\[0\]\.mu"):
        Terrain.from_dict({"mu": 0.8, "patches": [{"x_start": 0.0, "x_end": 1.0, "mu": -1.0}]})
