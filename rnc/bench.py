"""Benchmarks: the Pinocchio floor, the controller step, the closed loop, the batch engine.

Absolute times depend on the machine; the ratios to the floor measured in the same run are
the figures that count. ``rnc bench`` and ``scripts/bench.py`` print them.
"""

from __future__ import annotations

import time
from dataclasses import replace
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from .catalog import load_robot
from .robot import Robot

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
    """All figures for one arm (``*_us``: microseconds; ``*_ns``: nanoseconds)."""
    from .batch import BatchMember, run_batch
    from .controllers.neural import NeuralController
    from .plant import Plant
    from .references import StepReference
    from .runs import run_seeds
    from .simulation import SimulationConfig, simulate
    from .tuning import design_gains

    model = robot.model
    data = model.createData()
    q0, q_ref = _poses(robot)
    v0, tau0 = np.zeros(robot.nv), np.zeros(robot.nv)
    dt = 1e-3

    def aba_calls() -> None:
        for _ in range(steps):
            pin.aba(model, data, q0, v0, tau0)

    design = design_gains(robot.mass_matrix(q0), dt)
    kp, kd = design.kp, design.kd

    def floor_loop() -> None:
        q, v = q0.copy(), v0.copy()
        for _ in range(steps):
            tau = pin.computeGeneralizedGravity(model, data, q) - kp @ (q - q_ref) - kd @ v
            a = pin.aba(model, data, q, v, tau)
            v = v + dt * a
            q = q + dt * v

    def controller_steps() -> None:
        controller = NeuralController(robot.nv, design.neural)
        zeros = np.zeros(robot.nv)
        for k in range(steps):
            controller.step(k * dt, q0, v0, q_ref, zeros)

    def closed_loop() -> None:
        simulate(Plant(robot, q0=q0), NeuralController(robot.nv, design.neural),
                 StepReference(tuple(q_ref)), SimulationConfig(duration=(steps - 1) * dt))

    figures: dict[str, Any] = {
        "aba_call_us": _best(aba_calls) / steps * 1e6,
        "floor_pdg_loop_us_per_step": _best(floor_loop) / steps * 1e6,
        "nc_step_us": _best(controller_steps) / steps * 1e6,
        "nc_closed_loop_us_per_step": _best(closed_loop, 3) / steps * 1e6,
        "hidden": design.neural.hidden,
    }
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
    figures["batch_ns_per_arm_step"] = batch
    figures["batch_setup_ms"] = setup
    figures["ratios"] = {
        "nc_step_over_aba": figures["nc_step_us"] / figures["aba_call_us"],
        "nc_closed_loop_over_floor": figures["nc_closed_loop_us_per_step"]
        / figures["floor_pdg_loop_us_per_step"],
    }
    return figures


def run(robots: Sequence[str] = ROBOTS, **kwargs: Any) -> dict[str, dict[str, Any]]:
    """:func:`bench_robot` for each named arm."""
    return {name: bench_robot(load_robot(name), **kwargs) for name in robots}


def table(results: dict[str, dict[str, Any]]) -> str:
    """The figures as a text table."""
    lines = [f"{'robot':8s} {'aba':>7s} {'floor':>7s} {'nc step':>8s} {'loop':>7s} "
             f"{'step/aba':>9s} {'loop/floor':>10s}  batch ns/arm-step (N=...)"]
    for name, f in results.items():
        batch = ", ".join(f"{n}: {v:.0f}" for n, v in f["batch_ns_per_arm_step"].items())
        lines.append(
            f"{name:8s} {f['aba_call_us']:6.2f}us {f['floor_pdg_loop_us_per_step']:6.2f}us "
            f"{f['nc_step_us']:7.2f}us {f['nc_closed_loop_us_per_step']:6.1f}us "
            f"{f['ratios']['nc_step_over_aba']:9.1f} "
            f"{f['ratios']['nc_closed_loop_over_floor']:10.1f}  {batch}")
    return "\n".join(lines)
