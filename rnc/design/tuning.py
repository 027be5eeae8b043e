"""Gains that fit the arm: a design from the linearised sampled closed loop.

The tuning lives outside the controller: it turns an inertia estimate (identified without
the model, or read from Pinocchio and labelled so) into a :class:`NeuralConfig` and PD gains;
the controller then sees only measurements and these parameters. The loop it designs on is
:mod:`rnc.design.linear_loop`'s.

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
exp(-min_decay_rate dt). ``design_gains(..., loop_check="full")`` checks the full
5d x 5d matrices instead (the reference: the same design, to rounding).

The design keeps this model rather than the extended loop of
:mod:`rnc.design.extended_loop`: it is made before the first run, when there are no
learned weights to linearise the network's own loop at (and that loop, measured, makes
period-2 bursts rather than divergence: README, "Where the law is stable"); it checks
hundreds of candidates on every inertia sample, which the mode split makes a few 5 x 5
problems each; and it designs for the ideal world, whose extended loop is this one (a
test checks it). Delays, friction and sensors are mapped against a design by
``rnc stability``, not designed for.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ..control.gains import gain_matrix
from ..control.neural import NeuralConfig
from ..exceptions import ConfigError, lookup
from ..sim.references import Reference
from .linear_loop import (
    ReferenceInputs,
    _peaks,
    _reference_inputs,
    _symmetric,
    generalised_eigh,
    loop_spectral_radius,
    mode_spectral_radius,
    sampled_loop_matrix,
    spectral_radius,
)

if TYPE_CHECKING:  # the designs import them when they run: `rnc --help` stays light
    from ..sim.plant import PlantConfig
    from ..urdf.robot import Robot
    from .identification import InertiaEstimate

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
        torque_margin: when the design fits the actuators, the predicted peak torque of
            every joint must stay below (1 - torque_margin) times its limit: 0.2 leaves a
            fifth for what the linear prediction does not see (gravity changing along the
            move, noise, the network's own transient).
        velocity_margin: the same for the predicted peak speed against each velocity
            limit: below (1 - velocity_margin) times it.
        initial_output_error: the untrained network's output at the start may push no
            joint harder than its feedback does at this error [rad]: the initial weights'
            scale s (NeuralConfig.weight_scale, 0.1 at most) is lowered until
            s^2 sqrt(m) (the typical |U_NC| at |X| of 1) is at most this times the
            smallest joint stiffness. 0.1 alone kicked the SO-100's 2e-5 kg m^2 gripper to
            6x its velocity limit at the start; arms of 100 N m/rad and more keep 0.1.
    """

    bandwidths: tuple[float, ...] = BANDWIDTHS
    ratios: tuple[float, ...] = (3.0, 5.0, 10.0, 20.0, 40.0)
    betas: tuple[float, ...] = (1.0, 0.0)
    u_dot_time_constant: float = 0.05
    min_decay_rate: float = 0.5
    inertia_scales: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
    hidden: int | None = None
    damping: float = 1e-3
    torque_margin: float = 0.2
    velocity_margin: float = 0.2
    initial_output_error: float = 0.01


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
        expected_peak_torque: per joint, the largest |U| the linearised loop predicts for
            the run's reference (:func:`expected_peak_torque`) [N m], or None when the
            design was not asked to fit the actuators.
        expected_peak_velocity: per joint, the largest |v| it predicts [rad/s], or None.
        fits_limits: both predictions are within the torque and velocity limits less
            their margins (None: not checked).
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
    expected_peak_torque: np.ndarray | None = None
    fits_limits: bool | None = None
    expected_peak_velocity: np.ndarray | None = None

    def with_neural(self, neural: NeuralConfig) -> GainDesign:
        """The design with other law constants, and the PD gains they are equivalent to."""
        return replace(self, neural=neural,
                       kp=np.asarray(neural.lambda2) + neural.psi * np.asarray(neural.lambda1),
                       kd=np.asarray(neural.lambda1))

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
            "expected_peak_torque_N_m": None if self.expected_peak_torque is None
            else self.expected_peak_torque.tolist(),
            "expected_peak_velocity_rad_s": None if self.expected_peak_velocity is None
            else self.expected_peak_velocity.tolist(),
            "fits_limits": self.fits_limits,
        }


