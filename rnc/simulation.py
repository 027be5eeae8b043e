"""The closed loop: measure, call the controller, step the plant, log."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _signals
from .controllers.controller import Controller
from .exceptions import ConfigError, SingularJacobianError, UnknownNameError
from .metrics import TOLERANCE
from .plant import Plant
from .references import Reference
from .robot import JointLimits
from .rollout import Rollout

#: The largest log a run may allocate [bytes] (``SimulationConfig.max_log_bytes``).
MAX_LOG_BYTES = 2e9
#: The shortest wall time between two checkpoints [s]: each rewrites the whole log, so
#: more frequent ones would make a long run's cost grow with the square of its length.
MIN_CHECKPOINT_EVERY = 0.25

#: What a velocity or range violation does (``SimulationConfig.on_limit``).
ON_LIMIT = ("report", "stop")


@dataclass(frozen=True)
class SimulationConfig:
    """How long a run lasts, when it counts as diverged, and what a joint limit does.

    The paper gives neither its simulation length nor its control period: t_f = 10 s and
    dt = 1 ms (the plant's) are this project's defaults.

    Attributes:
        duration: simulated time t_f [s]; the controller is called at t = 0, dt, ..., t_f.
        max_position: |q| beyond this stops the run as diverged [rad].
        max_velocity: |v| beyond this stops the run as diverged [rad/s].
        max_torque: |U| beyond this stops the run as diverged [N m].
        progress: show a progress bar on standard error.
        label: text in front of the progress bar.
        checkpoint_every: wall time between two checkpoints [s], at least
            :data:`MIN_CHECKPOINT_EVERY`.
        on_limit: ``report`` (default): velocity and range violations are recorded
            (:meth:`Rollout.limits`); ``stop``: the first one stops the run, as a real
            arm's protective stop (status ``limit_stop``).
        tolerance: a run has converged when its error stayed below this over the last
            second [rad]; 1e-2 rad, under which the paper's three cases converge (their
            hard-noise final error is about 1.1e-3 rad).
        max_log_bytes: the run's log is allocated for every step before the loop; a run
            that would need more is refused (2 GB: 10 min of a 7-joint arm at 1 kHz takes
            about 0.5 GB).
    """

    duration: float = 10.0
    max_position: float = 100.0
    max_velocity: float = 1e3
    max_torque: float = 1e6
    progress: bool = False
    label: str = "simulating"
    checkpoint_every: float = 5.0
    on_limit: str = "report"
    tolerance: float = TOLERANCE
    max_log_bytes: float = MAX_LOG_BYTES

    def __post_init__(self) -> None:
        if self.on_limit not in ON_LIMIT:
            raise UnknownNameError("on-limit policy", self.on_limit, ON_LIMIT)
        if not self.checkpoint_every >= MIN_CHECKPOINT_EVERY:
            raise ConfigError(f"checkpoint_every must be >= {MIN_CHECKPOINT_EVERY} s, got "
                              f"{self.checkpoint_every}")
        for name in ("duration", "max_position", "max_velocity", "max_torque",
                     "checkpoint_every", "tolerance"):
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
    steps = round(config.duration / plant.config.dt) + 1
    if controller.dof != plant.model.nv:
        raise ConfigError(f"controller has {controller.dof} joints, the plant has "
                          f"{plant.model.nv}")
    check_memory(steps, plant.model.nv, config.max_log_bytes)
    log = _Log(plant, steps, config.tolerance)
    names, limits = plant.robot.joint_names, plant.robot.joint_limits
    applied = None
    bar = _progress_bar(steps, config)
    last_checkpoint = time.monotonic()
    try:
        for k in range(steps):
            if _signals.pending is not None:
                _signals.poll()
            t = plant.t
            q, v = plant.q.copy(), plant.v.copy()
            q_ref, v_ref, a_ref = reference(t)
            try:
                u = np.asarray(controller.step(t, q, v, q_ref, v_ref, a_ref, applied),
                               dtype=float)
            except SingularJacobianError as error:
                log.stop("diverged", f"controller failed at t = {t:.4f} s: {error}")
                break
            if log.stop("diverged", divergence_reason(u, config.max_torque, "torque U",
                                                      names, t)):
                break
            plant.step(u)
            applied = plant.last_applied
            log.record(k, t, q, v, u, controller, q_ref, v_ref, a_ref)
            if log.stop(*_state_verdict(plant, config, limits, names)):
                break
            if k % 256 == 0:
                if bar is not None:
                    bar.update(log.rows - bar.n)
                if checkpoint is not None and (
                        time.monotonic() - last_checkpoint >= config.checkpoint_every):
                    with _signals.deferred():
                        checkpoint(log.snapshot())
                    last_checkpoint = time.monotonic()
    except KeyboardInterrupt as interrupt:
        log.stop("interrupted", f"interrupted ({interrupt or 'Ctrl-C'}) at t = {plant.t:.4f} s")
    finally:
        if bar is not None:
            bar.close()
    # Under the command's policy (rnc._signals) a second Ctrl-C waits for this snapshot.
    with _signals.deferred():
        return log.snapshot()


class _Log:
    """The rows of a run, pre-allocated; a row counts once all of it is written."""

    NAMES = ("q", "v", "a", "u", "u_applied", "u_nc", "disturbance", "q_ref", "v_ref",
             "a_ref")

    def __init__(self, plant: Plant, steps: int, tolerance: float) -> None:
        self.plant = plant
        self.tolerance = tolerance
        d = plant.model.nv
        self.arrays = {name: np.full((steps, d), np.nan) for name in self.NAMES}
        self.t = np.full(steps, np.nan)
        self.lyapunov = np.full(steps, np.nan)
        self.model_torques = {name: np.full((steps, d), np.nan) for name in ("u_rob", "tau_ref")}
        self.rows = 0
        self.modelled = 0
        self.status: str = "completed"
        self.reason: str | None = None

    def record(self, k: int, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray,
               controller: Controller, q_ref: np.ndarray, v_ref: np.ndarray,
               a_ref: np.ndarray) -> None:
        """Step k's row, after the plant has stepped (its acceleration and noise)."""
        plant = self.plant
        self.t[k] = t
        for name, value in (("q", q), ("v", v), ("a", plant.last_acceleration), ("u", u),
                            ("u_applied", plant.last_applied),
                            ("u_nc", controller.feedforward),
                            ("disturbance", plant.last_disturbance),
                            ("q_ref", q_ref), ("v_ref", v_ref), ("a_ref", a_ref)):
            self.arrays[name][k] = value
        self.lyapunov[k] = controller.lyapunov
        self.rows = k + 1

    def stop(self, status: str, reason: str | None) -> bool:
        """Record why the run ends (``reason`` None: it does not); True when it ends."""
        if reason is None:
            return False
        self.status, self.reason = status, reason
        return True

    def snapshot(self) -> Rollout:
        """The rollout of the rows so far.

        The model's torques are computed here, after the loop, with the payload of each
        step, so that the loop itself stays lean.
        """
        n, plant = self.rows, self.plant
        limits = plant.robot.joint_limits
        # Only the rows added since the last snapshot: checkpoints stay linear in the run.
        new = np.arange(self.modelled, n)
        log = self.arrays
        self.model_torques["u_rob"][new] = plant.inverse_dynamics_along(
            new, log["q"][new], log["v"][new], log["a"][new]) - log["disturbance"][new]
        self.model_torques["tau_ref"][new] = plant.inverse_dynamics_along(
            new, log["q_ref"][new], log["v_ref"][new], log["a_ref"][new])
        self.modelled = n
        arrays = {name: values[:n].copy()
                  for name, values in (*log.items(), *self.model_torques.items())}
        return Rollout(
            t=self.t[:n].copy(), lyapunov=self.lyapunov[:n].copy(), **arrays,
            joint_names=tuple(plant.robot.joint_names), dt=plant.config.dt,
            diverged=self.status == "diverged", interrupted=self.status == "interrupted",
            limit_stop=self.status == "limit_stop", stop_reason=self.reason,
            robot=plant.robot.description(), effort_limit=plant.effort_limit,
            velocity_limit=limits.velocity, lower_limit=limits.lower,
            upper_limit=limits.upper, tolerance=self.tolerance)


