"""Tests written to kill the mutants of the reference and the codec the rest of the suite let live.

``make mutate`` (docs/testing.md) on ``firmware_py.plan.reference``, ``dbc.codec`` and
``dbc.message_codec`` (``dbc.compiled``: tests/test_compiled_codec_against_cantools.py). The codec
is built once per process and cached (``get_codec()``), and the other codec tests build theirs at
import time; mutmut forks its workers from a process that has already done both, so a mutant of a
constructor only shows in a test that builds the codec itself: every test here does. Expected
values are computed by hand in the comments (frame bytes from the DBC's signal layout, CRCs with the
slow bit-by-bit CRC-8 of tests/codec_support.py), or taken from cantools, the independent reference.
"""

from __future__ import annotations

import math

import pytest
from codec_support import bitwise_crc8, dbc_message

from canrig.dbc import load_database
from canrig.dbc.cantools_codec import CantoolsMessageCodec
from canrig.dbc.codec import Codec
from canrig.dbc.compiled import CompiledMessageCodec, compile_message
from canrig.dbc.errors import ContractError
from canrig.firmware_py.plan.reference import ArmReference, ArmReferenceParams


# -- firmware_py.plan.reference --------------------------------------------------------------------------
def test_reference_position_adds_the_sine():
    """qd_i(1 s) in degrees, from the paper's formula A s + B s sin(w t) + C, s = 1 - exp(-a t^3):
    joint 1: s = 1 - e^-3 = 0.950213, sin 6 = -0.279415: 57.012776 - 5.310085 + 5 = 56.702692 deg;
    joint 2: s = 1 - e^-2 = 0.864665, sin 1.5 = 0.997495: 64.849854 + 90.562366 + 10 = 165.412219 deg."""
    pos, _, _ = ArmReference(ArmReferenceParams())(1.0)
    assert pos[0] == pytest.approx(math.radians(56.70269150418706), rel=1e-12)
    assert pos[1] == pytest.approx(math.radians(165.41221936406788), rel=1e-12)


# -- dbc.codec: Codec built here, not the cached one ------------------------------------------------------
def test_codec_backends_pick_the_strategy_per_message():
    """ENCODERS_1 (i32 at 0, u16 at 32, u8 at 48, crc) is byte-aligned: ``struct`` under ``compiled``;
    JOINT_POSITION_1's 24-bit position is not: ``bits``. ``bits`` forces bits everywhere."""
    db = load_database()
    default = Codec(db)
    assert default.backend == "compiled"
    assert default["ENCODERS_1"].backend == "struct" and default["JOINT_POSITION_1"].backend == "bits"
    bits = Codec(db, "bits")
    assert bits.backend == "bits"
    assert {mc.backend for mc in bits.by_name.values()} == {"bits"}
    assert all(type(mc) is CompiledMessageCodec for mc in bits.by_name.values())
    ref = Codec(db, "cantools")
    assert ref.backend == "cantools"
    assert all(type(mc) is CantoolsMessageCodec for mc in ref.by_name.values())
    compiled = Codec(db, "compiled")
    assert all(type(mc) is CompiledMessageCodec for mc in compiled.by_name.values())
    assert {mc.backend for mc in compiled.by_name.values()} == {"struct", "bits"}


@pytest.mark.parametrize("backend", ["compiled", "bits", "cantools"])
def test_codec_indexes_every_message_by_name_and_id(backend):
    db = load_database()
    codec = Codec(db, backend)
    assert set(codec.by_name) == {m.name for m in db.messages}
    assert set(codec.by_id) == {m.frame_id for m in db.messages}
    for m in db.messages:
        mc = codec[m.name]
        assert codec.by_id[m.frame_id] is mc and (mc.name, mc.frame_id) == (m.name, m.frame_id)
    # CONTROLWORD_1 0x0F, counter 3: 0f 00 03 and the CRC over 01 03 0f 00 03
    assert codec.by_id[0x301].encode((15, 3)) == bytes([0x0F, 0x00, 0x03, bitwise_crc8(0x301, b"\x0f\x00\x03")])


def test_codec_refuses_an_unknown_backend():
    with pytest.raises(ValueError) as exc:
        Codec(load_database(), "fast")
    assert str(exc.value) == "codec backend 'fast': must be one of compiled, bits, cantools"