@dataclass(frozen=True)
class TorqueFit:
    """What a design must fit: the run's reference, the actuators' and joints' limits.

    Attributes:
        reference: the run's reference.
        duration: t_f [s].
        q0: initial positions [rad].
        gravity: G(q0), identified or from the model [N m].
        effort: torque limits [N m] (inf: none).
        velocity: velocity limits [rad/s] (inf: none); None: none.
    """

    reference: Reference
    duration: float
    q0: np.ndarray
    gravity: np.ndarray
    effort: np.ndarray
    velocity: np.ndarray | None = None

    def worst(self, peak_u: np.ndarray, peak_v: np.ndarray,
              options: DesignOptions) -> float:
        """The largest peak as a share of its allowance (<= 1: the prediction fits)."""
        shares = allowance_shares(peak_u, peak_v, self.effort, self.velocity, options)
        return float(max(np.max(x, initial=0.0) for x in shares if x is not None))


def allowance_shares(peak_u: np.ndarray, peak_v: np.ndarray, effort: np.ndarray,
                     velocity: np.ndarray | None, options: DesignOptions
                     ) -> tuple[np.ndarray, np.ndarray | None]:
    """Per joint, each predicted peak over its allowance, the limit less its margin.

    Returns:
        (peak |U| shares, peak |v| shares or None without velocity limits); <= 1 fits.
    """
    torque = peak_u / ((1.0 - options.torque_margin) * effort)
    if velocity is None:
        return torque, None
    return torque, peak_v / ((1.0 - options.velocity_margin) * velocity)


def unfit_text(design: GainDesign, names: Sequence[str], effort: np.ndarray | None,
               velocity: np.ndarray | None, reference: str,
               options: DesignOptions | None = None) -> str:
    """Why a design that fits no limit runs anyway: its worst predicted peak, said first.

    A peak fits when it is below its limit less the design's margin
    (:func:`allowance_shares`), so the worst may be under the limit itself.

    Args:
        design: a design whose ``fits_limits`` is False.
        names: the joints' names.
        effort: the torque limits it was fitted to [N m].
        velocity: the velocity limits [rad/s], or None.
        reference: the reference's name (``step``, ``quintic``, ...).
        options: the design's options (default: :class:`DesignOptions`'s).
    """
    options = options or DesignOptions()
    worst = ""
    if (effort is not None and design.expected_peak_torque is not None
            and design.expected_peak_velocity is not None):
        peaks = (design.expected_peak_torque, design.expected_peak_velocity)
        shares = allowance_shares(*peaks, effort, velocity, options)
        rows = [(share, kind, j) for kind, values in enumerate(shares) if values is not None
                for j, share in enumerate(values) if np.isfinite(share)]
        if rows:
            _, kind, j = max(rows)
            bounds = (effort, velocity)[kind]
            assert bounds is not None  # a share was computed against it
            peak, bound = peaks[kind][j], bounds[j]
            what, unit = (("|U|", "N m"), ("|v|", "rad/s"))[kind]
            margin = (options.torque_margin, options.velocity_margin)[kind]
            worst = (f"peak {what} of {names[j]} {peak:.3g} {unit}, {peak / bound:.2g}x its "
                     f"limit {bound:.3g} {unit}, where the design allows {1 - margin:.2g}x")
    hint = ("; a quintic move (--reference quintic) is timed to fit"
            if reference == "step" else "")
    return (f"rnc: no gains of the design keep this {reference} inside the limits less their "
            f"margins (predicted {worst or 'peaks past them'}); it runs the closest that "
            f"meets the stability margin, p = {design.bandwidth:g} rad/s, and the verdict "
            f"names any limit passed{hint}")


def default_hidden(dof: int) -> int:
    """The designs' m when none is asked: 1 for up to 3 joints (the paper's), else 8."""
    return 1 if dof <= 3 else 8


