"""A trajectory of the user's: the CSV reader, the C2 interpolation, the limit checks, the CLI."""

import json

import numpy as np
import pytest

from rnc import budgets
from rnc.cli import main
from rnc.exceptions import ConfigError
from rnc.sim.rollout import Rollout
from rnc.sim.trajectory import Trajectory, TrajectoryReference

#: table1's joints: +/- pi rad, 10 rad/s.
HEADER = "time [s],joint1,joint2,joint3\n"
TIMES = (0.0, 0.5, 1.2, 2.0)
ROWS = ((1.5, 0.0, 0.0), (1.2, -0.4, 0.2), (0.6, -1.0, 0.5), (0.0, -1.5, 0.8))


def write(path, rows, header=HEADER, times=TIMES):
    path.write_text(header + "".join(",".join(map(str, (t, *q))) + "\n"
                                     for t, q in zip(times, rows, strict=True)))
    return path


def reference(times=TIMES, rows=ROWS):
    return TrajectoryReference(Trajectory(np.array(times), np.array(rows)))


# --- the reader ---------------------------------------------------------------------------


def test_a_header_naming_the_joints_maps_the_columns_by_name(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("# from a planner\ntime [s],joint3,joint1,joint2\n\n"
                    "0,0.3,0.1,0.2\n1,0.6,0.4,0.5\n")
    trajectory = Trajectory.read(path)
    assert trajectory.joint_names == ("joint3", "joint1", "joint2")
    ordered = trajectory.for_joints(("joint1", "joint2", "joint3"))
    np.testing.assert_array_equal(ordered.positions, [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    np.testing.assert_array_equal(ordered.times, [0.0, 1.0])


def test_without_a_header_of_joint_names_the_columns_are_in_model_order(tmp_path):
    plain = tmp_path / "plain.csv"
    plain.write_text("0,0.1,0.2,0.3\n1,0.4,0.5,0.6\n")
    units = write(tmp_path / "units.csv", ROWS, header="t [s],q1 [rad],q2 [rad],q3 [rad]\n")
    for path in (plain, units):
        trajectory = Trajectory.read(path).for_joints(("joint1", "joint2", "joint3"))
        assert trajectory.positions.shape[1] == 3
    with pytest.raises(ConfigError, match=r"plain.csv has 3 joint columns; the arm drives 2"):
        Trajectory.read(plain).for_joints(("a", "b"))
    # Another arm's joint names: the error shows them beside the arm's.
    with pytest.raises(ConfigError, match=r"units.csv has 3 joint columns \(q1 \[rad\], "
                                          r"q2 \[rad\], q3 \[rad\]: none of them a joint of "
                                          r"the arm\); the arm drives 2 \(a, b\)"):
        Trajectory.read(units).for_joints(("a", "b"))


def test_a_header_naming_other_joints_is_refused(tmp_path):
    path = write(tmp_path / "t.csv", ROWS, header="time,joint1,joint2,elbow\n")
    with pytest.raises(ConfigError, match=r"the header names the joints joint1, joint2, elbow; "
                                          r"the arm's are joint1, joint2, joint3 \(no column "
                                          r"for joint3\) \(elbow: not the arm's\)"):
        Trajectory.read(path).for_joints(("joint1", "joint2", "joint3"))


@pytest.mark.parametrize("text,message", [
    ("0,1\n1,x\n", r"line 2, column 2: 'x' is not a number"),
    ("0,1\n1,2,3\n", r"line 2: 3 columns where the first row has 2"),
    ("0,1\n0,2\n", r"times must increase: waypoint 2 \(line 2\) is at 0 s, waypoint 1 "
                   r"\(line 1\) at 0 s"),
    ("# t, q\n0,1\n\n1,nan\n", r"waypoint 2 \(line 4\) has a position that is not a finite "
                                r"number"),
    ("-0.5,1\n1,2\n", r"the first time is -0.5 s"),
    ("0,1\n", r"1 waypoints; a trajectory needs 2 to"),
    ("0\n1\n", r"line 1: 1 columns; a trajectory has a time and 1 to 64 joints"),
    ("time,a\n", r"no rows of numbers"),
    ('0,1\n1,"2\n', r"line \d+: unexpected end of data"),
])
def test_malformed_files_are_refused_naming_the_line(tmp_path, text, message):
    path = tmp_path / "t.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        Trajectory.read(path)


def test_a_file_is_read_as_untrusted_data(tmp_path):
    import os

    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="is a FIFO"):
        Trajectory.read(fifo)
    with pytest.raises(ConfigError, match="no such trajectory file"):
        Trajectory.read(tmp_path / "missing.csv")
    binary = tmp_path / "b.csv"
    binary.write_bytes(b"0,1\n1,\xff\n")
    with pytest.raises(ConfigError, match="is not UTF-8 text"):
        Trajectory.read(binary)
    link = tmp_path / "link.csv"
    link.symlink_to(write(tmp_path / "t.csv", ROWS))
    assert len(Trajectory.read(link).times) == 4  # a link is followed to a regular file


def test_the_size_budgets_hold_at_their_bounds(tmp_path, monkeypatch):
    monkeypatch.setattr(budgets, "MAX_TRAJECTORY_ROWS", 3)
    path = tmp_path / "t.csv"
    path.write_text("0,1\n1,2\n2,3\n")
    assert len(Trajectory.read(path).times) == 3  # just inside
    path.write_text("0,1\n1,2\n2,3\n3,4\n")
    with pytest.raises(ConfigError, match=r"more than 3 rows .*MAX_TRAJECTORY_ROWS"):
        Trajectory.read(path)
    monkeypatch.setattr(budgets, "MAX_TRAJECTORY_ROWS", 100)
    path.write_text("0,1\n1,2\n")  # 8 bytes
    monkeypatch.setattr(budgets, "MAX_TRAJECTORY_BYTES", 8)
    assert len(Trajectory.read(path).times) == 2
    monkeypatch.setattr(budgets, "MAX_TRAJECTORY_BYTES", 7)
    with pytest.raises(ConfigError, match=r"more than 7 bytes .*MAX_TRAJECTORY_BYTES"):
        Trajectory.read(path)
    monkeypatch.setattr(budgets, "MAX_TRAJECTORY_BYTES", 10**6)
    wide = tmp_path / "wide.csv"
    wide.write_text(",".join(["0"] * 65) + "\n" + ",".join(["1"] * 65) + "\n")
    assert Trajectory.read(wide).positions.shape == (2, 64)  # 64 joints: inside
    wide.write_text(",".join(["0"] * 66) + "\n" + ",".join(["1"] * 66) + "\n")
    with pytest.raises(ConfigError, match="66 columns"):
        Trajectory.read(wide)


def test_equal_numbers_are_equal_trajectories():
    a = Trajectory(np.array(TIMES), np.array(ROWS), source="a")
    b = Trajectory(np.array(TIMES), np.array(ROWS), source="b")
    assert a == b and hash(a) == hash(b)
    assert a != Trajectory(np.array(TIMES), np.array(ROWS) + 1e-12)
    assert not a.positions.flags.writeable


# --- the interpolation --------------------------------------------------------------------


def test_it_passes_through_every_waypoint_from_rest_to_rest():
    ref = reference()
    for t, q in zip(TIMES, ROWS, strict=True):
        np.testing.assert_allclose(ref(t)[0], q, rtol=0, atol=1e-15)
    for t in (-1.0, 0.0, 2.0, 5.0):  # held before the first time and after the last
        _, v, a = ref(t)
        assert not v.any() and not a.any()
    assert ref.goal_time == 2.0


def test_it_is_c2_and_its_derivatives_are_its_own():
    ref = reference()
    for knot in TIMES[1:-1]:
        eps = 1e-6
        below, above = ref.sample(np.array([knot - eps])), ref.sample(np.array([knot + eps]))
        for part, tolerance in zip(range(3), (1e-5, 1e-4, 1e-3), strict=True):
            np.testing.assert_allclose(below[part], above[part], atol=tolerance)
    t = np.linspace(0.01, 1.99, 300)
    q, v, a = ref.sample(t)
    h = 1e-6
    np.testing.assert_allclose((ref.sample(t + h)[0] - ref.sample(t - h)[0]) / (2 * h), v,
                               atol=1e-6)
    np.testing.assert_allclose((ref.sample(t + h)[1] - ref.sample(t - h)[1]) / (2 * h), a,
                               atol=1e-4)
    # The loop's one-time calls give the same numbers as the sampled curve.
    for k in range(0, 300, 7):
        for part in range(3):
            np.testing.assert_allclose(ref(float(t[k]))[part], (q, v, a)[part][k], atol=1e-12)


def test_a_monotone_quadratic_is_followed_exactly_between_its_inner_waypoints():
    times = np.linspace(0.0, 2.0, 9)
    rows = (0.3 * times ** 2 + times)[:, None]
    ref = reference(times, rows)
    t = np.linspace(times[1], times[-2], 50)  # the ends are forced to rest
    q, v, a = ref.sample(t)
    np.testing.assert_allclose(q[:, 0], 0.3 * t ** 2 + t, atol=1e-12)
    np.testing.assert_allclose(v[:, 0], 0.6 * t + 1, atol=1e-11)
    np.testing.assert_allclose(a[:, 0], 0.6, atol=1e-9)


def test_where_a_joint_turns_or_holds_the_curve_does_not_overshoot():
    times = np.arange(6.0)
    rows = np.array([[0.0], [1.0], [2.0], [2.0], [1.0], [1.5]])  # up, hold, down, up
    q = reference(times, rows).sample(np.linspace(0, 5, 5001))[0][:, 0]
    assert q.max() == 2.0 and q.min() == 0.0
    assert np.all(q[2000:3001] == 2.0)  # held between the two waypoints at 2
    assert q[4000:].min() == 1.0  # the turn at 1 is not passed


# --- the limits, before the run -----------------------------------------------------------


def test_the_speed_check_holds_at_its_bound():
    ref = reference()
    names = ("joint1", "joint2", "joint3")
    peak = np.abs(ref.sample(np.arange(0, 2001) * 1e-3)[1]).max(axis=0)
    inf = np.full(3, np.inf)
    ref.check_limits(names, -inf, inf, peak, 1e-3)  # just inside: at the limit
    over = peak.copy()
    over[1] *= 1 - 1e-6
    with pytest.raises(ConfigError, match=r"speed of joint2 on the interpolated curve is "
                                          r"-?[0-9.]+ \[rad/s or m/s\] at t = [0-9.]+ s "
                                          r"\(between waypoint \d and waypoint \d\), over "
                                          r"its velocity limit"):
        ref.check_limits(names, -inf, inf, over, 1e-3)


def test_the_range_check_holds_at_its_bound_unless_allowed():
    ref = reference()
    names = ("joint1", "joint2", "joint3")
    q = ref.sample(np.arange(0, 2001) * 1e-3)[0]
    low, high, inf = q.min(axis=0), q.max(axis=0), np.full(3, np.inf)
    ref.check_limits(names, low, high, inf, 1e-3)
    with pytest.raises(ConfigError, match=r"position of joint3 on the interpolated curve is "
                                          r"0.7999 \[rad or m\] at t = 1.9\d* s \(between "
                                          r"waypoint 3 and waypoint 4\), past its upper limit "
                                          r"0.7999"):
        ref.check_limits(names, low, high - np.array([0, 0, 1e-4]), inf, 1e-3)
    with pytest.raises(ConfigError, match=r"position of joint2 .* past its lower limit"):
        ref.check_limits(names, low + np.array([0, 1e-4, 0]), high, inf, 1e-3)
    ref.check_limits(names, low + 1, high - 1, inf, 1e-3, ranges=False)


def test_the_effort_check_holds_at_its_bound_and_names_the_waypoints():
    ref = reference()
    names = ("joint1", "joint2", "joint3")
    # A torque law of its own: 2 a + 0.5 v (an arm of constant inertia and damping).
    torque = lambda q, v, a: 2.0 * a + 0.5 * v + 0.0 * q  # noqa: E731
    _, v, a = ref.sample(np.union1d(np.linspace(0.0, 2.0, 2001), TIMES))
    peak = np.abs(2.0 * a + 0.5 * v).max(axis=0)
    ref.check_effort(names, torque, peak, 1e-3)  # just inside: at the limit
    over = peak.copy()
    over[2] *= 1 - 1e-6
    with pytest.raises(ConfigError, match=r"joint3 would need -?[0-9.]+ \[N m or N\] at t = "
                                          r"[0-9.]+ s \((between waypoint \d and waypoint \d|"
                                          r"at waypoint \d); acceleration -?[0-9.e+-]+, speed "
                                          r"-?[0-9.e+-]+\), over its effort limit"):
        ref.check_effort(names, torque, over, 1e-3)
    ref.check_effort(names, torque, np.full(3, np.inf), 1e-3)


def test_inverse_dynamics_is_m_a_plus_g_at_rest_row_by_row():
    from rnc.urdf.catalog import load_robot

    robot = load_robot("ur5")
    rng = np.random.default_rng(3)
    q, a = rng.uniform(-1, 1, (2, 4, robot.nv))
    rows = robot.inverse_dynamics(q, np.zeros_like(q), a)
    assert rows.shape == q.shape
    for k in range(len(q)):
        expected = robot.mass_matrix(q[k]) @ a[k] + robot.gravity_torque(q[k])
        np.testing.assert_allclose(rows[k], expected, rtol=1e-10, atol=1e-10)
        np.testing.assert_array_equal(robot.inverse_dynamics(q[k], 0 * q[k], a[k]), rows[k])


# --- the commands -------------------------------------------------------------------------


RUN = ["--robot", "table1", "--quiet", "--no-figures", "--effort-limits", "none"]


def test_run_follows_the_trajectory_and_says_so(tmp_path):
    path = write(tmp_path / "t.csv", ROWS)
    out = tmp_path / "o"
    assert main(["run", *RUN, "--trajectory", str(path), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference"] == "trajectory" and summary["status"] == "converged"
    assert summary["trajectory"] == {"source": str(path), "waypoints": 4, "end_time_s": 2.0}
    assert summary["q0_rad"] == list(ROWS[0]) and summary["q_ref_rad"] == list(ROWS[-1])
    rollout = Rollout.load(out / "run.npz")
    for logged, expected in zip((rollout.q_ref, rollout.v_ref, rollout.a_ref),
                                reference().sample(rollout.t), strict=True):
        np.testing.assert_allclose(logged, expected, rtol=0, atol=1e-12)
    assert rollout.goal_time == 2.0


@pytest.mark.parametrize("extra,message", [
    (["--q0", "1,0,0"], "--q0: --trajectory gives the reference"),
    (["--reference", "step"], "--reference: --trajectory gives"),
    (["--move-time", "2"], "--move-time: --trajectory gives"),
])
def test_options_the_trajectory_replaces_are_refused(tmp_path, capsys, extra, message):
    path = write(tmp_path / "t.csv", ROWS)
    assert main(["run", *RUN, "--trajectory", str(path), "--out", str(tmp_path / "o"),
                 *extra]) == 2
    assert message in capsys.readouterr().err


def test_a_trajectory_past_a_limit_is_refused_before_the_run(tmp_path, capsys):
    fast = write(tmp_path / "fast.csv", ((0, 0, 0), (3, 0, 0), (3, 0, 0), (3, 0, 0)),
                 times=(0, 0.1, 0.2, 0.3))
    out = tmp_path / "o"
    assert main(["run", *RUN, "--trajectory", str(fast), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "speed of joint1" in err and "over its velocity limit 10" in err
    assert not out.exists()
    wide = write(tmp_path / "wide.csv", ((0, 0, 0), (3.2, 0, 0), (3.2, 0, 0), (0, 0, 0)),
                 times=(0, 2, 4, 6))
    assert main(["run", *RUN, "--trajectory", str(wide), "--out", str(out)]) == 2
    assert "past its upper limit 3.142" in capsys.readouterr().err
    # Inside the speed limits, but past what table1's effort limits can accelerate.
    # (9.4 rad/s, 289 rad/s^2: 180 N m of table1's 100 N m)
    jerk = write(tmp_path / "jerk.csv", ((0, 0, 0), (0, 0.5, 0), (0, 0, 0), (0, 0, 0)),
                 times=(0, 0.1, 0.2, 0.3))
    assert main(["run", "--robot", "table1", "--quiet", "--no-figures", "--trajectory",
                 str(jerk), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "joint2 would need" in err and "over its effort limit" in err, err
    assert "(line " in err and not out.exists()


def test_compare_and_sweep_follow_it_too(tmp_path):
    path = write(tmp_path / "t.csv", ROWS)
    out = tmp_path / "c"
    assert main(["compare", *RUN, "--trajectory", str(path), "--out", str(out),
                 "--controllers", "nc,pdg", "--duration", "3"]) == 0
    for name in ("nc", "pdg"):
        assert Rollout.load(out / f"{name}.npz").goal_time == 2.0
    sweep = tmp_path / "s"
    assert main(["sweep", "--trajectory", str(path), "--seeds", "1", "--duration", "3",
                 "--noise", "0,1", "--out", str(sweep), "--quiet", "--no-figures"]) == 0
    study = json.loads((sweep / "study.json").read_text())
    assert study["reference"] == "trajectory" and len(study["trajectory"]) == 64
    summary = json.loads((sweep / "summary.json").read_text())
    assert summary["spec"]["trajectory"]["waypoints"] == 4
    other = write(tmp_path / "other.csv", [[x * 0.9 for x in row] for row in ROWS])
    assert main(["sweep", "--trajectory", str(other), "--seeds", "1", "--duration", "3",
                 "--out", str(sweep), "--quiet", "--no-figures"]) == 2  # another study
