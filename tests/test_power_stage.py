"""The drive's power stage (rig_sim/power.py): Copley's current limits with I²t foldback, the
current rate limit, the current-loop lag, statusword bit 11 and 0x6077, on a rig driven by frames
and configured over SDO as a master would."""

from __future__ import annotations

import math

import can
import pytest
from helpers import canrig_node

from canrig.dbc.canopen import NMT, Controlword, StatusBits
from canrig.dbc.codec import get_codec
from canrig.dbc.e2e import sync_counter
from canrig.firmware_py.encode import CommandFrames
from canrig.rig_sim.config import RigParams, RigSetup, rig_setup_from_doc
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.plants.arm2 import Arm2Params
from canrig.rig_sim.plants.sea import SeaParams
from canrig.rig_sim.power import PowerParams, PowerStage, StageRating
from canrig.runtime.configfile import ConfigError

TX = CommandFrames((1,))
CODEC = get_codec()
PERIOD_S = 0.001
LIMIT = int(StatusBits.INTERNAL_LIMIT_ACTIVE)


def sdo_write(node: RigNode, n: int, index: int, sub: int, value: int, size: int) -> None:
    """An expedited SDO download, answered without an abort."""
    command = {1: 0x2F, 2: 0x2B, 4: 0x23}[size]
    data = bytes([command, index & 0xFF, index >> 8, sub]) + value.to_bytes(size, "little", signed=value < 0)
    out = node.handle(can.Message(arbitration_id=0x600 + n, data=data.ljust(8, b"\0"), is_extended_id=False))
    assert out and out[0].data[0] == 0x60, f"0x{index:04X}:{sub} = {value}: {bytes(out[0].data).hex()}"


def sdo_read(node: RigNode, n: int, index: int, sub: int = 0) -> int:
    data = bytes([0x40, index & 0xFF, index >> 8, sub, 0, 0, 0, 0])
    out = node.handle(can.Message(arbitration_id=0x600 + n, data=data, is_extended_id=False))
    reply = bytes(out[0].data)
    assert reply[0] & 0xE0 == 0x40, f"0x{index:04X}: {reply.hex()}"
    size = 4 - ((reply[0] >> 2) & 3)
    return int.from_bytes(reply[4 : 4 + size], "little", signed=True)


def sea_rig(**objects: tuple[int, int]) -> RigNode:
    """A SEA rig, *objects* (``x2111=(value, size)``) written in PRE-OPERATIONAL, then enabled."""
    rig = RigParams(status_every=1)  # a status PDO every SYNC: every tick is seen
    node = canrig_node(RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=rig, plant_params=SeaParams()))
    node.boot()
    for key, (value, size) in objects.items():
        sdo_write(node, 1, int(key[1:], 16), 0, value, size)
    node.handle(TX.nmt(NMT.start))
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        node.handle(TX.controlword(1, int(cw), 0))
    assert node.drives[1].enabled
    return node


def hold(node: RigNode, torque_nm: float, syncs: int, start: int = 0):
    """Command *torque_nm* for *syncs* ticks; yield (tick, statusword, 0x6077 in Nm) per STATUS_1."""
    for k in range(start, start + syncs):
        for msg in node.handle(TX.sync(sync_counter(k))):
            if CODEC.by_id[msg.arbitration_id].name == "STATUS_1":
                v = CODEC["STATUS_1"].decode(msg.data)
                yield k, int(v[0]), float(v[1])
        node.handle(TX.torque(1, torque_nm, sync_counter(k)))


