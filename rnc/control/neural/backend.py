"""Which kernel runs the neural law: numpy, or the same source compiled by numba.

Two kernels run one source (:mod:`.law`, :func:`.kernel.control_step`). ``numpy`` runs it
as written. ``numba`` (optional: the ``rnc[fast]`` extra) compiles it once per machine and
caches the result on disk (:mod:`._cache`), so that a later process only loads it. The
compiled kernel is chosen whenever numba imports; the environment variable
``RNC_NEURAL_KERNEL`` (``auto``, ``numpy`` or ``numba``), or the ``kernel`` argument of
:func:`make_kernel` and of the controller, forces one. When numba imports but cannot
compile the law, the numpy kernel runs instead, with a :class:`KernelFallbackWarning`.
:func:`kernel_report` tells which kernel runs and what compiling or loading it cost.

Compiling takes about a minute on an idle machine, once. The library compiles when a
kernel is built (before a robot's first control period, never inside one). The ``rnc`` command sets
:data:`BACKGROUND_ENV` instead, so that its first run is no slower than numpy: with
``auto``, a law not cached yet runs on numpy in that process (said once) while a detached
process compiles and caches it for the next runs; ``numba`` asked for compiles at once.

This module is the only one that knows both kernels: :mod:`.kernel` knows neither
:mod:`._compiled` nor this one, and :mod:`._compiled` builds on :mod:`.kernel`.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...exceptions import ConfigError
from .config import NeuralConfig
from .kernel import KernelFallbackWarning, NeuralKernel

#: The environment variable that picks the kernel: ``auto`` (the default), ``numpy``, ``numba``.
KERNEL_ENV = "RNC_NEURAL_KERNEL"
#: The kernels, and ``auto``: numba when it imports, numpy otherwise.
KERNELS = ("auto", "numpy", "numba")
#: Set to ``1`` (by the ``rnc`` command, for its worker processes too): ``auto`` leaves a
#: compilation to a background process and runs numpy meanwhile.
BACKGROUND_ENV = "RNC_COMPILE_IN_BACKGROUND"

_COMPILED: dict[str, Any] = {}  # the compiled module once imported, or why it is not


def make_kernel(dof: int, configs: NeuralConfig | Sequence[NeuralConfig], *,
                strict: bool = True, effort_limit: np.ndarray | None = None,
                kernel: str | None = None) -> NeuralKernel:
    """The kernel of one arm (one config) or of a batch (a sequence, batch first).

    Args:
        dof: joints d.
        configs: one arm's constants, or each member's.
        strict: raise on a singular J J^T (:class:`NeuralKernel`); False: NaN torques.
        effort_limit: the actuators' torque limits, (d,) or (N, d) [N m], or None.
        kernel: ``auto``, ``numpy`` or ``numba``; None: ``RNC_NEURAL_KERNEL``, else ``auto``.

    Raises:
        ConfigError: bad gains, a batch whose members differ in hidden size or in
            anti-windup, an unknown kernel, or ``numba`` asked for and numba does not
            import or compile (``auto`` falls back to numpy then).
    """
    compiled = _compiled_kernel(kernel)
    if compiled is not None:
        made = compiled.build(dof, configs, strict, effort_limit,
                              background=compiles_in_background(kernel))
        if made is not None:
            return made
        if kernel_choice(kernel) == "numba":
            raise ConfigError(f"the numba kernel could not be built: "
                              f"{_COMPILED['module'].BROKEN}")
    return NeuralKernel.from_configs(dof, configs, strict, effort_limit)


def kernel_choice(kernel: str | None = None) -> str:
    """The kernel asked for: ``kernel``, else ``RNC_NEURAL_KERNEL``, else ``auto``.

    Raises:
        ConfigError: not one of :data:`KERNELS`.
    """
    choice = kernel if kernel is not None else (os.environ.get(KERNEL_ENV) or "auto")
    choice = choice.strip().lower()
    if choice not in KERNELS:
        raise ConfigError(f"kernel must be one of {', '.join(KERNELS)}, got {choice!r} "
                          f"(argument or {KERNEL_ENV})")
    return choice


def compiles_in_background(kernel: str | None = None) -> bool:
    """Whether a law not cached yet runs on numpy while it compiles elsewhere.

    ``auto`` with :data:`BACKGROUND_ENV` set to ``1`` (the ``rnc`` command).
    """
    return kernel_choice(kernel) == "auto" and os.environ.get(BACKGROUND_ENV) == "1"


def build_seconds() -> float:
    """Seconds this process has spent compiling or loading the compiled law so far [s].

    What a timing of a run subtracts to exclude the one-off cost (0 with numpy).
    """
    module = _COMPILED.get("module")
    if module is None:
        return 0.0
    return float(sum(entry["seconds"] for entry in module.compile_report().values()))


def _compiled_kernel(kernel: str | None) -> Any:
    """The compiled kernel's class when it is to run, else None (numpy).

    Raises:
        ConfigError: ``numba`` asked for and numba does not import.
    """
    choice = kernel_choice(kernel)
    if choice == "numpy":
        return None
    if "module" not in _COMPILED and "error" not in _COMPILED:
        try:
            from . import _compiled
        except ImportError as error:  # numba absent (or unusable): the numpy kernel
            _COMPILED["error"] = error
        except Exception as error:  # numba imports but breaks: say so, run numpy
            _COMPILED["error"] = error
            warnings.warn(f"numba failed to import ({error!r}); the neural law runs on "
                          "numpy", KernelFallbackWarning, stacklevel=3)
        else:
            _COMPILED["module"] = _compiled
    if "module" not in _COMPILED:
        if choice == "numba":
            raise ConfigError(f"the numba kernel needs numba (pip install 'rnc[fast]'): "
                              f"{_COMPILED['error']}")
        return None
    return _COMPILED["module"].CompiledKernel


def kernel_report(kernel: str | None = None) -> dict[str, Any]:
    """Which kernel runs now, and what building the compiled one cost in this process.

    Returns:
        ``kernel``: ``numba`` or ``numpy``; ``reason``: why numpy, when it is;
        ``compile``: one entry per compiled variant built so far in this process
        (``seconds``: the first call, compiling or loading the disk cache; ``cache``:
        ``hit`` when it was loaded from disk, ``miss`` when compiled), empty for numpy.
    """
    compiled = _compiled_kernel(kernel)
    if compiled is None:
        if kernel_choice(kernel) == "numpy":
            reason = "numpy asked for"
        else:
            reason = f"numba does not import: {_COMPILED.get('error')}"
        return {"kernel": "numpy", "reason": reason, "compile": {}}
    module = _COMPILED["module"]
    if module.DEFERRED and compiles_in_background(kernel):
        return {"kernel": "numpy", "reason": f"not compiled yet: {module.DEFERRED}",
                "compile": module.compile_report()}
    if module.CACHE_REFUSED:
        return {"kernel": "numpy", "reason": module.CACHE_REFUSED,
                "compile": module.compile_report()}
    if module.BROKEN:
        return {"kernel": "numpy", "reason": f"numba failed to compile: {module.BROKEN}",
                "compile": module.compile_report()}
    return {"kernel": "numba", "reason": None, "compile": module.compile_report()}
