"""Real arms have limits: saturating actuators, anti-windup, moves and gains that fit them."""

import json
from dataclasses import replace

import numpy as np
import pytest

from rnc.cli import main
from rnc.control.pd import PDController
from rnc.sim.plant import Plant, PlantConfig
from rnc.sim.references import StepReference
from rnc.sim.rollout import Rollout
from rnc.sim.simulation import SimulationConfig, simulate
from rnc.studies.runs import RunSpec, execute, execute_batch
from rnc.studies.sweep import SweepSpec, run_sweep, summarise
from rnc.urdf.catalog import TABLE1_URDF, load_robot
from rnc.urdf.robot import Robot


@pytest.fixture(scope="module")
def tight_arm(tmp_path_factory):
    """A user's 3-joint arm with tight limits: 30 / 30 / 10 N m, 3 rad/s."""
    text = TABLE1_URDF.read_text().replace('name="table1_arm"', 'name="tight_arm"')
    for effort in ("30.0", "30.0", "10.0"):
        text = text.replace('effort="100.0" velocity="10.0"',
                            f'effort="{effort}" velocity="3.0"', 1)
    path = tmp_path_factory.mktemp("tight") / "tight_arm.urdf"
    path.write_text(text)
    return Robot.from_urdf(path)


def test_plant_applies_the_command_saturated(table1):
    plant = Plant(table1, PlantConfig(dt=1e-3))
    plant.step(np.array([250.0, -30.0, -180.0]))
    np.testing.assert_array_equal(plant.last_applied, [100.0, -30.0, -100.0])
    half = Plant(table1, PlantConfig(dt=1e-3, effort_limit_scale=0.5))
    half.step(np.array([250.0, -30.0, -180.0]))
    np.testing.assert_array_equal(half.last_applied, [50.0, -30.0, -50.0])
    free = Plant(table1, PlantConfig(dt=1e-3, effort_limit_scale=None))
    free.step(np.array([250.0, -30.0, -180.0]))
    np.testing.assert_array_equal(free.last_applied, [250.0, -30.0, -180.0])
    # The applied torque is what moves the arm: the same as commanding the limit.
    limit = Plant(table1, PlantConfig(dt=1e-3))
    limit.step(np.array([100.0, -30.0, -100.0]))
    np.testing.assert_array_equal(plant.v, limit.v)


def test_log_holds_the_commanded_and_the_applied_torque(table1):
    """A controller that does not know its limits commands past them; the plant clips."""
    q0 = np.array([np.pi / 2, 0.0, 0.0])
    rollout = simulate(Plant(table1, q0=q0), PDController(3, 400.0, 40.0),
                       StepReference((0.0, -np.pi / 2, np.pi / 4)),
                       SimulationConfig(duration=0.2))
    assert np.abs(rollout.u).max() > 500.0  # 400 N m/rad x 1.57 rad
    assert np.abs(rollout.u_applied).max() == 100.0
    np.testing.assert_array_equal(rollout.u_applied, np.clip(rollout.u, -100.0, 100.0))
    # U_Rob (eq. 2's torque for the simulated motion) is the applied torque, not the command.
    np.testing.assert_allclose(rollout.u_rob, rollout.u_applied, atol=1e-9)
    assert rollout.limits()["saturated_share"][0] > 0.0


def _overshoot(rollout):
    move = rollout.q_ref[-1] - rollout.q[0]
    past = (rollout.q - rollout.q_ref[-1]) * np.sign(move)
    return float(np.max(past.max(axis=0) / np.abs(move)))


def test_anti_windup_on_a_saturating_move():
    """The paper's step and gains on 15 N m actuators (0.15 x the URDF's): with the applied
    torque in the law the arm converges, U_NC stays near the limit and nothing overshoots;
    without, U_NC winds up by four orders of magnitude and the arm overshoots by several
    moves (measured: 21 N m vs 2e5 N m, overshoot 0 vs 7.4 moves)."""
    robot = load_robot("table1")
    spec = RunSpec(reference="step", gains="paper", duration=5.0, effort_limit_scale=0.15)
    runs = {aw: execute(robot, replace(spec, neural_overrides={"anti_windup": aw})).rollout
            for aw in (True, False)}
    with_aw, without = runs[True], runs[False]
    assert max(with_aw.limits()["saturated_share"]) > 0.02  # the move does saturate
    assert with_aw.status == "converged" and with_aw.final_error().max() < 1e-3
    assert np.abs(with_aw.u_nc).max() < 2 * 15.0
    assert np.abs(without.u_nc).max() > 100 * np.abs(with_aw.u_nc).max()
    # The stated margin: below 5 % of the move with anti-windup, above one move without.
    assert _overshoot(with_aw) < 0.05 and _overshoot(without) > 1.0
    assert without.status != "converged"


