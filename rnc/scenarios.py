"""The paper's three simulation cases (section V), as data."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .controllers.neural import NeuralConfig, NeuralController
from .disturbances import LoadChange, TorqueNoise
from .exceptions import UnknownNameError
from .plant import Integrator, Plant, PlantConfig
from .references import step_reference
from .robot import PAPER_GRAVITY, Robot
from .rollout import Rollout
from .simulation import SimulationConfig, simulate

#: Initial joint positions theta_i of section V [rad].
PAPER_Q0 = (np.pi / 2, 0.0, 0.0)
#: Desired joint positions theta_ref of section V [rad].
PAPER_QREF = (0.0, -np.pi / 2, np.pi / 4)


@dataclass(frozen=True)
class Scenario:
    """One of the paper's cases: the disturbances, and what the paper reports for it.

    Attributes:
        name: identifier (``small_noise``, ``load_change``, ``hard_noise``).
        description: one line for people.
        noise_amplitude: maximum amplitude A_WN of the torque white noise [N m].
        load_link: link whose mass changes, or None.
        load_mass: its new mass [kg].
        load_time_fraction: time of the change as a fraction of t_f (paper: 1/10).
        paper_e_u: E_U the paper reports [N^2 m^2].
        paper_final_u: final torques U the paper reports [N m].
    """

    name: str
    description: str
    noise_amplitude: float
    load_link: str | None = None
    load_mass: float = 0.0
    load_time_fraction: float = 0.1
    paper_e_u: float = float("nan")
    paper_final_u: tuple[float, ...] = ()

    def plant_config(self, *, duration: float, dt: float, seed: int, substeps: int = 1,
                     integrator: Integrator = "semi_implicit_euler") -> PlantConfig:
        """The plant of this case for a run of ``duration`` [s] at period ``dt`` [s]."""
        changes: tuple[LoadChange, ...] = ()
        if self.load_link is not None:
            changes = (LoadChange(self.load_link, self.load_mass,
                                  self.load_time_fraction * duration),)
        return PlantConfig(
            dt=dt, substeps=substeps, integrator=integrator, gravity=PAPER_GRAVITY,
            noise=TorqueNoise(self.noise_amplitude, seed=seed), load_changes=changes,
        )


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("small_noise", "torque white noise, A_WN = 1 N m", 1.0,
                 paper_e_u=1.4694e-26, paper_final_u=(-8.6098, 0.0338, 0.0274)),
        Scenario("load_change", "A_WN = 1 N m and link 3 mass 1 -> 3 kg at t_f/10", 1.0,
                 load_link="link3", load_mass=3.0,
                 paper_e_u=2.2917e-26, paper_final_u=(-7.5853, 0.3150, 0.0571)),
        Scenario("hard_noise", "torque white noise, A_WN = 5 N m", 5.0,
                 paper_e_u=5.9112e-26, paper_final_u=(-7.1535, 0.3909, 0.2896)),
    )
}


def get_scenario(name: str) -> Scenario:
    """The paper case called ``name``.

    Raises:
        UnknownNameError: no such case.
    """
    if name not in SCENARIOS:
        raise UnknownNameError("scenario", name, SCENARIOS)
    return SCENARIOS[name]


def seeds(seed: int) -> tuple[int, int]:
    """Independent (noise, weights) seeds derived from one run seed."""
    noise, weights = np.random.SeedSequence(seed).spawn(2)
    return int(noise.generate_state(1)[0]), int(weights.generate_state(1)[0])


def run_scenario(
    scenario: Scenario | str,
    *,
    robot: Robot | None = None,
    neural: NeuralConfig | None = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    seed: int = 0,
    substeps: int = 1,
    integrator: Integrator = "semi_implicit_euler",
    progress: bool = False,
) -> tuple[Rollout, Plant]:
    """Run the neural controller through one paper case on the Table 1 arm.

    Args:
        scenario: the case or its name.
        robot: the arm (default: the Table 1 arm).
        neural: the controller's constants; its ``seed`` is replaced by one derived from
            ``seed``.
        duration: t_f [s].
        dt: control period [s].
        seed: run seed; the noise and the initial weights get independent seeds from it.
        substeps: physics sub-steps per control period.
        integrator: the plant's integrator.
        progress: show a progress bar.

    Returns:
        The rollout and the plant in its final state (payload in force at t_f).
    """
    if isinstance(scenario, str):
        scenario = get_scenario(scenario)
    robot = robot or Robot.table1()
    noise_seed, weight_seed = seeds(seed)
    plant = Plant(
        robot,
        scenario.plant_config(duration=duration, dt=dt, seed=noise_seed, substeps=substeps,
                              integrator=integrator),
        q0=PAPER_Q0,
    )
    controller = NeuralController(robot.nv, replace(neural or NeuralConfig(), seed=weight_seed))
    rollout = simulate(
        plant, controller, step_reference(PAPER_QREF),
        SimulationConfig(duration=duration, progress=progress, label=scenario.name),
    )
    return rollout, plant
