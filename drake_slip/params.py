"""Walker parameters and terrain: frozen, keyword-only, validated value objects.

One `WalkerParams` instance is shared by the analysis, the plant, the controller and the
visualizer, so they cannot disagree about the model.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from drake_slip.validation import require_finite, require_nonnegative, require_positive


@dataclass(frozen=True, kw_only=True)
class WalkerParams:
    """The two-mass LIPM of the paper, section II (MODEL.md section 1).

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
        """Friction coefficient [-] at ground position(s) x [m]; broadcasts over arrays."""
        if isinstance(x, (float, int)):  # the plant's hot path: no numpy call on scalars
            return self._value_list[bisect.bisect_right(self._edge_list, x)]
        if np.ndim(x) == 0:
            return float(self._values[np.searchsorted(self._edges, float(x), side="right")])
        return self._values[np.searchsorted(self._edges, np.asarray(x, dtype=float), side="right")]

    def edges_between(self, x_a: float, x_b: float) -> np.ndarray:
        """Patch edges strictly between two positions [m] (where mu may change)."""
        lo, hi = min(x_a, x_b), max(x_a, x_b)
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
        """The inverse of `to_dict`."""
        patches = tuple((d["x_start"], d["x_end"], d["mu"]) for d in data.get("patches", ()))
        return cls(mu=data.get("mu", 0.8), patches=patches)
