"""The rig node: SYNC -> physics step -> latch command -> sample encoders -> frames out.

Follows the timing contract of SPEC section 2 exactly. For SYNC k:

1. the physics advances over [t(k-1), t(k)] with the torque latched at SYNC k-1;
2. each drive latches the newest valid command received since SYNC k-1 (one that answers
   SYNC k-1's counter); a command answering an older SYNC is *late*: it is counted and dropped,
   and the drive keeps its torque;
3. the encoders are sampled at t(k) and the frames for tick k go out, encoder frames last.

Faults (command timeout, controller heartbeat lost, SYNC loss, bus lost) put the drive in FAULT
with zero torque, send EMCY and STATUS, and are recorded in :attr:`RigNode.faults` with
``periods_to_zero_torque``: SYNC periods from the last valid command to zero torque.

The node never reads a clock: time is the SYNC count times the period; the SYNC-loss watchdog is
told the wall time by the I/O layer.
"""


from __future__ import annotations

import dataclasses
import random
from collections import Counter
from typing import Any

import can

from dbc.canopen import NMT, EmcyCode, NmtState
from dbc.e2e import counter_delta
from dbc.errors import FrameError
from rig_sim.config import RigSetup
from rig_sim.drive import Drive
from rig_sim.frames import RigFrames
from rig_sim.integrate import integrate
from rig_sim.plants import default_substeps, make_plant
from rig_sim.watchdog import DriveWatchdog

__all__ = ["RigNode", "FAULT_CODES"]

#: EMCY error code and error register (CiA 301 bit 0 generic, bit 4 communication) per fault reason.
FAULT_CODES = {
    "command_timeout": (EmcyCode.rpdo_timeout, 0x11),
    "heartbeat_lost": (EmcyCode.heartbeat_error, 0x11),
    "sync_loss": (EmcyCode.sync_timeout, 0x11),
    "bus_lost": (EmcyCode.sync_timeout, 0x11),
}


def _perturbed(params: Any, fields: tuple[str, ...], spread: float, rng: random.Random) -> Any:
    """*params* with each named field scaled by 1 + spread * U(-1, 1) (seeded)."""
    if spread == 0.0:
        return params
    changes = {f: getattr(params, f) * (1.0 + spread * rng.uniform(-1.0, 1.0)) for f in fields}
    return dataclasses.replace(params, **changes)


