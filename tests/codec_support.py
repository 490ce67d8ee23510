"""Shared by the codec tests: an independent CRC-8, one-message DBCs, and value identity."""

from __future__ import annotations

import math
import struct

import cantools


def bitwise_crc8(frame_id: int, data: bytes) -> int:
    """CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF) over the 2-byte LE id and the data,
    bit by bit: the slow textbook form, independent of the table-driven one in ``canrig.dbc.e2e``."""
    reg = 0xFF
    for byte in frame_id.to_bytes(2, "little") + data:
        reg ^= byte
        for _ in range(8):
            reg = ((reg << 1) ^ 0x1D) & 0xFF if reg & 0x80 else (reg << 1) & 0xFF
    return reg ^ 0xFF


def dbc_message(signals: str, length: int = 2, frame_id: int = 300) -> cantools.database.can.Message:
    """Message ``M`` of a one-message DBC with the given ``SG_`` lines (cantools, strict)."""
    text = f'VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: A\n\nBO_ {frame_id} M: {length} A\n{signals}\n'
    db = cantools.database.load_string(text, database_format="dbc", strict=True)
    return db.get_message_by_name("M")


def same_value(a, b) -> bool:
    """Equal and of the same type; floats with the same bits (sign of zero, NaN)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return struct.pack("<d", a) == struct.pack("<d", b) or (math.isnan(a) and math.isnan(b))
    return a == b
