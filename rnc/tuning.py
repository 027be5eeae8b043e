"""Gains that fit the arm: a design from the linearised sampled closed loop.

The tuning lives outside the controller: it turns an inertia estimate (identified without
the model, or read from Pinocchio and labelled so) into a :class:`NeuralConfig` and PD gains;
the controller then sees only measurements and these parameters.

The design model. Whatever the network, the learning law drives U_NC along the time
integral of its right-hand side r = beta U_dot_est + psi e - Gamma phi (the dU_NC/dX X_dot
term cancels the change that X causes), so near a set-point the loop behaves like a linear
compensator. One control period of that loop, with the plant linearised at rest
(M a = U - G, gravity absorbed into U_NC's steady value), semi-implicit Euler and the
controller's low-pass U_dot estimate, is the linear map z_(k+1) = A z_k of
z = (q - q_ref, v, U_NC - G, U_dot_est, U_(k-1)) for all joints together.

Every gain is a multiple of the nominal inertia M0, so with a true inertia M the loop
splits exactly along the generalised eigenvectors of (M, M0), each mode seeing M0 scaled
by its eigenvalue; checking scaled copies of M0 therefore checks every M whose generalised
eigenvalues lie in that range. The continuous equivalent (beta = 0) of one mode is the PID
loop s^3 + (2p + p_i) s^2 + (p^2 + 2 p p_i) s + p^2 p_i (a double pole at -p and an
integrator pole at -p_i = -p / ratio), reached with Lambda1 = (2p + p_i) M0,
psi = p_i / 2, Lambda2 = (p^2 + 2 p p_i) M0 - psi Lambda1 and
Gamma = p^2 p_i M0 - psi Lambda2. A slower integrator (larger ratio) tolerates a larger
inertia mismatch (Routh: a mode stays stable while its inertia is below
(2 + 1/ratio)(1 + 2/ratio) ratio times M0). The design grids p, ratio and beta, checks the
sampled loop's poles on every inertia sample, and keeps the candidate whose worst pole
radius is smallest, preferring the paper's beta = 1 when it meets the stated margin
exp(-min_decay_rate dt).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .controllers.gains import gain_matrix
from .controllers.neural import NeuralConfig
from .exceptions import ConfigError, lookup
from .identification import identify_inertia
from .plant import Plant, PlantConfig
from .references import Reference
from .robot import Robot

#: Bandwidths tried, fastest first [rad/s].
BANDWIDTHS = (40.0, 30.0, 25.0, 20.0, 15.0, 10.0, 7.0, 5.0, 3.0, 2.0)


@dataclass(frozen=True)
class DesignOptions:
    """The choices of the gain design.

    Attributes:
        bandwidths: PD pole locations p tried [rad/s].
        ratios: p / p_i tried, p_i the integrator pole.
        betas: factors on U_dot tried in order; 1.0 is the paper's law, 0.0 drops the
            U_dot term (its V_dot <= 0 argument then no longer holds as written, and
            stability rests on this sampled-loop analysis).
        u_dot_time_constant: the U_dot low-pass [s].
        min_decay_rate: every mode of the sampled loop must decay at least this fast on
            every inertia sample [1/s]; the stated margin (0.5/s: e^-5 over a 10 s run for
            the slowest, integral mode on the worst sample).
        inertia_scales: robustness check when no inertia samples are given: the loop must
            meet the margin when the true inertia is the estimate times each factor. The
            default range 1/4 to 32 covers how much 7-DOF arms' inertia changes shape
            between poses (Panda: generalised eigenvalues 0.32 to 26 over a 0.5 rad move).
        hidden: hidden neurons m; None picks 1 for d <= 3 (the paper) and 8 above (m = 1
            loses rank on 6-7 DOF arms).
        damping: pseudo-inverse damping.
    """

    bandwidths: tuple[float, ...] = BANDWIDTHS
    ratios: tuple[float, ...] = (3.0, 5.0, 10.0, 20.0, 40.0)
    betas: tuple[float, ...] = (1.0, 0.0)
    u_dot_time_constant: float = 0.05
    min_decay_rate: float = 0.5
    inertia_scales: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
    hidden: int | None = None
    damping: float = 1e-3


@dataclass(frozen=True)
class GainDesign:
    """A designed parameter set and the evidence for it.

    Attributes:
        neural: the neural controller's configuration.
        kp: position gain for the PD baselines [N m/rad]: Lambda2 + psi Lambda1, the
            neural loop's equivalent proportional gain.
        kd: velocity gain for the PD baselines [N m s/rad].
        bandwidth: the chosen p [rad/s].
        ratio: the chosen p / p_i.
        beta: the chosen factor on U_dot.
        spectral_radius: the worst pole radius over the inertia samples.
        required_radius: exp(-min_decay_rate dt), the stated margin.
        inertia: the nominal inertia the gains were built from [kg m^2].
        source: where the inertia came from (``identified``, ``model`` or ``paper``).
        samples: how many inertia matrices were checked.
        tried: (p, ratio, beta, spectral radius) of every candidate examined.
    """

    neural: NeuralConfig
    kp: np.ndarray
    kd: np.ndarray
    bandwidth: float
    ratio: float
    beta: float
    spectral_radius: float
    required_radius: float
    inertia: np.ndarray
    source: str
    samples: int
    tried: tuple[tuple[float, float, float, float], ...] = field(default_factory=tuple)

    @property
    def stable(self) -> bool:
        """The linearised sampled loop meets the margin on every sample."""
        return self.spectral_radius <= self.required_radius

    def summary(self) -> dict[str, object]:
        """JSON-ready description."""
        d = self.kp.shape[0]

        def number(value: float) -> float | None:
            return float(value) if np.isfinite(value) else None

        return {
            "source": self.source, "bandwidth_rad_s": number(self.bandwidth),
            "ratio": number(self.ratio), "beta": self.beta,
            "spectral_radius": number(self.spectral_radius),
            "required_radius": number(self.required_radius), "stable": self.stable,
            "inertia_samples": self.samples, "hidden": self.neural.hidden,
            "psi": self.neural.psi,
            "lambda1_diag": np.diag(gain_matrix(self.neural.lambda1, d, "lambda1")).tolist(),
            "lambda2_diag": np.diag(gain_matrix(self.neural.lambda2, d, "lambda2")).tolist(),
        }


def sampled_loop_matrix(
    inertia: np.ndarray,
    neural: NeuralConfig,
    dt: float,
    gravity_stiffness: np.ndarray | None = None,
) -> np.ndarray:
    """A of z_(k+1) = A z_k for the linearised loop described in the module docstring.

    Args:
        inertia: the plant's M at the pose [kg m^2].
        neural: the law's parameters (gains as scalars, diagonals or matrices).
        dt: control period [s].
        gravity_stiffness: dG/dq at the pose [N m/rad], or None for 0.
    """
    d = inertia.shape[0]
    kp = gain_matrix(neural.lambda2, d, "lambda2")
    kd = gain_matrix(neural.lambda1, d, "lambda1")
    gamma = gain_matrix(neural.phi_gain, d, "phi_gain")
    inverse = np.linalg.inv(inertia)
    stiffness = np.zeros((d, d)) if gravity_stiffness is None else gravity_stiffness
    alpha = dt / (neural.u_dot_time_constant + dt)
    beta, psi = neural.u_dot_weight, neural.psi

    def step(z: np.ndarray) -> np.ndarray:
        dq, v, c, ud, u_prev = z.reshape(5, d)
        e = -kp @ dq - kd @ v
        u = c + e
        ud = (1 - alpha) * ud + alpha / dt * (u - u_prev)
        r = beta * ud + psi * e - gamma @ dq
        a = inverse @ (u - stiffness @ dq)
        v = v + dt * a
        return np.concatenate([dq + dt * v, v, c + dt * r, ud, u])

    return np.column_stack([step(e) for e in np.eye(5 * d)])


def spectral_radius(matrix: np.ndarray) -> float:
    """Largest eigenvalue modulus."""
    return float(np.abs(np.linalg.eigvals(matrix)).max())


def neural_config_for(inertia: np.ndarray, bandwidth: float, ratio: float, beta: float,
                      options: DesignOptions) -> NeuralConfig:
    """The parameter set of the module docstring for one (p, ratio, beta)."""
    p, p_i = bandwidth, bandwidth / ratio
    d = inertia.shape[0]
    hidden = options.hidden or (1 if d <= 3 else 8)
    psi = 0.5 * p_i
    kd = (2 * p + p_i) * inertia
    kp = (p * p + 2 * p * p_i) * inertia - psi * kd
    gamma = p * p * p_i * inertia - psi * kp

    def as_tuple(matrix: np.ndarray) -> tuple[tuple[float, ...], ...]:
        return tuple(tuple(float(x) for x in row) for row in 0.5 * (matrix + matrix.T))

    return NeuralConfig(
        lambda1=as_tuple(kd), lambda2=as_tuple(kp), psi=psi, phi_gain=as_tuple(gamma),
        hidden=hidden, damping=options.damping,
        u_dot_time_constant=options.u_dot_time_constant, u_dot_weight=beta,
    )


def design_gains(
    inertia: np.ndarray,
    dt: float,
    *,
    samples: Sequence[np.ndarray] | None = None,
    source: str = "identified",
    options: DesignOptions | None = None,
) -> GainDesign:
    """Design the law's parameters for an arm of nominal inertia ``inertia``.

    Args:
        inertia: the nominal M the gains are built from [kg m^2].
        dt: the control period actually used [s].
        samples: the inertias the loop must be stable on (the poses the task visits);
            None checks ``inertia`` scaled by ``options.inertia_scales``.
        source: label of the inertia's origin, recorded in the design.
        options: the design's choices.

    Returns:
        The candidate with the smallest worst-case pole radius for the first beta that
        meets the margin, else for the beta that comes closest (``stable`` is then False).
    """
    options = options or DesignOptions()
    inertia = 0.5 * (np.asarray(inertia, dtype=float) + np.asarray(inertia, dtype=float).T)
    if np.linalg.eigvalsh(inertia).min() <= 0.0:
        raise ConfigError("the inertia estimate is not positive definite")
    checks = list(samples) if samples is not None else [
        s * inertia for s in options.inertia_scales]
    required = float(np.exp(-options.min_decay_rate * dt))
    tried: list[tuple[float, float, float, float]] = []
    best: dict[float, tuple[float, float, float, NeuralConfig]] = {}
    for beta in options.betas:
        for p in options.bandwidths:
            for ratio in options.ratios:
                config = neural_config_for(inertia, p, ratio, beta, options)
                radius = max(spectral_radius(sampled_loop_matrix(m, config, dt))
                             for m in checks)
                tried.append((p, ratio, beta, radius))
                if beta not in best or radius < best[beta][2]:
                    best[beta] = (p, ratio, radius, config)
    # The first beta (the paper's, by default) wins whenever it meets the margin.
    chosen = next((b for b in options.betas if best[b][2] <= required),
                  min(best, key=lambda b: best[b][2]))
    p, ratio, radius, config = best[chosen]
    return GainDesign(
        neural=config,
        kp=np.asarray(config.lambda2) + config.psi * np.asarray(config.lambda1),
        kd=np.asarray(config.lambda1), bandwidth=p, ratio=ratio, beta=chosen,
        spectral_radius=radius, required_radius=required, inertia=inertia, source=source,
        samples=len(checks), tried=tuple(tried))


@dataclass(frozen=True)
class DesignTask:
    """What a gain design may look at: the arm, the run's start, reference and plant.

    Attributes:
        robot: the arm (only model-based designs read its model).
        q0: initial positions [rad].
        reference: the desired motion.
        duration: t_f [s].
        plant_config: the run's plant (period, integrator, noise); identification runs on
            a plant of its own with these settings and no load change.
        options: the design's choices.
    """

    robot: Robot
    q0: np.ndarray
    reference: Reference
    duration: float
    plant_config: PlantConfig
    options: DesignOptions = field(default_factory=DesignOptions)


def design_identified(task: DesignTask) -> GainDesign:
    """``auto``: gains from an inertia identified by torque pulses at q0 (model-free)."""
    probe = Plant(task.robot, replace(task.plant_config, load_changes=()), q0=task.q0)
    estimate = identify_inertia(probe)
    return design_gains(estimate.inertia, task.plant_config.dt, options=task.options,
                        source="identified (torque pulses)")


def design_model(task: DesignTask) -> GainDesign:
    """``model``: gains from Pinocchio's mass matrix, checked at 11 poses along the reference."""
    poses = [task.reference(t)[0] for t in np.linspace(0.0, task.duration, 11)]
    samples = [task.robot.mass_matrix(q) for q in [*poses, task.q0]]
    return design_gains(task.robot.mass_matrix(task.q0), task.plant_config.dt,
                        samples=samples, options=task.options,
                        source="model (Pinocchio mass matrix)")