#: Arrays of (steps, joints) float64 the log holds, and of (steps,).
_LOG_ARRAYS, _LOG_SERIES = len(_Log.NAMES) + 2, 2


def check_memory(steps: int, d: int, budget: float = MAX_LOG_BYTES) -> None:
    """Refuse a run whose log would not fit the budget, before allocating it.

    Raises:
        ConfigError: naming the bytes, the budget and what to change.
    """
    need = 8.0 * steps * (_LOG_ARRAYS * d + _LOG_SERIES)
    if need > budget:
        raise ConfigError(
            f"the run's log needs {need / 1e9:.1f} GB ({steps} steps x {d} joints), more "
            f"than the budget of {budget / 1e9:.1f} GB (SimulationConfig.max_log_bytes); "
            "shorten --duration or lengthen --dt")


def _state_verdict(plant: Plant, config: SimulationConfig, limits: JointLimits,
                   names: list[str]) -> tuple[str, str | None]:
    """Whether the plant's new state ends the run: diverged, or at a limit to stop on."""
    t = plant.t
    reason = (divergence_reason(plant.q, config.max_position, "position q", names, t)
              or divergence_reason(plant.v, config.max_velocity, "velocity v", names, t))
    if reason or config.on_limit != "stop":
        return "diverged", reason
    return "limit_stop", limit_reason(plant.q, plant.v, limits, names, t)


def limit_reason(q: np.ndarray, v: np.ndarray, limits: JointLimits, names: list[str],
                 t: float) -> str | None:
    """Why the state breaks a joint limit (speed or range), or None."""
    for j, name in enumerate(names):
        if abs(v[j]) > limits.velocity[j]:
            return (f"velocity of {name} |{v[j]:.3g}| rad/s > its limit "
                    f"{limits.velocity[j]:g} at t = {t:.4f} s")
        if not limits.lower[j] <= q[j] <= limits.upper[j]:
            return (f"position of {name} {q[j]:.4g} rad outside its range "
                    f"[{limits.lower[j]:g}, {limits.upper[j]:g}] at t = {t:.4f} s")
    return None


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
