"""Recoverability studies: many slip conditions, one CSV row each, run in parallel and resumable.

A `SweepSpec` names the values of each study dimension (patch friction, where the heel lands on
the patch, walking speed and step length, reaction delay, ankle authority u_max, longest recovery
step, step model), as a full grid or a seeded random sample. Every case is the `paper-example`
scenario (scenarios.SCENARIOS) with those values substituted and the patch placed under the third
foothold, so the case with the paper-example's values *is* that scenario. `run_sweep` runs the
cases with the exact closed-form engine or the Drake diagram on a `concurrent.futures.Executor`
(local processes by default, or a Dask distributed cluster's), writes each finished chunk of
cases as its own CSV file, so an interrupted sweep resumes where it stopped, and concatenates them
into results.csv in case order: the same spec gives the same bytes whatever the executor. A chunk
file ends with a checksum line and is recomputed when it fails its check; the output folder is
locked while a sweep runs in it; local workers die with their parent.

Each row holds the case's inputs, the simulated outcome and the analytic prediction of
`analysis` for the state at the first slip onset. The prediction assumes that slip persists (the
closed forms of a slip mode do); the simulation knows when the foot stops or leaves the patch, so
the two can disagree, and measuring where they do is one purpose of a sweep.

Units: [m], [s], [m/s]; friction coefficients [-].
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import dataclasses
import fcntl
import functools
import hashlib
import importlib.metadata
import io
import itertools
import json
import math
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, CancelledError, Executor, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from drake_slip import __version__, analysis
from drake_slip.forecast import forecast_first_step
from drake_slip.hybrid import parse_step_model
from drake_slip.labels import Mode
from drake_slip.oracle import recoverability
from drake_slip.outputs import atomic_write_text
from drake_slip.params import Terrain
from drake_slip.policy import STRATEGIES
from drake_slip.scenarios import SCENARIOS, ScenarioConfig
from drake_slip.validation import require_finite
from drake_slip.walking import GaitSpec

__all__ = [
    "BASE_SCENARIO",
    "COLUMNS",
    "DIMENSIONS",
    "ENGINES",
    "ExecutorLost",
    "FOOTHOLD",
    "LOCK",
    "Case",
    "ProgressBar",
    "Span",
    "SweepError",
    "SweepResult",
    "SweepSpec",
    "case_config",
    "case_row",
    "chunk_path",
    "code_fingerprint",
    "format_summary",
    "load_results",
    "parse_values",
    "run_chunk",
    "run_sweep",
]

BASE_SCENARIO = "paper-example"
ENGINES = ("exact", "drake")
FOOTHOLD = 2  # the patch lies under foothold n = 2 (x = L/2 + 2 L), the walker's second heel strike
BOUNDARY_BAND = 1e-6  # [m] a forecast step this close to max_step is a boundary case (integration error)
MAX_CASES = 10**7  # a larger study is almost surely a typo in a grid flag
FORMAT = 5  # of results.csv, spec.json and the chunk files; part of the spec's hash (a new one recomputes old chunks)
RESULTS = "results.csv"
SPEC = "spec.json"
CHUNKS = "chunks"
LOCK = ".sweep.lock"  # in OUT while a sweep runs there (an flock: it dies with its process)

# The study dimensions, in grid order (the last varies fastest) and CSV column order.
DIMENSIONS = (
    "mu",
    "patch_offset",
    "patch_length",
    "speed",
    "step_length",
    "reaction_delay",
    "u_max",
    "max_step",
    "step_model",
)


def _base_values() -> dict:
    """Each dimension's value in the base scenario (the defaults of SweepSpec)."""
    base = SCENARIOS[BASE_SCENARIO]
    ((x_start, x_end, mu),) = base.terrain.patches
    foothold = base.gait.half_step + FOOTHOLD * base.gait.step_length
    return {
        "mu": mu,
        "patch_offset": round(foothold - x_start, 12),  # 0.2 m: 1.5 - 1.3 is 0.19999999999999996
        "patch_length": round(x_end - x_start, 12),
        "speed": base.gait.speed,
        "step_length": base.gait.step_length,
        "reaction_delay": base.policy.reaction_delay,
        "u_max": base.params.u_max,
        "max_step": base.policy.max_step_length,
        "step_model": base.step_model,
    }


_BASE = _base_values()

# (lower bound, bound included, what it means) of the numeric dimensions.
_BOUNDS = {
    "mu": (0.0, True, "patch friction coefficient [-]"),
    "patch_offset": (0.0, False, "how far past the patch start the heel lands [m]"),  # 0: an ulp may miss it
    "patch_length": (0.0, False, "patch length [m]"),
    "speed": (0.0, False, "walking speed [m/s]"),
    "step_length": (0.0, False, "nominal step length [m]"),
    "reaction_delay": (0.0, True, "reaction delay before a recovery step [s]"),
    "u_max": (0.0, True, "ankle CoP offset bound [m]"),
    "max_step": (0.0, False, "longest recovery step [m] (inf: no limit)"),
}

# Why the paper's one-step closed form (predicted_one_step) can differ from the walk's outcome, in
# the order they are tested.
MISS_REASONS = {
    "hybrid": "the slip ended, the foot left the patch or landed at rest before or at the step (the closed form "
    "assumes none of these) and predicted_first_step, which follows them, is right",
    "forecast": "predicted_first_step is wrong too",
    "more_steps": "the walker took more than one recovery step",
    "short_step_recovered": "the only recovery step was cut to max_step, yet the walker did not fall",
    "fell_later": "the first step was long enough, yet the walker fell later",
    "other": "none of the above",
}

