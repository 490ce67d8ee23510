"""The virtual drive against CiA 301, frame by frame: its stock power-on state, heartbeat producer,
boot-up, dropped-PDO EMCYs and what a master may change in OPERATIONAL.

Each expectation is the standard's (CiA 301: heartbeat producer 0x1017 on the node's own timer;
EMCY 0x8210 "PDO not processed due to length error"; the error history 0x1003; a PDO's valid bit
and re-mapping in any NMT state, only a valid PDO's identifier and mapping frozen; RPDO deadline
monitoring from the event timer, sub 5) or canrig's profile's (CRC and SYNC counter EMCYs in the
manufacturer range, counted in 0x2F30), not the code's.
"""

from __future__ import annotations

import can
from helpers import canrig_node

from canrig.dbc.canopen import NMT, Controlword
from canrig.dbc.codec import get_codec
from canrig.dbc.e2e import sync_counter
from canrig.firmware_py.encode import CommandFrames
from canrig.rig_sim.config import RigParams, RigSetup
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.plants.sea import SeaParams

TX = CommandFrames((1,))


def _setup() -> RigSetup:
    return RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(), plant_params=SeaParams())


def _sdo(node: RigNode, data) -> list[can.Message]:
    return node.handle(can.Message(arbitration_id=0x601, data=bytes(data), is_extended_id=False))


def _write(node: RigNode, index: int, sub: int, value: int, size: int) -> bytes:
    """Expedited download; returns the first reply's data (0x60...: accepted, 0x80...: aborted)."""
    out = _sdo(node, [0x23 | (4 - size) << 2, index & 0xFF, index >> 8, sub, *value.to_bytes(4, "little")])
    return bytes(out[0].data)


def _read(node: RigNode, index: int, sub: int = 0) -> int:
    (reply,) = _sdo(node, [0x40, index & 0xFF, index >> 8, sub, 0, 0, 0, 0])
    cmd = reply.data[0]
    assert cmd & 0xF3 == 0x43, bytes(reply.data).hex()
    return int.from_bytes(bytes(reply.data[4 : 8 - (cmd >> 2 & 3)]), "little")


def _accepted(reply: bytes) -> bool:
    return reply[0] == 0x60


def _abort(reply: bytes) -> int:
    assert reply[0] == 0x80, reply.hex()
    return int.from_bytes(reply[4:8], "little")


def _enable(node: RigNode, controlword=TX.controlword) -> None:
    node.boot()
    node.handle(TX.nmt(NMT.start))
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        node.handle(controlword(1, int(cw), 0))
    assert node.drives[1].enabled


def _stock_controlword(node: int, cw: int, _counter: int) -> can.Message:
    """The controlword in the stock RPDO1 (0x200 + n): 16 bits, nothing else."""
    return can.Message(arbitration_id=0x200 + node, data=cw.to_bytes(2, "little"), is_extended_id=False)


def _emcy_codes(frames) -> list[int]:
    return [int.from_bytes(bytes(m.data[:2]), "little") for m in frames if m.arbitration_id == 0x81]


# -- the stock power-on state ------------------------------------------------------------------------
def test_the_drive_powers_on_with_a_stock_cia402_mapping():
    node = RigNode(_setup())
    assert [_read(node, 0x1400 + i, 1) for i in range(4)] == [0x201, 0x301, 0x80000401, 0x80000501]
    assert [_read(node, 0x1400 + i, 2) for i in range(2)] == [255, 1]  # controlword on receipt, torque on SYNC
    assert (_read(node, 0x1600, 0), _read(node, 0x1600, 1)) == (1, 0x60400010)
    assert (_read(node, 0x1601, 0), _read(node, 0x1601, 1)) == (1, 0x60710010)
    assert [_read(node, 0x1800 + i, 1) for i in range(4)] == [0x181, 0x281, 0x80000381, 0x80000481]
    assert [_read(node, 0x1800 + i, 2) for i in range(2)] == [255, 1]  # statusword on change, feedback on SYNC
    assert (_read(node, 0x1A00, 0), _read(node, 0x1A00, 1)) == (1, 0x60410010)
    assert [_read(node, 0x1A01, s) for s in range(3)] == [2, 0x60640020, 0x60770010]
    assert _read(node, 0x1400, 5) == 0  # no RPDO deadline monitoring at power-on
    for index in range(0x1600, 0x1604):  # no manufacturer object in any power-on mapping
        assert all(_read(node, index, s) >> 28 == 6 for s in range(1, _read(node, index, 0) + 1))


