"""The paper's Appendix A (eqs. 24-26): Lagrange-Euler dynamics of the Table 1 arm.

An independent route to M(q), H(q, qd) and G(q), from the Table 1 numbers and DH rows
alone, with numpy and nothing of rnc or Pinocchio. The table is restated here from the
paper, on purpose, rather than imported from the URDF generator.
"""

from __future__ import annotations

import numpy as np

# Table 1: (alpha [rad], a [m], d [m], mass [kg], k [m], diag I [kg m^2]).
TABLE1 = (
    (-np.pi / 2, 0.30, 0.80, 3.0, (0.15, 0.04, 0.04), (33.8e-3, 2.4e-3, 2.4e-3)),
    (0.0, 0.45, 0.0, 2.0, (0.25, 0.05, 0.05), (62.5e-3, 2.5e-3, 2.5e-3)),
    (0.0, 0.33, 0.0, 1.0, (0.16, 0.03, 0.03), (24.2e-3, 0.4e-3, 0.4e-3)),
)
GRAVITY_ROW = np.array([0.0, 0.0, -9.8062, 0.0])  # g of eq. 26
Q_REVOLUTE = np.array([[0.0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])


def _rot_z(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _trans(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def _rot_x(alpha: float) -> np.ndarray:
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def _distal(alpha: float, a: float) -> np.ndarray:
    """From the frame after theta_i, d_i (where Table 1's k_i and I_i live) to DH frame i."""
    return _trans(a, 0, 0) @ _rot_x(alpha)


def pseudo_inertias(third_link_mass: float = 1.0) -> tuple[list[np.ndarray], list[np.ndarray],
                                                           list[float]]:
    """J_i = integral of r r^T dm in DH frame i, the CoM r_i in frame i, and the masses.

    ``third_link_mass`` scales link 3 (CoM kept, second moments scaled), the load change.
    """
    js, coms, masses = [], [], []
    for i, (alpha, a, _d, mass, k, sigma) in enumerate(TABLE1):
        scale = third_link_mass / mass if i == 2 else 1.0
        mass, sigma = mass * scale, np.diag(sigma) * scale
        k = np.asarray(k)
        j_local = np.zeros((4, 4))
        j_local[:3, :3] = sigma + mass * np.outer(k, k)
        j_local[:3, 3] = j_local[3, :3] = mass * k
        j_local[3, 3] = mass
        b_inv = np.linalg.inv(_distal(alpha, a))
        js.append(b_inv @ j_local @ b_inv.T)
        coms.append(b_inv @ np.append(k, 1.0))
        masses.append(mass)
    return js, coms, masses


def _chain(q: np.ndarray) -> list[np.ndarray]:
    """A_i for i = 1..3 (index 0..2): standard DH link transforms."""
    return [_rot_z(q[i]) @ _trans(0, 0, d) @ _distal(alpha, a)
            for i, (alpha, a, d, *_rest) in enumerate(TABLE1)]


def _t(a_mats: list[np.ndarray], start: int, end: int) -> np.ndarray:
    """^start T_end = A_{start+1} ... A_end (1-based frames, identity when start == end)."""
    out = np.eye(4)
    for i in range(start, end):
        out = out @ a_mats[i]
    return out


def _u(a_mats: list[np.ndarray], i: int, j: int) -> np.ndarray:
    """U_ij = d(^0T_i)/d(theta_j), 1-based."""
    if j > i:
        return np.zeros((4, 4))
    return _t(a_mats, 0, j - 1) @ Q_REVOLUTE @ _t(a_mats, j - 1, i)


def _u2(a_mats: list[np.ndarray], i: int, j: int, k: int) -> np.ndarray:
    """U_ijk = d(U_ij)/d(theta_k), 1-based."""
    if j > i or k > i:
        return np.zeros((4, 4))
    first, second = min(j, k), max(j, k)
    return (_t(a_mats, 0, first - 1) @ Q_REVOLUTE @ _t(a_mats, first - 1, second - 1)
            @ Q_REVOLUTE @ _t(a_mats, second - 1, i))


def dynamics(q: np.ndarray, qd: np.ndarray, third_link_mass: float = 1.0
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M(q) (eq. 24), H(q, qd) (eq. 25) and G(q) (eq. 26)."""
    a_mats = _chain(q)
    js, coms, masses = pseudo_inertias(third_link_mass)
    n = 3
    mass_matrix = np.zeros((n, n))
    h = np.zeros(n)
    g = np.zeros(n)
    for i in range(1, n + 1):
        for k in range(1, n + 1):
            mass_matrix[i - 1, k - 1] = sum(
                np.trace(_u(a_mats, j, k) @ js[j - 1] @ _u(a_mats, j, i).T)
                for j in range(max(i, k), n + 1))
        for k in range(1, n + 1):
            for m in range(1, n + 1):
                h_ikm = sum(
                    np.trace(_u2(a_mats, j, k, m) @ js[j - 1] @ _u(a_mats, j, i).T)
                    for j in range(max(i, k, m), n + 1))
                h[i - 1] += h_ikm * qd[k - 1] * qd[m - 1]
        g[i - 1] = sum(-masses[j - 1] * GRAVITY_ROW @ _u(a_mats, j, i) @ coms[j - 1]
                       for j in range(i, n + 1))
    return mass_matrix, h, g