# Every results.csv column: (name, type, description). Types: int, float, str, bool (0/1).
COLUMNS: tuple[tuple[str, type, str], ...] = (
    ("case", int, "case index: rows are in case order, then policy order"),
    ("policy", str, "the controller's strategy: paper (step when fall-prone, the paper's closed forms) or hybrid "
     "(react to the slip onset, step where the exact hybrid model says the step recovers)"),
    ("mu", float, "patch friction coefficient [-]"),
    ("patch_offset", float, "heel strike position minus patch start [m] (how far onto the patch the heel lands)"),
    ("patch_length", float, "patch length [m]"),
    ("speed", float, "nominal walking speed [m/s]"),
    ("step_length", float, "nominal step length [m]"),
    ("reaction_delay", float, "delay from detecting fall-prone to the recovery step's touchdown [s]"),
    ("u_max", float, "ankle CoP offset bound [m]"),
    ("max_step", float, "longest recovery step [m] (inf: no limit)"),
    ("step_model", str, "paper (a sliding foot lands sliding) or at-rest (every new foot lands at rest)"),
    ("patch_start", float, "patch start x [m] (the CoM starts at x = 0)"),
    ("patch_end", float, "patch end x [m]"),
    ("t_patch", float, "time of the nominal heel strike onto the patch [s]"),
    ("t_end", float, "simulated time [s]: t_patch + duration, or the time of the fall"),
    ("outcome", str, "walking (nothing slipped), recovered (slipped, did not fall), fell, or error"),
    ("steps", int, "heel strikes and recovery steps"),
    ("recovery_steps", int, "recovery steps"),
    ("slips", int, "slip onsets"),
    ("distance_walked", float, "CoM travel [m]"),
    ("slip_t", float, "time of the first slip onset [s] (empty: nothing slipped)"),
    ("slip_mode", str, "direction of the first slip: slip-forward or slip-backward"),
    ("slip_mu", float, "friction coefficient under the foot at the first slip onset [-]"),
    ("slip_delta", float, "delta = x_c - x_f at the first slip onset [m]"),
    ("slip_delta_dot", float, "d(delta)/dt at the first slip onset [m/s]"),
    (
        "predicted_region",
        str,
        "analysis.classify of the slip-onset state in its slip mode (forward for a heel strike on the "
        "patch), ASSUMING THE SLIP PERSISTS: stable, recoverable or fall_prone (empty: nothing slipped)",
    ),
    (
        "predicted_one_step",
        bool,
        "analysis.one_step_recoverable of the slip-onset state after reaction_delay with u_r = u_max, "
        "max_step and the policy's step margin, ASSUMING THE SLIP PERSISTS (1 when nothing slipped)",
    ),
    (
        "predicted_first_step",
        bool,
        "at most one recovery step recovers, forecast from the slip-onset state alone (forecast.forecast_first_step: "
        "the closed-form hybrid flow with the slip end, patch edges and the controller's reaction-delay clock): no "
        "step is needed and the walker walks on, or the first step is at most max_step (1 when nothing slipped; "
        "paper policy rows only, empty for hybrid)",
    ),
    ("forecast_step_t", float, "time [s] the forecast puts the first recovery step at (empty: none forecast, or a "
     "hybrid row)"),
    ("forecast_step_length", float, "length [m] of the forecast first step, with no max_step limit (empty: none)"),
    ("first_step_t", float, "time of the first recovery step [s] (empty: none was taken)"),
    ("first_step_length", float, "length [m] of the first recovery step, after the max_step limit (empty: none)"),
    ("first_step_clipped", bool, "the first recovery step was cut to max_step (its closed-form need was longer)"),
    (
        "slip_ended_first",
        bool,
        "the first slip ended before the first recovery step (predicted_one_step assumes it does not)",
    ),
    (
        "one_step_observed",
        bool,
        "the simulated counterpart of predicted_first_step: the first recovery step was not clipped, or no "
        "step was taken and the walker did not fall",
    ),
    (
        "one_step_miss",
        str,
        "why predicted_one_step differs from the paper policy row's outcome (empty: it agrees, or a hybrid row): "
        + "; ".join(f"{name}: {meaning}" for name, meaning in MISS_REASONS.items()),
    ),
    ("oracle_recoverable", bool, "oracle.recoverability of the slip-onset state: the ankle alone or one admissible "
     "step recovers (empty without --oracle; 1 when nothing slipped)"),
    ("oracle_recoverable_2", bool, "the same with up to two steps"),
    ("oracle_needs_step", bool, "the ankle alone falls (every pre-step input)"),
    ("oracle_step_t", float, "time [s] of the oracle's earliest recovering step (empty: none needed, or none works)"),
    ("oracle_step_length", float, "length [m] of the shortest step that recovers at oracle_step_t (empty: none)"),
    ("termination", str, "why the run stopped, or the error of a failed case"),
)
HEADER = tuple(name for name, _, _ in COLUMNS)
_TYPES = {name: kind for name, kind, _ in COLUMNS}


# ---------------------------------------------------------------------------------------------
# The spec


@dataclass(frozen=True)
class Span:
    """The closed range [low, high]: `num` evenly spaced values (both ends) in a grid, uniform
    draws in a random sample (where `num` must be None)."""

    low: float
    high: float
    num: int | None = None

    def __post_init__(self):
        object.__setattr__(self, "low", require_finite("low", self.low))
        object.__setattr__(self, "high", require_finite("high", self.high))
        if self.high < self.low:
            raise ValueError(f"high must be >= low = {self.low}, got {self.high}")
        if self.num is not None:
            if isinstance(self.num, bool) or not isinstance(self.num, (int, np.integer)) or self.num < 1:
                raise ValueError(f"num must be an integer >= 1, got {self.num!r}")
            object.__setattr__(self, "num", int(self.num))
            if self.num == 1 and self.high != self.low:
                raise ValueError(f"num = 1 needs low == high (one value), got {self.low}:{self.high}")

    def grid(self) -> tuple[float, ...]:
        return tuple(float(v) for v in np.linspace(self.low, self.high, self.num))

    def to_dict(self) -> dict:
        return {"low": self.low, "high": self.high, "num": self.num}


Values = tuple | Span  # a dimension: explicit values, or a Span


class Case(NamedTuple):
    """One case of a sweep: its index and a value of every dimension (DIMENSIONS order)."""

    index: int
    mu: float
    patch_offset: float
    patch_length: float
    speed: float
    step_length: float
    reaction_delay: float
    u_max: float
    max_step: float
    step_model: str


