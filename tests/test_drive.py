"""The CiA 402-like drive: power state machine, clamp, statusword."""

from __future__ import annotations

import pytest

from canrig.dbc.canopen import Controlword, PowerState, StatusBits, power_state
from canrig.rig_sim.drive import Drive


def enabled_drive(peak=20.0):
    d = Drive(1, peak)
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        d.apply_controlword(int(cw))
    return d


def test_enable_sequence():
    d = Drive(1, 20.0)
    assert d.state is PowerState.SWITCH_ON_DISABLED
    d.apply_controlword(Controlword.shutdown)
    assert d.state is PowerState.READY_TO_SWITCH_ON
    d.apply_controlword(Controlword.switch_on)
    assert d.state is PowerState.SWITCHED_ON
    d.apply_controlword(Controlword.enable_operation)
    assert d.state is PowerState.OPERATION_ENABLED
    assert power_state(d.statusword) is PowerState.OPERATION_ENABLED


def test_no_torque_unless_enabled():
    d = Drive(1, 20.0)
    d.latch(5.0)
    assert d.torque_nm == 0.0
    d = enabled_drive()
    d.latch(5.0)
    assert d.torque_nm == 5.0
    d.apply_controlword(Controlword.shutdown)
    assert d.torque_nm == 0.0


@pytest.mark.parametrize("cmd,expected", [(25.0, 20.0), (-25.0, -20.0), (19.99, 19.99)])
def test_clamp_and_limit_bit(cmd, expected):
    d = enabled_drive()
    d.latch(cmd)
    assert d.torque_nm == expected
    assert bool(d.statusword & StatusBits.INTERNAL_LIMIT_ACTIVE) == (abs(cmd) > 20.0)
    assert d.saturations == (1 if abs(cmd) > 20 else 0)


def test_fault_latches_until_reset():
    d = enabled_drive()
    d.latch(3.0)
    d.fault(0x8250)
    assert d.state is PowerState.FAULT and d.torque_nm == 0.0
    d.apply_controlword(Controlword.enable_operation)
    assert d.state is PowerState.FAULT
    d.apply_controlword(Controlword.fault_reset)
    assert d.state is PowerState.SWITCH_ON_DISABLED and d.error_code == 0


def test_statusword_values_match_cia402():
    d = Drive(1, 1.0)
    assert d.statusword == 0x0250
    assert power_state(0x0218) is PowerState.FAULT
    assert power_state(0x000F) is PowerState.FAULT_REACTION_ACTIVE  # x0xx 1111
    assert power_state(0x0017) is PowerState.QUICK_STOP_ACTIVE  # x00x 0111
    with pytest.raises(ValueError):
        power_state(0x0001)  # bit 0 without bit 5: no CiA 402 state
