"""The neural control law for a batch of N independent arms at once (numpy only).

Same maths as the straightforward route of :mod:`rnc.controllers.neural`
(``network_jacobians`` and ``pseudo_inverse``), restructured so that nothing of size
d x (m n + m d) is ever formed:

- dU_NC/dW2 is h (x) I, and dU_NC/dW1 = (W2^T S) (x) X^T with S = diag(1 - h^2), so
  J J^T = |h|^2 I + |X|^2 (W2^T S)(W2^T S)^T, a d x d matrix with a rank-m update;
- (J J^T + lambda I)^-1 r is solved through Woodbury with an m x m system when m < d
  (a scalar division for the paper's m = 1), else with the d x d system;
- J^T y splits back into dW1 = X (s * (W2 y))^T and dW2 = h y^T.

Arrays carry the batch first: q is N x d, W1 is N x n x m, gains are N x d x d.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def _mv(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """Batched matrix-vector product: (N, a, b) @ (N, b) -> (N, a)."""
    return np.matmul(matrix, vector[..., None])[..., 0]


class NeuralKernel:
    """State and step of the law for N arms sharing d joints and m hidden neurons.

    Args:
        w1: initial hidden weights, N x n x m.
        w2: initial output weights, N x m x d.
        lambda1: velocity gains, N x d x d.
        lambda2: position gains, N x d x d.
        phi_gain: Gamma, N x d x d.
        psi: learning gains, N.
        damping: pseudo-inverse damping, N.
        u_dot_time_constant: U_dot low-pass constants [s], N.
        x_dot_time_constant: X_dot low-pass constants [s], N.
        u_dot_weight: beta, N.
        strict: raise on a singular J J^T (one arm); False gives that member NaN torques
            instead, so that a batch can mask it out and go on.
    """

    def __init__(self, w1: np.ndarray, w2: np.ndarray, lambda1: np.ndarray,
                 lambda2: np.ndarray, phi_gain: np.ndarray, psi: ArrayLike,
                 damping: ArrayLike, u_dot_time_constant: ArrayLike,
                 x_dot_time_constant: ArrayLike, u_dot_weight: ArrayLike,
                 strict: bool = True) -> None:
        self.strict = strict
        self.w1 = np.array(w1, dtype=float)
        self.w2 = np.array(w2, dtype=float)
        self.size, self.n, self.m = self.w1.shape
        self.d = self.w2.shape[2]
        self.lambda1 = np.asarray(lambda1, dtype=float)
        self.lambda2 = np.asarray(lambda2, dtype=float)
        self.phi_gain = np.asarray(phi_gain, dtype=float)
        self.phi_gain_inv = np.linalg.inv(self.phi_gain)
        self.psi = np.asarray(psi, dtype=float)[:, None]
        self.damping = np.asarray(damping, dtype=float)
        self.tau_u = np.asarray(u_dot_time_constant, dtype=float)[:, None]
        self.tau_x = np.asarray(x_dot_time_constant, dtype=float)[:, None]
        self.beta = np.asarray(u_dot_weight, dtype=float)[:, None]
        self.dw1 = np.zeros_like(self.w1)
        self.dw2 = np.zeros_like(self.w2)
        self.u_prev = np.zeros((self.size, self.d))
        self.x_prev = np.zeros((self.size, self.n))
        self.u_dot = np.zeros((self.size, self.d))
        self.x_dot = np.zeros((self.size, self.n))
        self.u_nc = np.zeros((self.size, self.d))
        self.lyapunov = np.full(self.size, np.nan)
        self.t_prev: float | None = None

    def step(self, t: float, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray,
             v_ref: np.ndarray) -> np.ndarray:
        """One control step for every member; returns U, N x d [N m].

        Raises:
            np.linalg.LinAlgError: J J^T + damping I is singular for some member (only
                when ``strict``).
        """
        x = np.concatenate([q, v], axis=1)
        first = self.t_prev is None
        if not first:
            dt = t - self.t_prev  # type: ignore[operator]
            self.w1 += dt * self.dw1
            self.w2 += dt * self.dw2
        h = np.tanh(np.matmul(x[:, None, :], self.w1)[:, 0, :])  # N x m
        u_nc = np.matmul(h[:, None, :], self.w2)[:, 0, :]  # eq. 8
        phi = q - q_ref
        e = -_mv(self.lambda2, phi) - _mv(self.lambda1, v - v_ref)
        u = u_nc + e  # eq. 5
        if not first:
            alpha_u = dt / (self.tau_u + dt)
            alpha_x = dt / (self.tau_x + dt)
            self.u_dot += alpha_u * ((u - self.u_prev) / dt - self.u_dot)
            self.x_dot += alpha_x * ((x - self.x_prev) / dt - self.x_dot)
        slope = 1.0 - h * h
        # dU_NC/dX X_dot = W2^T (s * (W1^T X_dot)).
        jx_xdot = np.matmul((slope * np.matmul(self.x_dot[:, None, :], self.w1)[:, 0, :])
                            [:, None, :], self.w2)[:, 0, :]
        rhs = (self.beta * self.u_dot + self.psi * e - jx_xdot
               - _mv(self.phi_gain, phi))  # eq. 18, in brackets
        y = self._solve(h, slope, x, rhs)
        self.dw1 = x[:, :, None] * (slope * _mv(self.w2, y))[:, None, :]
        self.dw2 = h[:, :, None] * y[:, None, :]
        self.lyapunov = 0.5 * (np.einsum("bi,bij,bj->b", e, self.phi_gain_inv, e)
                               + np.einsum("bi,bij,bj->b", phi, self.lambda1, phi))
        self.t_prev, self.u_prev, self.x_prev, self.u_nc = t, u, x, u_nc
        return u

    def _solve(self, h: np.ndarray, slope: np.ndarray, x: np.ndarray,
               rhs: np.ndarray) -> np.ndarray:
        """Solve (J J^T + damping I) y = rhs, J J^T = |h|^2 I + |X|^2 B B^T, B = W2^T S."""
        a = np.sum(h * h, axis=1) + self.damping  # N
        c = np.sum(x * x, axis=1)  # N
        b = np.transpose(self.w2, (0, 2, 1)) * slope[:, None, :]  # N x d x m
        if self.m < self.d:
            # With a = 0 (h = 0, no damping), J J^T = c B B^T has rank m < d.
            if np.any(a == 0.0):
                if self.strict:
                    raise np.linalg.LinAlgError("J J^T is singular")
                a = np.where(a == 0.0, np.nan, a)
            # Woodbury: (aI + c B B^T)^-1 r = (r - c B (aI_m + c B^T B)^-1 B^T r) / a.
            btr = np.matmul(rhs[:, None, :], b)[:, 0, :]  # N x m
            if self.m == 1:
                z = (btr[:, 0] / (a + c * np.sum(b[:, :, 0] ** 2, axis=1)))[:, None]
            else:
                small = a[:, None, None] * np.eye(self.m) + c[:, None, None] * np.matmul(
                    np.transpose(b, (0, 2, 1)), b)
                z = np.linalg.solve(small, btr[..., None])[..., 0]
            return (rhs - c[:, None] * _mv(b, z)) / a[:, None]
        gram = a[:, None, None] * np.eye(self.d) + c[:, None, None] * np.matmul(
            b, np.transpose(b, (0, 2, 1)))
        try:
            return np.linalg.solve(gram, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            if self.strict:
                raise
            out = np.full_like(rhs, np.nan)
            for member in range(self.size):
                try:
                    out[member] = np.linalg.solve(gram[member], rhs[member])
                except np.linalg.LinAlgError:
                    pass  # stays NaN: the batch masks this member out
            return out
