"""One run as data, and the one pipeline that executes it.

A :class:`RunSpec` says everything about a run; :func:`execute` runs one through
:func:`rnc.simulation.simulate` and :func:`execute_batch` runs many at once through
:func:`rnc.batch.run_batch`, each with the same steps: poses, reference, plant, gain
design (registered by name in :mod:`rnc.tuning`), controller (registered by name in
:mod:`rnc.controllers`). ``rnc paper`` (a :class:`~rnc.scenarios.Scenario` makes a spec),
``rnc run``, ``rnc compare`` and ``rnc sweep`` all go through here.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from ._io import jsonable
from .batch import BatchMember, BatchResult, run_batch
from .controllers import get_controller
from .disturbances import LoadChange, TorqueNoise
from .exceptions import ConfigError, UnknownNameError
from .plant import INTEGRATORS, Integrator, Plant, PlantConfig
from .references import QuinticReference, Reference, SineReference, StepReference
from .robot import Robot
from .rollout import Rollout
from .simulation import SimulationConfig, simulate
from .tuning import DesignTask, GainDesign, get_design

REFERENCES = ("step", "quintic", "sine")

#: Default step per driven joint from q0 [rad], alternating in sign.
DEFAULT_STEP = 0.5
#: Share of each joint's range kept clear of its limits by default poses.
LIMIT_MARGIN = 0.05


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one run (hashable: equal specs are the same run).

    Attributes:
        controller: a name of :data:`rnc.controllers.CONTROLLERS` (``nc``: the paper's).
        q0: initial positions [rad]; None: :func:`default_q0`.
        q_ref: target positions [rad]; None: :func:`default_qref`.
        reference: ``step`` (the paper's), ``quintic`` (over ``move_time``) or ``sine``
            (amplitude |q_ref - q0| around q0, ``frequency``).
        duration: t_f [s].
        dt: control period [s].
        substeps: physics sub-steps per control period.
        integrator: the plant's integrator.
        noise: torque noise amplitude A_WN [N m], scalar or per joint.
        loads: link-mass changes.
        gains: a name of :data:`rnc.tuning.GAIN_DESIGNS`: ``auto`` (identified inertia,
            model-free), ``model`` (Pinocchio's mass matrix along the reference), ``paper``
            (15, 50, 2).
        seed: run seed (the noise and the initial weights get independent seeds from it).
        identification_seed: seed of the noise during ``auto``'s identification; not
            derived from ``seed``, so that the runs of a study that differ only by seed
            share one design.
        mass_scale: factor on the masses of the model-based baselines' model.
        move_time: duration of the quintic move [s].
        frequency: frequency of the sine reference [Hz].
        neural_overrides: NeuralConfig fields set on top of the gain design, as
            (name, value) pairs (a mapping is accepted).
    """

    controller: str = "nc"
    q0: tuple[float, ...] | None = None
    q_ref: tuple[float, ...] | None = None
    reference: str = "step"
    duration: float = 10.0
    dt: float = 1e-3
    substeps: int = 1
    integrator: Integrator = "semi_implicit_euler"
    noise: float | tuple[float, ...] = 0.0
    loads: tuple[LoadChange, ...] = ()
    gains: str = "auto"
    seed: int = 0
    identification_seed: int = 0
    mass_scale: float = 1.0
    move_time: float = 2.0
    frequency: float = 0.2
    neural_overrides: tuple[tuple[str, Any], ...] | Mapping[str, Any] = field(
        default_factory=tuple)

    def __post_init__(self) -> None:
        get_controller(self.controller)
        get_design(self.gains)
        if self.reference not in REFERENCES:
            raise UnknownNameError("reference", self.reference, REFERENCES)
        if self.integrator not in INTEGRATORS:
            raise UnknownNameError("integrator", self.integrator, INTEGRATORS)
        if not (np.isfinite(self.duration) and self.duration > 0.0):
            raise ConfigError(f"duration must be > 0 [s], got {self.duration}")
        overrides = self.neural_overrides
        if isinstance(overrides, Mapping):
            overrides = tuple(sorted(overrides.items()))
        for name in ("q0", "q_ref", "noise", "loads"):
            value = getattr(self, name)
            if isinstance(value, list):
                object.__setattr__(self, name, tuple(value))
        object.__setattr__(self, "neural_overrides", tuple(
            (name, tuple(value) if isinstance(value, list) else value)
            for name, value in overrides))

    def design_key(self) -> RunSpec:
        """The spec with what the gain design does not depend on set to defaults."""
        return replace(self, controller="nc", loads=(), seed=0, mass_scale=1.0,
                       neural_overrides=())


