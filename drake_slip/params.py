"""Walker parameters and terrain: frozen, keyword-only, validated value objects.

One `WalkerParams` instance is shared by the analysis, the plant, the controller and the
visualizer, so they cannot disagree about the model.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from drake_slip.validation import real_array, require_finite, require_nonnegative, require_positive


@dataclass(frozen=True, kw_only=True)
class WalkerParams:
    """The two-mass LIPM of the paper, section II (docs/model.md §1).

    m1 is the body (CoM) mass at constant height z_c, m2 the foot/lower-leg mass on the ground.
    u_max bounds the CoP offset u_r = x_f - u produced by the ankle torque, |u_r| <= u_max.
    """

    m1: float = 65.0  # body mass [kg], > 0
    m2: float = 5.0  # foot (lower leg) mass [kg], > 0
    z_c: float = 1.0  # constant CoM height [m], > 0
    g: float = 9.81  # gravity [m/s^2], > 0
    u_max: float = 0.05  # CoP offset bound [m], >= 0

    def __post_init__(self):
        for name in ("m1", "m2", "z_c", "g"):
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        object.__setattr__(self, "u_max", require_nonnegative("u_max", self.u_max))
        # Extreme but positive values can still break the model in floating point: m1 + m2 overflows,
        # g/z_c under- or overflows, or one mass is so small against the other that r1 or r2 rounds
        # to 1 (then omega_s = omega_n and r_omega = omega_s/(omega_s - omega_n) divides by zero).
        if not math.isfinite(self.m1 + self.m2):
            raise ValueError(f"m1 + m2 must be finite, got m1 = {self.m1}, m2 = {self.m2}")
        if not (self.r1 > 1.0 and self.r2 > 1.0):
            raise ValueError(
                f"m1 and m2 must be within a factor of about 1e15 of each other (r1 = (m1+m2)/m1 and "
                f"r2 = (m1+m2)/m2 must be > 1 in floating point), got m1 = {self.m1}, m2 = {self.m2}"
            )
        if not math.isfinite(self.r1 * self.u_max):
            raise ValueError(f"u_max must keep r1 u_max finite, got u_max = {self.u_max} with r1 = {self.r1}")
        ratio = self.g / self.z_c
        if not (math.isfinite(ratio) and ratio > 0.0 and math.isfinite(self.r2 * ratio)):
            raise ValueError(f"g/z_c must be finite and > 0 in floating point, got g = {self.g}, z_c = {self.z_c}")
        if not self.omega_s > self.omega_n:
            raise ValueError(
                f"m2/m1 must leave omega_s = sqrt(r2 g/z_c) > omega_n = sqrt(g/z_c) in floating point, "
                f"got m1 = {self.m1}, m2 = {self.m2}"
            )

    @property
    def r1(self) -> float:
        """(m1 + m2)/m1 [-]."""
        return (self.m1 + self.m2) / self.m1

    @property
    def r2(self) -> float:
        """(m1 + m2)/m2 [-]; 1/r1 + 1/r2 = 1."""
        return (self.m1 + self.m2) / self.m2

    @property
    def omega_n(self) -> float:
        """Natural frequency of the sticking LIPM, sqrt(g/z_c) [1/s] (eq. 2)."""
        return math.sqrt(self.g / self.z_c)

    @property
    def omega_s(self) -> float:
        """Natural frequency of the slipping LIPM, sqrt(r2 g/z_c) [1/s] (eq. 3)."""
        return math.sqrt(self.r2 * self.g / self.z_c)

    @property
    def r_omega(self) -> float:
        """omega_s/(omega_s - omega_n) > 1 [-] (used by the points P1..P4)."""
        return self.omega_s / (self.omega_s - self.omega_n)

    def to_dict(self) -> dict:
        return {"m1": self.m1, "m2": self.m2, "z_c": self.z_c, "g": self.g, "u_max": self.u_max}


@dataclass(frozen=True, kw_only=True)
class Terrain:
    """Ground friction: a default coefficient and patches [x_start, x_end) with their own.

    `patches` is a sequence of (x_start, x_end, mu) [m, m, -], sorted and non-overlapping.
    """

    mu: float = 0.8  # friction coefficient outside every patch [-], >= 0
    patches: tuple[tuple[float, float, float], ...] = field(default=())

    def __post_init__(self):
        object.__setattr__(self, "mu", require_nonnegative("mu", self.mu))
        try:
            rows = [tuple(row) for row in self.patches]
        except TypeError:
            raise ValueError("patches must be a sequence of (x_start, x_end, mu) triples") from None
        patches = []
        for i, row in enumerate(rows):
            if len(row) != 3:
                raise ValueError(f"patches[{i}] must be (x_start, x_end, mu), got {row!r}")
            x0 = require_finite(f"patches[{i}].x_start", row[0])
            x1 = require_finite(f"patches[{i}].x_end", row[1])
            mu = require_nonnegative(f"patches[{i}].mu", row[2])
            if not x1 > x0:
                raise ValueError(f"patches[{i}].x_end must be > x_start = {x0}, got {x1}")
            if patches and x0 < patches[-1][1]:
                raise ValueError(
                    f"patches[{i}].x_start must be >= patches[{i - 1}].x_end = {patches[-1][1]} "
                    "(patches sorted and non-overlapping)"
                )
            patches.append((x0, x1, mu))
        object.__setattr__(self, "patches", tuple(patches))
        # Lookup table for mu_at: breakpoints and the coefficient to the right of each.
        edges, values = [], [self.mu]
        for x0, x1, mu in patches:
            edges += [x0, x1]
            values += [mu, self.mu]
        object.__setattr__(self, "_edges", np.array(edges, dtype=float))
        object.__setattr__(self, "_values", np.array(values, dtype=float))
        object.__setattr__(self, "_edge_list", edges)
        object.__setattr__(self, "_value_list", values)

    def mu_at(self, x):
        """Friction coefficient [-] at ground position(s) x [m]; broadcasts over arrays.

        +-inf is far left/right (the default mu); NaN has no position: ValueError.
        """
        if isinstance(x, float) and x == x:  # the plant's hot path: no numpy call on scalars (x == x: not NaN)
            return self._value_list[bisect.bisect_right(self._edge_list, x)]
        a = real_array("x", x)
        if np.isnan(a).any():
            raise ValueError("x must be a ground position [m] (a real number or +-inf), got NaN")
        if a.ndim == 0:
            return self._value_list[bisect.bisect_right(self._edge_list, float(a))]
        return self._values[np.searchsorted(self._edges, a, side="right")]

    def edges_between(self, x_a: float, x_b: float) -> np.ndarray:
        """Patch edges strictly between two positions [m] (where mu may change)."""
        x_a, x_b = (real_array(name, x) for name, x in (("x_a", x_a), ("x_b", x_b)))
        if x_a.ndim or x_b.ndim or math.isnan(x_a) or math.isnan(x_b):
            raise ValueError(f"x_a and x_b must be single ground positions [m] (not NaN), got {x_a}, {x_b}")
        lo, hi = min(float(x_a), float(x_b)), max(float(x_a), float(x_b))
        e = self._edges
        return e[(e > lo) & (e < hi)]

    def zones(self) -> tuple[tuple[float, float, float], ...]:
        """The ground as consecutive (x_start, x_end, mu) [m, m, -] from -inf to +inf."""
        bounds = [-math.inf, *self._edge_list, math.inf]
        return tuple(zip(bounds[:-1], bounds[1:], self._value_list, strict=True))

    @property
    def edges(self) -> np.ndarray:
        """Every patch edge, sorted [m]."""
        return self._edges.copy()

    def to_dict(self) -> dict:
        return {
            "mu": self.mu,
            "patches": [{"x_start": a, "x_end": b, "mu": m} for a, b, m in self.patches],
        }

    @classmethod
    def from_dict(cls, data: dict) -> Terrain:
        """The inverse of `to_dict`. ValueError naming the key for a missing, unknown or bad entry."""
        if not isinstance(data, dict):
            raise ValueError(f"terrain must be a dict with keys mu and patches, got {type(data).__name__}")
        unknown = sorted(set(data) - {"mu", "patches"})
        if unknown:
            raise ValueError(f"unknown terrain key(s) {', '.join(map(str, unknown))}; keys are mu, patches")
        rows = data.get("patches", ())
        if not isinstance(rows, (list, tuple)):
            raise ValueError(f"patches must be a list of {{x_start, x_end, mu}} objects, got {type(rows).__name__}")
        patches = []
        keys = ("x_start", "x_end", "mu")
        for i, d in enumerate(rows):
            if not isinstance(d, dict) or set(d) != set(keys):
                raise ValueError(f"patches[{i}] must be an object with exactly the keys x_start, x_end, mu, got {d!r}")
            patches.append(tuple(d[k] for k in keys))
        return cls(mu=data.get("mu", 0.8), patches=tuple(patches))
