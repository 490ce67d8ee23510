"""The controller's exception tree, rooted in built-ins (python-can style)."""

from __future__ import annotations

from dbc.configfile import ConfigError
from dbc.errors import FrameError

__all__ = ["FirmwareError", "FrameError", "ConfigError", "WatchdogTimeout", "DriveFault", "StartupRefused"]


class FirmwareError(Exception):
    """Base of the controller's run-time errors."""


class WatchdogTimeout(FirmwareError, TimeoutError):
    """An expected frame did not arrive in time (a watchdog on an input expired)."""


class DriveFault(FirmwareError):
    """A drive reported a fault (EMCY or statusword) or refused to enable."""


class StartupRefused(FirmwareError, ValueError):
    """A pre-flight check refused to enable the drives (e.g. an a-priori torque bound)."""
