"""Errors that the CLI turns into a one-line message and exit status 2.

Every problem with user input (a data file, a model file, a controller file, an
option) raises a subclass of :class:`CotsuavError`. Its message names the file
and the problem, so the CLI can print it as is, without a traceback.
"""

from __future__ import annotations


class CotsuavError(Exception):
    """Base class of every user-facing error; exit status 2 in the CLI."""


class DataError(CotsuavError):
    """A dataset file is missing, malformed or does not meet the schema."""


class ModelError(CotsuavError):
    """A model file is missing, malformed or inconsistent."""


class ConfigError(CotsuavError):
    """A controller, scene, pattern or option value is invalid."""


class VehicleError(CotsuavError):
    """A vehicle link failed or an autopilot refused (no heartbeat, a command denied, ...)."""


class NotSettled(VehicleError):
    """The vehicle did not come to rest at a run's start point in time; it is still flying
    under control (holding its position), so the run can be flown again."""


class SafetyStop(VehicleError):
    """A safety rule stopped the flight (telemetry lost, geofence breach); the vehicle holds,
    then lands."""


class LogError(DataError):
    """A flight log is unreadable or lacks the topics or fields an import needs."""
