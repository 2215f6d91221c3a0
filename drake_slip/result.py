"""SimulationResult: events with their exact states, logs, summary and outcome of one run."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from drake_slip import analysis
from drake_slip.hybrid import EventKind, EventRecord, WalkerState
from drake_slip.labels import Mode
from drake_slip.outputs import atomic_write_text

STEP_EVENTS = (EventKind.HEEL_STRIKE, EventKind.RECOVERY_STEP)


@dataclass
class SimulationResult:
    """What one run produced. `to_dict()` is the JSON schema of docs/outputs.md."""

    scenario: str
    outcome: str  # "recovered" | "fell" | "walking"
    config: object  # the ScenarioConfig that was run
    events: list[dict]
    logs: dict[str, tuple[np.ndarray, np.ndarray]] = field(repr=False)  # name -> (times [s], data)
    summary: dict
    termination: str  # why the run stopped

    def to_dict(self) -> dict:
        c = self.config
        return {
            "scenario": self.scenario,
            "outcome": self.outcome,
            "params": c.params.to_dict(),
            "terrain": c.terrain.to_dict(),
            "step_model": c.step_model,
            "control_period": c.control_period,
            "events": self.events,
            "summary": self.summary,
            "termination": self.termination,
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    def write_json(self, path) -> None:
        """Write `to_json()` to `path` atomically."""
        atomic_write_text(path, self.to_json())

    def events_of(self, kind: str) -> list[dict]:
        """The events of one kind ('heel_strike', 'slip_onset', ...), in time order."""
        kinds = [k.label for k in EventKind]
        if kind not in kinds:  # a misspelt kind would otherwise silently find no events
            raise ValueError(f"kind must be one of {', '.join(kinds)}, got {kind!r}")
        return [e for e in self.events if e["kind"] == kind]


def _state_dict(x: WalkerState, mode: Mode) -> dict:
    return {
        "x_c": x.x_c,
        "x_c_dot": x.x_c_dot,
        "x_f": x.x_f,
        "x_f_dot": x.x_f_dot,
        "delta": x.delta,
        "delta_dot": x.delta_dot,
        "mode": mode.label,
    }


def event_dict(record: EventRecord, params, terrain) -> dict:
    """One event as JSON: the state and region just before it and the state just after it."""
    before = _state_dict(record.before, record.mode_before)
    mu_before = terrain.mu_at(record.before.x_f)
    region = analysis.classify(record.before.delta, record.before.delta_dot, params, record.mode_before, mu_before)
    return {
        "t": record.t,
        "kind": record.kind.label,
        **before,
        "region": region.label,
        "after": _state_dict(record.after, record.mode_after),
    }


def region_history(states: np.ndarray, modes: np.ndarray, config) -> np.ndarray:
    """Region (1 x N) of logged states (4 x N) in their logged modes (1 x N), as RegionClassifier says."""
    x_c, x_c_dot, x_f, x_f_dot = states
    mu = config.terrain.mu_at(x_f)
    regions = analysis.classify(x_c - x_f, x_c_dot - x_f_dot, config.params, modes[0].astype(np.int64), mu)
    return np.asarray(regions, dtype=float).reshape(1, -1)


def result_from_records(
    config, records, logs: dict, x_end: WalkerState, t_end: float, *, message: str
) -> SimulationResult:
    """`result.build_result` from plain data: event records, logs {name: (times, data)}, the final
    state and time [s] (instead of a Drake context and handles), and why the run ended
    (`message`; "" when it reached its final time).

    The outcome is "fell" if the records end with a fall (hybrid.leave_reach: the CoM left the
    leg's reach behind the foot, or a step landed beyond it), else "recovered" if anything
    slipped, else "walking". A run ended by forward progress past the reach did not fall."""
    records = list(records)
    fell = bool(records) and records[-1].kind is EventKind.FALL
    events = [event_dict(r, config.params, config.terrain) for r in records]
    logs = dict(logs)
    if "region" not in logs:
        logs["region"] = (logs["state"][0], region_history(logs["state"][1], logs["contact_mode"][1], config))
    kinds = [r.kind for r in records]
    # A run that starts sliding (set_state with a sliding foot) has had a slip without an onset.
    started_sliding = logs["contact_mode"][1].size > 0 and logs["contact_mode"][1][0, 0] != Mode.STICK
    slips = kinds.count(EventKind.SLIP_ONSET) + int(started_sliding)
    outcome = "fell" if fell else ("recovered" if slips else "walking")
    x0 = config.start()
    summary = {
        "distance_walked": x_end.x_c - x0[0],
        "steps": sum(kinds.count(k) for k in STEP_EVENTS),
        "heel_strikes": kinds.count(EventKind.HEEL_STRIKE),
        "slips": slips,
        "recovery_steps": kinds.count(EventKind.RECOVERY_STEP),
        "duration": t_end,
    }
    termination = message or f"reached the final time {t_end:g} s"
    for key, value in summary.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"summary.{key} is not finite ({value}): the simulation diverged")
    return SimulationResult(config.name, outcome, config, events, logs, summary, termination)


def build_result(config, handles, root_context, *, message: str) -> SimulationResult:
    """The result of a Drake run: the plant's event log, the loggers and the final state."""
    plant = handles.plant
    plant_context = plant.GetMyContextFromRoot(root_context)
    logs = {}
    for name, logger in handles.loggers.items():
        log = logger.FindLog(root_context)
        logs[name] = (log.sample_times().copy(), log.data().copy())
    return result_from_records(
        config, plant.get_events(plant_context), logs, plant.get_state(plant_context), root_context.get_time(),
        message=message,
    )  # fmt: skip
