"""N independent closed loops advanced together: Monte Carlo runs at a fraction of the cost.

The plants step through Pinocchio's ``ModelPool`` + ``abaInParallel`` (members grouped by
the payload in force, one pool per payload variant); the neural controller is the same
:class:`~rnc.controllers.neural.kernel.NeuralKernel` as a single run's, over the batch.
Each member has its own seed, noise level, load changes, gains, initial weights and
set-point; all share the arm, the control period, the duration and the number of hidden
neurons. Members that diverge are frozen, masked out of the rest of the run and reported;
they cannot poison the others. Metrics are accumulated online, so memory does not grow with
the duration. :func:`rnc.runs.execute_batch` turns run specs into members.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from . import metrics
from .controllers.neural import NeuralConfig, NeuralKernel
from .disturbances import LoadChange, LoadSchedule, TorqueNoise
from .exceptions import ConfigError
from .robot import Robot
from .simulation import divergence_reason

#: Noise draws generated per member at a time (the stream equals one draw per step).
NOISE_BLOCK = 1024

Payload = tuple[tuple[str, float], ...]


@dataclass(frozen=True)
class BatchMember:
    """One closed loop of a batch.

    Attributes:
        q0: initial positions [rad].
        q_ref: set-point [rad] (a step reference, the paper's case).
        neural: the controller's constants (``hidden`` must be the same batch-wide).
        noise: torque noise amplitude A_WN [N m], scalar or per joint.
        noise_seed: seed of the noise.
        loads: link-mass changes.
    """

    q0: tuple[float, ...]
    q_ref: tuple[float, ...]
    neural: NeuralConfig = field(default_factory=NeuralConfig)
    noise: float | tuple[float, ...] = 0.0
    noise_seed: int = 0
    loads: tuple[LoadChange, ...] = ()


@dataclass(frozen=True)
class BatchResult:
    """Per-member metrics of a batch, each array with the batch first.

    Attributes:
        final_q: measured positions at the last step (t_f), or the last finite ones for
            diverged members [rad].
        final_error: |q - q_ref| there [rad].
        rms_error: RMS tracking error over the run [rad].
        rms_error_last_second: the same over the last second [rad].
        settling_time: time after which every joint stays inside its settling band
            (:func:`rnc.metrics.settling_band`), NaN if never [s].
        effort_rms: RMS of |U| [N m].
        mean_u_last_second: mean U over the last second [N m].
        final_u: U at the last step [N m].
        final_u_nc: U_NC at the last step [N m].
        e_u: E_U of eq. 20 (NaN unless asked for) [N^2 m^2].
        diverged: which members diverged.
        stop_time: when a member diverged, NaN otherwise [s].
        stop_reason: why, or None.
        wall_time: seconds the batch took [s].
        setup_time: of which building controllers, pools and buffers [s].
        steps: control steps simulated.
    """

    final_q: np.ndarray
    final_error: np.ndarray
    rms_error: np.ndarray
    rms_error_last_second: np.ndarray
    settling_time: np.ndarray
    effort_rms: np.ndarray
    mean_u_last_second: np.ndarray
    final_u: np.ndarray
    final_u_nc: np.ndarray
    e_u: np.ndarray
    diverged: np.ndarray
    stop_time: np.ndarray
    stop_reason: list[str | None]
    wall_time: float
    setup_time: float
    steps: int

    def summaries(self) -> list[dict[str, Any]]:
        """One summary per member, with the keys of a single run's summary."""

        def number(value: float) -> float | None:
            return float(value) if np.isfinite(value) else None

        return [{
            "diverged": bool(self.diverged[b]), "stop_reason": self.stop_reason[b],
            "final_error_rad": self.final_error[b].tolist(),
            "rms_error_rad": self.rms_error[b].tolist(),
            "rms_error_last_second_rad": self.rms_error_last_second[b].tolist(),
            "settling_time_s": number(self.settling_time[b]),
            "effort_rms_N_m": float(self.effort_rms[b]), "E_U": number(self.e_u[b]),
        } for b in range(len(self.diverged))]

    def rows(self) -> list[dict[str, Any]]:
        """One row of scalars per member (:func:`rnc.metrics.scalar_metrics`)."""
        return [metrics.scalar_metrics(summary) for summary in self.summaries()]


def run_batch(
    robot: Robot,
    members: Sequence[BatchMember],
    *,
    duration: float = 10.0,
    dt: float = 1e-3,
    gravity: Sequence[float] | None = None,
    threads: int = 2,
    compute_e_u: bool = False,
    max_position: float = 100.0,
    max_velocity: float = 1e3,
    max_torque: float = 1e6,
    progress: bool = False,
) -> BatchResult:
    """Simulate every member for ``duration`` [s] at period ``dt`` [s].

    Same loop as :func:`rnc.simulation.simulate` with a :class:`Plant` (semi-implicit
    Euler, one physics step per period, noise held over the period) and the neural
    controller; the batch equals N single runs to round-off.

    Args:
        robot: the arm (each member gets its payload variants from it).
        members: the closed loops.
        duration: t_f [s].
        dt: control period [s].
        gravity: gravity [m/s^2]; None keeps the robot's.
        threads: threads for Pinocchio's parallel ABA/RNEA.
        compute_e_u: also accumulate E_U (one parallel RNEA per step).
        max_position: divergence bound on |q| [rad].
        max_velocity: divergence bound on |v| [rad/s].
        max_torque: divergence bound on |U| [N m].
        progress: show a progress bar.
    """
    if not members:
        raise ConfigError("a batch needs at least one member")
    if not (np.isfinite(dt) and dt > 0):
        raise ConfigError(f"dt must be > 0 [s], got {dt}")
    start = time.perf_counter()
    d = robot.nv
    base = robot.copy()
    if gravity is not None:
        base.gravity = gravity
    kernel = NeuralKernel.from_configs(d, [m.neural for m in members], strict=False)
    payloads = _Payloads(base, members, threads)
    noise = _NoiseBlocks(members, d)
    steps = round(duration / dt) + 1
    q = np.array([_vector(m.q0, d, "q0") for m in members])
    q_ref = np.array([_vector(m.q_ref, d, "q_ref") for m in members])
    v, zeros = np.zeros_like(q), np.zeros_like(q)
    acceleration = np.zeros_like(q)  # C order: its .T is the (d, N) column-major block
    guard = _Guard(len(members), robot.joint_names, max_position, max_velocity, max_torque)
    online = _OnlineMetrics(q - q_ref, steps, dt, compute_e_u)
    bar = _progress_bar(steps, len(members), progress)
    setup_time = time.perf_counter() - start
    u, measured = zeros, q
    for k in range(steps):
        t = k * dt
        payloads.update(t, dt)
        disturbance = noise.row(k, steps)
        measured = q
        u = kernel.step(t, q, v, q_ref, zeros)
        guard.check(u, "torque U", max_torque, t)
        u_applied = np.where(guard.active[:, None], u, 0.0)
        payloads.aba(q, v, u_applied + disturbance, acceleration)
        u_rob = (payloads.rnea(q, v, acceleration) - disturbance) if compute_e_u else None
        online.add(k, q - q_ref, u_applied, guard.active, u_rob)
        v_next = v + dt * acceleration
        q_next = q + dt * v_next
        guard.check(q_next, "position q", max_position, t + dt)
        guard.check(v_next, "velocity v", max_velocity, t + dt)
        # Diverged members keep their last finite state: nothing of theirs spreads.
        q = np.where(guard.active[:, None], q_next, q)
        v = np.where(guard.active[:, None], v_next, v)
        if bar is not None and k % 256 == 0:
            bar.update(k - bar.n)
    if bar is not None:
        bar.close()
    return BatchResult(
        final_q=measured, final_error=np.abs(measured - q_ref), final_u=u,
        final_u_nc=kernel.u_nc.copy(), diverged=~guard.active, stop_time=guard.stop_time,
        stop_reason=guard.stop_reason, wall_time=time.perf_counter() - start,
        setup_time=setup_time, steps=steps, **online.results(guard.active))


class _Payloads:
    """Each member's payload in force, and one model pool per payload variant."""

    def __init__(self, robot: Robot, members: Sequence[BatchMember], threads: int) -> None:
        self.robot = robot
        self.threads = max(1, int(threads))
        self.variants: list[Payload] = []
        self.pools: list[Any] = []
        self.schedules = [LoadSchedule(m.loads) for m in members]
        self.payload: list[Payload] = [() for _ in members]
        self.key = np.full(len(members), self._variant(()))
        self.next_change = min(s.next_time for s in self.schedules)

    def _variant(self, payload: Payload) -> int:
        if payload not in self.variants:
            variant = self.robot.copy()
            for link, mass in payload:
                variant.set_link_mass(link, mass)
            self.variants.append(payload)
            self.pools.append(pin.ModelPool(variant.model, self.threads))
        return self.variants.index(payload)

    def update(self, t: float, dt: float) -> None:
        """Apply the load changes that act from the period starting at ``t``."""
        if t + 1e-9 * dt < self.next_change:
            return
        for b, schedule in enumerate(self.schedules):
            for change in schedule.due(t, dt):
                self.payload[b] = (*[p for p in self.payload[b] if p[0] != change.link],
                                   (change.link, change.mass))
                self.key[b] = self._variant(self.payload[b])
        self.next_change = min(s.next_time for s in self.schedules)

    def _parallel(self, function: Any, q: np.ndarray, v: np.ndarray, third: np.ndarray,
                  out: np.ndarray) -> np.ndarray:
        """``function`` (abaInParallel or rneaInParallel) per payload group, into ``out``.

        Batches are N x d in C order, so their transposes are the d x N column-major
        blocks Pinocchio reads and writes without copies.
        """
        kinds = np.unique(self.key)
        if len(kinds) == 1:
            function(self.threads, self.pools[int(kinds[0])], q.T, v.T, third.T, out.T)
            return out
        for kind in kinds:
            rows = np.flatnonzero(self.key == kind)
            out[rows] = function(self.threads, self.pools[int(kind)], *(
                np.asfortranarray(x[rows].T) for x in (q, v, third))).T
        return out

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, out: np.ndarray) -> None:
        self._parallel(pin.abaInParallel, q, v, tau, out)

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        return self._parallel(pin.rneaInParallel, q, v, a, np.empty_like(q))


