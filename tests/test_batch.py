"""The batched engine equals N single runs, masks diverging members, reports them."""

from dataclasses import replace

import numpy as np
import pytest

from rnc.batch import BatchMember, members_for_seeds, run_batch
from rnc.controllers.neural import NeuralConfig
from rnc.disturbances import LoadChange
from rnc.exceptions import ConfigError
from rnc.robot import Robot
from rnc.scenarios import PAPER_GRAVITY, PAPER_Q0, PAPER_QREF, SCENARIOS, run_scenario

DURATION = 3.0


def single(seed, noise, load_mass=None, neural=None):
    scenario = replace(SCENARIOS["small_noise"], noise_amplitude=noise)
    if load_mass is not None:
        scenario = replace(scenario, load_link="link3", load_mass=load_mass)
    return run_scenario(scenario, duration=DURATION, seed=seed, neural=neural)[0]


def test_batch_equals_single_runs_and_masks_a_diverging_member():
    robot = Robot.table1()
    load = LoadChange("link3", 3.0, 0.1 * DURATION)
    members = [
        *members_for_seeds(PAPER_Q0, PAPER_QREF, [0], noise=1.0),
        *members_for_seeds(PAPER_Q0, PAPER_QREF, [1], noise=5.0, loads=(load,)),
        *members_for_seeds(PAPER_Q0, PAPER_QREF, [2], noise=0.0, loads=(load,)),
        # The literal law diverges (see test_paper_scenarios): it must not spread.
        *members_for_seeds(PAPER_Q0, PAPER_QREF, [3], noise=1.0,
                           neural=NeuralConfig.literal(damping=1e-3)),
    ]
    result = run_batch(robot, members, duration=DURATION, gravity=PAPER_GRAVITY,
                       compute_e_u=True)
    references = [single(0, 1.0), single(1, 5.0, 3.0), single(2, 0.0, 3.0),
                  single(3, 1.0, neural=NeuralConfig.literal(damping=1e-3))]
    for b, rollout in enumerate(references[:3]):
        assert not result.diverged[b]
        np.testing.assert_allclose(result.final_q[b], rollout.q[-1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(result.final_error[b], rollout.final_error(), atol=1e-9)
        np.testing.assert_allclose(result.rms_error[b], rollout.rms_error(), rtol=1e-7)
        assert result.settling_time[b] == pytest.approx(rollout.settling_time(), abs=2e-3)
        assert 0 < result.e_u[b] < 1e-18
    diverged = references[3]
    assert diverged.diverged and result.diverged[3]
    assert result.stop_time[3] == pytest.approx(diverged.duration, abs=2e-3)
    assert result.stop_reason[3] and "at t =" in result.stop_reason[3]
    assert np.all(np.isfinite(result.final_q))
    rows = result.rows()
    assert [row["diverged"] for row in rows] == [False, False, False, True]


def test_batch_needs_one_hidden_size():
    members = [BatchMember(PAPER_Q0, PAPER_QREF, NeuralConfig(hidden=1)),
               BatchMember(PAPER_Q0, PAPER_QREF, NeuralConfig(hidden=2))]
    with pytest.raises(ConfigError, match="same hidden size"):
        run_batch(Robot.table1(), members, duration=0.01)
