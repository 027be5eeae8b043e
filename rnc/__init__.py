"""rnc: robust neural control for robot arms.

The public API is re-exported here lazily: nothing heavy (Pinocchio, meshcat, matplotlib)
is imported until a name that needs it is used, so ``import rnc.controllers.neural`` runs
where only numpy is installed.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "BatchMember": ".batch",
    "BatchResult": ".batch",
    "CONTROLLERS": ".controllers",
    "Comparison": ".comparison",
    "ComputedTorqueController": ".controllers.computed_torque",
    "ConfigError": ".exceptions",
    "Controller": ".controllers.controller",
    "GAIN_DESIGNS": ".tuning",
    "GravityCompensatedPD": ".controllers.computed_torque",
    "InvalidUrdfError": ".exceptions",
    "LoadChange": ".disturbances",
    "NeuralConfig": ".controllers.neural",
    "NeuralController": ".controllers.neural",
    "NeuralKernel": ".controllers.neural",
    "PDController": ".controllers.pd",
    "PaperReport": ".paper",
    "Plant": ".plant",
    "PlantConfig": ".plant",
    "QuinticReference": ".references",
    "ReplayError": ".exceptions",
    "RncError": ".exceptions",
    "Robot": ".robot",
    "Rollout": ".rollout",
    "RunFileError": ".exceptions",
    "RunResult": ".runs",
    "RunSpec": ".runs",
    "SCENARIOS": ".scenarios",
    "Scenario": ".scenarios",
    "SimulationConfig": ".simulation",
    "SineReference": ".references",
    "SingularJacobianError": ".exceptions",
    "StepReference": ".references",
    "SweepSpec": ".sweep",
    "TorqueNoise": ".disturbances",
    "UnknownNameError": ".exceptions",
    "UrdfLimits": ".urdf_validation",
    "UrdfNotFoundError": ".exceptions",
    "UrdfValidationError": ".exceptions",
    "compare": ".comparison",
    "design_gains": ".tuning",
    "execute": ".runs",
    "execute_batch": ".runs",
    "export_html": ".replay",
    "identify_inertia": ".identification",
    "load_robot": ".catalog",
    "reproduce": ".paper",
    "robot_names": ".catalog",
    "run_batch": ".batch",
    "run_scenario": ".scenarios",
    "run_sweep": ".sweep",
    "simulate": ".simulation",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name], __name__), name)


#: Subpackages and modules reachable as attributes after ``import rnc`` (loaded on use).
_SUBMODULES = ("batch", "catalog", "cli", "comparison", "controllers", "disturbances",
               "exceptions", "identification", "metrics", "paper", "plant", "plots",
               "references", "replay", "robot", "rollout", "runs", "scenarios", "simulation",
               "sweep", "tuning", "urdf_validation")


def __dir__() -> list[str]:
    return [*__all__, *_SUBMODULES, "__version__"]