@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """A recoverability study: the values of each dimension and how to run it; units in brackets.

    Each dimension takes one value, a sequence of values or a `Span`; its default is the
    paper-example's value. `samples=None` runs the full grid (the cartesian product, the last
    dimension varying fastest); `samples=N` draws N cases with `seed`, each dimension
    independently: uniform within a Span, uniformly among listed values.
    """

    mu: Values = _BASE["mu"]  # patch friction coefficient [-], >= 0
    patch_offset: Values = _BASE["patch_offset"]  # heel strike minus patch start [m], 0 < . < patch_length
    patch_length: Values = _BASE["patch_length"]  # [m], > 0
    speed: Values = _BASE["speed"]  # nominal walking speed [m/s], > 0
    step_length: Values = _BASE["step_length"]  # nominal step length [m], > 0, < 2 max_reach
    reaction_delay: Values = _BASE["reaction_delay"]  # [s], >= 0
    u_max: Values = _BASE["u_max"]  # ankle CoP offset bound [m], >= 0
    max_step: Values = _BASE["max_step"]  # longest recovery step [m], > 0 (inf: no limit)
    step_model: Values = _BASE["step_model"]  # "paper" and/or "at-rest" (also read as "at_rest")
    samples: int | None = None  # None: the full grid; N >= 1: a random sample of N cases
    seed: int = 0  # of the random sample, >= 0
    duration: float = 3.0  # simulated time after the heel strike onto the patch [s], > 0
    engine: str = "exact"  # "exact" (closed form, drake_slip.exact) or "drake" (the Drake diagram)
    chunk_size: int = 50  # cases per chunk file (the unit of parallel work and of resuming), >= 1
    policies: tuple[str, ...] = ("paper",)  # the strategies each case is run with: one row per case and policy
    oracle: bool = False  # also ask oracle.recoverability at the first slip onset (the oracle_* columns)

    def __post_init__(self):
        if self.samples is not None:
            object.__setattr__(self, "samples", _integer("samples", self.samples, 1))
            if self.samples > MAX_CASES:
                raise ValueError(f"samples must be <= {MAX_CASES} (more is almost surely a typo), got {self.samples}")
        object.__setattr__(self, "seed", _integer("seed", self.seed, 0))
        for name in DIMENSIONS:
            object.__setattr__(self, name, self._dimension(name, getattr(self, name)))
        object.__setattr__(self, "duration", _positive("duration", self.duration))
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        object.__setattr__(self, "chunk_size", _integer("chunk_size", self.chunk_size, 1))
        policies = (self.policies,) if isinstance(self.policies, str) else self.policies
        try:
            policies = tuple(policies)
        except TypeError:
            raise ValueError(f"policies must be a sequence of {', '.join(STRATEGIES)}, got {self.policies!r}") from None
        if not policies or any(p not in STRATEGIES for p in policies) or len(set(policies)) != len(policies):
            raise ValueError(
                f"policies must be distinct values among {', '.join(STRATEGIES)}, at least one, got {self.policies!r}"
            )
        object.__setattr__(self, "policies", policies)
        if not isinstance(self.oracle, bool):
            raise ValueError(f"oracle must be True or False, got {self.oracle!r}")
        # Cross-checks on the extremes: every case must be a valid scenario.
        if _high(self.patch_offset) >= _low(self.patch_length):
            raise ValueError(
                f"patch_offset must be < patch_length (the heel must land on the patch): max patch_offset "
                f"{_high(self.patch_offset)} >= min patch_length {_low(self.patch_length)} [m]"
            )
        reach = SCENARIOS[BASE_SCENARIO].max_reach
        if _high(self.step_length) >= 2.0 * reach:
            raise ValueError(
                f"step_length must be < {2.0 * reach} [m] (half a step within the leg reach {reach} m), "
                f"got {_high(self.step_length)}"
            )
        if self.is_grid and self.n_cases > MAX_CASES:
            raise ValueError(
                f"the grid has {self.n_cases} cases, more than {MAX_CASES}: check the counts of the ranges"
            )

    def _dimension(self, name: str, value) -> Values:
        if isinstance(value, Span):
            if name == "step_model":
                raise ValueError("step_model must be a list of step models, not a range")
            try:
                span = Span(value.low, value.high, value.num)
            except ValueError as e:
                raise ValueError(f"{name}: {e}") from None
            self._check(name, span.low)
            self._check(name, span.high)
            if self.samples is not None:
                if span.num is not None:
                    raise ValueError(
                        f"{name}: a count (LOW:HIGH:NUM) means nothing in a random sample (samples = {self.samples}): "
                        f"give LOW:HIGH, or drop samples for a grid"
                    )
                return span
            if span.num is None:
                raise ValueError(f"{name}: a range in a grid needs a count, low:high:num (or use --samples)")
            return span
        values = (value,) if isinstance(value, (str, float, int, np.floating, np.integer)) else value
        try:
            values = tuple(values)
        except TypeError:
            raise ValueError(f"{name} must be a value, a sequence of values or a Span, got {value!r}") from None
        if not values:
            raise ValueError(f"{name} must have at least one value")
        return tuple(self._check(name, v) for v in values)

    @staticmethod
    def _check(name: str, v):
        if name == "step_model":
            return parse_step_model(v)
        low, inclusive, meaning = _BOUNDS[name]
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ValueError(f"{name} must be a real number ({meaning}), got {v!r}")
        x = float(v)
        infinite_ok = name == "max_step" and x == math.inf
        if not (math.isfinite(x) or infinite_ok):
            raise ValueError(f"{name} must be finite, got {x}")
        if not (x >= low if inclusive else x > low):
            raise ValueError(f"{name} must be {'>=' if inclusive else '>'} {low:g} ({meaning}), got {x}")
        return x

    # -- the cases ------------------------------------------------------------------------------

    @property
    def is_grid(self) -> bool:
        return self.samples is None

    @property
    def n_cases(self) -> int:
        if not self.is_grid:
            return self.samples
        return math.prod(len(_grid_values(getattr(self, name))) for name in DIMENSIONS)

    def cases(self) -> list[Case]:
        """Every case, in case order (deterministic for the spec)."""
        if self.is_grid:
            axes = [_grid_values(getattr(self, name)) for name in DIMENSIONS]
            return [Case(i, *values) for i, values in enumerate(itertools.product(*axes))]
        # One independent stream per dimension: changing one dimension's range leaves the others' draws alone.
        streams = np.random.SeedSequence(self.seed).spawn(len(DIMENSIONS))
        columns = []
        for name, stream in zip(DIMENSIONS, streams, strict=True):
            rng, value = np.random.default_rng(stream), getattr(self, name)
            if isinstance(value, Span):
                draws = [float(v) for v in rng.uniform(value.low, value.high, self.samples)]
            else:
                draws = [value[int(k)] for k in rng.integers(0, len(value), self.samples)]
            columns.append(draws)
        return [Case(i, *values) for i, values in enumerate(zip(*columns, strict=True))]

    # -- identity -------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """JSON-ready (inf written as "inf"); `from_dict` inverts it."""
        dims = {}
        for name in DIMENSIONS:
            value = getattr(self, name)
            dims[name] = value.to_dict() if isinstance(value, Span) else [_json_float(v) for v in value]
        return {
            "format": FORMAT,
            "base_scenario": BASE_SCENARIO,
            "foothold": FOOTHOLD,
            "design": "grid" if self.is_grid else "random",
            "samples": self.samples,
            "seed": None if self.is_grid else self.seed,  # a grid has no randomness: not in the hash
            "dimensions": dims,
            "duration": self.duration,
            "engine": self.engine,
            "chunk_size": self.chunk_size,
            "policies": list(self.policies),
            "oracle": self.oracle,
        }

    @classmethod
    def from_dict(cls, data: dict) -> SweepSpec:
        dims = {}
        for name, value in data["dimensions"].items():
            if isinstance(value, dict):
                dims[name] = Span(value["low"], value["high"], value.get("num"))
            else:
                dims[name] = tuple(math.inf if v == "inf" else v for v in value)
        return cls(
            **dims,
            samples=data.get("samples"),
            seed=data.get("seed") or 0,
            duration=data["duration"],
            engine=data["engine"],
            chunk_size=data["chunk_size"],
            policies=tuple(data.get("policies", ("paper",))),
            oracle=data.get("oracle", False),
        )

    @property
    def hash(self) -> str:
        """12 hex digits identifying everything that determines the rows (names the chunk files)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def to_json(self) -> str:
        """spec.json: the spec, its hash, the number of cases and the meaning of every column."""
        data = {
            "spec": self.to_dict(),
            "hash": self.hash,
            "cases": self.n_cases,
            "drake_slip": __version__,
            "code": code_fingerprint(),
            "columns": {name: description for name, _, description in COLUMNS},
        }
        return json.dumps(data, indent=2, allow_nan=False) + "\n"


def _integer(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number > 0, got {value!r}")
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {x}")
    return x


def _grid_values(value: Values) -> tuple:
    return value.grid() if isinstance(value, Span) else value


def _low(value: Values) -> float:
    return value.low if isinstance(value, Span) else min(value)


def _high(value: Values) -> float:
    return value.high if isinstance(value, Span) else max(value)


def _json_float(v):
    return "inf" if v == math.inf else v


def parse_values(text: str, *, name: str, strings: bool = False) -> Values:
    """A dimension from the command line: "V", "V1,V2,..." or "LOW:HIGH[:NUM]" (numbers, or names
    when `strings`); ValueError naming `name`."""
    text = text.strip()
    if strings:
        values = tuple(v.strip() for v in text.split(","))
        if not all(values):
            raise ValueError(f"{name}: empty name in {text!r}")
        return values
    if ":" in text:
        parts = text.split(":")
        if len(parts) not in (2, 3):
            raise ValueError(f"{name}: a range is LOW:HIGH or LOW:HIGH:NUM, got {text!r}")
        low, high = (_number(name, p) for p in parts[:2])
        num = None
        if len(parts) == 3:
            try:
                num = int(parts[2])
            except ValueError:
                raise ValueError(f"{name}: the count of LOW:HIGH:NUM must be an integer, got {parts[2]!r}") from None
        try:
            return Span(low, high, num)
        except ValueError as e:
            raise ValueError(f"{name}: {e}") from None
    return tuple(_number(name, p) for p in text.split(","))


def _number(name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{name}: not a number: {text!r}") from None


# ---------------------------------------------------------------------------------------------
# One case


def case_config(spec: SweepSpec, case: Case, policy: str = "paper") -> ScenarioConfig:
    """The case's scenario: the base scenario with the case's values, its patch under foothold
    FOOTHOLD, and the controller strategy `policy`."""
    base = SCENARIOS[BASE_SCENARIO]
    gait = GaitSpec(
        step_length=case.step_length,
        speed=case.speed,
        max_step_length=max(base.gait.max_step_length, case.step_length),
    )
    x_start, x_end = _patch(case)
    return dataclasses.replace(
        base,
        name=f"sweep-case-{case.index}",
        description=f"sweep case {case.index} of spec {spec.hash}",
        params=dataclasses.replace(base.params, u_max=case.u_max),
        terrain=Terrain(mu=base.terrain.mu, patches=((x_start, x_end, case.mu),)),
        gait=gait,
        policy=dataclasses.replace(
            base.policy, reaction_delay=case.reaction_delay, max_step_length=case.max_step, strategy=policy
        ),
        step_model=case.step_model,
        duration=_t_patch(case) + spec.duration,
    )


def _patch(case: Case) -> tuple[float, float]:
    """(x_start, x_end) [m] of the case's patch: foothold FOOTHOLD lands patch_offset past its start."""
    foothold = case.step_length / 2.0 + FOOTHOLD * case.step_length
    x_start = foothold - case.patch_offset
    return x_start, x_start + case.patch_length


