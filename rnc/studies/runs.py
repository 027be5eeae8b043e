"""One run as data, and the one pipeline that executes it.

A :class:`RunSpec` says everything about a run; :func:`execute` runs one through
:func:`rnc.sim.simulation.simulate` and :func:`execute_batch` runs many at once through
:func:`rnc.sim.batch.run_batch`, each with the same steps: poses, reference, plant, gain
design (registered by name in :mod:`rnc.design.tuning`), controller (registered by name in
:mod:`rnc.control`). ``rnc paper`` (a :class:`~rnc.studies.scenarios.Scenario` makes a spec),
``rnc run``, ``rnc compare`` and ``rnc sweep`` all go through here.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from .._io import jsonable
from ..budgets import (
    MAX_WALL_TIME,
    batch_step_seconds,
    check_design_steps,
    check_wall_time,
    run_steps,
    step_seconds,
)
from ..control import ControllerSetup, get_controller
from ..design.feasibility import breakaway_times, check_breakaway
from ..design.identification import identify_inertia
from ..design.tuning import DesignTask, GainDesign, get_design, unfit_text
from ..exceptions import ConfigError, UnknownNameError
from ..sim.batch import BatchMember, BatchResult, run_batch
from ..sim.conditions import Conditions, robot_friction
from ..sim.disturbances import LoadChange, TorqueNoise
from ..sim.metrics import TOLERANCE
from ..sim.plant import INTEGRATORS, Integrator, Plant, PlantConfig, effort_limits
from ..sim.references import (
    REFERENCES,
    MoveOptions,
    QuinticReference,
    Reference,
    SineReference,
    StepReference,
    quintic_move_time,
)
from ..sim.rollout import Rollout
from ..sim.simulation import ON_LIMIT, SimulationConfig, check_log_every, check_memory, simulate
from ..sim.trajectory import (
    TRAJECTORY,
    Trajectory,
    TrajectoryReference,
    check_run_fields,
    described,
    fitted,
)
from ..urdf.robot import Robot
from ..urdf.scaling import scaled_robot
from .holding import Holding, notice

# default_q0 and default_qref are the pipeline's names too: callers import them from here.
from .poses import default_q0 as default_q0
from .poses import default_qref as default_qref
from .poses import resolve_poses, trajectory_poses
from .seeds import run_seeds as run_seeds
from .seeds import sensor_seed

#: t_f of a step or sine run when none is given [s].
DEFAULT_DURATION = 10.0
#: After a move, the slowest (integral) mode of the design must decay this many e-folds
#: (e^-7 is about 1e-3) before t_f.
SETTLING_E_FOLDS = 7.0
#: The shortest settling time added to a move [s], and the verdict's window after it [s].
MIN_SETTLING = 2.0
VERDICT_WINDOW = 1.0
#: A move's torques are checked by the design over the move and this long after it [s].
FIT_TAIL = 2.0



@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one run (hashable: equal specs are the same run).

    Attributes:
        controller: a name of :data:`rnc.control.CONTROLLERS` (``nc``: the paper's).
        q0: initial positions [rad]; None: :func:`default_q0`.
        q_ref: target positions [rad]; None: :func:`default_qref`.
        reference: ``quintic`` (the default: a smooth move, timed from the limits when
            ``move_time`` is None), ``step`` (the paper's), ``sine`` (amplitude
            |q_ref - q0| around q0, ``frequency``) or ``trajectory`` (``trajectory``'s
            waypoints, from its first to its last; q0, q_ref and the move time are its).
        duration: t_f [s]; None: for a quintic, the move time plus a settling time from the
            design (:func:`settling_time_after`), else :data:`DEFAULT_DURATION`.
        dt: control period [s].
        substeps: physics sub-steps per control period.
        integrator: the plant's integrator.
        noise: torque noise amplitude A_WN [N m], scalar or per joint.
        loads: link-mass changes.
        gains: a name of :data:`rnc.design.tuning.GAIN_DESIGNS`: ``auto`` (identified inertia,
            model-free), ``model`` (Pinocchio's mass matrix along the reference), ``paper``
            (15, 50, 2).
        seed: run seed (the noise and the initial weights get independent seeds from it).
        identification_seed: seed of the torque and sensor noise during ``auto``'s
            identification; not derived from ``seed``, so that the runs of a study that
            differ only by seed share one design.
        mass_scale: factor on the masses of the model-based baselines' model.
        inertia_scale: factor on every link's mass and rotational inertia of the arm the
            run drives (:func:`rnc.urdf.scaling.scaled_robot`): the arm changed after its
            design, whose identification, gains and models saw it as loaded (1: the same
            arm).
        move_time: duration of the quintic move [s]; None: the shortest that keeps the
            move within shares of the velocity and effort limits
            (:func:`rnc.sim.references.quintic_move_time`, with the identified inertia).
        frequency: frequency of the sine reference [Hz].
        neural_overrides: NeuralConfig fields set on top of the gain design, as
            (name, value) pairs (a mapping is accepted).
        effort_limit_scale: the actuators saturate at the URDF's effort limits times this;
            None: no saturation, and the controller and the design know no limits.
        on_limit: what a passed limit does: ``fail`` (default), ``stop`` or ``ignore``
            (:attr:`rnc.sim.simulation.SimulationConfig.on_limit`).
        tolerance: converged when the error stays below this over the last second [rad].
        allow_outside_limits: accept q0 and q_ref outside the joints' ranges.
        conditions: the world's imperfections (friction, rotor inertia, actuators,
            sensors: :class:`~rnc.sim.conditions.Conditions`); their noise is seeded from
            ``seed``. Default: the URDF's joint dynamics, nothing else.
        log_every: log every N-th control step (:attr:`SimulationConfig.log_every`). The
            run's metrics cover every step whatever N, so it is not part of what makes two
            specs the same run (equality, hash, :meth:`design_key`): only of what is kept.
        trajectory: the waypoints of a ``trajectory`` reference (``--trajectory FILE``;
            :class:`~rnc.sim.trajectory.TrajectoryReference` interpolates them), checked
            against the joint ranges and velocity limits before the run.
    """

    controller: str = "nc"
    q0: tuple[float, ...] | None = None
    q_ref: tuple[float, ...] | None = None
    reference: str = "quintic"
    duration: float | None = None
    dt: float = 1e-3
    substeps: int = 1
    integrator: Integrator = "semi_implicit_euler"
    noise: float | tuple[float, ...] = 0.0
    loads: tuple[LoadChange, ...] = ()
    gains: str = "auto"
    seed: int = 0
    identification_seed: int = 0
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    move_time: float | None = None
    frequency: float = 0.2
    neural_overrides: tuple[tuple[str, Any], ...] | Mapping[str, Any] = field(
        default_factory=tuple)
    effort_limit_scale: float | None = 1.0
    on_limit: str = "fail"
    tolerance: float = TOLERANCE
    allow_outside_limits: bool = False
    conditions: Conditions = field(default_factory=Conditions)
    log_every: int = field(default=1, compare=False)
    trajectory: Trajectory | None = None

    def __post_init__(self) -> None:
        check_log_every(self.log_every)
        get_controller(self.controller)
        get_design(self.gains)
        if self.reference not in (*REFERENCES, TRAJECTORY):
            raise UnknownNameError("reference", self.reference, (*REFERENCES, TRAJECTORY))
        check_run_fields(self.reference, self.trajectory, [
            name for name in ("q0", "q_ref", "move_time") if getattr(self, name) is not None])
        if self.integrator not in INTEGRATORS:
            raise UnknownNameError("integrator", self.integrator, INTEGRATORS)
        for name in ("duration", "move_time"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0.0):
                raise ConfigError(f"{name} must be > 0 [s], got {value}")
        if self.on_limit not in ON_LIMIT:
            raise UnknownNameError("on-limit policy", self.on_limit, ON_LIMIT)
        for name in ("seed", "identification_seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"{name} must be a whole number >= 0, got {value!r}")
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ConfigError(f"dt must be > 0 [s], got {self.dt}")
        if self.duration is not None:
            run_steps(self.duration, self.dt)
        for name in ("mass_scale", "inertia_scale", "frequency"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value}")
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
        """The spec with what the move and the gains do not depend on set to defaults."""
        return replace(self, controller="nc", loads=(), seed=0, mass_scale=1.0,
                       inertia_scale=1.0, neural_overrides=(), on_limit="fail",
                       tolerance=TOLERANCE)


@dataclass(frozen=True)
class RunResult:
    """A finished run: the rollout, the plant at t_f, the design used and a summary."""

    rollout: Rollout
    plant: Plant
    design: GainDesign
    summary: dict[str, Any]

    def __repr__(self) -> str:
        return f"RunResult({self.rollout!r}, gains {self.design.source})"

    def _repr_html_(self) -> str:
        """A notebook's view: the run's summary, its gains, a small figure."""
        from ..viz.notebook import run_html

        return run_html(self)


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
        duration: t_f [s].
        move_time: the quintic's move time [s], None for other references.
        effort_limit: the actuators' torque limits, which the plant applies and the
            controller knows [N m] (inf: none), or None without saturation.
    """

    spec: RunSpec
    q0: np.ndarray
    q_ref: np.ndarray
    reference: Reference
    plant_config: PlantConfig
    design: GainDesign
    weight_seed: int
    duration: float
    move_time: float | None
    effort_limit: np.ndarray | None

    def context(self, robot: Robot) -> dict[str, Any]:
        """What the run was, for its summary."""
        spec = self.spec
        neural = replace(self.design.neural, seed=self.weight_seed)
        extra = {} if spec.trajectory is None else {"trajectory": described(spec.trajectory)}
        return dict(
            robot=robot.name, joints=robot.joint_names, locked_joints=robot.locked_joints,
            controller=spec.controller, reference=spec.reference, q0_rad=self.q0.tolist(),
            q_ref_rad=self.q_ref.tolist(), move_time_s=self.move_time,
            gains=self.design.summary(), noise=spec.noise,
            mass_scale=spec.mass_scale, inertia_scale=spec.inertia_scale, seed=spec.seed,
            neural=jsonable(asdict(neural)),
            conditions=jsonable(asdict(self.plant_config.conditions)),
            log_every=spec.log_every, **extra)

    def about(self) -> dict[str, Any]:
        """What the run was, kept in its rollout (:attr:`Rollout.about`) for captions."""
        spec, design = self.spec, self.design
        return jsonable(dict(
            controller=spec.controller, gains=spec.gains, gains_source=design.source,
            bandwidth_rad_s=float(design.bandwidth) if np.isfinite(design.bandwidth) else None,
            reference=spec.reference, move_time_s=self.move_time, noise=spec.noise,
            loads=[asdict(load) for load in spec.loads],
            effort_limit_scale=spec.effort_limit_scale, seed=spec.seed,
            conditions=asdict(replace(self.plant_config.conditions, seed=0))))


def make_reference(spec: RunSpec, q0: np.ndarray, q_ref: np.ndarray,
                   move_time: float | None = None,
                   trajectory: Trajectory | None = None) -> Reference:
    """The reference of the spec, from q0 to q_ref (a quintic over ``move_time`` [s]).

    ``trajectory``: the spec's waypoints in the arm's joint order, for a trajectory.
    """
    if spec.reference == TRAJECTORY:
        return TrajectoryReference(trajectory or spec.trajectory)  # type: ignore[arg-type]
    if spec.reference == "step":
        return StepReference(tuple(q_ref))
    if spec.reference == "quintic":
        time = move_time or spec.move_time
        if time is None:
            raise ConfigError("a quintic reference needs a move time")
        return QuinticReference(tuple(q0), tuple(q_ref), time)
    return SineReference(tuple(q0), tuple(np.abs(q_ref - q0)), spec.frequency)


@dataclass(frozen=True)
class _Plan:
    """What a spec's runs share whatever their seed: the move, its duration, the gains."""

    reference: Reference
    move_time: float | None
    duration: float
    design: GainDesign
    start: np.ndarray
    target: np.ndarray


def prepare(robot: Robot, spec: RunSpec, plans: dict[RunSpec, Any] | None = None, *,
            progress: bool = False) -> Prepared:
    """Poses, reference, plant settings and gains of ``spec`` on ``robot``.

    Args:
        robot: the arm.
        spec: the run.
        plans: a cache of moves and designs by :meth:`RunSpec.design_key`, shared between
            the specs of a batch.
        progress: the identification and the gain design show a progress bar when they
            take more than a second (many joints).

    Raises:
        ConfigError: q0 or q_ref has the wrong length or lies outside the joint ranges,
            or a bad parameter.
    """
    if spec.trajectory is not None:  # its first and last waypoints
        q0, q_ref = trajectory_poses(robot, spec.trajectory, spec.allow_outside_limits)
    else:
        q0, q_ref = resolve_poses(robot, spec.q0, spec.q_ref, spec.allow_outside_limits)
    if spec.duration is not None:  # before any work: a log that cannot fit is refused now
        check_memory(run_steps(spec.duration, spec.dt), robot.nv, dt=spec.dt,
                     log_every=spec.log_every)
    noise = np.asarray(spec.noise, dtype=float)
    if noise.ndim > 1 or noise.size not in (1, robot.nv):
        raise ConfigError(f"noise needs one amplitude or {robot.nv} (joints "
                          f"{robot.joint_names}), got {spec.noise!r}")
    noise_seed, weight_seed = run_seeds(spec.seed)
    plant_config = PlantConfig(dt=spec.dt, substeps=spec.substeps, integrator=spec.integrator,
                               noise=TorqueNoise(spec.noise, seed=noise_seed),
                               load_changes=spec.loads,
                               effort_limit_scale=spec.effort_limit_scale,
                               conditions=replace(spec.conditions,
                                                  seed=sensor_seed(spec.seed)))
    effort = (None if spec.effort_limit_scale is None
              else effort_limits(robot, spec.effort_limit_scale))
    key = spec.design_key()
    plan = (plans or {}).get(key)
    if plan is None:
        try:
            with np.errstate(over="raise", invalid="raise"):
                plan = _plan(robot, spec, q0, q_ref, plant_config, effort, progress)
        except (np.linalg.LinAlgError, FloatingPointError, OverflowError,
                ZeroDivisionError) as error:
            # Extreme inputs (a 100 s period, 1e300 N m of noise, 1e-12 kg links) leave the
            # identification or the design nothing finite to work with.
            raise ConfigError(
                f"the {spec.gains!r} gain design failed for dt = {spec.dt} s and noise "
                f"{spec.noise!r} ({error}); check the period, the noise and the arm's "
                "masses") from error
        if plans is not None:
            plans[key] = plan
    if spec.duration is None:  # its duration came with the plan (cached without log_every)
        check_memory(run_steps(plan.duration, spec.dt), robot.nv, dt=spec.dt,
                     log_every=spec.log_every)
    design = plan.design
    if spec.neural_overrides:
        design = replace(design, neural=replace(design.neural, **dict(spec.neural_overrides)))
    return Prepared(spec, plan.start, plan.target, plan.reference, plant_config, design,
                    weight_seed, plan.duration, plan.move_time, effort)


def _plan(robot: Robot, spec: RunSpec, q0: np.ndarray, q_ref: np.ndarray,
          plant_config: PlantConfig, effort: np.ndarray | None, progress: bool) -> _Plan:
    """The move (timed from the limits when asked), the gains that fit it, t_f."""
    # The probe's noises have seeds of their own, not the run's: runs that differ only by
    # seed share one design.
    probe = replace(plant_config, load_changes=(),
                    noise=TorqueNoise(spec.noise, seed=spec.identification_seed),
                    conditions=replace(plant_config.conditions,
                                       seed=sensor_seed(spec.identification_seed)))
    limits = robot.joint_limits
    # The shortest window the design could check, before an identification at this dt.
    check_design_steps(min(spec.duration or np.inf, MoveOptions().min_time + FIT_TAIL),
                       spec.dt)
    # Checked first, before the identification's cost; its move: up to the last waypoint.
    trajectory = None if spec.trajectory is None else fitted(
        spec.trajectory, robot, spec.dt, effort, ranges=not spec.allow_outside_limits)
    estimate = None
    move_time = spec.move_time if trajectory is None else trajectory.end_time
    if spec.gains != "model" and (effort is not None or (spec.reference == "quintic"
                                                         and move_time is None)):
        # Model-free: the identification that `auto` designs from, and its G(q0).
        estimate = identify_inertia(Plant(robot, probe, q0=q0), progress=progress)
    if effort is not None and spec.reference in ("quintic", "step", TRAJECTORY):
        holding = Holding(robot, probe, q0, estimate, progress)
        if spec.q0 is None and trajectory is None:
            q0, q_ref = holding.start(q0, q_ref, effort, default_target=spec.q_ref is None)
            estimate = holding.estimate
        q_ref = holding.target(q0, q_ref, effort,
                               given=spec.q_ref is not None or trajectory is not None)
    if spec.reference == "quintic" and move_time is None:
        inertia = robot.mass_matrix(q0) if estimate is None else estimate.inertia
        move_time = quintic_move_time(q_ref - q0, inertia,
                                      limits.effort if effort is None else effort,
                                      limits.velocity)
    reference = make_reference(spec, q0, q_ref, move_time, trajectory)
    # The peak torque comes with the move (or the step) and the first transient.
    checked = min(spec.duration or np.inf,
                  DEFAULT_DURATION if move_time is None else move_time + FIT_TAIL)
    check_design_steps(checked, spec.dt)
    design = get_design(spec.gains)(DesignTask(robot, q0, reference, checked, probe,
                                               estimate=estimate, effort=effort,
                                               progress=progress))
    if design.fits_limits is False:
        notice(unfit_text(design, robot.joint_names, effort,
                          robot.joint_limits.velocity, spec.reference))
    duration = spec.duration or (DEFAULT_DURATION if move_time is None
                                 else move_time + settling_time_after(design))
    _check_stiction(robot, plant_config.conditions, design, q_ref - q0, duration,
                    given=spec.duration is not None)
    return _Plan(reference, move_time, duration, design, q0, q_ref)


def _check_stiction(robot: Robot, conditions: Conditions, design: GainDesign,
                    move: np.ndarray, duration: float, given: bool) -> None:
    """Refuse a run whose gains would not break a joint's stiction before it ends.

    ``given``: the user chose the duration; then it is said on stderr, and the run goes.
    """
    from ..control.pid import pid_gains

    coulomb = robot_friction(conditions, robot)[1]
    if not coulomb.any():
        return
    kp, ki, _ = pid_gains(design.neural, robot.nv)
    times = breakaway_times(kp, ki, move, coulomb)
    check_breakaway(robot.joint_names, times, coulomb, duration, conditions.coulomb_share,
                    robot.joint_limits.effort, notice if given else None)


def settling_time_after(design: GainDesign) -> float:
    """How long a run goes on after its move [s].

    The design's slowest mode decays :data:`SETTLING_E_FOLDS` e-folds (at least
    :data:`MIN_SETTLING`), then the verdict's last second.
    """
    # The integrator pole p_i is 2 psi in every design (psi = p_i / 2; the paper's psi = 2).
    slowest = 2.0 * design.neural.psi
    return max(MIN_SETTLING, SETTLING_E_FOLDS / slowest) + VERDICT_WINDOW


#: What a run over the wall-time budget may change.
SHORTER = "or shorten --duration or lengthen --dt"


def run_seconds(robot: Robot, prepared: Prepared) -> tuple[float, str]:
    """A prepared run's estimated wall time [s], and what the estimate counts.

    The cost per step is :func:`rnc.budgets.step_seconds`'s; the counts (steps, joints,
    hidden neurons) are for messages.
    """
    spec, hidden = prepared.spec, prepared.design.neural.hidden
    steps = run_steps(prepared.duration, spec.dt)
    return (steps * step_seconds(robot.nv, hidden, spec.substeps),
            f"{steps} steps x {robot.nv} joints, m = {hidden}")


def execute(robot: Robot, spec: RunSpec, *, progress: bool = False, label: str | None = None,
            checkpoint: Callable[[RunResult], None] | None = None,
            checkpoint_every: float = 5.0,
            plans: dict[RunSpec, Any] | None = None,
            max_wall_time: float | None = MAX_WALL_TIME) -> RunResult:
    """Run ``spec`` on ``robot`` and summarise it.

    Args:
        robot: the arm.
        spec: the run.
        progress: show a progress bar.
        label: text in front of the progress bar (default: robot and controller).
        checkpoint: receives the partial result every ``checkpoint_every`` seconds of wall
            time (its summary says ``"status": "running"``).
        checkpoint_every: wall time between two checkpoints [s].
        plans: moves and designs already made for this robot (:func:`prepare`).
        max_wall_time: refuse a run estimated to take longer [s]
            (:func:`rnc.budgets.check_wall_time`: ``math.inf`` lifts it, None skips the
            estimate, which the caller made).

    Raises:
        ConfigError: a bad spec for this arm, or a run over a budget (rnc.budgets).
    """
    prepared = prepare(robot, spec, plans, progress=progress)
    seconds, counts = run_seconds(robot, prepared)
    check_wall_time(seconds, f"the run ({counts})", max_wall_time, SHORTER)
    controller = get_controller(spec.controller).build(ControllerSetup(
        robot, prepared.design, prepared.weight_seed, spec.mass_scale, prepared.effort_limit))
    plant = Plant(scaled_robot(robot, spec.inertia_scale), prepared.plant_config,
                  q0=prepared.q0)
    start = time.perf_counter()
    context, about = prepared.context(robot), prepared.about()

    def result(rollout: Rollout) -> RunResult:
        rollout = replace(rollout, about=about)
        summary = rollout.summary()
        summary.update(context, wall_time_s=time.perf_counter() - start)
        if len(rollout.t):
            summary.update(
                gravity_torque_at_reference=plant.gravity_torque(
                    prepared.reference(prepared.duration)[0]).tolist(),
                torque_comparison=rollout.torque_comparison(1.0))
        return RunResult(rollout, plant, prepared.design, summary)

    def on_checkpoint(rollout: Rollout) -> None:
        if checkpoint is not None:
            # Saved as interrupted: if the process dies now, the file says it is partial.
            partial = result(replace(rollout, interrupted=True, stop_reason=(
                f"partial: checkpoint at t = {rollout.duration:.4f} s of a running run")))
            partial.summary.update(status="running", partial=True)
            checkpoint(partial)

    rollout = simulate(plant, controller, prepared.reference,
                       SimulationConfig(duration=prepared.duration, progress=progress,
                                        label=label or f"{robot.name} {spec.controller}",
                                        checkpoint_every=checkpoint_every,
                                        on_limit=spec.on_limit, tolerance=spec.tolerance,
                                        log_every=spec.log_every),
                       checkpoint=on_checkpoint if checkpoint is not None else None)
    return result(rollout)


def execute_batch(robot: Robot, specs: Sequence[RunSpec], *, threads: int | None = None,
                  progress: bool = False, plans: dict[RunSpec, Any] | None = None,
                  log_every: int | None = None,
                  max_wall_time: float | None = MAX_WALL_TIME) -> BatchResult:
    """Run ``specs`` together through :func:`rnc.sim.batch.run_batch`, as :func:`execute` does.

    Every member is the same run as :func:`execute` of its spec, bit for bit (its
    rollout keeps the first and the last step unless ``log_every`` asks for more); the
    paper's law runs batched, every other controller arm by arm. Specs with equal
    :meth:`RunSpec.design_key` share one gain design (and with those in ``plans``, which
    the batch adds its own to: :func:`prepare`). ``max_wall_time`` is :func:`execute`'s,
    for the whole batch.

    Raises:
        ConfigError: the specs cannot share a batch (different periods, durations, limit
            policies, tolerances, sub-steps, integrators or inertia scales), or a batch
            over a budget.
    """
    if not specs:
        raise ConfigError("a batch needs at least one run")
    first = specs[0]
    shared = ("dt", "on_limit", "tolerance", "substeps", "integrator", "inertia_scale")
    for spec in specs:
        differ = [name for name in shared if getattr(spec, name) != getattr(first, name)]
        if differ:
            raise ConfigError(f"every run of a batch needs the same {', '.join(differ)}")
    plans = {} if plans is None else plans
    prepared = [prepare(robot, spec, plans, progress=progress) for spec in specs]
    if len({p.duration for p in prepared}) != 1:
        raise ConfigError("every run of a batch needs the same duration (give one)")
    steps = run_steps(prepared[0].duration, first.dt)
    hidden = max(p.design.neural.hidden for p in prepared)
    check_wall_time(steps * batch_step_seconds(robot.nv, hidden, len(specs)),
                    f"the batch ({len(specs)} runs x {steps} steps x {robot.nv} joints, m = "
                    f"{hidden})", max_wall_time)
    members = [_member(robot, p) for p in prepared]
    return run_batch(scaled_robot(robot, first.inertia_scale), members,
                     duration=prepared[0].duration, dt=first.dt,
                     threads=threads, on_limit=first.on_limit, tolerance=first.tolerance,
                     progress=progress, log_every=log_every, substeps=first.substeps,
                     integrator=first.integrator)


def _member(robot: Robot, prepared: Prepared) -> BatchMember:
    """The batch member of a prepared run: its poses, reference, plant and controller."""
    spec = prepared.spec
    entry = get_controller(spec.controller)
    neural = replace(prepared.design.neural, seed=prepared.weight_seed)
    controller = None if entry.batchable else entry.build(ControllerSetup(
        robot, prepared.design, prepared.weight_seed, spec.mass_scale, prepared.effort_limit))
    noise = prepared.plant_config.noise
    return BatchMember(
        tuple(prepared.q0), tuple(prepared.q_ref), neural, noise=spec.noise,
        noise_seed=0 if noise is None else noise.seed, loads=spec.loads,
        conditions=prepared.plant_config.conditions,
        effort_limit=None if prepared.effort_limit is None else tuple(prepared.effort_limit),
        controller=controller, reference=prepared.reference)
