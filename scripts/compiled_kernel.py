#!/usr/bin/env python3
"""The compiled kernel (numba) against the numpy kernel and the Pinocchio floors, one run.

``python scripts/compiled_kernel.py [--json] [--robots table1 ur5 panda] [--sections ...]``

Measures, in one process (ratios are of figures taken in the same run):

- ``step``: ``NeuralController.step`` with each kernel (20000 steps, best of 5) against one
  ``pin.aba`` call; target with numba: <= 3x aba;
- ``loop``: the closed loop (``simulate``, neural controller, logging) per step with each
  kernel against the bare PD + gravity loop (rnc.bench's floor); target: <= 2x;
- ``batch``: the batched engine per arm-step (loop only) with each kernel against
  ``abaInParallel`` alone on the same N arms and threads; target: <= 1.3x;
- ``agreement``: one step of each kernel from the same state along a closed loop (the
  torque, U_NC, V; the weight rates relative to their own size), and the paper's three
  10 s cases run with each kernel (largest deviation of q, v, U, U_NC, V relative to
  max(1, |x|));
- ``compile``: in fresh processes with an empty ``NUMBA_CACHE_DIR``: the first call's cost
  per variant (compiling), then again (loading the disk cache), and ``rnc paper`` twice.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin

from rnc import bench
from rnc.catalog import load_robot
from rnc.controllers.neural import NeuralConfig, NeuralController, NeuralKernel
from rnc.controllers.neural.kernel import KERNEL_ENV, kernel_report
from rnc.tuning import design_gains

KERNELS = ("numpy", "numba")
STEPS = 20_000
LOOP_STEPS = 2000
BATCH_STEPS = 200
SIZES = (1, 100, 1000)
SECTIONS = ("step", "loop", "batch", "agreement", "compile")


def use(kernel: str) -> None:
    """Every neural kernel built from now on is ``kernel``."""
    os.environ[KERNEL_ENV] = kernel


def best(function: Any, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def step_figures(robot: Any, design: Any, q0: np.ndarray, q_ref: np.ndarray) -> dict[str, Any]:
    model, data = robot.model, robot.model.createData()
    zeros = np.zeros(robot.nv)
    out: dict[str, Any] = {"aba_us": best(
        lambda: [pin.aba(model, data, q0, zeros, zeros) for _ in range(STEPS)], 5)
        / STEPS * 1e6}
    for kernel in KERNELS:
        use(kernel)
        NeuralController(robot.nv, design.neural)  # built (compiled) before the timing

        def steps() -> None:
            controller = NeuralController(robot.nv, design.neural)
            for k in range(STEPS):
                controller.step(k * 1e-3, q0, zeros, q_ref, zeros)

        out[f"nc_step_{kernel}_us"] = best(steps, 5) / STEPS * 1e6
        out[f"nc_step_{kernel}_over_aba"] = out[f"nc_step_{kernel}_us"] / out["aba_us"]
    return out


def loop_figures(robot: Any, design: Any, q0: np.ndarray, q_ref: np.ndarray) -> dict[str, Any]:
    out: dict[str, Any] = {"floor_us": bench._floor_loop_us(robot, q0, q_ref, design,
                                                            LOOP_STEPS, 1e-3)}
    for kernel in KERNELS:
        use(kernel)
        out[f"nc_loop_{kernel}_us"] = bench._closed_loop_us(robot, q0, q_ref, design,
                                                            LOOP_STEPS, 1e-3)
        out[f"nc_loop_{kernel}_over_floor"] = out[f"nc_loop_{kernel}_us"] / out["floor_us"]
    return out


def batch_figures(robot: Any, design: Any, q0: np.ndarray, q_ref: np.ndarray,
                  threads: int) -> dict[str, Any]:
    from rnc.batch import BatchMember, run_batch
    from rnc.runs import run_seeds

    out: dict[str, Any] = {}
    pool = pin.ModelPool(robot.model, threads)
    for size in SIZES:
        q = np.ascontiguousarray(np.tile(q0, (size, 1)))
        v, tau, acc = np.zeros_like(q), np.zeros_like(q), np.zeros_like(q)

        def floor(q: np.ndarray = q, v: np.ndarray = v, tau: np.ndarray = tau,
                  acc: np.ndarray = acc) -> None:
            for _ in range(BATCH_STEPS):
                pin.abaInParallel(threads, pool, q.T, v.T, tau.T, acc.T)

        row: dict[str, float] = {
            "aba_in_parallel_ns": best(floor, 3) / (size * BATCH_STEPS) * 1e9}
        members = [BatchMember(tuple(q0), tuple(q_ref),
                               replace(design.neural, seed=run_seeds(seed)[1]))
                   for seed in range(size)]
        for kernel in KERNELS:
            use(kernel)
            runs = [run_batch(robot, members, duration=(BATCH_STEPS - 1) * 1e-3, dt=1e-3,
                              threads=threads) for _ in range(3)]
            loop = min(r.wall_time - r.setup_time for r in runs)
            row[f"nc_{kernel}_ns"] = loop / (size * BATCH_STEPS) * 1e9
            row[f"nc_{kernel}_over_floor"] = row[f"nc_{kernel}_ns"] / row["aba_in_parallel_ns"]
        out[str(size)] = row
    return out


def step_agreement() -> dict[str, Any]:
    """One step of each kernel from the same state, along a damped-pendulum closed loop."""
    state = ("w1", "w2", "dw1", "dw2", "u_prev", "x_prev", "u_dot", "x_dot", "u_nc")
    out: dict[str, Any] = {}
    d, dt = 3, 1e-3
    for batch in (False, True):
        for m in (1, 2, 8):
            for limit in (None, 3.0):
                count = 4 if batch else 1
                configs = [NeuralConfig(hidden=m, seed=s, damping=[1e-3, 0.0][s % 2])
                           for s in range(count)]
                effort = None if limit is None else np.full((count, d) if batch else d,
                                                            limit)
                a, b = (NeuralKernel.from_configs(d, configs if batch else configs[0],
                                                  strict=False, effort_limit=effort,
                                                  kernel=kernel) for kernel in KERNELS)
                rng = np.random.default_rng(m)
                shape = (count, d) if batch else (d,)
                q, v = rng.normal(0, 0.5, shape), np.zeros(shape)
                q_ref = rng.normal(0, 0.5, shape)
                errors = {"u": 0.0, "u_nc": 0.0, "lyapunov": 0.0, "weight_rates": 0.0}
                applied = None
                for k in range(2000):
                    for name in state:
                        getattr(b, name)[...] = getattr(a, name)
                    b.lyapunov[...] = a.lyapunov
                    b.t_prev = a.t_prev
                    args = (k * dt, q, v, q_ref, np.zeros(shape), applied)
                    u, ub = a.step(*args), b.step(*args)
                    pairs = {"u": (u, ub), "u_nc": (a.u_nc, b.u_nc),
                             "lyapunov": (a.lyapunov, b.lyapunov),
                             "weight_rates": (a.dw1, b.dw1)}
                    for name, (x, y) in pairs.items():
                        x, y = np.asarray(x), np.asarray(y)
                        errors[name] = max(errors[name], float(
                            np.abs(x - y).max() / max(1.0, np.abs(x).max())))
                    applied = u if limit is None else np.clip(u, -limit, limit)
                    v = v + dt * (applied - 2 * v - 9.81 * np.sin(q) + rng.normal(0, 0.5, shape))
                    q = q + dt * v
                key = f"{'batch' if batch else 'arm'} m={m} {'saturating' if limit else 'free'}"
                out[key] = errors
    return out


def case_agreement() -> dict[str, Any]:
    """The paper's three cases over 10 s with each kernel (m = 1), and hard_noise at m = 8."""
    from rnc.scenarios import SCENARIOS, run_scenario

    out: dict[str, Any] = {}
    cases = [(name, None) for name in SCENARIOS] + [("hard_noise", NeuralConfig(hidden=8))]
    for name, neural in cases:
        rollouts, walls = {}, {}
        for kernel in KERNELS:
            use(kernel)
            start = time.perf_counter()
            rollouts[kernel] = run_scenario(name, neural=neural, duration=10.0, seed=0)[0]
            walls[kernel] = time.perf_counter() - start
        a, b = rollouts["numpy"], rollouts["numba"]
        row: dict[str, Any] = {field: float(np.abs(getattr(a, field) - getattr(b, field)).max()
                                             / max(1.0, np.abs(getattr(a, field)).max()))
                               for field in ("q", "v", "u", "u_nc", "lyapunov")}
        row["wall_s"] = walls
        out[f"{name}{'' if neural is None else ' m=8'}"] = row
    return out