def _t_patch(case: Case) -> float:
    """[s] of the nominal heel strike onto the patch: the gait starts just after a heel strike."""
    return FOOTHOLD * case.step_length / case.speed


def case_row(spec: SweepSpec, case: Case, result, policy: str = "paper", truth=None) -> dict:
    """The results.csv row of a case run with the strategy `policy`, from its SimulationResult (or
    the exception of a failed run: then the outcome is "error"), with `truth`, the case's
    oracle.OracleResult at the first slip onset (None: not asked, or True: nothing slipped)."""
    x_start, x_end = _patch(case)
    row = {name: getattr(case, name) for name in DIMENSIONS}
    row.update(case=case.index, policy=policy, patch_start=x_start, patch_end=x_end, t_patch=_t_patch(case))
    if truth is True:
        row.update(oracle_recoverable=True, oracle_recoverable_2=True, oracle_needs_step=False)
    elif truth is not None:
        row.update(
            oracle_recoverable=truth.recoverable,
            oracle_recoverable_2=truth.recoverable_2,
            oracle_needs_step=truth.needs_step,
            oracle_step_t=truth.step_t if truth.recoverable and truth.needs_step else None,
            oracle_step_length=truth.step_length if truth.recoverable and truth.needs_step else None,
        )
    if isinstance(result, BaseException):
        row.update(outcome="error", termination=f"{type(result).__name__}: {result}")
        return row
    s = result.summary
    row.update(
        t_end=s["duration"],
        outcome=result.outcome,
        steps=s["steps"],
        recovery_steps=s["recovery_steps"],
        slips=s["slips"],
        distance_walked=s["distance_walked"],
        termination=result.termination,
        predicted_one_step=True,
        predicted_first_step=True,
    )
    steps = result.events_of("recovery_step")
    clipped = False
    if steps:
        first = steps[0]
        length = first["after"]["delta"] - first["delta"]
        clipped = abs(length) >= case.max_step - 1e-12
        ends = [e for e in result.events_of("slip_end") if e["t"] <= first["t"]]
        row.update(
            first_step_t=first["t"], first_step_length=abs(length), first_step_clipped=clipped,
            slip_ended_first=bool(ends),
        )  # fmt: skip
    # A walker that fell before any recovery step came did not recover by one step either.
    row["one_step_observed"] = not clipped and (bool(steps) or result.outcome != "fell")
    onsets = result.events_of("slip_onset")
    if onsets:
        onset = onsets[0]["after"]
        mode = Mode.parse(onset["mode"])
        config = result.config
        p, mu = config.params, config.terrain.mu_at(onset["x_f"])
        delta, delta_dot = onset["delta"], onset["delta_dot"]
        if policy == "paper":  # the forecast of the paper controller's first step (the hybrid's is its run)
            forecast = forecast_first_step(
                config, onsets[0]["t"], (onset["x_c"], onset["x_c_dot"], onset["x_f"], onset["x_f_dot"]), mode
            )
            row.update(
                predicted_first_step=forecast.within(case.max_step),
                forecast_step_t=forecast.t if forecast.needed else None,
                forecast_step_length=forecast.length if forecast.needed else None,
            )
        row.update(
            slip_t=onsets[0]["t"],
            slip_mode=mode.label,
            slip_mu=mu,
            slip_delta=delta,
            slip_delta_dot=delta_dot,
            # Both assume the slip persists (the closed forms of a slip mode do).
            predicted_region=analysis.classify(delta, delta_dot, p, mode, mu).label,
            predicted_one_step=analysis.one_step_recoverable(
                delta,
                delta_dot,
                p,
                mode,
                mu,
                delay=case.reaction_delay,
                max_step=case.max_step,
                u_r=p.u_max,
                margin=config.policy.step_margin,
            ),
        )
    if policy != "paper":
        row["predicted_first_step"] = None
    row["one_step_miss"] = _miss_reason(row) if policy == "paper" else None
    return row


