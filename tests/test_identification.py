"""The gravity torque the identification reads, against Pinocchio's (which it never sees).

G = -M a_0 from the pulses' M is only as good as M; the holding torque
(:func:`rnc.design.identification.holding_torque`) is the torque under which the arm
stays still, measured. Each case states what the first guess alone reads, so that the
test shows the holding, not an easy pose.
"""

from __future__ import annotations

import numpy as np
import pytest

from rnc.design.feasibility import HoldCheck
from rnc.design.identification import identify_inertia
from rnc.sim.conditions import CONDITIONS
from rnc.sim.plant import Plant, PlantConfig
from rnc.studies.poses import default_q0
from rnc.urdf.catalog import example_robot_data_share, load_robot
from rnc.urdf.robot import Robot


def _errors(robot: Robot, q: np.ndarray, conditions: str, **options: int) -> np.ndarray:
    """|G_identified - G| per joint, as a share of each effort limit."""
    estimate = identify_inertia(Plant(robot, PlantConfig(conditions=CONDITIONS[conditions]),
                                      q0=q), **options)
    return np.abs(estimate.gravity - robot.gravity_torque(q)) / robot.effort_limits


def test_holding_reads_g_where_the_pulses_misread_m():
    """UR10 at its start, ideal world: the pulses read the shoulder 20x too light, so
    -M a_0 is a third of the shoulder's limit off; held, within 1e-3 of each limit."""
    robot = load_robot("ur10")
    q0 = default_q0(robot)
    assert _errors(robot, q0, "ideal", hold_tries=0).max() > 0.3
    assert _errors(robot, q0, "ideal").max() < 1.5e-3  # the stop: 1e-3 of a limit per step


def test_friction_leaves_g_within_its_coulomb_band():
    """UR5 under industrial (Coulomb 2 % of each limit): stuck and sliding joints make
    the pulses read wrist_1 30x too heavy, and -M a_0 puts 20 N m on it (73 % of its
    28 N m, where G is 0). Held, each joint is within its own stiction band (any torque
    within F_c of G holds a stuck joint), plus the stop's 1e-3 of the limit."""
    robot = load_robot("ur5")
    q0 = default_q0(robot)
    assert _errors(robot, q0, "industrial", hold_tries=0).max() > 0.5
    coulomb = CONDITIONS["industrial"].coulomb_share
    assert np.all(_errors(robot, q0, "industrial") <= 1.1 * coulomb + 1e-3)


@pytest.mark.parametrize("conditions", ["ideal", "industrial"])
def test_a_pose_the_drives_cannot_hold_is_read_past_their_limit(conditions):
    """Baxter's left arm at its neutral start needs 56 N m on left_s1, of 50: at its
    limit the joint still sags, so the G read is at least the limit and the start fails
    the hold check. Under industrial, -M a_0 read 11.8 N m there: a start that holds."""
    root = example_robot_data_share() / "example-robot-data" / "robots"
    locks = ["head_pan", *(f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")),
             *(f"{side}_gripper_{finger}_finger_joint" for side in "lr" for finger in "lr")]
    robot = Robot.from_urdf(root / "baxter_description" / "urdf" / "baxter.urdf",
                            lock_joints=locks)
    q0 = default_q0(robot)
    s1 = robot.joint_names.index("left_s1")
    assert robot.gravity_torque(q0)[s1] < -robot.effort_limits[s1]  # the premise
    plant = Plant(robot, PlantConfig(conditions=CONDITIONS[conditions]), q0=q0)
    estimate = identify_inertia(plant)
    assert estimate.gravity[s1] <= -robot.effort_limits[s1]
    assert not HoldCheck(estimate.gravity, robot.effort_limits).fits


def test_an_arm_without_effort_limits_is_held_without_a_floating_point_error():
    """example-robot-data's simple double pendulum states no effort limits (0: none) and
    hangs at its start with G exactly 0: the drives have no cap to sag at, and G is read
    as 0 with every floating-point error raised (as the run's plan does), not as the NaN
    of 0 x inf (which made `rnc run` refuse the file)."""
    root = example_robot_data_share() / "example-robot-data" / "robots"
    robot = Robot.from_urdf(root / "double_pendulum_description" / "urdf"
                            / "double_pendulum_simple.urdf")
    q0 = default_q0(robot)
    assert not np.any(robot.gravity_torque(q0))  # the premise: a zero torque to hold
    with np.errstate(over="raise", invalid="raise"):
        estimate = identify_inertia(Plant(robot, q0=q0))
    np.testing.assert_array_equal(estimate.gravity, 0.0)


def test_torque_noise_does_not_keep_the_holding_going():
    """UR5 under the arm survey's torque noise (5 rad/s^2 x M_jj, seed 0): -M a_0 is 0.1
    of a limit off; held, within 0.01, and the steps stop at what the repeats resolve
    (twice the standard error of their mean) instead of chasing the noise: at most twice
    the periods of the pulses alone (6.7x when the noise kept the steps going)."""
    from rnc.sim.disturbances import TorqueNoise

    robot = load_robot("ur5")
    q0 = default_q0(robot)
    noise = TorqueNoise(tuple(5.0 * np.diag(robot.mass_matrix(q0))), seed=0)
    config = PlantConfig(noise=noise)
    first = identify_inertia(Plant(robot, config, q0=q0), hold_tries=0)
    held = identify_inertia(Plant(robot, config, q0=q0))
    true, limits = robot.gravity_torque(q0), robot.effort_limits
    assert np.max(np.abs(first.gravity - true) / limits) > 0.05
    assert np.max(np.abs(held.gravity - true) / limits) < 0.01
    assert held.steps < 2 * first.steps