class _NoiseBlocks:
    """Each member's torque noise, drawn NOISE_BLOCK periods at a time from its own stream."""

    def __init__(self, members: Sequence[BatchMember], d: int) -> None:
        self.noises = [TorqueNoise(m.noise, seed=m.noise_seed) for m in members]
        self.generators = [n.generator() for n in self.noises]
        self.noisy = [j for j, n in enumerate(self.noises)
                      if np.any(np.asarray(n.amplitude) != 0)]
        self.block = np.zeros((NOISE_BLOCK, len(members), d))

    def row(self, k: int, steps: int) -> np.ndarray:
        """The disturbance of period k for every member [N m]."""
        if k % NOISE_BLOCK == 0:
            count = min(NOISE_BLOCK, steps - k)
            for j in self.noisy:
                self.block[:count, j] = self.noises[j].sample(
                    self.generators[j], (count, self.block.shape[2]))
        return self.block[k % NOISE_BLOCK]


class _Guard:
    """Which members are still running, and when and why the others stopped."""

    def __init__(self, size: int, names: list[str], *bounds: float) -> None:
        self.names = names
        self.active = np.ones(size, dtype=bool)
        self.stop_time = np.full(size, np.nan)
        self.stop_reason: list[str | None] = [None] * size

    def check(self, values: np.ndarray, what: str, bound: float, t: float) -> None:
        """Stop the active members whose ``values`` are non-finite or past ``bound``."""
        ok = np.isfinite(values).all(axis=1) & (np.abs(values) <= bound).all(axis=1)
        for b in np.flatnonzero(self.active & ~ok):
            self.stop_reason[b] = divergence_reason(values[b], bound, what, self.names, t)
            self.stop_time[b] = t
            self.active[b] = False