@pytest.mark.parametrize("name", ["table1", "ur5", "panda", "tight"])
def test_default_run_stays_inside_the_limits(name, tight_arm):
    robot = tight_arm if name == "tight" else load_robot(name)
    result = execute(robot, RunSpec())
    s = result.summary
    limits = s["limits"]
    assert s["status"] == "converged", s["stop_reason"]
    assert max(s["final_error_rad"]) < 1e-3
    assert all(r is None or r <= 1.0 for r in limits["peak_effort_ratio"])
    assert max(limits["saturated_share"]) <= 0.01  # at most briefly
    assert all(r is None or r <= 1.0 for r in limits["peak_velocity_ratio"])
    assert max(limits["range_excursion_rad"]) == 0.0
    assert s["gains"]["fits_limits"] is True
    assert s["settling_time_s"] is not None and s["settling_after_move_s"] is not None
    assert s["duration_s"] == pytest.approx(s["move_time_s"] + 8.0)


def test_design_predicts_the_peak_torque_of_the_move():
    """The design's expected peak |U| (linearised loop, identified G) against the run's."""
    result = execute(load_robot("ur5"), RunSpec())
    expected = np.array(result.summary["gains"]["expected_peak_torque_N_m"])
    measured = np.abs(result.rollout.u).max(axis=0)
    big = measured > 10.0  # the joints that carry load
    np.testing.assert_allclose(expected[big], measured[big], rtol=0.1)


def test_move_time_comes_from_the_limits(tight_arm):
    """Half the velocity limit at the quintic's peak speed, or 30 % of the torque for M a."""
    fast = execute(tight_arm, RunSpec(q0=(0.0, 0.0, 0.0), q_ref=(0.0, 0.0, 3.0),
                                      duration=2.0)).summary
    # Joint 3 alone moves 3 rad: 1.875 x 3 / (0.5 x 3 rad/s) = 3.75 -> 3.8 s, if torque allows.
    assert fast["move_time_s"] == pytest.approx(3.8)
    assert max(fast["limits"]["peak_velocity_ratio"]) < 0.6


