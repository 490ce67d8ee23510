"""Tests written to kill the mutants the rest of the suite let live (``make mutate``, docs/testing.md):
the rig node (NMT, SYNC, PDO schedule, counters, sync loss, the seeded parameter spread,
the integrator, the arm's frames).

Each pins down a behaviour a surviving mutant changed without any test noticing; values are
computed by hand in the comments. Mutants no input can tell from the original are listed as
equivalent in docs/testing.md instead.
"""

from __future__ import annotations

import math

import pytest
from helpers import canrig_node

from canrig.rig_sim.plants.arm2 import Arm2Params
from canrig.rig_sim.plants.sea import SeaParams


# -- the rig node ---------------------------------------------------------------------------------------
def _node(**rig):
    from canrig.rig_sim.config import RigParams, RigSetup

    return canrig_node(RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(**rig), plant_params=SeaParams()))


def _tx():
    from canrig.firmware_py.encode import CommandFrames

    return CommandFrames((1,))


def _names(frames):
    from canrig.dbc.codec import get_codec

    return [get_codec().by_id[m.arbitration_id].name for m in frames]


def _enabled_node(**rig):
    from canrig.dbc.canopen import NMT, Controlword

    node, tx = _node(**rig), _tx()
    node.boot()
    node.handle(tx.nmt(NMT.start))
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        node.handle(tx.controlword(1, int(cw), 0))
    return node


def test_node_boots_pre_operational_and_announces_itself():
    from canrig.dbc.canopen import NmtState

    node = _node()
    assert node.nmt_state is NmtState.pre_operational
    (hb,) = node.boot()
    assert _names([hb]) == ["HEARTBEAT_1"] and bytes(hb.data) == b"\x00"
    assert (node.periods, node.syncs, node.last_counter, node.t) == (0, 0, 0, 0.0)
    assert (node.physics_steps, node.late_commands, node.missing_commands, node.duplicate_syncs, node.ignored) == (
        0,
        0,
        0,
        0,
        0,
    )


def test_node_nmt_commands():
    from canrig.dbc.canopen import NMT, NmtState

    node, tx = _node(), _tx()
    node.boot()
    assert _names(node.handle(tx.nmt(NMT.start))) == ["STATUS_1"]  # event PDOs once on entering operational
    assert node.handle(tx.nmt(NMT.start)) == []  # already operational: nothing again
    assert node.nmt_state is NmtState.operational
    node.handle(tx.nmt(NMT.stop))
    assert node.nmt_state is NmtState.stopped
    node.handle(tx.nmt(NMT.enter_pre_operational))
    assert node.nmt_state is NmtState.pre_operational
    assert node.handle(tx.nmt(NMT.start, 5)) == [] and node.nmt_state is NmtState.pre_operational  # not ours
    assert _names(node.handle(tx.nmt(NMT.start, 1))) == ["STATUS_1"]  # ours by id
    boot = node.handle(tx.nmt(NMT.reset_communication, 0))
    assert _names(boot) == ["HEARTBEAT_1"] and bytes(boot[0].data) == b"\x00"
    assert node.nmt_state is NmtState.pre_operational
    assert _names(node.handle(tx.nmt(NMT.reset_node, 1))) == ["HEARTBEAT_1"]


def test_node_status_and_heartbeat_schedule():
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node(status_every=3, heartbeat_every=4)
    tx = _tx()
    got = []
    for k in range(8):
        got.append(_names(node.handle(tx.sync(sync_counter(k)))))
        node.handle(tx.torque(1, 0.0, sync_counter(k)))
    assert got == [
        ["STATUS_1", "HEARTBEAT_1", "ENCODERS_1"],
        ["ENCODERS_1"],
        ["ENCODERS_1"],
        ["STATUS_1", "ENCODERS_1"],
        ["HEARTBEAT_1", "ENCODERS_1"],
        ["ENCODERS_1"],
        ["STATUS_1", "ENCODERS_1"],
        ["ENCODERS_1"],
    ]


def test_node_counts_missing_commands_and_rejects_an_out_of_range_sync():
    import can

    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    tx = _tx()
    node.handle(tx.sync(sync_counter(0)))
    node.handle(tx.sync(sync_counter(1)))  # no command for tick 0
    assert node.missing_commands == 1
    bad = can.Message(arbitration_id=0x080, data=b"\xf1", is_extended_id=False)  # counter 241
    assert node.handle(bad) == [] and node.rejected["range"] == 1 and node.syncs == 2
    zero = can.Message(arbitration_id=0x080, data=b"\x00", is_extended_id=False)
    assert node.handle(zero) == [] and node.rejected["range"] == 2


