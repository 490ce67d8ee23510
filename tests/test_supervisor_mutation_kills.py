"""Tests written to kill the mutants the rest of the suite let live (``make mutate``, docs/testing.md):
the controller's supervisor (the CiA 402 enable sequence, faults, EMCY) and the SYNC counter.

Each pins down a behaviour a surviving mutant changed without any test noticing; values are
computed by hand in the comments. Mutants no input can tell from the original are listed as
equivalent in docs/testing.md instead.
"""

from __future__ import annotations


# -- the supervisor ------------------------------------------------------------------------------------
def _sup(nodes=(1, 2)):
    from canrig.firmware_py.supervisor import Supervisor

    return Supervisor(nodes)


def test_supervisor_starts_in_boot_knowing_nothing():
    from canrig.firmware_py.supervisor import Phase

    sup = _sup()
    assert sup.phase is Phase.BOOT and sup.faults == [] and not sup.faulted
    assert sup.drive_state == {1: None, 2: None} and sup.statusword == {1: None, 2: None}
    assert sup.limit_active == {1: False, 2: False}
    assert not sup.all_known() and sup.enable_step() == {}


def test_supervisor_walks_the_enable_sequence_one_step_per_state():
    from canrig.dbc.canopen import Controlword, PowerState

    sup = _sup()
    sup.on_status(1, PowerState.SWITCH_ON_DISABLED.value, 0, None)
    assert not sup.all_known() and sup.enable_step() == {1: int(Controlword.shutdown)}
    sup.on_status(2, PowerState.READY_TO_SWITCH_ON.value, 0, None)
    assert sup.all_known() and not sup.all_in(PowerState.READY_TO_SWITCH_ON)
    assert sup.enable_step() == {1: int(Controlword.shutdown), 2: int(Controlword.switch_on)}
    sup.on_status(1, PowerState.SWITCHED_ON.value, 0, None)
    sup.on_status(2, PowerState.OPERATION_ENABLED.value, 0, None)
    assert sup.enable_step() == {1: int(Controlword.enable_operation)}
    sup.on_status(1, PowerState.NOT_READY_TO_SWITCH_ON.value, 0, None)
    assert sup.enable_step() == {}
    sup.on_status(1, PowerState.OPERATION_ENABLED.value | 0x0800, 0, None)  # bit 11: internal limit
    assert sup.all_in(PowerState.OPERATION_ENABLED) and sup.limit_active == {1: True, 2: False}
    assert sup.statusword[1] == 0x0A37 and not sup.faulted


def test_supervisor_resets_a_faulted_drive_once_then_refuses():
    from canrig.dbc.canopen import Controlword, PowerState
    from canrig.firmware_py.supervisor import Phase

    sup = _sup((1,))
    sup.on_status(1, PowerState.FAULT.value, 0x8250, None)  # not running yet: no fault recorded
    assert not sup.faulted and sup.drive_state[1] is PowerState.FAULT
    assert sup.enable_step() == {1: int(Controlword.fault_reset)}
    assert sup.enable_step() == {}  # a second fault reset is not sent...
    (fault,) = sup.faults  # ...the drive stays in fault: enabling ends
    assert (str(fault.reason), fault.node, fault.tick, fault.detail) == (
        "enable_refused",
        1,
        None,
        "drive stays in fault after a fault reset",
    )
    assert sup.phase is Phase.FAULT


def test_supervisor_faults_on_a_drive_fault_while_running_and_names_it():
    from canrig.dbc.canopen import PowerState
    from canrig.firmware_py.supervisor import Phase

    sup = _sup((1,))
    sup.phase = Phase.RUNNING
    sup.on_status(1, PowerState.FAULT.value, 0x8250, 17)
    (fault,) = sup.faults
    assert (str(fault.reason), fault.node, fault.tick) == ("drive_fault", 1, 17)
    assert fault.detail == "statusword 0x0218, error rpdo_timeout"
    sup2 = _sup((1,))
    sup2.phase = Phase.RUNNING
    sup2.on_status(1, PowerState.FAULT.value, 0x1234, 3)
    assert sup2.faults[0].detail == "statusword 0x0218, error 0x1234"


