"""The rig node follows the timing contract exactly (docs/timing.md, 'One tick')."""

from __future__ import annotations

import can
import pytest
from helpers import canrig_node

from canrig.dbc.canopen import NMT, Controlword
from canrig.dbc.codec import get_codec
from canrig.dbc.e2e import sync_counter
from canrig.firmware_py.encode import CommandFrames
from canrig.rig_sim.config import RigParams, RigSetup
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.objects import store_profile
from canrig.rig_sim.plants.sea import SeaParams

TX = CommandFrames((1,))
CODEC = get_codec()


def make_node(**rig) -> RigNode:
    return canrig_node(RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(**rig), plant_params=SeaParams()))


def enabled_node(**rig) -> RigNode:
    node = make_node(**rig)
    node.boot()
    assert len(node.handle(TX.nmt(NMT.start))) == 1  # status on entering operational
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        assert len(node.handle(TX.controlword(1, int(cw), 0))) == 1
    assert node.drives[1].enabled
    return node


def names(frames):
    return [CODEC.by_id[m.arbitration_id].name for m in frames]


def test_physics_advances_only_on_sync():
    node = enabled_node()
    node.handle(TX.sync(sync_counter(0)))
    node.handle(TX.torque(1, 10.0, sync_counter(0)))
    x = list(node.x)
    for _ in range(5):
        node.handle(TX.torque(1, 10.0, sync_counter(0)))
    assert node.x == x and node.physics_steps == 0
    node.handle(TX.sync(sync_counter(1)))
    assert node.physics_steps == 10


def test_command_takes_effect_at_the_next_sync():
    node = enabled_node()
    node.handle(TX.sync(sync_counter(0)))  # t = 0, sample
    node.handle(TX.torque(1, 5.0, sync_counter(0)))  # command 0 answers SYNC 0
    assert node.drives[1].torque_nm == 0.0
    node.handle(TX.sync(sync_counter(1)))  # physics [0, T] with 0 Nm, then latch 5 Nm
    assert node.x == [0.0, 0.0, 0.0, 0.0]
    assert node.drives[1].torque_nm == 5.0
    node.handle(TX.torque(1, 5.0, sync_counter(1)))
    node.handle(TX.sync(sync_counter(2)))  # physics [T, 2T] with 5 Nm
    assert node.x[2] > 0.0 and node.x[3] > 0.0
    assert node.t == pytest.approx(0.002)


def test_late_command_is_counted_and_dropped():
    node = enabled_node()
    node.handle(TX.sync(sync_counter(0)))
    node.handle(TX.sync(sync_counter(1)))
    node.handle(TX.torque(1, 7.0, sync_counter(0)))  # answers SYNC 0 but arrives after SYNC 1
    node.handle(TX.sync(sync_counter(2)))
    assert node.late_commands == 1
    assert node.drives[1].torque_nm == 0.0
    assert node.missing_commands == 2


def test_tick_burst_ends_with_the_encoder_frame():
    node = enabled_node(status_every=1, heartbeat_every=1)
    out = node.handle(TX.sync(sync_counter(0)))
    assert names(out) == ["STATUS_1", "HEARTBEAT_1", "ENCODERS_1"]
    assert CODEC["ENCODERS_1"].decode(out[-1].data)[-1] == sync_counter(0)


def test_no_pdos_before_nmt_start():
    node = make_node()
    node.boot()
    assert node.handle(TX.sync(sync_counter(0))) == []
    assert node.syncs == 1


def test_duplicate_sync_ignored():
    node = enabled_node()
    node.handle(TX.sync(sync_counter(0)))
    node.handle(TX.sync(sync_counter(1)))
    assert node.handle(TX.sync(sync_counter(1))) == []
    assert node.duplicate_syncs == 1 and node.periods == 1


def test_lost_sync_integrates_the_elapsed_periods():
    node = enabled_node()
    node.handle(TX.sync(sync_counter(0)))
    node.handle(TX.sync(sync_counter(3)))
    assert node.periods == 3 and node.physics_steps == 30