def test_node_sync_loss_faults_with_emcy_status_and_a_record():
    from canrig.dbc.codec import get_codec
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    tx = _tx()
    for k in range(5):
        node.handle(tx.sync(sync_counter(k)))
        node.handle(tx.torque(1, 1.0, sync_counter(k)))
    out = node.sync_lost(0.012)  # 12 ms at 1 kHz: 12 periods of silence after the last command
    assert _names(out) == ["EMCY_1", "STATUS_1"]
    code, register, counter, detail = get_codec()["EMCY_1"].decode(out[0].data)
    assert (code, register, counter, detail) == (0x8100, 0x11, sync_counter(4), 12)
    (fault,) = node.faults
    assert fault.to_json() == {
        "time_s": 0.004,
        "node": 1,
        "code": "0x8100",
        "reason": "sync_loss",
        "periods_to_zero_torque": pytest.approx(12.0),
    }
    assert node.drives[1].torque_nm == 0.0 and not node.any_enabled
    assert node.sync_lost(0.1) == []  # nothing enabled any more: nothing more to say


def test_node_bus_lost_faults_silently_and_metrics_hold_every_counter():
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    tx = _tx()
    node.handle(tx.sync(sync_counter(0)))
    node.handle(tx.torque(1, 30.0, sync_counter(0)))
    node.handle(tx.sync(sync_counter(1)))  # latched 30 Nm: clamped to 20, one saturation
    node.bus_lost("OSError: gone")
    (fault,) = node.faults
    assert (str(fault.reason), fault.detail, fault.code, fault.periods_to_zero_torque) == (
        "bus_lost",
        "OSError: gone",
        0x8100,
        0,
    )
    m = node.metrics()
    assert m["plant"] == "sea" and (m["syncs"], m["periods"], m["physics_steps"]) == (2, 1, 10)
    assert (m["late_commands"], m["missing_commands"], m["duplicate_syncs"], m["frames_ignored"]) == (0, 0, 0, 0)
    assert m["frames_received"] == {
        "CONTROLWORD_1": 3,
        "NMT": 1,
        "SYNC": 2,
        "TORQUE_COMMAND_1": 1,
    }
    assert m["frames_rejected"] == {} and m["saturations"] == {"1": 1}
    assert m["faults"] == [fault.to_json()]


def test_node_controller_heartbeat_feeds_every_watchdog():
    from canrig.dbc.canopen import NmtState

    node = _enabled_node()
    node.watchdogs[1].since_heartbeat = 42
    assert node.handle(_tx().heartbeat(NmtState.operational)) == []
    assert node.watchdogs[1].since_heartbeat == 0 and node.rx["HEARTBEAT_CONTROLLER"] == 1


def test_node_a_controlword_reports_a_change_only_when_operational():
    from canrig.dbc.canopen import NMT, Controlword

    node, tx = _node(), _tx()
    node.boot()
    assert node.handle(tx.controlword(1, int(Controlword.shutdown), 0)) == []  # pre-operational: silent
    node.handle(tx.nmt(NMT.start))
    assert _names(node.handle(tx.controlword(1, int(Controlword.switch_on), 0))) == ["STATUS_1"]
    assert node.handle(tx.controlword(1, int(Controlword.switch_on), 0)) == []  # no change, no status


def test_node_generic_integrator_is_the_plants_own():
    """A plant without its own unrolled RK4 is integrated by the generic one: the same numbers."""
    from canrig.dbc.e2e import sync_counter

    fast, generic = _enabled_node(), _enabled_node()
    generic.world.advance = None
    tx = _tx()
    for k in (0, 1, 2, 3, 5, 6):  # tick 4 skipped: two periods in one step
        for node in (fast, generic):
            node.handle(tx.sync(sync_counter(k)))
            node.handle(tx.torque(1, 3.0, sync_counter(k)))
    assert generic.x == pytest.approx(fast.x, rel=1e-12, abs=1e-15) and generic.x != [0.0] * 4
    assert generic.physics_steps == fast.physics_steps == 6 * 10


def test_node_counts_add_up_one_by_one():
    import can

    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    tx = _tx()
    foreign = can.Message(arbitration_id=0x5A5, data=b"\x01", is_extended_id=False)
    node.handle(foreign)
    node.handle(foreign)
    node.handle(can.Message(arbitration_id=0x201, data=b"\x00\x00", is_extended_id=False))
    node.handle(can.Message(arbitration_id=0x201, data=b"\x00\x00", is_extended_id=False))
    node.handle(tx.sync(sync_counter(0)))
    node.handle(tx.sync(sync_counter(239)))  # counter 240 is a valid counter
    node.handle(tx.sync(sync_counter(239)))
    node.handle(tx.sync(sync_counter(239)))
    node.handle(tx.torque(1, 1.0, sync_counter(5)))
    node.handle(tx.torque(1, 1.0, sync_counter(6)))
    bad = can.Message(arbitration_id=0x080, data=b"\xf1", is_extended_id=False)
    node.handle(bad)
    node.handle(bad)
    assert (node.ignored, node.rejected["dlc"], node.duplicate_syncs, node.late_commands) == (2, 2, 2, 2)
    assert node.rejected["range"] == 2 and node.periods == 239 and node.physics_steps == 2390


