"""The closed loop: measure, call the controller, step the plant, log."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .controllers.controller import Controller
from .exceptions import ConfigError, SingularJacobianError
from .plant import Plant
from .references import Reference
from .rollout import Rollout


@dataclass(frozen=True)
class SimulationConfig:
    """How long a run lasts and when it counts as diverged.

    The paper gives neither its simulation length nor its control period: t_f = 10 s and
    dt = 1 ms (the plant's) are this project's defaults.

    Attributes:
        duration: simulated time t_f [s]; the controller is called at t = 0, dt, ..., t_f.
        max_position: |q| beyond this stops the run as diverged [rad].
        max_velocity: |v| beyond this stops the run as diverged [rad/s].
        max_torque: |U| beyond this stops the run as diverged [N m].
        progress: show a progress bar on standard error.
        label: text in front of the progress bar.
        checkpoint_every: wall time between two checkpoints [s].
    """

    duration: float = 10.0
    max_position: float = 100.0
    max_velocity: float = 1e3
    max_torque: float = 1e6
    progress: bool = False
    label: str = "simulating"
    checkpoint_every: float = 5.0

    def __post_init__(self) -> None:
        for name in ("duration", "max_position", "max_velocity", "max_torque",
                     "checkpoint_every"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ConfigError(f"{name} must be > 0, got {value}")


def simulate(
    plant: Plant,
    controller: Controller,
    reference: Reference,
    config: SimulationConfig | None = None,
    checkpoint: Callable[[Rollout], None] | None = None,
) -> Rollout:
    """Run ``controller`` against ``plant`` from the plant's current state.

    The controller receives only the time, the measured state and the reference. A run
    whose state or torque turns non-finite or leaves the bounds of ``config`` stops there:
    the rollout keeps every step logged so far and says when and why. So does a run
    interrupted by KeyboardInterrupt (Ctrl-C, or SIGTERM turned into one by the CLI).

    Args:
        plant: the simulated arm, in its initial state.
        controller: the controller.
        reference: the desired motion.
        config: duration, bounds, progress.
        checkpoint: called with the rollout so far every ``config.checkpoint_every``
            seconds of wall time, so that a caller can save partial results.

    Returns:
        The rollout, one row per control step.
    """
    config = config or SimulationConfig()
    dt = plant.config.dt
    steps = round(config.duration / dt) + 1
    d = plant.model.nv
    if controller.dof != d:
        raise ConfigError(f"controller has {controller.dof} joints, the plant has {d}")
    log = {name: np.full((steps, d), np.nan) for name in
           ("q", "v", "a", "u", "u_nc", "disturbance", "q_ref", "v_ref", "a_ref")}
    t_log = np.full(steps, np.nan)
    lyapunov = np.full(steps, np.nan)
    names = plant.robot.joint_names
    reason: str | None = None
    status = "completed"
    logged = 0  # rows complete; a row is counted only once all of it is written

    def snapshot() -> Rollout:
        # The model's torques are computed after the loop, with the payload of each step.
        rows = np.arange(logged)
        arrays = {name: values[:logged].copy() for name, values in log.items()}
        arrays["u_rob"] = plant.inverse_dynamics_along(
            rows, arrays["q"], arrays["v"], arrays["a"]) - arrays["disturbance"]
        arrays["tau_ref"] = plant.inverse_dynamics_along(
            rows, arrays["q_ref"], arrays["v_ref"], arrays["a_ref"])
        return Rollout(
            t=t_log[:logged].copy(), lyapunov=lyapunov[:logged].copy(), **arrays,
            joint_names=tuple(names), dt=dt, diverged=status == "diverged",
            interrupted=status == "interrupted", stop_reason=reason,
            robot=plant.robot.description(),
        )

    bar = _progress_bar(steps, config)
    last_checkpoint = time.monotonic()
    try:
        for k in range(steps):
            t = plant.t
            q, v = plant.q.copy(), plant.v.copy()
            q_ref, v_ref, a_ref = reference(t)
            try:
                u = np.asarray(controller.step(t, q, v, q_ref, v_ref, a_ref), dtype=float)
            except SingularJacobianError as error:
                reason, status = f"controller failed at t = {t:.4f} s: {error}", "diverged"
                break
            reason = divergence_reason(u, config.max_torque, "torque U", names, t)
            if reason:
                status = "diverged"
                break
            plant.step(u)
            a = plant.last_acceleration
            t_log[k] = t
            for name, value in (("q", q), ("v", v), ("a", a), ("u", u),
                                ("u_nc", controller.feedforward),
                                ("disturbance", plant.last_disturbance),
                                ("q_ref", q_ref), ("v_ref", v_ref), ("a_ref", a_ref)):
                log[name][k] = value
            lyapunov[k] = controller.lyapunov
            logged = k + 1
            reason = (
                divergence_reason(plant.q, config.max_position, "position q", names, plant.t)
                or divergence_reason(plant.v, config.max_velocity, "velocity v", names, plant.t))
            if reason:
                status = "diverged"
                break
            if k % 256 == 0:
                if bar is not None:
                    bar.update(logged - bar.n)
                if checkpoint is not None and (
                        time.monotonic() - last_checkpoint >= config.checkpoint_every):
                    checkpoint(snapshot())
                    last_checkpoint = time.monotonic()
    except KeyboardInterrupt as interrupt:
        status = "interrupted"
        reason = f"interrupted ({interrupt or 'Ctrl-C'}) at t = {plant.t:.4f} s"
    finally:
        if bar is not None:
            bar.close()
    return snapshot()


def divergence_reason(values: np.ndarray, bound: float, what: str, names: list[str],
                      t: float) -> str | None:
    """Why ``values`` ends the run (non-finite or past ``bound``), or None."""
    bad = ~np.isfinite(values) | (np.abs(values) > bound)
    if not bad.any():
        return None
    j = int(np.flatnonzero(bad)[0])
    cause = "non-finite" if not np.isfinite(values[j]) else f"|{values[j]:.3g}| > {bound:g}"
    return f"{what} of {names[j]} {cause} at t = {t:.4f} s"


def _progress_bar(total: int, config: SimulationConfig) -> Any:
    if not config.progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=config.label, unit="step", unit_scale=True, leave=False,
                mininterval=0.5)
