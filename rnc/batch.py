"""N independent closed loops advanced together: Monte Carlo runs at a fraction of the cost.

The plants step through Pinocchio's ``ModelPool`` + ``abaInParallel`` (members grouped by
the payload in force, one pool per payload variant); the neural controller steps through
:class:`~rnc.controllers._neural_kernel.NeuralKernel`, vectorised across the batch. Each
member has its own seed, noise level, load changes, gains, initial weights and set-point;
all share the arm, the control period, the duration and the number of hidden neurons.
Members that diverge are frozen, masked out of the rest of the run and reported; they
cannot poison the others. Metrics are accumulated online, so memory does not grow with
the duration.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin

from .controllers._neural_kernel import NeuralKernel
from .controllers.neural import NeuralConfig, NeuralController
from .disturbances import LoadChange, TorqueNoise
from .exceptions import ConfigError
from .robot import Robot
from .simulation import divergence_reason

#: Noise draws generated per member at a time (the stream equals one draw per step).
NOISE_BLOCK = 1024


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
        settling_time: time after which every joint stays within 2 % of its initial error,
            NaN if never [s].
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

    def rows(self) -> list[dict[str, Any]]:
        """One JSON-ready dictionary per member."""
        out = []
        for b in range(len(self.diverged)):
            settling = float(self.settling_time[b])
            out.append({
                "diverged": bool(self.diverged[b]), "stop_reason": self.stop_reason[b],
                "max_final_error_rad": float(self.final_error[b].max()),
                "rms_error_rad": float(np.linalg.norm(self.rms_error[b])),
                "rms_error_last_second_rad": float(np.linalg.norm(
                    self.rms_error_last_second[b])),
                "settling_time_s": settling if np.isfinite(settling) else None,
                "effort_rms_N_m": float(self.effort_rms[b]),
                "E_U": float(self.e_u[b]) if np.isfinite(self.e_u[b]) else None,
            })
        return out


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
    hidden = {m.neural.hidden for m in members}
    if len(hidden) != 1:
        raise ConfigError(f"every member needs the same hidden size, got {sorted(hidden)}")
    start = time.perf_counter()
    n_members, d = len(members), robot.nv
    base = robot.copy()
    if gravity is not None:
        base.gravity = gravity
    variants = _Variants(base, threads)
    q = np.array([_vector(m.q0, d, "q0") for m in members])
    q_ref = np.array([_vector(m.q_ref, d, "q_ref") for m in members])
    v = np.zeros_like(q)
    zeros = np.zeros_like(q)
    controllers = [NeuralController(d, m.neural) for m in members]
    kernel = NeuralKernel(
        np.array([c.w1 for c in controllers]), np.array([c.w2 for c in controllers]),
        np.array([c.lambda1 for c in controllers]), np.array([c.lambda2 for c in controllers]),
        np.array([c.phi_gain for c in controllers]), [m.neural.psi for m in members],
        [m.neural.damping for m in members], [m.neural.u_dot_time_constant for m in members],
        [m.neural.x_dot_time_constant for m in members],
        [m.neural.u_dot_weight for m in members], strict=False)
    noises = [TorqueNoise(m.noise, seed=m.noise_seed) for m in members]
    generators = [n.generator() for n in noises]
    noisy = [j for j, n in enumerate(noises) if np.any(np.asarray(n.amplitude) != 0)]
    block = np.zeros((NOISE_BLOCK, n_members, d))
    pending = [sorted(m.loads, key=lambda c: c.time) for m in members]
    payload: list[tuple[tuple[str, float], ...]] = [() for _ in members]
    key = np.array([variants.key(p) for p in payload])
    steps = round(duration / dt) + 1
    last_second = steps - min(steps, round(1.0 / dt))
    active = np.ones(n_members, dtype=bool)
    stop_time = np.full(n_members, np.nan)
    stop_reason: list[str | None] = [None] * n_members
    band = None
    last_outside = np.zeros(n_members, dtype=int)
    sums = {name: np.zeros((n_members, d)) for name in ("err2", "err2_last", "u_last")}
    effort = np.zeros(n_members)
    e_u = np.zeros(n_members) if compute_e_u else np.full(n_members, np.nan)
    counted = np.zeros(n_members)
    counted_last = np.zeros(n_members)
    u = np.zeros_like(q)
    measured = q
    acceleration = np.zeros_like(q)  # C order: its .T is the (d, N) column-major block
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=f"batch of {n_members}", unit="step", leave=False)
    setup_time = time.perf_counter() - start
    next_change = min((p[0].time for p in pending if p), default=np.inf)
    for k in range(steps):
        t = k * dt
        if t + 1e-9 * dt >= next_change:
            for b in range(n_members):
                while pending[b] and pending[b][0].time <= t + 1e-9 * dt:
                    change = pending[b].pop(0)
                    payload[b] = (*[p for p in payload[b] if p[0] != change.link],
                                  (change.link, change.mass))
                    key[b] = variants.key(payload[b])
            next_change = min((p[0].time for p in pending if p), default=np.inf)
        if k % NOISE_BLOCK == 0:
            count = min(NOISE_BLOCK, steps - k)
            for j in noisy:
                block[:count, j] = noises[j].sample(generators[j], (count, d))
        noise = block[k % NOISE_BLOCK]
        measured = q
        u = kernel.step(t, q, v, q_ref, zeros)
        bad = active & ~(np.isfinite(u).all(axis=1) & (np.abs(u) <= max_torque).all(axis=1))
        _stop(bad, active, stop_time, stop_reason, t, "torque U", u, max_torque,
              robot.joint_names)
        u_applied = np.where(active[:, None], u, 0.0)
        tau = u_applied + noise
        variants.aba(key, q, v, tau, acceleration)
        error = q - q_ref
        if band is None:
            initial = np.abs(error)
            scale = np.where(initial > 1e-9, initial, initial.max(axis=1, keepdims=True))
            band = 0.02 * np.maximum(scale, 1e-12)
        live = active.astype(float)
        sums["err2"] += live[:, None] * error * error
        counted += live
        effort += live * np.sum(u_applied * u_applied, axis=1)
        if k >= last_second:
            sums["err2_last"] += live[:, None] * error * error
            sums["u_last"] += live[:, None] * u_applied
            counted_last += live
        outside = np.any(np.abs(error) > band, axis=1)
        last_outside = np.where(outside & active, k + 1, last_outside)
        if compute_e_u:
            u_rob = variants.rnea(key, q, v, acceleration) - noise
            e_u += live * np.sum((u_applied - u_rob) ** 2, axis=1)
        v_next = v + dt * acceleration
        q_next = q + dt * v_next
        for name, state, bound in (("position q", q_next, max_position),
                                   ("velocity v", v_next, max_velocity)):
            bad = active & ~(np.isfinite(state).all(axis=1)
                             & (np.abs(state) <= bound).all(axis=1))
            _stop(bad, active, stop_time, stop_reason, t + dt, name, state, bound,
                  robot.joint_names)
        # Diverged members keep their last finite state: nothing of theirs spreads.
        q = np.where(active[:, None], q_next, q)
        v = np.where(active[:, None], v_next, v)
        if bar is not None and k % 256 == 0:
            bar.update(k - bar.n)
    if bar is not None:
        bar.close()
    counted = np.maximum(counted, 1)
    counted_last = np.maximum(counted_last, 1)
    settled = np.where(last_outside < steps, last_outside * dt, np.nan)
    settled = np.where(active, settled, np.nan)
    return BatchResult(
        final_q=measured, final_error=np.abs(measured - q_ref),
        rms_error=np.sqrt(sums["err2"] / counted[:, None]),
        rms_error_last_second=np.sqrt(sums["err2_last"] / counted_last[:, None]),
        settling_time=settled, effort_rms=np.sqrt(effort / counted),
        mean_u_last_second=sums["u_last"] / counted_last[:, None], final_u=u,
        final_u_nc=kernel.u_nc.copy(), e_u=e_u, diverged=~active, stop_time=stop_time,
        stop_reason=stop_reason, wall_time=time.perf_counter() - start,
        setup_time=setup_time, steps=steps)


class _Variants:
    """One model pool per payload variant, created on first use."""

    def __init__(self, robot: Robot, threads: int) -> None:
        self.robot = robot
        self.threads = max(1, int(threads))
        self.payloads: list[tuple[tuple[str, float], ...]] = []
        self.pools: list[Any] = []

    def key(self, payload: tuple[tuple[str, float], ...]) -> int:
        if payload not in self.payloads:
            variant = self.robot.copy()
            for link, mass in payload:
                variant.set_link_mass(link, mass)
            self.payloads.append(payload)
            self.pools.append(pin.ModelPool(variant.model, self.threads))
        return self.payloads.index(payload)

    def _each(self, key: np.ndarray) -> list[tuple[int, np.ndarray | None]]:
        kinds = np.unique(key)
        if len(kinds) == 1:
            return [(int(kinds[0]), None)]
        return [(int(kind), np.flatnonzero(key == kind)) for kind in kinds]

    def _parallel(self, function: Any, key: np.ndarray, q: np.ndarray, v: np.ndarray,
                  third: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``function`` (abaInParallel or rneaInParallel) per payload group, into ``out``.

        Batches are N x d in C order, so their transposes are the d x N column-major
        blocks Pinocchio reads and writes without copies.
        """
        for kind, rows in self._each(key):
            pool = self.pools[kind]
            if rows is None:
                function(self.threads, pool, q.T, v.T, third.T, out.T)
            else:
                out[rows] = function(self.threads, pool, *(
                    np.asfortranarray(x[rows].T) for x in (q, v, third))).T
        return out

    def aba(self, key: np.ndarray, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
            out: np.ndarray) -> None:
        self._parallel(pin.abaInParallel, key, q, v, tau, out)

    def rnea(self, key: np.ndarray, q: np.ndarray, v: np.ndarray,
             a: np.ndarray) -> np.ndarray:
        return self._parallel(pin.rneaInParallel, key, q, v, a, np.empty_like(q))


def _stop(bad: np.ndarray, active: np.ndarray, stop_time: np.ndarray,
          stop_reason: list[str | None], t: float, what: str, values: np.ndarray,
          bound: float, names: list[str]) -> None:
    for b in np.flatnonzero(bad):
        stop_reason[b] = divergence_reason(values[b], bound, what, names, t)
        stop_time[b] = t
        active[b] = False


def _vector(value: Sequence[float], d: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (d,) or not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} must be {d} finite numbers, got {value!r}")
    return array


def members_for_seeds(q0: Sequence[float], q_ref: Sequence[float], seeds: Sequence[int],
                      neural: NeuralConfig | None = None, **kwargs: Any) -> list[BatchMember]:
    """Members differing only by seed, with the same derivation as single runs."""
    from .scenarios import seeds as derive

    members = []
    for seed in seeds:
        noise_seed, weight_seed = derive(seed)
        members.append(BatchMember(tuple(q0), tuple(q_ref),
                                   replace(neural or NeuralConfig(), seed=weight_seed),
                                   noise_seed=noise_seed, **kwargs))
    return members