@dataclass(frozen=True)
class RunResult:
    """A finished run: the rollout, the plant at t_f, the design used and a summary."""

    rollout: Rollout
    plant: Plant
    design: GainDesign
    summary: dict[str, Any]


@dataclass(frozen=True)
class Prepared:
    """A spec made concrete for one arm: everything but the controller's state.

    Attributes:
        spec: the run.
        q0: initial positions [rad].
        q_ref: target positions [rad].
        reference: the desired motion.
        plant_config: the plant's settings (noise seeded from the run seed).
        design: the gains, with the spec's NeuralConfig overrides applied.
        weight_seed: seed of the initial weights.
    """

    spec: RunSpec
    q0: np.ndarray
    q_ref: np.ndarray
    reference: Reference
    plant_config: PlantConfig
    design: GainDesign
    weight_seed: int

    def context(self, robot: Robot) -> dict[str, Any]:
        """What the run was, for its summary."""
        spec = self.spec
        neural = replace(self.design.neural, seed=self.weight_seed)
        return dict(
            robot=robot.name, joints=robot.joint_names, locked_joints=robot.locked_joints,
            controller=spec.controller, reference=spec.reference, q0_rad=self.q0.tolist(),
            q_ref_rad=self.q_ref.tolist(), gains=self.design.summary(), noise=spec.noise,
            mass_scale=spec.mass_scale, seed=spec.seed, neural=jsonable(asdict(neural)))


def run_seeds(seed: int) -> tuple[int, int]:
    """Independent (noise, weights) seeds derived from one run seed."""
    noise, weights = np.random.SeedSequence(seed).spawn(2)
    return int(noise.generate_state(1)[0]), int(weights.generate_state(1)[0])


def default_q0(robot: Robot) -> np.ndarray:
    """The start pose of the arm when none is given [rad].

    The catalog's (``Robot.default_poses``) if it has one, else neutral moved inside the
    joint limits (with a 5 % margin) where it lies outside.
    """
    if robot.default_poses is not None:
        return np.array(robot.default_poses[0], dtype=float)
    low, high = _safe_limits(robot)
    return np.clip(robot.neutral(), low, high)


def default_qref(robot: Robot, q0: np.ndarray) -> np.ndarray:
    """The target of the arm when none is given [rad].

    The catalog's if it has one, else q0 + 0.5 rad with alternating signs, flipped (or
    shortened) to respect the limits.
    """
    if robot.default_poses is not None:
        return np.array(robot.default_poses[1], dtype=float)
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


def prepare(robot: Robot, spec: RunSpec,
            designs: dict[RunSpec, GainDesign] | None = None) -> Prepared:
    """Poses, reference, plant settings and gains of ``spec`` on ``robot``.

    Args:
        robot: the arm.
        spec: the run.
        designs: a cache of designs by :meth:`RunSpec.design_key`, shared between the
            specs of a batch.

    Raises:
        ConfigError: q0 or q_ref has the wrong length, or a bad parameter.
    """
    q0 = default_q0(robot) if spec.q0 is None else _joints(spec.q0, robot, "q0")
    q_ref = (default_qref(robot, q0) if spec.q_ref is None
             else _joints(spec.q_ref, robot, "q_ref"))
    noise_seed, weight_seed = run_seeds(spec.seed)
    plant_config = PlantConfig(dt=spec.dt, substeps=spec.substeps, integrator=spec.integrator,
                               noise=TorqueNoise(spec.noise, seed=noise_seed),
                               load_changes=spec.loads)
    reference = make_reference(spec, q0, q_ref)
    key = spec.design_key()
    design = (designs or {}).get(key)
    if design is None:
        probe = replace(plant_config, noise=TorqueNoise(spec.noise,
                                                        seed=spec.identification_seed))
        design = get_design(spec.gains)(DesignTask(robot, q0, reference, spec.duration, probe))
        if designs is not None:
            designs[key] = design
    if spec.neural_overrides:
        design = replace(design, neural=replace(design.neural, **dict(spec.neural_overrides)))
    return Prepared(spec, q0, q_ref, reference, plant_config, design, weight_seed)