def test_a_held_peak_demand_folds_back_after_the_time_at_peak():
    # 8 A peak, 3 A continuous, 0.5 s at peak; the SEA's stock torque constant: 2 Nm/A
    node = sea_rig(x2110=(800, 2), x2111=(300, 2), x2112=(500, 2), x6072=(2000, 2))
    assert node.drives[1].stage.rating == StageRating(2.0, 8.0, 3.0, 0.5)
    rows = list(hold(node, 19.0, 1500))  # asks for 19 Nm: above the 16 Nm peak (8 A)
    delivered = {k: tq for k, _, tq in rows}
    words = {k: w for k, w, _ in rows}
    first = min(k for k, tq in delivered.items() if tq > 0)  # the first SYNC that latched the command
    assert delivered[first + 20] == pytest.approx(16.0, abs=0.01)  # the peak current, limit bit set
    assert words[first + 20] & LIMIT
    folded = min(k for k, tq in delivered.items() if k > first and tq < 15.0)
    assert delivered[folded] == pytest.approx(6.0, abs=0.01)  # the continuous 3 A
    assert (folded - first) * PERIOD_S == pytest.approx(0.5, rel=0.10)
    assert all(w & LIMIT for k, w in words.items() if k > first)
    assert node.drives[1].foldback_syncs > 900
    assert sdo_read(node, 1, 0x6077) == 600  # per mille of the 10 Nm rated torque: 6 Nm delivered
    assert sdo_read(node, 1, 0x6078) == 600  # 3 A of the 5 A rated current
    assert sdo_read(node, 1, 0x2F21) == 1000  # the I²t sum is at its limit


def test_below_the_continuous_limit_nothing_folds_and_the_bit_stays_clear():
    node = sea_rig(x2110=(800, 2), x2111=(300, 2), x2112=(500, 2))
    rows = list(hold(node, 5.9, 3000))  # 2.95 A < 3 A
    assert all(tq == pytest.approx(5.9, abs=0.01) and not w & LIMIT for k, w, tq in rows if k > 0)
    assert node.drives[1].foldback_syncs == 0 and node.drives[1].saturations == 0


def test_foldback_lifts_once_the_i2t_sum_has_cooled():
    stage = PowerStage(StageRating(2.0, 8.0, 3.0, 0.5))
    for _ in range(600):
        stage.step(16.0, PERIOD_S, 20.0)
    assert stage.folded and stage.torque_nm == 6.0
    for _ in range(1000):  # 1 s at no current: the sum falls by Ic² per second (the first SYNC
        stage.step(0.0, PERIOD_S, 20.0)  # still accounts the period at Ic, which adds nothing)
    # the limit (64 - 9) x 0.5, overshot by at most one SYNC at the peak (55 x 1 ms), less 999 ms x 9 A²
    assert not stage.folded
    assert 27.5 - 9 * 0.999 <= stage.i2t_a2s <= 27.5 + 0.055 - 9 * 0.999
    held = 0
    while stage.step(16.0, PERIOD_S, 20.0) == 16.0:
        held += 1
    # the peak is delivered again until the sum refills: 9 A²s at (64 - 9) A²/s = 0.164 s
    assert held * PERIOD_S == pytest.approx(9.0 / 55.0, rel=0.10)


def test_the_current_rate_limit_ramps_a_step_and_sets_the_limit_bit():
    node = sea_rig(x2113=(20_000, 4))  # 20 A/s: 40 Nm/s at 2 Nm/A
    rows = list(hold(node, 10.0, 400))
    delivered = {k: tq for k, _, tq in rows}
    words = {k: w for k, w, _ in rows}
    first = min(k for k, tq in delivered.items() if tq > 0) - 1  # the command was latched at SYNC first + 1
    assert delivered[first + 100] == pytest.approx(40.0 * 0.100, abs=0.05)
    assert words[first + 100] & LIMIT
    reached = min(k for k, tq in delivered.items() if tq >= 9.995)
    assert (reached - first) * PERIOD_S == pytest.approx(10.0 / 40.0, rel=0.05)
    assert not words[reached + 20] & LIMIT


def test_the_current_loop_is_a_first_order_lag_of_its_bandwidth():
    stage = PowerStage(StageRating(2.0, 12.0, 5.0, 1.0, 0.0, 50.0))
    out = [stage.step(4.0, PERIOD_S, 20.0) for _ in range(10)]
    expected = [4.0 * (1 - math.exp(-2 * math.pi * 50 * PERIOD_S * (k + 1))) for k in range(10)]
    assert out == pytest.approx(expected, rel=1e-12)
    assert not stage.limited  # a lag is no limit


