"""Controllers: the interface, the paper's neural controller and baselines.

Imports are lazy so that ``import rnc.controllers.neural`` needs numpy alone.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "ComputedTorqueController": ".computed_torque",
    "Controller": ".controller",
    "GravityCompensatedPD": ".computed_torque",
    "NeuralConfig": ".neural",
    "NeuralController": ".neural",
    "PDController": ".pd",
    "SingularJacobianError": ".neural",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name], __name__), name)


def __dir__() -> list[str]:
    return __all__
