"""The drive's power state machine against the CiA 402 state table (IEC 61800-7-201), transition by
transition, with quick stop (0x605A), the torque ramp at 0x6087 and the fault reaction (0x605E).

The table below is written from the standard, not from the code: (state, controlword) -> (next
state, transitions taken, statusword mask and value of the next state).
"""

from __future__ import annotations

import math

import pytest
from helpers import canrig_node

from canrig.dbc.canopen import PowerState
from canrig.dbc.drive_od import load_od
from canrig.rig_sim.drive import Drive

S = PowerState
SOD, RTSO, SO, OE = S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON, S.SWITCHED_ON, S.OPERATION_ENABLED
QSA, FRA, FAULT = S.QUICK_STOP_ACTIVE, S.FAULT_REACTION_ACTIVE, S.FAULT

#: CiA 402 statusword (bits 6, 5, 3, 2, 1, 0) per state: (mask, value).
STATUSWORD = {
    S.NOT_READY_TO_SWITCH_ON: (0x4F, 0x00),  # x0xx 0000
    SOD: (0x4F, 0x40),  # x1xx 0000
    RTSO: (0x6F, 0x21),  # x01x 0001
    SO: (0x6F, 0x23),  # x01x 0011
    OE: (0x6F, 0x27),  # x01x 0111
    QSA: (0x6F, 0x07),  # x00x 0111
    FRA: (0x4F, 0x0F),  # x0xx 1111
    FAULT: (0x4F, 0x08),  # x0xx 1000
}

#: CiA 402 controlword commands (bits 7, 3, 2, 1, 0).
SHUTDOWN, SWITCH_ON, ENABLE, DISABLE_VOLTAGE, QUICK_STOP, DISABLE_OP, RESET = (
    0x06,  # 0xxx x110
    0x07,  # 0xxx 0111
    0x0F,  # 0xxx 1111 (switch on + enable operation, or enable operation)
    0x00,  # 0xxx xx0x
    0x02,  # 0xxx x01x
    0x07,  # 0xxx 0111
    0x80,  # 0 -> 1 on bit 7
)

#: (state, controlword) -> (next state, transitions); no transition: ().
TABLE = [
    (SOD, SHUTDOWN, RTSO, (2,)),
    (SOD, SWITCH_ON, SOD, ()),
    (SOD, ENABLE, SOD, ()),
    (SOD, DISABLE_VOLTAGE, SOD, ()),
    (SOD, QUICK_STOP, SOD, ()),
    (SOD, RESET, SOD, ()),
    (RTSO, SHUTDOWN, RTSO, ()),
    (RTSO, SWITCH_ON, SO, (3,)),
    (RTSO, ENABLE, OE, (3, 4)),
    (RTSO, DISABLE_VOLTAGE, SOD, (7,)),
    (RTSO, QUICK_STOP, SOD, (7,)),
    (SO, SHUTDOWN, RTSO, (6,)),
    (SO, SWITCH_ON, SO, ()),
    (SO, ENABLE, OE, (4,)),
    (SO, DISABLE_VOLTAGE, SOD, (10,)),
    (SO, QUICK_STOP, SOD, (10,)),
    (OE, SHUTDOWN, RTSO, (8,)),
    (OE, DISABLE_OP, SO, (5,)),
    (OE, ENABLE, OE, ()),
    (OE, DISABLE_VOLTAGE, SOD, (9,)),
    (OE, QUICK_STOP, QSA, (11,)),  # 0x605A = 6 and no torque: the ramp ends at once, the drive stays
    (QSA, DISABLE_VOLTAGE, SOD, (12,)),
    (QSA, ENABLE, OE, (16,)),  # allowed for 0x605A = 5..8
    (QSA, SHUTDOWN, QSA, ()),
    (QSA, SWITCH_ON, QSA, ()),
    (QSA, QUICK_STOP, QSA, ()),
    (FAULT, RESET, SOD, (15,)),
    (FAULT, SHUTDOWN, FAULT, ()),
    (FAULT, ENABLE, FAULT, ()),
    (FAULT, DISABLE_VOLTAGE, FAULT, ()),
    (FRA, RESET, FRA, ()),  # the reaction runs to its end first
    (FRA, ENABLE, FRA, ()),
    (FRA, DISABLE_VOLTAGE, FRA, ()),
]

RATED_NM = 10.0  # 0x6076 = 10000 mNm
PERIOD_S = 0.001


def objects(**changes: int):
    """``get(index)`` over the EDS defaults with *changes* (``x605A=6``)."""
    od = load_od(1)
    values = {i: od[i].default for i in (0x605A, 0x605E, 0x6087, 0x6073, 0x6075, 0x6076)}
    values.update({i: od[i].default for i in (0x2110, 0x2111, 0x2112, 0x2113, 0x2F20)})
    values.update({int(k[1:], 16): v for k, v in changes.items()})
    return values.__getitem__