def test_an_ideal_stage_delivers_the_clamped_torque_bit_for_bit():
    stage = PowerStage(StageRating(2.0, 12.0, 5.0, 1.0))
    for demand in (0.1, -3.3, 7.123456789, 19.99):
        assert stage.step(demand, PERIOD_S, 20.0) == demand and not stage.limited
    assert stage.step(23.0, PERIOD_S, 20.0) == 20.0 and stage.limited


def test_stock_stages_cover_the_papers_clamps():
    """The stock peak current, through the torque constant, is above each plant's torque clamp, and the
    continuous limit below it: the clamp acts first, the I²t only on a long demand."""
    for plant, params, clamps in (("sea", SeaParams(), (20.0,)), ("arm2", Arm2Params(), (120.0, 20.0))):
        node = RigNode(RigSetup(plant=plant, rate_hz=1000.0, seed=0, rig=RigParams(), plant_params=params))
        for n, clamp in zip(node.drives, clamps):
            r = node.drives[n].stage.rating
            kt = r.torque_constant_nm_per_a
            assert r.continuous_current_a * kt < clamp < r.peak_current_a * kt
            assert r.peak_time_s == 1.0 and r.current_loop_bandwidth_hz == 0.0 and r.current_rate_a_per_s == 0.0


def test_rig_power_overrides_the_stock_drive_and_is_checked():
    doc = {"run": {"plant": "arm2"}, "rig": {"power": {"continuous_current_a": [3.0, 4.0]}}}
    node = RigNode(rig_setup_from_doc(doc))
    assert [node.drives[n].stage.rating.continuous_current_a for n in (1, 2)] == [3.0, 4.0]
    assert int(node.od[1].get(0x2111)) == 300
    with pytest.raises(ConfigError, match=r"rig\.power\.continuous_current_a = \[3\.0\]: plant arm2 has 2 drive"):
        rig_setup_from_doc({"run": {"plant": "arm2"}, "rig": {"power": {"continuous_current_a": [3.0]}}})
    with pytest.raises(ConfigError, match=r"rig\.power\.peak_time_s = \[0\.0\]: every value must be > 0"):
        rig_setup_from_doc({"rig": {"power": {"peak_time_s": [0.0]}}})
    with pytest.raises(ConfigError, match=r"rig\.power\.peak_current_a = \[400\.0\]: .* <= 327\.67 \(0x2110"):
        rig_setup_from_doc({"rig": {"power": {"peak_current_a": [400.0]}}})
    assert PowerParams() == rig_setup_from_doc({}).power


def test_the_current_loop_bandwidth_is_an_object_of_the_drive():
    node = sea_rig(x2F20=(50, 2))  # 50 Hz
    assert node.drives[1].stage.rating.current_loop_bandwidth_hz == 50.0
    rows = list(hold(node, 4.0, 12))
    first = min(k for k, _, tq in rows if tq > 0)
    got = [tq for k, _, tq in rows if k >= first][:8]
    want = [4.0 * (1 - math.exp(-2 * math.pi * 50 * PERIOD_S * (n + 1))) for n in range(8)]
    assert got == pytest.approx(want, abs=0.005)  # 0x6077 counts 0.01 Nm
    assert not any(w & LIMIT for _, w, _ in rows)


def test_a_plug_in_plant_gets_a_stage_that_never_limits_below_its_clamp():
    from pathlib import Path

    spec = f"{Path(__file__).resolve().parents[1] / 'examples' / 'pendulum.py'}:Pendulum"
    node = RigNode(rig_setup_from_doc({"run": {"plant": spec}}))
    clamp = node.plant.peak_torque_nm[0]
    r = node.drives[1].stage.rating
    assert r.continuous_current_a * r.torque_constant_nm_per_a == pytest.approx(clamp)  # no I²t below the clamp
    assert r.peak_current_a * r.torque_constant_nm_per_a == pytest.approx(1.2 * clamp)
