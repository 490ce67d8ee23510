"""Worst-case CAN bus load of a plant's frame schedule, bit stuffing included (pure).

A classical CAN data frame with an 11-bit identifier and *n* data bytes is 47 + 8n bits long: SOF,
identifier, RTR, IDE, r0, DLC, data, 15-bit CRC, CRC delimiter, ACK slot and delimiter, 7-bit
EOF, 3-bit intermission. The 34 + 8n bits from SOF to the end of the CRC are bit-stuffed, and
the worst case adds one stuff bit per 4 bits after the first: floor((34 + 8n - 1) / 4) (Davis,
Burns, Bril, Lukkien, "Controller Area Network (CAN) schedulability analysis: refuted, revisited
and revised", Real-Time Systems 35, 2007: the transmission time C_m with g = 34). So 65 bits
for DLC 1, 135 for DLC 8.

The schedule comes from the DBC (:mod:`canrig.dbc.schedule`: which messages a plant's bus carries, and
every how many SYNCs), optionally overridden by a configuration (the rig's ``status_every`` and
``heartbeat_every``, the controller's ``heartbeat_every``). Event frames (NMT, EMCY, controlword,
a status sent because the statusword changed) are left out: they occur at start-up, shut-down
and on faults, not in the cycle. The *load* is the mean over the hyperperiod (the least common
multiple of the periods); the *peak tick* is tick 0, when every cyclic frame is due at once.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from canrig.dbc.schedule import ScheduledMessage, cyclic_schedule

__all__ = ["BusLoad", "bus_load", "config_overrides", "frame_bits_worst_case"]

#: Classic CAN, 11-bit identifier: bits that are not data (SOF..intermission).
_OVERHEAD_BITS = 47
#: Bits exposed to stuffing besides the data (SOF, arbitration, control, CRC).
_STUFFED_OVERHEAD_BITS = 34


def frame_bits_worst_case(dlc: int) -> int:
    """Worst-case length (bits) of a standard data frame with *dlc* bytes: 47 + 8n + stuff bits.

    :raises ValueError: for a DLC outside 0..8.
    """
    if not 0 <= dlc <= 8:
        raise ValueError(f"dlc = {dlc}: classic CAN frames carry 0..8 bytes")
    stuffed = _STUFFED_OVERHEAD_BITS + 8 * dlc
    return _OVERHEAD_BITS + 8 * dlc + (stuffed - 1) // 4


@dataclass(frozen=True)
class BusLoad:
    """The worst-case load of one plant's cyclic schedule.

    :ivar frames: ``(message, every_syncs, bits)`` for every cyclic frame.
    :ivar bits_per_tick: mean worst-case bits per SYNC period over the hyperperiod.
    :ivar peak_tick_bits: worst-case bits of the busiest tick (tick 0: everything due).
    :ivar load_pct: ``bits_per_tick * rate_hz / bitrate`` in percent.
    :ivar peak_tick_pct: the busiest tick's bits as a share of one SYNC period, in percent.
    """

    plant: str
    rate_hz: float
    bitrate: int
    frames: tuple[tuple[str, int, int], ...]
    hyperperiod_ticks: int
    bits_per_tick: float
    peak_tick_bits: int
    load_pct: float
    peak_tick_pct: float

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON-able form."""
        return {
            "plant": self.plant,
            "rate_hz": self.rate_hz,
            "bitrate": self.bitrate,
            "frames": [{"message": n, "every_syncs": e, "bits": b} for n, e, b in self.frames],
            "hyperperiod_ticks": self.hyperperiod_ticks,
            "bits_per_tick": self.bits_per_tick,
            "peak_tick_bits": self.peak_tick_bits,
            "load_pct": self.load_pct,
            "peak_tick_pct": self.peak_tick_pct,
        }


def bus_load(
    plant: str, rate_hz: float = 1000.0, bitrate: int = 1_000_000, every: Mapping[str, int] | None = None
) -> BusLoad:
    """Worst-case load of *plant*'s cyclic schedule at *rate_hz* SYNCs per second on *bitrate*.

    :param every: per-message overrides of the DBC's ``CanrigEverySyncs`` (see
        :func:`config_overrides`); a message set to 0 drops out of the cycle.
    :raises ContractError: for a plant the DBC does not know.
    :raises ValueError: for a non-positive rate or bitrate, or an override of a message the
        plant's bus does not carry.
    """
    if not (rate_hz > 0 and bitrate > 0):
        raise ValueError(f"rate_hz = {rate_hz}, bitrate = {bitrate}: both must be > 0")
    schedule: list[ScheduledMessage] = list(cyclic_schedule(plant))
    overrides = dict(every or {})
    unknown = set(overrides) - {m.name for m in schedule}
    if unknown:
        raise ValueError(f"{plant}: no cyclic message {', '.join(sorted(unknown))} to override")
    frames = []
    for m in schedule:
        n = overrides.get(m.name, m.every_syncs)
        if n >= 1:
            frames.append((m.name, n, frame_bits_worst_case(m.length)))
    hyper = math.lcm(*(n for _, n, _ in frames)) if frames else 1
    bits = sum(b * (hyper // n) for _, n, b in frames) / hyper
    peak = sum(b for _, _, b in frames)
    period_bits = bitrate / rate_hz
    return BusLoad(
        plant=plant,
        rate_hz=float(rate_hz),
        bitrate=int(bitrate),
        frames=tuple(frames),
        hyperperiod_ticks=hyper,
        bits_per_tick=bits,
        peak_tick_bits=peak,
        load_pct=100.0 * bits / period_bits,
        peak_tick_pct=100.0 * peak / period_bits,
    )


def config_overrides(
    plant: str, status_every: int, heartbeat_every: int, controller_heartbeat_every: int
) -> dict[str, int]:
    """The schedule a configuration sets: rig ``status_every``/``heartbeat_every`` for every
    ``STATUS_n``/``HEARTBEAT_n`` of *plant*, the controller's for ``HEARTBEAT_CONTROLLER``."""
    out: dict[str, int] = {}
    for m in cyclic_schedule(plant):
        if m.name == "HEARTBEAT_CONTROLLER":
            out[m.name] = controller_heartbeat_every
        elif m.name.startswith("STATUS_"):
            out[m.name] = status_every
        elif m.name.startswith("HEARTBEAT_"):
            out[m.name] = heartbeat_every
    return out
