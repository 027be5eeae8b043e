"""rnc: robust neural control for robot arms.

The public API is re-exported here lazily: nothing heavy (Pinocchio, meshcat, matplotlib)
is imported until a name that needs it is used, so ``import rnc.control.neural`` runs
where only numpy is installed. The subpackages show the architecture, one concept per
module, imports running one way (down this list):

- :mod:`rnc.urdf`: the gate every description passes, packages, xacro, :class:`Robot`,
  the catalog;
- :mod:`rnc.sim`: the plant, disturbances, references, the closed loop, rollouts, metrics;
- :mod:`rnc.control`: the controller interface, the paper's neural controller (numpy
  only), its rivals and baselines, and their registry;
- :mod:`rnc.design`: model-free identification, gain design, the linearised loop;
- :mod:`rnc.studies`: the run pipeline, the paper, comparisons, sweeps, stability maps,
  benchmarks;
- :mod:`rnc.viz`: figures and HTML replays;
- :mod:`rnc.cli`: the ``rnc`` command.

The subpackages are attributes of ``rnc`` the same way, imported on first use;
``__all__`` holds the re-exported names only, so ``from rnc import *`` imports no module
that no name needs. The ``TYPE_CHECKING`` block mirrors the lazy table, so type checkers
see the real classes.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from .control.computed_torque import ComputedTorqueController, GravityCompensatedPD
    from .control.controller import Controller
    from .control.lewis import LewisConfig, LewisController
    from .control.neural.config import NeuralConfig
    from .control.neural.controller import NeuralController
    from .control.neural.kernel import NeuralKernel
    from .control.pd import PDController
    from .control.pid import PIDController
    from .control.registry import CONTROLLERS
    from .design.identification import identify_inertia
    from .design.tuning import GAIN_DESIGNS, design_gains
    from .exceptions import (
        ConfigError,
        InvalidUrdfError,
        NotRegularFileError,
        PackageNotFoundError,
        ReplayError,
        RncError,
        RobotDataNotFoundError,
        RunFileError,
        SchedulerUnreachableError,
        SingularJacobianError,
        StictionError,
        UnknownNameError,
        UrdfNotFoundError,
        UrdfTooLargeError,
        UrdfValidationError,
        XacroError,
    )
    from .sim.batch import BatchMember, BatchResult, run_batch
    from .sim.disturbances import LoadChange, TorqueNoise
    from .sim.plant import Plant, PlantConfig
    from .sim.references import QuinticReference, SineReference, StepReference
    from .sim.rollout import Rollout
    from .sim.simulation import SimulationConfig, simulate
    from .studies.comparison import Comparison, compare
    from .studies.paper import PaperReport, reproduce
    from .studies.runs import RunResult, RunSpec, execute, execute_batch
    from .studies.scenarios import SCENARIOS, Scenario, run_scenario
    from .studies.sweep.execute import run_sweep
    from .studies.sweep.spec import SweepSpec
    from .urdf.catalog import load_robot, robot_names
    from .urdf.gate import UrdfLimits
    from .urdf.robot import Robot
    from .viz.notebook import show
    from .viz.replay import export_html

_EXPORTS = {
    "BatchMember": ".sim.batch",
    "BatchResult": ".sim.batch",
    "CONTROLLERS": ".control.registry",
    "Comparison": ".studies.comparison",
    "ComputedTorqueController": ".control.computed_torque",
    "ConfigError": ".exceptions",
    "Controller": ".control.controller",
    "GAIN_DESIGNS": ".design.tuning",
    "GravityCompensatedPD": ".control.computed_torque",
    "InvalidUrdfError": ".exceptions",
    "LewisConfig": ".control.lewis",
    "LewisController": ".control.lewis",
    "LoadChange": ".sim.disturbances",
    "NeuralConfig": ".control.neural.config",
    "NeuralController": ".control.neural.controller",
    "NeuralKernel": ".control.neural.kernel",
    "NotRegularFileError": ".exceptions",
    "PDController": ".control.pd",
    "PIDController": ".control.pid",
    "PackageNotFoundError": ".exceptions",
    "PaperReport": ".studies.paper",
    "Plant": ".sim.plant",
    "PlantConfig": ".sim.plant",
    "QuinticReference": ".sim.references",
    "ReplayError": ".exceptions",
    "RncError": ".exceptions",
    "Robot": ".urdf.robot",
    "RobotDataNotFoundError": ".exceptions",
    "Rollout": ".sim.rollout",
    "RunFileError": ".exceptions",
    "RunResult": ".studies.runs",
    "RunSpec": ".studies.runs",
    "SCENARIOS": ".studies.scenarios",
    "Scenario": ".studies.scenarios",
    "SchedulerUnreachableError": ".exceptions",
    "SimulationConfig": ".sim.simulation",
    "SineReference": ".sim.references",
    "SingularJacobianError": ".exceptions",
    "StictionError": ".exceptions",
    "StepReference": ".sim.references",
    "SweepSpec": ".studies.sweep.spec",
    "TorqueNoise": ".sim.disturbances",
    "UnknownNameError": ".exceptions",
    "UrdfLimits": ".urdf.gate",
    "UrdfNotFoundError": ".exceptions",
    "UrdfTooLargeError": ".exceptions",
    "UrdfValidationError": ".exceptions",
    "XacroError": ".exceptions",
    "compare": ".studies.comparison",
    "design_gains": ".design.tuning",
    "execute": ".studies.runs",
    "execute_batch": ".studies.runs",
    "export_html": ".viz.replay",
    "identify_inertia": ".design.identification",
    "load_robot": ".urdf.catalog",
    "reproduce": ".studies.paper",
    "robot_names": ".urdf.catalog",
    "run_batch": ".sim.batch",
    "run_scenario": ".studies.scenarios",
    "run_sweep": ".studies.sweep.execute",
    "show": ".viz.notebook",
    "simulate": ".sim.simulation",
}

__all__ = sorted(_EXPORTS)

#: The subpackages, imported on first use.
_SUBPACKAGES = frozenset({"cli", "control", "design", "exceptions", "sim", "studies", "urdf",
                          "viz"})


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    if name in _SUBPACKAGES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*__all__, *_SUBPACKAGES, "__version__"})