def design_paper(task: DesignTask) -> GainDesign:
    """``paper``: the paper's constants, checked on the sampled loop at M(q0)."""
    return paper_design(task.robot.nv, task.plant_config.dt, task.robot.mass_matrix(task.q0))


#: Gain designs by name: ``rnc run --gains NAME``, sweeps and every other command.
GAIN_DESIGNS: dict[str, Callable[[DesignTask], GainDesign]] = {
    "auto": design_identified, "model": design_model, "paper": design_paper}


def get_design(name: str) -> Callable[[DesignTask], GainDesign]:
    """The gain design called ``name``.

    Raises:
        UnknownNameError: no such design.
    """
    return lookup(GAIN_DESIGNS, "gain design", name)


def paper_design(dof: int, dt: float, inertia: np.ndarray | None = None) -> GainDesign:
    """The paper's constants (Lambda1 = 15, Lambda2 = 50, psi = 2), checked if M is given."""
    config = NeuralConfig()
    radius = float("nan")
    if inertia is not None:
        radius = spectral_radius(sampled_loop_matrix(inertia, config, dt))
    return GainDesign(
        neural=config, kp=50.0 * np.eye(dof), kd=15.0 * np.eye(dof), bandwidth=float("nan"),
        ratio=float("nan"), beta=1.0, spectral_radius=radius, required_radius=float("nan"),
        inertia=np.eye(dof) if inertia is None else inertia, source="paper", samples=1)
