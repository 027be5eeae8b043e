"""A target the actuators cannot hold against gravity is refused before the run, with a
feasible one named; a default target is shortened to one."""

import numpy as np
import pytest

from rnc.cli import main
from rnc.design.feasibility import (
    HOLD_SHARE,
    HoldCheck,
    InfeasibleTargetError,
    check_target,
    furthest_feasible,
    holdable_start,
)
from rnc.urdf.catalog import TABLE1_URDF
from rnc.urdf.robot import Robot


def test_hold_check_at_its_boundary():
    effort = np.array([10.0, np.inf])
    assert HoldCheck(np.array([HOLD_SHARE * 10.0, 1e9]), effort).fits
    assert not HoldCheck(np.array([HOLD_SHARE * 10.0 * (1 + 1e-9), 0.0]), effort).fits
    assert HoldCheck(np.array([-9.5, 0.0]), effort).worst == 0
    assert not HoldCheck(np.array([0.0, 1e-3]), np.array([1.0, 0.0])).fits  # no torque at all


def _line(q):
    """G growing along the first joint: |G| = 10 q_0 [N m]."""
    return np.array([10.0 * q[0], 0.0])


def test_the_furthest_feasible_share_of_the_move_is_found_and_checked():
    q0, q_ref, effort = np.zeros(2), np.array([2.0, 1.0]), np.array([9.0, 5.0])
    share = furthest_feasible(q0, q_ref, _line, effort)
    # |G| = 20 s must stay within 0.9 x 9 = 8.1 N m: s = 0.405, found from below.
    assert share <= 0.405 and share == pytest.approx(0.405, abs=1e-3)
    assert HoldCheck(_line(q0 + share * (q_ref - q0)), effort).fits
    assert furthest_feasible(np.array([1.0, 0.0]), q_ref, _line, effort) is None


def test_check_target_refuses_a_given_target_and_shortens_a_default_one():
    names, q0, q_ref, effort = ("a", "b"), np.zeros(2), np.array([2.0, 1.0]), np.array([9.0, 5.0])
    assert check_target(names, q0, q_ref, np.array([30.0, 5.0]), _line, "model",
                        given=True) is q_ref
    with pytest.raises(InfeasibleTargetError) as refused:
        check_target(names, q0, q_ref, effort, _line, "model", given=True)
    text = str(refused.value)
    assert text.startswith("holding q_ref against gravity needs 20 N m on a (model), more "
                           "than 90% of its effort limit 9 N m; a feasible target")
    suggested = np.array([float(x) for x in text.split("--qref=")[1].split(",")])
    assert HoldCheck(_line(suggested), effort).fits
    said = []
    shortened = check_target(names, q0, q_ref, effort, _line, "model", given=False,
                             notice=said.append)
    np.testing.assert_allclose(shortened, suggested, rtol=1e-5)
    assert len(said) == 1 and "the default target is shortened to 40% of its move" in said[0]
    with pytest.raises(InfeasibleTargetError, match="even the start q0 needs 10 N m on a"):
        check_target(names, np.array([1.0, 0.0]), q_ref, effort, _line, "model", given=True)


def _hanging(q):
    """A pendulum hanging at q_0 = 0 and a torso balanced upright at q_1 = 0 [N m]."""
    return np.array([10.0 * np.sin(q[0]), -10.0 * np.sin(q[1])])


def test_a_holdable_start_is_found_on_either_side_of_the_balance():
    effort, low, high = np.array([6.0, 6.0]), np.full(2, -3.0), np.full(2, 3.0)
    found = holdable_start(np.array([1.2, -1.0]), _hanging, effort, low, high)
    assert HoldCheck(_hanging(found), effort).fits
    # Each joint went towards its balance, the pendulum down and the torso up.
    assert 0.0 < found[0] < 1.2 and -1.0 < found[1] < 0.0
    start = np.array([0.1, 0.2])
    assert holdable_start(start, _hanging, effort, low, high) is not None
    np.testing.assert_array_equal(holdable_start(start, _hanging, effort, low, high), start)
    # A load no pose takes off, and one only a pose outside the range would.
    assert holdable_start(start, lambda q: np.array([20.0, 0.0]), effort, low, high) is None
    assert holdable_start(np.array([1.2, 0.0]), _hanging, effort, np.array([1.1, -3.0]),
                          high) is None


@pytest.fixture(scope="module")
def weak_arm(tmp_path_factory):
    """Table 1 with a 10 N m shoulder: it holds the arm raised, not stretched out."""
    text = TABLE1_URDF.read_text().replace('name="table1_arm"', 'name="weak_arm"')
    head, first, rest = text.partition('effort="100.0"')  # joint1's; joint2's comes next
    rest = rest.replace('effort="100.0"', 'effort="10.0"', 1)
    path = tmp_path_factory.mktemp("weak") / "weak_arm.urdf"
    path.write_text(head + first + rest)
    return path