def test_supervisor_faults_on_an_implausible_statusword_and_keeps_the_last_state():
    from canrig.dbc.canopen import PowerState

    sup = _sup((1,))
    sup.on_status(1, PowerState.SWITCHED_ON.value, 0, None)
    sup.on_status(1, 0x0001, 0, 4)
    (fault,) = sup.faults
    assert (str(fault.reason), fault.node, fault.tick, fault.detail) == (
        "implausible_status",
        1,
        4,
        "statusword 0x0001",
    )
    assert sup.drive_state[1] is PowerState.SWITCHED_ON and sup.statusword[1] == 0x0001


def test_supervisor_emcy_zero_is_a_reset_and_others_fault():
    sup = _sup((1,))
    sup.on_emcy(1, 0, 5, 9)
    assert not sup.faulted
    sup.on_emcy(1, 0x8130, 7, 9)
    (fault,) = sup.faults
    assert (str(fault.reason), fault.node, fault.tick, fault.detail) == (
        "emcy",
        1,
        9,
        "error heartbeat_error (detail 7)",
    )


def test_supervisor_fault_record_keeps_every_field():
    from canrig.firmware_py.supervisor import Phase
    from canrig.runtime.faults import FaultReason

    sup = _sup((1,))
    rec = sup.fault(FaultReason.FEEDBACK_LOST, 12, node=1, detail="x", detection_ticks=3, cause=OSError)
    assert sup.faults == [rec] and sup.phase is Phase.FAULT and sup.faulted
    assert (rec.reason, rec.tick, rec.node, rec.detail, rec.detection_ticks, rec.cause) == (
        FaultReason.FEEDBACK_LOST,
        12,
        1,
        "x",
        3,
        OSError,
    )


# -- E2E ------------------------------------------------------------------------------------------------
def test_sync_counter_wraps_from_240_to_1_and_deltas_wrap_with_it():
    from canrig.dbc.e2e import CRC8_RESIDUE, SYNC_COUNTER_MAX, counter_delta, crc8, sync_counter

    assert SYNC_COUNTER_MAX == 240
    assert [sync_counter(k) for k in (0, 1, 238, 239, 240, 241, 480)] == [1, 2, 239, 240, 1, 2, 1]
    assert [counter_delta(a, b) for a, b in ((5, 5), (5, 6), (240, 1), (1, 240), (239, 2))] == [0, 1, 1, 239, 3]
    assert CRC8_RESIDUE == 0x3B
    # the identifier's high byte counts: 0x181 and 0x081 with the same payload give other CRCs
    assert crc8(0x181, b"\x00") != crc8(0x081, b"\x00") and crc8(0x7FF, b"") != crc8(0x0FF, b"")


def test_supervisor_steps_every_drive_it_can_even_after_one_it_cannot():
    from canrig.dbc.canopen import Controlword, PowerState
    from canrig.runtime.faults import FaultReason

    sup = _sup((1, 2))
    assert sup.node_ids == (1, 2)
    sup.on_status(2, PowerState.SWITCH_ON_DISABLED.value, 0, None)  # node 1 not heard from yet
    assert sup.enable_step() == {2: int(Controlword.shutdown)}
    sup.on_status(1, PowerState.FAULT.value, 0x8250, None)
    assert sup.enable_step() == {1: int(Controlword.fault_reset), 2: int(Controlword.shutdown)}
    assert sup.enable_step() == {2: int(Controlword.shutdown)}  # node 1 refused, node 2 still stepped
    assert [str(f.reason) for f in sup.faults] == ["enable_refused"]
    rec = sup.fault(FaultReason.WATCHDOG, 3)
    assert (rec.detail, rec.node, rec.detection_ticks, rec.cause) == ("", None, None, None)