def test_status_and_exit_codes(tmp_path, capsys, tight_arm):
    urdf = str(tight_arm.urdf_path)
    assert main(["run", "--urdf", urdf, "--out", str(tmp_path / "ok"), "--quiet",
                 "--no-figures"]) == 0
    assert "converged" in capsys.readouterr().out
    # A protective stop at the velocity limit: a step with unsaturated actuators.
    assert main(["run", "--urdf", urdf, "--out", str(tmp_path / "stop"), "--quiet",
                 "--no-figures", "--reference", "step", "--effort-limits", "none",
                 "--gains", "model", "--on-limit", "stop", "--duration", "1"]) == 3
    summary = json.loads((tmp_path / "stop" / "summary.json").read_text())
    assert summary["status"] == "limit_stop" and "limit" in summary["stop_reason"]
    capsys.readouterr()
    # Outside the joint range: refused before any work, unless insisted on.
    assert main(["run", "--robot", "ur5", "--qref=-10,0,0,0,0,0", "--out",
                 str(tmp_path / "no"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: q_ref of shoulder_pan_joint is -10 rad, outside its range")
    assert not (tmp_path / "no").exists()
    assert main(["run", "--robot", "ur5", "--qref=-7,0,0,0,0,0", "--allow-outside-limits",
                 "--duration", "0.2", "--out", str(tmp_path / "yes"), "--quiet",
                 "--no-figures"]) == 3


def test_sweep_success_counts_converged_runs(tmp_path):
    """One setting converges, one diverges (dt = 20 ms): success 100 % and 0 %."""
    spec = SweepSpec(robot="table1", seeds=2, duration=10.0, noise=(0.0,), gains=("paper",),
                     dt=(1e-3, 0.02), reference="step")
    rows = run_sweep(spec, tmp_path)
    by_dt = {s["dt"]: s for s in summarise(rows)}
    assert by_dt["0.001"]["success_rate"] == 1.0
    assert by_dt["0.02"]["success_rate"] == 0.0
    assert set(by_dt["0.02"]["statuses"]) <= {"diverged", "not_converged"}


def test_batch_saturates_like_a_single_run():
    robot = load_robot("table1")
    spec = RunSpec(reference="step", gains="paper", duration=3.0, effort_limit_scale=0.15)
    quintic = RunSpec(gains="paper", duration=3.0)
    batch = execute_batch(robot, [spec, quintic])
    for b, one in enumerate((spec, quintic)):
        single = execute(robot, one)
        np.testing.assert_allclose(batch.final_q[b], single.rollout.q[-1], atol=1e-9)
        assert batch.status[b] == single.summary["status"]
        for key, values in single.summary["limits"].items():
            np.testing.assert_allclose(np.array(batch.limits[b][key], dtype=float),
                                       np.array(values, dtype=float), atol=2e-3)


# -- limits in the verdict, chatter ----------------------------------------------------------

def test_limit_breaches_at_their_boundaries():
    from rnc.sim.metrics import breach_text, limit_breaches

    names, effort, velocity = ("a", "b"), np.array([10.0, np.inf]), np.array([2.0, 1.0])

    def found(applied, speed, past):
        return limit_breaches(names, np.array(applied), np.array(speed), np.array(past),
                              effort, velocity)

    # At the limit is within it (saturation delivers the limit itself), past it is not.
    assert found([10.0, 1e9], [2.0, 1.0], [0.0, 0.0]) == []
    assert found([10.0 * (1 + 1e-10), 0.0], [0.0, 0.0], [0.0, 0.0]) == []
    (effort_breach,) = found([10.01, 0.0], [0.0, 0.0], [0.0, 0.0])
    assert effort_breach == {"joint": "a", "limit": "effort", "peak": 10.01, "bound": 10.0}
    (speed,) = found([0.0, 0.0], [0.0, 1.0 + 1e-12], [0.0, 0.0])
    assert speed["joint"] == "b" and speed["limit"] == "velocity"
    (past,) = found([0.0, 0.0], [0.0, 0.0], [0.0, 1e-12])
    assert past == {"joint": "b", "limit": "range", "peak": 1e-12, "bound": 0.0}
    assert [b["limit"] for b in found([np.nan, 0.0], [0.0, 0.0], [0.0, 0.0])] == ["effort"]
    text = breach_text(found([0.0, 0.0], [6.0, 3.0], [0.1, 0.0]))
    assert text == ("a reached 6 rad/s, 3x its velocity limit 2 rad/s; a went 0.1 rad past "
                    "its range (and 1 more)")
    assert breach_text([]) is None


def test_chatter_by_hand_and_its_threshold():
    from rnc.sim.metrics import CHATTER_AMPLITUDE, chatter

    # U up, down, up, down: the first differences change sign at steps 3, 4 and 5.
    u = np.array([0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0])[:, None]
    found = chatter(u, np.array([10.0]))
    assert found["burst"].tolist() == [3.0]
    assert found["peak"].tolist() == [2.0]
    np.testing.assert_allclose(found["rms"], [np.sqrt((1 + 4 + 4 + 4 + 1 + 0) / 6)])
    # A second difference of exactly the threshold counts; just below, it does not.
    at = 2.0 / CHATTER_AMPLITUDE  # the effort limit whose threshold is 2 N m
    assert chatter(u, np.array([at]))["burst"].tolist() == [3.0]
    assert chatter(u, np.array([at * (1 + 1e-9)]))["burst"].tolist() == [0.0]
    assert chatter(u[:2], np.array([10.0]))["burst"].tolist() == [0.0]


def test_a_run_past_a_limit_is_never_converged(tmp_path, capsys, tight_arm):
    """A step with unsaturated actuators reaches several times the velocity limit: the run
    fails, names the joint, its peak and its limit, exits 3; ignoring limits keeps it."""
    argv = ["run", "--urdf", str(tight_arm.urdf_path), "--quiet", "--no-figures",
            "--reference", "step", "--effort-limits", "none", "--gains", "model",
            "--duration", "3"]
    assert main([*argv, "--out", str(tmp_path / "fail")]) == 3
    line = capsys.readouterr().out.splitlines()[0]
    summary = json.loads((tmp_path / "fail" / "summary.json").read_text())
    assert summary["status"] == "not_converged" and summary["on_limit"] == "fail"
    assert summary["max_error_last_second_rad"] < summary["tolerance_rad"]  # it arrived
    worst = max((b for b in summary["limit_breaches"] if b["limit"] == "velocity"),
                key=lambda b: b["peak"])
    assert worst["bound"] == 3.0 and worst["peak"] > 3.0
    assert (f"past a limit: {worst['joint']} reached {worst['peak']:.3g} rad/s, "
            f"{worst['peak'] / 3.0:.3g}x its velocity limit 3 rad/s") in line
    loaded = Rollout.load(tmp_path / "fail" / "run.npz")
    assert loaded.on_limit == "fail" and loaded.status == "not_converged"
    assert main([*argv, "--out", str(tmp_path / "ignore"), "--on-limit", "ignore"]) == 0
    assert "(ignored: --on-limit ignore)" in capsys.readouterr().out
    kept = json.loads((tmp_path / "ignore" / "summary.json").read_text())
    assert kept["status"] == "converged" and kept["limit_breaches"] == summary["limit_breaches"]


def test_the_batch_fails_a_member_past_a_limit_as_a_single_run_does(tight_arm):
    spec = RunSpec(reference="step", effort_limit_scale=None, gains="model", duration=1.0)
    single = execute(tight_arm, spec).summary
    (member,) = execute_batch(tight_arm, [spec]).summaries()
    assert single["status"] == member["status"] == "not_converged"
    assert single["limit_breaches"] == member["limit_breaches"] != []


def test_design_predicts_the_peak_speed_of_the_move():
    """The design's expected peak |v| (linearised loop) against the run's."""
    result = execute(load_robot("ur5"), RunSpec())
    expected = np.array(result.summary["gains"]["expected_peak_velocity_rad_s"])
    measured = np.abs(result.rollout.v).max(axis=0)
    moving = measured > 0.1 * measured.max()
    np.testing.assert_allclose(expected[moving], measured[moving], rtol=0.1)


def test_a_replay_caption_says_which_limit_a_run_passed():
    """The paper's step with the designed gains drives Table 1's wrist past its velocity
    limit: the replay's caption (and the notebook's summary) say so beside the status, as
    the summary line does, not only "not_converged"."""
    from rnc.viz._describe import joined, outcome_facts

    rollout = execute(load_robot("table1"), RunSpec(reference="step", duration=1.0)).rollout
    worst = max((b for b in rollout.breaches() if b["limit"] == "velocity"),
                key=lambda b: b["peak"] / b["bound"])
    text = joined(outcome_facts(rollout))
    assert f"status not_converged (past a limit: {worst['joint']} reached " in text
    assert f"{worst['peak'] / worst['bound']:.3g}x its velocity limit" in text


def test_a_design_that_fits_no_limit_says_so_before_the_run(capsys):
    """The paper's step with the designed gains: no bandwidth keeps it inside UR5's limits,
    and the user hears which predicted peak is worst before the run, not only after."""
    result = execute(load_robot("ur5"), RunSpec(reference="step", duration=0.5))
    gains = result.summary["gains"]
    assert gains["fits_limits"] is False
    (line,) = [x for x in capsys.readouterr().err.splitlines() if "no gains" in x]
    shares = [peak / limit for peak, limit in zip(gains["expected_peak_torque_N_m"],
                                                  load_robot("ur5").joint_limits.effort,
                                                  strict=True)]
    assert line.startswith("rnc: no gains of the design keep this step inside the limits "
                           "less their margins (predicted peak |U| of shoulder_pan_joint ")
    assert f"{max(shares):.2g}x its limit 150 N m, where the design allows 0.8x" in line
    assert f"p = {gains['bandwidth_rad_s']:g} rad/s" in line and "--reference quintic" in line
    capsys.readouterr()
    execute(load_robot("ur5"), RunSpec(duration=0.5))  # the default move fits: nothing said
    assert "no gains" not in capsys.readouterr().err
