"""The controllers of a loop's N arms, stepped together: (N, d) in, (N, d) out.

The paper's law runs batched: the arms that share its hidden size go through one
:class:`~rnc.control.neural.kernel.NeuralKernel` over them. Every other controller (and a
:class:`~rnc.control.controller.Controller` object given for an arm) is stepped arm by arm
with the same inputs a single run gives it. Either way an arm's torques are the same bits
alone or in a batch (the law has one form for one arm and a batch:
:mod:`rnc.control.neural.law`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..control.controller import Controller
from ..control.neural import NeuralConfig
from ..control.neural.backend import make_kernel
from ..control.neural.kernel import NeuralKernel
from ..exceptions import SingularJacobianError

#: What a stack is built from, per arm: a controller, or the law's constants (seeded).
ArmController = Controller | NeuralConfig


class ControllerStack:
    """The controllers of N arms.

    Args:
        controllers: one per arm: a :class:`Controller`, or a :class:`NeuralConfig`
            (with its seed) for the paper's law, batched with the others of its hidden
            size.
        dof: joints d.
        effort_limit: what the arms' controllers know of their actuators' torque limits,
            (N, d) [N m] (inf: none), or None (used by the batched law only: a
            :class:`Controller` object brings its own).

    Attributes:
        feedforward: the model-compensating part of the last torques, (N, d) [N m].
        lyapunov: each arm's Lyapunov value after the last step (NaN: none), (N,).
        failures: arms whose controller failed at the last step, with why.
    """

    def __init__(self, controllers: Sequence[ArmController], dof: int,
                 effort_limit: np.ndarray | None = None) -> None:
        size = len(controllers)
        self.size, self.dof = size, dof
        self.feedforward = np.zeros((size, dof))
        self.lyapunov = np.full(size, np.nan)
        self.failures: dict[int, str] = {}
        laws: dict[tuple[int, bool, str], list[int]] = {}
        self.each: list[tuple[int, Controller]] = []
        for b, controller in enumerate(controllers):
            if isinstance(controller, NeuralConfig):
                key = (controller.hidden, controller.anti_windup, controller.u_dot_source)
                laws.setdefault(key, []).append(b)
            else:
                self.each.append((b, controller))
        self.kernels: list[tuple[np.ndarray, NeuralKernel, np.ndarray | None]] = []
        for rows in laws.values():
            configs = [controllers[b] for b in rows]
            limit = None if effort_limit is None else np.array(effort_limit)[rows]
            kernel = make_kernel(dof, configs, strict=False,  # type: ignore[arg-type]
                                 effort_limit=limit)
            # Without damping J J^T can be singular: a single run reports that at once.
            undamped = np.array([c.damping <= 0.0 for c in configs])  # type: ignore[union-attr]
            # None when every member is damped: the step then skips the rank check.
            self.kernels.append((np.array(rows), kernel, undamped if undamped.any() else None))

    def step(self, t: float, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray,
             v_ref: np.ndarray, a_ref: np.ndarray, u_applied: np.ndarray | None,
             active: np.ndarray | None = None) -> np.ndarray:
        """Every arm's torque now, (N, d) [N m]; the arms in :attr:`failures` get NaN.

        Args:
            t: time [s].
            q: measured positions, (N, d) [rad].
            v: measured velocities, (N, d) [rad/s].
            q_ref: reference positions, (N, d) [rad].
            v_ref: reference velocities, (N, d) [rad/s].
            a_ref: reference accelerations, (N, d) [rad/s^2].
            u_applied: the torques applied over the previous period (None: first step).
            active: the arms still running (None: all); the others are not stepped.
        """
        self.failures = {}
        u = np.zeros((self.size, self.dof))
        for rows, kernel, undamped in self.kernels:
            if len(rows) < self.size:
                q_, v_, q_ref_, v_ref_ = q[rows], v[rows], q_ref[rows], v_ref[rows]
                applied = None if u_applied is None else u_applied[rows]
            else:
                q_, v_, q_ref_, v_ref_, applied = q, v, q_ref, v_ref, u_applied
            u[rows] = kernel.step(t, q_, v_, q_ref_, v_ref_, applied)
            self.feedforward[rows] = kernel.u_nc
            self.lyapunov[rows] = kernel.lyapunov
            if undamped is not None:
                lost = undamped & ~np.isfinite(kernel.dw2).all(axis=(1, 2))
                for b in rows[lost]:
                    self.failures[int(b)] = ("dU_NC/dW has lost rank (J J^T singular); set a "
                                             "damping > 0")
        for b, controller in self.each:
            if active is not None and not active[b]:
                continue
            try:
                u[b] = controller.step(t, q[b], v[b], q_ref[b], v_ref[b], a_ref[b],
                                       None if u_applied is None else u_applied[b])
            except SingularJacobianError as error:
                self.failures[b] = str(error)
                u[b] = np.nan
                continue
            self.feedforward[b] = controller.feedforward
            self.lyapunov[b] = controller.lyapunov
        return u