class RigNode:
    """All drive nodes of one rig, with the plant they drive.

    :param setup: plant, SYNC rate, seed and rig settings.
    """

    def __init__(self, setup: RigSetup) -> None:
        self.setup = setup
        self.period_s = setup.period_s
        self.rng = random.Random(setup.seed)
        params = _perturbed(setup.plant_params, getattr(setup.plant_params, "UNCERTAIN", ()),
                            setup.rig.param_spread, self.rng)
        self.plant = make_plant(setup.plant, params)
        self.frames = RigFrames(self.plant.node_ids)
        self.drives = {n: Drive(n, peak) for n, peak in zip(self.plant.node_ids, self.plant.peak_torque_nm)}
        self.watchdogs = {n: DriveWatchdog(setup.rig.command_timeout_syncs, setup.rig.heartbeat_timeout_syncs)
                          for n in self.drives}
        #: Every fault: ``time_s`` (rig time), ``node``, ``code``, ``reason``, ``periods_to_zero_torque``.
        self.faults: list[dict[str, Any]] = []
        self.substeps = setup.rig.substeps or default_substeps(setup.plant, self.period_s)
        #: A plant's own unrolled RK4 (identical arithmetic, faster), if it has one; ``None``: the
        #: generic :func:`~rig_sim.integrate.integrate` on ``plant.rhs``.
        self.advance = getattr(self.plant, "advance", None)
        self._noise = setup.rig.encoder_noise_counts
        self._status_every = setup.rig.status_every
        self._heartbeat_every = setup.rig.heartbeat_every
        self.nmt_state = NmtState.pre_operational
        self.x: list[float] = self.plant.initial_state()
        #: Periods elapsed since the first SYNC.
        self.periods = 0
        self.last_counter = 0
        self.syncs = 0
        self._pending: dict[int, float] = {}
        self._emcy: list[can.Message] = []
        self._reported_status: dict[int, int | None] = {n: None for n in self.drives}
        self.rx: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        #: Frames on the bus not addressed to the rig (other nodes' traffic).
        self.ignored = 0
        self.physics_steps = 0
        self.late_commands = 0
        self.missing_commands = 0
        self.duplicate_syncs = 0

    @property
    def t(self) -> float:
        """Rig time (s): SYNC periods elapsed times the period."""
        return self.periods * self.period_s

    # -- entry points -----------------------------------------------------------------------
    def boot(self) -> list[can.Message]:
        """Boot-up heartbeats (NMT state 0); the nodes then sit in pre-operational."""
        self.nmt_state = NmtState.pre_operational
        return [self.frames.heartbeat(n, NmtState.boot_up) for n in self.drives]

    def handle(self, msg: can.Message) -> list[can.Message]:
        """Process one received frame; return the frames to send in reply (in order).

        Never raises for bad input: a frame that violates the contract is counted in
        :attr:`rejected` by reason and ignored.
        """
        try:
            rx = self.frames.parse(msg)
        except FrameError as exc:
            self.rejected[exc.reason] += 1
            return []
        if rx is None:
            self.ignored += 1
            return []
        self.rx[rx.name] += 1
        kind = rx.kind
        if kind == "sync":
            return self._on_sync(int(rx.values[0]))
        if kind == "torque":
            self._on_torque(rx.node, float(rx.values[0]), int(rx.values[1]))
            return []
        if kind == "controlword":
            return self._on_controlword(rx.node, int(rx.values[0]))
        if kind == "nmt":
            return self._on_nmt(int(rx.values[0]), int(rx.values[1]))
        for wd in self.watchdogs.values():  # the controller's heartbeat
            wd.heartbeat()
        return []

    # -- handlers ---------------------------------------------------------------------------
    def _on_sync(self, counter: int) -> list[can.Message]:
        if not 1 <= counter <= 240:
            self.rejected["range"] += 1
            return []
        if self.syncs:
            elapsed = counter_delta(self.last_counter, counter)
            if elapsed == 0:
                self.duplicate_syncs += 1
                return []
            u = [self.drives[n].torque_nm for n in self.plant.node_ids]
            if self.advance is not None:
                self.x = self.advance(self.x, u, elapsed * self.period_s, elapsed * self.substeps)
            else:
                self.x = integrate(self.plant.rhs, self.t, self.x, u, elapsed * self.period_s,
                                   elapsed * self.substeps)
            self.physics_steps += elapsed * self.substeps
            self.periods += elapsed
            for n, drive in self.drives.items():
                torque = self._pending.pop(n, None)
                if torque is not None:
                    drive.latch(torque)
                elif drive.enabled:
                    self.missing_commands += 1
                reason = self.watchdogs[n].on_sync(drive.enabled, torque is not None, elapsed, self.periods)
                if reason:
                    self._fault(n, reason, self.periods - self.watchdogs[n].last_valid_period)
        self.syncs += 1
        self.last_counter = counter
        if self.nmt_state is not NmtState.operational:
            self._emcy.clear()
            return []
        return self._tick_frames(counter)

    # -- faults -----------------------------------------------------------------------------
    def _fault(self, node: int, reason: str, periods_to_zero: float) -> None:
        code, register = FAULT_CODES[reason]
        self.drives[node].fault(int(code))
        self.faults.append({"time_s": self.t, "node": node, "code": f"0x{int(code):04X}", "reason": reason,
                            "periods_to_zero_torque": periods_to_zero})
        self._emcy.append(self.frames.emcy(node, int(code), register, self.last_counter,
                                           min(int(periods_to_zero), 0xFFFFFFFF)))

    def sync_lost(self, wall_since_sync_s: float) -> list[can.Message]:
        """The I/O layer saw no SYNC for *wall_since_sync_s* seconds: fault every enabled drive.

        :returns: EMCY and STATUS frames to send (if operational).
        """
        for n, drive in self.drives.items():
            if drive.enabled:
                extra = wall_since_sync_s / self.period_s
                self._fault(n, "sync_loss", self.periods - self.watchdogs[n].last_valid_period + extra)
        return self._fault_frames()

    def bus_lost(self, detail: str) -> None:
        """The bus connection failed: every enabled drive faults (nothing can be sent)."""
        for n, drive in self.drives.items():
            if drive.enabled:
                self._fault(n, "bus_lost", self.periods - self.watchdogs[n].last_valid_period)
                self.faults[-1]["detail"] = detail
        self._emcy.clear()

    @property
    def any_enabled(self) -> bool:
        """Some drive is in operation enabled (the SYNC-loss watchdog is armed)."""
        return any(d.enabled for d in self.drives.values())

    def _fault_frames(self) -> list[can.Message]:
        out = list(self._emcy) if self.nmt_state is NmtState.operational else []
        self._emcy.clear()
        if self.nmt_state is NmtState.operational:
            out += [self._status_frame(n) for n in self.drives if self.drives[n].statusword != self._reported_status[n]]
        return out

    def _tick_frames(self, counter: int) -> list[can.Message]:
        out: list[can.Message] = list(self._emcy)
        self._emcy.clear()
        k = self.syncs - 1
        due_status = k % self._status_every == 0
        for n, drive in self.drives.items():
            if due_status or drive.statusword != self._reported_status[n]:
                out.append(self._status_frame(n))
        if k % self._heartbeat_every == 0:
            out.extend(self.frames.heartbeat(n, self.nmt_state) for n in self.drives)
        out.extend(self._feedback(counter))
        return out

    def _feedback(self, counter: int) -> list[can.Message]:
        angles = self.plant.sensor_angles(self.x)
        out = []
        noise, rng = self._noise, self.rng
        for n, node_angles, encs in zip(self.plant.node_ids, angles, self.plant.encoders):
            counts = [enc.counts(a, noise, rng) for enc, a in zip(encs, node_angles)]
            if self.plant.feedback_role == "encoders":
                out.append(self.frames.encoders(n, counts[0], counts[1], counter))
            else:
                out.append(self.frames.joint_position(n, counts[0], counter))
        return out

    def _on_torque(self, node: int, torque_nm: float, counter: int) -> None:
        if counter != self.last_counter:
            # answers an older SYNC: it arrived after the next SYNC went out
            self.late_commands += 1
            return
        self._pending[node] = torque_nm

    def _on_controlword(self, node: int, controlword: int) -> list[can.Message]:
        drive = self.drives[node]
        before = drive.statusword
        drive.apply_controlword(controlword)
        if drive.enabled and before != drive.statusword:
            self.watchdogs[node].reset(self.periods)
        if drive.statusword != before and self.nmt_state is NmtState.operational:
            return [self._status_frame(node)]
        return []

    def _status_frame(self, node: int) -> can.Message:
        drive = self.drives[node]
        word = drive.statusword
        self._reported_status[node] = word
        return self.frames.status(node, word, drive.torque_nm, drive.error_code, self.last_counter)

    def _on_nmt(self, command: int, node: int) -> list[can.Message]:
        if node != 0 and node not in self.drives:
            return []
        if command == NMT.start:
            was = self.nmt_state
            self.nmt_state = NmtState.operational
            if was is not NmtState.operational:
                # CiA 301: event-driven TPDOs go out once on entering operational
                return [self._status_frame(n) for n in self.drives]
        elif command == NMT.stop:
            self.nmt_state = NmtState.stopped
        elif command == NMT.enter_pre_operational:
            self.nmt_state = NmtState.pre_operational
        elif command in (NMT.reset_node, NMT.reset_communication):
            for n in self.drives:
                self.drives[n] = Drive(n, self.drives[n].peak_torque_nm)
            return self.boot()
        else:
            self.rejected["range"] += 1
        return []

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
            "faults": list(self.faults),
        }