def _miss_reason(row: dict) -> str | None:
    """The MISS_REASONS key for a row whose predicted_one_step differs from its outcome, else None."""
    survived = row["outcome"] != "fell"
    if row["predicted_one_step"] == survived:
        return None
    if row["predicted_first_step"] != row["predicted_one_step"]:
        return "hybrid" if row["predicted_first_step"] == row["one_step_observed"] else "forecast"
    if row["recovery_steps"] > 1:
        return "more_steps"
    if row["recovery_steps"] == 1 and row["first_step_clipped"] and survived:
        return "short_step_recovered"
    if row["one_step_observed"] and not survived:
        return "fell_later"
    return "other"


def _engine(name: str) -> Callable:
    if name == "exact":
        from drake_slip.exact import run_exact

        return run_exact
    from drake_slip.scenarios import run_scenario

    return run_scenario


# The failures of one case that the sweep records instead of stopping: a chattering or diverging
# run (SimulationError is a RuntimeError; Drake's integrator raises RuntimeError; a diverged
# summary raises ValueError) or an overflow.
_CASE_ERRORS = (RuntimeError, ValueError, ArithmeticError)


def run_chunk(spec: SweepSpec, cases: Sequence[Case]) -> str:
    """The CSV lines (no header) of `cases`, one per case and policy, in order; run in a worker
    process, Drake built there."""
    run = _engine(spec.engine)
    rows = []
    for case in cases:
        results = []
        for policy in spec.policies:
            try:
                results.append(run(case_config(spec, case, policy)))
            except _CASE_ERRORS as e:
                results.append(e)
        truth = _oracle(spec, case, results) if spec.oracle else None
        rows += [case_row(spec, case, r, p, truth) for p, r in zip(spec.policies, results, strict=True)]
    return _csv_lines(rows)


def _oracle(spec: SweepSpec, case: Case, results: list):
    """oracle.recoverability at the first slip onset (the same in every policy's run: the policies
    act alike until a slip); True if nothing slipped, None if every run failed."""
    walk = next((r for r in results if not isinstance(r, BaseException)), None)
    if walk is None:
        return None
    onsets = walk.events_of("slip_onset")
    if not onsets:
        return True
    a = onsets[0]["after"]
    state = (a["x_c"], a["x_c_dot"], a["x_f"], a["x_f_dot"])
    return recoverability(case_config(spec, case), onsets[0]["t"], state, a["mode"], detail=False)


def _run_chunk_and_say_code(spec: SweepSpec, cases: Sequence[Case]) -> tuple[str, str]:
    """(the code fingerprint of this worker, run_chunk(spec, cases)): what an executor runs."""
    return code_fingerprint(), run_chunk(spec, cases)


# ---------------------------------------------------------------------------------------------
# CSV


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (float, np.floating)):
        return repr(float(value))  # the shortest text that reads back to the same float
    return str(value)


def _csv_lines(rows: list[dict], header: bool = False) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    if header:
        writer.writerow(HEADER)
    for row in rows:
        writer.writerow([_cell(row.get(name)) for name in HEADER])
    return buf.getvalue()


_HEADER_LINE = _csv_lines([], header=True)


def _parse(name: str, text: str):
    if text == "":
        return None
    kind = _TYPES[name]
    if kind is bool:
        return text == "1"
    if name == "step_model":  # results of format 4 and before spell it at_rest
        return parse_step_model(text)
    return kind(text)


def load_results(path) -> list[dict]:
    """The rows of a results.csv with typed values (None for empty cells)."""
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != HEADER:
            raise ValueError(f"{path} is not a drake-slip sweep results file (unexpected header)")
        return [{name: _parse(name, row[name]) for name in HEADER} for row in reader]


# ---------------------------------------------------------------------------------------------
# Running a sweep


@dataclass(frozen=True)
class SweepResult:
    """What `run_sweep` did: the rows (typed, case order), which chunks it computed and which it
    found finished, the files it wrote, the wall time [s], and the chunk files it found damaged
    (k, why), which it recomputed (they are among computed_chunks)."""

    spec: SweepSpec
    out: Path
    rows: list[dict]
    computed_chunks: tuple[int, ...]
    resumed_chunks: tuple[int, ...]
    files: tuple[Path, ...]
    wall_time: float
    rejected_chunks: tuple[tuple[int, str], ...] = ()

    def summary(self) -> dict:
        """Cases, falls, errors, recovery rate (outcome != fell), and how the predictions fare.

        Over the rows of the spec's first policy: first_step_*, the forecast of the first recovery
        step (predicted_first_step) against the simulated one (one_step_observed): agreement,
        disagreements, those within BOUNDARY_BAND of max_step, and the fraction of cases stepped in
        both whose step times agree to 1e-6 s; predicted_rate, agreement(_slipped) and misses: the
        paper's closed form (predicted_one_step) against the walk's outcome, each disagreement
        counted under its MISS_REASONS key. `policies`: per policy, its recovery rate, and with the
        oracle, `policy_scores`. `closed_form_vs_oracle`: closed_form_scores. Rates are over the
        cases that ran (not errors), NaN when there are none.
        """
        first = self.spec.policies[0]
        ok = [r for r in self.rows if r["outcome"] != "error" and r["policy"] == first]
        slipped = [r for r in ok if r["slips"]]
        survived = [r["outcome"] != "fell" for r in ok]
        missed = [r for r in ok if r["predicted_first_step"] != r["one_step_observed"]]
        # the forecast steps of the misses, against their max_step:
        near = [abs(r["forecast_step_length"] - r["max_step"]) for r in missed if r["forecast_step_length"] is not None]
        stepped = [r for r in ok if r["forecast_step_t"] is not None and r["first_step_t"] is not None]
        policies = {}
        for policy in self.spec.policies:
            mine = [r for r in self.rows if r["outcome"] != "error" and r["policy"] == policy]
            policies[policy] = {"cases": len(mine), "fell": sum(r["outcome"] == "fell" for r in mine),
                                "recovery_rate": _mean([r["outcome"] != "fell" for r in mine])}  # fmt: skip
            if self.spec.oracle:
                policies[policy].update(policy_scores(mine))
        return {
            "cases": self.spec.n_cases,
            "errors": len([r for r in self.rows if r["policy"] == first]) - len(ok),
            "fell": sum(not s for s in survived),
            "slipped": len(slipped),
            "recovery_rate": _mean(survived),
            "first_step_agreement": _mean([r["predicted_first_step"] == r["one_step_observed"] for r in ok]),
            "first_step_disagreements": len(missed),
            "first_step_near_boundary": sum(gap <= BOUNDARY_BAND for gap in near),
            "first_step_time_agreement": _mean(
                [abs(r["forecast_step_t"] - r["first_step_t"]) <= 1e-6 for r in stepped]
            ),
            "predicted_rate": _mean([r["predicted_one_step"] for r in ok]),
            "agreement": _mean([r["predicted_one_step"] == s for r, s in zip(ok, survived, strict=True)]),
            "agreement_slipped": _mean([r["predicted_one_step"] == (r["outcome"] != "fell") for r in slipped]),
            "misses": {reason: sum(r["one_step_miss"] == reason for r in ok) for reason in MISS_REASONS},
            "policies": policies,
            "closed_form_vs_oracle": closed_form_scores(slipped) if self.spec.oracle else None,
            "computed_cases": sum(len(_chunk_range(self.spec, k)) for k in self.computed_chunks),
            "damaged_chunks": len(self.rejected_chunks),
            "wall_time": self.wall_time,
        }


