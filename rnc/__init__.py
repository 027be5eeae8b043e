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
    "ComputedTorqueController": ".controllers.computed_torque",
    "ConfigError": ".exceptions",
    "GravityCompensatedPD": ".controllers.computed_torque",
    "QuinticReference": ".references",
    "ReplayError": ".replay",
    "RunSpec": ".runs",
    "SineReference": ".references",
    "SweepSpec": ".sweep",
    "UrdfLimits": "._urdf_check",
    "UrdfValidationError": "._urdf_check",
    "design_gains": ".tuning",
    "execute": ".runs",
    "export_html": ".replay",
    "identify_inertia": ".identification",
    "load_robot": ".catalog",
    "robot_names": ".catalog",
    "run_batch": ".batch",
    "run_sweep": ".sweep",
    "Controller": ".controllers.controller",
    "InvalidUrdfError": ".exceptions",
    "LoadChange": ".disturbances",
    "NeuralConfig": ".controllers.neural",
    "NeuralController": ".controllers.neural",
    "PDController": ".controllers.pd",
    "Plant": ".plant",
    "PlantConfig": ".plant",
    "RncError": ".exceptions",
    "Robot": ".robot",
    "Rollout": ".rollout",
    "SCENARIOS": ".scenarios",
    "Scenario": ".scenarios",
    "SimulationConfig": ".simulation",
    "StepReference": ".references",
    "TorqueNoise": ".disturbances",
    "UnknownNameError": ".exceptions",
    "UrdfNotFoundError": ".exceptions",
    "run_scenario": ".scenarios",
    "simulate": ".simulation",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name], __name__), name)


def __dir__() -> list[str]:
    return [*__all__, "__version__"]