FIRST_CALLS = """
import json, time
start = time.perf_counter()
import numpy as np
from rnc.controllers.neural import NeuralController, NeuralKernel
from rnc.controllers.neural.kernel import kernel_report
NeuralController(3)
NeuralController(3, effort_limit=100.0)
NeuralKernel.from_configs(3, [NeuralController(3).config] * 2, strict=False,
                          effort_limit=np.full((2, 3), np.inf))
print(json.dumps({"process_s": time.perf_counter() - start, **kernel_report()}))
"""


def compile_figures() -> dict[str, Any]:
    """First calls in fresh processes on an empty disk cache, then on the filled one."""
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as paper:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        env.pop(KERNEL_ENV, None)
        for label in ("cold", "warm"):
            done = subprocess.run([sys.executable, "-c", FIRST_CALLS], env=env, check=True,
                                  capture_output=True, text=True)
            out[f"first_calls_{label}"] = json.loads(done.stdout)
        with tempfile.TemporaryDirectory() as cache2:
            env = {**env, "NUMBA_CACHE_DIR": cache2}
            for label in ("cold", "warm"):
                start = time.perf_counter()
                subprocess.run(["rnc", "paper", "--no-figures", "--quiet", "--out",
                                os.path.join(paper, label)], env=env, check=True,
                               capture_output=True, text=True)
                out[f"rnc_paper_{label}_s"] = time.perf_counter() - start
            env[KERNEL_ENV] = "numpy"
            start = time.perf_counter()
            subprocess.run(["rnc", "paper", "--no-figures", "--quiet", "--out",
                            os.path.join(paper, "numpy")], env=env, check=True,
                           capture_output=True, text=True)
            out["rnc_paper_numpy_s"] = time.perf_counter() - start
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(bench.ROBOTS))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--sections", nargs="+", default=list(SECTIONS), choices=SECTIONS,
                        help="what to measure (default: everything)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    use("numba")
    NeuralController(3)
    if kernel_report()["kernel"] != "numba":
        sys.exit(f"the numba kernel does not run: {kernel_report()['reason']}")
    results: dict[str, Any] = {"robots": {}}
    for name in args.robots:
        robot = load_robot(name)
        q0, q_ref = bench._poses(robot)
        design = design_gains(robot.mass_matrix(q0), 1e-3)
        figures: dict[str, Any] = {"hidden": design.neural.hidden}
        if "step" in args.sections:
            figures["step"] = step_figures(robot, design, q0, q_ref)
        if "loop" in args.sections:
            figures["loop"] = loop_figures(robot, design, q0, q_ref)
        if "batch" in args.sections:
            figures["batch"] = batch_figures(robot, design, q0, q_ref, args.threads)
        results["robots"][name] = figures
    if "agreement" in args.sections:
        results["agreement_per_step"] = step_agreement()
        results["agreement_10s_cases"] = case_agreement()
    if "compile" in args.sections:
        results["compile"] = compile_figures()
    results["kernel_report"] = kernel_report()
    if args.json:
        print(json.dumps(results, indent=2))
        return
    for name, figures in results["robots"].items():
        print(f"{name} (m = {figures['hidden']}):")
        if "step" in figures:
            s = figures["step"]
            print(f"  aba {s['aba_us']:.2f} us; NC step numpy {s['nc_step_numpy_us']:.2f} us "
                  f"({s['nc_step_numpy_over_aba']:.1f}x), numba {s['nc_step_numba_us']:.2f} us "
                  f"({s['nc_step_numba_over_aba']:.1f}x)")
        if "loop" in figures:
            lp = figures["loop"]
            print(f"  floor {lp['floor_us']:.2f} us, loop numpy {lp['nc_loop_numpy_us']:.1f} us "
                  f"({lp['nc_loop_numpy_over_floor']:.1f}x), numba "
                  f"{lp['nc_loop_numba_us']:.1f} us ({lp['nc_loop_numba_over_floor']:.1f}x)")
        for size, row in figures.get("batch", {}).items():
            print(f"  batch N={size}: abaInParallel {row['aba_in_parallel_ns']:.0f} ns/arm-step;"
                  f" NC numpy {row['nc_numpy_ns']:.0f} ({row['nc_numpy_over_floor']:.2f}x), "
                  f"numba {row['nc_numba_ns']:.0f} ({row['nc_numba_over_floor']:.2f}x)")
    if "agreement_per_step" in results:
        print("per-step agreement (max relative to max(1, |x|)):")
    for key, errors in results.get("agreement_per_step", {}).items():
        print(f"  {key}: " + ", ".join(f"{k} {v:.1e}" for k, v in errors.items()))
    if "agreement_10s_cases" in results:
        print("10 s cases, numba vs numpy (max relative to max(1, |x|)):")
    for key, row in results.get("agreement_10s_cases", {}).items():
        walls = row.pop("wall_s")
        print(f"  {key}: " + ", ".join(f"{k} {v:.1e}" for k, v in row.items())
              + f"; wall numpy {walls['numpy']:.2f} s, numba {walls['numba']:.2f} s")
    if "compile" in results:
        c = results["compile"]
        for label in ("cold", "warm"):
            calls = c[f"first_calls_{label}"]
            print(f"first calls, {label} disk cache (process {calls['process_s']:.2f} s): "
                  + "; ".join(f"{n} {e['seconds']:.2f} s ({e['cache']})"
                              for n, e in calls["compile"].items()))
        print(f"rnc paper --no-figures: cold cache {c['rnc_paper_cold_s']:.2f} s, warm "
              f"{c['rnc_paper_warm_s']:.2f} s, numpy kernel {c['rnc_paper_numpy_s']:.2f} s")


if __name__ == "__main__":
    main()
