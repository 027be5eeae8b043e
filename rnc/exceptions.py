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
    +-- PackageNotFoundError (FileNotFoundError)    a ``package://`` or ``$(find)`` package
    +-- XacroError (ValueError)                a xacro file that does not expand
    +-- RunFileError (ValueError)             a saved run (.npz) is missing or unreadable
    +-- NotRegularFileError (OSError)         a FIFO, device, socket or link where a file goes
    +-- ReplayError (RuntimeError)            an HTML replay cannot be made
    +-- SchedulerUnreachableError (ConnectionError)  no Dask scheduler answers in time
    +-- SingularJacobianError (ArithmeticError)  the law's J J^T lost rank (no damping)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


class RncError(Exception):
    """Base class of every error raised on purpose by rnc.

    Attributes:
        details: lines that say more than the message, which stays short (every place a
            search looked); ``rnc --debug`` prints them below it.
    """

    details: Sequence[str] = ()


class ConfigError(RncError, ValueError):
    """A parameter is out of its valid range or of the wrong shape."""


class UnknownNameError(RncError, LookupError):
    """A name (joint, link, robot, scenario, controller) is not one of the valid choices."""

    def __init__(self, kind: str, name: str, choices: Iterable[str]) -> None:
        import difflib

        self.kind = kind
        self.name = name
        self.choices = sorted(choices)
        #: the valid names closest to ``name`` (difflib's), best first
        self.close = difflib.get_close_matches(
            str(name).casefold(), self.choices, n=3, cutoff=0.6)
        close = (f" (did you mean {' or '.join(repr(c) for c in self.close)}?)"
                 if self.close else "")
        super().__init__(f"unknown {kind} {name!r}{close}; valid {kind}s: "
                         f"{', '.join(self.choices) or '(none)'}")

    def __str__(self) -> str:
        # LookupError would otherwise show the repr of the message.
        return str(self.args[0])


def check_bounds(owner: object, *, positive: Iterable[str] = (),
                 non_negative: Iterable[str] = ()) -> None:
    """Check that fields of ``owner`` are finite and > 0 (``positive``) or >= 0.

    Raises:
        ConfigError: naming the first field that is not, and its value.
    """
    for names, strict, bound in ((positive, True, "> 0"), (non_negative, False, ">= 0")):
        for name in names:
            value = getattr(owner, name)
            if not (math.isfinite(value) and (value > 0.0 if strict else value >= 0.0)):
                raise ConfigError(f"{name} must be {bound}, got {value}")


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

    def __init__(self, path: Path, problems: Sequence[str], details: Sequence[str] = ()
                 ) -> None:
        self.path = path
        self.problems = list(problems)
        # One line; the rest where --debug (and the API) looks.
        self.details = [f"- {p}" for p in self.problems[1:]] + list(details)
        if len(self.problems) == 1:
            super().__init__(f"{path}: {self.problems[0]}")
            return
        super().__init__(f"{path}: {len(self.problems)} problems in the URDF (--debug lists "
                         f"them all, the error's .problems too), the first: "
                         f"{self.problems[0]}")


class UrdfTooLargeError(UrdfValidationError):
    """The file, its chain or its degrees of freedom exceed the gate's ``UrdfLimits``."""


class RobotDataNotFoundError(RncError, FileNotFoundError):
    """example-robot-data's files are not installed."""


class PackageNotFoundError(RncError, FileNotFoundError):
    """A ROS package named by ``package://NAME`` or ``$(find NAME)`` is in no searched place."""

    def __init__(self, name: str, looked: Sequence[str]) -> None:
        self.name = name
        self.looked = list(looked)
        self.details = [f"looked in {place}" for place in self.looked]
        count = len(self.looked)
        super().__init__(
            f"package {name!r} not found in {count} place{'s' if count != 1 else ''} "
            "(--debug lists them; the error's .looked too); pass --package-dir with the "
            "package's folder (or the folder holding it), or set ROS_PACKAGE_PATH")

    def __str__(self) -> str:
        return str(self.args[0])


class XacroError(RncError, ValueError):
    """A xacro file does not expand (bad syntax, a missing argument or include)."""


class RunFileError(RncError, ValueError):
    """A saved run (``.npz``) does not exist or is not one rnc wrote."""


class NotRegularFileError(RncError, OSError):
    """A path rnc reads (or creates) is not a regular file.

    A FIFO, a device, a socket or a folder where a file belongs (reading a FIFO blocks
    until someone writes to it), or a symbolic link where rnc follows none.
    """


class ReplayError(RncError, RuntimeError):
    """An HTML replay cannot be made (meshcat missing, empty rollout, unknown robot)."""


class SchedulerUnreachableError(RncError, ConnectionError):
    """No Dask scheduler answered at ``address`` within ``timeout`` seconds."""

    def __init__(self, address: str, timeout: float) -> None:
        self.address = address
        self.timeout = timeout
        super().__init__(
            f"no Dask scheduler answered at {address} within {timeout:g} s; check the address "
            "and that the scheduler is running, or wait longer with --scheduler-timeout")


class StictionError(ConfigError):
    """A joint's Coulomb friction is more than the controller builds up within the run."""


class SingularJacobianError(RncError, ArithmeticError):
    """dU_NC/dW (dU_NC/dW)^T is singular and the pseudo-inverse has no damping."""
