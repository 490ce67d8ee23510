"""Which fault an exception that ended the loop's ticks becomes (the loop's safe stop follows).

Pure: the loop (:mod:`canrig.firmware_py.loop`) catches, this module names. A watchdog that ran out
is ``watchdog``; a drive that reported a fault ``drive_fault`` (unless the supervisor recorded the
fault already, with its EMCY); a transport error ``bus_error``; anything else, a bug in a law
included, ``internal_error`` with the exception's type and text.
"""

from __future__ import annotations

import can

from canrig.firmware_py.errors import DriveFault, WatchdogTimeout
from canrig.firmware_py.supervisor import Supervisor
from canrig.runtime.faults import FaultReason

__all__ = ["record_fault"]


def record_fault(sup: Supervisor, tick: int | None, exc: Exception) -> None:
    """Record in *sup* the fault *exc* stands for, at *tick* (``None``: before the first tick)."""
    if isinstance(exc, WatchdogTimeout):
        sup.fault(FaultReason.WATCHDOG, tick, detail=str(exc))
    elif isinstance(exc, DriveFault):
        if not sup.faulted:
            sup.fault(FaultReason.DRIVE_FAULT, tick, detail=str(exc))
    elif isinstance(exc, can.CanError | OSError):
        sup.fault(FaultReason.BUS_ERROR, tick, detail=f"{type(exc).__name__}: {exc}", cause=type(exc))
    else:
        sup.fault(FaultReason.INTERNAL_ERROR, tick, detail=f"{type(exc).__name__}: {exc}", cause=type(exc))
