"""NeuralKernel: the law's state and one control step, for one arm or a batch (numpy only).

The step composes the functions of :mod:`~rnc.controllers.neural.law` in the paper's
order; :class:`~rnc.controllers.neural.controller.NeuralController` runs it for one arm
(arrays without a batch dimension) and :mod:`rnc.batch` for N arms at once (batch first).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ...exceptions import ConfigError, SingularJacobianError
from ..gains import gain_matrix
from .config import NeuralConfig
from .law import (
    control_torque,
    input_sensitivity,
    law_bracket,
    low_pass,
    lyapunov,
    network_output,
    weight_rate,
)


class NeuralKernel:
    """The weights, the derivative estimates and the step of the law.

    Each step integrates the weights over the interval since the previous step (explicit
    Euler with the measured interval), computes U_NC and U from the new weights (eqs. 8, 5),
    updates the U_dot and X_dot estimates, and evaluates W_dot (eqs. 16, 18, 19) for the
    next interval.

    Args:
        w1: initial hidden weights, (..., n, m).
        w2: initial output weights, (..., m, d).
        lambda1: velocity gains Lambda1, (..., d, d) [N m s/rad].
        lambda2: position gains Lambda2, (..., d, d) [N m/rad].
        phi_gain: Gamma, (..., d, d).
        psi: learning gains psi, (...) [1/s].
        damping: pseudo-inverse damping, (...).
        u_dot_time_constant: U_dot low-pass constants, (...) [s].
        x_dot_time_constant: X_dot low-pass constants, (...) [s].
        u_dot_weight: beta, (...).
        effort_limit: the actuators' torque limits, (..., d) [N m] (inf: none), or None.
        anti_windup: the law sees the torque applied (see :class:`NeuralConfig`).
        strict: raise :class:`SingularJacobianError` when J J^T + damping I is singular;
            False gives that arm NaN torques at the next step instead, so that a batch can
            mask it out and go on.

    Attributes:
        w1, w2: the weights now.
        u_nc: U_NC of the last step [N m].
        lyapunov: V of eq. 9 at the last step.
    """

    def __init__(self, w1: np.ndarray, w2: np.ndarray, *, lambda1: ArrayLike,
                 lambda2: ArrayLike, phi_gain: ArrayLike, psi: ArrayLike, damping: ArrayLike,
                 u_dot_time_constant: ArrayLike, x_dot_time_constant: ArrayLike,
                 u_dot_weight: ArrayLike, effort_limit: np.ndarray | None = None,
                 anti_windup: bool = True, strict: bool = True) -> None:
        self.w1 = np.array(w1, dtype=float)
        self.w2 = np.array(w2, dtype=float)
        self.lambda1 = np.asarray(lambda1, dtype=float)
        self.lambda2 = np.asarray(lambda2, dtype=float)
        self.phi_gain = np.asarray(phi_gain, dtype=float)
        self.phi_gain_inv = np.linalg.inv(self.phi_gain)
        self.psi = _per_arm(psi)
        self.beta = _per_arm(u_dot_weight)
        self.tau_u = _per_arm(u_dot_time_constant)
        self.tau_x = _per_arm(x_dot_time_constant)
        self.damping = _per_arm(damping, vector=False)
        self.effort_limit = effort_limit
        self.anti_windup = anti_windup
        # J J^T + damping I can only be singular without damping: check only then.
        self._check_rank = strict and not np.all(np.asarray(self.damping) > 0.0)
        d = self.w2.shape[-1]
        batch = self.w1.shape[:-2]
        self.dw1 = np.zeros_like(self.w1)
        self.dw2 = np.zeros_like(self.w2)
        self.u_prev = np.zeros((*batch, d))
        self.x_prev = np.zeros((*batch, 2 * d))
        self.u_dot = np.zeros((*batch, d))
        self.x_dot = np.zeros((*batch, 2 * d))
        self.u_nc = np.zeros((*batch, d))
        self.lyapunov = np.full(batch, np.nan)
        self.t_prev: float | None = None

    @classmethod
    def from_configs(cls, dof: int, configs: NeuralConfig | Sequence[NeuralConfig],
                     strict: bool = True, effort_limit: np.ndarray | None = None
                     ) -> NeuralKernel:
        """The kernel of one arm (one config) or of a batch (a sequence, batch first).

        Args:
            dof: joints d.
            configs: one arm's constants, or each member's.
            strict: see the class.
            effort_limit: the actuators' torque limits, (d,) or (N, d) [N m], or None.

        Raises:
            ConfigError: bad gains, or a batch whose members differ in hidden size or in
                anti-windup.
        """
        single = isinstance(configs, NeuralConfig)
        batch: list[NeuralConfig] = [configs] if isinstance(configs, NeuralConfig) else [
            *configs]
        for name in ("hidden", "anti_windup"):
            values = {getattr(c, name) for c in batch}
            if len(values) != 1:
                raise ConfigError(f"every member needs the same {name}, got {sorted(values)}")
        weights = [c.initial_weights(dof) for c in batch]
        fields = {
            "w1": [w[0] for w in weights], "w2": [w[1] for w in weights],
            **{name: [gain_matrix(getattr(c, name), dof, name) for c in batch]
               for name in ("lambda1", "lambda2", "phi_gain")},
            **{name: [getattr(c, name) for c in batch]
               for name in ("psi", "damping", "u_dot_time_constant", "x_dot_time_constant",
                            "u_dot_weight")},
        }
        arrays = {name: np.array(values[0] if single else values, dtype=float)
                  for name, values in fields.items()}
        return cls(arrays.pop("w1"), arrays.pop("w2"), strict=strict,
                   effort_limit=effort_limit, anti_windup=batch[0].anti_windup, **arrays)

    def step(self, t: float, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray,
             v_ref: np.ndarray, u_applied: np.ndarray | None = None) -> np.ndarray:
        """One control step; returns U [N m], shaped like q, within the effort limits.

        ``u_applied`` is the torque the actuators applied over the previous period, as
        measured (None: as this kernel commanded it).

        Raises:
            ConfigError: t did not increase since the previous step.
            SingularJacobianError: J J^T is singular (``strict`` only).
        """
        x = np.concatenate((q, v), axis=-1)
        first = self.t_prev is None
        if not first:
            dt = t - self.t_prev  # type: ignore[operator]
            if not dt > 0.0:
                raise ConfigError(f"time must increase between steps: {self.t_prev} -> {t}")
            self.w1 += dt * self.dw1
            self.w2 += dt * self.dw2
        u_nc, h = network_output(self.w1, self.w2, x)
        phi = q - q_ref
        u, e = control_torque(u_nc, self.lambda1, self.lambda2, phi, v - v_ref)
        command = u if self.effort_limit is None else np.minimum(
            np.maximum(u, -self.effort_limit), self.effort_limit)
        previous = self.u_prev
        if self.anti_windup:
            # The law sees what the actuators apply (eq. 18's e and the U_dot estimate);
            # e is recomputed only where the command saturated, so that an unsaturated run
            # is the paper's law to the last bit.
            if self.effort_limit is not None:
                saturated = command != u
                if saturated.any():
                    u, e = command, np.where(saturated, command - u_nc, e)
            if u_applied is not None:
                previous = u_applied
        if not first:
            self.u_dot = low_pass(self.u_dot, (u - previous) / dt, dt, self.tau_u)
            self.x_dot = low_pass(self.x_dot, (x - self.x_prev) / dt, dt, self.tau_x)
        slope = 1.0 - h * h
        bracket = law_bracket(
            self.u_dot, e, input_sensitivity(self.w1, self.w2, slope, self.x_dot), phi,
            beta=self.beta, psi=self.psi, phi_gain=self.phi_gain)
        self.dw1, self.dw2 = weight_rate(x, h, slope, self.w2, bracket, self.damping)
        if self._check_rank and not np.isfinite(self.dw2).all():
            raise SingularJacobianError(
                "dU_NC/dW has lost rank (J J^T singular); set a damping > 0")
        self.lyapunov = lyapunov(e, phi, self.phi_gain_inv, self.lambda1)
        self.t_prev, self.u_prev, self.x_prev, self.u_nc = t, u, x, u_nc
        return command


def _per_arm(value: ArrayLike, vector: bool = True) -> float | np.ndarray:
    """A per-arm scalar: a float for one arm, (N, 1) or (N,) for a batch.

    (N, 1) multiplies per-joint vectors (``vector``); (N,) stays per arm.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return float(array)
    return array[..., None] if vector else array
