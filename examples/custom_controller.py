"""Drive the walker with your own controller: a capture-point stepper built on add_walker.

drake_slip.diagram.add_walker(builder, controller=False) adds the walker (plant, region
classifier, loggers and, with a gait, the heel strikes of walking) to your DiagramBuilder and leaves
the plant's ankle_cop_offset [m] and step_command [now, landing_delta [m]] inputs free. Here a
LeafSystem of a dozen lines drives them: whenever the capture point falls behind the stance foot's
effective pivot (analysis.divergent_margin < 0: the walker is falling back), it steps onto the
capture point of the contact the new foot will land in, --margin short of it so that the body keeps
moving forward over the foot. The walk is paper-example's: a heel strike on a slippery patch (--mu)
slides the foot forward out from under the body. Without a controller the walker falls; with the
capture-point stepper it takes one step and walks on. Feet land at rest (step model at-rest).

Writes into --out: capture_point.json and uncontrolled.json (the two runs, drake-slip's result
JSON) and the capture-point run's time_histories.png and phase_plane.png.

Run: python examples/custom_controller.py [--duration S] [--mu MU] [--out DIR] [--force]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_slip import analysis, plots
from drake_slip.diagram import add_walker, make_simulator
from drake_slip.labels import Mode
from drake_slip.outputs import check_writable, write_files
from drake_slip.params import Terrain
from drake_slip.result import build_result
from drake_slip.scenarios import scenario
from drake_slip.scripts import run_summary

OUTPUTS = ("capture_point.json", "uncontrolled.json", *plots.RUN_FIGURES)


class CapturePointStepper(LeafSystem):
    """Steps onto the capture point when the walker falls back behind its stance foot.

    Inputs: the plant's ``state`` [x_c, x_c_dot, x_f, x_f_dot] and ``contact_mode``. Outputs:
    ``ankle_cop_offset`` [m] (always 0: no ankle torque) and ``step_command`` [now, landing_delta]
    for the plant, which reads it at its control samples. The time of the last step is discrete
    state, updated by a periodic *unrestricted* update at the plant's control period: all
    unrestricted updates of one instant see the same pre-update Context, so the memory sees the
    same command the plant acted on (a discrete update would run after the plant's step and see
    the new foot).
    """

    def __init__(self, params, terrain: Terrain, *, margin: float, min_interval: float, period: float = 1e-3):
        super().__init__()
        self.params, self.terrain, self.margin, self.min_interval = params, terrain, margin, min_interval
        self._mus = sorted({terrain.mu, *(mu for _, _, mu in terrain.patches)})
        self._state = self.DeclareVectorInputPort("state", 4)
        self._mode = self.DeclareVectorInputPort("contact_mode", 1)
        self._last_step = self.DeclareDiscreteState([-math.inf])  # [s]
        self.DeclareVectorOutputPort("ankle_cop_offset", 1, lambda context, out: out.SetAtIndex(0, 0.0))
        self.DeclareVectorOutputPort("step_command", 2, lambda context, out: out.SetFromVector(self.command(context)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._remember)

    def command(self, context) -> list[float]:
        """[1, landing_delta] to step now, else [0, 0]."""
        x_c, x_c_dot, x_f, x_f_dot = self._state.Eval(context)
        mode = Mode(int(self._mode.Eval(context)[0]))
        falling_back = (
            analysis.divergent_margin(x_c - x_f, x_c_dot - x_f_dot, self.params, mode, self.terrain.mu_at(x_f)) < 0
        )
        rested = context.get_time() - context.get_discrete_state(self._last_step).GetAtIndex(0) >= self.min_interval
        return [1.0, self.landing(x_c, x_c_dot)] if falling_back and rested else [0.0, 0.0]

    def landing(self, x_c: float, x_c_dot: float) -> float:
        """delta+ [m] that puts the new foot (at rest, so delta_dot+ = x_c_dot) --margin short of the
        capture point of the contact it lands in: sticking if it can, else sliding forward, on the
        ground under it. The capture point is where the divergent margin is 0:
        delta + delta_dot / omega + k = 0 (omega and the pivot offset k of that contact)."""
        p = self.params
        for mode in (Mode.STICK, Mode.SLIP_FORWARD):
            for mu in self._mus:
                landing = self.margin - (x_c_dot / analysis.omega(p, mode) + analysis.pivot_offset(p, mode, mu))
                if self.terrain.mu_at(x_c - landing) == mu and analysis.mode_at_rest(landing, 0.0, p, mu) is mode:
                    return landing
        return landing  # no consistent landing: the last candidate

    def _remember(self, context, state):
        if self.command(context)[0] > 0.5:
            state.get_mutable_discrete_state(self._last_step).SetAtIndex(0, context.get_time())


def run(config, *, controlled: bool, margin: float = 0.03, min_interval: float = 0.15):
    """One walk of `config` (a ScenarioConfig) with the capture-point stepper, or with no controller
    at all (no ankle torque, no recovery steps): its SimulationResult."""
    builder = DiagramBuilder()
    handles = add_walker(
        builder, params=config.params, terrain=config.terrain, step_model=config.step_model,
        control_period=config.control_period, gait=config.gait, controller=False, max_reach=config.max_reach,
    )  # fmt: skip
    if controlled:
        stepper = builder.AddNamedSystem(
            "capture_point",
            CapturePointStepper(
                config.params, config.terrain, margin=margin, min_interval=min_interval, period=config.control_period
            ),
        )
        for name in ("state", "contact_mode"):
            builder.Connect(handles.plant.GetOutputPort(name), stepper.GetInputPort(name))
        for name in ("ankle_cop_offset", "step_command"):
            builder.Connect(stepper.GetOutputPort(name), handles.plant.GetInputPort(name))
    diagram = builder.Build()
    simulator = make_simulator(diagram, handles, accuracy=config.accuracy)
    plant_context = handles.plant.GetMyContextFromRoot(simulator.get_mutable_context())
    x_c, x_c_dot, x_f, x_f_dot = config.start()
    handles.plant.set_state(plant_context, x_c=x_c, x_c_dot=x_c_dot, x_f=x_f, x_f_dot=x_f_dot)
    simulator.Initialize()
    status = simulator.AdvanceTo(config.duration)
    ended = status.reason() == status.ReturnReason.kReachedTerminationCondition  # a fall or forward progress
    return build_result(config, handles, simulator.get_context(), message=status.message() if ended else "")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=6.0, help="simulated time [s] (default 6; 2.5 is enough)")
    parser.add_argument("--mu", type=float, default=0.1, help="friction coefficient of the patch [-] (default 0.1)")
    parser.add_argument(
        "--margin", type=float, default=0.03, help="step this short of the capture point [m] (default 0.03)"
    )
    parser.add_argument(
        "--min-interval", type=float, default=0.15, help="shortest time between two steps [s] (default 0.15)"
    )
    parser.add_argument("--out", default="drake_slip_out/custom_controller", help="output folder (default %(default)s)")
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    args = parser.parse_args(argv)
    out = Path(args.out)
    try:
        check_writable([out / name for name in OUTPUTS], force=args.force)
        if not (math.isfinite(args.margin) and args.margin >= 0.0):
            raise ValueError(f"--margin must be finite and >= 0 m, got {args.margin}")
        if not (math.isfinite(args.min_interval) and args.min_interval > 0.0):
            raise ValueError(f"--min-interval must be finite and > 0 s, got {args.min_interval}")
        config = scenario(
            "paper-example", mu=args.mu, step_model="at-rest", duration=args.duration, name="capture-point",
            description="paper-example's walk, driven by examples/custom_controller.py",
        )  # fmt: skip
    except (FileExistsError, ValueError) as e:
        parser.error(str(e))
    results = {
        "capture_point": run(config, controlled=True, margin=args.margin, min_interval=args.min_interval),
        "uncontrolled": run(dataclasses.replace(config, name="uncontrolled"), controlled=False),
    }
    files = {out / f"{name}.json": result.to_json().encode("utf-8") for name, result in results.items()}
    files.update({out / name: png for name, png in plots.run_figures(results["capture_point"]).items()})
    for result in results.values():
        print(run_summary(result))
    print("wrote " + ", ".join(map(str, write_files(files))))  # all rendered first, then written together
    return 0


if __name__ == "__main__":
    sys.exit(main())
