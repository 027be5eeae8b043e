"""The poses of a run the actuators can hold against gravity: its start and its target.

Before a run, a default start that its actuators cannot hold (the neutral pose of an arm
whose shoulder is stretched out past what its motor lifts) is moved to one they can
(:func:`rnc.design.feasibility.holdable_start`), and the target is checked, a default one
shortened (:func:`rnc.design.feasibility.check_target`). G is read where the gain design
reads it: identified model-free at each pose for ``auto``, from the model for ``model``.
"""

from __future__ import annotations

import sys

import numpy as np

from ..design.feasibility import HOLD_SHARE, HoldCheck, check_target, holdable_start
from ..design.identification import InertiaEstimate, identify_inertia
from ..sim.plant import Plant, PlantConfig
from ..urdf.robot import Robot
from .poses import default_qref, safe_limits


class Holding:
    """G at the poses of one run's plan, identified once per pose (or from the model).

    Args:
        robot: the arm.
        probe: the plant the identification probes (the run's, without its loads).
        q0: the pose ``estimate`` was identified at [rad].
        estimate: the run's identification at q0; None: G from the model.
        progress: the identifications show a progress bar when they take over a second.
    """

    def __init__(self, robot: Robot, probe: PlantConfig, q0: np.ndarray,
                 estimate: InertiaEstimate | None, progress: bool = False) -> None:
        self.robot, self.probe, self.progress = robot, probe, progress
        self.estimate = estimate
        self._estimates = {} if estimate is None else {q0.tobytes(): estimate}

    @property
    def kind(self) -> str:
        """Where G comes from: ``"identified"`` or ``"model"``."""
        return "model" if self.estimate is None else "identified"

    def gravity_at(self, pose: np.ndarray) -> np.ndarray:
        """G(pose) [N m]."""
        if self.estimate is None:
            return self.robot.gravity_torque(pose)
        return self._identified(pose).gravity

    def start(self, q0: np.ndarray, q_ref: np.ndarray, effort: np.ndarray, *,
              default_target: bool) -> tuple[np.ndarray, np.ndarray]:
        """A default start moved where the actuators hold it, and its target.

        q0 if it is holdable or no holdable pose is found near it (the target's check
        then refuses it); else the pose found, said on standard error, with the default
        target taken from it when ``default_target``. :attr:`estimate` is then the
        identification at the new start.
        """
        found = holdable_start(q0, self.gravity_at, effort, *safe_limits(self.robot))
        if found is None or np.array_equal(found, q0):  # none found, or q0 holds
            return q0, q_ref
        gravity = self.gravity_at(q0)  # identified once per pose: read again, not redone
        worst = HoldCheck(gravity, effort).worst
        moved = np.flatnonzero(found != q0)
        notice(f"rnc: the default start needs {abs(gravity[worst]):.3g} N m on "
               f"{self.robot.joint_names[worst]} ({self.kind}), more than "
               f"{HOLD_SHARE:.0%} of its effort limit {effort[worst]:.3g} N m; starting "
               "where " + ", ".join(self.robot.joint_names[j] for j in moved)
               + " takes the load off instead: --q0=" + ",".join(f"{x:.6g}" for x in found))
        if self.estimate is not None:
            self.estimate = self._identified(found)
        return found, (default_qref(self.robot, found) if default_target else q_ref)

    def target(self, q0: np.ndarray, q_ref: np.ndarray, effort: np.ndarray, *,
               given: bool) -> np.ndarray:
        """The target if the actuators can hold it (:func:`check_target`)."""
        return check_target(self.robot.joint_names, q0, q_ref, effort, self.gravity_at,
                            "model" if self.estimate is None else "identified at the target",
                            given=given, notice=notice)

    def _identified(self, pose: np.ndarray) -> InertiaEstimate:
        key = np.asarray(pose, dtype=float).tobytes()
        if key not in self._estimates:
            self._estimates[key] = identify_inertia(Plant(self.robot, self.probe, q0=pose),
                                                    progress=self.progress)
        return self._estimates[key]


def notice(line: str) -> None:
    """A line on standard error, before the run: what the plan changed or cannot do."""
    print(line, file=sys.stderr, flush=True)
