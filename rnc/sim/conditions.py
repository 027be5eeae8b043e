"""The real world's imperfections a run meets: joint friction, rotor inertia, actuators, sensors.

:class:`Conditions` holds every one as a field (units in each docstring); the plant
(:mod:`rnc.sim.world`) applies them: friction and armature in the dynamics, the actuators
between the controller's command and the joint (:mod:`rnc.sim.actuators`), the sensors
between the joint and the controller (:mod:`rnc.sim.sensors`). The controller sees only the
sensors' output and the drive's report of the torque it applied; metrics and verdicts use
the true state. Named presets (:data:`CONDITIONS`) describe classes of arm, each number
with its source in the README ("Real-world conditions").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import ConfigError, lookup

if TYPE_CHECKING:
    from ..urdf.robot import Robot

#: How the sensors give the velocity (``Conditions.velocity``).
VELOCITY_ESTIMATES = ("exact", "difference", "filtered")

PerJoint = float | tuple[float, ...]


@dataclass(frozen=True)
class Conditions:
    """The imperfections of a run's world (defaults: ideal but the URDF's joint dynamics).

    Attributes:
        viscous: viscous friction B per joint [N m s/rad or N s/m]; None: the URDF's
            ``<dynamics damping>``.
        coulomb: Coulomb friction F_c per joint [N m or N]: the joint sticks while the
            other torques stay within it; None: the URDF's ``<dynamics friction>``.
        coulomb_share: Coulomb friction as a share of each joint's effort limit, in place
            of ``coulomb`` (a class of drive rather than one arm's numbers; 0 where the
            URDF states no limit); None: ``coulomb``.
        viscous_share: viscous friction as the share of each joint's effort limit it
            exerts at the joint's velocity limit, in place of ``viscous``; None:
            ``viscous``.
        friction_scale: factor on both (a robustness axis; 1: as given).
        armature: rotor inertia per joint, reflected through the gear [kg m^2 or kg]
            (Pinocchio's ``model.armature``), added to the URDF's (0).
        delay: actuation delay: the torque commanded at period k acts from period
            k + delay [periods].
        torque_bandwidth: the drives' first-order torque bandwidth [Hz]; inf: instant.
        encoder_counts: encoder resolution per joint, counts per turn (revolute) or per
            metre (prismatic); None: exact positions.
        velocity: ``exact`` (the joint's, plus ``v_noise``), ``difference`` (backward
            difference of the measured positions) or ``filtered`` (that, through a
            first-order low-pass of ``velocity_time_constant``).
        velocity_time_constant: the low-pass of ``filtered`` [s].
        q_noise: white noise on the measured positions, a standard deviation [rad or m].
        v_noise: white noise on the measured velocities, a standard deviation
            [rad/s or m/s] (on every estimate).
        sensor_delay: the controller sees the measurements (and the drive's report) of
            this many periods ago [periods].
        seed: seed of the sensors' noise (a run sets it from its own seed).
    """

    viscous: PerJoint | None = None
    coulomb: PerJoint | None = None
    coulomb_share: float | None = None
    viscous_share: float | None = None
    friction_scale: float = 1.0
    armature: PerJoint = 0.0
    delay: int = 0
    torque_bandwidth: float = math.inf
    encoder_counts: PerJoint | None = None
    velocity: str = "exact"
    velocity_time_constant: float = 0.0
    q_noise: PerJoint = 0.0
    v_noise: PerJoint = 0.0
    sensor_delay: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("viscous", "coulomb", "armature", "encoder_counts", "q_noise",
                     "v_noise"):
            value = getattr(self, name)
            if isinstance(value, list):
                object.__setattr__(self, name, tuple(value))
                value = tuple(value)
            if value is None:
                continue
            array = np.asarray(value, dtype=float)
            low_ok = array > 0 if name == "encoder_counts" else array >= 0
            if array.ndim > 1 or not np.all(np.isfinite(array) & low_ok):
                sign = "> 0" if name == "encoder_counts" else ">= 0"
                raise ConfigError(f"{name} must be finite and {sign} (one value or one per "
                                  f"joint), got {value!r}")
        for name in ("delay", "sensor_delay", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise ConfigError(f"{name} must be a whole number >= 0, got {value!r}")
        for name in ("friction_scale", "coulomb_share", "viscous_share"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"{name} must be >= 0, got {value}")
        if not self.torque_bandwidth > 0:  # inf allowed: no lag
            raise ConfigError(f"torque_bandwidth must be > 0 [Hz] (inf: none), got "
                              f"{self.torque_bandwidth}")
        if self.velocity not in VELOCITY_ESTIMATES:
            raise ConfigError(f"unknown velocity estimate {self.velocity!r}; valid: "
                              + ", ".join(VELOCITY_ESTIMATES))
        if not (math.isfinite(self.velocity_time_constant)
                and self.velocity_time_constant >= 0):
            raise ConfigError(f"velocity_time_constant must be >= 0 [s], got "
                              f"{self.velocity_time_constant}")

    @property
    def senses_exactly(self) -> bool:
        """The controller reads the true state (no encoder, noise, estimate or delay)."""
        return (self.encoder_counts is None and self.velocity == "exact"
                and not np.any(np.asarray(self.q_noise)) and not np.any(np.asarray(self.v_noise))
                and self.sensor_delay == 0)

    def per_joint(self, name: str, d: int, default: np.ndarray | None = None) -> np.ndarray:
        """Field ``name`` as d values (None: ``default``, else zeros).

        Raises:
            ConfigError: neither one value nor d.
        """
        value = getattr(self, name)
        if value is None:
            return np.zeros(d) if default is None else np.asarray(default, dtype=float)
        array = np.asarray(value, dtype=float)
        if array.ndim == 0:
            return np.full(d, float(array))
        if array.shape != (d,):
            raise ConfigError(f"{name} needs one value or {d} (one per joint), got "
                              f"{len(array)}")
        return array

    def changed(self, **values: Any) -> Conditions:
        """These conditions with some fields set (unknown names refused with the valid)."""
        names = [f.name for f in fields(self)]
        for name in values:
            if name not in names:
                raise ConfigError(f"unknown condition {name!r}; valid: {', '.join(names)}")
        return replace(self, **values)


#: Ideal: no friction, no delay, the true state measured exactly (the paper's assumption).
IDEAL = Conditions(viscous=0.0, coulomb=0.0)


def friction(conditions: Conditions, urdf_damping: np.ndarray, urdf_friction: np.ndarray,
             effort: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(viscous, Coulomb) per joint: the conditions', as shares, or the URDF's; scaled.

    Args:
        conditions: the conditions.
        urdf_damping: the URDF's ``<dynamics damping>`` [N m s/rad].
        urdf_friction: the URDF's ``<dynamics friction>`` [N m].
        effort: the joints' effort limits [N m] (inf: none).
        velocity: the joints' velocity limits [rad/s] (inf: none).
    """
    d = len(urdf_damping)
    scale = conditions.friction_scale
    viscous = conditions.per_joint("viscous", d, urdf_damping)
    coulomb = conditions.per_joint("coulomb", d, urdf_friction)
    known = np.isfinite(effort)
    if conditions.coulomb_share is not None:
        coulomb = np.where(known, conditions.coulomb_share * np.where(known, effort, 0.0), 0.0)
    if conditions.viscous_share is not None:
        rated = known & np.isfinite(velocity)
        viscous = np.where(rated, conditions.viscous_share * np.where(rated, effort, 0.0)
                           / np.where(rated, velocity, 1.0), 0.0)
    return scale * viscous, scale * coulomb


def robot_friction(conditions: Conditions, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(viscous, Coulomb) per joint of ``robot`` (:func:`friction`, from its URDF and limits)."""
    model, limits = robot.model, robot.joint_limits
    return friction(conditions, np.array(model.damping), np.array(model.friction),
                    limits.effort, limits.velocity)


def preset(name: str) -> Conditions:
    """The named conditions (:data:`CONDITIONS`).

    Raises:
        UnknownNameError: naming the presets.
    """
    return lookup(CONDITIONS, "conditions", name)


#: Named conditions; the README ("Real-world conditions") gives each number's source.
CONDITIONS: dict[str, Conditions] = {
    # The paper's world: nothing between the controller and the rigid bodies.
    "ideal": IDEAL,
    # The URDF's joint dynamics (<dynamics damping friction>), nothing else.
    "urdf": Conditions(),
    # A harmonic-drive arm at 1 kHz (KUKA FRI, UR-class): the command acts a period later,
    # drives of about 1 kHz bandwidth, absolute encoders of 2^20 counts a turn, velocity by
    # difference, the friction left after the drive's own compensation.
    "industrial": Conditions(delay=1, torque_bandwidth=1000.0, encoder_counts=2.0**20,
                             velocity="difference", coulomb_share=0.02, viscous_share=0.01),
    # A torque-controlled collaborative arm (Franka FCI at 1 kHz): a period's latency,
    # libfranka's default 100 Hz low-pass on the commanded torque, encoders of 2^18 counts
    # (not published: assumed), velocity by difference, the residual friction identified.
    "collaborative": Conditions(delay=1, torque_bandwidth=100.0, encoder_counts=2.0**18,
                                velocity="difference", coulomb_share=0.013,
                                viscous_share=0.006),
    # Hobby servos (Feetech STS3215: SO-100, SO-101) driven by torque: a period of bus
    # latency, 12-bit encoders (4096 counts a turn), velocity by difference, and the
    # servo's identified friction, back-EMF damping and rotor inertia.
    "hobby": Conditions(viscous=0.60, coulomb=0.0524, armature=0.0284, delay=1,
                        encoder_counts=4096.0, velocity="difference"),
}


def checked_vector(values: Sequence[float], d: int, name: str) -> np.ndarray:
    """``values`` as d finite floats.

    Raises:
        ConfigError: naming the field.
    """
    array = np.asarray(values, dtype=float)
    if array.shape != (d,) or not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} must be {d} finite numbers, got {values!r}")
    return array
