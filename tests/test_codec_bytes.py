"""Exact bytes of a few frames (moteus style), every backend, and the torque signal exhaustively.

The CRC bytes below were computed by hand with the bit-by-bit CRC-8/SAE-J1850 of
:func:`bitwise_crc8` (poly 0x1D, init 0xFF, xorout 0xFF), independent of ``fastcrc``.
"""

from __future__ import annotations

import struct
from functools import cache

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from canrig.dbc import message
from canrig.dbc.codec import BACKENDS, get_codec
from canrig.dbc.e2e import CRC8_RESIDUE, crc8, crc8_continue, crc8_id_seed
from canrig.dbc.errors import FrameError


def bitwise_crc8(data: bytes) -> int:
    """CRC-8/SAE-J1850 the slow, obvious way."""
    reg = 0xFF
    for byte in data:
        reg ^= byte
        for _ in range(8):
            reg = ((reg << 1) ^ 0x1D) & 0xFF if reg & 0x80 else (reg << 1) & 0xFF
    return reg ^ 0xFF


FRAMES = [
    # message, values, payload
    ("ENCODERS_1", (-1, 0x1234, 7), "ffffffff34120752"),
    ("ENCODERS_1", (-2147483648, 65535, 240), "00000080fffff0b3"),
    # 0.005 Nm = raw 0.5 -> 0, 0.015 Nm = 1.5 -> 2, 0.025 Nm = 2.5 -> 2: round half to even
    ("TORQUE_COMMAND_1", (0.005, 1), "00000140"),
    ("TORQUE_COMMAND_1", (-0.005, 1), "00000140"),
    ("TORQUE_COMMAND_1", (0.015, 1), "02000143"),
    ("TORQUE_COMMAND_1", (0.025, 1), "02000143"),
    ("TORQUE_COMMAND_2", (-327.68, 240), "0080f055"),
    ("TORQUE_COMMAND_2", (327.67, 0), "ff7f0065"),
    # statusword 0x0237 (operation enabled), -1.5 Nm = raw -150 = 0xFF6A, error 0x8250, counter 9
    ("STATUS_1", (0x0237, -1.5, 0x8250, 9), "37026aff50820904"),
    # 24-bit position 0x01FFFF (the 17-bit maximum), counter 240 (the bits path)
    ("JOINT_POSITION_2", (131071, 240), "ffff01f0ff"),
    ("CONTROLWORD_1", (15, 3), "0f000361"),
    ("EMCY_1", (0x8250, 0x11, 42, 7), "5082112a07000000"),
    ("NMT", (1, 0), "0100"),
    ("HEARTBEAT_CONTROLLER", (5,), "05"),
    ("SYNC", (240,), "f0"),
]


def test_bitwise_crc_matches_the_catalogue():
    assert bitwise_crc8(b"123456789") == 0x4B


#: The unprotected messages' layouts as struct formats, read off the DBC by hand (little-endian):
#: NMT command u8, node id u8; HEARTBEAT_n state u8; SYNC counter u8; EMCY error code u16,
#: error register u8, SYNC counter u8, detail u32.
UNPROTECTED = {"NMT": "<BB", "HEARTBEAT_CONTROLLER": "<B", "SYNC": "<B", "EMCY_1": "<HBBI"}


@pytest.mark.parametrize("name,values,payload", FRAMES)
def test_crc_bytes_of_the_table_are_hand_computed(name, values, payload):
    """A protected frame's last byte is the hand-computed CRC; an unprotected one has no CRC
    byte at all: every byte is its values, packed as the hand-written layout says."""
    mc = get_codec()[name]
    data = bytes.fromhex(payload)
    if mc.protected:
        assert name not in UNPROTECTED
        assert data[-1] == bitwise_crc8(mc.frame_id.to_bytes(2, "little") + data[:-1])
    else:
        assert "crc" not in [s.name for s in message(name).signals]
        assert data == struct.pack(UNPROTECTED[name], *values)