class _OnlineMetrics:
    """The metrics of :class:`BatchResult`, accumulated step by step over active members."""

    def __init__(self, initial_error: np.ndarray, steps: int, dt: float,
                 compute_e_u: bool) -> None:
        size = len(initial_error)
        self.dt, self.steps = dt, steps
        self.last_second = steps - min(steps, round(1.0 / dt))
        self.band = metrics.settling_band(initial_error)
        self.last_outside = np.zeros(size, dtype=int)
        self.sums = {name: np.zeros_like(initial_error)
                     for name in ("err2", "err2_last", "u_last")}
        self.effort = np.zeros(size)
        self.e_u = np.zeros(size) if compute_e_u else np.full(size, np.nan)
        self.counted = np.zeros(size)
        self.counted_last = np.zeros(size)

    def add(self, k: int, error: np.ndarray, u: np.ndarray, active: np.ndarray,
            u_rob: np.ndarray | None) -> None:
        """Step k's error phi [rad] and applied torque U [N m] (and U_Rob for E_U)."""
        live = active.astype(float)
        squared = live[:, None] * error * error
        self.sums["err2"] += squared
        self.counted += live
        self.effort += live * np.sum(u * u, axis=1)
        if k >= self.last_second:
            self.sums["err2_last"] += squared
            self.sums["u_last"] += live[:, None] * u
            self.counted_last += live
        outside = np.any(np.abs(error) > self.band, axis=1)
        self.last_outside = np.where(outside & active, k + 1, self.last_outside)
        if u_rob is not None:
            self.e_u += live * np.sum((u - u_rob) ** 2, axis=1)

    def results(self, active: np.ndarray) -> dict[str, np.ndarray]:
        """The metric fields of :class:`BatchResult`."""
        counted = np.maximum(self.counted, 1)[:, None]
        counted_last = np.maximum(self.counted_last, 1)[:, None]
        settled = np.where(active & (self.last_outside < self.steps),
                           self.last_outside * self.dt, np.nan)
        return {"rms_error": np.sqrt(self.sums["err2"] / counted),
                "rms_error_last_second": np.sqrt(self.sums["err2_last"] / counted_last),
                "settling_time": settled, "effort_rms": np.sqrt(self.effort / counted[:, 0]),
                "mean_u_last_second": self.sums["u_last"] / counted_last, "e_u": self.e_u}


def _progress_bar(steps: int, size: int, progress: bool) -> Any:
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=steps, desc=f"batch of {size}", unit="step", leave=False)


def _vector(value: Sequence[float], d: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (d,) or not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} must be {d} finite numbers, got {value!r}")
    return array
