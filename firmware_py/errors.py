"""The controller's exception tree, rooted in :class:`~canrig.runtime.errors.CanrigError` and the built-ins it
refines (python-can style)."""

from __future__ import annotations

from canrig.dbc.errors import FrameError
from canrig.runtime.configfile import ConfigError
from canrig.runtime.errors import CanrigError

__all__ = ["ConfigError", "DriveFault", "FirmwareError", "FrameError", "StartupRefused", "WatchdogTimeout"]


class FirmwareError(CanrigError):
    """Base of the controller's run-time errors."""


class WatchdogTimeout(FirmwareError, TimeoutError):
    """An expected frame did not arrive in time (a watchdog on an input expired)."""


class DriveFault(FirmwareError):
    """A drive reported a fault (EMCY or statusword) or refused to enable."""


class StartupRefused(FirmwareError, ValueError):
    """A pre-flight check refused to enable the drives (e.g. an a-priori torque bound)."""

    exit_code = 2
