"""``rnc stability``: where the law is stable; the linear prediction against the simulations."""

from __future__ import annotations

import argparse
import sys
from typing import Any, ClassVar

from ..control import CONTROLLERS
from ._exit import TABLE

#: rnc.studies.stability's axes: (name, default range, spacing, seen by the linear model), for the
#: help without importing the library (a test keeps them equal to rnc.studies.stability.AXES).
AXIS_DEFAULTS = (
    ("dt", "1e-4:1e-2:9", "log", True),
    ("u_dot_time_constant", "1e-4:1:9", "log", True),
    ("beta", "0:2:9", "lin", True),
    ("gain_scale", "0.01:100:9", "log", True),
    ("bandwidth", "2:200:9", "log", True),
    ("inertia_scale", "0.01:100:9", "log", True),
    ("noise", "0:10:6", "lin", False),
    ("hidden", "1:8:8", "lin", False),
    ("damping", "1e-6:0.1:6", "log", False),
    ("delay", "0:4:5", "lin", True),
    ("velocity_time_constant", "1e-4:0.1:7", "log", True),
    ("encoder_counts", "256:1048576:7", "log", True),
)
#: rnc.studies.stability.DEFAULT_DURATION [s] (that module loads Pinocchio; a test keeps
#: the two equal).
DEFAULT_DURATION = 5.0
AXIS_HELP = {
    "dt": "control period [s]",
    "u_dot_time_constant": "U_dot low-pass time constant tau [s]",
    "beta": "factor beta on U_dot (u_dot_weight)",
    "gain_scale": "factor k on Lambda1, Lambda2 and Gamma (psi kept)",
    "bandwidth": "bandwidth p of the designed gains [rad/s] (--gains auto or model)",
    "inertia_scale": "factor on every link's mass and inertia in the plant (design kept)",
    "noise": "torque noise amplitude A_WN [N m]",
    "hidden": "hidden neurons m",
    "damping": "pseudo-inverse damping",
    "delay": "actuation delay [periods] (the extended model)",
    "velocity_time_constant": "the sensors' velocity: the backward difference of the "
    "positions low-passed over this [s] (0: the plain difference; the extended model)",
    "encoder_counts": "encoder counts per turn of every joint (the extended model: its "
    "velocity estimate; the count itself is not linear)",
}


DESCRIPTION = """\
At every point of a grid over two axes: predicted, the spectral radius r of the
linearised sampled loop over the inertias the move visits, stable if r^(t_f/dt) < 0.05,
unstable if > 20, marginal between; measured, the nonlinear closed loop for several
seeds (converged / not converged / diverged, the worst seed). The extended model (the
default) sees the world's actuation and sensor delays, torque lag, viscous friction and
velocity estimate, and predicts the network's period-2 bursts from its weights along one
nominal run, scored against the runs' chatter. Writes stability.json, stability.csv and
stability.png and prints the agreement rates. Axes the linear model does not see (noise,
hidden, damping) are drawn measured only."""


def _axes(text: str) -> tuple[str, str]:
    names = tuple(part.strip() for part in text.split(","))
    known = [a[0] for a in AXIS_DEFAULTS]
    if len(names) != 2:
        raise argparse.ArgumentTypeError(f"expected two axes NAME,NAME, got {text!r}")
    for name in names:
        if name not in known:
            raise argparse.ArgumentTypeError(f"unknown axis {name!r}; valid axes: "
                                             + ", ".join(known))
    return names[0], names[1]


def _add_axis_options(parser: argparse.ArgumentParser) -> None:
    """--axes and one --NAME-range per axis."""
    parser.add_argument("--axes", type=_axes, default="dt,u_dot_time_constant",
                        metavar="NAME,NAME", help="the map's x and y axes, of: "
                        + ", ".join(a[0] for a in AXIS_DEFAULTS))
    ranges = parser.add_argument_group(
        "axis ranges", "LO:HI:N, N points from LO to HI, log or linear as each axis's "
        "default says; LO:HI:N:log or LO:HI:N:lin chooses")
    for name, default, spacing, seen in AXIS_DEFAULTS:
        note = "" if seen else "; not in the linear model"
        ranges.add_argument(f"--{name.replace('_', '-')}-range", metavar="LO:HI:N",
                            help=f"{AXIS_HELP[name]}{note} (default: {default}, {spacing})")


