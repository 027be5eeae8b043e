"""Command line: ``rnc paper`` reproduces the paper's section V."""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from collections.abc import Sequence
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any, NoReturn

from .exceptions import RncError

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 1


def _floats(text: str) -> float | tuple[float, ...]:
    """A number, or comma-separated numbers (one per joint)."""
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or comma-separated numbers, "
                                         f"got {text!r}") from None
    return values[0] if len(values) == 1 else values


def _add_neural_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group(
        "neural controller", "constants of the control law (defaults: NeuralConfig)")
    group.add_argument("--lambda1", type=_floats, help="velocity gain Lambda1 [N m s/rad], "
                       "one value or one per joint (paper: 15)")
    group.add_argument("--lambda2", type=_floats, help="position gain Lambda2 [N m/rad] "
                       "(paper: 50)")
    group.add_argument("--psi", type=float, help="learning-law gain psi [1/s] (paper: 2)")
    group.add_argument("--phi-gain", type=_floats, help="weight Gamma of phi in the law "
                       "(paper: 1)")
    group.add_argument("--hidden", type=int, help="hidden neurons m (paper: 1)")
    group.add_argument("--weight-scale", type=float, help="std of the initial weights")
    group.add_argument("--damping", type=float, help="pseudo-inverse damping (0: eq. 19)")
    group.add_argument("--u-dot-time-constant", type=float,
                       help="low-pass time constant of the U_dot estimate [s] (0: literal "
                            "backward difference)")
    group.add_argument("--x-dot-time-constant", type=float,
                       help="low-pass time constant of the X_dot estimate [s]")
    group.add_argument("--u-dot-weight", type=float, help="factor beta on U_dot (paper: 1)")
    group.add_argument("--literal", action="store_true",
                       help="the paper's law discretised literally: backward differences and "
                            "no damping (diverges at 1 kHz; see README)")


def _neural_config(args: argparse.Namespace) -> Any:
    from .controllers.neural import NeuralConfig

    overrides = {
        f.name: getattr(args, f.name) for f in fields(NeuralConfig)
        if getattr(args, f.name, None) is not None
    }
    return NeuralConfig.literal(**overrides) if args.literal else NeuralConfig(**overrides)