def execute(robot: Robot, spec: RunSpec, *, progress: bool = False, label: str | None = None,
            checkpoint: Callable[[RunResult], None] | None = None,
            checkpoint_every: float = 5.0) -> RunResult:
    """Run ``spec`` on ``robot`` and summarise it.

    Args:
        robot: the arm.
        spec: the run.
        progress: show a progress bar.
        label: text in front of the progress bar (default: robot and controller).
        checkpoint: receives the partial result every ``checkpoint_every`` seconds of wall
            time (its summary says ``"status": "running"``).
        checkpoint_every: wall time between two checkpoints [s].
    """
    prepared = prepare(robot, spec)
    controller = get_controller(spec.controller).build(
        robot, prepared.design, seed=prepared.weight_seed, mass_scale=spec.mass_scale)
    plant = Plant(robot, prepared.plant_config, q0=prepared.q0)
    start = time.perf_counter()
    context = prepared.context(robot)

    def result(rollout: Rollout) -> RunResult:
        summary = rollout.summary()
        summary.update(context, wall_time_s=time.perf_counter() - start)
        if len(rollout.t):
            summary.update(
                gravity_torque_at_reference=plant.gravity_torque(
                    prepared.reference(spec.duration)[0]).tolist(),
                torque_comparison=rollout.torque_comparison(1.0))
        return RunResult(rollout, plant, prepared.design, summary)

    def on_checkpoint(rollout: Rollout) -> None:
        if checkpoint is not None:
            partial = result(rollout)
            partial.summary.update(status="running", partial=True)
            checkpoint(partial)

    rollout = simulate(plant, controller, prepared.reference,
                       SimulationConfig(duration=spec.duration, progress=progress,
                                        label=label or f"{robot.name} {spec.controller}",
                                        checkpoint_every=checkpoint_every),
                       checkpoint=on_checkpoint if checkpoint is not None else None)
    return result(rollout)


def execute_batch(robot: Robot, specs: Sequence[RunSpec], *, threads: int = 2,
                  progress: bool = False) -> BatchResult:
    """Run ``specs`` together through :func:`rnc.batch.run_batch`, same steps as :func:`execute`.

    Specs with equal :meth:`RunSpec.design_key` share one gain design.

    Raises:
        ConfigError: the specs cannot share a batch (a controller the batch cannot run,
            different periods, durations or hidden sizes, a reference other than a step,
            sub-steps or another integrator).
    """
    if not specs:
        raise ConfigError("a batch needs at least one run")
    first = specs[0]
    for spec in specs:
        if not get_controller(spec.controller).batchable:
            raise ConfigError(f"controller {spec.controller!r} cannot run in a batch")
        if (spec.dt, spec.duration) != (first.dt, first.duration):
            raise ConfigError("every run of a batch needs the same dt and duration")
        if (spec.reference, spec.substeps, spec.integrator) != ("step", 1,
                                                                "semi_implicit_euler"):
            raise ConfigError("a batch runs step references with one semi-implicit Euler "
                              "step per period")
    designs: dict[RunSpec, GainDesign] = {}
    prepared = [prepare(robot, spec, designs) for spec in specs]
    members = [BatchMember(tuple(p.q0), tuple(p.q_ref),
                           replace(p.design.neural, seed=p.weight_seed), noise=p.spec.noise,
                           noise_seed=p.plant_config.noise.seed,  # type: ignore[union-attr]
                           loads=p.spec.loads) for p in prepared]
    return run_batch(robot, members, duration=first.duration, dt=first.dt, threads=threads,
                     progress=progress)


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
