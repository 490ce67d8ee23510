"""The EDS, the DBC and the PDO mapping the bring-up writes agree on every signal.

For each profile, plant and drive node: every PDO signal of the profile's DBC names an object of
``dbc/canrig-drive.eds`` that is mappable in that direction, of the signal's bit length and
signedness, with the profile's scaling; and after the controller's bring-up plan has been written
to a rig drive over SDO, the PDO layouts the drive reads back from its mapping records encode
exactly the bytes the DBC's codec encodes (CRC included), for random values.
"""

from __future__ import annotations

import random

import can
import pytest
from canopen.objectdictionary import SIGNED_TYPES

from canrig.dbc.drive_od import load_od
from canrig.dbc.profiles import PROFILES, pdo_plan, profile_codec, profile_database, signal_object
from canrig.firmware_py.bringup import BringupSettings, execute, plan
from canrig.firmware_py.sdo import LoopSdoClient
from canrig.rig_sim.config import rig_setup_from_doc
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.pdo import read_layouts

CASES = [(p, plant, n) for p in PROFILES for plant, nodes in (("sea", (1,)), ("arm2", (1, 2))) for n in nodes]


def _var(index, sub, node):
    obj = load_od(node)[index]
    return obj[sub] if hasattr(obj, "subindices") else obj


@pytest.mark.parametrize(("profile", "plant", "node"), CASES)
def test_every_pdo_signal_names_a_mappable_eds_object_of_its_size_sign_and_scale(profile, plant, node):
    db = profile_database(profile)
    rated_nm_per_permille = load_od(node)[0x6076].default / 1e6
    pdos = [p for p in pdo_plan(profile, node, plant) if p.enabled]
    assert {p.message.rsplit("_", 1)[0] for p in pdos} >= {"TORQUE_COMMAND", "CONTROLWORD", "STATUS"}
    for pdo in pdos:
        msg = db.get_message_by_name(pdo.message)
        for sig in msg.signals:
            index, sub = signal_object(sig)
            var = _var(index, sub, node)
            where = f"{profile} {msg.name}.{sig.name} -> 0x{index:04X}:{sub:02X}"
            assert var.pdo_mappable, where
            assert len(var) == sig.length, where
            assert (var.data_type in SIGNED_TYPES) == sig.is_signed, where
            assert var.writable if pdo.kind == "rpdo" else var.readable, where
            if index in (0x6071, 0x6077):  # torques: thousandths of the rated torque
                if profile == "canrig":
                    assert (sig.unit, sig.scale) == ("Nm", rated_nm_per_permille), where
                else:
                    assert (sig.unit, sig.scale) == ("permille", 1), where
            else:
                assert (sig.scale, sig.offset) == (1, 0), where


def _bring_up(rig: RigNode, settings: BringupSettings, rate_hz: float) -> None:
    """The controller's plan written to *rig* through canopen's SDO client, frame by frame."""
    inbox: list[can.Message] = []
    clients: dict[int, LoopSdoClient] = {}

    def send(msg):
        inbox.extend(rig.handle(msg))

    def pump(done, timeout):
        while inbox:
            reply = inbox.pop(0)
            clients[reply.arbitration_id - 0x580].on_response(reply.arbitration_id, reply.data, 0.0)
        return done()

    for node in rig.drives:
        clients[node] = LoopSdoClient(node, load_od(node), send, pump, 1.0)
        steps = plan(
            settings, node, rate_hz=rate_hz, lockstep=True, torque_limit_nm=20.0, controller_heartbeat_every=100
        )
        execute(clients[node], load_od(node), node, steps)
    rig.handle(can.Message(arbitration_id=0, data=[1, 0], is_extended_id=False))  # NMT start


@pytest.mark.parametrize(("profile", "plant"), [(p, plant) for p in PROFILES for plant in ("sea", "arm2")])
def test_the_mapping_the_drive_reads_back_encodes_the_dbc_bytes(profile, plant):
    rig = RigNode(rig_setup_from_doc({"run": {"plant": plant, "rate_hz": 1000.0}}))
    _bring_up(rig, BringupSettings(profile=profile, plant=plant), 500.0)
    assert rig.period_s == pytest.approx(0.002)
    codec = profile_codec(profile)
    rng = random.Random(11)
    checked = 0
    for node, od in rig.od.items():
        layouts = {layout.cob_id: layout for layout in read_layouts(od)}
        expected = {p.cob_id: p for p in pdo_plan(profile, node, plant) if p.enabled}
        assert set(layouts) == set(expected)
        for cob_id, layout in layouts.items():
            mc = codec.by_id[cob_id]
            assert layout.codec.length == mc.length and layout.codec.protected == mc.protected
            for _ in range(50):
                raw = []
                for sig in (s for s in mc.message.signals if s.name != "crc"):
                    lo = -(1 << sig.length - 1) if sig.is_signed else 0
                    hi = (1 << sig.length - 1) - 1 if sig.is_signed else (1 << sig.length) - 1
                    if sig.name == "sync_counter":
                        lo, hi = 0, 240
                    raw.append(rng.randint(lo, hi))
                physical = [
                    r * s.scale + s.offset for r, s in zip(raw, (s for s in mc.message.signals if s.name != "crc"))
                ]
                data = mc.encode(physical)
                assert layout.codec.encode(raw) == data, f"{profile} {mc.name}"
                assert list(layout.codec.decode(data)) == raw
                checked += 1
    assert checked >= 150


def test_the_cia402_dbc_shares_every_non_pdo_frame_with_canrig_dbc():
    a, b = profile_database("canrig"), profile_database("cia402")
    pdo_ids = {p.cob_id for plant in ("sea", "arm2") for n in (1, 2) for p in pdo_plan("canrig", n, plant)}
    for msg in a.messages:
        other = b.get_message_by_frame_id(msg.frame_id)
        assert other.name == msg.name and other.senders == msg.senders
        if msg.frame_id not in pdo_ids:
            assert [(s.name, s.start, s.length, s.is_signed, s.scale) for s in msg.signals] == [
                (s.name, s.start, s.length, s.is_signed, s.scale) for s in other.signals
            ], msg.name
    assert len(a.messages) == len(b.messages)