def test_node_perturbs_every_uncertain_parameter_by_the_seeded_spread():
    import random

    from canrig.rig_sim.config import RigParams, RigSetup

    node = canrig_node(
        RigSetup(plant="sea", rate_hz=1000.0, seed=7, rig=RigParams(param_spread=0.1), plant_params=SeaParams())
    )
    rng, nominal = random.Random(7), SeaParams()
    for field in SeaParams.UNCERTAIN:
        want = getattr(nominal, field) * (1.0 + 0.1 * rng.uniform(-1.0, 1.0))
        assert getattr(node.plant.params, field) == want, field
    assert node.plant.params.peak_torque_nm == 20.0  # not an uncertain parameter
    same = _node(param_spread=0.0)
    assert same.plant.params == SeaParams()


def test_node_command_timeout_record_and_capped_emcy_detail():
    from canrig.dbc.codec import get_codec
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    node.od[1].set(0x1400, 5, 2)  # the torque RPDO's deadline (CiA 301 event timer): 2 ms, 2 periods
    node._configure_pdos()
    tx = _tx()
    node.handle(tx.sync(sync_counter(0)))
    node.handle(tx.torque(1, 1.0, sync_counter(0)))
    node.handle(tx.sync(sync_counter(1)))  # latched: last valid command at period 1
    node.handle(tx.sync(sync_counter(2)))
    out = node.handle(tx.sync(sync_counter(3)))  # the 2nd SYNC without a command: fault
    assert _names(out)[:2] == ["EMCY_1", "STATUS_1"]
    (fault,) = node.faults
    assert (str(fault.reason), fault.code, fault.periods_to_zero_torque, fault.time_s) == (
        "command_timeout",
        0x8250,
        2,
        0.003,
    )
    assert node.drives[1].node_id == 1
    big = _enabled_node()
    big.handle(tx.sync(sync_counter(0)))
    (emcy, _status) = big.sync_lost(1e9)  # ~1e12 periods: the 32-bit detail word is capped
    assert get_codec()["EMCY_1"].decode(emcy.data)[3] == 0xFFFFFFFF


def test_node_sync_loss_sends_nothing_unless_operational():
    from canrig.dbc.canopen import NMT
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    node.handle(_tx().sync(sync_counter(0)))
    node.handle(_tx().nmt(NMT.stop))
    assert node.sync_lost(0.5) == [] and node.faults[0].reason.value == "sync_loss"


def test_node_enable_rearms_the_watchdog_and_reset_makes_new_drives():
    from canrig.dbc.canopen import NMT, Controlword
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    tx = _tx()
    for k in range(5):
        node.handle(tx.sync(sync_counter(k)))
        node.handle(tx.torque(1, 0.0, sync_counter(k)))
    node.handle(tx.controlword(1, int(Controlword.switch_on), 0))  # disable operation
    node.handle(tx.controlword(1, int(Controlword.enable_operation), 0))  # enabled again at period 4
    assert node.watchdogs[1].last_valid_period == 4 and node.watchdogs[1].since_command == 0
    node.handle(tx.controlword(1, int(Controlword.enable_operation), 0))  # no change: no re-arm
    node.handle(tx.nmt(NMT.reset_node, 0))
    drive = node.drives[1]
    assert drive.node_id == 1 and drive.peak_torque_nm == 20.0 and not drive.enabled


def test_arm_node_reports_each_joint_in_its_own_frame():
    from canrig.dbc.canopen import NMT, Controlword
    from canrig.dbc.codec import get_codec
    from canrig.dbc.e2e import sync_counter
    from canrig.firmware_py.encode import CommandFrames
    from canrig.rig_sim.config import RigParams, RigSetup

    node = canrig_node(RigSetup(plant="arm2", rate_hz=1000.0, seed=0, rig=RigParams(), plant_params=Arm2Params()))
    tx = CommandFrames((1, 2))
    node.boot()
    node.handle(tx.nmt(NMT.start))
    node.x = [0.5, -0.25, 0.0, 0.0]  # joint 1 at +0.5 rad, joint 2 at -0.25 rad
    out = node.handle(tx.sync(sync_counter(0)))
    frames = {get_codec().by_id[m.arbitration_id].name: m for m in out}
    pos1 = get_codec()["JOINT_POSITION_1"].decode(frames["JOINT_POSITION_1"].data)
    pos2 = get_codec()["JOINT_POSITION_2"].decode(frames["JOINT_POSITION_2"].data)
    assert pos1 == (math.floor(0.5 * 131072 / (2 * math.pi)), 1)
    assert pos2 == (math.floor(-0.25 * 131072 / (2 * math.pi)) % 131072, 1)
    assert _names(out)[-2:] == ["JOINT_POSITION_1", "JOINT_POSITION_2"]
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        node.handle(tx.controlword(2, int(cw), 0))
    assert node.drives[2].enabled and not node.drives[1].enabled
