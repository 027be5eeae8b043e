"""Other arms: identification, the sampled-loop design against simulation, convergence."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from rnc.control.computed_torque import ComputedTorqueController
from rnc.control.gains import gain_matrix
from rnc.control.neural import NeuralController, network_output
from rnc.design.identification import identify_inertia
from rnc.design.linear_loop import sampled_loop_matrix
from rnc.design.tuning import design_gains
from rnc.sim.plant import Plant
from rnc.sim.references import StepReference
from rnc.sim.simulation import SimulationConfig, simulate
from rnc.studies.runs import RunSpec, default_q0, default_qref, execute
from rnc.urdf.catalog import load_robot


@pytest.fixture(scope="module", params=["ur5", "panda"])
def arm(request):
    return load_robot(request.param)


@pytest.mark.parametrize("name", ["table1", "ur5"])
def test_identified_inertia_matches_pinocchio(name):
    robot = load_robot(name)
    q0 = default_q0(robot)
    estimate = identify_inertia(Plant(robot, q0=q0))
    true = robot.mass_matrix(q0)
    assert np.linalg.norm(estimate.inertia - true) / np.linalg.norm(true) < 0.10
    np.testing.assert_allclose(np.diag(estimate.inertia), np.diag(true), rtol=0.10)


def test_default_poses_respect_limits(arm):
    q0 = default_q0(arm)
    q_ref = default_qref(arm, q0)
    assert np.all(q_ref >= arm.lower_limits) and np.all(q_ref <= arm.upper_limits)
    np.testing.assert_allclose(np.abs(q_ref - q0), 0.5)


def test_linearised_prediction_agrees_with_simulation(arm):
    """A small step: the sampled-loop model predicts the simulated error to a few percent."""
    d = arm.nv
    q0 = default_q0(arm)
    q_ref = q0 + 0.01 * np.where(np.arange(d) % 2 == 0, 1.0, -1.0)
    design = design_gains(arm.mass_matrix(q0), 1e-3)
    config = replace(design.neural, seed=3)
    rollout = simulate(Plant(arm, q0=q0), NeuralController(d, config),
                       StepReference(tuple(q_ref)), SimulationConfig(duration=3.0))
    data = arm.model.createData()

    def gravity(q):
        return pin.computeGeneralizedGravity(arm.model, data, q).copy()

    eps = 1e-6
    stiffness = np.column_stack([(gravity(q_ref + eps * e) - gravity(q_ref - eps * e)) / (2 * eps)
                                 for e in np.eye(d)])
    a = sampled_loop_matrix(arm.mass_matrix(q_ref), config, 1e-3, stiffness)
    net = NeuralController(d, config)
    c0 = network_output(net.w1, net.w2, np.concatenate([q0, np.zeros(d)]))[0] - gravity(q_ref)
    dq = q0 - q_ref
    z = np.concatenate([dq, np.zeros(d), c0, np.zeros(d),
                        c0 - gain_matrix(config.lambda2, d, "lambda2") @ dq])
    predicted = []
    for _ in rollout.t:
        predicted.append(z[:d])
        z = a @ z
    scale = np.abs(rollout.error).max()
    assert np.abs(np.array(predicted) - rollout.error).max() < 0.05 * scale
    assert design.stable


@pytest.mark.parametrize("noisy", [False, True])
def test_neural_controller_converges_with_defaults(arm, noisy):
    noise = 0.0
    if noisy:  # noise scaled to the arm: alone it would accelerate each joint by <= 5 rad/s^2
        noise = tuple(5.0 * np.diag(arm.mass_matrix(default_q0(arm))))
    result = execute(arm, RunSpec(noise=noise, duration=10.0))
    assert not result.rollout.diverged, result.rollout.stop_reason
    assert result.rollout.final_error().max() < 1e-2


def test_quintic_tracking_is_reported(arm):
    result = execute(arm, RunSpec(reference="quintic", move_time=2.0, duration=4.0))
    assert not result.rollout.diverged
    rms = np.asarray(result.summary["rms_error_rad"])
    assert np.all(np.isfinite(rms)) and rms.max() < 0.05


def test_computed_torque_with_exact_model_tracks_to_round_off(arm):
    q0 = default_q0(arm)
    q_ref = default_qref(arm, q0)
    rollout = simulate(Plant(arm, q0=q0), ComputedTorqueController(arm, 400.0, 40.0),
                       StepReference(tuple(q_ref)), SimulationConfig(duration=3.0))
    assert rollout.final_error().max() < 1e-12
    wrong = simulate(Plant(arm, q0=q0), ComputedTorqueController(arm, 400.0, 40.0, 1.3),
                     StepReference(tuple(q_ref)), SimulationConfig(duration=3.0))
    assert wrong.final_error().max() > 1e-6  # a wrong model leaves a steady error


def test_a_light_joint_behind_a_large_limit_is_identified_with_a_smaller_pulse(tmp_path):
    """Link 3 at 50 g behind a 100 N m limit: 5 % of the limit would throw it far in a
    window; the pulse shrinks until the larger one moves it at most max_move, and the
    estimate is the model's again."""
    from rnc.urdf.catalog import TABLE1_URDF
    from rnc.urdf.robot import Robot

    text = TABLE1_URDF.read_text().replace(
        '<mass value="1.0"/>\n      <inertia ixx="0.0008" ixy="0.0" ixz="0.0" iyy="0.0246" '
        'iyz="0.0" izz="0.0246"/>',
        '<mass value="0.05"/>\n      <inertia ixx="0.00004" ixy="0.0" ixz="0.0" '
        'iyy="0.00123" iyz="0.0" izz="0.00123"/>')
    assert 'mass value="0.05"' in text
    (tmp_path / "light.urdf").write_text(text.replace('name="table1_arm"', 'name="light"'))
    robot = Robot.from_urdf(tmp_path / "light.urdf")
    q0 = default_q0(robot)
    estimate = identify_inertia(Plant(robot, q0=q0))
    true = robot.mass_matrix(q0)
    assert estimate.pulses[2] < 0.05 * 100.0  # shrunk from 5 % of the limit
    # Without the shrinking: 0.4 % off on joint 2 and G 0.017 N m off on joint 2.
    np.testing.assert_allclose(np.diag(estimate.inertia), np.diag(true), rtol=2e-3)
    np.testing.assert_allclose(estimate.gravity, robot.gravity_torque(q0), atol=5e-3)