def neural_config_for(inertia: np.ndarray, bandwidth: float, ratio: float, beta: float,
                      options: DesignOptions) -> NeuralConfig:
    """The parameter set of the module docstring for one (p, ratio, beta)."""
    p, p_i = bandwidth, bandwidth / ratio
    d = inertia.shape[0]
    hidden = options.hidden or default_hidden(d)
    psi = 0.5 * p_i
    kd = (2 * p + p_i) * inertia
    kp = (p * p + 2 * p * p_i) * inertia - psi * kd
    gamma = p * p * p_i * inertia - psi * kp

    stiffness = float(np.min(np.diag(kp + psi * kd)))  # the equivalent PD's
    scale = min(NeuralConfig.weight_scale,
                float(np.sqrt(options.initial_output_error * stiffness / np.sqrt(hidden))))

    def as_tuple(matrix: np.ndarray) -> tuple[tuple[float, ...], ...]:
        return tuple(tuple(float(x) for x in row) for row in 0.5 * (matrix + matrix.T))

    return NeuralConfig(
        lambda1=as_tuple(kd), lambda2=as_tuple(kp), psi=psi, phi_gain=as_tuple(gamma),
        hidden=hidden, damping=options.damping,
        u_dot_time_constant=options.u_dot_time_constant, u_dot_weight=beta,
        weight_scale=scale if scale > 0 else NeuralConfig.weight_scale,
    )


def design_gains(
    inertia: np.ndarray,
    dt: float,
    *,
    samples: Sequence[np.ndarray] | None = None,
    source: str = "identified",
    options: DesignOptions | None = None,
    fit: TorqueFit | None = None,
    loop_check: Literal["modes", "full"] = "modes",
    progress: bool = False,
) -> GainDesign:
    """Design the law's parameters for an arm of nominal inertia ``inertia``.

    Args:
        inertia: the nominal M the gains are built from [kg m^2].
        dt: the control period actually used [s].
        samples: the inertias the loop must be stable on (the poses the task visits);
            None checks ``inertia`` scaled by ``options.inertia_scales``.
        source: label of the inertia's origin, recorded in the design.
        options: the design's choices.
        fit: the run's reference and torque limits; given, the design takes the fastest
            bandwidth whose predicted peak torque fits them (:func:`_fastest_that_fits`).
        loop_check: ``modes`` (default) checks each candidate's poles on the 5 x 5 loops
            of the modes of (sample, inertia) and predicts its torques per mode;
            ``full`` on the 5d x 5d matrices of :func:`sampled_loop_matrix` and
            :func:`tracking_matrices` (the reference: same design, to rounding).
        progress: show a progress bar on standard error when the design takes more than
            a second.

    Returns:
        For the first beta that meets the margin (else the beta that comes closest:
        ``stable`` is then False), the candidate with the smallest worst-case pole radius,
        or with ``fit`` the fastest one that fits the actuators.
    """
    options = options or DesignOptions()
    if loop_check not in ("modes", "full"):
        raise ConfigError(f"loop_check must be 'modes' or 'full', got {loop_check!r}")
    inertia = 0.5 * (np.asarray(inertia, dtype=float) + np.asarray(inertia, dtype=float).T)
    if np.linalg.eigvalsh(inertia).min() <= 0.0:
        raise ConfigError("the inertia estimate is not positive definite")
    checks = list(samples) if samples is not None else [
        s * inertia for s in options.inertia_scales]
    scales = None if loop_check == "full" else _mode_scales(samples, checks, inertia, options)
    full = scales is None
    required = float(np.exp(-options.min_decay_rate * dt))
    tried: list[tuple[float, float, float, float]] = []
    best: dict[float, tuple[float, float, float]] = {}
    candidates = [(beta, p, ratio) for beta in options.betas for p in options.bandwidths
                  for ratio in options.ratios]
    with _progress(len(candidates), "gain design", progress) as advance:
        for beta, p, ratio in candidates:
            if scales is not None:
                unit = neural_config_for(np.eye(1), p, ratio, beta, options)
                radius = mode_spectral_radius(scales, unit, dt)
            else:
                config = neural_config_for(inertia, p, ratio, beta, options)
                radius = max(spectral_radius(sampled_loop_matrix(m, config, dt))
                             for m in checks)
            tried.append((p, ratio, beta, radius))
            if beta not in best or radius < best[beta][2]:
                best[beta] = (p, ratio, radius)
            advance()
    # The first beta (the paper's, by default) wins whenever it meets the margin.
    chosen = next((b for b in options.betas if best[b][2] <= required),
                  min(best, key=lambda b: best[b][2]))
    p, ratio, radius = best[chosen]
    config = neural_config_for(inertia, p, ratio, chosen, options)
    peak_u, peak_v, fits = None, None, None
    if fit is not None:
        p, ratio, radius, config, peak_u, peak_v, fits = _fastest_that_fits(
            inertia, dt, fit, options, chosen, required, tried, (p, ratio, radius, config),
            full=full)
    return GainDesign(
        neural=config, kp=np.zeros(0), kd=np.zeros(0), bandwidth=p, ratio=ratio, beta=chosen,
        spectral_radius=radius, required_radius=required, inertia=inertia, source=source,
        samples=len(checks), tried=tuple(tried), expected_peak_torque=peak_u,
        expected_peak_velocity=peak_v, fits_limits=fits).with_neural(config)


