"""What the rig's drives hold in their object dictionaries, and what the rig reads back from them.

:func:`power_on` stores the values a drive boots with: the EDS defaults, then the rig's own
``[rig]`` settings (they are the drive's factory setup: cycle period from ``run.rate_hz``, producer
heartbeat from ``heartbeat_every``, TPDO2's transmission type from ``status_every``, the heartbeat
consumer from ``heartbeat_timeout_syncs``, the lockstep SYNC-loss time), and the plant's choice
of feedback TPDO (TPDO1 with both encoders for the SEA, TPDO3 with the joint encoder for the arm),
and the power stage of ``[rig.power]`` (:mod:`canrig.rig_sim.power`).
A master overwrites all of it in PRE-OPERATIONAL; :class:`BusTiming` is what the rig then takes
from the bus: the cycle period it integrates (0x1006), its heartbeat (0x1017), its heartbeat
consumer (0x1016), whether the master runs in lockstep (0x2F10) and the SYNC-loss time.
"""

from __future__ import annotations

from dataclasses import dataclass

from canrig.rig_sim.config import RigSetup
from canrig.rig_sim.od import DriveDictionary
from canrig.rig_sim.power import power_on_values, store_power_on

__all__ = ["BusTiming", "power_on", "read_timing"]

_COB_INVALID = 0x80000000
#: The controller's heartbeat node id (bits 16-23 of a 0x1016 entry).
CONTROLLER_NODE = 0x7F


def power_on(
    od: DriveDictionary,
    setup: RigSetup,
    feedback_role: str,
    communication_only: bool = False,
    peak_torque_nm: float = 0.0,
) -> None:
    """Store the drive's boot values in *od* (after an NMT reset: the communication ones only);
    *peak_torque_nm*, the plant's clamp of this drive, sizes a plug-in plant's power stage."""
    period_ms = 1000.0 / setup.rate_hz
    rig = setup.rig
    od.reset(communication_only)
    od.set(0x1006, 0, round(1e6 / setup.rate_hz))
    od.set(0x1017, 0, round(rig.heartbeat_every * period_ms))
    od.set(0x1016, 1, (CONTROLLER_NODE << 16) | round(rig.heartbeat_timeout_syncs * period_ms))
    od.set(0x1801, 2, rig.status_every)
    unused = 0x1802 if feedback_role == "encoders" else 0x1800  # TPDO3 (joint) or TPDO1 (two encoders)
    od.set(unused, 1, od.get(unused, 1) | _COB_INVALID)
    # the lockstep objects describe the master's communication: a reset communication clears them too
    od.set(0x2F10, 0, 0)
    od.set(0x2F11, 0, round(rig.lockstep_sync_timeout_s * 1000))
    if not communication_only:  # the power stage: the drive's own setup, kept by a reset communication
        store_power_on(od, power_on_values(setup.plant, od.node_id - 1, setup.power, peak_torque_nm))


@dataclass(frozen=True)
class BusTiming:
    """The rig's timing, as the bus configured it.

    :ivar period_us: communication cycle period 0x1006 (µs): the physics integrates it per SYNC.
    :ivar heartbeat_syncs: per node, the producer heartbeat 0x1017 in SYNCs (0: none).
    :ivar consumer_ms: per node, the controller's heartbeat consumer time of 0x1016 (ms; 0: off).
    :ivar lockstep: 0x2F10 = 1: the master paces SYNCs by computation, not by wall time.
    :ivar lockstep_sync_loss_s: 0x2F11: SYNC-loss time in lockstep (s, wall time).
    :ivar sync_timeout_periods: the rig's SYNC-loss time in real time, in cycle periods.
    """

    period_us: int
    heartbeat_syncs: dict[int, int]
    consumer_ms: dict[int, int]
    lockstep: bool
    lockstep_sync_loss_s: float
    sync_timeout_periods: float

    @property
    def period_s(self) -> float:
        """Cycle period (s)."""
        return self.period_us * 1e-6

    @property
    def sync_timeout_s(self) -> float:
        """Wall time without SYNC after which enabled drives fault (s): ``sync_timeout_periods``
        cycle periods in real time (CiA 301), the lockstep SYNC-loss time in lockstep."""
        return self.lockstep_sync_loss_s if self.lockstep else self.sync_timeout_periods * self.period_s

    def consumer_syncs(self, node: int) -> int:
        """The heartbeat consumer time of *node* in SYNC periods (lockstep supervision; 0: off)."""
        ms = self.consumer_ms.get(node, 0)
        return max(1, round(ms * 1000 / self.period_us)) if ms else 0


def read_timing(ods: dict[int, DriveDictionary], sync_timeout_periods: float) -> BusTiming:
    """The :class:`BusTiming` the dictionaries *ods* hold now (rig-wide objects from the first node)."""
    first = ods[min(ods)]
    period_us = int(first.get(0x1006))
    heartbeat = {}
    consumer = {}
    for n, od in ods.items():
        ms = int(od.get(0x1017))
        heartbeat[n] = max(1, round(ms * 1000 / period_us)) if ms else 0
        entry = int(od.get(0x1016, 1))
        consumer[n] = entry & 0xFFFF if (entry >> 16) & 0xFF == CONTROLLER_NODE else 0
    return BusTiming(
        period_us=period_us,
        heartbeat_syncs=heartbeat,
        consumer_ms=consumer,
        lockstep=int(first.get(0x2F10)) == 1,
        lockstep_sync_loss_s=int(first.get(0x2F11)) / 1000.0,
        sync_timeout_periods=sync_timeout_periods,
    )