def test_the_initial_weights_scale_with_the_stiffest_feedback():
    """An arm of 100 N m/rad keeps the 0.1 of NeuralConfig; a 2e-5 kg m^2 joint gets the
    scale at which the untrained net pushes as its feedback does 0.01 rad off."""
    from rnc.design.tuning import DesignOptions, neural_config_for

    options = DesignOptions()
    assert neural_config_for(np.eye(2), 40.0, 10.0, 0.0, options).weight_scale == 0.1
    light = neural_config_for(np.diag([1.0, 2e-5]), 40.0, 10.0, 0.0, options)
    p, p_i = 40.0, 4.0
    stiffness = (p * p + 2 * p * p_i) * 2e-5
    m = light.hidden
    assert light.weight_scale ** 2 * np.sqrt(m) == pytest.approx(0.01 * stiffness)


def test_stiction_does_not_corrupt_the_identified_gravity():
    """TALOS's left arm under its URDF's friction (1 N m Coulomb on joints of 3 to 22 N m):
    the pulses that stiction holds grow until the joints slide, and the gravity read at
    rest stays within 1 N m of Pinocchio's (0.48 N m measured; 16.6 N m off when a held
    joint's column was read as an inertia)."""
    from rnc.sim.conditions import CONDITIONS
    from rnc.sim.plant import PlantConfig

    robot = load_robot("talos_left_arm")
    q0 = default_q0(robot)
    estimate = identify_inertia(Plant(robot, PlantConfig(conditions=CONDITIONS["urdf"]), q0=q0))
    limits = robot.effort_limits
    assert np.any(estimate.pulses > 0.05 * limits)  # some pulse grew past the first one
    assert np.abs(estimate.gravity - robot.gravity_torque(q0)).max() < 1.0


def test_a_light_wrist_behind_a_large_limit_is_not_read_as_held():
    """SO-101's wrist_roll (4e-5 kg m^2 behind 10 N m) under industrial friction (0.2 N m
    Coulomb): the first pulse both reads some friction and carries the wrist too far, and
    that reading is kept (shrinking the pulse below the friction read it as held: 3000x
    too heavy, gains to match, the wrist at 35x its velocity limit)."""
    from rnc.sim.conditions import CONDITIONS
    from rnc.sim.plant import PlantConfig
    from rnc.urdf.catalog import example_robot_data_share
    from rnc.urdf.robot import Robot

    robot = Robot.from_urdf(example_robot_data_share() / "example-robot-data" / "robots"
                            / "so_arm_description" / "urdf" / "so101.urdf")
    q0 = default_q0(robot)
    estimate = identify_inertia(Plant(robot, PlantConfig(conditions=CONDITIONS["industrial"]),
                                      q0=q0))
    j = robot.joint_names.index("wrist_roll")
    true = robot.mass_matrix(q0)[j, j]
    assert true < estimate.inertia[j, j] < 10.0 * true
