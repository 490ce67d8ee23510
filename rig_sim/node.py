"""The rig node: the drives' CANopen stack (NMT, SDO, PDOs, SYNC, watchdogs) over the physics world.

One SYNC: physics step -> latch command -> sample encoders -> PDOs out. The physics (plant state,
integration, encoders) is the :class:`~canrig.rig_sim.world.PlantWorld` the node owns; what the
drives' objects read is the :class:`~canrig.rig_sim.state.RigState` it keeps current.

Follows the timing contract (:ref:`timing-one-tick`) exactly. For SYNC k:

1. the physics advances over [t(k-1), t(k)] with the torque latched at SYNC k-1;
2. each drive latches the newest valid command received since SYNC k-1 (one that answers
   SYNC k-1's counter, where the RPDO maps canrig's SYNC counter 0x2F01); a command answering an
   older SYNC is *late*: it is counted and dropped, and the drive keeps its torque;
3. the encoders are sampled at t(k) and the PDOs for tick k go out, feedback PDOs last.

Each drive node serves its object dictionary (:mod:`canrig.rig_sim.od`) over SDO; the master
configures it in PRE-OPERATIONAL. The node takes its timing from there (:mod:`canrig.rig_sim.objects`):
t(k) = k times the cycle period 0x1006, never a flag of its own, and its PDOs carry what their
mapping records hold (:mod:`canrig.rig_sim.pdo`), read when the node enters OPERATIONAL.

Faults (command timeout, controller heartbeat lost, SYNC loss, bus lost) put the drive in FAULT
with zero torque, send EMCY and the statusword PDO, and are recorded in :attr:`RigNode.faults`
with ``periods_to_zero_torque``: SYNC periods from the last valid command to zero torque.

The node never reads a clock: time is the SYNC count times the period; the wall-time watchdogs
(SYNC loss; the heartbeat consumer unless the master runs in lockstep) are run by the I/O layer.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import Any

import can

from canrig.dbc.canopen import NmtState
from canrig.dbc.e2e import SYNC_COUNTER_MAX, counter_delta
from canrig.dbc.errors import FrameError
from canrig.rig_sim.config import RigSetup
from canrig.rig_sim.drive import Drive
from canrig.rig_sim.faults import FAULT_CODES, DriveFaults
from canrig.rig_sim.frames import NMT_COMMAND, NMT_NODE_ID, SYNC_COUNTER, RigFrames
from canrig.rig_sim.heartbeat import HeartbeatTimer
from canrig.rig_sim.nmt import NmtSlave
from canrig.rig_sim.objects import BusTiming, power_on, read_timing
from canrig.rig_sim.od import COUNTER_OBJECT, RIG_WIDE, DriveDictionary
from canrig.rig_sim.pdo import CONTROLWORD, TARGET_TORQUE, Layout, read_layouts
from canrig.rig_sim.pdoerrors import PdoErrors
from canrig.rig_sim.pdosource import TxPdo, live_objects, tx_pdo
from canrig.rig_sim.power import POWER_OBJECTS
from canrig.rig_sim.state import RigState
from canrig.rig_sim.watchdog import DriveWatchdog
from canrig.rig_sim.world import PlantWorld
from canrig.runtime.faults import Fault

__all__ = ["FAULT_CODES", "RigNode"]  # FAULT_CODES: from canrig.rig_sim.faults


#: Objects the rig's timing and limits derive from (re-read when written).
_TIMING = frozenset({0x1006, 0x1016, 0x1017, 0x2F10, 0x2F11, 0x6072, 0x6076, 0x605A, 0x605E, 0x6087}) | POWER_OBJECTS
#: PDO communication and mapping records: re-read when written in OPERATIONAL (CiA 301 re-mapping).
_PDO_RECORDS = range(0x1400, 0x1C00)


class RigNode(NmtSlave, DriveFaults):
    """All drive nodes of one rig, with the plant they drive.

    :param setup: plant, power-on cycle period, seed and rig settings.
    :param locked_period_us: if set, the drives refuse any other cycle period (``canrig rig --rate``).
    """

    def __init__(self, setup: RigSetup, locked_period_us: int | None = None) -> None:
        self.setup = setup
        #: The physics: plant state, integration to each SYNC time, the encoders.
        self.world = world = PlantWorld(setup)
        plant = world.plant
        self.frames = RigFrames(plant.node_ids)
        drives = {n: Drive(n, peak) for n, peak in zip(plant.node_ids, plant.peak_torque_nm)}
        #: What the drives' objects read (the PDO sources and live objects).
        self.state = state = RigState(
            drives, world.counts, {n: len(encs) for n, encs in zip(plant.node_ids, plant.encoders)}
        )
        # the state's containers, by their usual names (updated in place, never rebound)
        self.drives = drives
        self.counts = state.counts
        self.error_history = state.error_history
        self.error_register = state.error_register
        self.nm_per_permille = state.nm_per_permille
        # the command timeout is the torque RPDO's deadline, 0x140x:05 (off at power-on)
        self.watchdogs = {n: DriveWatchdog(0, setup.rig.heartbeat_timeout_syncs) for n in self.drives}
        #: Received PDOs dropped (length, canrig CRC, canrig counter): object 0x2F30, EMCY per burst.
        self.pdo_errors = PdoErrors(tuple(self.drives))
        #: The heartbeat producer's timers on the injected clock (:meth:`on_clock`).
        self.heartbeats = HeartbeatTimer(tuple(self.drives))
        self._wall_clock = False
        self._torque_rpdo: dict[int, int] = {}
        #: Every fault: ``time_s`` (rig time), ``node``, ``code``, ``reason``, ``periods_to_zero_torque``.
        self.faults: list[Fault] = []
        self.nmt_state = NmtState.pre_operational
        self.syncs = 0
        self._pending: dict[int, float] = {}
        self._emcy: list[can.Message] = []
        self._reported_status: dict[int, int | None] = {n: None for n in self.drives}
        self.rx: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        #: Frames on the bus not addressed to the rig (other nodes' traffic).
        self.ignored = 0
        self.late_commands = 0
        self.missing_commands = 0
        self.duplicate_syncs = 0
        self._guard_toggle: dict[int, int] = {n: 0 for n in self.drives}
        self._sdo_out: list[can.Message] = []
        self.od = state.od
        for n in self.drives:
            self.od[n] = DriveDictionary(n, self._is_operational, self._written_by(n), locked_period_us)
        for n, od in self.od.items():
            od.live.update(live_objects(state, n))
            od.live.update({(0x2F30, s): (lambda n=n, s=s: self.pdo_errors.value(n, s)) for s in range(4)})
            power_on(od, setup, peak_torque_nm=self._plant_peak_nm(n))
        self._configure()

    # -- the world, by the names the node has always had ---------------------------------------
    @property
    def plant(self) -> Any:
        """The plant the drives act on (the world's)."""
        return self.world.plant

    @property
    def x(self) -> list[float]:
        """The plant's state (the world's)."""
        return self.world.x

    @x.setter
    def x(self, value: list[float]) -> None:
        self.world.x = value

    @property
    def periods(self) -> int:
        """Periods elapsed since the first SYNC."""
        return self.world.periods

    @property
    def physics_steps(self) -> int:
        """RK4 sub-steps taken so far."""
        return self.world.physics_steps

    @property
    def substeps(self) -> int:
        """RK4 sub-steps per SYNC period."""
        return self.world.substeps

    @property
    def period_s(self) -> float:
        """The cycle period the bus configured (s)."""
        return self.world.period_s

    @property
    def last_counter(self) -> int:
        """Counter of the last SYNC received (the state's)."""
        return self.state.last_counter

    # -- configuration from the object dictionaries ----------------------------------------
    def _is_operational(self) -> bool:
        return self.nmt_state is NmtState.operational

    def _configure(self) -> None:
        """Take timing, limits and PDO layouts from the dictionaries (power-on, NMT start)."""
        self._configure_timing()
        self._configure_pdos()

    def _configure_timing(self) -> None:
        self.timing: BusTiming = read_timing(self.od, self.setup.rig.sync_timeout_periods)
        self.world.set_period(self.timing.period_s)
        #: Heartbeats produced with the SYNC (simulated time); empty when the wall clock drives them.
        self._sync_beats = {} if self.wall_heartbeat else self.timing.heartbeat_syncs
        for n, wd in self.watchdogs.items():
            wd.heartbeat_timeout = self.timing.consumer_syncs(n) if self.timing.lockstep else 0
        self._set_deadlines()
        self.nm_per_permille.update({n: int(od.get(0x6076)) / 1e6 for n, od in self.od.items()})
        for n, drive in self.drives.items():
            peak = self.plant.peak_torque_nm[self.plant.node_ids.index(n)]
            drive.peak_torque_nm = min(peak, int(self.od[n].get(0x6072)) * self.nm_per_permille[n])
            drive.configure(self.od[n].get)  # stop setup and power stage (rig_sim/drive.py, power.py)

    def _plant_peak_nm(self, node: int) -> float:
        """The plant's torque clamp of drive *node* (Nm)."""
        return float(self.plant.peak_torque_nm[self.plant.node_ids.index(node)])

    def _configure_pdos(self) -> None:
        self._status_tx: list[TxPdo] = []
        self._feedback_tx: list[TxPdo] = []
        rpdos = []
        self._torque_rpdo.clear()
        for n, od in self.od.items():
            for layout in read_layouts(od):
                if layout.kind == "rpdo":
                    rpdos.append((layout.codec, n, self._rpdo_entry(layout)))
                    if TARGET_TORQUE in layout.keys:
                        self._torque_rpdo.setdefault(n, layout.number)
                elif layout.carries_statusword:
                    self._status_tx.append(tx_pdo(self.state, layout))
                else:
                    self._feedback_tx.append(tx_pdo(self.state, layout))
        self.frames.set_rpdos(rpdos)
        self._set_deadlines()

    def _set_deadlines(self) -> None:
        """The command timeout: the event timer (deadline, ms) of the RPDO that carries the torque."""
        period_us = self.timing.period_us
        for n, wd in self.watchdogs.items():
            k = self._torque_rpdo.get(n)
            ms = int(self.od[n].get(0x1400 + k - 1, 5)) if k else 0
            wd.command_timeout = max(1, round(ms * 1000 / period_us)) if ms else 0

    def _rpdo_entry(self, layout: Layout) -> tuple[int | None, int | None, int | None]:
        return layout.position(TARGET_TORQUE), layout.position(CONTROLWORD), layout.position(COUNTER_OBJECT)

    def _written_by(self, node: int) -> Callable[[int, int, int], None]:
        def on_write(index: int, subindex: int, value: int) -> None:
            if index in RIG_WIDE:
                for other, od in self.od.items():
                    if other != node:
                        od.set(index, subindex, value)
            if index == 0x6040:
                self._sdo_out.extend(self._on_controlword(node, value))
            elif index == 0x6071:  # CiA 402: the target torque, by SDO as by PDO, acts at the next SYNC
                self._pending[node] = value * self.nm_per_permille[node]
            elif index == 0x1003 and subindex == 0:
                self.error_history[node].clear()
            if index in _TIMING:
                self._configure_timing()
            if index == 0x1017:
                self.heartbeats.restart(node)
            if index in _PDO_RECORDS and self.nmt_state is NmtState.operational:
                self._configure_pdos()  # re-mapped in OPERATIONAL: the PDOs as they stand now

        return on_write

    @property
    def sync_timeout_s(self) -> float:
        """Wall time without SYNC after which enabled drives fault (s), as the bus configured it."""
        return self.timing.sync_timeout_s

    @property
    def t(self) -> float:
        """Rig time (s): SYNC periods elapsed times the period."""
        return self.world.t

    # -- entry points -----------------------------------------------------------------------
    def handle(self, msg: can.Message) -> list[can.Message]:
        """Process one received frame; return the frames to send in reply (in order).

        Never raises for bad input: a frame that violates the contract is counted in
        :attr:`rejected` by reason and ignored.
        """
        try:
            rx = self.frames.parse(msg)
        except FrameError as exc:
            self.rejected[exc.reason] += 1
            node = self.frames.rpdo_nodes.get(msg.arbitration_id)
            return [] if node is None else self._pdo_dropped(node, exc.reason)
        if rx is None:
            if msg.is_remote_frame and msg.arbitration_id - 0x700 in self.drives:
                self.rx[f"NODE_GUARDING_{msg.arbitration_id - 0x700}"] += 1
                return [self._guard_reply(msg.arbitration_id - 0x700)]
            self.ignored += 1
            return []
        kind, node, values, name, entry = rx
        self.rx[name] += 1
        if kind == "sync":
            return self._on_sync(int(values[SYNC_COUNTER]))
        if kind == "rpdo":
            return self._on_rpdo(node, values, entry)
        if kind == "sdo":
            self._sdo_out = []
            try:
                out = self.od[node].sdo_request(values[0])
            except Exception:  # noqa: BLE001 - canopen's server fails on e.g. a segment before any initiate
                data = bytes(values[0])  # CiA 301: abort the transfer (general error), naming the request's object
                abort = bytes([0x80]) + data[1:4] + (0x08000000).to_bytes(4, "little")
                return [can.Message(arbitration_id=0x580 + node, data=abort, is_extended_id=False)]
            return out + self._sdo_out
        if kind == "nmt":
            return self._on_nmt(int(values[NMT_COMMAND]), int(values[NMT_NODE_ID]))
        for wd in self.watchdogs.values():  # the controller's heartbeat
            wd.heartbeat()
        return []

    # -- handlers ---------------------------------------------------------------------------
    def _on_sync(self, counter: int) -> list[can.Message]:
        state = self.state
        if counter == -1:  # a SYNC without counter (CiA 301, 0x1019 = 0): the next one
            counter = state.last_counter % SYNC_COUNTER_MAX + 1
        if not 1 <= counter <= SYNC_COUNTER_MAX:
            self.rejected["range"] += 1
            return []
        if self.syncs:
            # 0: forgotten by an NMT reset or start, as a new master's SYNC counter restarts at 1
            elapsed = counter_delta(state.last_counter, counter) if state.last_counter else 1
            if elapsed == 0:
                self.duplicate_syncs += 1
                return []
            drives = self.drives  # in plant.node_ids order (built so; a reset replaces values only)
            world = self.world
            world.step([d.torque_nm for d in drives.values()], elapsed)
            pending, watchdogs, periods = self._pending, self.watchdogs, world.periods
            dt = elapsed * self.period_s
            for n, drive in drives.items():
                torque = pending.pop(n, None)
                drive.latch(torque, dt)  # None: the last command holds (ramps and I²t advance anyway)
                if torque is None and drive.enabled:
                    self.missing_commands += 1
                wd = watchdogs[n]
                reason = wd.on_sync(drive.enabled, torque is not None, elapsed, periods)
                if reason:
                    self._fault(n, reason, periods - wd.last_valid_period)
        self.syncs += 1
        state.last_counter = counter
        if self.nmt_state is not NmtState.operational:
            self._emcy.clear()
            return []
        return self._tick_frames(counter)

    def _on_rpdo(
        self, node: int, values: tuple[Any, ...], entry: tuple[int | None, int | None, int | None]
    ) -> list[can.Message]:
        torque_at, cw_at, counter_at = entry
        out: list[can.Message] = []
        if cw_at is not None:
            out = self._on_controlword(node, int(values[cw_at]))
        self.pdo_errors.passed(node, "dlc", "crc")
        if torque_at is not None:
            if counter_at is not None and int(values[counter_at]) != self.state.last_counter:
                # answers an older SYNC: it arrived after the next SYNC went out
                self.late_commands += 1
                return out + self._pdo_dropped(node, "counter")
            self.pdo_errors.passed(node, "counter")
            self._pending[node] = values[torque_at] * self.nm_per_permille[node]
        return out

    def _tick_frames(self, counter: int) -> list[can.Message]:
        emcy = self._emcy
        out: list[can.Message] = []
        if emcy:
            out += emcy
            emcy.clear()
        k = self.syncs - 1
        reported = self._reported_status
        for pdo in self._status_tx:
            n = pdo.node
            word = self.drives[n].statusword
            if (pdo.every and k % pdo.every == 0) or word != reported[n]:
                out.append(pdo.frame(None, counter))
                reported[n] = word
        beats = self._sync_beats
        out.extend(self.frames.heartbeat(n, self.nmt_state) for n, every in beats.items() if every and k % every == 0)
        out.extend(self._feedback(counter, k))
        return out

    def _feedback(self, counter: int, k: int) -> list[can.Message]:
        counts = self.world.sample()
        return [pdo.frame(counts[pdo.node], counter) for pdo in self._feedback_tx if pdo.every and k % pdo.every == 0]

    def _on_controlword(self, node: int, controlword: int) -> list[can.Message]:
        drive = self.drives[node]
        before = drive.statusword
        drive.apply_controlword(controlword)
        if drive.enabled and before != drive.statusword:
            self.watchdogs[node].reset(self.periods)
        if drive.error_code == 0:
            self.error_register[node] = 0
        if drive.statusword != before and self.nmt_state is NmtState.operational:
            return self._status_frames(node)
        return []

    def _status_frames(self, node: int) -> list[can.Message]:
        self._reported_status[node] = self.drives[node].statusword
        return [pdo.frame(None, self.last_counter) for pdo in self._status_tx if pdo.node == node]

    # -- reporting --------------------------------------------------------------------------
    def metrics(self) -> dict[str, Any]:
        """Counters for ``rig-metrics.json``."""
        return {
            "plant": self.setup.plant,
            "syncs": self.syncs,
            "periods": self.periods,
            "physics_steps": self.physics_steps,
            "late_commands": self.late_commands,
            "missing_commands": self.missing_commands,
            "duplicate_syncs": self.duplicate_syncs,
            "frames_received": dict(sorted(self.rx.items())),
            "frames_rejected": dict(sorted(self.rejected.items())),
            "frames_ignored": self.ignored,
            "saturations": {str(n): d.saturations for n, d in self.drives.items()},
            "foldback_syncs": {str(n): d.foldback_syncs for n, d in self.drives.items()},
            "i2t_peak": {str(n): round(d.stage.i2t_peak, 4) for n, d in self.drives.items()},
            "pdo_errors": {str(n): dict(c) for n, c in self.pdo_errors.counts.items()},
            "faults": [f.to_json() for f in self.faults],
        }
