"""The fault record: one typed entry from where a fault is raised to ``metrics.json``,
``rig-metrics.json`` and replay.

A controller fault is detected at a tick (``tick``), a drive fault at a rig time (``time_s``) with the
EMCY error code it sent (``code``) and how many SYNC periods passed from the last valid command to
zero torque (``periods_to_zero_torque``). Both are :class:`Fault`; :meth:`Fault.to_json` writes
each with the keys its file has always had:

- controller (``metrics.json`` → ``faults``): ``reason``, ``tick``, ``node``, ``detail`` and, where it
  applies, ``detection_ticks``;
- drive (``rig-metrics.json`` → ``faults``, ``metrics.json`` → ``rig.faults``): ``time_s``, ``node``,
  ``code`` (``"0x8250"``), ``reason``, ``periods_to_zero_torque`` and, where it applies, ``detail``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

__all__ = ["Fault", "FaultReason", "FaultSide"]


class FaultSide(enum.Enum):
    """Which node detected the fault."""

    CONTROLLER = "controller"
    DRIVE = "drive"


class FaultReason(enum.StrEnum):
    """Why a run or a drive faulted (the ``reason`` key)."""

    # controller
    #: feedback missing or rejected for more than ``hold_ticks`` consecutive ticks
    FEEDBACK_LOST = "feedback_lost"
    #: an expected frame did not arrive within the watchdog time (boot-up, enable sequence, ...)
    WATCHDOG = "watchdog"
    #: a drive reported FAULT in its statusword, or refused to enable
    DRIVE_FAULT = "drive_fault"
    #: a drive sent an EMCY
    EMCY = "emcy"
    #: a statusword that decodes to no CiA 402 power state
    IMPLAUSIBLE_STATUS = "implausible_status"
    #: a drive stayed in FAULT after a fault reset
    ENABLE_REFUSED = "enable_refused"
    #: the transport failed (python-can raised)
    BUS_ERROR = "bus_error"
    #: a deadline was missed under the ``fault`` overrun policy
    OVERRUN = "overrun"
    #: real time: the controller's own loop did not run for longer than a running one allows (the host
    #: stalled it); reported before the fault that followed (a SYNC-loss EMCY, ``feedback_lost``)
    CONTROLLER_STALLED = "controller_stalled"
    #: a bug: an exception from a law, a planner, the application
    INTERNAL_ERROR = "internal_error"
    #: the drives' shut-down could not be confirmed (the bus was gone)
    SHUTDOWN_UNCONFIRMED = "shutdown_unconfirmed"
    #: a pre-flight check refused to enable the drives
    REFUSED = "refused"
    # drive (rig)
    #: no valid torque command within the RPDO deadline (the torque RPDO's event timer 0x140x:05; EMCY 0x8250)
    COMMAND_TIMEOUT = "command_timeout"
    #: the controller's heartbeat stopped (EMCY 0x8130)
    HEARTBEAT_LOST = "heartbeat_lost"
    #: no SYNC in wall time (EMCY 0x8100)
    SYNC_LOSS = "sync_loss"
    #: the rig's bus connection failed
    BUS_LOST = "bus_lost"


@dataclass(frozen=True)
class Fault:
    """One fault, as detected.

    :param reason: why.
    :param side: which node detected it.
    :param node: the drive node concerned (``None``: the run as a whole).
    :param detail: human-readable explanation.
    :param tick: controller: the tick it was detected at (``None`` outside the ticks).
    :param detection_ticks: controller: ticks from the first bad input to the fault.
    :param time_s: drive: rig time (s) at which it faulted.
    :param code: drive: the EMCY error code sent.
    :param periods_to_zero_torque: drive: SYNC periods from the last valid command to zero torque.
    :param cause: the type of the exception that ended the loop, where one did; not written to JSON,
        for code that must tell causes apart (replay tells its own stop from a real bus error).
    """

    reason: FaultReason
    side: FaultSide = FaultSide.CONTROLLER
    node: int | None = None
    detail: str = ""
    tick: int | None = None
    detection_ticks: int | None = None
    time_s: float | None = None
    code: int | None = None
    periods_to_zero_torque: float | None = None
    cause: type[BaseException] | None = None

    def to_json(self) -> dict[str, Any]:
        """The JSON object of this fault, with the keys of its side (see the module docstring)."""
        if self.side is FaultSide.DRIVE:
            out: dict[str, Any] = {
                "time_s": self.time_s,
                "node": self.node,
                "code": None if self.code is None else f"0x{self.code:04X}",
                "reason": str(self.reason),
                "periods_to_zero_torque": self.periods_to_zero_torque,
            }
            if self.detail:
                out["detail"] = self.detail
            return out
        out = {"reason": str(self.reason), "tick": self.tick, "node": self.node, "detail": self.detail}
        if self.detection_ticks is not None:
            out["detection_ticks"] = self.detection_ticks
        return out

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> Fault:
        """A fault read back from ``metrics.json`` or ``rig-metrics.json``.

        :raises ValueError: for an unknown ``reason``.
        """
        if "time_s" in doc or "periods_to_zero_torque" in doc:
            code = doc.get("code")
            return cls(
                FaultReason(doc["reason"]),
                FaultSide.DRIVE,
                node=doc.get("node"),
                detail=doc.get("detail", ""),
                time_s=doc.get("time_s"),
                code=int(code, 16) if isinstance(code, str) else code,
                periods_to_zero_torque=doc.get("periods_to_zero_torque"),
            )
        return cls(
            FaultReason(doc["reason"]),
            node=doc.get("node"),
            detail=doc.get("detail", ""),
            tick=doc.get("tick"),
            detection_ticks=doc.get("detection_ticks"),
        )

    def __str__(self) -> str:
        where = f" at tick {self.tick}" if self.side is FaultSide.CONTROLLER else f" at t = {self.time_s} s"
        node = f" (node {self.node})" if self.node is not None else ""
        return f"{self.reason}{where}{node}" + (f": {self.detail}" if self.detail else "")
