"""Tests written to kill the mutants of ``rig_sim.plants.sea`` and ``rig_sim.node`` the rest of the
suite let live (``make mutate``, docs/testing.md, "Mutation testing").

Each pins down a behaviour of the SEA plant or of the rig node that a surviving mutant changed
without any test noticing: the plant's initial state and encoder angles, node guarding, a SYNC
without counter, the SDO server's side effects (controlword, rig-wide objects, error history,
limits, locked cycle period, abort of a request canopen cannot serve), the watchdogs' re-arming,
the heartbeat consumer in lockstep only, and what the NMT resets keep. The SDO frames are built by
hand (CiA 301 expedited transfers), and expected values are derived in the comments. Mutants no
input can tell apart from the original are listed as equivalent in docs/testing.md instead.
"""

from __future__ import annotations

import dataclasses
import math
import random

import can
import pytest
from helpers import canrig_node

import canrig.rig_sim.world as rig_world
from canrig.dbc.canopen import NMT, Controlword, NmtState, PowerState
from canrig.dbc.codec import get_codec
from canrig.dbc.drive_od import ABORT
from canrig.dbc.e2e import sync_counter
from canrig.firmware_py.encode import CommandFrames
from canrig.rig_sim.config import RigParams, RigSetup
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.plants import make_plant
from canrig.rig_sim.plants.arm2 import Arm2Params
from canrig.rig_sim.plants.sea import SeaParams, SeaPlant

TX = CommandFrames((1,))
CODEC = get_codec()


def _setup(plant="sea", params=None, seed=0, **rig) -> RigSetup:
    params = params if params is not None else (SeaParams() if plant == "sea" else Arm2Params())
    return RigSetup(plant=plant, rate_hz=1000.0, seed=seed, rig=RigParams(**rig), plant_params=params)


def _enabled(node: RigNode) -> RigNode:
    node.boot()
    node.handle(TX.nmt(NMT.start))
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        node.handle(TX.controlword(1, int(cw), 0))
    assert node.drives[1].enabled
    return node


def _names(frames):
    return [CODEC.by_id[m.arbitration_id].name for m in frames]


def _sdo(node: RigNode, data, node_id: int = 1) -> list[can.Message]:
    return node.handle(can.Message(arbitration_id=0x600 + node_id, data=bytes(data), is_extended_id=False))


def _write(node: RigNode, index: int, sub: int, value: int, size: int, node_id: int = 1) -> list[can.Message]:
    """Expedited download (CiA 301): command 0x23 | n << 2, n = 4 - size unused bytes."""
    return _sdo(node, [0x23 | (4 - size) << 2, index & 0xFF, index >> 8, sub, *value.to_bytes(4, "little")], node_id)


def _write_ok(node: RigNode, index: int, sub: int, value: int, size: int, node_id: int = 1) -> list[can.Message]:
    """A download the drive accepts: its first reply is the confirmation 0x60 naming the object."""
    out = _write(node, index, sub, value, size, node_id)
    assert out[0].arbitration_id == 0x580 + node_id
    assert bytes(out[0].data) == bytes([0x60, index & 0xFF, index >> 8, sub, 0, 0, 0, 0])
    return out[1:]


def _read(node: RigNode, index: int, sub: int = 0, node_id: int = 1) -> int:
    """Expedited upload (CiA 301): request 0x40; the reply 0x43 | n << 2 holds 4 - n data bytes."""
    (reply,) = _sdo(node, [0x40, index & 0xFF, index >> 8, sub, 0, 0, 0, 0], node_id)
    cmd = reply.data[0]
    assert reply.arbitration_id == 0x580 + node_id and cmd & 0xF3 == 0x43, bytes(reply.data).hex()
    return int.from_bytes(bytes(reply.data[4 : 8 - (cmd >> 2 & 3)]), "little")


# -- the SEA plant -------------------------------------------------------------------------------------
def test_sea_starts_at_rest_hanging():
    plant = SeaPlant()
    x0 = plant.initial_state()
    assert x0 == [0.0, 0.0, 0.0, 0.0]  # q = q' = theta = theta' = 0
    # an equilibrium: spring K (0 - 0) = 0, gravity G sin 0 = 0, friction b 0 + Fc tanh 0 = 0
    assert plant.derivatives(0.0, x0, [0.0]) == [0.0, 0.0, 0.0, 0.0]
    assert plant.energy(x0) == 0.0