def _mean(values) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def policy_scores(rows: list[dict]) -> dict:
    """A policy's rows scored against the oracle, over the cases that slipped:

    efficiency: recovered / oracle-recoverable (one step); efficiency_step: the same over the cases
    where a step is needed; preventable_falls(_2): falls where one (two) steps would have saved it;
    beyond_oracle: recoveries where the oracle says two steps cannot (possible only with three or
    more recovery steps, outside its class; `beyond_oracle_max_steps` counts them), which with at
    most two steps would be an oracle bug (`beyond_oracle_bug`).
    """
    slipped = [r for r in rows if r["slips"] and r["oracle_recoverable"] is not None]
    recoverable = [r for r in slipped if r["oracle_recoverable"]]
    needing = [r for r in recoverable if r["oracle_needs_step"]]
    beyond = [r for r in slipped if not r["oracle_recoverable_2"] and r["outcome"] != "fell"]
    return {
        "oracle_recoverable": len(recoverable),
        "oracle_needs_step": len(needing),
        "efficiency": _mean([r["outcome"] != "fell" for r in recoverable]),
        "efficiency_step": _mean([r["outcome"] != "fell" for r in needing]),
        "preventable_falls": sum(r["outcome"] == "fell" for r in recoverable),
        "preventable_falls_2": sum(r["outcome"] == "fell" and r["oracle_recoverable_2"] for r in slipped),
        "beyond_oracle": len(beyond),
        "beyond_oracle_bug": sum(r["recovery_steps"] <= 2 for r in beyond),
    }


def closed_form_scores(rows: list[dict]) -> dict:
    """The paper's closed form (predicted_one_step) against the oracle's one-step verdict, over the
    cases that slipped: both_safe, both_lost, falsely_safe (predicted recoverable, the oracle says
    not), falsely_lost (predicted not, the oracle says recoverable)."""
    pairs = [(r["predicted_one_step"], r["oracle_recoverable"]) for r in rows if r["oracle_recoverable"] is not None]
    return {
        "both_safe": sum(p and o for p, o in pairs),
        "both_lost": sum(not p and not o for p, o in pairs),
        "falsely_safe": sum(p and not o for p, o in pairs),
        "falsely_lost": sum(o and not p for p, o in pairs),
    }


def chunk_path(out, spec: SweepSpec, k: int) -> Path:
    """The file of chunk k of the spec: OUT/chunks/<spec hash>-<code fingerprint>-<k>.csv."""
    return Path(out) / CHUNKS / f"{spec.hash}-{code_fingerprint()}-{k:06d}.csv"


@functools.cache
def code_fingerprint() -> str:
    """12 hex digits of the code that computes the rows: every drake_slip source file and the
    installed Drake version. It names the chunk files, so a sweep resumed after the code changed
    recomputes its chunks instead of mixing rows of two versions."""
    try:
        drake = importlib.metadata.version("drake")
    except importlib.metadata.PackageNotFoundError:
        drake = "none"
    return source_fingerprint(Path(__file__).resolve().parent, drake)


def source_fingerprint(package: Path, extra: str = "") -> str:
    """12 hex digits of the *.py files below `package` (their paths and bytes) and `extra`."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    digest.update(extra.encode())
    return digest.hexdigest()[:12]


def _chunk_range(spec: SweepSpec, k: int) -> range:
    return range(k * spec.chunk_size, min((k + 1) * spec.chunk_size, spec.n_cases))


class SweepError(RuntimeError):
    """A sweep that cannot start or go on: its folder is in use, its executor was lost, or a
    finished chunk changed under it. The chunks finished so far are kept; a rerun resumes."""


class ExecutorLost(SweepError):
    """The executor stopped running chunks (`cause`: what it raised, e.g. a Dask client's
    CancelledError once its scheduler is gone, or a BrokenProcessPool)."""

    def __init__(self, cause: BaseException):
        self.cause = f"{type(cause).__name__}: {cause}" if str(cause) else type(cause).__name__
        super().__init__(f"the executor failed ({self.cause}); the finished chunks are kept: rerun to resume")


# The last line of a chunk file, written last: what the file holds, and the sha256 of every byte before it.
_END = re.compile(
    r"#end chunk=(?P<chunk>\d+) cases=(?P<start>\d+):(?P<stop>\d+) rows=(?P<rows>\d+) fields=(?P<fields>\d+) "
    r"spec=(?P<spec>\w+) code=(?P<code>\w+) sha256=(?P<sha256>[0-9a-f]{64})"
)


def _chunk_text(spec: SweepSpec, k: int, body: str) -> str:
    """A chunk file: the header, the CSV lines `body` of chunk k (one row per case and policy) and the #end line."""
    r = _chunk_range(spec, k)
    text = _HEADER_LINE + body
    rows = len(r) * len(spec.policies)
    end = (
        f"#end chunk={k} cases={r.start}:{r.stop} rows={rows} fields={len(HEADER)} spec={spec.hash} "
        f"code={code_fingerprint()} sha256={hashlib.sha256(text.encode()).hexdigest()}"
    )
    return text + end + "\n"


def _verified_body(path: Path, spec: SweepSpec, k: int, cases: Sequence[Case]) -> tuple[str | None, str | None]:
    """(body, None) if `path` is chunk k of `spec` intact, (None, why) if it fails a check, (None, None) if absent.

    The checks: the #end line is there (a file cut short has none) and its sha256 matches (an edit
    changes it); it names this spec, code, chunk and cases, one row per case and policy of len(HEADER) fields
    (a swapped or foreign chunk names another); and every row holds its case's index and inputs.
    """
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        return None, None
    except OSError as e:
        return None, f"unreadable: {e.strerror}"
    except UnicodeDecodeError:
        return None, "not UTF-8 text"
    content, _, last = text.removesuffix("\n").rpartition("\n")
    end = _END.fullmatch(last) if text.endswith("\n") else None
    if end is None:
        return None, "no checksum line: cut short?"
    content += "\n"
    if hashlib.sha256(content.encode()).hexdigest() != end["sha256"]:
        return None, "checksum mismatch: edited?"
    if (end["spec"], end["code"]) != (spec.hash, code_fingerprint()):
        return None, f"written by another sweep (spec {end['spec']}, code {end['code']})"
    r = _chunk_range(spec, k)
    held = (int(end["chunk"]), int(end["start"]), int(end["stop"]), int(end["rows"]), int(end["fields"]))
    if held != (k, r.start, r.stop, len(r) * len(spec.policies), len(HEADER)):
        return None, f"holds chunk {held[0]}, cases {held[1]}-{held[2] - 1}; expected cases {r.start}-{r.stop - 1}"
    if not content.startswith(_HEADER_LINE):
        return None, "unexpected header"
    body = content[len(_HEADER_LINE) :]
    try:
        rows = list(csv.reader(io.StringIO(body, newline="")))
    except csv.Error as e:
        return None, f"unreadable CSV: {e}"
    if len(rows) != len(cases) * len(spec.policies):
        return None, f"{len(rows)} rows, expected {len(cases) * len(spec.policies)}"
    inputs = ("case", "policy", *DIMENSIONS)
    columns = [HEADER.index(name) for name in inputs]
    expected_rows = [(case, policy) for case in cases for policy in spec.policies]
    for cells, (case, policy) in zip(rows, expected_rows, strict=True):
        if len(cells) != len(HEADER):
            return None, f"a row of {len(cells)} fields, expected {len(HEADER)}"
        expected = [_cell(case.index), policy, *(_cell(getattr(case, name)) for name in DIMENSIONS)]
        for name, column, want in zip(inputs, columns, expected, strict=True):
            if cells[column] != want:
                return None, f"case {case.index}: {name} = {cells[column]!r}, expected {want!r}"
    return body, None


