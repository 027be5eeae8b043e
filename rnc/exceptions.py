"""The exception tree of rnc: every error the package raises on purpose is an ``RncError``.

Each class also subclasses the built-in error it refines, so callers may catch either.
Messages name the bad value and, where there is a finite set, list the valid choices.

::

    RncError
    +-- ConfigError (ValueError)              a parameter out of range or of the wrong shape
    +-- UnknownNameError (LookupError)        a name not among the valid choices
    +-- UrdfNotFoundError (FileNotFoundError) no such URDF file
    +-- InvalidUrdfError (ValueError)         a file rnc cannot control
    |   +-- UrdfValidationError               the validation gate's problems, all listed
    |       +-- UrdfTooLargeError             over the gate's caps
    +-- RobotDataNotFoundError (FileNotFoundError)  example-robot-data is missing
    +-- RunFileError (ValueError)             a saved run (.npz) is missing or unreadable
    +-- ReplayError (RuntimeError)            an HTML replay cannot be made
    +-- SingularJacobianError (ArithmeticError)  the law's J J^T lost rank (no damping)
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


class RncError(Exception):
    """Base class of every error raised on purpose by rnc."""


class ConfigError(RncError, ValueError):
    """A parameter is out of its valid range or of the wrong shape."""


class UnknownNameError(RncError, LookupError):
    """A name (joint, link, robot, scenario, controller) is not one of the valid choices."""

    def __init__(self, kind: str, name: str, choices: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.choices = sorted(choices)
        super().__init__(
            f"unknown {kind} {name!r}; valid {kind}s: {', '.join(self.choices) or '(none)'}"
        )

    def __str__(self) -> str:
        # LookupError would otherwise show the repr of the message.
        return str(self.args[0])


def lookup(registry: Mapping[str, T], kind: str, name: str) -> T:
    """``registry[name]``, or an :class:`UnknownNameError` listing the valid ``kind`` names."""
    if name not in registry:
        raise UnknownNameError(kind, name, registry)
    return registry[name]


class UrdfNotFoundError(RncError, FileNotFoundError):
    """A URDF path does not exist or is not a file."""


class InvalidUrdfError(RncError, ValueError):
    """A file is not a URDF that rnc can control (not XML, not a robot, no actuated joint)."""


class UrdfValidationError(InvalidUrdfError):
    """A URDF has one or more problems; ``problems`` lists them all."""

    def __init__(self, path: Path, problems: Sequence[str]) -> None:
        self.path = path
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        noun = "problem" if len(self.problems) == 1 else "problems"
        super().__init__(f"{path}: {len(self.problems)} {noun} in the URDF:\n{lines}")


class UrdfTooLargeError(UrdfValidationError):
    """The file, its chain or its degrees of freedom exceed the gate's ``UrdfLimits``."""


class RobotDataNotFoundError(RncError, FileNotFoundError):
    """example-robot-data's files are not installed."""


class RunFileError(RncError, ValueError):
    """A saved run (``.npz``) does not exist or is not one rnc wrote."""


class ReplayError(RncError, RuntimeError):
    """An HTML replay cannot be made (meshcat missing, empty rollout, unknown robot)."""


class SingularJacobianError(RncError, ArithmeticError):
    """dU_NC/dW (dU_NC/dW)^T is singular and the pseudo-inverse has no damping."""
