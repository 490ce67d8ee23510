"""What the rig's drives hold in their object dictionaries, and what the rig reads back from them.

:func:`power_on` stores the values a drive boots with: the EDS defaults — among them the stock
PDO mapping of a CiA 402 drive, standard objects only (RPDO1 controlword, RPDO2 target torque on
SYNC, TPDO1 statusword on change, TPDO2 position and torque on SYNC; no RPDO deadline) — then the
rig's own ``[rig]`` settings (they are the drive's factory setup: cycle period from
``run.rate_hz``, producer heartbeat from ``heartbeat_every``, the heartbeat consumer from
``heartbeat_timeout_syncs``, the lockstep SYNC-loss time, and the power stage of ``[rig.power]``,
:mod:`canrig.rig_sim.power`). A master overwrites all of it in
PRE-OPERATIONAL; :class:`BusTiming` is what the rig then takes from the bus: the cycle period it
integrates (0x1006), its heartbeat (0x1017), its heartbeat consumer (0x1016), whether the master
runs in lockstep (0x2F10), the SYNC-loss time and the RPDO deadlines (0x1400-0x1403 sub 5).

:func:`store_pdos` stores a PDO plan as a master's bring-up would write it (without SDO): tests
that drive a node with canrig's frames and no master map canrig's profile with it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from canrig.rig_sim.config import RigSetup
from canrig.rig_sim.od import DriveDictionary
from canrig.rig_sim.power import power_on_values, store_power_on

__all__ = ["BusTiming", "power_on", "read_timing", "store_pdos", "store_profile"]

#: The controller's heartbeat node id (bits 16-23 of a 0x1016 entry).
CONTROLLER_NODE = 0x7F


def power_on(
    od: DriveDictionary, setup: RigSetup, communication_only: bool = False, peak_torque_nm: float = 0.0
) -> None:
    """Store the drive's boot values in *od* (after an NMT reset: the communication ones only);
    *peak_torque_nm*, the plant's clamp of this drive, sizes a plug-in plant's power stage."""
    period_ms = 1000.0 / setup.rate_hz
    rig = setup.rig
    od.reset(communication_only)
    od.set(0x1006, 0, round(1e6 / setup.rate_hz))
    od.set(0x1017, 0, round(rig.heartbeat_every * period_ms))
    od.set(0x1016, 1, (CONTROLLER_NODE << 16) | round(rig.heartbeat_timeout_syncs * period_ms))
    # the lockstep objects describe the master's communication: a reset communication clears them too
    od.set(0x2F10, 0, 0)
    od.set(0x2F11, 0, round(rig.lockstep_sync_timeout_s * 1000))
    if rig.command_timeout_syncs:  # [rig] command_timeout_syncs: a power-on deadline on the torque RPDO
        for k in range(4):
            mapped = (od.get(0x1600 + k, s) >> 16 for s in range(1, int(od.get(0x1600 + k, 0)) + 1))
            if 0x6071 in mapped:
                od.set(0x1400 + k, 5, max(1, round(rig.command_timeout_syncs * period_ms)))
    if not communication_only:  # the power stage: the drive's own setup, kept by a reset communication
        store_power_on(od, power_on_values(setup.plant, od.node_id - 1, setup.power, peak_torque_nm))


@dataclass(frozen=True)
class BusTiming:
    """The rig's timing, as the bus configured it.

    :ivar period_us: communication cycle period 0x1006 (µs): the physics integrates it per SYNC.
    :ivar heartbeat_syncs: per node, the producer heartbeat 0x1017 in SYNCs (0: none).
    :ivar heartbeat_ms: per node, the producer heartbeat 0x1017 (ms; 0: none).
    :ivar consumer_ms: per node, the controller's heartbeat consumer time of 0x1016 (ms; 0: off).
    :ivar lockstep: 0x2F10 = 1: the master paces SYNCs by computation, not by wall time.
    :ivar lockstep_sync_loss_s: 0x2F11: SYNC-loss time in lockstep (s, wall time).
    :ivar sync_timeout_periods: the rig's SYNC-loss time in real time, in cycle periods.
    """

    period_us: int
    heartbeat_syncs: dict[int, int]
    heartbeat_ms: dict[int, int]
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
    heartbeat_ms = {}
    consumer = {}
    for n, od in ods.items():
        ms = heartbeat_ms[n] = int(od.get(0x1017))
        heartbeat[n] = max(1, round(ms * 1000 / period_us)) if ms else 0
        entry = int(od.get(0x1016, 1))
        consumer[n] = entry & 0xFFFF if (entry >> 16) & 0xFF == CONTROLLER_NODE else 0
    return BusTiming(
        period_us=period_us,
        heartbeat_syncs=heartbeat,
        heartbeat_ms=heartbeat_ms,
        consumer_ms=consumer,
        lockstep=int(first.get(0x2F10)) == 1,
        lockstep_sync_loss_s=int(first.get(0x2F11)) / 1000.0,
        sync_timeout_periods=sync_timeout_periods,
    )


def store_pdos(od: DriveDictionary, pdos: Iterable[Any], status_every: int | None = None) -> None:
    """Store PDO plan *pdos* (:class:`canrig.dbc.profiles.PdoConfig` each) in *od*, as a bring-up writes
    it; *status_every*: the transmission type of the TPDO that carries the statusword instead."""
    for pdo in pdos:
        od.set(pdo.com_index, 1, pdo.cob_value)
        status = any((i, s) == (0x6041, 0) for i, s, _ in pdo.entries) and pdo.kind == "tpdo"
        od.set(pdo.com_index, 2, status_every if status and status_every else pdo.trans_type)
        for sub, value in enumerate(pdo.map_values, 1):
            od.set(pdo.map_index, sub, value)
        od.set(pdo.map_index, 0, len(pdo.map_values))


def store_profile(node: Any, profile: str = "canrig", deadline_periods: int = 3) -> None:
    """Map *profile*'s PDOs on every drive of *node* (a :class:`~canrig.rig_sim.node.RigNode`) as
    canrig's bring-up writes them, torque RPDO deadline included, without a master (for tools and
    tests that drive a node frame by frame); the status TPDO's transmission type is ``[rig]
    status_every``."""
    from canrig.dbc.canopen import FEEDBACK_LAYOUTS
    from canrig.dbc.profiles import pdo_plan

    layout = FEEDBACK_LAYOUTS[node.plant.feedback_role]  # the DBC's bus layout (a plug-in plant's too)
    for n, od in node.od.items():
        pdos = pdo_plan(profile, n, layout)
        store_pdos(od, pdos, node.setup.rig.status_every)
        period_ms = int(od.get(0x1006)) / 1000.0
        for pdo in pdos:
            if deadline_periods and pdo.kind == "rpdo" and any(e[:2] == (0x6071, 0) for e in pdo.entries):
                od.set(pdo.com_index, 5, max(1, round(deadline_periods * period_ms)))
    node._configure()
