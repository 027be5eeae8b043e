"""The batched engine equals N single runs of the same specs, masks diverging members."""

from dataclasses import replace

import numpy as np
import pytest

from rnc.batch import BatchMember, run_batch
from rnc.catalog import PAPER_Q0, PAPER_QREF, load_robot
from rnc.controllers.neural import LITERAL, NeuralConfig
from rnc.exceptions import ConfigError
from rnc.runs import execute, execute_batch
from rnc.scenarios import SCENARIOS, neural_overrides

DURATION = 3.0


def specs():
    small, load, hard = (SCENARIOS[n] for n in ("small_noise", "load_change", "hard_noise"))
    literal = neural_overrides(NeuralConfig.literal(damping=1e-3))
    return [
        small.run_spec(duration=DURATION, seed=0),
        hard.run_spec(duration=DURATION, seed=1),
        replace(load.run_spec(duration=DURATION, seed=2), noise=0.0),
        # The literal law diverges on unsaturated actuators (see test_paper_scenarios): it
        # must not spread.
        small.run_spec(duration=DURATION, seed=3, neural_overrides=literal,
                       effort_limit_scale=None),
    ]


def test_batch_equals_single_runs_and_masks_a_diverging_member():
    robot = load_robot("table1")
    runs = specs()
    result = execute_batch(robot, runs)
    references = [execute(robot, spec).rollout for spec in runs]
    for b, rollout in enumerate(references[:3]):
        assert not result.diverged[b]
        np.testing.assert_allclose(result.final_q[b], rollout.q[-1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(result.final_error[b], rollout.final_error(), atol=1e-9)
        np.testing.assert_allclose(result.rms_error[b], rollout.rms_error(), rtol=1e-7)
        np.testing.assert_allclose(result.rms_error_last_second[b], rollout.rms_error(1.0),
                                   rtol=1e-6)
        np.testing.assert_allclose(result.mean_u_last_second[b], rollout.mean_torque(1.0),
                                   rtol=1e-6, atol=1e-9)
        assert result.settling_time[b] == pytest.approx(rollout.settling_time(), abs=2e-3)
    diverged = references[3]
    assert diverged.diverged and result.diverged[3]
    assert result.stop_time[3] == pytest.approx(diverged.duration, abs=2e-3)
    assert result.stop_reason[3] and "at t =" in result.stop_reason[3]
    assert np.all(np.isfinite(result.final_q))
    assert [row["diverged"] for row in result.rows()] == [False, False, False, True]


def test_batch_needs_one_hidden_size():
    members = [BatchMember(PAPER_Q0, PAPER_QREF, NeuralConfig(hidden=1)),
               BatchMember(PAPER_Q0, PAPER_QREF, NeuralConfig(hidden=2))]
    with pytest.raises(ConfigError, match="same hidden"):
        run_batch(load_robot("table1"), members, duration=0.01)


def test_batch_refuses_what_it_cannot_run():
    robot = load_robot("table1")
    spec = SCENARIOS["small_noise"].run_spec(duration=0.01)
    with pytest.raises(ConfigError, match="cannot run in a batch"):
        execute_batch(robot, [replace(spec, controller="pd")])
    with pytest.raises(ConfigError, match="same dt"):
        execute_batch(robot, [spec, replace(spec, dt=2e-3)])
    with pytest.raises(ConfigError, match="same duration"):
        execute_batch(robot, [spec, replace(spec, duration=0.02)])
    with pytest.raises(ConfigError, match="step and quintic references"):
        execute_batch(robot, [replace(spec, integrator="rk4")])
    with pytest.raises(ConfigError, match="step and quintic references"):
        execute_batch(robot, [replace(spec, reference="sine")])


def test_literal_overrides_are_the_literal_config():
    assert NeuralConfig.literal() == NeuralConfig(**LITERAL)
