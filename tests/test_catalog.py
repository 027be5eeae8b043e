"""Loading arms by name and from files: catalog, locked joints, refusals."""

import numpy as np
import pytest

from rnc.catalog import REFUSED, ROBOTS, example_robot_data_share, load_robot
from rnc.exceptions import InvalidUrdfError, UnknownNameError
from rnc.plant import Plant
from rnc.robot import TABLE1_URDF, Robot


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_every_listed_arm_loads_and_stays_finite(name):
    robot = load_robot(name)
    assert robot.nv >= 2 and robot.nq == robot.nv
    assert len(robot.visual_model.geometryObjects) > 0
    plant = Plant(robot, q0=np.clip(robot.neutral(), robot.lower_limits, robot.upper_limits))
    rng = np.random.default_rng(0)
    limit = np.where(np.isfinite(robot.effort_limits), robot.effort_limits, 1.0)
    for _ in range(1000):
        plant.step(rng.uniform(-0.01, 0.01, robot.nv) * limit)
    assert np.all(np.isfinite(plant.q)) and np.all(np.isfinite(plant.v))


def test_panda_fingers_are_locked_by_default():
    panda = load_robot("panda")
    assert panda.nv == 7
    assert set(panda.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert "panda_finger_joint1" not in panda.joint_names
    with pytest.raises(InvalidUrdfError, match=r"panda_finger_joint2.*mimic"):
        load_robot("panda", lock_joints={})
    one = load_robot("panda", lock_joints={"panda_finger_joint1": 0.02})
    assert one.nv == 7  # the mimic finger follows its locked leader
    assert one.locked_joints == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}


def test_urdf_with_package_meshes():
    share = example_robot_data_share()
    path = share / "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
    robot = Robot.from_urdf(path, package_dirs=[share])
    assert robot.nv == 6
    meshes = [obj.meshPath for obj in robot.visual_model.geometryObjects]
    assert all(str(share) in m for m in meshes)


def test_lock_joints_from_file_and_unknown_joint():
    robot = Robot.from_urdf(TABLE1_URDF, lock_joints={"joint3": 0.5})
    assert robot.joint_names == ["joint1", "joint2"]
    with pytest.raises(UnknownNameError, match="valid joints: joint1, joint2, joint3"):
        Robot.from_urdf(TABLE1_URDF, lock_joints=["elbow"])


def test_unknown_robot_lists_names():
    with pytest.raises(UnknownNameError, match=r"valid robots: .*panda.*ur5"):
        load_robot("ur6")


def _urdf(tmp_path, joint_type, extra=""):
    path = tmp_path / f"{joint_type}.urdf"
    inertial = ('<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
                'iyz="0" izz="0.01"/></inertial>')
    path.write_text(
        f'<robot name="r"><link name="a"/><link name="b">{inertial}</link>'
        f'<joint name="j" type="{joint_type}"><parent link="a"/><child link="b"/>'
        f'<axis xyz="0 0 1"/>{extra}</joint></robot>')
    return path


def test_floating_base_is_refused(tmp_path):
    with pytest.raises(InvalidUrdfError, match="type 'floating' is refused"):
        Robot.from_urdf(_urdf(tmp_path, "floating"))


def test_continuous_joint_is_refused(tmp_path):
    with pytest.raises(InvalidUrdfError, match=r"j \(continuous\)"):
        Robot.from_urdf(_urdf(tmp_path, "continuous"))


def test_prismatic_joint_is_handled(tmp_path):
    robot = Robot.from_urdf(_urdf(tmp_path, "prismatic",
                                  '<limit lower="-1" upper="1" effort="10" velocity="1"/>'))
    assert robot.nv == 1


def test_refusals_are_explained():
    assert "kinova" in REFUSED and all(REFUSED.values())