def test_sea_encoders_see_the_motor_angle_then_the_link_angle():
    x = [0.1, 0.2, 0.3, 0.4]  # q, q', theta, theta': four different values
    assert SeaPlant().sensor_angles(x) == ((0.3, 0.1),)  # node 1: (theta for the motor encoder, q for the link)


# -- construction: parameters, integrator, power-on values -------------------------------------------
def test_node_without_spread_leaves_the_seeded_rng_to_the_encoder_noise():
    node = canrig_node(_setup(seed=5, encoder_noise_counts=3.0))  # param_spread 0: the nominal plant
    node.boot()
    node.handle(TX.nmt(NMT.start))
    motor, load, counter = CODEC["ENCODERS_1"].decode(node.handle(TX.sync(sync_counter(0)))[-1].data)
    # nothing drew from the seed before this first sample: its noise is the seed's first two
    # Gaussian draws, motor encoder first; at angle 0 the counts are floor(0 + noise)
    rng = random.Random(5)
    assert motor == math.floor(rng.gauss(0.0, 3.0))
    assert load == math.floor(rng.gauss(0.0, 3.0)) % 65536
    assert counter == 1


#: The SEA's parameters without the ``UNCERTAIN`` list: a plant that names no uncertain field.
_PlainSeaParams = dataclasses.make_dataclass(
    "_PlainSeaParams", [(f.name, f.type, f.default) for f in dataclasses.fields(SeaParams)], frozen=True
)


def test_node_perturbs_nothing_of_a_plant_that_names_no_uncertain_field():
    assert not hasattr(_PlainSeaParams, "UNCERTAIN")
    node = canrig_node(_setup(params=_PlainSeaParams(), param_spread=0.5))
    assert node.plant.params == _PlainSeaParams()  # no field to scale: the nominal values


class _WithoutRk4:
    """A plant without an unrolled ``advance`` of its own (every other attribute: the wrapped one's)."""

    def __init__(self, plant) -> None:
        self._plant = plant

    def __getattr__(self, name):
        if name == "advance":
            raise AttributeError(name)
        return getattr(self._plant, name)


def _step_three_newton_metres(node: RigNode) -> None:
    for k in range(3):  # 0 Nm over [0, T] (latched at SYNC 0: none yet), then 3 Nm over [T, 2T]
        node.handle(TX.sync(sync_counter(k)))
        node.handle(TX.torque(1, 3.0, sync_counter(k)))


def test_node_integrates_a_plant_without_its_own_rk4_with_the_generic_one(monkeypatch):
    fast = _enabled(canrig_node(_setup()))
    monkeypatch.setattr(rig_world, "make_plant", lambda name, params: _WithoutRk4(make_plant(name, params)))
    generic = _enabled(canrig_node(_setup()))
    assert generic.world.advance is None and fast.world.advance is not None
    for node in (fast, generic):
        _step_three_newton_metres(node)
    assert generic.x == pytest.approx(fast.x, rel=1e-12, abs=1e-15) and generic.x[3] > 0.0


def test_node_steps_a_plant_with_its_own_rk4_not_the_generic_one(monkeypatch):
    def generic(*args):
        raise AssertionError("the generic integrator was used")

    monkeypatch.setattr(rig_world, "integrate", generic)
    node = _enabled(canrig_node(_setup()))
    _step_three_newton_metres(node)
    # from rest with 0 Nm the state stays exactly 0; then one period of 3 Nm in 10 sub-steps
    assert node.x == SeaPlant().advance([0.0] * 4, [3.0], 0.001, 10)


def test_node_integrates_the_configured_substeps():
    node = _enabled(canrig_node(_setup(substeps=4)))  # not 0: the plant's default (10 at 1 kHz) is not used
    _step_three_newton_metres(node)
    assert node.physics_steps == 2 * 4
    assert node.x == SeaPlant().advance([0.0] * 4, [3.0], 0.001, 4)


