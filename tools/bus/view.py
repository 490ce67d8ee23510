"""The rig as the bus shows it: ``metrics.json`` ``rig`` for a rig canrig did not start (``--rig none``).

With ``--rig none`` whatever answers on the bus is the rig: a standalone ``canrig rig``, a real
drive. canrig cannot read its counters, but every frame it sends and every frame it is sent pass
the controller's interface, in bus order. :class:`BusView` sits between the loop and the trace
recorder (it is the loop's frame sink and passes every frame on) and counts, per message, what
the drives sent and what they were sent, the torque commands that reached the bus after the next
SYNC (a drive drops those: ``late_commands``), the status frames with the internal-limit bit
(``saturations``) and every EMCY (``faults``: node, code, the reason canrig's rig gives that code,
the EMCY's detail word and the rig time of the last SYNC before it).

What it cannot see: frames a drive received and rejected, its physics, frames lost on the wire
(a frame the controller's interface never received was, for the bus view, never sent), and
commands reordered after they left the controller's interface.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import can

from canrig.dbc.canopen import EmcyCode, StatusBits
from canrig.dbc.codec import get_codec
from canrig.dbc.errors import FrameError
from canrig.firmware_py.result import FrameSink
from canrig.runtime.faults import FaultReason

__all__ = ["BusView"]

#: The reason canrig's rig gives an EMCY error code (rig_sim.node.FAULT_CODES, inverted).
_REASONS = {
    int(EmcyCode.rpdo_timeout): FaultReason.COMMAND_TIMEOUT,
    int(EmcyCode.heartbeat_error): FaultReason.HEARTBEAT_LOST,
    int(EmcyCode.sync_timeout): FaultReason.SYNC_LOSS,
}


class BusView:
    """A frame sink that counts what the drives did on the bus, then passes the frame to *inner*.

    :param inner: the sink the loop would otherwise use (the trace recorder).
    :param period_s: the control period (rig time of tick k is k * period).
    """

    def __init__(self, inner: FrameSink, period_s: float) -> None:
        self.inner = inner
        self.period_s = period_s
        codec = get_codec()
        self._codec = codec
        self._sync_id = codec["SYNC"].frame_id
        self._names = {fid: mc.name for fid, mc in codec.by_id.items()}
        #: Frames the drives sent (as the controller's interface received them), per message.
        self.frames_sent: Counter[str] = Counter()
        #: Frames the drives were sent (the controller's), per message.
        self.frames_received: Counter[str] = Counter()
        #: Frames received with ids that are not in the DBC.
        self.frames_ignored = 0
        self.late_commands = 0
        self.saturations: Counter[str] = Counter()
        self.faults: list[dict[str, Any]] = []
        self._syncs = 0
        self._counter: int | None = None

    def on_frame(self, msg: can.Message, tx: bool) -> None:
        """Count *msg* (sent by the controller if *tx*) and hand it to the inner sink."""
        fid = msg.arbitration_id
        name = None if msg.is_error_frame or msg.is_extended_id else self._names.get(fid)
        if tx:
            if name is not None:
                self.frames_received[name] += 1
                if fid == self._sync_id:
                    self._syncs += 1
                    self._counter = msg.data[0] if msg.data else None
                elif name.startswith("TORQUE_COMMAND_"):
                    self._command(name, msg)
        elif name is None:
            self.frames_ignored += 1
        else:
            self.frames_sent[name] += 1
            if name.startswith("EMCY_"):
                self._emcy(name, msg)
            elif name.startswith("STATUS_"):
                self._status(name, msg)
        self.inner.on_frame(msg, tx)

    def service(self, budget_s: float) -> None:
        self.inner.service(budget_s)

    def _values(self, name: str, msg: can.Message) -> dict[str, Any] | None:
        mc = self._codec[name]
        try:
            return dict(zip(mc.signals, mc.decode(bytes(msg.data))))
        except (FrameError, ValueError):
            return None  # the controller rejects and counts it; the view does not guess

    def _command(self, name: str, msg: can.Message) -> None:
        values = self._values(name, msg)
        if values is not None and self._counter is not None and values.get("sync_counter") != self._counter:
            self.late_commands += 1

    def _status(self, name: str, msg: can.Message) -> None:
        values = self._values(name, msg)
        if values is not None and int(values["statusword"]) & StatusBits.INTERNAL_LIMIT_ACTIVE:
            self.saturations[name.rsplit("_", 1)[1]] += 1

    def _emcy(self, name: str, msg: can.Message) -> None:
        values = self._values(name, msg)
        if values is None:
            return
        code = int(values["error_code"])
        if code == 0:  # error reset, not a fault
            return
        reason = _REASONS.get(code)
        self.faults.append(
            {
                "time_s": max(0, self._syncs - 1) * self.period_s,
                "node": int(name.rsplit("_", 1)[1]),
                "code": f"0x{code:04X}",
                "reason": str(reason) if reason is not None else "emcy",
                "detail": int(values["detail"]),
            }
        )

    def metrics(self) -> dict[str, Any]:
        """``metrics.json`` ``rig`` for a rig seen only on the bus (``source``: ``bus``)."""
        return {
            "source": "bus",
            "syncs": self.frames_received.get("SYNC", 0),
            "frames_sent": dict(sorted(self.frames_sent.items())),
            "frames_received": dict(sorted(self.frames_received.items())),
            "frames_ignored": self.frames_ignored,
            "late_commands": self.late_commands,
            "saturations": dict(sorted(self.saturations.items())),
            "faults": list(self.faults),
        }
