"""The bus contract: the DBC loads in cantools, every message round-trips, exact bytes, CRC."""

from __future__ import annotations

import subprocess
import sys

import can
import cantools
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from canrig.dbc import DBC_PATH, load_database
from canrig.dbc.e2e import counter_delta, crc8, sync_counter
from canrig.dbc.errors import FrameError
from canrig.firmware_py.encode import make_sync_frame, make_torque_frame

DB = load_database()
MESSAGES = [m.name for m in DB.messages]


def test_cantools_dump_reads_the_dbc():
    res = subprocess.run(
        [sys.executable, "-m", "cantools", "dump", str(DBC_PATH)], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stderr
    for name in ("SYNC", "ENCODERS_1", "TORQUE_COMMAND_2", "STATUS_1", "EMCY_2", "HEARTBEAT_1", "NMT"):
        assert name in res.stdout


def test_spec_layout_ids():
    ids = {m.name: m.frame_id for m in DB.messages}
    assert ids["NMT"] == 0x000 and ids["SYNC"] == 0x080
    for n in (1, 2):
        assert ids[f"EMCY_{n}"] == 0x080 + n
        assert ids[f"ENCODERS_{n}"] == 0x180 + n
        assert ids[f"STATUS_{n}"] == 0x280 + n
        assert ids[f"TORQUE_COMMAND_{n}"] == 0x200 + n
        assert ids[f"HEARTBEAT_{n}"] == 0x700 + n


def test_every_signal_has_a_comment_and_protected_frames_end_in_crc():
    for m in DB.messages:
        assert m.comment, m.name
        for s in m.signals:
            assert s.comment, f"{m.name}.{s.name}"
        if m.name.split("_")[0] in ("ENCODERS", "STATUS", "TORQUE", "CONTROLWORD", "JOINT"):
            assert m.signals[-1].name == "crc" and m.signals[-1].start == 8 * (m.length - 1), m.name


def _value_strategy(sig):
    lo, hi = sig.minimum, sig.maximum
    if sig.scale == 1 and sig.offset == 0:
        return st.integers(int(lo), int(hi))
    raw_lo = round((lo - sig.offset) / sig.scale)
    raw_hi = round((hi - sig.offset) / sig.scale)
    return st.integers(raw_lo, raw_hi).map(lambda r: r * sig.scale + sig.offset)


@pytest.mark.parametrize("name", MESSAGES)
def test_round_trip_every_message(name, codec):
    mc = codec[name]
    msg = DB.get_message_by_name(name)
    sigs = [msg.get_signal_by_name(s) for s in mc.signals]

    @settings(max_examples=40, deadline=None)
    @given(st.tuples(*[_value_strategy(s) for s in sigs]))
    def check(values):
        data = mc.encode(values)
        assert len(data) == msg.length
        back = mc.decode(data)
        for v, b, s in zip(values, back, sigs):
            assert b == pytest.approx(v, abs=s.scale / 2)
        # cantools reads the same frame the same way (and accepts the CRC byte as a plain signal)
        ref = msg.decode(data, decode_choices=False)
        for s, b in zip(mc.signals, back):
            assert ref[s] == pytest.approx(b)
        if mc.protected:
            assert ref["crc"] == crc8(msg.frame_id, data[:-1])

    check()


def test_exact_bytes_of_a_torque_command():
    # target_torque -1.23 Nm -> raw -123 = 0xFF85 little-endian; counter 5; CRC over 01 02 85 FF 05
    m = make_torque_frame(1, -1.23, 5)
    assert m.arbitration_id == 0x201 and not m.is_extended_id
    assert bytes(m.data[:3]) == bytes([0x85, 0xFF, 0x05])
    assert m.data[3] == crc8(0x201, bytes([0x85, 0xFF, 0x05]))
    assert bytes(m.data) == bytes.fromhex("85ff053c")


def test_exact_bytes_of_sync():
    m = make_sync_frame(1)
    assert (m.arbitration_id, bytes(m.data)) == (0x080, b"\x01")


def test_crc8_catalogue_check_value():
    """CRC-8/SAE-J1850 check value: 0x4B for b'123456789'."""
    from fastcrc import crc8 as lib

    assert lib.sae_j1850(b"123456789") == 0x4B


def test_crc_covers_the_identifier(codec):
    data = codec["TORQUE_COMMAND_1"].encode((1.0, 3))
    with pytest.raises(FrameError) as exc:
        codec["TORQUE_COMMAND_2"].decode(data)
    assert exc.value.reason == "crc"


@pytest.mark.parametrize("bit", range(32))
def test_any_single_bit_flip_is_rejected(codec, bit):
    mc = codec["TORQUE_COMMAND_1"]
    data = bytearray(mc.encode((4.56, 17)))
    data[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(FrameError):
        mc.decode(bytes(data))


def test_wrong_dlc_rejected(codec):
    with pytest.raises(FrameError) as exc:
        codec["ENCODERS_1"].decode(b"\x00" * 7)
    assert exc.value.reason == "dlc"


def test_out_of_range_value_is_a_clear_error(codec):
    with pytest.raises(ValueError, match=r"TORQUE_COMMAND_1.target_torque = 400.0 is outside"):
        codec["TORQUE_COMMAND_1"].encode((400.0, 1))


def test_sync_counter_cia301():
    assert [sync_counter(k) for k in (0, 1, 239, 240, 241)] == [1, 2, 240, 1, 2]
    assert counter_delta(240, 1) == 1 and counter_delta(5, 5) == 0 and counter_delta(5, 7) == 2


def test_value_tables_come_from_the_dbc():
    from canrig.dbc.canopen import NMT, Controlword

    assert int(NMT.start) == 1 and int(Controlword.enable_operation) == 0x0F


def test_python_can_message_from_builder_is_standard_frame():
    m = make_torque_frame(2, 0.0, 1)
    assert isinstance(m, can.Message) and m.dlc == 4 and m.arbitration_id == 0x202
    assert cantools.database.load_file(str(DBC_PATH)).decode_message(m.arbitration_id, m.data)["target_torque"] == 0