def drive_in(state: PowerState, **changes: int) -> Drive:
    d = Drive(1, 20.0)
    d.configure(objects(**changes))
    path = {
        SOD: (),
        RTSO: (SHUTDOWN,),
        SO: (SHUTDOWN, SWITCH_ON),
        OE: (SHUTDOWN, SWITCH_ON, ENABLE),
        QSA: (SHUTDOWN, SWITCH_ON, ENABLE, QUICK_STOP),
        FAULT: (),
        FRA: (SHUTDOWN, SWITCH_ON, ENABLE),
    }[state]
    for cw in path:
        d.apply_controlword(cw)
    if state is FAULT:
        d.fault(0x8250)
    if state is FRA:
        d.latch(5.0, PERIOD_S)
        d.latch(5.0, PERIOD_S)
        d.fault(0x8250)
    assert d.state is state
    return d


def in_state(d: Drive, state: PowerState) -> bool:
    mask, value = STATUSWORD[state]
    return d.statusword & mask == value


@pytest.mark.parametrize(("state", "cw", "nxt", "transitions"), TABLE, ids=lambda v: getattr(v, "name", v))
def test_state_table(state, cw, nxt, transitions):
    d = drive_in(state, x605A=6, x605E=2)
    assert in_state(d, state)
    d.apply_controlword(cw)
    assert d.state is nxt
    assert tuple(d.taken) == transitions
    assert in_state(d, nxt), f"statusword 0x{d.statusword:04X} is not {nxt.name}"


def test_power_on_passes_not_ready_to_switch_on():
    d = Drive(1, 20.0)
    assert d.taken == [0, 1] and d.state is SOD and in_state(d, SOD)


@pytest.mark.parametrize("state", [SOD, RTSO, SO, OE, QSA, FAULT])
def test_fault_from_every_state_reacts_then_faults(state):
    """Transitions 13 and 14 (0x605E = 0: the bridge goes off at once)."""
    d = drive_in(state, x605A=6, x605E=0)
    assert d.fault(0x8130) == 0.0
    assert d.taken == [13, 14] and d.state is FAULT and in_state(d, FAULT) and d.torque_nm == 0.0


def test_fault_reset_needs_a_rising_edge_of_bit_7():
    d = drive_in(FAULT)
    d.apply_controlword(RESET | SHUTDOWN)
    assert d.state is SOD and d.error_code == 0
    d.fault(0x8250)
    d.apply_controlword(RESET)  # bit 7 was already high: no edge
    assert d.state is FAULT
    d.apply_controlword(0x00)
    d.apply_controlword(RESET)
    assert d.state is SOD


def _ramp(d: Drive, limit: int = 10_000) -> int:
    """SYNCs until the bridge switches off or the ramp ends, holding 12 Nm as the command."""
    for k in range(1, limit):
        before = d.state
        d.latch(12.0, PERIOD_S)
        if d.torque_nm == 0.0 or d.state is not before:
            return k
    raise AssertionError("the ramp never ended")


@pytest.mark.parametrize("option, end", [(1, SOD), (2, SOD), (5, QSA), (6, QSA)])
def test_quick_stop_ramps_the_torque_at_the_torque_slope(option, end):
    slope_permille = 5000  # 0x6087: 5 x rated torque per second = 50 Nm/s
    d = drive_in(OE, x605A=option, x6087=slope_permille)
    d.latch(12.0, PERIOD_S)
    d.apply_controlword(QUICK_STOP)
    assert d.state is QSA and d.taken == [11] and d.torque_nm == 12.0
    slope = slope_permille / 1000 * RATED_NM
    d.latch(12.0, PERIOD_S)  # the command is ignored: the ramp sets the torque
    assert d.torque_nm == pytest.approx(12.0 - slope * PERIOD_S) and in_state(d, QSA)
    syncs = 1 + _ramp(d)
    assert syncs == math.ceil(12.0 / slope / PERIOD_S)  # 0.24 s
    assert d.state is end and d.torque_nm == 0.0
    assert d.taken == ([12] if end is SOD else [])
    if end is QSA:  # transition 16: back to operation enabled
        d.apply_controlword(ENABLE)
        assert d.state is OE and d.taken == [16]


@pytest.mark.parametrize("option, end", [(0, SOD), (3, SOD), (4, SOD), (7, QSA), (8, QSA)])
def test_quick_stop_without_ramp(option, end):
    d = drive_in(OE, x605A=option)
    d.latch(12.0, PERIOD_S)
    d.apply_controlword(QUICK_STOP)
    assert d.torque_nm == 0.0 and d.state is end
    assert d.taken == ([11, 12] if end is SOD else [11])


def test_quick_stop_option_2_does_not_resume_on_enable_operation():
    d = drive_in(OE, x605A=2)
    d.latch(12.0, PERIOD_S)
    d.apply_controlword(QUICK_STOP)
    d.apply_controlword(ENABLE)  # transition 16 is for 0x605A = 5..8 only
    assert d.state is QSA and d.taken == []


