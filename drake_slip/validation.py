"""Input checks shared by every public entry point.

Each check raises `ValueError` naming the field and the allowed range, so a bad value never turns
into a silently wrong answer (NaN compares False and would otherwise be labelled "stable").
"""

from __future__ import annotations

import math

import numpy as np


def _as_float(name: str, value, allowed: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        if isinstance(value, np.ndarray) and value.ndim == 0:
            return _as_float(name, value.item(), allowed)
        # Name the allowed range here too: a wrong type is a bad value like any other.
        raise ValueError(f"{name} must be a real number ({allowed}), got {value!r}")
    return float(value)


def require_finite(name: str, value) -> float:
    """`value` as a float; ValueError unless it is a finite real number."""
    x = _as_float(name, value, "finite")
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


def require_positive(name: str, value) -> float:
    """`value` as a float; ValueError unless it is finite and > 0."""
    x = _as_float(name, value, "finite and > 0")
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {x}")
    return x


def require_nonnegative(name: str, value) -> float:
    """`value` as a float; ValueError unless it is finite and >= 0."""
    x = _as_float(name, value, "finite and >= 0")
    if not (math.isfinite(x) and x >= 0.0):
        raise ValueError(f"{name} must be finite and >= 0, got {x}")
    return x


def real_array(name: str, value) -> np.ndarray:
    """`value` as a float array, finite or not; ValueError naming `name` unless it is a real number or a
    (rectangular) array of them. Booleans, complex numbers and strings are refused, not converted."""
    try:
        a = value if isinstance(value, np.ndarray) else np.asarray(value)
        kind = a.dtype.kind
        if kind == "O":  # e.g. a list holding None: convertible entries only, then the same dtype test
            a = a.astype(float)
        elif kind not in "fiu":
            raise TypeError
        return a if a.dtype == np.float64 else a.astype(float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number or an array of them, got {value!r}") from None


def require_finite_array(name: str, value) -> np.ndarray:
    """`value` as a float array; ValueError naming `name` if any entry is NaN or inf."""
    a = real_array(name, value)
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return a


def require_nonnegative_array(name: str, value) -> np.ndarray:
    """`value` as a float array; ValueError unless every entry is finite and >= 0."""
    a = require_finite_array(name, value)
    if (a < 0).any():
        raise ValueError(f"{name} must be >= 0, got min {a.min()}")
    return a