class _Parser(argparse.ArgumentParser):
    """Usage errors as one ``error:`` line (exit status 2), like every other user error."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USER_ERROR, f"error: {message} (see '{self.prog} --help')\n")


def get_argument_parser() -> argparse.ArgumentParser:
    """The parser of the ``rnc`` command."""
    parser = _Parser(prog="rnc", description="Robust neural control for robot arms.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    paper = commands.add_parser(
        "paper", help="reproduce the paper's three simulation cases (section V)",
        description="Run the neural controller on the Table 1 arm through the paper's three "
                    "cases and compare with the paper's reported figures.")
    paper.add_argument("--out", type=Path, default=Path("paper_out"),
                       help="output folder (default: %(default)s)")
    paper.add_argument("--scenarios", nargs="+", metavar="NAME",
                       help="cases to run (default: all three)")
    paper.add_argument("--seed", type=int, default=0, help="run seed (default: %(default)s)")
    paper.add_argument("--duration", type=float, default=10.0,
                       help="simulated time t_f [s] (default: %(default)s)")
    paper.add_argument("--dt", type=float, default=1e-3,
                       help="control period [s] (default: %(default)s)")
    paper.add_argument("--substeps", type=int, default=1,
                       help="physics sub-steps per control period (default: %(default)s)")
    paper.add_argument("--integrator", choices=["semi_implicit_euler", "rk4"],
                       default="semi_implicit_euler", help="plant integrator")
    paper.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    paper.add_argument("--html-dir", type=Path,
                       help="also write one HTML replay per case into this folder")
    paper.add_argument("--fps", type=float, default=30.0, help="replay frame rate")
    paper.add_argument("--quiet", action="store_true", help="no progress bars")
    _add_neural_options(paper)
    paper.set_defaults(handler=run_paper)

    robots = commands.add_parser("robots", help="list the arms that load by name")
    robots.set_defaults(handler=run_robots)

    run = commands.add_parser("run", help="one run of one controller on one arm")
    _add_run_options(run)
    run.add_argument("--controller", choices=["nc", "pd", "pdg", "ctc"], default="nc",
                     help="nc: the paper's (model-blind); pd; pdg: PD + gravity from the model; "
                          "ctc: computed torque from the model (default: %(default)s)")
    run.add_argument("--html", type=Path, help="also write an HTML replay here")
    run.add_argument("--fps", type=float, default=30.0, help="replay frame rate")
    run.set_defaults(handler=run_run)

    replay = commands.add_parser("replay", help="export a saved run as an HTML replay")
    replay.add_argument("npz", type=Path, help="a run.npz or <case>.npz written by rnc")
    replay.add_argument("--html", type=Path, required=True, help="the HTML file to write")
    replay.add_argument("--fps", type=float, default=30.0, help="frame rate")
    replay.set_defaults(handler=run_replay)

    sweep = commands.add_parser(
        "sweep", help="a Monte Carlo study over seeds, noise, payload, gains, dt, m, controller")
    sweep.add_argument("config", nargs="?", type=Path, help="a TOML file ([sweep] table)")
    sweep.add_argument("--robot", help="arm name (default: table1)")
    sweep.add_argument("--seeds", type=int, help="runs per setting")
    sweep.add_argument("--duration", type=float, help="t_f of each run [s]")
    for name, kind, text in (("noise", float, "noise amplitudes [N m]"),
                             ("payload", float, "payload masses from t_f/10 [kg], 0: none"),
                             ("gains", str, "auto, model, paper"),
                             ("dt", float, "control periods [s]"),
                             ("hidden", int, "hidden sizes (0: the design's)"),
                             ("controller", str, "nc, pd, pdg, ctc")):
        sweep.add_argument(f"--{name}", type=kind, nargs="+", help=f"grid of {text}")
    sweep.add_argument("--random-draws", type=int, help="extra random settings")
    sweep.add_argument("--batch-size", type=int, help="members per batch")
    sweep.add_argument("--out", type=Path, required=True, help="output folder (resumed if "
                       "it holds a runs.csv)")
    sweep.add_argument("--workers", type=int, default=1, help="local worker processes")
    sweep.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
    sweep.add_argument("--no-figures", action="store_true")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(handler=run_sweep)

    bench = commands.add_parser("bench", help="measure speed against the Pinocchio floor")
    bench.add_argument("--robots", nargs="+", default=["table1", "ur5", "panda"],
                       metavar="NAME", help="arms to measure (default: table1 ur5 panda)")
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument("--threads", type=int, default=2, help="threads of the batch engine")
    bench.set_defaults(handler=run_bench)

    compare = commands.add_parser(
        "compare", help="every controller on the same arm, reference and disturbances")
    _add_run_options(compare)
    compare.set_defaults(handler=run_compare)
    return parser


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--urdf", type=Path, help="a URDF file")
    source.add_argument("--robot", help="an arm by name (see: rnc robots)")
    parser.add_argument("--package-dir", type=Path, action="append", default=[],
                        help="folder for package:// mesh paths (repeatable)")
    parser.add_argument("--lock-joints", type=_locks, metavar="NAME[=VALUE],...",
                        help="joints held fixed (default value 0)")
    parser.add_argument("--q0", type=_float_list, help="initial positions [rad], "
                        "comma-separated, driven joints in model order (default: neutral); "
                        "write --q0=-1,2 when the first value is negative")
    parser.add_argument("--qref", type=_float_list, help="target positions [rad] (default: "
                        "q0 + 0.5 rad alternating, inside the limits)")
    parser.add_argument("--reference", choices=["step", "quintic", "sine"], default="step")
    parser.add_argument("--move-time", type=float, default=2.0, help="quintic move [s]")
    parser.add_argument("--frequency", type=float, default=0.2, help="sine frequency [Hz]")
    parser.add_argument("--duration", type=float, default=10.0, help="t_f [s]")
    parser.add_argument("--dt", type=float, default=1e-3, help="control period [s]")
    parser.add_argument("--noise", type=_floats, default=0.0,
                        help="torque noise amplitude A_WN [N m], one or one per joint")
    parser.add_argument("--load", type=_load, action="append", default=[],
                        metavar="LINK:MASS:TIME", help="link mass change (repeatable)")
    parser.add_argument("--gains", choices=["auto", "model", "paper"], default="auto",
                        help="auto: from an identified inertia (model-free); model: from "
                             "Pinocchio's mass matrix; paper: 15/50/2 (default: %(default)s)")
    parser.add_argument("--mass-scale", type=float, default=1.0,
                        help="factor on the masses of the model-based baselines' model")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--checkpoint-every", type=float, default=5.0, metavar="S",
                        help="write partial results every S seconds of wall time")


def _float_list(text: str) -> tuple[float, ...]:
    value = _floats(text)
    return value if isinstance(value, tuple) else (value,)


def _locks(text: str) -> dict[str, float]:
    locks = {}
    for item in filter(None, text.split(",")):
        name, _, value = item.partition("=")
        try:
            locks[name.strip()] = float(value) if value else 0.0
        except ValueError:
            raise argparse.ArgumentTypeError(f"bad lock {item!r}: expected NAME[=VALUE]") from None
    return locks


def _load(text: str) -> Any:
    from .disturbances import LoadChange

    parts = text.rsplit(":", 2)
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"bad load {text!r}: expected LINK:MASS:TIME")
    try:
        return LoadChange(parts[0], float(parts[1]), float(parts[2]))
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"bad load {text!r}: {error}") from None


def _robot_from_args(args: argparse.Namespace) -> Any:
    from .catalog import load_robot
    from .robot import Robot

    if args.robot:
        return load_robot(args.robot, args.lock_joints)
    return Robot.from_urdf(args.urdf, package_dirs=args.package_dir,
                           lock_joints=args.lock_joints)


def _spec_from_args(args: argparse.Namespace, controller: str) -> Any:
    from .runs import RunSpec

    return RunSpec(
        controller=controller, q0=args.q0, q_ref=args.qref, reference=args.reference,
        duration=args.duration, dt=args.dt, noise=args.noise, loads=tuple(args.load),
        gains=args.gains, seed=args.seed, mass_scale=args.mass_scale,
        move_time=args.move_time, frequency=args.frequency)


def run_robots(args: argparse.Namespace) -> int:
    """``rnc robots``: the arms that load by name."""
    from .catalog import REFUSED, ROBOTS

    for name, entry in ROBOTS.items():
        locks = f"  locked: {', '.join(entry.lock_joints)}" if entry.lock_joints else ""
        print(f"{name:16s} {entry.source:19s} {entry.description}{locks}")
    print("\nrefused: " + "; ".join(f"{name} ({why})" for name, why in REFUSED.items()))
    return 0


def run_run(args: argparse.Namespace) -> int:
    """``rnc run``: one controller, one arm; summary.json, run.npz, run.png."""
    from ._signals import exit_status, sigterm_as_interrupt
    from .runs import RunResult, execute

    robot = _robot_from_args(args)
    out: Path = args.out

    def save(result: RunResult) -> None:
        from ._io import write_json

        result.rollout.save(out / "run.npz")
        write_json(out / "summary.json", result.summary)

    with sigterm_as_interrupt():
        result = execute(robot, _spec_from_args(args, args.controller),
                         progress=not args.quiet, checkpoint=save,
                         checkpoint_every=args.checkpoint_every)
    save(result)
    rollout = result.rollout
    if rollout.interrupted:
        print(f"error: {rollout.stop_reason}; partial results in {out}", file=sys.stderr)
        return exit_status(rollout.stop_reason)
    if not args.no_figures and len(rollout.t):
        from ._io import write_figure
        from .plots import plot_rollout

        write_figure(out / "run.png", plot_rollout(rollout, f"{robot.name}: {args.controller}"))
    print(_run_line(args.controller, result.summary))
    print(f"wrote {out}/summary.json, run.npz" + ("" if args.no_figures else ", run.png"))
    if args.html:
        _export(rollout, robot, args.html, args.fps, f"{robot.name} {args.controller}")
    return 0


def run_sweep(args: argparse.Namespace) -> int:
    """``rnc sweep``: runs.csv (resumable), summary.json, sweep.png and a table."""
    from . import sweep

    overrides = {name: getattr(args, name) for name in (
        "robot", "seeds", "duration", "noise", "payload", "gains", "dt", "hidden",
        "controller", "random_draws", "batch_size")}
    overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()
                 if v is not None}
    spec = (sweep.SweepSpec.from_toml(args.config, **overrides) if args.config
            else sweep.SweepSpec(**overrides))
    bar = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if args.quiet:
            return
        if bar is None:
            from tqdm import tqdm

            bar = tqdm(total=total, desc="sweep", unit="batch")
        bar.update(done - bar.n)

    try:
        rows = sweep.run_sweep(spec, args.out, workers=args.workers,
                               scheduler=args.scheduler, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    summary = sweep.summarise(rows)
    if not args.no_figures and summary:
        from ._io import write_figure

        write_figure(args.out / "sweep.png", sweep.plot_sweep(summary, rows))
    for item in summary:
        error = item["final_error_rad"]
        setting = ", ".join(f"{k}={item[k]}" for k in sweep.SETTING_KEYS)
        median = f"{error['median']:.2e}" if error else "-"
        print(f"{setting}: {item['runs']} runs, success {item['success_rate']:.0%}, "
              f"median final error {median} rad")
    print(f"wrote {args.out}/runs.csv ({len(rows)} rows), summary.json"
          + ("" if args.no_figures else ", sweep.png"))
    return 0


def run_bench(args: argparse.Namespace) -> int:
    """``rnc bench``: the speed figures of the README's performance section."""
    import json

    from . import bench

    results = bench.run(args.robots, threads=args.threads)
    print(json.dumps(results, indent=2) if args.json else bench.table(results))
    return 0


