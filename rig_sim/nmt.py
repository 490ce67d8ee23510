"""The drives' NMT slave (CiA 301): boot-up, the NMT commands, node guarding and the heartbeat
producer on the clock the I/O layer injects (a mixin of :class:`~canrig.rig_sim.node.RigNode`).

Boot-up message (heartbeat with state 0) at start and after every NMT reset; reset communication
restores the communication objects 0x1000-0x1FFF (and the lockstep objects), reset node everything.
The heartbeat (0x1017) runs on the drive's own timer (:mod:`canrig.rig_sim.heartbeat`): the wall
clock, passed in by :meth:`NmtSlave.on_clock`, when the rig serves a real-time bus, in every NMT
state from power-on; with the SYNC, in simulated time, when the master runs in lockstep (0x2F10 = 1)
or the rig is serviced in-process (the node's SYNC handling sends it), so traces stay identical.
Node guarding (a remote frame on 0x700 + n) is answered with the state and a toggle bit.
"""

from __future__ import annotations

from typing import Any

import can

from canrig.dbc.canopen import NMT, NmtState
from canrig.rig_sim.drive import Drive
from canrig.rig_sim.heartbeat import HeartbeatTimer
from canrig.rig_sim.objects import BusTiming, power_on
from canrig.rig_sim.od import DriveDictionary
from canrig.rig_sim.state import RigState

__all__ = ["NmtSlave"]


class NmtSlave:
    """NMT and heartbeat of the rig node (needs the attributes of ``RigNode``)."""

    drives: dict[int, Drive]
    od: dict[int, DriveDictionary]
    setup: Any
    frames: Any
    timing: BusTiming
    nmt_state: NmtState
    state: RigState
    heartbeats: HeartbeatTimer
    error_register: dict[int, int]
    rejected: Any
    _wall_clock: bool
    _guard_toggle: dict[int, int]

    def _configure(self) -> None:  # pragma: no cover - RigNode defines it
        raise NotImplementedError

    def _configure_timing(self) -> None:  # pragma: no cover - RigNode defines it
        raise NotImplementedError

    def _plant_peak_nm(self, node: int) -> float:  # pragma: no cover - RigNode defines it
        raise NotImplementedError

    def _status_frames(self, node: int) -> list[can.Message]:  # pragma: no cover - RigNode defines it
        raise NotImplementedError

    # -- the heartbeat clock ----------------------------------------------------------------
    @property
    def wall_heartbeat(self) -> bool:
        """The heartbeat runs on the clock :meth:`on_clock` injects (the I/O layer serves a real-time
        bus and the master did not say it runs in lockstep), not with the SYNC."""
        return self._wall_clock and not self.timing.lockstep

    def use_wall_clock(self, on: bool = True) -> None:
        """The I/O layer serves a real-time bus: heartbeats follow :meth:`on_clock` (unless 0x2F10 = 1)."""
        self._wall_clock = on
        self.heartbeats.restart()
        self._configure_timing()

    def on_clock(self, now_s: float) -> list[can.Message]:
        """The injected clock reads *now_s* (s): the heartbeats due (every NMT state; none in lockstep)."""
        if not self.wall_heartbeat:
            return []
        return [self.frames.heartbeat(n, self.nmt_state) for n in self.heartbeats.due(now_s, self.timing.heartbeat_ms)]

    # -- NMT ----------------------------------------------------------------------------------
    def boot(self) -> list[can.Message]:
        """Boot-up heartbeats (NMT state 0); the nodes then sit in pre-operational."""
        self.nmt_state = NmtState.pre_operational
        self.heartbeats.restart()
        return [self.frames.heartbeat(n, NmtState.boot_up) for n in self.drives]

    def _guard_reply(self, node: int) -> can.Message:
        """Node guarding (CiA 301): the NMT state with a toggle bit, on a remote frame 0x700+n."""
        toggle = self._guard_toggle[node]
        self._guard_toggle[node] ^= 0x80
        return can.Message(arbitration_id=0x700 + node, data=[toggle | int(self.nmt_state)], is_extended_id=False)

    def _on_nmt(self, command: int, node: int) -> list[can.Message]:
        if node != 0 and node not in self.drives:
            return []
        if command == NMT.start:
            was = self.nmt_state
            self._configure()  # the PDOs as the master mapped them
            self.nmt_state = NmtState.operational
            if was is not NmtState.operational:
                self.state.last_counter = 0  # CiA 301: the SYNC producer's counter restarts at 1
                # CiA 301: event-driven TPDOs go out once on entering operational
                return [f for n in self.drives for f in self._status_frames(n)]
        elif command == NMT.stop:
            self.nmt_state = NmtState.stopped
        elif command == NMT.enter_pre_operational:
            self.nmt_state = NmtState.pre_operational
        elif command in (NMT.reset_node, NMT.reset_communication):
            for n in self.drives:
                self.drives[n] = Drive(n, self.drives[n].peak_torque_nm)
                communication = command == NMT.reset_communication
                power_on(self.od[n], self.setup, communication, self._plant_peak_nm(n))
                self.error_register[n] = 0
            self.nmt_state = NmtState.pre_operational
            self.state.last_counter = 0  # the next SYNC is one period on, whatever its counter
            self._configure()
            return self.boot()
        else:
            self.rejected["range"] += 1
        return []
