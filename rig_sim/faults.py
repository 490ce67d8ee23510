"""The rig's drive faults: zero torque, EMCY, the statusword PDO, and the record of each (a mixin of
:class:`~canrig.rig_sim.node.RigNode`).

Faults (command timeout, controller heartbeat lost, SYNC loss, bus lost) put the drive in FAULT
with zero torque, send EMCY and the statusword PDO, enter the error history 0x1003 and the error
register 0x1001, and are recorded with ``periods_to_zero_torque``: SYNC periods from the last valid
command to zero torque. The wall-time watchdogs that call :meth:`DriveFaults.sync_lost` and
:meth:`DriveFaults.heartbeat_lost` are the I/O layer's (:mod:`canrig.rig_sim.service`).
"""

from __future__ import annotations

import math
from typing import Any

import can

from canrig.dbc.canopen import EmcyCode, NmtState
from canrig.runtime.faults import Fault, FaultReason, FaultSide

__all__ = ["FAULT_CODES", "DriveFaults"]

#: EMCY error code and error register (CiA 301 bit 0 generic, bit 4 communication) per fault reason.
FAULT_CODES = {
    FaultReason.COMMAND_TIMEOUT: (EmcyCode.rpdo_timeout, 0x11),
    FaultReason.HEARTBEAT_LOST: (EmcyCode.heartbeat_error, 0x11),
    FaultReason.SYNC_LOSS: (EmcyCode.sync_timeout, 0x11),
    FaultReason.BUS_LOST: (EmcyCode.sync_timeout, 0x11),
}


class DriveFaults:
    """Fault handling of the rig node (needs the attributes of ``RigNode``)."""

    drives: dict[int, Any]
    watchdogs: dict[int, Any]
    faults: list[Fault]
    frames: Any
    error_register: dict[int, int]
    error_history: dict[int, list[int]]
    nmt_state: NmtState
    _emcy: list[can.Message]
    _reported_status: dict[int, int | None]
    pdo_errors: Any

    @property
    def t(self) -> float:  # pragma: no cover - RigNode defines it
        raise NotImplementedError

    @property
    def periods(self) -> int:  # pragma: no cover - RigNode defines it
        raise NotImplementedError

    @property
    def period_s(self) -> float:  # pragma: no cover - RigNode defines it
        raise NotImplementedError

    @property
    def last_counter(self) -> int:  # pragma: no cover - RigNode defines it
        raise NotImplementedError

    def _status_frames(self, node: int) -> list[can.Message]:  # pragma: no cover - RigNode defines it
        raise NotImplementedError

    # -- faults -----------------------------------------------------------------------------
    def _fault(
        self, node: int, reason: FaultReason, periods_to_zero: float, detail: str = "", immediate: bool = False
    ) -> None:
        code, register = FAULT_CODES[reason]
        ramp_s = self.drives[node].fault(int(code), immediate)  # the fault reaction 0x605E
        if ramp_s:
            periods_to_zero += math.ceil(ramp_s / self.period_s - 1e-9)
        self.error_register[node] = register
        self.error_history[node].insert(0, int(code))
        del self.error_history[node][4:]
        self.faults.append(
            Fault(
                reason,
                FaultSide.DRIVE,
                node=node,
                detail=detail,
                time_s=self.t,
                code=int(code),
                periods_to_zero_torque=periods_to_zero,
            )
        )
        self._emcy.append(
            self.frames.emcy(node, int(code), register, self.last_counter, min(int(periods_to_zero), 0xFFFFFFFF))
        )

    def sync_lost(self, wall_since_sync_s: float) -> list[can.Message]:
        """The I/O layer saw no SYNC for *wall_since_sync_s* seconds: fault every enabled drive.

        :returns: EMCY and status PDOs to send (if operational).
        """
        for n, drive in self.drives.items():
            if drive.energized:  # no SYNC clocks a reaction ramp: the bridge goes off at once
                extra = wall_since_sync_s / self.period_s
                lost = self.periods - self.watchdogs[n].last_valid_period + extra
                self._fault(n, FaultReason.SYNC_LOSS, lost, immediate=True)
        return self._fault_frames()

    def heartbeat_lost(self, node: int, wall_since_heartbeat_s: float) -> list[can.Message]:
        """The I/O layer's heartbeat consumer (wall time, CiA 301) expired for *node*."""
        if self.drives[node].enabled:
            self._fault(
                node,
                FaultReason.HEARTBEAT_LOST,
                self.periods - self.watchdogs[node].last_valid_period,
                f"no controller heartbeat for {wall_since_heartbeat_s * 1000:.0f} ms",
            )
        return self._fault_frames()

    def bus_lost(self, detail: str) -> None:
        """The bus connection failed: every enabled drive faults (nothing can be sent)."""
        for n, drive in self.drives.items():
            if drive.energized:
                lost = self.periods - self.watchdogs[n].last_valid_period
                self._fault(n, FaultReason.BUS_LOST, lost, detail, immediate=True)
        self._emcy.clear()

    @property
    def any_enabled(self) -> bool:
        """Some drive's bridge is on (the SYNC-loss watchdog is armed)."""
        return any(d.energized for d in self.drives.values())

    def _fault_frames(self) -> list[can.Message]:
        out = list(self._emcy) if self.nmt_state is NmtState.operational else []
        self._emcy.clear()
        if self.nmt_state is NmtState.operational:
            for n in self.drives:
                if self.drives[n].statusword != self._reported_status[n]:
                    out += self._status_frames(n)
        return out

    def _pdo_dropped(self, node: int, reason: str) -> list[can.Message]:
        """A received PDO of *node* failed check *reason*: counted; EMCY once per burst."""
        if reason not in ("dlc", "crc", "counter"):
            return []
        code = self.pdo_errors.dropped(node, reason)
        if code is None or self.nmt_state is NmtState.stopped:
            return []
        self.error_history[node].insert(0, int(code))
        del self.error_history[node][4:]
        count = self.pdo_errors.counts[node][reason]
        return [self.frames.emcy(node, int(code), self.error_register[node] | 0x11, self.last_counter, count)]
