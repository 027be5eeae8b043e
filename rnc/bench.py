"""Benchmarks: the Pinocchio floor, the controller step, the closed loop, the batch engine.

Absolute times depend on the machine; the ratios to the floor measured in the same run are
the figures that count. ``rnc bench`` and ``scripts/bench.py`` print them, with the kernel
that ran the neural law (``numba`` or ``numpy``, :mod:`rnc.controllers.neural.kernel`) and
what its first call cost (compiling, or loading numba's disk cache), which the timed
figures leave out.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .catalog import load_robot
from .robot import Robot

if TYPE_CHECKING:
    from .tuning import GainDesign

ROBOTS = ("table1", "ur5", "panda")
BATCH_SIZES = (1, 100, 1000)


def _best(function: Callable[[], Any], repeat: int = 5) -> float:
    """Best wall time of ``repeat`` calls [s] (the least disturbed by the machine)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def _poses(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    from .runs import default_q0, default_qref

    q0 = default_q0(robot)
    return q0, default_qref(robot, q0)


def bench_robot(robot: Robot, steps: int = 2000, batch_steps: int = 200,
                batch_sizes: Sequence[int] = BATCH_SIZES, threads: int = 2) -> dict[str, Any]:
    """All figures for one arm (``*_us``: microseconds; ``*_ns``: nanoseconds).

    Args:
        robot: the arm.
        steps: steps per timed single-arm measurement.
        batch_steps: steps per batch run.
        batch_sizes: arms per batch, one measurement each.
        threads: worker threads of the batch engine.

    Returns:
        The figures, keyed as printed by :func:`table`; ``kernel`` names the neural law's
        kernel and ``kernel_first_call`` what building it cost in this process (see
        :func:`warm_up`).
    """
    from .tuning import design_gains

    q0, q_ref = _poses(robot)
    dt = 1e-3
    design = design_gains(robot.mass_matrix(q0), dt)
    kernel = warm_up(robot.nv, design.neural)
    figures: dict[str, Any] = {
        **kernel,
        "aba_call_us": _aba_call_us(robot, q0, steps),
        "floor_pdg_loop_us_per_step": _floor_loop_us(robot, q0, q_ref, design, steps, dt),
        "nc_step_us": _controller_step_us(robot, q0, q_ref, design, steps, dt),
        "nc_closed_loop_us_per_step": _closed_loop_us(robot, q0, q_ref, design, steps, dt),
        "hidden": design.neural.hidden,
    }
    batch, setup = _batch_figures(robot, q0, q_ref, design, batch_steps, batch_sizes, dt,
                                  threads)
    figures["batch_ns_per_arm_step"] = batch
    figures["batch_setup_ms"] = setup
    figures["ratios"] = {
        "nc_step_over_aba": figures["nc_step_us"] / figures["aba_call_us"],
        "nc_closed_loop_over_floor": figures["nc_closed_loop_us_per_step"]
        / figures["floor_pdg_loop_us_per_step"],
    }
    return figures


def warm_up(dof: int, neural: Any) -> dict[str, Any]:
    """Build the neural kernels the figures use, so that no timing includes compiling them.

    Args:
        dof: joints.
        neural: the controller's :class:`~rnc.controllers.neural.NeuralConfig`.

    Returns:
        ``kernel``: ``numba`` or ``numpy``; ``kernel_reason``: why numpy, or None;
        ``kernel_first_call``: per compiled variant, the seconds its first call took in
        this process and whether numba's disk cache held it (``hit``) or it was compiled
        (``miss``); empty for numpy.
    """
    from .controllers.neural import NeuralController, NeuralKernel
    from .controllers.neural.kernel import kernel_report

    NeuralController(dof, neural)  # one arm, as timed (no effort limits)
    # The batched engine's (effort limits always: inf where none).
    NeuralKernel.from_configs(dof, [neural], strict=False, effort_limit=np.full((1, dof),
                                                                               np.inf))
    report = kernel_report()
    return {"kernel": report["kernel"], "kernel_reason": report["reason"],
            "kernel_first_call": report["compile"]}


def _aba_call_us(robot: Robot, q0: np.ndarray, steps: int) -> float:
    """Time of one bare ``pin.aba`` call at rest [us]: the floor of any step.

    Args:
        robot: the arm.
        q0: the configuration [rad or m].
        steps: calls timed.
    """
    model = robot.model
    data = model.createData()
    v0, tau0 = np.zeros(robot.nv), np.zeros(robot.nv)

    def aba_calls() -> None:
        for _ in range(steps):
            pin.aba(model, data, q0, v0, tau0)

    return _best(aba_calls) / steps * 1e6


def _floor_loop_us(robot: Robot, q0: np.ndarray, q_ref: np.ndarray, design: GainDesign,
                   steps: int, dt: float) -> float:
    """Time per step of a bare PD + gravity loop in Python [us]: the closed loop's floor.

    Args:
        robot: the arm.
        q0: the start configuration [rad or m].
        q_ref: the target configuration [rad or m].
        design: the gains; only ``kp`` and ``kd`` are used.
        steps: steps timed.
        dt: the step [s].
    """
    model = robot.model
    data = model.createData()
    kp, kd = design.kp, design.kd
    v0 = np.zeros(robot.nv)

    def floor_loop() -> None:
        q, v = q0.copy(), v0.copy()
        for _ in range(steps):
            tau = pin.computeGeneralizedGravity(model, data, q) - kp @ (q - q_ref) - kd @ v
            a = pin.aba(model, data, q, v, tau)
            v = v + dt * a
            q = q + dt * v

    return _best(floor_loop) / steps * 1e6


def _controller_step_us(robot: Robot, q0: np.ndarray, q_ref: np.ndarray,
                        design: GainDesign, steps: int, dt: float) -> float:
    """Time of one neural controller step, without the plant [us].

    Args:
        robot: the arm.
        q0: the measured configuration, held fixed [rad or m].
        q_ref: the reference configuration [rad or m].
        design: the gains; ``neural`` configures the controller.
        steps: steps timed.
        dt: the step [s].
    """
    from .controllers.neural import NeuralController

    v0 = np.zeros(robot.nv)

    def controller_steps() -> None:
        controller = NeuralController(robot.nv, design.neural)
        zeros = np.zeros(robot.nv)
        for k in range(steps):
            controller.step(k * dt, q0, v0, q_ref, zeros)

    return _best(controller_steps) / steps * 1e6


def _closed_loop_us(robot: Robot, q0: np.ndarray, q_ref: np.ndarray, design: GainDesign,
                    steps: int, dt: float) -> float:
    """Time per step of a full :func:`~rnc.simulation.simulate` run [us].

    Args:
        robot: the arm.
        q0: the start configuration [rad or m].
        q_ref: the step reference [rad or m].
        design: the gains; ``neural`` configures the controller.
        steps: steps simulated.
        dt: the step [s].
    """
    from .controllers.neural import NeuralController
    from .plant import Plant
    from .references import StepReference
    from .simulation import SimulationConfig, simulate

    def closed_loop() -> None:
        simulate(Plant(robot, q0=q0), NeuralController(robot.nv, design.neural),
                 StepReference(tuple(q_ref)), SimulationConfig(duration=(steps - 1) * dt))

    # A whole simulation is slow; three runs suffice to find an undisturbed one.
    return _best(closed_loop, 3) / steps * 1e6


def _batch_figures(robot: Robot, q0: np.ndarray, q_ref: np.ndarray, design: GainDesign,
                   batch_steps: int, batch_sizes: Sequence[int], dt: float,
                   threads: int) -> tuple[dict[str, float], dict[str, float]]:
    """Time the batch engine at each size, best of three runs.

    Args:
        robot: the arm.
        q0: every member's start configuration [rad or m].
        q_ref: every member's target configuration [rad or m].
        design: the gains; members differ only in the neural seed.
        batch_steps: steps per run.
        batch_sizes: members per batch.
        dt: the step [s].
        threads: worker threads.

    Returns:
        Loop time per arm-step [ns] and one-off setup time [ms], each keyed by the size
        as a string.
    """
    from .batch import BatchMember, run_batch
    from .runs import run_seeds

    batch, setup = {}, {}
    for size in batch_sizes:
        members = [BatchMember(tuple(q0), tuple(q_ref),
                               replace(design.neural, seed=run_seeds(seed)[1]))
                   for seed in range(size)]
        runs = [run_batch(robot, members, duration=(batch_steps - 1) * dt, dt=dt,
                          threads=threads) for _ in range(3)]
        best = min(runs, key=lambda r: r.wall_time - r.setup_time)
        # Per arm-step of the loop; the one-off setup is reported beside it.
        batch[str(size)] = (best.wall_time - best.setup_time) / (size * batch_steps) * 1e9
        setup[str(size)] = best.setup_time * 1e3
    return batch, setup


def run(robots: Sequence[str] = ROBOTS, **kwargs: Any) -> dict[str, dict[str, Any]]:
    """:func:`bench_robot` for each named arm."""
    return {name: bench_robot(load_robot(name), **kwargs) for name in robots}


def kernel_line(figures: dict[str, Any]) -> str:
    """Which kernel ran the neural law, and what its first call cost (not timed above)."""
    if figures.get("kernel") != "numba":
        return f"neural kernel: numpy ({figures.get('kernel_reason')})"
    calls = figures.get("kernel_first_call") or {}
    first = "; ".join(f"{name} {entry['seconds']:.2f} s (disk cache {entry['cache']})"
                      for name, entry in calls.items())
    return f"neural kernel: numba; first call, compiling or loading, not in the figures: {first}"


def table(results: dict[str, dict[str, Any]]) -> str:
    """The figures as a text table, after the kernel that ran."""
    lines = [kernel_line(next(iter(results.values()))) if results else "",
             f"{'robot':8s} {'aba':>7s} {'floor':>7s} {'nc step':>8s} {'loop':>7s} "
             f"{'step/aba':>9s} {'loop/floor':>10s}  batch ns/arm-step (N=...)"]
    for name, f in results.items():
        batch = ", ".join(f"{n}: {v:.0f}" for n, v in f["batch_ns_per_arm_step"].items())
        lines.append(
            f"{name:8s} {f['aba_call_us']:6.2f}us {f['floor_pdg_loop_us_per_step']:6.2f}us "
            f"{f['nc_step_us']:7.2f}us {f['nc_closed_loop_us_per_step']:6.1f}us "
            f"{f['ratios']['nc_step_over_aba']:9.1f} "
            f"{f['ratios']['nc_closed_loop_over_floor']:10.1f}  {batch}")
    return "\n".join(lines)
