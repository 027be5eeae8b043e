"""The real world's imperfections, each against an independent calculation.

Friction against the analytic free decay of one joint (viscous: an exponential; Coulomb:
a linear decay and a stop), the actuation delay as an exact shift, the bandwidth as the
first-order step response, encoders as an exact floor to the count, the velocity by
difference exact on a ramp, noise seeded and independent per source, and a batch member
the same run alone with every condition on.
"""

import itertools
from dataclasses import replace

import numpy as np
import pytest

from rnc.exceptions import ConfigError
from rnc.sim.conditions import Conditions
from rnc.sim.world import World, coulomb
from rnc.studies.runs import execute, execute_batch
from rnc.studies.scenarios import SCENARIOS
from rnc.urdf.catalog import load_robot
from rnc.urdf.robot import Robot

INERTIA = 0.05  # kg m^2 about the joint axis

WHEEL = f"""<robot name="wheel">
  <link name="base"/>
  <link name="wheel"><inertial><origin xyz="0 0 0"/><mass value="1"/>
    <inertia ixx="0.03" iyy="0.03" izz="{INERTIA}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="spin" type="revolute"><parent link="base"/><child link="wheel"/>
    <axis xyz="0 0 1"/><limit lower="-1000" upper="1000" effort="10" velocity="100"/>
    <dynamics damping="0.1" friction="0.2"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """One joint about the vertical: gravity exerts no torque on it."""
    path = tmp_path_factory.mktemp("wheel") / "wheel.urdf"
    path.write_text(WHEEL)
    return Robot.from_urdf(path)


def coast(robot, conditions, v0=2.0, steps=2000, dt=1e-3, torque=0.0):
    world = World(robot, dt, np.zeros((1, 1)), v0=np.array([[v0]]), conditions=[conditions])
    v = [world.v[0, 0]]
    for _ in range(steps):
        world.step(np.array([[torque]]))
        v.append(world.v[0, 0])
    return np.array(v)


def test_the_urdf_dynamics_are_applied_by_default(wheel):
    world = World(wheel, 1e-3, np.zeros((1, 1)), conditions=[Conditions()])
    assert world.viscous[0, 0] == 0.1 and world.coulomb[0, 0] == 0.2
    ideal = World(wheel, 1e-3, np.zeros((1, 1)), conditions=[Conditions(0.0, 0.0)])
    assert not ideal.viscous.any() and not ideal.coulomb.any()


def test_viscous_friction_decays_at_its_exponential_rate(wheel):
    b, dt = 0.1, 1e-3
    v = coast(wheel, Conditions(viscous=b, coulomb=0.0), dt=dt)
    # Implicit: v_(k+1) = v_k / (1 + dt B / I), the exponential exp(-B t / I) to O(dt).
    ratio = v[1:] / v[:-1]
    np.testing.assert_allclose(ratio, 1.0 / (1.0 + dt * b / INERTIA), rtol=1e-12)
    rate = -np.log(v[-1] / v[0]) / (len(v) - 1) / dt
    assert rate == pytest.approx(b / INERTIA, rel=dt * b / INERTIA)


def test_coulomb_friction_decays_linearly_then_holds_at_rest(wheel):
    fc, dt, v0 = 0.2, 1e-3, 2.0
    v = coast(wheel, Conditions(viscous=0.0, coulomb=fc), v0=v0, dt=dt)
    stop = v0 * INERTIA / fc  # 0.5 s
    moving = np.arange(len(v)) * dt < stop - dt
    np.testing.assert_allclose(v[moving], v0 - fc / INERTIA * np.arange(len(v))[moving] * dt,
                               rtol=0, atol=1e-12)
    after = np.arange(len(v)) * dt > stop + dt
    assert np.all(v[after] == 0.0)  # stuck exactly: no chatter


def test_stiction_holds_against_a_torque_below_it_and_slides_above(wheel):
    held = coast(wheel, Conditions(viscous=0.0, coulomb=0.2), v0=0.0, torque=0.15)
    assert np.all(held == 0.0)
    slides = coast(wheel, Conditions(viscous=0.0, coulomb=0.2), v0=0.0, torque=0.25,
                   steps=100)
    np.testing.assert_allclose(np.diff(slides) / 1e-3, (0.25 - 0.2) / INERTIA, rtol=1e-9)


def _coulomb_by_enumeration(inverse, start, h, limit):
    """The Coulomb torques found by trying every stuck/sliding pattern (the reference)."""
    d = len(start)
    for pattern in itertools.product((0, 1, -1), repeat=d):  # 0 stuck, +-1 against F_c
        slide = np.array(pattern, dtype=float)
        stuck = slide == 0
        torque = slide * limit
        if stuck.any():
            rest = start + h * inverse @ np.where(stuck, 0.0, torque)
            torque[stuck] = -np.linalg.solve(inverse[np.ix_(stuck, stuck)], rest[stuck]) / h
        after = start + h * inverse @ torque
        if (np.all(np.abs(torque[stuck]) <= limit[stuck])
                and np.all(torque[~stuck] * after[~stuck] <= 1e-12)):
            return torque
    raise AssertionError("no pattern fits")


def test_coupled_stiction_is_coulombs_law_for_every_joint_at_once():
    # The reference tries all 27 patterns of three joints; the solver must find the same
    # torques (the optimum of a strictly convex problem is unique).
    rng = np.random.default_rng(3)
    for _ in range(40):
        root = rng.normal(size=(3, 3))
        inverse = root @ root.T + 0.3 * np.eye(3)
        start, limit = rng.normal(scale=0.02, size=3), rng.uniform(0.5, 3.0, size=3)
        a, torque = coulomb(inverse[None], np.zeros((1, 3)), start[None] / 1e-3, 1e-3,
                            limit[None])
        assert np.allclose(torque[0], _coulomb_by_enumeration(inverse, start, 1e-3, limit),
                           rtol=1e-7, atol=1e-9)
        stuck = np.abs(torque[0]) < limit * (1 - 1e-9)
        assert np.all(np.abs(1e-3 * a[0])[stuck] <= 1e-12)  # v_(k+1) of the stuck joints


def test_a_joint_its_friction_holds_does_not_creep_through_the_others():
    # Table 1 from rest under 1.29 N m of Coulomb friction on every joint: the elbow
    # slides, the wrist holds. Each joint's stopping torque taken alone (one sweep) let the
    # wrist creep 1.4 mrad in 0.2 s through the elbow's friction torque.
    robot = load_robot("table1")
    q0 = np.array([1.072, -1.399, 0.689])
    world = World(robot, 1e-3, conditions=[Conditions(viscous=0.0, coulomb=1.29)],
                  q0=q0[None])
    for _ in range(200):
        world.step(np.zeros((1, 3)))
    assert abs(world.q[0, 1] - q0[1]) > 0.05  # the elbow fell
    assert abs(world.q[0, 2] - q0[2]) < 1e-12 and abs(world.v[0, 2]) < 1e-12


def test_armature_adds_to_the_joint_inertia(wheel):
    v = coast(wheel, Conditions(viscous=0.0, coulomb=0.0, armature=0.05), v0=0.0,
              torque=1.0, steps=10)
    np.testing.assert_allclose(np.diff(v) / 1e-3, 1.0 / (INERTIA + 0.05), rtol=1e-12)


def test_delay_shifts_the_applied_torque_exactly_and_bandwidth_lags_it(wheel):
    commands = np.sin(np.arange(60) * 0.3)[:, None, None]
    applied = {}
    for name, conditions in (("now", Conditions(0.0, 0.0)), ("late", Conditions(
            0.0, 0.0, delay=3)), ("slow", Conditions(0.0, 0.0, torque_bandwidth=20.0))):
        world = World(wheel, 1e-3, np.zeros((1, 1)), conditions=[conditions])
        out = []
        for command in commands:
            world.step(command)
            out.append(world.applied[0, 0])
        applied[name] = np.array(out)
    np.testing.assert_array_equal(applied["late"][:3], 0.0)
    np.testing.assert_array_equal(applied["late"][3:], applied["now"][:-3])
    alpha = 1.0 - np.exp(-2 * np.pi * 20.0 * 1e-3)
    expected, level = [], 0.0
    for command in applied["now"]:
        level += alpha * (command - level)
        expected.append(level)
    np.testing.assert_allclose(applied["slow"], expected, rtol=0, atol=1e-15)


def test_encoders_floor_to_the_count_and_difference_a_ramp_exactly(wheel):
    counts, dt = 4096, 1e-3
    resolution = 2 * np.pi / counts
    speed = 7 * resolution / dt  # seven counts a period
    world = World(wheel, dt, np.array([[0.3 * resolution]]), v0=np.array([[speed]]),
                  conditions=[Conditions(0.0, 0.0, encoder_counts=counts,
                                         velocity="difference")])
    readings = []
    for _ in range(20):
        q, v, _ = world.measure()
        truth = world.q[0, 0]
        assert q[0, 0] == np.floor(truth / resolution) * resolution
        readings.append(v[0, 0])
        world.step(np.zeros((1, 1)))
    # On a ramp of whole counts per period the difference is the speed, exactly.
    np.testing.assert_allclose(readings[1:], speed, rtol=1e-9)


def test_sensor_delay_shows_the_past_and_noise_is_seeded_per_source(wheel):
    late = World(wheel, 1e-3, np.zeros((1, 1)), v0=np.array([[1.0]]),
                 conditions=[Conditions(0.0, 0.0, sensor_delay=2)])
    seen, truth = [], []
    for _ in range(6):
        seen.append(late.measure()[0][0, 0])
        truth.append(late.q[0, 0])
        late.step(np.zeros((1, 1)))
    assert seen[:3] == [truth[0]] * 3 and seen[3:] == truth[1:4]

    def readings(**noise):
        world = World(wheel, 1e-3, np.zeros((1, 1)),
                      conditions=[Conditions(0.0, 0.0, **noise)])
        out = []
        for _ in range(2000):  # at rest: what the sensors add
            out.append(world.measure()[:2])
            world.step(np.zeros((1, 1)))
        return np.array(out)[:, :, 0, 0]

    both = readings(q_noise=0.01, v_noise=0.1, seed=5)
    np.testing.assert_array_equal(both, readings(q_noise=0.01, v_noise=0.1, seed=5))
    assert not np.array_equal(both, readings(q_noise=0.01, v_noise=0.1, seed=6))
    assert np.std(both[:, 0]) == pytest.approx(0.01, rel=0.1)
    assert np.std(both[:, 1]) == pytest.approx(0.1, rel=0.1)
    assert abs(np.corrcoef(both[:, 0], both[:, 1])[0, 1]) < 0.1  # independent sources


def test_bad_conditions_are_refused_naming_the_field():
    for field, value in (("delay", -1), ("encoder_counts", 0.0), ("velocity", "guess"),
                         ("torque_bandwidth", 0.0), ("q_noise", -0.1), ("armature", np.nan)):
        with pytest.raises(ConfigError, match=field if field != "velocity" else "velocity"):
            Conditions(**{field: value})
    with pytest.raises(ConfigError, match="unknown condition 'lag'"):
        Conditions().changed(lag=1)


def test_a_batch_member_is_the_single_run_with_every_condition_on():
    robot = load_robot("table1")
    # 2^18 counts: with 2^14 the identification's window search takes 394k periods per
    # pose (README, "The neural law under these conditions"), minutes for a test about
    # bit-identity.
    world = Conditions(viscous=0.5, coulomb=0.3, armature=0.01, delay=1,
                       torque_bandwidth=200.0, encoder_counts=2**18, velocity="filtered",
                       velocity_time_constant=0.002, q_noise=1e-5, v_noise=1e-3,
                       sensor_delay=1)
    base = SCENARIOS["load_change"].run_spec(duration=0.4, effort_limit_scale=0.3)
    specs = [replace(base, controller=name, gains="auto", noise=1.0, seed=k,
                     conditions=world) for k, name in enumerate(("nc", "pid", "lewis"))]
    batch = execute_batch(robot, specs, log_every=1)
    for b, spec in enumerate(specs):
        alone = execute(robot, spec).rollout
        for name in ("q", "v", "q_measured", "v_measured", "u", "u_applied", "friction"):
            np.testing.assert_array_equal(getattr(batch.rollouts[b], name),
                                          getattr(alone, name), err_msg=f"{b} {name}")
        assert not np.array_equal(alone.q_measured, alone.q)  # the sensors were on
