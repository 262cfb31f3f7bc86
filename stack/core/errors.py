"""prednav's one error hierarchy.

Expected failures inside the loop (no path, infeasible solve, stale map) are *results* with a
status enum, not exceptions. Exceptions are for bad input and bugs::

    PrednavError                 base of everything prednav raises on purpose
    ├── ConfigError (ValueError) a config field or mission/experiment key is wrong; names it
    ├── MapFormatError           a map YAML/image cannot be read or is inconsistent
    ├── InvalidPoseError         a start/goal pose is off the map or inside an obstacle
    ├── UnknownNameError (KeyError)  a registry lookup failed; the message lists valid names
    ├── ModelError               a model file is missing, corrupt or does not match its config
    ├── LogFormatError (ValueError)  a trial log cannot be read (no header, unknown schema_version)
    └── VehicleLinkError         the link to the car (VESC serial port, mapper socket) cannot be used
"""

from __future__ import annotations

from collections.abc import Iterable


class PrednavError(Exception):
    """Base class of every error prednav raises on purpose."""


class ConfigError(PrednavError, ValueError):
    """A configuration value or key is invalid; the message names the field."""


class MapFormatError(PrednavError):
    """A map file (ROS map_server YAML + image) cannot be read or is inconsistent."""


class InvalidPoseError(PrednavError, ValueError):
    """A pose lies outside the map or inside an obstacle."""


class UnknownNameError(PrednavError, KeyError):
    """A name is not in a registry; the message lists the valid names."""

    def __init__(self, kind: str, name: str, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        super().__init__(f"unknown {kind} {name!r}; valid: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would otherwise repr() the message
        return str(self.args[0])


class ModelError(PrednavError):
    """A predictor model file is missing, corrupt, or does not match its config."""


class LogFormatError(PrednavError, ValueError):
    """A trial log (JSON lines, docs/log_format.md) is malformed or of an unsupported schema_version."""


class VehicleLinkError(PrednavError):
    """The link to the real car (the VESC's serial port, the mapper's socket) cannot be opened or used."""
