"""Controller: the interface every controller implements (numpy only)."""

from __future__ import annotations

import abc
import math

import numpy as np

from ..exceptions import ConfigError

#: A joint-space vector (length dof) [rad, rad/s, rad/s^2 or N m].
Vec = np.ndarray


def effort_limit_vector(limit: float | np.ndarray | None, dof: int) -> np.ndarray | None:
    """Actuator torque limits as dof values [N m] (inf: none), or None when not known.

    Raises:
        ConfigError: wrong length, or a limit not > 0.
    """
    if limit is None:
        return None
    array = np.asarray(limit, dtype=float)
    if array.ndim == 0:
        array = np.full(dof, float(array))
    if array.shape != (dof,) or not np.all(array > 0.0):
        raise ConfigError(f"effort_limit must be {dof} values > 0 [N m] (inf: none), "
                          f"got {limit!r}")
    return array


class Controller(abc.ABC):
    """A joint-torque controller called once per control period.

    A controller sees only what a real robot's computer sees: the time, the measured joint
    positions and velocities, the reference, and the torque its actuators applied over the
    previous period (a drive measures it). It may know its actuators' effort limits
    (actuator data, not a model) and then never commands beyond them. Model-based
    baselines may hold a model of their own; the neural controller holds none.

    Attributes:
        dof: number of actuated joints.
        effort_limit: the actuators' torque limits [N m] (inf: none), or None if unknown.
    """

    dof: int
    effort_limit: np.ndarray | None = None

    def step(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray | None = None,
        u_applied: np.ndarray | None = None,
    ) -> np.ndarray:
        """Compute the torque to command now: the inputs checked, then :meth:`torque`.

        Args:
            t: time [s].
            q: measured joint positions [rad].
            v: measured joint velocities [rad/s].
            q_ref: reference positions [rad].
            v_ref: reference velocities [rad/s].
            a_ref: reference accelerations [rad/s^2] (None: zero), for controllers that
                use them.
            u_applied: the torque the actuators applied over the previous period [N m]
                (None: not measured, or the first step).

        Returns:
            The joint torques U [N m], within :attr:`effort_limit` when it is known.

        Raises:
            ConfigError: a vector has the wrong length or a non-finite entry.
        """
        if u_applied is None:
            q, v, q_ref, v_ref, a_ref = self._inputs(q=q, v=v, q_ref=q_ref, v_ref=v_ref,
                                                     a_ref=a_ref)
        else:
            q, v, q_ref, v_ref, a_ref, u_applied = self._inputs(
                q=q, v=v, q_ref=q_ref, v_ref=v_ref, a_ref=a_ref, u_applied=u_applied)
        u = self.torque(float(t), q, v, q_ref, v_ref, a_ref, u_applied)
        limit = self.effort_limit
        if limit is not None:
            u = np.minimum(np.maximum(u, -limit), limit)
        return u

    @abc.abstractmethod
    def torque(self, t: float, q: Vec, v: Vec, q_ref: Vec, v_ref: Vec, a_ref: Vec,
               u_applied: Vec | None) -> Vec:
        """The controller's law, on inputs :meth:`step` has checked (float arrays of dof)."""

    def _inputs(self, **values: np.ndarray | None) -> list[np.ndarray]:
        """The step's vectors as float arrays, checked (:func:`check_vectors`)."""
        return check_vectors(self.dof, **values)

    def reset(self) -> None:  # noqa: B027 (optional hook: stateless controllers need nothing)
        """Forget all state, as before the first step."""

    @property
    def feedforward(self) -> np.ndarray:
        """The model-compensating part of the last torque [N m] (U_NC for the neural one)."""
        return np.zeros(self.dof)

    @property
    def lyapunov(self) -> float:
        """The controller's Lyapunov value after the last step, NaN where it has none."""
        return float("nan")


def check_vectors(dof: int, **values: np.ndarray | None) -> list[np.ndarray]:
    """Joint vectors as float arrays of ``dof`` finite values (None: zeros, unchecked).

    The one check of a controller's inputs and of a plant's torque.

    Raises:
        ConfigError: naming the vector with the wrong length or a non-finite entry.
    """
    arrays = []
    total = 0.0
    for name, value in values.items():
        if value is None:  # an optional input not given: zeros, nothing to check
            arrays.append(np.zeros(dof))
            continue
        array = np.asarray(value, dtype=float)
        if array.shape != (dof,):
            raise ConfigError(f"{name} must have {dof} values, got shape {array.shape}")
        # A Python sum of the list: on a few joints six times cheaper than ndarray.sum,
        # and this runs on every input of every control period.
        total += sum(array.tolist())
        arrays.append(array)
    # One sum is finite exactly when no entry is NaN or infinite (or it overflows).
    if not math.isfinite(total):
        for name, array in zip(values, arrays, strict=True):
            if not np.all(np.isfinite(array)):
                raise ConfigError(f"{name} must be finite, got {array}")
    return arrays
