"""References: the desired joint motion (q_ref, v_ref, a_ref) at any time."""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .exceptions import ConfigError


class Reference(abc.ABC):
    """A desired joint trajectory."""

    @abc.abstractmethod
    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired positions [rad], velocities [rad/s] and accelerations [rad/s^2] at t [s]."""


@dataclass(frozen=True)
class StepReference(Reference):
    """A set-point held from t = 0, the paper's case: q_ref constant, v_ref = a_ref = 0.

    Attributes:
        target: the set-point theta_ref [rad].
    """

    target: tuple[float, ...]

    def __post_init__(self) -> None:
        target = np.asarray(self.target, dtype=float)
        if target.ndim != 1 or not np.all(np.isfinite(target)):
            raise ConfigError(f"target must be finite joint positions [rad], got {self.target}")
        # Built once: the loop calls this every control period. Read-only, so shared safely.
        zeros = np.zeros_like(target)
        for array in (target, zeros):
            array.flags.writeable = False
        object.__setattr__(self, "_values", (target, zeros, zeros))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """See :meth:`Reference.__call__` (the arrays are read-only)."""
        return self._values  # type: ignore[attr-defined]


def step_reference(target: Sequence[float]) -> StepReference:
    """A :class:`StepReference` to ``target`` [rad]."""
    return StepReference(tuple(float(x) for x in target))


def _vector(value: tuple[float, ...], name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim != 1 or not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} must be finite joint values, got {value}")
    return array


@dataclass(frozen=True)
class QuinticReference(Reference):
    """A point-to-point move with zero velocity and acceleration at both ends.

    q_ref = start + (goal - start) s(u), s(u) = 10 u^3 - 15 u^4 + 6 u^5, u = (t - t0) / T
    clipped to [0, 1].

    Attributes:
        start: positions at t0 [rad].
        goal: positions from t0 + T on [rad].
        move_time: T [s], > 0.
        t0: start of the move [s].
    """

    start: tuple[float, ...]
    goal: tuple[float, ...]
    move_time: float
    t0: float = 0.0

    def __post_init__(self) -> None:
        if _vector(self.start, "start").shape != _vector(self.goal, "goal").shape:
            raise ConfigError("start and goal must have the same length")
        if not (np.isfinite(self.move_time) and self.move_time > 0.0):
            raise ConfigError(f"move_time must be > 0 [s], got {self.move_time}")

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """See :meth:`Reference.__call__`."""
        start, delta = np.asarray(self.start), np.asarray(self.goal) - np.asarray(self.start)
        u = min(max((t - self.t0) / self.move_time, 0.0), 1.0)
        moving = 0.0 < (t - self.t0) < self.move_time
        s = u**3 * (10 - 15 * u + 6 * u * u)
        ds = 30 * u**2 * (1 - u) ** 2 / self.move_time if moving else 0.0
        dds = 60 * u * (1 - u) * (1 - 2 * u) / self.move_time**2 if moving else 0.0
        return start + s * delta, ds * delta, dds * delta


@dataclass(frozen=True)
class SineReference(Reference):
    """A sinusoid per joint: q_ref = center + amplitude sin(2 pi f t + phase).

    Attributes:
        center: mean positions [rad].
        amplitude: amplitudes [rad].
        frequency: frequency f [Hz] (one for all joints).
        phase: phase [rad] (one for all joints).
    """

    center: tuple[float, ...]
    amplitude: tuple[float, ...]
    frequency: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        if _vector(self.center, "center").shape != _vector(self.amplitude, "amplitude").shape:
            raise ConfigError("center and amplitude must have the same length")
        if not (np.isfinite(self.frequency) and self.frequency > 0.0):
            raise ConfigError(f"frequency must be > 0 [Hz], got {self.frequency}")

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """See :meth:`Reference.__call__`."""
        w = 2 * np.pi * self.frequency
        amplitude = np.asarray(self.amplitude)
        angle = w * t + self.phase
        return (np.asarray(self.center) + amplitude * np.sin(angle),
                amplitude * w * np.cos(angle), -amplitude * w * w * np.sin(angle))