def add_parser(commands: Any) -> None:
    """Register the subcommand."""
    from ._conditions import add_condition_options
    from ._options import (
        _effort_limits,
        add_executor_options,
        add_neural_options,
        add_out_option,
        add_robot_options,
        add_yes_option,
    )

    parser = commands.add_parser(
        "stability", help="a map of where the law is stable: the linear prediction against "
        "the simulated closed loop, over two axes", epilog=TABLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=DESCRIPTION)
    add_robot_options(parser)
    _add_axis_options(parser)
    parser.add_argument("--gains", choices=["paper", "auto", "model"],
                        help="the law's gain design: paper (15/50/2), auto (identified "
                        "inertia), model (default: paper on table1, where auto's beta = 0 "
                        "leaves the default map nothing to show; auto on any other arm)")
    parser.add_argument("--dt", type=float,
                        help="control period where dt is not an axis [s] (default: 0.001)")
    parser.add_argument("--noise", type=float,
                        help="torque noise amplitude A_WN where noise is not an axis [N m], "
                             "one for every joint (default: 0)")
    parser.add_argument("--duration", type=float, default=DEFAULT_DURATION,
                        help="t_f of every run [s]; the prediction's growth is over it")
    parser.add_argument("--seeds", type=int, default=3, help="runs per point")
    parser.add_argument("--reference", choices=["quintic", "step"], default="quintic",
                        help="quintic: the move of rnc run, timed from the limits; step: "
                        "the paper's")
    parser.add_argument("--effort-limits", type=_effort_limits, default="none",
                        metavar="urdf|none|SCALE",
                        help="the actuators saturate at the URDF's effort limits (urdf), at "
                        "SCALE times them, or never (default: none, as the linear model)")
    parser.add_argument("--tolerance", type=float, default=1e-2,
                        help="converged: the error stays below this over the last second "
                        "[rad]")
    parser.add_argument("--model", choices=["extended", "design"], default="extended",
                        help="the prediction's linear model: extended (the world's delays, "
                        "friction and sensors; the network's bursts) or design (the gain "
                        "design's: ideal world, no network term)")
    parser.add_argument("--controller", default="nc", choices=sorted(CONTROLLERS),
                        help="the controller mapped; the linear prediction is the paper's "
                        "law's, so other controllers' maps are measured only")
    parser.add_argument("--batch-size", type=int, default=256,
                        help="most runs in one batched simulation")
    add_out_option(parser, "stability")
    add_executor_options(parser)
    parser.add_argument("--no-figures", action="store_true", help="skip stability.png")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_yes_option(parser)
    add_neural_options(parser, designed=True)
    add_condition_options(parser, "urdf")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Predict, simulate, write, print the agreement."""
    from ..studies import stability
    from ._conditions import conditions_from_args
    from ._options import (
        neural_overrides,
        robot_from_args,
        scheduler_timeout,
        wall_time_budget,
    )
    from ._outputs import check_out_dir

    def axis(name: str) -> stability.AxisRange:
        text = getattr(args, f"{name}_range")
        return (stability.AxisRange.parse(name, text) if text
                else stability.AxisRange.default(name))

    _refuse_ignored(args)
    axes = (axis(args.axes[0]), axis(args.axes[1]))
    study = stability.StabilityStudy(
        axes=axes, gains=args.gains, neural_overrides=neural_overrides(args),
        dt=stability.StabilityStudy.dt if args.dt is None else args.dt,
        noise=stability.StabilityStudy.noise if args.noise is None else args.noise,
        duration=args.duration, seeds=args.seeds, reference=args.reference,
        effort_limit_scale=args.effort_limits, tolerance=args.tolerance,
        batch_size=args.batch_size, controller=args.controller,
        conditions=conditions_from_args(args), model=args.model)
    timeout = scheduler_timeout(args)
    robot = robot_from_args(args)
    check_out_dir(args.out)
    with _ProgressBar(args.quiet) as progress:
        result = stability.run_stability(robot, study, workers=args.workers,
                                         scheduler=args.scheduler,
                                         scheduler_timeout=timeout,
                                         progress=progress,
                                         max_wall_time=wall_time_budget(args))
    if result.interrupted is not None:  # what finished is written, and said in one line
        from .._signals import exit_status, signal_name

        written = result.save(args.out, figure=False)
        status = exit_status(result.interrupted)
        print(f"error: interrupted by {signal_name(status - 128)}: "
              f"{result.measured_points()} of {len(stability.grid(result.study))} points "
              f"measured, written to {args.out}/" + ", ".join(written), file=sys.stderr)
        return status
    written = result.save(args.out, figure=not args.no_figures)
    print("\n".join(result.lines()))
    print(f"wrote {args.out}/" + ", ".join(written))
    return 0


#: The options each axis sets at every point of the map, which it would then ignore.
AXIS_SETS = {"dt": ("dt",), "noise": ("noise",),
             "u_dot_time_constant": ("u_dot_time_constant",), "beta": ("u_dot_weight",),
             "hidden": ("hidden",), "damping": ("damping",),
             "bandwidth": ("lambda1", "lambda2", "psi", "phi_gain"), "delay": ("delay",),
             "velocity_time_constant": ("velocity",), "encoder_counts": ("encoder_counts",)}


def _refuse_ignored(args: argparse.Namespace) -> None:
    """Refuse an option the map would ignore: one an axis sets, a range of no axis.

    Raises:
        ConfigError: naming the option and the axis.
    """
    from ..exceptions import ConfigError

    for name in args.axes:
        for dest in AXIS_SETS.get(name, ()):
            if getattr(args, dest, None) is not None:
                raise ConfigError(f"--{dest.replace('_', '-')} is set at every point by the "
                                  f"{name} axis (--axes {','.join(args.axes)}): drop it or "
                                  f"give --{name.replace('_', '-')}-range")
    for name, *_ in AXIS_DEFAULTS:
        if getattr(args, f"{name}_range") is not None and name not in args.axes:
            raise ConfigError(f"--{name.replace('_', '-')}-range is for a map along {name}, "
                              f"not one of --axes {','.join(args.axes)}: drop it or add it")


class _ProgressBar:
    """One tqdm bar per stage (prediction: points; simulation: runs), made on its first report."""

    UNITS: ClassVar[dict[str, str]] = {"prediction": "point", "simulation": "run"}

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.stage: str | None = None
        self.bar: Any = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.quiet:
            return
        if stage != self.stage:
            self.close()
            from tqdm import tqdm

            self.stage = stage
            self.bar = tqdm(total=total, desc=stage, unit=self.UNITS.get(stage, "it"))
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self) -> _ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