def test_a_stock_master_enables_the_drive_and_sets_the_torque_once():
    """Controlword by RPDO1, the torque by SDO: applied at the next SYNC and held, no deadline fault."""
    node = RigNode(_setup())
    _enable(node, _stock_controlword)
    assert _accepted(_write(node, 0x6071, 0, 100, 2))  # 100 per mille of 10 Nm
    out = []
    for k in range(20):
        out += node.handle(TX.sync(sync_counter(k)))
    assert node.drives[1].torque_nm == 1.0 and not node.faults
    tpdo2 = [m for m in out if m.arbitration_id == 0x281]
    assert len(tpdo2) == 20 and int.from_bytes(bytes(tpdo2[-1].data[4:6]), "little", signed=True) == 100


# -- boot-up and heartbeat ---------------------------------------------------------------------------
def test_boot_up_at_start_and_after_every_nmt_reset():
    node = RigNode(_setup())
    assert [(m.arbitration_id, bytes(m.data)) for m in node.boot()] == [(0x701, b"\x00")]
    for command in (NMT.reset_communication, NMT.reset_node):
        assert [(m.arbitration_id, bytes(m.data)) for m in node.handle(TX.nmt(command))] == [(0x701, b"\x00")]


def test_the_heartbeat_runs_on_the_injected_clock_in_every_state_when_serving_a_real_time_bus():
    node = RigNode(_setup())  # 0x1017 = 100 ms at power-on
    node.use_wall_clock()
    node.boot()
    assert node.on_clock(10.0) == []  # the timer starts
    assert node.on_clock(10.099) == []
    (beat,) = node.on_clock(10.1)
    assert (beat.arbitration_id, bytes(beat.data)) == (0x701, b"\x7f")  # PRE-OPERATIONAL, no SYNC ever sent
    assert _accepted(_write(node, 0x1017, 0, 250, 2))  # a new producer time restarts the timer
    assert node.on_clock(10.2) == [] and node.on_clock(10.3) == []
    node.handle(TX.nmt(NMT.stop))
    (beat,) = node.on_clock(10.45)
    assert bytes(beat.data) == b"\x04"  # STOPPED still beats
    assert node.on_clock(11.0) and node.on_clock(11.1) == []  # late: one beat, never a burst
    assert _accepted(_write(node, 0x1017, 0, 0, 2))
    assert node.on_clock(20.0) == []  # 0: no heartbeat


def test_in_lockstep_the_heartbeat_goes_with_the_sync():
    node = canrig_node(_setup())
    node.use_wall_clock()
    assert _accepted(_write(node, 0x2F10, 0, 1, 1))  # the master runs in lockstep: simulated time
    assert node.on_clock(1e6) == []
    _enable(node)
    beats = [k for k in range(250) if any(m.arbitration_id == 0x701 for m in node.handle(TX.sync(sync_counter(k))))]
    assert beats == [0, 100, 200]  # every 0x1017 / 0x1006 = 100 SYNCs


def test_node_guarding_is_still_answered():
    node = RigNode(_setup())
    rtr = can.Message(arbitration_id=0x701, is_remote_frame=True, dlc=1, is_extended_id=False)
    assert [bytes(m.data) for m in (node.handle(rtr) + node.handle(rtr))] == [b"\x7f", b"\xff"]  # toggle bit


# -- nothing dropped silently ------------------------------------------------------------------------
def test_a_pdo_of_the_wrong_length_yields_emcy_0x8210():
    node = RigNode(_setup())  # stock mapping: RPDO2 = target torque, 2 bytes
    _enable(node, _stock_controlword)
    out = node.handle(can.Message(arbitration_id=0x301, data=b"\x64\x00\x00", is_extended_id=False))
    assert _emcy_codes(out) == [0x8210]
    assert get_codec()["EMCY_1"].decode(out[0].data)[1] & 0x10  # error register: communication error
    assert _read(node, 0x2F30, 1) == 1 and _read(node, 0x1003, 1) == 0x8210  # counted, in the error history
    assert node.drives[1].enabled and not node.faults  # the drive carries on


def test_a_bad_crc_yields_one_manufacturer_emcy_per_burst_and_is_counted():
    node = canrig_node(_setup())
    _enable(node)
    node.handle(TX.sync(sync_counter(0)))
    good = TX.torque(1, 1.0, sync_counter(0))
    bad = can.Message(
        arbitration_id=good.arbitration_id, data=bytes(good.data[:3]) + bytes([good.data[3] ^ 1]), is_extended_id=False
    )
    burst = [node.handle(bad) for _ in range(3)]
    assert [_emcy_codes(out) for out in burst] == [[0xFF01], [], []]  # once per burst
    assert node.handle(good) == []
    assert _emcy_codes(node.handle(bad)) == [0xFF01]  # a new burst after a PDO that passed
    assert (_read(node, 0x2F30, 1), _read(node, 0x2F30, 2), _read(node, 0x2F30, 3)) == (0, 4, 0)
    late = TX.torque(1, 1.0, sync_counter(7))  # answers no SYNC of now
    assert _emcy_codes(node.handle(late)) == [0xFF02] and _read(node, 0x2F30, 3) == 1
    assert node.pdo_errors.counts[1] == {"dlc": 0, "crc": 4, "counter": 1}
    assert _read(node, 0x1003, 1) == 0xFF02 and _read(node, 0x1003, 2) == 0xFF01  # newest first


