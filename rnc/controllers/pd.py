"""PD: the visco-elastic term alone, the neural controller's baseline (numpy only)."""

from __future__ import annotations

import numpy as np

from .controller import Controller
from .gains import gain_matrix


class PDController(Controller):
    """U = -Kp (q - q_ref) - Kd (v - v_ref).

    Args:
        dof: number of joints.
        kp: position gain [N m/rad]: a scalar, one value per joint, or a d x d matrix.
        kd: velocity gain [N m s/rad], shaped like ``kp``.
    """

    def __init__(self, dof: int, kp: float | np.ndarray = 50.0,
                 kd: float | np.ndarray = 15.0) -> None:
        self.dof = dof
        self.kp = gain_matrix(kp, dof, "kp")
        self.kd = gain_matrix(kd, dof, "kd")

    def step(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray | None = None,
    ) -> np.ndarray:
        """See :meth:`Controller.step`."""
        q, v, q_ref, v_ref = self._inputs(q=q, v=v, q_ref=q_ref, v_ref=v_ref)
        return -self.kp @ (q - q_ref) - self.kd @ (v - v_ref)