def test_node_powers_on_with_no_error_and_encoders_at_zero():
    node = canrig_node(_setup())
    assert _read(node, 0x1001) == 0  # error register: nothing happened yet
    # before the first SYNC the encoders report the rest position, angle 0: 0 counts each
    assert _read(node, 0x6064) == 0  # motor encoder
    assert _read(node, 0x2F03) == 0  # link encoder, 16 bit


def test_a_locked_cycle_period_refuses_any_other():
    node = canrig_node(_setup(), locked_period_us=1000)
    (abort,) = _write(node, 0x1006, 0, 2000, 4)
    # abort (0x80) naming 0x1006:00, code "value range exceeded" 0x06090030 little-endian
    assert bytes(abort.data) == bytes([0x80, 0x06, 0x10, 0x00]) + ABORT.RANGE.to_bytes(4, "little")
    assert node.period_s == 0.001
    assert _write_ok(node, 0x1006, 0, 1000, 4) == []  # the locked value itself is accepted


# -- frames the node answers -------------------------------------------------------------------------
def test_node_guarding_answers_the_state_with_a_toggling_bit():
    node = canrig_node(_setup())
    node.boot()
    guard = can.Message(arbitration_id=0x701, is_remote_frame=True, dlc=1, is_extended_id=False)
    replies = [node.handle(guard)]  # pre-operational 0x7F, toggle bit 7 clear in the first reply
    node.handle(TX.nmt(NMT.stop))
    replies += [node.handle(guard) for _ in range(3)]  # stopped 0x04, toggle set, clear, set
    assert [[bytes(m.data) for m in r] for r in replies] == [[b"\x7f"], [b"\x84"], [b"\x04"], [b"\x84"]]
    for (reply,) in replies:
        assert reply.arbitration_id == 0x701 and reply.is_extended_id is False and not reply.is_remote_frame
    assert node.rx["NODE_GUARDING_1"] == 4 and node.metrics()["frames_received"]["NODE_GUARDING_1"] == 4
    # a remote frame for a node the rig does not have, and a data frame on 0x701: other traffic
    assert node.handle(can.Message(arbitration_id=0x702, is_remote_frame=True, dlc=1, is_extended_id=False)) == []
    assert node.handle(can.Message(arbitration_id=0x701, data=b"\x05", is_extended_id=False)) == []
    assert node.ignored == 2 and node.rx["NODE_GUARDING_1"] == 4


def test_an_sdo_request_canopen_cannot_serve_is_aborted_naming_its_bytes():
    node = canrig_node(_setup())
    # an upload segment request (0x60) with no transfer under way
    (abort,) = _sdo(node, [0x60, 0x12, 0x34, 0x56, 0, 0, 0, 0])
    # CiA 301 abort 0x80, bytes 1-3 of the request, general error 0x08000000 little-endian
    assert abort.arbitration_id == 0x581 and abort.is_extended_id is False
    assert bytes(abort.data) == bytes([0x80, 0x12, 0x34, 0x56, 0x00, 0x00, 0x00, 0x08])


def test_a_sync_without_counter_is_the_next_one():
    node = _enabled(canrig_node(_setup()))
    bare = can.Message(arbitration_id=0x080, data=b"", is_extended_id=False)  # 0x1019 = 0: no counter
    first = node.handle(bare)  # after none: counter 0 % 240 + 1 = 1
    assert (node.last_counter, node.syncs, node.periods) == (1, 1, 0)
    assert CODEC["ENCODERS_1"].decode(first[-1].data)[-1] == 1
    second = node.handle(bare)  # counter 2, one period later
    assert (node.last_counter, node.syncs, node.periods, node.physics_steps) == (2, 2, 1, 10)
    assert CODEC["ENCODERS_1"].decode(second[-1].data)[-1] == 2
    wrap = _enabled(canrig_node(_setup()))
    wrap.handle(TX.sync(240))
    wrap.handle(bare)  # after 240: 240 % 240 + 1 = 1, one period later
    assert (wrap.last_counter, wrap.periods) == (1, 1)


