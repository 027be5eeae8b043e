"""One run of one controller on one arm, as data: what ``rnc run`` and ``rnc compare`` do."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin

from .controllers.controller import Controller
from .controllers.neural import NeuralController
from .disturbances import LoadChange, TorqueNoise
from .exceptions import ConfigError, UnknownNameError
from .identification import identify_inertia
from .plant import Plant, PlantConfig
from .references import QuinticReference, Reference, SineReference, StepReference
from .robot import Robot
from .rollout import Rollout
from .scenarios import seeds
from .simulation import SimulationConfig, simulate
from .tuning import GainDesign, design_gains, paper_design

CONTROLLERS = ("nc", "pd", "pdg", "ctc")
REFERENCES = ("step", "quintic", "sine")
GAINS = ("auto", "model", "paper")

#: Default step per driven joint from q0 [rad], alternating in sign.
DEFAULT_STEP = 0.5
#: Share of each joint's range kept clear of its limits by default poses.
LIMIT_MARGIN = 0.05


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one run.

    Attributes:
        controller: ``nc`` (the paper's, model-blind), ``pd``, ``pdg`` (PD + gravity from
            the model) or ``ctc`` (computed torque from the model).
        q0: initial positions [rad]; None: :func:`default_q0`.
        q_ref: target positions [rad]; None: :func:`default_qref`.
        reference: ``step`` (the paper's), ``quintic`` (over ``move_time``) or ``sine``
            (amplitude |q_ref - q0| around q0, ``frequency``).
        duration: t_f [s].
        dt: control period [s].
        noise: torque noise amplitude A_WN [N m], scalar or per joint.
        loads: link-mass changes.
        gains: ``auto`` (identified inertia, model-free), ``model`` (Pinocchio's mass matrix
            along the reference; uses the model), ``paper`` (15, 50, 2).
        seed: run seed (noise, weights).
        mass_scale: factor on the masses of the model-based baselines' model.
        move_time: duration of the quintic move [s].
        frequency: frequency of the sine reference [Hz].
        neural_overrides: NeuralConfig fields set on top of the gain design.
    """

    controller: str = "nc"
    q0: tuple[float, ...] | None = None
    q_ref: tuple[float, ...] | None = None
    reference: str = "step"
    duration: float = 10.0
    dt: float = 1e-3
    noise: float | tuple[float, ...] = 0.0
    loads: tuple[LoadChange, ...] = ()
    gains: str = "auto"
    seed: int = 0
    mass_scale: float = 1.0
    move_time: float = 2.0
    frequency: float = 0.2
    neural_overrides: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for kind, value, choices in (("controller", self.controller, CONTROLLERS),
                                     ("reference", self.reference, REFERENCES),
                                     ("gains", self.gains, GAINS)):
            if value not in choices:
                raise UnknownNameError(kind, value, choices)


@dataclass(frozen=True)
class RunResult:
    """A finished run: the rollout, the plant at t_f, the design used and a summary."""

    rollout: Rollout
    plant: Plant
    design: GainDesign
    summary: dict[str, Any]


def default_q0(robot: Robot) -> np.ndarray:
    """Neutral, moved inside the joint limits (with a 5 % margin) where it lies outside."""
    low, high = _safe_limits(robot)
    return np.clip(robot.neutral(), low, high)


def default_qref(robot: Robot, q0: np.ndarray) -> np.ndarray:
    """q0 + 0.5 rad with alternating signs, flipped (or shortened) to respect the limits."""
    low, high = _safe_limits(robot)
    sign = np.where(np.arange(robot.nv) % 2 == 0, 1.0, -1.0)
    target = q0 + DEFAULT_STEP * sign
    outside = (target > high) | (target < low)
    target[outside] = q0[outside] - DEFAULT_STEP * sign[outside]
    return np.clip(target, low, high)


def make_reference(spec: RunSpec, q0: np.ndarray, q_ref: np.ndarray) -> Reference:
    """The reference of the spec, from q0 to q_ref."""
    if spec.reference == "step":
        return StepReference(tuple(q_ref))
    if spec.reference == "quintic":
        return QuinticReference(tuple(q0), tuple(q_ref), spec.move_time)
    return SineReference(tuple(q0), tuple(np.abs(q_ref - q0)), spec.frequency)