@pytest.mark.parametrize("gains, source", [("model", "model"),
                                           ("auto", "identified at the target")])
def test_an_infeasible_target_exits_2_and_the_one_it_names_runs(weak_arm, tmp_path, capsys,
                                                                gains, source):
    # From the raised pose (|G_2| = 2.3 N m) to the stretched one (10.9 N m > 9 N m).
    argv = ["run", "--urdf", str(weak_arm), "--quiet", "--no-figures", "--gains", gains,
            "--q0=0,-1.5708,0.7854", "--duration", "3"]
    assert main([*argv, "--qref=1.5708,0,0", "--out", str(tmp_path / "no")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: holding q_ref against gravity needs 10.9 N m on joint2 "
                          f"({source}), more than 90% of its effort limit 10 N m")
    assert not (tmp_path / "no").exists()
    alternative = err.split("--qref=")[1].split()[0]
    assert main([*argv, f"--qref={alternative}", "--out", str(tmp_path / "yes")]) in (0, 3)


@pytest.mark.parametrize("gains", ["model", "auto"])
def test_a_default_start_the_arm_cannot_hold_is_moved_to_one_it_can(weak_arm, tmp_path,
                                                                     capsys, gains):
    # Neutral stretches the arm out: 10.9 N m on joint2 of its 10 N m.
    code = main(["run", "--urdf", str(weak_arm), "--quiet", "--no-figures", "--gains", gains,
                 "--duration", "3", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code in (0, 3)
    (line,) = [x for x in err.splitlines() if x.startswith("rnc: the default start")]
    assert "needs 10.9 N m on joint2" in line and "90% of its effort limit 10 N m" in line
    start = np.array([float(x) for x in line.split("--q0=")[1].split(",")])
    robot = Robot.from_urdf(weak_arm)
    assert abs(robot.gravity_torque(start)[1]) <= HOLD_SHARE * 10.0
    assert abs(robot.gravity_torque(np.zeros(3))[1]) > HOLD_SHARE * 10.0


def test_the_breakaway_time_is_when_the_pid_of_the_gains_pushes_through():
    """A stuck joint (error held at the move's, no speed): the PID's own torque, stepped
    at 1 kHz, reaches the Coulomb friction when breakaway_times says (Kp e = 120 N m at
    once, Ki e = 50 N m/s more: 200 N m at 1.6 s); a joint with no move never waits."""
    from rnc.control.pid import PIDController
    from rnc.design.feasibility import breakaway_times

    kp, ki, kd = np.diag([240.0, 240.0]), np.diag([100.0, 100.0]), np.diag([30.0, 30.0])
    move, coulomb = np.array([0.5, 0.0]), np.array([200.0, 200.0])
    times = breakaway_times(kp, ki, move, coulomb)
    assert times[1] == 0.0
    pid = PIDController(2, kp, ki, kd, None)
    q, q_ref, zero = np.zeros(2), move, np.zeros(2)
    t = 0.0
    while pid.step(t, q, zero, q_ref, zero, zero, None)[0] < coulomb[0]:
        t += 1e-3
    assert t == pytest.approx(times[0], abs=2e-3)
    assert breakaway_times(kp, ki, move, np.array([100.0, 0.0]))[0] == 0.0  # Kp e is enough


def test_a_preset_friction_that_holds_a_joint_for_the_whole_run_is_refused(tmp_path, capsys):
    """finger_edu's file gives each joint 1000 N m, a placeholder: the industrial preset's
    2 % of it (20 N m) is more than the gains push with on a 6e-4 kg m^2 finger's error for
    the whole run. At the default duration it is refused, exit 2, naming the joint and what
    to give instead; a duration the user chose is theirs: said, and run (and not
    converged). Its own file's conditions run."""
    argv = ["run", "--robot", "finger_edu", "--quiet", "--no-figures"]
    industrial = [*argv, "--conditions", "industrial"]
    assert main([*industrial, "--out", str(tmp_path / "no")]) == 2
    err = capsys.readouterr().err
    assert "finger_middle_to_lower_joint would stick for the whole run" in err
    assert "2% of its effort limit 1e+03 N m" in err and "--friction" in err
    assert main([*industrial, "--duration", "1", "--out", str(tmp_path / "short")]) == 3
    assert "rnc: finger_middle_to_lower_joint would stick" in capsys.readouterr().err
    assert main([*argv, "--duration", "1", "--out", str(tmp_path / "yes")]) in (0, 3)
