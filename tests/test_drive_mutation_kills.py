"""Tests written to kill the mutants the rest of the suite let live (``make mutate``, docs/testing.md):
the rig's CiA 402 drive and its watchdogs.

Each pins down a behaviour a surviving mutant changed without any test noticing; values are
computed by hand in the comments. Mutants no input can tell from the original are listed as
equivalent in docs/testing.md instead.
"""

from __future__ import annotations

import pytest


# -- the drive -----------------------------------------------------------------------------------------
def _enabled(peak: float = 20.0):
    from canrig.dbc.canopen import Controlword
    from canrig.rig_sim.drive import Drive

    d = Drive(3, peak)
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        d.apply_controlword(int(cw))
    return d


def test_drive_refuses_a_peak_that_is_not_positive_and_starts_disabled():
    from canrig.dbc.canopen import PowerState
    from canrig.rig_sim.drive import Drive

    with pytest.raises(ValueError, match=r"^peak_torque_nm = 0: must be > 0$"):
        Drive(1, 0)
    d = Drive(7, 0.5)
    assert (d.node_id, d.peak_torque_nm, d.state, d.error_code) == (7, 0.5, PowerState.SWITCH_ON_DISABLED, 0)
    assert (d.command_nm, d.torque_nm, d.limit_active, d.saturations, d.enabled) == (0.0, 0.0, False, 0, False)


def test_drive_latches_clamps_and_counts_saturated_periods():
    d = _enabled(0.5)  # a peak below 1 Nm
    d.latch(0.7)
    assert (d.command_nm, d.torque_nm, d.limit_active, d.saturations) == (0.7, 0.5, True, 1)
    d.latch(-0.7)
    assert (d.torque_nm, d.saturations) == (-0.5, 2)
    d.latch(0.5)  # exactly the peak is not a saturation
    assert (d.torque_nm, d.limit_active, d.saturations) == (0.5, False, 2)
    d.latch(-0.2)
    assert d.torque_nm == -0.2 and d.statusword == 0x0237


def test_drive_limit_bit_and_torque_go_when_it_leaves_operation():
    from canrig.dbc.canopen import Controlword

    d = _enabled()
    d.latch(30.0)
    assert d.statusword == 0x0A37
    d.apply_controlword(int(Controlword.switch_on))  # disable operation: 0b0111
    assert (d.torque_nm, d.limit_active, d.statusword) == (0.0, False, 0x0233)
    d.latch(5.0)  # latched while not enabled: nothing applied, the limit bit stays clear
    assert (d.command_nm, d.torque_nm, d.limit_active) == (5.0, 0.0, False)


def test_drive_power_state_machine_transitions():
    from canrig.dbc.canopen import PowerState
    from canrig.rig_sim.drive import Drive

    d = Drive(1, 20.0)
    d.apply_controlword(0x0F)  # enable operation from switch on disabled: no transition
    assert d.state is PowerState.SWITCH_ON_DISABLED
    d.apply_controlword(0x06)
    d.apply_controlword(0x0F)  # from ready to switch on: switch on + enable operation (3 then 4)
    assert d.state is PowerState.OPERATION_ENABLED and d.taken == [3, 4]
    d.apply_controlword(0x06)  # shutdown from operation enabled: ready to switch on
    assert d.state is PowerState.READY_TO_SWITCH_ON
    e = _enabled()
    e.apply_controlword(0x0B)  # quick stop (bit 2 low), no torque to ramp: 0x605A = 2 ends in switch on disabled
    assert e.state is PowerState.SWITCH_ON_DISABLED and e.taken == [11, 12]
    f = _enabled()
    f.apply_controlword(0x0D)  # enable voltage low: switch on disabled
    assert f.state is PowerState.SWITCH_ON_DISABLED
    g = Drive(1, 20.0)
    g.apply_controlword(0x07)  # switch on from switch on disabled: not allowed
    assert g.state is PowerState.SWITCH_ON_DISABLED


def test_drive_fault_reset_acts_on_the_rising_edge_only():
    from canrig.dbc.canopen import PowerState

    d = _enabled()
    d.apply_controlword(0x80)  # a fault reset while not in fault: nothing, but the bit is now high
    d.fault(0x8130)
    assert (d.state, d.error_code, d.command_nm, d.torque_nm) == (PowerState.FAULT, 0x8130, 0.0, 0.0)
    d.apply_controlword(0x80)  # still high: no rising edge
    assert d.state is PowerState.FAULT and d.error_code == 0x8130
    d.apply_controlword(0x00)
    d.apply_controlword(0x80)  # the edge
    assert d.state is PowerState.SWITCH_ON_DISABLED and d.error_code == 0


# -- the watchdog --------------------------------------------------------------------------------------
def test_watchdog_command_timeout_counts_elapsed_periods():
    from canrig.rig_sim.watchdog import DriveWatchdog
    from canrig.runtime.faults import FaultReason

    wd = DriveWatchdog(3, 0)
    assert (wd.since_command, wd.since_heartbeat, wd.last_valid_period) == (0, 0, 0)
    assert wd.on_sync(True, False, 1, 1) is None and wd.on_sync(True, False, 1, 2) is None
    assert wd.on_sync(True, False, 1, 3) is FaultReason.COMMAND_TIMEOUT  # the 3rd SYNC without one
    wd.reset(10)
    assert (wd.since_command, wd.last_valid_period) == (0, 10)
    assert wd.on_sync(True, True, 1, 11) is None and wd.last_valid_period == 11
    assert wd.on_sync(True, False, 2, 13) is None and wd.since_command == 2  # a jump of 2 periods
    assert wd.on_sync(True, False, 1, 14) is FaultReason.COMMAND_TIMEOUT
    assert wd.on_sync(False, False, 5, 20) is None and (wd.since_command, wd.last_valid_period) == (0, 20)


def test_watchdog_heartbeat_timeout_is_strictly_more_than_its_syncs():
    from canrig.rig_sim.watchdog import DriveWatchdog
    from canrig.runtime.faults import FaultReason

    wd = DriveWatchdog(100, 3)
    for p in (1, 2, 3):
        assert wd.on_sync(True, True, 1, p) is None
    assert wd.since_heartbeat == 3
    assert wd.on_sync(True, True, 1, 4) is FaultReason.HEARTBEAT_LOST
    wd.heartbeat()
    assert wd.since_heartbeat == 0 and wd.on_sync(True, True, 2, 6) is None and wd.since_heartbeat == 2


def test_drive_edges_a_first_fault_reset_and_a_fault_clears_the_limit_bit():
    from canrig.dbc.canopen import PowerState
    from canrig.rig_sim.drive import Drive

    fresh = Drive(1, 20.0)
    fresh.apply_controlword(0x80)  # the very first controlword is a fault reset: nothing to reset
    assert fresh.state is PowerState.SWITCH_ON_DISABLED
    d = _enabled(0.5)
    d.latch(-0.5)  # exactly minus the peak is not a saturation either
    assert (d.torque_nm, d.limit_active, d.saturations) == (-0.5, False, 0)
    d.latch(0.9)
    assert d.limit_active is True and d.statusword == 0x0A37
    d.fault(0x8250)
    assert d.limit_active is False and d.statusword == 0x0218