@pytest.mark.parametrize("first", [0, 9])
@pytest.mark.parametrize("command", [NMT.reset_communication, NMT.reset_node, NMT.enter_pre_operational])
def test_a_new_masters_sync_counter_restarts_one_period_on(command, first):
    """A second master (after an NMT reset, or pre-operational and start again) starts its SYNC
    counter at 1 (CiA 301), or wherever it likes. The drive takes that first SYNC as one period, not
    as the 236 periods from counter 5 round to 1, which would integrate a quarter of a second of
    physics at once."""
    node = enabled_node()
    for k in range(5):
        node.handle(TX.sync(sync_counter(k)))
    assert node.periods == 4
    node.handle(TX.nmt(command))
    store_profile(node)  # a reset restores the stock mapping; the bring-up writes canrig's again
    node.handle(TX.nmt(NMT.start))
    node.handle(TX.sync(sync_counter(first)))
    node.handle(TX.sync(sync_counter(first + 1)))
    assert node.periods == 6 and node.physics_steps == 60


@pytest.mark.parametrize(
    "msg,reason",
    [
        (can.Message(arbitration_id=0x201, data=b"\x00\x00\x01\x00", is_extended_id=False), "crc"),
        (can.Message(arbitration_id=0x201, data=b"\x00\x00", is_extended_id=False), "dlc"),
        (can.Message(arbitration_id=0x080, data=b"\x01\x02", is_extended_id=False), "dlc"),
        (can.Message(arbitration_id=0x201, is_remote_frame=True, dlc=4, is_extended_id=False), "remote"),
        (can.Message(arbitration_id=0x18FF0001, data=b"\x00", is_extended_id=True), "extended_id"),
        (can.Message(is_error_frame=True), "error_frame"),
    ],
)
def test_malformed_frames_are_counted_and_rejected(msg, reason):
    node = enabled_node()
    out = node.handle(msg)
    assert node.rejected[reason] == 1
    if msg.arbitration_id == 0x201 and reason in ("crc", "dlc"):  # a received PDO dropped: EMCY (CiA 301)
        (emcy,) = out
        code = 0x8210 if reason == "dlc" else 0xFF01
        assert emcy.arbitration_id == 0x81 and int.from_bytes(emcy.data[:2], "little") == code
    else:
        assert out == []


def test_unknown_ids_are_ignored():
    node = enabled_node()
    assert node.handle(can.Message(arbitration_id=0x5A5, data=b"\x01", is_extended_id=False)) == []
    assert sum(node.rejected.values()) == 0


def _noisy_feedback(seed):
    node = canrig_node(
        RigSetup(
            plant="sea", rate_hz=1000.0, seed=seed, rig=RigParams(encoder_noise_counts=3.0), plant_params=SeaParams()
        )
    )
    node.boot()
    node.handle(TX.nmt(NMT.start))
    out = []
    for k in range(50):
        out.append(bytes(node.handle(TX.sync(sync_counter(k)))[-1].data))
    return out


def test_same_seed_same_noise_different_seed_different_noise():
    assert _noisy_feedback(1) == _noisy_feedback(1)
    assert _noisy_feedback(1) != _noisy_feedback(2)


def test_param_spread_is_seeded():
    def plant(seed):
        return canrig_node(
            RigSetup(plant="sea", rate_hz=1000.0, seed=seed, rig=RigParams(param_spread=0.2), plant_params=SeaParams())
        ).plant.params

    assert plant(3) == plant(3)
    assert plant(3) != plant(4)
    assert plant(3).link_counts_per_rev == 65_536


def test_reset_communication_forgets_the_masters_setup():
    """The bus configures the drive; NMT reset communication restores its power-on setup (the
    lockstep flag included, so a real-time master after a lockstep one gets wall-time watchdogs)."""
    node = make_node()
    write = lambda index, sub, value, size: node.handle(  # noqa: E731
        can.Message(
            arbitration_id=0x601,
            data=bytes([0x23 | (4 - size) << 2, index & 0xFF, index >> 8, sub]) + value.to_bytes(4, "little"),
            is_extended_id=False,
        )
    )
    (reply,) = write(0x1006, 0, 2000, 4)
    assert reply.arbitration_id == 0x581 and reply.data[0] == 0x60
    write(0x2F10, 0, 1, 1)
    assert node.period_s == 0.002 and node.timing.lockstep and node.sync_timeout_s == 2.0
    boot = node.handle(can.Message(arbitration_id=0, data=[0x82, 0], is_extended_id=False))
    assert [m.arbitration_id for m in boot] == [0x701]
    assert node.period_s == 0.001 and not node.timing.lockstep
    assert node.sync_timeout_s == pytest.approx(0.009)  # 9 cycle periods of 1 ms
