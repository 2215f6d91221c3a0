"""Named scenarios (walking, slip onset, recovery) and `run_scenario`.

Every scenario is a `ScenarioConfig`; `run_scenario(name, **overrides)` replaces any of its
fields (and `mu`, `patch` its slippery patch), builds the diagram with `diagram.build_diagram`,
simulates and returns a `SimulationResult` whose `to_dict()` is the JSON of docs/outputs.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from drake_slip.errors import CHATTERING, DIVERGED, SimulationError
from drake_slip.hybrid import parse_step_model
from drake_slip.labels import spelling
from drake_slip.params import Terrain, WalkerParams
from drake_slip.policy import RecoveryPolicy
from drake_slip.result import SimulationResult, build_result
from drake_slip.validation import require_finite, require_nonnegative, require_positive
from drake_slip.walking import GaitSpec

MAX_GROWTH_PER_PERIOD = 600.0  # [-] e-folds of the slip dynamics per control period (exp(600) ~ 1e260)


@dataclass(frozen=True, kw_only=True)
class ScenarioConfig:
    """Everything a run needs; units in brackets."""

    name: str
    description: str
    params: WalkerParams = field(default_factory=WalkerParams)
    terrain: Terrain = field(default_factory=Terrain)
    gait: GaitSpec | None = field(default_factory=GaitSpec)  # None: standing, no heel strikes
    policy: RecoveryPolicy = field(default_factory=RecoveryPolicy)
    constant_ankle: float | None = None  # [m]: open loop, a constant CoP offset and no controller
    step_model: str = "paper"  # "paper" or "at-rest" (also read as "at_rest", stored as "at-rest")
    control_period: float | None = 1e-3  # [s]; None: continuous control
    duration: float = 6.0  # [s]
    initial_state: tuple[float, float, float, float] | None = None  # (x_c, x_c_dot, x_f, x_f_dot);
    #   None: just after a nominal heel strike with the CoM at x = 0
    max_reach: float = 0.6  # the leg's reach [m]: leaving it behind the foot is a fall, ahead of it progress
    accuracy: float = 1e-7  # integrator and context accuracy
    max_event_rate: float = 200.0  # hybrid events per simulated second beyond which the run fails (chattering)

    def __post_init__(self):
        for name, kind in (("name", str), ("description", str)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{name} must be a str, got {getattr(self, name)!r}")
        if not self.name.strip():
            raise ValueError("name must be a non-empty str")
        for name, kind in (("params", WalkerParams), ("terrain", Terrain), ("policy", RecoveryPolicy)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}")
        if self.gait is not None:
            if not isinstance(self.gait, GaitSpec):
                raise ValueError(f"gait must be a GaitSpec or None (standing), got {type(self.gait).__name__}")
            self.gait.orbital_energy(self.params)  # ValueError if this gait cannot be walked by this walker
        object.__setattr__(self, "step_model", parse_step_model(self.step_model))
        if self.control_period is not None:
            object.__setattr__(self, "control_period", require_positive("control_period", self.control_period))
            # A slide grows like exp(omega_s t): over one control period it must stay a float (e^600 ~ 1e260).
            growth = self.params.omega_s * self.control_period
            if not growth <= MAX_GROWTH_PER_PERIOD:
                raise ValueError(
                    f"control_period must be <= {MAX_GROWTH_PER_PERIOD:g}/omega_s = "
                    f"{MAX_GROWTH_PER_PERIOD / self.params.omega_s:.3g} s for these parameters (a slip grows like "
                    f"exp(omega_s t), omega_s = {self.params.omega_s:.4g} 1/s), got {self.control_period}"
                )
        mus = {"terrain.mu": self.terrain.mu, **{f"terrain.patches[{i}].mu": m for i, (_, _, m) in
                                                 enumerate(self.terrain.patches)}}  # fmt: skip
        for name, mu in mus.items():
            if not math.isfinite(self.params.r1 * mu * self.params.z_c):
                raise ValueError(f"{name} must keep the friction cone r1 mu z_c finite for these parameters, got {mu}")
        object.__setattr__(self, "duration", require_positive("duration", self.duration))
        if self.control_period is not None and not self.duration >= self.control_period:
            raise ValueError(
                f"duration must be >= control_period = {self.control_period} s (at least one control tick), "
                f"got {self.duration}"
            )
        object.__setattr__(self, "max_reach", require_positive("max_reach", self.max_reach))
        object.__setattr__(self, "accuracy", require_positive("accuracy", self.accuracy))
        object.__setattr__(self, "max_event_rate", require_positive("max_event_rate", self.max_event_rate))
        if self.initial_state is not None:
            if (
                isinstance(self.initial_state, str)
                or not hasattr(self.initial_state, "__len__")
                or (len(self.initial_state) != 4)
            ):
                raise ValueError(
                    "initial_state must be None or (x_c, x_c_dot, x_f, x_f_dot) [m, m/s, m, m/s], "
                    f"got {self.initial_state!r}"
                )
            names = ("x_c", "x_c_dot", "x_f", "x_f_dot")
            values = zip(names, self.initial_state, strict=True)
            state = tuple(require_finite(f"initial_state.{n}", v) for n, v in values)
            object.__setattr__(self, "initial_state", state)
        elif self.gait is None:
            raise ValueError("a scenario without a gait needs an initial_state")
        if self.constant_ankle is not None:
            object.__setattr__(self, "constant_ankle", require_finite("constant_ankle", self.constant_ankle))
            if self.gait is not None:
                raise ValueError("constant_ankle (open loop) needs gait=None: the gait's steps need the controller")

    def start(self) -> tuple[float, float, float, float]:
        """The initial (x_c, x_c_dot, x_f, x_f_dot) [m, m/s, m, m/s]."""
        if self.initial_state is not None:
            return self.initial_state
        delta, delta_dot = self.gait.heel_strike_state(self.params)
        return 0.0, delta_dot, -delta, 0.0


# The nominal gait (0.6 m steps at 1 m/s) has footholds at x = 0.3 + 0.6 n and lands with
# (delta, delta_dot) = (-0.30, 1.28). On a patch of friction mu the heel strike slips when
# 0.30 > r1 mu z_c (mu < 0.279), and in forward slip that state is fall-prone for mu <= 0.137,
# recoverable for 0.137 < mu <= 0.191 and stable above (analysis.classify).
_PATCH = (1.3, 1.8)  # the third foothold, x = 1.5, lands on it; the fourth is past it [m]


def _slippery(mu: float) -> Terrain:
    return Terrain(mu=0.8, patches=((_PATCH[0], _PATCH[1], mu),))


SCENARIOS: dict[str, ScenarioConfig] = {
    c.name: c
    for c in (
        ScenarioConfig(
            name="paper-example",
            description="walk, heel strike on a mu = 0.10 patch, slip into R_sl^f, u_max, recovery step "
            "into R_sl^s, keep walking (the paper's Fig. 6)",
            terrain=_slippery(0.10),
        ),
        ScenarioConfig(
            name="no-recovery-step",
            description="the paper-example slip with recovery steps disabled: u_max alone cannot save it, it falls",
            terrain=_slippery(0.10),
            policy=RecoveryPolicy(steps_enabled=False),
            duration=3.0,
        ),
        ScenarioConfig(
            name="ankle-only",
            description="heel strike on a mu = 0.16 patch lands in R_sl^r: bang-bang ankle torque recovers, no step",
            terrain=_slippery(0.16),
        ),
        ScenarioConfig(
            name="stable-slip",
            description="heel strike on a mu = 0.23 patch lands in R_sl^s: the foot slides, no action is needed",
            terrain=_slippery(0.23),
        ),
        ScenarioConfig(
            name="walking",
            description="periodic LIPM walking on mu = 0.8 ground: 0.6 m steps at 1 m/s, no slip",
            terrain=Terrain(mu=0.8),
            duration=12.5,
        ),
    )
}


# The three diagram configurations of diagrams/ (closed loop, open loop, standing), as scenarios.
DIAGRAM_CONFIGURATIONS: dict[str, ScenarioConfig] = {
    "closed-loop-walking": SCENARIOS["paper-example"],
    "open-loop-ankle": ScenarioConfig(
        name="open-loop-ankle",
        description="the plant alone under a constant CoP offset u_r = 0.03 m: a heel-strike slip on mu = 0.15 "
        "that ends, then a push-off slip",
        gait=None,
        constant_ankle=0.03,
        terrain=Terrain(mu=0.15),
        initial_state=(0.0, 0.6, 0.2, 0.0),
        duration=1.0,
    ),
    "standing-slip": ScenarioConfig(
        name="standing-slip",
        description="standing on one foot on mu = 0.1 with the CoM 0.2 m behind it: the foot slips, the "
        "controller steps and balances with the ankle, no gait",
        gait=None,
        terrain=Terrain(mu=0.1),
        initial_state=(0.0, 0.5, 0.2, 0.0),
        duration=1.0,
    ),
}


def diagram_configuration(name: str) -> str:
    """The one spelling of a diagram configuration's name ("closed-loop-walking", also read as
    "closed_loop_walking"); ValueError for unknown names."""
    if isinstance(name, str) and spelling(name) in DIAGRAM_CONFIGURATIONS:
        return spelling(name)
    raise ValueError(f"configuration must be one of {', '.join(DIAGRAM_CONFIGURATIONS)}, got {name!r}")


def diagram_file_stem(name: str) -> str:
    """The file name (without suffix) of a configuration's script and picture in diagrams/: its name
    as a Python file name, closed_loop_walking.py beside closed_loop_walking.svg."""
    return diagram_configuration(name).replace("-", "_")


def scenario(name: str, /, *, mu=None, patch=None, **overrides) -> ScenarioConfig:
    """The named scenario's configuration with `overrides` (ScenarioConfig fields) applied, then
    `mu` and `patch` (see `with_patch`). ValueError for unknown names and fields; "paper_example"
    reads as "paper-example"."""
    if not isinstance(name, str) or spelling(name) not in SCENARIOS:
        raise ValueError(f"scenario must be one of {', '.join(SCENARIOS)}, got {name!r}")
    return _configured(SCENARIOS[spelling(name)], mu, patch, overrides)


def _configured(config: ScenarioConfig, mu, patch, overrides: dict) -> ScenarioConfig:
    fields = {f.name for f in dataclasses.fields(ScenarioConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(
            f"unknown scenario field(s) {', '.join(unknown)}; fields are {', '.join(sorted(fields))} "
            "(and mu, patch)"
        )
    if overrides:
        config = dataclasses.replace(config, **overrides)
    return with_patch(config, mu=mu, patch=patch)


def with_patch(config: ScenarioConfig, *, mu=None, patch=None) -> ScenarioConfig:
    """`config` with its slippery patch changed: `mu` [-] (finite, >= 0) is the patch's friction
    coefficient, `patch` = (x_start, x_end) [m] its extent in absolute ground x (the CoM starts at
    x = 0; paper-example's patch is (1.3, 1.8), under its third foothold x = 1.5). The ground off the
    patch keeps its friction. A scenario has at most one patch; one without a patch (walking) gets
    one when both `patch` and `mu` are given. ValueError naming `mu` or `patch` otherwise."""
    if mu is None and patch is None:
        return config
    if mu is not None:
        mu = require_nonnegative("mu (the patch's friction coefficient)", mu)
    if patch is not None:
        if isinstance(patch, str) or not hasattr(patch, "__len__") or len(patch) != 2:
            raise ValueError(f"patch must be (x_start, x_end) [m], got {patch!r}")
        x_start, x_end = (require_finite(f"patch.{n}", v) for n, v in zip(("x_start", "x_end"), patch, strict=True))
        if not x_end > x_start:
            raise ValueError(f"patch.x_end must be > patch.x_start = {x_start} [m], got {x_end}")
    patches = config.terrain.patches
    if len(patches) > 1:
        raise ValueError(
            f"mu and patch change a scenario's one patch; {config.name} has {len(patches)}: replace its terrain instead"
        )
    if not patches:
        if mu is None or patch is None:
            missing = "mu (its friction)" if mu is None else "patch (where it lies)"
            raise ValueError(
                f"scenario {config.name} has no friction patch (ground mu = {config.terrain.mu}): a patch needs both "
                f"patch=(x_start, x_end) and mu; {missing} is missing"
            )
        old = (x_start, x_end, mu)
    else:
        old = patches[0]
    x_start, x_end = old[:2] if patch is None else (x_start, x_end)
    terrain = Terrain(mu=config.terrain.mu, patches=((x_start, x_end, old[2] if mu is None else mu),))
    return dataclasses.replace(config, terrain=terrain)


def build_for(config: ScenarioConfig, *, meshcat=None, log_classifier: bool = False):
    """diagram.build_diagram for a scenario configuration: (diagram, WalkerHandles)."""
    from drake_slip.diagram import build_diagram

    if not isinstance(config, ScenarioConfig):
        raise ValueError(f"config must be a ScenarioConfig, got {type(config).__name__}")
    open_loop = config.constant_ankle is not None
    return build_diagram(
        params=config.params,
        terrain=config.terrain,
        step_model=config.step_model,
        control_period=config.control_period,
        policy=None if open_loop else config.policy,
        gait=None if open_loop else config.gait,
        constant_ankle=config.constant_ankle,
        log_classifier=log_classifier,
        meshcat=meshcat,
        max_reach=config.max_reach,
    )


def run_scenario(
    name_or_config: str | ScenarioConfig,
    *,
    meshcat=None,
    realtime_rate: float = 0.0,
    mu=None,
    patch=None,
    **overrides,
) -> SimulationResult:
    """Simulate a scenario with the Drake diagram and return its result. `overrides` replace
    ScenarioConfig fields; `mu` and `patch` change its slippery patch (`with_patch`):
    run_scenario("paper-example", mu=0.16) is the paper-example walk on a mu = 0.16 patch."""
    from drake_slip.diagram import make_simulator

    realtime_rate = require_nonnegative("realtime_rate", realtime_rate)
    if isinstance(name_or_config, ScenarioConfig):
        config = _configured(name_or_config, mu, patch, overrides)
    else:
        config = scenario(name_or_config, mu=mu, patch=patch, **overrides)
    diagram, handles = build_for(config, meshcat=meshcat)
    simulator = make_simulator(diagram, handles, accuracy=config.accuracy, max_event_rate=config.max_event_rate)
    context = simulator.get_mutable_context()
    plant_context = handles.plant.GetMyContextFromRoot(context)
    x_c, x_c_dot, x_f, x_f_dot = config.start()
    handles.plant.set_state(plant_context, x_c=x_c, x_c_dot=x_c_dot, x_f=x_f, x_f_dot=x_f_dot)
    if realtime_rate > 0:
        simulator.set_target_realtime_rate(realtime_rate)
    if handles.visualizer is not None:
        handles.visualizer.start_recording()
    simulator.Initialize()
    status = simulator.AdvanceTo(config.duration)
    if status.message().startswith((CHATTERING, DIVERGED)):
        raise SimulationError(f"scenario {config.name}: {status.message()}")
    # The pending control sample at the final time belongs to the next interval; not run.
    if handles.visualizer is not None:
        handles.visualizer.finish_recording(context)
    # An early end is the plant's: a fall (its FALL record) or forward progress past the reach.
    ended = status.reason() == status.ReturnReason.kReachedTerminationCondition
    return build_result(config, handles, context, message=status.message() if ended else "")


def describe() -> list[tuple[str, str]]:
    """(name, description) of every scenario."""
    return [(c.name, c.description) for c in SCENARIOS.values()]


__all__ = [
    "DIAGRAM_CONFIGURATIONS",
    "SCENARIOS",
    "ScenarioConfig",
    "SimulationResult",
    "describe",
    "diagram_configuration",
    "diagram_file_stem",
    "run_scenario",
    "scenario",
    "with_patch",
]