def _mode_scales(samples: Sequence[np.ndarray] | None, checks: Sequence[np.ndarray],
                 inertia: np.ndarray, options: DesignOptions) -> np.ndarray | None:
    """The modes' inertias relative to ``inertia``; None: the full matrices are needed.

    Every candidate's gains are multiples of ``inertia``: each sample's modes are one-joint
    arms of its generalised eigenvalues relative to it (for the scaled copies exactly the
    scales). Equal modes have equal poles: each is checked once.
    """
    if samples is None:
        return np.unique(np.asarray(options.inertia_scales, dtype=float))
    return _sample_scales(checks, inertia)  # None: a sample that is no inertia


def _sample_scales(checks: Sequence[np.ndarray], inertia: np.ndarray) -> np.ndarray | None:
    """The distinct generalised eigenvalues of every (sample, inertia).

    None when a sample is not symmetric positive definite.
    """
    scales = []
    for m in checks:
        m = np.asarray(m, dtype=float)
        if not _symmetric(m):
            return None
        try:
            scales.append(generalised_eigh(m, inertia)[0])
        except np.linalg.LinAlgError:
            return None
    return np.unique(np.concatenate(scales))


PROGRESS_DELAY = 1.0


@contextmanager
def _progress(total: int, label: str, show: bool) -> Iterator[Callable[[], None]]:
    """A callable that advances a progress bar on standard error.

    The bar shows only when ``show`` and the work takes more than :data:`PROGRESS_DELAY`;
    without ``show`` the callable does nothing.
    """
    if not show:
        yield lambda: None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, desc=label, leave=False, delay=PROGRESS_DELAY, mininterval=0.5)
    try:
        yield bar.update
    finally:
        bar.close()


