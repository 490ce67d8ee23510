"""End-to-end protection: CRC-8 and the CiA 301 SYNC counter.

Every encoder, status and command frame ends with a CRC-8/SAE-J1850 byte (polynomial 0x1D,
initial value 0xFF, final XOR 0xFF; check value 0x4B for ``b"123456789"``), the CRC AUTOSAR E2E
profile 1 uses. It is computed over the 11-bit identifier as two little-endian bytes followed by
every data byte before the CRC, so a frame that arrives under the wrong identifier fails the check
as well as one whose payload was corrupted. The CRC comes from :mod:`fastcrc`, a maintained
library (Rust core), rather than a hand-written table.

The SYNC counter follows CiA 301: tick ``k`` (0-based) carries ``k % 240 + 1``; 0 means "no SYNC
seen yet".
"""

from __future__ import annotations

from fastcrc import crc8 as _crc8

__all__ = ["SYNC_COUNTER_MAX", "crc8", "sync_counter", "counter_delta"]

#: Largest SYNC counter value (CiA 301 object 0x1019 may be 2..240; we use 240).
SYNC_COUNTER_MAX = 240

_sae_j1850 = _crc8.sae_j1850


def crc8(arbitration_id: int, payload: bytes) -> int:
    """CRC-8/SAE-J1850 over the identifier (2 bytes, little-endian) and *payload*.

    :param arbitration_id: 11-bit CAN identifier.
    :param payload: the data bytes before the CRC byte.
    :returns: the CRC, 0..255.
    """
    return _sae_j1850(bytes((arbitration_id & 0xFF, (arbitration_id >> 8) & 0xFF)) + bytes(payload))


def sync_counter(tick: int) -> int:
    """The CiA 301 SYNC counter carried by tick *tick* (0-based): 1..240, wrapping."""
    return tick % SYNC_COUNTER_MAX + 1


def counter_delta(previous: int, current: int) -> int:
    """SYNC periods from counter *previous* to *current* (0 = same counter, 1 = the next one).

    Both counters are 1..240. The result is in 0..239.
    """
    return (current - previous) % SYNC_COUNTER_MAX