@pytest.mark.parametrize("option", [1, 2])
def test_fault_reaction_ramps_then_faults(option):
    d = drive_in(OE, x605E=option, x6087=2000)  # 20 Nm/s
    d.latch(-8.0, PERIOD_S)
    assert d.fault(0x8250) == pytest.approx(0.4)
    assert d.state is FRA and d.taken == [13] and in_state(d, FRA) and d.torque_nm == -8.0
    d.latch(-8.0, PERIOD_S)
    assert d.torque_nm == pytest.approx(-8.0 + 20.0 * PERIOD_S)
    syncs = 1 + _ramp(d)
    assert syncs == 400 and d.state is FAULT and d.taken == [14] and d.torque_nm == 0.0


@pytest.mark.parametrize("option", [0, 3, 4])
def test_fault_reaction_without_ramp(option):
    d = drive_in(OE, x605E=option)
    d.latch(8.0, PERIOD_S)
    assert d.fault(0x8250) == 0.0 and d.state is FAULT and d.torque_nm == 0.0


def test_an_immediate_fault_ignores_the_reaction_ramp():
    """No SYNC comes to clock a ramp (SYNC loss): the bridge goes off at once."""
    d = drive_in(OE, x605E=2)
    d.latch(8.0, PERIOD_S)
    assert d.fault(0x8100, immediate=True) == 0.0 and d.state is FAULT and d.torque_nm == 0.0


# -- over the bus: the rig node, configured by SDO, driven by frames ------------------------------
def _rig(**objects: tuple[int, int]):
    """A SEA rig with *objects* (``x605A=(6, 2)``: value, size) written over SDO, enabled."""
    import can

    from canrig.dbc.canopen import NMT, Controlword
    from canrig.firmware_py.encode import CommandFrames
    from canrig.rig_sim.config import RigParams, RigSetup
    from canrig.rig_sim.plants.sea import SeaParams

    tx = CommandFrames((1,))
    node = canrig_node(  # canrig's mapping on the stock drive, as its bring-up writes it
        RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(status_every=1), plant_params=SeaParams())
    )
    node.boot()
    for key, (value, size) in objects.items():
        index = int(key[1:], 16)
        data = bytes([{1: 0x2F, 2: 0x2B, 4: 0x23}[size], index & 0xFF, index >> 8, 0]) + value.to_bytes(size, "little")
        reply = node.handle(can.Message(arbitration_id=0x601, data=data.ljust(8, b"\0"), is_extended_id=False))
        assert reply[0].data[0] == 0x60
    node.handle(tx.nmt(NMT.start))
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        node.handle(tx.controlword(1, int(cw), 0))
    return node, tx


def _status(frames):
    from canrig.dbc.codec import get_codec

    codec = get_codec()
    return [codec["STATUS_1"].decode(m.data) for m in frames if m.arbitration_id == 0x281]


def test_quick_stop_over_the_bus_ramps_in_the_status_pdos():
    from canrig.dbc.e2e import sync_counter

    node, tx = _rig(x605A=(2, 2), x6087=(5000, 4))  # 50 Nm/s
    for k in range(5):
        node.handle(tx.sync(sync_counter(k)))
        node.handle(tx.torque(1, 10.0, sync_counter(k)))
    out = node.handle(tx.controlword(1, QUICK_STOP, sync_counter(4)))
    assert [int(s[0]) for s in _status(out)] == [0x0217]  # quick stop active, reported at once
    seen = []
    for k in range(5, 300):
        for s in _status(node.handle(tx.sync(sync_counter(k)))):
            seen.append((k, int(s[0]), float(s[1])))
    ramp = [(k, tq) for k, w, tq in seen if in_state_word(w, QSA)]
    assert ramp[0][1] == pytest.approx(10.0 - 50.0 * PERIOD_S, abs=0.01)
    off = next(k for k, w, _ in seen if in_state_word(w, SOD))
    assert off - 4 == math.ceil(10.0 / 50.0 / PERIOD_S)  # 0.2 s of ramp, then switch on disabled
    assert all(tq == 0.0 for k, w, tq in seen if k >= off)


def test_a_command_timeout_with_a_ramped_fault_reaction():
    from canrig.dbc.e2e import sync_counter

    node, tx = _rig(x605E=(2, 2), x6087=(10000, 4))  # 100 Nm/s
    for k in range(5):
        node.handle(tx.sync(sync_counter(k)))
        node.handle(tx.torque(1, 8.0, sync_counter(k)))
    words = []
    for k in range(5, 200):  # no more commands: the command timeout (3 SYNCs) faults the drive
        words += [(k, int(s[0]), float(s[1])) for s in _status(node.handle(tx.sync(sync_counter(k))))]
    reacting = [k for k, w, _ in words if in_state_word(w, FRA)]
    faulted = next(k for k, w, _ in words if in_state_word(w, FAULT))
    assert reacting and faulted - reacting[0] == math.ceil(8.0 / 100.0 / PERIOD_S)  # 80 SYNCs of ramp
    assert node.faults[0].periods_to_zero_torque == 3 + 80
    assert node.drives[1].torque_nm == 0.0 and node.drives[1].state is FAULT


def in_state_word(word: int, state: PowerState) -> bool:
    mask, value = STATUSWORD[state]
    return word & mask == value