def _fastest_that_fits(inertia: np.ndarray, dt: float, fit: TorqueFit,
                       options: DesignOptions, beta: float, required: float,
                       tried: Sequence[tuple[float, float, float, float]],
                       fallback: tuple[float, float, float, NeuralConfig],
                       full: bool = False) -> tuple[Any, ...]:
    """The fastest bandwidth (its best ratio) whose predicted peaks fit the limits.

    Its peak torque and peak speed (:func:`~rnc.design.linear_loop.expected_peaks`) must
    fit (:meth:`TorqueFit.worst`). Candidates must meet the pole margin; if none fits, the
    one with the smallest peak relative to the limits is returned with ``fits`` False.
    ``full`` predicts on the 5d x 5d matrices rather than per mode.
    """
    per_bandwidth: dict[float, tuple[float, float]] = {}
    for p, ratio, b, radius in tried:
        if b == beta and radius <= required and (
                p not in per_bandwidth or radius < per_bandwidth[p][1]):
            per_bandwidth[p] = (ratio, radius)
    best_try: tuple[Any, ...] | None = None
    inputs: ReferenceInputs = (_reference_inputs(fit.reference, fit.duration, dt, len(fit.q0))
                               if per_bandwidth else lambda: iter(()))
    for p in sorted(per_bandwidth, reverse=True):
        ratio, radius = per_bandwidth[p]
        config = neural_config_for(inertia, p, ratio, beta, options)
        peak_u, peak_v = _peaks(inertia, fit.gravity, config, dt, inputs, fit.q0, full=full)
        worst = fit.worst(peak_u, peak_v, options)
        if worst <= 1.0:
            return p, ratio, radius, config, peak_u, peak_v, True
        if best_try is None or worst < best_try[0]:
            best_try = (worst, p, ratio, radius, config, peak_u, peak_v)
    if best_try is None:
        p, ratio, radius, config = fallback
        return p, ratio, radius, config, None, None, False
    return (*best_try[1:], False)


@dataclass(frozen=True)
class DesignTask:
    """What a gain design may look at: the arm, the run's start, reference and plant.

    Attributes:
        robot: the arm (only model-based designs read its model).
        q0: initial positions [rad].
        reference: the desired motion.
        duration: how long the reference is checked for (the design's fit) [s].
        plant_config: the run's plant (period, integrator, noise); identification runs on
            a plant of its own with these settings and no load change.
        options: the design's choices.
        estimate: the run's identification, when it made one (``auto`` reuses it).
        effort: the actuators' torque limits to fit [N m] (inf: none), or None to design
            for the poles alone.
        progress: the identification and the design show a progress bar on standard
            error when they take more than a second.
    """

    robot: Robot
    q0: np.ndarray
    reference: Reference
    duration: float
    plant_config: PlantConfig
    options: DesignOptions = field(default_factory=DesignOptions)
    estimate: InertiaEstimate | None = None
    effort: np.ndarray | None = None
    progress: bool = False

    def identify(self) -> InertiaEstimate:
        """The identification at q0 (model-free): the run's, or one made now."""
        from ..sim.plant import Plant
        from .identification import identify_inertia

        if self.estimate is not None:
            return self.estimate
        probe = Plant(self.robot, replace(self.plant_config, load_changes=()), q0=self.q0)
        return identify_inertia(probe, progress=self.progress)

    def fit(self, gravity: np.ndarray) -> TorqueFit | None:
        """What the design must fit, given G(q0), or None without torque limits."""
        if self.effort is None:
            return None
        return TorqueFit(self.reference, self.duration, self.q0, gravity, self.effort,
                         self.robot.joint_limits.velocity)


def design_identified(task: DesignTask) -> GainDesign:
    """``auto``: gains from an inertia identified by torque pulses at q0 (model-free)."""
    estimate = task.identify()
    return design_gains(estimate.inertia, task.plant_config.dt, options=task.options,
                        source="identified (torque pulses)", fit=task.fit(estimate.gravity),
                        progress=task.progress)


def design_model(task: DesignTask) -> GainDesign:
    """``model``: gains from Pinocchio's mass matrix, checked at 11 poses along the reference."""
    poses = [task.reference(t)[0] for t in np.linspace(0.0, task.duration, 11)]
    samples = [task.robot.mass_matrix(q) for q in [*poses, task.q0]]
    return design_gains(task.robot.mass_matrix(task.q0), task.plant_config.dt,
                        samples=samples, options=task.options,
                        source="model (Pinocchio mass matrix)",
                        fit=task.fit(task.robot.gravity_torque(task.q0)),
                        progress=task.progress)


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
        radius = loop_spectral_radius(inertia, config, dt)
    return GainDesign(
        neural=config, kp=50.0 * np.eye(dof), kd=15.0 * np.eye(dof), bandwidth=float("nan"),
        ratio=float("nan"), beta=1.0, spectral_radius=radius, required_radius=float("nan"),
        inertia=np.eye(dof) if inertia is None else inertia, source="paper", samples=1)
