"""The paper's robust neural controller, blind to the model (numpy and the standard library only).

U = U_NC - Lambda2 phi - Lambda1 phi_dot (eq. 5), U_NC = W2^T tanh(W1^T X) (eq. 8), with
X = (q, v), and the weights tuned online by the Lyapunov-derived law (eq. 18) through the
pseudo-inverse of dU_NC/dW (eq. 19). The controller sees measured joint positions and
velocities, the reference, and the torques it applied itself; it never sees a model.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..exceptions import ConfigError, RncError
from ._gains import GainLike, gain_matrix
from .controller import Controller


class SingularJacobianError(RncError, ArithmeticError):
    """dU_NC/dW (dU_NC/dW)^T is singular and the pseudo-inverse has no damping."""


@dataclass(frozen=True)
class NeuralConfig:
    """Every constant of the neural control law, with the paper's values where it gives them.

    Attributes:
        lambda1: velocity gain Lambda1 of eq. 5 [N m s/rad] (paper: 15); a scalar, one value
            per joint or a symmetric positive-definite matrix.
        lambda2: position gain Lambda2 of eq. 5 [N m/rad] (paper: 50), shaped like lambda1.
        psi: learning-law gain psi of eq. 13 [1/s] (paper: 2).
        phi_gain: weight Gamma of phi in the law [N m/(rad s)]; 1 is the paper's eq. 18.
            Deriving the law from V = e^T Gamma^-1 e / 2 + phi^T Lambda1 phi / 2 gives
            "- Gamma phi" with the same V_dot <= 0 argument.
        hidden: number m of hidden neurons (paper: 1).
        weight_scale: standard deviation of the initial weights (this project's choice).
        seed: seed of the initial weights.
        damping: lambda in the damped pseudo-inverse J^T (J J^T + lambda I)^-1 [N^2 m^2 per
            unit weight^2]; 0 is eq. 19 exactly. With m = 1, J J^T loses rank whenever the one
            hidden output crosses 0; with a 20 ms U_dot filter the undamped law diverged under
            the paper's hard noise, and 1e-2 left a 4e-2 rad error (measured: see README).
            1e-3 is the default.
        u_dot_time_constant: time constant of the first-order low-pass on the backward
            difference that estimates U_dot [s]. 0 is the literal estimate
            (U_k - U_{k-1}) / dt, which diverges at every period from 1 ms to 50 us
            (measured: see README); 0.05 s is the default, the best of 0.02, 0.05 and 0.1 s
            over 12 seeds of the three paper cases.
        x_dot_time_constant: the same for the estimate of X_dot [s]; 0 is the backward
            difference (X_k - X_{k-1}) / dt.
        u_dot_weight: factor beta on the U_dot estimate in the law; 1 is the paper.
    """

    lambda1: GainLike = 15.0
    lambda2: GainLike = 50.0
    psi: float = 2.0
    phi_gain: GainLike = 1.0
    hidden: int = 1
    weight_scale: float = 0.1
    seed: int = 0
    damping: float = 1e-3
    u_dot_time_constant: float = 0.05
    x_dot_time_constant: float = 0.0
    u_dot_weight: float = 1.0

    def __post_init__(self) -> None:
        for name in ("psi", "weight_scale"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ConfigError(f"{name} must be > 0, got {value}")
        for name in ("damping", "u_dot_time_constant", "x_dot_time_constant", "u_dot_weight"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ConfigError(f"{name} must be >= 0, got {value}")
        if int(self.hidden) != self.hidden or self.hidden < 1:
            raise ConfigError(f"hidden must be a whole number >= 1, got {self.hidden}")

    @classmethod
    def literal(cls, **overrides: object) -> NeuralConfig:
        """The paper's law discretised literally: backward differences, no damping."""
        return replace(cls(u_dot_time_constant=0.0, x_dot_time_constant=0.0, damping=0.0),
                       **overrides)  # type: ignore[arg-type]


def network_output(w1: np.ndarray, w2: np.ndarray, x: np.ndarray) -> np.ndarray:
    """U_NC = W2^T tanh(W1^T X), eq. 8.

    Args:
        w1: hidden-layer weights, n x m (column j feeds hidden neuron j).
        w2: output-layer weights, m x d (column r feeds output r).
        x: network input X = (q, v), length n.
    """
    return w2.T @ np.tanh(w1.T @ x)


def network_jacobians(
    w1: np.ndarray, w2: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """dU_NC/dW and dU_NC/dX of eq. 16.

    W is ordered as the paper's W = (W1, W2): first W1 neuron by neuron (W1_j = column j of
    ``w1``), then W2 output by output (W2_r = column r of ``w2``).

    Returns:
        ``(jac_w, jac_x)``: d x (m n + m d) and d x n.
    """
    n, m = w1.shape
    d = w2.shape[1]
    h = np.tanh(w1.T @ x)
    slope = 1.0 - h * h
    # dU_r/dW1[i, j] = W2[j, r] (1 - h_j^2) x_i, laid out at column j n + i.
    jac_w1 = ((w2 * slope[:, None]).T[:, :, None] * x[None, None, :]).reshape(d, m * n)
    # dU_r/dW2[j, r'] = delta(r, r') h_j, laid out at column r' m + j.
    jac_w2 = np.kron(np.eye(d), h[None, :])
    jac_x = (w2.T * slope[None, :]) @ w1.T
    return np.hstack([jac_w1, jac_w2]), jac_x


def pseudo_inverse(jac: np.ndarray, damping: float = 0.0) -> np.ndarray:
    """J^T (J J^T + damping I)^-1: the Moore-Penrose pseudo-inverse of eq. 19 at damping 0.

    Raises:
        SingularJacobianError: J J^T + damping I is singular.
    """
    gram = jac @ jac.T + damping * np.eye(jac.shape[0])
    try:
        return jac.T @ np.linalg.inv(gram)
    except np.linalg.LinAlgError as error:
        raise SingularJacobianError(
            "dU_NC/dW has lost rank (J J^T singular); set a damping > 0"
        ) from error


class NeuralController(Controller):
    """The robust neural controller (eqs. 5, 8, 18, 19), blind to the robot's model.

    Each step integrates the learning law over the interval since the previous step
    (explicit Euler, with the measured interval), computes U_NC and U from the new weights,
    and evaluates the law's right-hand side for the next interval.

    Args:
        dof: number of actuated joints d.
        config: the law's constants.
        fast: use the structured law (the single-arm form of
            :mod:`rnc.controllers._neural_kernel`), which never forms dU_NC/dW; False uses
            the straightforward route through :func:`network_jacobians` and
            :func:`pseudo_inverse` (same maths, for checking).

    Attributes:
        w1: hidden-layer weights, n x m with n = 2 d.
        w2: output-layer weights, m x d.
    """

    def __init__(self, dof: int, config: NeuralConfig | None = None, *,
                 fast: bool = True) -> None:
        if int(dof) != dof or dof < 1:
            raise ConfigError(f"dof must be a whole number >= 1, got {dof}")
        self.dof = int(dof)
        self.config = config or NeuralConfig()
        c = self.config
        self.lambda1 = gain_matrix(c.lambda1, self.dof, "lambda1")
        self.lambda2 = gain_matrix(c.lambda2, self.dof, "lambda2")
        self.phi_gain = gain_matrix(c.phi_gain, self.dof, "phi_gain")
        self._phi_gain_inv = np.linalg.inv(self.phi_gain)
        self.fast = fast
        self.reset()

    def reset(self) -> None:
        """Draw the initial weights again and forget the derivative estimates."""
        c, n, d = self.config, 2 * self.dof, self.dof
        rng = np.random.default_rng(c.seed)
        self.w1 = rng.normal(0.0, c.weight_scale, (n, c.hidden))
        self.w2 = rng.normal(0.0, c.weight_scale, (c.hidden, d))
        self._w_dot = np.zeros(self.w1.size + self.w2.size)
        self._t_prev: float | None = None
        self._u_prev = np.zeros(d)
        self._x_prev = np.zeros(n)
        self._u_dot = np.zeros(d)
        self._x_dot = np.zeros(n)
        self._u_nc = np.zeros(d)
        self._lyapunov = float("nan")
        self._dw1 = np.zeros_like(self.w1)
        self._dw2 = np.zeros_like(self.w2)

    @property
    def weights(self) -> np.ndarray:
        """All weights W = (W1, W2) as one vector, in the order of :func:`network_jacobians`."""
        return np.concatenate([self.w1.T.ravel(), self.w2.T.ravel()])

    @property
    def u_nc(self) -> np.ndarray:
        """U_NC of the last step, the network's output (eq. 8) [N m]."""
        return self._u_nc.copy()

    @property
    def feedforward(self) -> np.ndarray:
        """U_NC of the last step [N m] (the :class:`Controller` name for it)."""
        return self.u_nc

    @property
    def lyapunov(self) -> float:
        """V of eq. 9 at the last step.

        V = (U - U_NC)^T Gamma^-1 (U - U_NC) / 2 + phi^T Lambda1 phi / 2 (Gamma = I: eq. 9).
        """
        return self._lyapunov

    def step(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray | None = None,
    ) -> np.ndarray:
        """See :meth:`Controller.step`; ``a_ref`` is not used."""
        q, v, q_ref, v_ref = self._inputs(q=q, v=v, q_ref=q_ref, v_ref=v_ref)
        if self.fast:
            return self._fast_step(float(t), q, v, q_ref, v_ref)
        c = self.config
        x = np.concatenate([q, v])
        if self._t_prev is not None:
            dt = t - self._t_prev
            if not dt > 0.0:
                raise ConfigError(f"time must increase between steps: {self._t_prev} -> {t}")
            self._apply_weight_step(dt)
        u_nc = network_output(self.w1, self.w2, x)
        phi = q - q_ref
        u = u_nc - self.lambda2 @ phi - self.lambda1 @ (v - v_ref)  # eq. 5
        if self._t_prev is not None:
            self._u_dot = _low_pass(self._u_dot, (u - self._u_prev) / dt, dt,
                                    c.u_dot_time_constant)
            self._x_dot = _low_pass(self._x_dot, (x - self._x_prev) / dt, dt,
                                    c.x_dot_time_constant)
        self._w_dot = self._learning_law(x, u, u_nc, phi)
        e = u - u_nc
        self._lyapunov = 0.5 * float(e @ self._phi_gain_inv @ e + phi @ self.lambda1 @ phi)
        self._t_prev, self._u_prev, self._x_prev, self._u_nc = float(t), u, x, u_nc
        return u

    def _fast_step(self, t: float, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray,
                   v_ref: np.ndarray) -> np.ndarray:
        """The law with the structure of :mod:`._neural_kernel`, for one arm.

        Written for few numpy calls (each costs far more than its arithmetic at this
        size): no Jacobian is formed, J J^T + lambda I is solved by Sherman-Morrison for
        m = 1 and by a d x d solve otherwise.
        """
        c = self.config
        x = np.concatenate((q, v))
        first = self._t_prev is None
        if not first:
            dt = t - self._t_prev  # type: ignore[operator]
            if not dt > 0.0:
                raise ConfigError(f"time must increase between steps: {self._t_prev} -> {t}")
            self.w1 += dt * self._dw1
            self.w2 += dt * self._dw2
        w1, w2 = self.w1, self.w2
        h = np.tanh(x.dot(w1))
        u_nc = h.dot(w2)
        phi = q - q_ref
        e = -self.lambda2.dot(phi) - self.lambda1.dot(v - v_ref)
        u = u_nc + e
        if not first:
            self._u_dot += (dt / (c.u_dot_time_constant + dt)) * (
                (u - self._u_prev) / dt - self._u_dot)
            self._x_dot += (dt / (c.x_dot_time_constant + dt)) * (
                (x - self._x_prev) / dt - self._x_dot)
        slope = 1.0 - h * h
        rhs = (c.u_dot_weight * self._u_dot + c.psi * e
               - (slope * self._x_dot.dot(w1)).dot(w2) - self.phi_gain.dot(phi))
        a = h.dot(h) + c.damping
        norm_x = x.dot(x)
        b = w2.T * slope  # d x m
        if w1.shape[1] == 1:
            if a == 0.0:
                raise SingularJacobianError(
                    "dU_NC/dW has lost rank (J J^T singular); set a damping > 0")
            b0 = b[:, 0]
            y = (rhs - (norm_x * b0.dot(rhs) / (a + norm_x * b0.dot(b0))) * b0) / a
        else:
            try:
                y = np.linalg.solve(a * np.eye(self.dof) + norm_x * b.dot(b.T), rhs)
            except np.linalg.LinAlgError as error:
                raise SingularJacobianError(
                    "dU_NC/dW has lost rank (J J^T singular); set a damping > 0") from error
        self._dw1 = x[:, None] * (slope * w2.dot(y))
        self._dw2 = h[:, None] * y
        self._lyapunov = 0.5 * float(e.dot(self._phi_gain_inv.dot(e))
                                     + phi.dot(self.lambda1.dot(phi)))
        self._t_prev, self._u_prev, self._x_prev, self._u_nc = t, u, x, u_nc
        return u

    def _learning_law(self, x: np.ndarray, u: np.ndarray, u_nc: np.ndarray,
                      phi: np.ndarray) -> np.ndarray:
        """W_dot of eq. 18.

        W_dot = pinv(dU_NC/dW) (beta U_dot + psi (U - U_NC) - dU_NC/dX X_dot - Gamma phi).
        """
        c = self.config
        jac_w, jac_x = network_jacobians(self.w1, self.w2, x)
        rhs = (c.u_dot_weight * self._u_dot + c.psi * (u - u_nc) - jac_x @ self._x_dot
               - self.phi_gain @ phi)
        return pseudo_inverse(jac_w, c.damping) @ rhs

    def _apply_weight_step(self, dt: float) -> None:
        n, m = self.w1.shape
        step = dt * self._w_dot
        self.w1 = self.w1 + step[: n * m].reshape(m, n).T
        self.w2 = self.w2 + step[n * m:].reshape(self.dof, m).T


def _low_pass(previous: np.ndarray, raw: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """First-order low-pass tau y' + y = raw, backward Euler; tau = 0 passes ``raw`` through."""
    alpha = dt / (tau + dt)
    return previous + alpha * (raw - previous)