def _check_target(out: Path, spec: SweepSpec, force: bool) -> None:
    """FileExistsError if OUT/results.csv is a finished sweep of a different spec (unless force)."""
    results = out / RESULTS
    if not results.exists():
        return
    try:
        old = json.loads((out / SPEC).read_text(encoding="utf-8"))["spec"]
    except (OSError, ValueError, KeyError, TypeError):
        old = None
    if old == spec.to_dict():
        return
    if not force:
        if not isinstance(old, dict):
            what = "an unknown sweep (no readable spec.json)"
        elif old.get("format") != FORMAT:
            what = (
                f"a sweep of another drake-slip version (results format {old.get('format')}, this one writes {FORMAT})"
            )
        else:
            what = "a different sweep"
        raise FileExistsError(f"{results} holds {what}; pass --force to overwrite it")
    results.unlink()


@contextlib.contextmanager
def folder_lock(out: Path):
    """Hold OUT's lock (an exclusive flock on OUT/LOCK, its fd yielded) for the block; SweepError
    at once if another sweep holds it. The kernel releases an flock when its holder dies, so a lock
    file left by a killed sweep blocks nothing; the file is removed on release."""
    path = out / LOCK
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            os.close(fd)
            who = f" (process {holder})" if holder.isdigit() else ""
            raise SweepError(
                f"{out} is in use by another sweep{who}; wait for it to end, or use another folder"
            ) from None
        except BaseException:
            os.close(fd)
            raise
        try:
            current = os.stat(path)
        except FileNotFoundError:
            current = None
        mine = os.fstat(fd)
        if current is not None and (current.st_dev, current.st_ino) == (mine.st_dev, mine.st_ino):
            break
        os.close(fd)  # its holder removed the file after we opened it: lock the file now there
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield fd
    finally:
        path.unlink(missing_ok=True)  # still holding it: whoever opened this file will retry on a new one
        os.close(fd)