def test_an_unknown_nmt_command_is_counted_and_changes_nothing():
    node = canrig_node(_setup())
    node.boot()
    unknown = can.Message(arbitration_id=0x000, data=b"\x03\x00", is_extended_id=False)  # no NMT command 3
    assert node.handle(unknown) == [] and node.handle(unknown) == []
    assert node.rejected == {"range": 2} and node.nmt_state is NmtState.pre_operational


def test_a_feedback_tpdo_goes_out_at_its_transmission_type():
    node = canrig_node(_setup())
    node.boot()
    assert _write_ok(node, 0x1800, 2, 2, 1) == []  # TPDO1 (ENCODERS_1): every 2nd SYNC
    node.handle(TX.nmt(NMT.start))
    sent = ["ENCODERS_1" in _names(node.handle(TX.sync(sync_counter(k)))) for k in range(5)]
    assert sent == [True, False, True, False, True]  # k = 0, 2, 4


# -- the SDO server's side effects -------------------------------------------------------------------
def test_a_controlword_written_over_sdo_acts_and_reports_the_status():
    node = canrig_node(_setup())
    node.boot()
    node.handle(TX.nmt(NMT.start))
    out = _write_ok(node, 0x6040, 0, int(Controlword.shutdown), 2)
    assert node.drives[1].state is PowerState.READY_TO_SWITCH_ON  # CiA 402 transition 2
    assert _names(out) == ["STATUS_1"]
    assert CODEC["STATUS_1"].decode(out[0].data)[0] == node.drives[1].statusword


def test_rig_wide_objects_are_one_value_for_every_node_and_others_are_not():
    node = canrig_node(_setup(plant="arm2"))
    assert _write_ok(node, 0x1006, 0, 2000, 4, node_id=2) == []  # to node 2
    assert _read(node, 0x1006, node_id=1) == 2000  # node 1 holds it too
    assert node.period_s == 0.002  # and the rig integrates 2 ms per SYNC
    assert _write_ok(node, 0x6072, 0, 500, 2, node_id=2) == []  # max torque: one drive's own
    assert _read(node, 0x6072, node_id=1) == 32767 and _read(node, 0x6072, node_id=2) == 500


def test_writing_zero_to_0x1003_0_clears_the_error_history_and_nothing_else_does():
    node = _enabled(canrig_node(_setup()))
    node.bus_lost("gone")
    assert (_read(node, 0x1003, 0), _read(node, 0x1003, 1)) == (1, 0x8100)  # one error, SYNC timeout code
    _write_ok(node, 0x6072, 0, 32767, 2)  # another object's subindex 0
    assert _read(node, 0x1003, 0) == 1
    _write_ok(node, 0x1003, 0, 0, 1)
    assert _read(node, 0x1003, 0) == 0 and node.error_history[1] == []


def test_max_torque_limits_the_drive_below_its_peak():
    node = _enabled(canrig_node(_setup()))
    _write_ok(node, 0x6072, 0, 1000, 2)  # 1000 permille of the rated 0x6076 = 10000 mNm: 10 Nm
    assert node.drives[1].peak_torque_nm == 10.0  # below the plant's 20 Nm
    node.handle(TX.sync(sync_counter(0)))
    assert node.handle(TX.torque(1, 15.0, sync_counter(0))) == []  # a command is answered by nothing
    node.handle(TX.sync(sync_counter(1)))
    assert (node.drives[1].torque_nm, node.drives[1].saturations) == (10.0, 1)


def test_a_reset_communication_keeps_the_device_objects_and_a_reset_node_restores_them():
    node = _enabled(canrig_node(_setup()))
    _write_ok(node, 0x6072, 0, 1000, 2)  # 10 Nm (above)
    node.bus_lost("gone")
    assert node.error_register[1] == 0x11
    node.handle(TX.nmt(NMT.reset_communication))
    assert node.error_register[1] == 0  # new drives, no error
    assert _read(node, 0x6072) == 1000 and node.drives[1].peak_torque_nm == 10.0  # 0x6072 >= 0x2000: kept
    node.handle(TX.nmt(NMT.reset_node))
    assert _read(node, 0x6072) == 32767 and node.drives[1].peak_torque_nm == 20.0  # the EDS default again
    node.handle(TX.nmt(NMT.start))
    out = node.handle(TX.sync(sync_counter(0)))
    # the stock mapping again: TPDO2 (0x281) carries position (32 bit) and torque (16 bit) on SYNC,
    # TPDO1 (0x181) the statusword on change only
    assert [(m.arbitration_id, len(m.data)) for m in out] == [(0x701, 1), (0x281, 6)]  # heartbeat first


