"""The exception tree of rnc: every error the package raises on purpose is an ``RncError``.

Each class also subclasses the built-in error it refines, so callers may catch either.
Messages name the bad value and, where there is a finite set, list the valid choices.
"""

from __future__ import annotations

from collections.abc import Iterable


class RncError(Exception):
    """Base class of every error raised on purpose by rnc."""


class ConfigError(RncError, ValueError):
    """A parameter is out of its valid range or of the wrong shape."""


class UrdfNotFoundError(RncError, FileNotFoundError):
    """A URDF path does not exist or is not a file."""


class InvalidUrdfError(RncError, ValueError):
    """A file is not a URDF that rnc can control (not XML, not a robot, no actuated joint)."""


class UnknownNameError(RncError, LookupError):
    """A name (joint, link, robot, scenario) is not one of the valid choices."""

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