def test_every_message_is_protected_but_the_unprotected_four():
    unprotected = {mc.name for mc in get_codec().by_name.values() if not mc.protected}
    assert unprotected == {"NMT", "SYNC", "HEARTBEAT_CONTROLLER", "HEARTBEAT_1", "HEARTBEAT_2", "EMCY_1", "EMCY_2"} | {
        f"SDO_{d}_{n}" for d in ("REQUEST", "RESPONSE") for n in (1, 2)
    }


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name,values,payload", FRAMES)
def test_exact_bytes(backend, name, values, payload):
    mc = get_codec(backend)[name]
    assert mc.encode(values).hex() == payload
    back = mc.decode(bytearray.fromhex(payload))
    assert mc.encode(back).hex() == payload  # decoded values sit on the raw grid
    assert [type(v) for v in back] == [float if s.endswith("_torque") else int for s in mc.signals]


@pytest.mark.parametrize("backend", BACKENDS)
def test_rejections_name_the_reason(backend):
    mc = get_codec(backend)["TORQUE_COMMAND_1"]
    with pytest.raises(FrameError) as exc:
        mc.decode(bytes.fromhex("02000142"))
    assert (exc.value.reason, exc.value.detail) == ("crc", "TORQUE_COMMAND_1: CRC mismatch")
    with pytest.raises(FrameError) as exc:
        mc.decode(bytes.fromhex("020001"))
    assert (exc.value.reason, exc.value.detail) == ("dlc", "TORQUE_COMMAND_1 needs 4 bytes, got 3")
    with pytest.raises(ValueError, match=r"^TORQUE_COMMAND_1.target_torque = 327.675 is outside \[-327.68, 327.67\]$"):
        mc.encode((327.675, 1))
    with pytest.raises(ValueError, match=r"^TORQUE_COMMAND_1.sync_counter = 241 is outside \[0, 240\]$"):
        mc.encode((0.0, 241))


@cache
def cantools_torque_table() -> tuple[list, list]:
    """cantools' decoding of every raw torque, and its encoding of every raw and half step."""
    msg = message("TORQUE_COMMAND_1")
    scale, top = msg.get_signal_by_name("target_torque").scale, msg.get_signal_by_name("target_torque").maximum
    decoded, encoded = [], []
    for raw in range(-32768, 32768):
        data = bytearray(raw.to_bytes(2, "little", signed=True) + b"\x07")
        data.append(crc8(msg.frame_id, data))
        decoded.append((data, msg.decode(bytes(data), decode_choices=False)["target_torque"]))
        for value in (raw * scale, (raw + 0.5) * scale):
            if value <= top:
                encoded.append((value, msg.encode({"target_torque": value, "sync_counter": 7, "crc": 0})[:3]))
    return decoded, encoded


@pytest.mark.parametrize("backend", ["compiled", "bits"])
def test_torque_signal_exhaustively(backend):
    """Every raw step and every half step of the 16-bit torque, against cantools' own encoding."""
    mc = get_codec(backend)["TORQUE_COMMAND_1"]
    decoded, encoded = cantools_torque_table()
    for data, want in decoded:
        got = mc.decode(data)[0]
        assert got == want and type(got) is type(want), data.hex()
    for value, want in encoded:
        assert mc.encode((value, 7))[:3] == want, value


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 0x7FF), st.binary(max_size=7))
def test_crc_seed_and_residue(frame_id, payload):
    crc = crc8(frame_id, payload)
    assert crc == bitwise_crc8(frame_id.to_bytes(2, "little") + payload)
    assert crc8_continue(payload, crc8_id_seed(frame_id)) == crc
    assert crc8_continue(payload + bytes([crc]), crc8_id_seed(frame_id)) == CRC8_RESIDUE
    for wrong in (crc ^ 1, crc ^ 0x80, (crc + 1) & 0xFF):
        assert crc8_continue(payload + bytes([wrong]), crc8_id_seed(frame_id)) != CRC8_RESIDUE