def _init_worker(parent: int, lock_fd: int) -> None:
    """Local worker initializer: Ctrl-C reaches the whole process group, but only the parent
    handles it; the worker does not keep the folder's lock and dies with its parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.close(lock_fd)  # (the parent's copy keeps the lock)
    die_with(parent)


_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with(parent: int, poll: float = 0.5) -> None:
    """Make this process die when `parent` (its parent) does: the kernel's parent-death signal
    (Linux prctl), else a thread that polls os.getppid(). Without it, a SIGKILLed sweep's workers
    would wait for work forever."""
    try:
        armed = ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):  # no prctl: not Linux
        armed = False
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent, poll), daemon=True, name="die-with-parent").start()
    if os.getppid() != parent:  # it died before the signal was armed
        os._exit(1)


def _watch_parent(parent: int, poll: float) -> None:
    while os.getppid() == parent:
        time.sleep(poll)
    os.kill(os.getpid(), signal.SIGKILL)


def run_sweep(
    spec: SweepSpec,
    out,
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
    max_pending: int | None = None,
    figures: bool = True,
) -> SweepResult:
    """Run every unfinished chunk of `spec`, write OUT/results.csv, OUT/spec.json and the map.

    executor: any concurrent.futures.Executor (e.g. a Dask Client's `get_executor()`); it is
    used, not shut down. Without one: `workers` local processes (default os.cpu_count(), the
    'fork' context; 1 runs in this process). Chunk files of the spec already in OUT/chunks are
    reused if they pass their integrity check (row count, fields, case indices and inputs, a
    checksum written last), recomputed otherwise (SweepResult.rejected_chunks says which and why).
    FileExistsError if OUT/results.csv belongs to a different spec (unless `force`).
    progress(done, total) is called with case counts as chunks finish.
    max_pending bounds the chunks submitted at once (default 4 per local worker, 1024 for a given
    executor).
    """
    if not isinstance(spec, SweepSpec):
        raise ValueError(f"spec must be a SweepSpec, got {type(spec).__name__}")
    if workers is not None:
        workers = _integer("workers", workers, 1)
    t0 = time.perf_counter()
    try:
        _engine(spec.engine)  # fail here, not in every worker
    except ImportError as e:
        raise ValueError(f"engine {spec.engine!r} cannot be loaded ({e}); choose another engine") from None
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out) as lock_fd:
        return _run_locked(spec, out, lock_fd, executor, workers, force, progress, max_pending, figures, t0)


def _run_locked(spec, out, lock_fd, executor, workers, force, progress, max_pending, figures, t0) -> SweepResult:
    """`run_sweep` once OUT is locked (`lock_fd`, which local workers close)."""
    _check_target(out, spec, force)
    atomic_write_text(out / SPEC, spec.to_json())
    (out / CHUNKS).mkdir(parents=True, exist_ok=True)

    cases = spec.cases()
    n_chunks = math.ceil(len(cases) / spec.chunk_size)

    def chunk_cases(k: int) -> list[Case]:
        r = _chunk_range(spec, k)
        return cases[r.start : r.stop]

    resumed, rejected = [], []
    for k in range(n_chunks):
        body, why = _verified_body(chunk_path(out, spec, k), spec, k, chunk_cases(k))
        if body is not None:
            resumed.append(k)
        elif why is not None:
            rejected.append((k, why))
    todo = sorted(set(range(n_chunks)) - set(resumed))
    done = sum(len(_chunk_range(spec, k)) for k in resumed)
    if progress is not None:
        progress(done, len(cases))

    def finished(k: int, body: str) -> None:
        nonlocal done
        atomic_write_text(chunk_path(out, spec, k), _chunk_text(spec, k, body))
        done += len(_chunk_range(spec, k))
        if progress is not None:
            progress(done, len(cases))

    workers = workers or os.cpu_count() or 1
    if executor is not None:
        _run_on(executor, spec, todo, chunk_cases, finished, max_pending or 1024)
    elif workers == 1 or len(todo) <= 1:
        for k in todo:
            finished(k, run_chunk(spec, chunk_cases(k)))
    else:
        _run_local(spec, todo, chunk_cases, finished, workers, max_pending or 4 * workers, lock_fd)

    parts = [_HEADER_LINE]
    for k in range(n_chunks):  # checked again: results.csv is made of verified chunks only
        body, why = _verified_body(chunk_path(out, spec, k), spec, k, chunk_cases(k))
        if body is None:
            raise SweepError(f"chunk {k} changed during the sweep ({why or 'deleted'}); rerun to recompute it")
        parts.append(body)
    results = atomic_write_text(out / RESULTS, "".join(parts))
    rows = load_results(results)
    files = [results, out / SPEC]
    if figures:
        from drake_slip import sweep_plots

        files += sweep_plots.write_sweep_figures(rows, out, spec=spec)
    wall_time = time.perf_counter() - t0
    return SweepResult(spec, out, rows, tuple(todo), tuple(resumed), tuple(files), wall_time, tuple(rejected))


def _run_local(spec, todo, chunk_cases, finished, workers: int, max_pending: int, lock_fd: int) -> None:
    """`_run_on` a pool of `workers` forked local processes, which die with this process."""
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(todo)),
        mp_context=multiprocessing.get_context("fork"),  # pydrake forks fine (docs/drake.md §6)
        initializer=_init_worker,
        initargs=(os.getpid(), lock_fd),
    )
    try:
        _run_on(pool, spec, todo, chunk_cases, finished, max_pending)
    except BaseException:
        # Finished chunks are on disk; stop the rest now rather than after their chunks.
        for process in list(getattr(pool, "_processes", {}).values()):
            process.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


# How an executor says it can no longer run chunks: a future it cancelled itself (a Dask client
# that lost its scheduler), a broken pool (a worker killed), a lost connection, a timeout.
_EXECUTOR_FAILURES = (CancelledError, BrokenExecutor, OSError, TimeoutError)


def _from_executor(call, *args):
    """call(*args), an executor's submit or a future's result; ExecutorLost if the executor failed."""
    try:
        return call(*args)
    except _EXECUTOR_FAILURES as e:
        raise ExecutorLost(e) from e


def _run_on(executor: Executor, spec, todo, chunk_cases, finished, max_pending: int) -> None:
    """Submit the chunks `todo` with at most max_pending in flight; `finished(k, body)` for each, as they end."""
    queue, pending = list(reversed(todo)), {}
    try:
        while queue or pending:
            while queue and len(pending) < max_pending:
                k = queue.pop()
                pending[_from_executor(executor.submit, _run_chunk_and_say_code, spec, chunk_cases(k))] = k
            complete, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(complete, key=pending.get):
                k = pending.pop(future)
                code, body = _from_executor(future.result)
                if code != code_fingerprint():  # a cluster installed apart: its rows would be labelled ours
                    raise SweepError(
                        f"a worker runs other code (fingerprint {code}, here {code_fingerprint()}): install the same "
                        "drake_slip and Drake on every worker"
                    )
                finished(k, body)
    except BaseException:
        for future in pending:
            future.cancel()
        raise


# ---------------------------------------------------------------------------------------------
# Reporting


def format_summary(result: SweepResult) -> str:
    """A few lines for the terminal: cases, recovery rate, prediction agreement, the policies against
    the oracle, wall time, files."""
    s = result.summary()
    resumed = s["cases"] - s["computed_cases"]
    rate = f", {s['computed_cases'] / result.wall_time:.1f} cases/s" if s["computed_cases"] else ""
    first = result.spec.policies[0]
    of = f" ({first} policy)" if len(result.spec.policies) > 1 else ""
    lines = [
        f"sweep {result.spec.hash}: {s['cases']} cases ({s['computed_cases']} computed, {resumed} resumed) "
        f"with the {result.spec.engine} engine in {result.wall_time:.1f} s{rate}",
        f"recovery rate{of} {_pct(s['recovery_rate'])} (outcome != fell; {s['fell']} fell, {s['slipped']} slipped"
        + (f", {s['errors']} errors" if s["errors"] else "")
        + ")",
        *_damaged_line(result.rejected_chunks),
        f"first recovery step{of}, forecast from the slip onset (forecast.forecast_first_step) vs simulated: "
        f"{_pct(s['first_step_agreement'])} agree ({s['first_step_disagreements']} disagree, "
        f"{s['first_step_near_boundary']} of them within {BOUNDARY_BAND:g} m of max_step); "
        f"step times agree in {_pct(s['first_step_time_agreement'])}",
        f"paper closed form (docs/model.md §3.7, the slip persists) predicts {_pct(s['predicted_rate'])} one-step "
        f"recoverable; agrees with the outcome{of} in {_pct(s['agreement'])}; misses: "
        + (", ".join(f"{n} {reason}" for reason, n in s["misses"].items() if n) or "none"),
    ]
    for policy, p in s["policies"].items():
        line = f"policy {policy}: recovery rate {_pct(p['recovery_rate'])} ({p['fell']} fell)"
        if result.spec.oracle:
            line += (
                f"; recovers {_pct(p['efficiency'])} of the {p['oracle_recoverable']} oracle-recoverable slips "
                f"({_pct(p['efficiency_step'])} of the {p['oracle_needs_step']} that need a step); "
                f"falls one step could have prevented: {p['preventable_falls']} (two steps: {p['preventable_falls_2']})"
                + (f"; {p['beyond_oracle']} recoveries beyond the two-step oracle ({p['beyond_oracle_bug']} with at "
                   f"most two steps)" if p["beyond_oracle"] else "")
            )  # fmt: skip
        lines.append(line)
    c = s["closed_form_vs_oracle"]
    if c is not None:
        lines.append(
            f"paper closed form vs the oracle (one step, {s['slipped']} slips): {c['both_safe']} both recoverable, "
            f"{c['both_lost']} both not, {c['falsely_safe']} falsely safe, {c['falsely_lost']} falsely lost"
        )
    lines.append("wrote " + ", ".join(str(p) for p in result.files))
    return "\n".join(lines)


def _damaged_line(rejected, shown: int = 5) -> list[str]:
    """[] or the one line that lists the damaged chunk files found (and recomputed), with why."""
    if not rejected:
        return []
    listed = ", ".join(f"chunk {k} ({why})" for k, why in rejected[:shown])
    more = f" and {len(rejected) - shown} more" if len(rejected) > shown else ""
    return [f"recomputed {len(rejected)} damaged chunk file{'s' * (len(rejected) > 1)}: {listed}{more}"]


def _pct(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{100.0 * x:.1f}%"


class ProgressBar:
    """progress(done, total) as tqdm's one updating line (cases, rate, time left) on `stream`.

    Writes nothing unless the stream is a TTY (tqdm's disable=None): a log file or a test gets no
    carriage returns."""

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self._bar = None

    def __call__(self, done: int, total: int) -> None:
        if self._bar is None:  # the first call counts the resumed cases
            self._bar = tqdm(total=total, initial=done, desc="sweep", unit="case", file=self.stream, disable=None,
                             dynamic_ncols=True, smoothing=0.1)  # fmt: skip
        else:
            self._bar.update(done - self._bar.n)

    def close(self) -> None:
        """End the line (call once the sweep is done or interrupted)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