def mass_matrix(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Pinocchio's joint-space inertia M(q), symmetric (this uses the model)."""
    matrix = pin.crba(robot.model, robot.model.createData(), q)
    return np.triu(matrix) + np.triu(matrix, 1).T


def design_for(robot: Robot, spec: RunSpec, q0: np.ndarray, reference: Reference,
               plant_config: PlantConfig) -> GainDesign:
    """The gains of ``spec.gains`` for this arm, at the control period used."""
    if spec.gains == "paper":
        return paper_design(robot.nv, spec.dt, mass_matrix(robot, q0))
    if spec.gains == "model":
        times = np.linspace(0.0, spec.duration, 11)
        samples = [mass_matrix(robot, reference(t)[0]) for t in times]
        return design_gains(mass_matrix(robot, q0), spec.dt, samples=[*samples,
                            mass_matrix(robot, q0)], source="model (Pinocchio mass matrix)")
    # Model-free: pulses on a plant of its own at q0, with the run's noise, before the run.
    probe = Plant(robot, replace(plant_config, load_changes=()), q0=q0)
    estimate = identify_inertia(probe)
    return design_gains(estimate.inertia, spec.dt, source="identified (torque pulses)")


def make_controller(spec: RunSpec, robot: Robot, design: GainDesign,
                    weight_seed: int) -> Controller:
    """The controller of the spec with the design's gains."""
    if spec.controller == "nc":
        neural = replace(design.neural, seed=weight_seed, **dict(spec.neural_overrides))
        return NeuralController(robot.nv, neural)
    from .controllers.pd import PDController

    if spec.controller == "pd":
        return PDController(robot.nv, design.kp, design.kd)
    from .controllers.computed_torque import ComputedTorqueController, GravityCompensatedPD

    if spec.controller == "pdg":
        return GravityCompensatedPD(robot, design.kp, design.kd, spec.mass_scale)
    wn = design.bandwidth if np.isfinite(design.bandwidth) else 10.0
    return ComputedTorqueController(robot, wn * wn, 2.0 * wn, spec.mass_scale)


def execute(robot: Robot, spec: RunSpec, *, progress: bool = False,
            checkpoint: Callable[[RunResult], None] | None = None,
            checkpoint_every: float = 5.0) -> RunResult:
    """Run ``spec`` on ``robot`` and summarise it.

    ``checkpoint``, if given, receives the partial result every ``checkpoint_every``
    seconds of wall time (its summary says ``"status": "running"``).

    Raises:
        ConfigError: q0 or q_ref has the wrong length.
    """
    q0 = default_q0(robot) if spec.q0 is None else _joints(spec.q0, robot, "q0")
    q_ref = default_qref(robot, q0) if spec.q_ref is None else _joints(spec.q_ref, robot,
                                                                        "q_ref")
    noise_seed, weight_seed = seeds(spec.seed)
    plant_config = PlantConfig(dt=spec.dt, noise=TorqueNoise(spec.noise, seed=noise_seed),
                               load_changes=spec.loads)
    reference = make_reference(spec, q0, q_ref)
    design = design_for(robot, spec, q0, reference, plant_config)
    controller = make_controller(spec, robot, design, weight_seed)
    plant = Plant(robot, plant_config, q0=q0)
    start = time.perf_counter()
    context = dict(
        robot=robot.name, joints=robot.joint_names, locked_joints=robot.locked_joints,
        controller=spec.controller, reference=spec.reference, q0_rad=q0.tolist(),
        q_ref_rad=q_ref.tolist(), gains=design.summary(), noise=spec.noise,
        mass_scale=spec.mass_scale, seed=spec.seed)

    def result(rollout: Rollout) -> RunResult:
        summary = rollout.summary()
        summary.update(context, wall_time_s=time.perf_counter() - start)
        if len(rollout.t):
            summary.update(
                gravity_torque_at_reference=plant.gravity_torque(
                    reference(spec.duration)[0]).tolist(),
                torque_comparison=rollout.torque_comparison(1.0))
        return RunResult(rollout, plant, design, summary)

    def on_checkpoint(rollout: Rollout) -> None:
        if checkpoint is not None:
            partial = result(rollout)
            partial.summary.update(status="running", partial=True)
            checkpoint(partial)

    rollout = simulate(plant, controller, reference,
                       SimulationConfig(duration=spec.duration, progress=progress,
                                        label=f"{robot.name} {spec.controller}",
                                        checkpoint_every=checkpoint_every),
                       checkpoint=on_checkpoint if checkpoint is not None else None)
    return result(rollout)


def scalar_metrics(summary: dict[str, Any]) -> dict[str, Any]:
    """One number per metric from a run summary (for tables, CSV rows and sweeps)."""
    return {
        "diverged": summary["diverged"], "stop_reason": summary["stop_reason"],
        "max_final_error_rad": max(summary.get("final_error_rad") or [np.inf]),
        "rms_error_rad": float(np.linalg.norm(summary.get("rms_error_rad") or [])),
        "rms_error_last_second_rad": float(np.linalg.norm(
            summary.get("rms_error_last_second_rad") or [])),
        "settling_time_s": summary.get("settling_time_s"),
        "effort_rms_N_m": summary.get("effort_rms_N_m"),
        "E_U": summary.get("E_U"),
    }


def _safe_limits(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    low, high = robot.lower_limits, robot.upper_limits
    finite = np.isfinite(low) & np.isfinite(high) & (high > low)
    margin = np.where(finite, LIMIT_MARGIN * (high - low), 0.0)
    return np.where(finite, low + margin, -np.inf), np.where(finite, high - margin, np.inf)


def _joints(values: tuple[float, ...], robot: Robot, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape != (robot.nv,):
        raise ConfigError(f"{name} needs {robot.nv} values (joints {robot.joint_names}), "
                          f"got {len(values)}")
    return array