def run_replay(args: argparse.Namespace) -> int:
    """``rnc replay``: a saved run to an HTML page."""
    from .exceptions import ConfigError
    from .rollout import Rollout

    if not args.npz.is_file():
        raise ConfigError(f"no such run file: {args.npz}")
    _export(Rollout.load(args.npz), None, args.html, args.fps, args.npz.stem)
    return 0


def run_compare(args: argparse.Namespace) -> int:
    """``rnc compare``: every controller on one arm; a table, JSON, CSV and a figure."""
    import csv
    import io

    from ._io import write_atomic, write_figure, write_json
    from .runs import execute

    robot = _robot_from_args(args)
    runs = {}
    for controller in ("nc", "pd", "pdg", "ctc"):
        runs[controller] = execute(robot, _spec_from_args(args, controller),
                                   progress=not args.quiet)
    out: Path = args.out
    rows = [_compare_row(name, result.summary) for name, result in runs.items()]
    write_json(out / "compare.json", {"robot": robot.name, "runs": rows})
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(out / "compare.csv", lambda handle: handle.write(buffer.getvalue().encode()))
    for name, result in runs.items():
        result.rollout.save(out / f"{name}.npz")
    if not args.no_figures:
        from .plots import plot_comparison

        write_figure(out / "compare.png", plot_comparison(
            {name: result.rollout for name, result in runs.items()},
            f"{robot.name}: {args.reference} reference"))
    header = (f"{'controller':10s} {'diverged':8s} {'max final err':>13s} {'settling':>9s} "
              f"{'RMS err':>9s} {'effort':>9s} {'E_U':>9s} {'FF-RNEA':>9s}")
    print(header)
    for row in rows:
        settling = "never" if row["settling_time_s"] is None else f"{row['settling_time_s']:.2f}"
        print(f"{row['controller']:10s} {row['diverged']!s:8s} "
              f"{row['max_final_error_rad']:13.2e} {settling:>9s} {row['rms_error_rad']:9.2e} "
              f"{row['effort_rms_N_m']:9.3g} {row['E_U']:9.2e} "
              f"{row['feedforward_vs_rnea_ref_rms_N_m']:9.3g}")
    print(f"wrote {out}/compare.json, compare.csv"
          + ("" if args.no_figures else ", compare.png"))
    return 0


