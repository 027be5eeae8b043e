"""The poses a run starts from and goes to: the defaults, and given ones checked.

A catalog arm has its own (``Robot.default_poses``); any other arm starts at its neutral
pose moved inside its ranges and steps :data:`DEFAULT_STEP` per joint, alternating in
sign, clear of the limits by :data:`LIMIT_MARGIN` of each range.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np

from ..exceptions import ConfigError
from ..sim.references import nearest_turn
from ..sim.trajectory import Trajectory
from ..urdf.robot import Robot

#: Default step per driven joint from q0 [rad], alternating in sign.
DEFAULT_STEP = 0.5
#: Share of each joint's range kept clear of its limits by default poses.
LIMIT_MARGIN = 0.05


def default_q0(robot: Robot) -> np.ndarray:
    """The start pose of the arm when none is given [rad].

    The catalog's (``Robot.default_poses``) if it has one, else neutral moved inside the
    joint limits (with a 5 % margin) where it lies outside.
    """
    if robot.default_poses is not None:
        return np.array(robot.default_poses[0], dtype=float)
    low, high = safe_limits(robot)
    return np.clip(robot.neutral(), low, high)


def default_qref(robot: Robot, q0: np.ndarray) -> np.ndarray:
    """The target of the arm when none is given [rad].

    The catalog's if it has one, else q0 + 0.5 rad with alternating signs, flipped (or
    shortened) to respect the limits.
    """
    if robot.default_poses is not None:
        return np.array(robot.default_poses[1], dtype=float)
    low, high = safe_limits(robot)
    sign = np.where(np.arange(robot.nv) % 2 == 0, 1.0, -1.0)
    target = q0 + DEFAULT_STEP * sign
    outside = (target > high) | (target < low)
    target[outside] = q0[outside] - DEFAULT_STEP * sign[outside]
    return np.clip(target, low, high)


def resolve_poses(robot: Robot, q0: Sequence[float] | None, q_ref: Sequence[float] | None,
                  allow_outside_limits: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """q0 and q_ref of a run (None: the defaults), inside the joint ranges unless allowed.

    A continuous joint's target is the angle of q_ref nearest q0 (the shortest way), said
    on stderr where that is not the one given.
    """
    start = default_q0(robot) if q0 is None else _joints(q0, robot, "q0")
    target = (default_qref(robot, start) if q_ref is None
              else _joints(q_ref, robot, "q_ref"))
    nearest = nearest_turn(target, start, robot.continuous)
    turned = np.flatnonzero(np.abs(nearest - target) > 1e-12)
    if len(turned):
        print("note: continuous joint target " + ", ".join(
            f"{robot.joint_names[j]} {target[j]:g} -> {nearest[j]:g} rad" for j in turned)
            + ": the same angle, reached the shortest way from q0", file=sys.stderr, flush=True)
    target = nearest
    if not allow_outside_limits:
        _check_ranges(robot, {"q0": start, "q_ref": target})
    return start, target


def trajectory_poses(robot: Robot, trajectory: Trajectory, allow_outside_limits: bool = False
                     ) -> tuple[np.ndarray, np.ndarray]:
    """A trajectory's q0 and q_ref: its first and last waypoints, in the arm's joint order.

    Followed as written (no nearest turn of a continuous joint); inside the joint ranges
    unless allowed (the whole curve is checked by the run's plan).
    """
    positions = trajectory.for_joints(robot.joint_names).positions
    start, target = positions[0].copy(), positions[-1].copy()
    if not allow_outside_limits:
        _check_ranges(robot, {"q0": start, "q_ref": target})
    return start, target


def _check_ranges(robot: Robot, poses: dict[str, np.ndarray]) -> None:
    """Refuse a pose outside the joint ranges, naming it, the joint and the range."""
    limits = robot.joint_limits
    for name, pose in poses.items():
        outside = (pose < limits.lower) | (pose > limits.upper)
        if outside.any():
            j = int(np.flatnonzero(outside)[0])
            raise ConfigError(
                f"{name} of {robot.joint_names[j]} is {pose[j]:g} rad, outside its range "
                f"[{limits.lower[j]:g}, {limits.upper[j]:g}] (--allow-outside-limits to "
                "insist)")


def safe_limits(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The joint ranges less :data:`LIMIT_MARGIN` at each end (unbounded: as they are) [rad]."""
    limits = robot.joint_limits
    low, high = limits.lower, limits.upper
    finite = np.isfinite(low) & np.isfinite(high)
    margin = np.where(finite, LIMIT_MARGIN * np.where(finite, high - low, 0.0), 0.0)
    return low + margin, high - margin


def _joints(values: Sequence[float], robot: Robot, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape != (robot.nv,):
        raise ConfigError(f"{name} needs {robot.nv} values (joints {robot.joint_names}), "
                          f"got {len(values)}")
    return array
