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

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """See :meth:`Reference.__call__`."""
        q = np.asarray(self.target, dtype=float)
        return q, np.zeros_like(q), np.zeros_like(q)


def step_reference(target: Sequence[float]) -> StepReference:
    """A :class:`StepReference` to ``target`` [rad]."""
    return StepReference(tuple(float(x) for x in target))