def _compare_row(name: str, summary: dict[str, Any]) -> dict[str, Any]:
    import math

    from .runs import scalar_metrics

    gap = summary["torque_comparison"]["U_NC_vs_rnea_reference"]["all"]
    return {"controller": name, **scalar_metrics(summary),
            "feedforward_vs_rnea_ref_rms_N_m": math.sqrt(sum(x * x for x in gap))}


def _run_line(controller: str, s: dict[str, Any]) -> str:
    status = "DIVERGED: " + s["stop_reason"] if s["diverged"] else "converged"
    if not s["steps"]:
        return f"{s['robot']} {controller} ({status}): no step completed"
    settling = s["settling_time_s"]
    return (f"{s['robot']} {controller} ({status}): max final error "
            f"{max(s['final_error_rad']):.2e} rad, settling "
            f"{'never' if settling is None else f'{settling:.2f} s'}, E_U {s['E_U']:.2e}, "
            f"gains {s['gains']['source']}")


def run_paper(args: argparse.Namespace) -> int:
    """``rnc paper``: the three cases, a comparison table, summary.json, .npz and figures."""
    import numpy as np

    from ._io import jsonable, write_figure, write_json
    from ._signals import exit_status, sigterm_as_interrupt
    from .robot import Robot
    from .scenarios import PAPER_Q0, PAPER_QREF, SCENARIOS, get_scenario, run_scenario

    names = args.scenarios or list(SCENARIOS)
    scenarios = [get_scenario(name) for name in names]
    neural = _neural_config(args)
    robot = Robot.table1()
    out: Path = args.out
    results: dict[str, Any] = {}
    rollouts: dict[str, Any] = {}
    config = {
        "robot": str(robot.urdf_path.name), "seed": args.seed, "duration_s": args.duration,
        "dt_s": args.dt, "substeps": args.substeps, "integrator": args.integrator,
        "q0_rad": list(PAPER_Q0), "q_ref_rad": list(PAPER_QREF),
        "neural": jsonable(asdict(neural)),
    }
    interrupted = None
    for scenario in scenarios:
        start = time.perf_counter()
        with sigterm_as_interrupt():
            rollout, plant = run_scenario(
                scenario, robot=robot, neural=neural, duration=args.duration, dt=args.dt,
                seed=args.seed, substeps=args.substeps, integrator=args.integrator,
                progress=not args.quiet)
        summary = rollout.summary()
        summary["gravity_torque_at_reference"] = plant.gravity_torque(
            np.asarray(PAPER_QREF)).tolist()
        summary["wall_time_s"] = time.perf_counter() - start
        summary["paper"] = {"E_U": scenario.paper_e_u,
                            "final_U": list(scenario.paper_final_u)}
        results[scenario.name] = summary
        rollouts[scenario.name] = rollout
        rollout.save(out / f"{scenario.name}.npz")
        if rollout.interrupted:
            interrupted = rollout.stop_reason
            break
        if not args.no_figures:
            from .plots import plot_rollout

            write_figure(out / f"{scenario.name}.png",
                         plot_rollout(rollout, f"{scenario.name}: {scenario.description}"))
    write_json(out / "summary.json", {"scenarios": results, "config": config,
                                      "partial": interrupted is not None})
    if interrupted is not None:
        print(f"error: {interrupted}; partial results in {out}", file=sys.stderr)
        return exit_status(interrupted)
    if not args.no_figures:
        from .plots import plot_paper

        write_figure(out / "paper.png", plot_paper(rollouts))
    print(_paper_table(results))
    print(f"\nwrote {out}/summary.json, {len(results)} .npz"
          + ("" if args.no_figures else ", .png and paper.png") + " files")
    if args.html_dir:
        for name, rollout in rollouts.items():
            _export(rollout, robot, args.html_dir / f"{name}.html", args.fps, name)
    return 0