# -- dbc.message_codec: the shared constructor, the lookups, the errors ------------------------------------
@pytest.mark.parametrize("cls", [CantoolsMessageCodec, CompiledMessageCodec])
def test_message_codec_shape_of_a_protected_and_an_unprotected_message(cls):
    db = load_database()
    msg = db.get_message_by_name("TORQUE_COMMAND_1")
    mc = cls(msg)
    assert mc.message is msg and mc.name == "TORQUE_COMMAND_1" and mc.frame_id == 0x201 and mc.length == 4
    assert mc.protected and mc.signals == ("target_torque", "sync_counter")
    assert mc.ranges == ((-327.68, 327.67), (0, 240))  # the crc's [0|255] is not one of them
    # 0.015 Nm = raw 1.5 -> 2 (half to even), counter 1: 02 00 01, CRC over 01 02 02 00 01
    assert mc.encode((0.015, 1)) == bytes([0x02, 0x00, 0x01, bitwise_crc8(0x201, b"\x02\x00\x01")])
    nmt = cls(db.get_message_by_name("NMT"))
    assert not nmt.protected and nmt.signals == ("command", "node_id") and nmt.ranges == ((0, 255), (0, 127))
    assert nmt.encode((1, 5)) == b"\x01\x05"


@pytest.mark.parametrize("cls", [CantoolsMessageCodec, CompiledMessageCodec])
def test_message_codec_refuses_a_misplaced_crc(cls):
    # cantools sorts signals by start bit: a crc at bit 0 comes first
    first = dbc_message(' SG_ crc : 0|8@1+ (1,0) [0|255] "" A\n SG_ a : 8|8@1+ (1,0) [0|255] "" A')
    with pytest.raises(ValueError) as exc:
        cls(first)
    assert str(exc.value) == "M: the crc signal must be the last signal"
    # last signal, at the start of the last byte, but only 4 bits wide
    narrow = dbc_message(' SG_ a : 0|8@1+ (1,0) [0|255] "" A\n SG_ crc : 8|4@1+ (1,0) [0|15] "" A')
    with pytest.raises(ValueError) as exc:
        cls(narrow)
    assert str(exc.value) == "M: the crc signal must fill the last byte"
    # last signal, 8 bits, but in byte 1 of a 3-byte message
    early = dbc_message(' SG_ a : 0|8@1+ (1,0) [0|255] "" A\n SG_ crc : 8|8@1+ (1,0) [0|255] "" A', length=3)
    with pytest.raises(ValueError) as exc:
        cls(early)
    assert str(exc.value) == "M: the crc signal must fill the last byte"


def test_message_codec_lookups_and_their_errors():
    mc = compile_message(load_database().get_message_by_name("STATUS_1"))
    assert repr(mc) == "<CompiledMessageCodec STATUS_1 0x281 [8] struct>"
    assert repr(CantoolsMessageCodec(load_database().get_message_by_name("NMT"))) == (
        "<CantoolsMessageCodec NMT 0x000 [2] cantools>"
    )
    assert mc.index("error_code") == 2
    with pytest.raises(ContractError) as exc:
        mc.index("speed")
    assert str(exc.value) == (
        "STATUS_1 has no signal 'speed' (signals: statusword, actual_torque, error_code, sync_counter)"
    )
    mc.require_positions(statusword=0, sync_counter=3)
    with pytest.raises(ContractError) as exc:
        mc.require_positions(statusword=0, error_code=1)
    assert str(exc.value) == (
        "STATUS_1.error_code is signal 2 of the DBC message, the code reads it as signal 1 "
        "(signals: statusword, actual_torque, error_code, sync_counter)"
    )
    mc.require_signals("statusword", "actual_torque", "error_code", "sync_counter")
    with pytest.raises(ContractError) as exc:
        mc.require_signals("statusword", "actual_torque")
    assert str(exc.value) == (
        "STATUS_1: the DBC message has signals (statusword, actual_torque, error_code, sync_counter), "
        "the code builds (statusword, actual_torque)"
    )


@pytest.mark.parametrize("cls", [CantoolsMessageCodec, CompiledMessageCodec])
def test_message_codec_count_error_is_worded(cls):
    mc = cls(load_database().get_message_by_name("TORQUE_COMMAND_1"))
    with pytest.raises(ValueError) as exc:
        mc.encode((1.0,))
    assert str(exc.value) == "TORQUE_COMMAND_1: expected 2 values ('target_torque', 'sync_counter'), got 1"