# -- watchdogs and the error register ----------------------------------------------------------------
def _sync_without_command(node: RigNode, k: int) -> None:
    node.handle(TX.sync(sync_counter(k)))


def test_only_entering_operation_enabled_rearms_the_command_watchdog():
    again = _enabled(canrig_node(_setup()))  # command timeout: 3 SYNCs
    for k in range(3):  # SYNC 0 starts the count; SYNCs 1 and 2 without command: 2 of 3
        _sync_without_command(again, k)
    again.handle(TX.controlword(1, int(Controlword.enable_operation), 0))  # already enabled: no change
    _sync_without_command(again, 3)  # the 3rd: fault, 3 periods after the enable at period 0
    ((reason, periods, time_s),) = [(str(f.reason), f.periods_to_zero_torque, f.time_s) for f in again.faults]
    assert (reason, periods, time_s) == ("command_timeout", 3, 0.003)

    rearmed = _enabled(canrig_node(_setup()))
    for k in range(3):
        _sync_without_command(rearmed, k)
    rearmed.handle(TX.controlword(1, int(Controlword.switch_on), 0))  # disable operation
    rearmed.handle(TX.controlword(1, int(Controlword.enable_operation), 0))  # enabled again at period 2
    for k in (3, 4):
        _sync_without_command(rearmed, k)  # 1, then 2 of 3
    assert rearmed.faults == []
    _sync_without_command(rearmed, 5)
    (fault,) = rearmed.faults
    assert (str(fault.reason), fault.periods_to_zero_torque, fault.time_s) == ("command_timeout", 3, 0.005)


def test_the_error_register_is_cleared_by_a_fault_reset_only():
    node = _enabled(canrig_node(_setup()))
    assert node.error_register[1] == 0 and _read(node, 0x1001) == 0  # controlwords without a fault
    for k in range(4):
        _sync_without_command(node, k)  # command timeout at SYNC 3
    assert node.drives[1].state is PowerState.FAULT
    assert node.error_register[1] == 0x11 and _read(node, 0x1001) == 0x11  # generic + communication
    node.handle(TX.controlword(1, int(Controlword.shutdown), 0))  # no fault reset: still faulted
    assert node.error_register[1] == 0x11
    node.handle(TX.controlword(1, int(Controlword.fault_reset), 0))
    assert node.drives[1].state is PowerState.SWITCH_ON_DISABLED
    assert node.error_register[1] == 0 and _read(node, 0x1001) == 0


def test_the_heartbeat_consumer_counts_syncs_in_lockstep_only():
    # 0x1016 at power-on: 2 SYNCs x 1 ms = 2 ms, i.e. 2 SYNC periods in lockstep
    realtime = _enabled(canrig_node(_setup(heartbeat_timeout_syncs=2)))  # 0x2F10 = 0: the I/O layer's wall clock
    assert realtime.watchdogs[1].heartbeat_timeout == 0
    for k in range(6):
        realtime.handle(TX.sync(sync_counter(k)))
        realtime.handle(TX.torque(1, 0.0, sync_counter(k)))
    assert realtime.faults == []

    lockstep = canrig_node(_setup(heartbeat_timeout_syncs=2))
    lockstep.boot()
    _write_ok(lockstep, 0x2F10, 0, 1, 1)
    lockstep = _enabled(lockstep)
    assert lockstep.watchdogs[1].heartbeat_timeout == 2
    for k in range(4):  # SYNCs 1, 2, 3 without a controller heartbeat: 3 > 2 at SYNC 3
        lockstep.handle(TX.sync(sync_counter(k)))
        lockstep.handle(TX.torque(1, 0.0, sync_counter(k)))
    (fault,) = lockstep.faults
    assert (str(fault.reason), fault.time_s, fault.periods_to_zero_torque) == ("heartbeat_lost", 0.003, 0)