# -- CiA 301 in OPERATIONAL --------------------------------------------------------------------------
def test_sync_id_cycle_period_and_heartbeat_are_writable_in_operational_the_period_from_the_next_sync():
    node = canrig_node(_setup())
    _enable(node)
    node.handle(TX.sync(sync_counter(0)))
    assert _accepted(_write(node, 0x1005, 0, 0x80, 4))
    assert _accepted(_write(node, 0x1017, 0, 200, 2))
    assert _accepted(_write(node, 0x1006, 0, 2000, 4))
    node.handle(TX.torque(1, 0.0, sync_counter(0)))
    node.handle(TX.sync(sync_counter(1)))
    assert node.periods == 1 and node.t == 0.002  # the next SYNC integrates the new period


def test_valid_bit_and_remapping_in_operational_by_the_cia301_procedure():
    node = RigNode(_setup())
    _enable(node, _stock_controlword)
    # a valid PDO's mapping and identifier are frozen
    assert _abort(_write(node, 0x1A01, 0, 0, 1)) == 0x08000022
    assert _abort(_write(node, 0x1801, 1, 0x291, 4)) == 0x08000022
    # invalidate, count 0, map, count, validate: TPDO2 now carries the torque only
    assert _accepted(_write(node, 0x1801, 1, 0x80000281, 4))
    assert [m for m in node.handle(TX.sync(sync_counter(0))) if m.arbitration_id != 0x701] == []  # invalid: not sent
    for sub, value, size in ((0, 0, 1), (1, 0x60770010, 4), (0, 1, 1)):
        assert _accepted(_write(node, 0x1A01, sub, value, size))
    assert _accepted(_write(node, 0x1801, 1, 0x281, 4))
    (tpdo2,) = node.handle(TX.sync(sync_counter(1)))
    assert (tpdo2.arbitration_id, len(tpdo2.data)) == (0x281, 2)


def test_the_rpdo_deadline_is_its_event_timer():
    node = RigNode(_setup())
    _enable(node, _stock_controlword)
    for k in range(10):  # off at power-on: no torque PDO for 10 SYNCs, no fault
        node.handle(TX.sync(sync_counter(k)))
    assert not node.faults
    assert _accepted(_write(node, 0x1401, 5, 3, 2))  # RPDO2 (the torque) deadline: 3 ms = 3 periods
    out = []
    for k in range(10, 14):
        out += node.handle(TX.sync(sync_counter(k)))
    (fault,) = node.faults
    assert str(fault.reason) == "command_timeout" and _emcy_codes(out) == [0x8250]


def test_a_configuration_of_earlier_versions_keeps_its_command_timeout_as_a_power_on_deadline():
    """``[rig] command_timeout_syncs`` (written by every run folder before the deadline became the
    drive's object) is the torque RPDO's power-on event timer: 3 SYNCs without a torque PDO while
    enabled fault the drive, with or without a master that writes the deadline; by default, none."""
    setup = RigSetup(
        plant="sea", rate_hz=500.0, seed=0, rig=RigParams(command_timeout_syncs=3), plant_params=SeaParams()
    )
    node = RigNode(setup)
    assert _read(node, 0x1401, 5) == 6  # RPDO2 carries the torque at power-on: 3 periods of 2 ms
    assert _read(node, 0x1400, 5) == 0  # the controlword's RPDO has no deadline
    assert "command_timeout_syncs" not in RigSetup(**{**setup.__dict__, "rig": RigParams()}).to_doc()["rig"]
    assert setup.to_doc()["rig"]["command_timeout_syncs"] == 3
    _enable(node, _stock_controlword)
    out = []
    for k in range(4):
        out += node.handle(TX.sync(sync_counter(k)))
    (fault,) = node.faults
    assert str(fault.reason) == "command_timeout" and _emcy_codes(out) == [0x8250]
    for command in (NMT.reset_communication,):  # a reset communication stores it again
        node.handle(TX.nmt(command))
    assert _read(node, 0x1401, 5) == 6