def _export(rollout: Any, robot: Any, path: Path, fps: float, title: str) -> None:
    """Write a replay and say what it cost; after every other output is written."""
    from .replay import export_html

    info = export_html(rollout, path, robot, fps=fps, title=title)
    print(f"wrote {info.path} ({info.size_bytes / 1e6:.1f} MB, {info.frames} frames at "
          f"{info.fps:g} fps, {info.seconds:.1f} s)")


def _paper_table(results: dict[str, Any]) -> str:
    def vec(values: Sequence[float], fmt: str = "{:+.4f}") -> str:
        return "(" + ", ".join(fmt.format(v) for v in values) + ")"

    lines = []
    for name, s in results.items():
        status = "DIVERGED: " + s["stop_reason"] if s["diverged"] else "converged"
        settling = s["settling_time_s"]
        lines += [
            f"{name} ({status}, {s['wall_time_s']:.1f} s)",
            f"  E_U            paper {s['paper']['E_U']:.4e}   rnc {s['E_U']:.4e}",
            f"  final U [N m]  paper {vec(s['paper']['final_U'])}   rnc {vec(s['final_U'])}",
            f"  G(theta_ref)   {vec(s['gravity_torque_at_reference'])} [N m]  "
            f"mean U, last 1 s {vec(s['mean_U_last_second'])}",
            f"  final |error|  {vec(s['final_error_rad'], '{:.2e}')} [rad]  "
            f"settling (2 %) {'never' if settling is None else f'{settling:.3f} s'}",
            f"  Lyapunov V     {s['lyapunov_initial']:.3g} -> {s['lyapunov_final']:.3g}, rose at "
            f"{s['lyapunov_increases']} of {s['steps'] - 1} steps",
        ]
    return "\n".join(lines)




def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``rnc`` command; returns the exit status.

    User errors (bad options, files, names) exit with 2 and one ``error:`` line; internal
    failures exit with 1 and a short report. ``--debug`` shows the traceback.
    """
    parser = get_argument_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except RncError as error:
        if args.debug:
            traceback.print_exc()
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # the CLI boundary: report instead of a bare traceback
        if args.debug:
            traceback.print_exc()
        print(f"internal error: {type(error).__name__}: {error} (rerun with --debug for the "
              "traceback)", file=sys.stderr)
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
