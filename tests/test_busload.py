"""The worst-case bus load, against a hand computation, and the DBC schedule against the rig's traffic."""

from __future__ import annotations

import math

import pytest

from canrig.dbc.busload import bus_load, config_overrides, frame_bits_worst_case
from canrig.dbc.errors import ContractError
from canrig.dbc.schedule import cyclic_schedule, every_syncs, plant_messages, plants
from canrig.firmware_py.config import ControllerParams
from canrig.rig_sim.config import RigParams

# 47 + 8n + floor((34 + 8n - 1) / 4), by hand: n=0: 47+0+8, n=1: 55+10, n=4: 79+16, n=5: 87+18, n=8: 111+24
BITS = [55, 65, 75, 85, 95, 105, 115, 125, 135]


def test_worst_case_frame_bits():
    assert [frame_bits_worst_case(n) for n in range(9)] == BITS
    with pytest.raises(ValueError, match=r"0\.\.8"):
        frame_bits_worst_case(9)


def test_plants_and_their_cyclic_frames_come_from_the_dbc():
    assert plants() == ("arm2", "sea")
    assert {(m.name, m.every_syncs) for m in cyclic_schedule("sea")} == {
        ("SYNC", 1),
        ("ENCODERS_1", 1),
        ("TORQUE_COMMAND_1", 1),
        ("STATUS_1", 10),
        ("HEARTBEAT_1", 100),
        ("HEARTBEAT_CONTROLLER", 100),
    }
    assert {(m.name, m.every_syncs) for m in cyclic_schedule("arm2")} == {
        ("SYNC", 1),
        ("JOINT_POSITION_1", 1),
        ("JOINT_POSITION_2", 1),
        ("TORQUE_COMMAND_1", 1),
        ("TORQUE_COMMAND_2", 1),
        ("STATUS_1", 10),
        ("STATUS_2", 10),
        ("HEARTBEAT_1", 100),
        ("HEARTBEAT_2", 100),
        ("HEARTBEAT_CONTROLLER", 100),
    }
    events = {m.name for m in plant_messages("sea") if m.every_syncs == 0}
    assert events == {"NMT", "EMCY_1", "CONTROLWORD_1", "SDO_REQUEST_1", "SDO_RESPONSE_1"}


def test_sea_load_by_hand():
    # per tick SYNC (1 byte) 65 + ENCODERS (8) 135 + TORQUE_COMMAND (4) 95 = 295 bits,
    # + STATUS (8) 135 / 10 + 2 heartbeats (1) 2 * 65 / 100 = 309.8 bits -> 30.98 % of 1000 bits
    load = bus_load("sea", rate_hz=1000, bitrate=1_000_000)
    assert load.hyperperiod_ticks == 100
    assert load.bits_per_tick == pytest.approx(309.8, rel=1e-12)
    assert load.load_pct == pytest.approx(30.98, rel=1e-12)
    assert load.peak_tick_bits == 295 + 135 + 2 * 65
    assert load.load_pct <= 35.0


def test_arm2_load_by_hand():
    # SYNC 65 + 2 x JOINT_POSITION (5 bytes) 105 + 2 x TORQUE_COMMAND 95 = 465 bits,
    # + 2 statuses 2 * 135 / 10 + 3 heartbeats 3 * 65 / 100 = 493.95 bits -> 49.395 %
    load = bus_load("arm2")
    assert load.bits_per_tick == pytest.approx(493.95, rel=1e-12)
    assert load.load_pct == pytest.approx(49.395, rel=1e-12)
    assert load.peak_tick_bits == 465 + 2 * 135 + 3 * 65
    assert load.load_pct <= 50.0


def test_load_scales_with_rate_and_bitrate():
    base = bus_load("sea").load_pct
    assert bus_load("sea", bitrate=500_000).load_pct == pytest.approx(2 * base)
    assert bus_load("sea", rate_hz=500).load_pct == pytest.approx(base / 2)


def test_a_configuration_overrides_the_schedule():
    over = config_overrides("sea", status_every=1, heartbeat_every=50, controller_heartbeat_every=25)
    assert over == {"STATUS_1": 1, "HEARTBEAT_1": 50, "HEARTBEAT_CONTROLLER": 25}
    load = bus_load("sea", every=over)
    assert load.hyperperiod_ticks == math.lcm(1, 50, 25)
    assert load.bits_per_tick == pytest.approx(295 + 135 + 65 / 50 + 65 / 25)


def test_bad_requests_are_named():
    with pytest.raises(ContractError, match=r"plant 'arm3'.*arm2, sea"):
        bus_load("arm3")
    with pytest.raises(ValueError, match="ENCODERS_2"):
        bus_load("sea", every={"ENCODERS_2": 1})
    with pytest.raises(ValueError, match="must be > 0"):
        bus_load("sea", rate_hz=0)


def test_rig_and_controller_defaults_are_the_dbc_schedule():
    assert RigParams().status_every == every_syncs("STATUS_1") == every_syncs("STATUS_2") == 10
    assert RigParams().heartbeat_every == every_syncs("HEARTBEAT_1") == every_syncs("HEARTBEAT_2") == 100
    assert ControllerParams().heartbeat_every == every_syncs("HEARTBEAT_CONTROLLER") == 100
    with pytest.raises(ContractError, match="no message named 'STATUS_9'"):
        every_syncs("STATUS_9")


def test_the_sea_rig_sends_what_the_schedule_says(sea_run):
    """Every frame of a real run is on the sea bus; cyclic ones as often as declared, plus events."""
    per_message = sea_run.metrics["trace"]["per_message"]
    ticks = sea_run.metrics["ticks"]
    on_bus = {m.name: m for m in plant_messages("sea")}
    assert set(per_message) <= set(on_bus)
    for m in cyclic_schedule("sea"):
        due = math.ceil(ticks / m.every_syncs)  # ticks k = 0.. with k % every == 0
        # extras are events: boot-up heartbeat, statuses of the enable sequence
        assert due <= per_message[m.name] <= due + 8, (m.name, per_message[m.name], due)
