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

__all__ = ["CRC8_RESIDUE", "SYNC_COUNTER_MAX", "counter_delta", "crc8", "crc8_continue", "crc8_id_seed", "sync_counter"]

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


def crc8_id_seed(arbitration_id: int) -> int:
    """The CRC over the identifier's two bytes alone, to continue with :func:`crc8_continue`.

    ``crc8_continue(payload, crc8_id_seed(i)) == crc8(i, payload)``: the hot path computes the
    seed once per message and saves building ``id bytes + payload`` for every frame.
    """
    return _sae_j1850(bytes((arbitration_id & 0xFF, (arbitration_id >> 8) & 0xFF)))


#: ``crc8_continue(data, seed)``: the CRC-8/SAE-J1850 of the bytes before *data* (whose CRC is
#: *seed*) followed by *data* (any bytes-like object). See :func:`crc8_id_seed`.
crc8_continue = _sae_j1850

#: The CRC of any intact protected frame *including* its CRC byte: ``crc8_continue(data,
#: crc8_id_seed(i)) == CRC8_RESIDUE`` exactly when ``data[-1] == crc8(i, data[:-1])`` (appending
#: one byte to the register is a bijection, so only the right CRC byte gives the residue; 0x3B,
#: the catalogue's residue 0xC4 after the final XOR). Lets a receiver check without slicing.
CRC8_RESIDUE: int = _sae_j1850(bytes((_sae_j1850(b""),)), _sae_j1850(b""))  # frame = b"" + its CRC


def sync_counter(tick: int) -> int:
    """The CiA 301 SYNC counter carried by tick *tick* (0-based): 1..240, wrapping."""
    return tick % SYNC_COUNTER_MAX + 1


def counter_delta(previous: int, current: int) -> int:
    """SYNC periods from counter *previous* to *current* (0 = same counter, 1 = the next one).

    Both counters are 1..240. The result is in 0..239.
    """
    return (current - previous) % SYNC_COUNTER_MAX
