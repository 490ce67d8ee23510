"""A CANopen master nobody here wrote drives the rig: canopen's ``BaseNode402`` with the drive's EDS.

The rig drive runs as a standalone rig does (:meth:`RigService.serve` on its own python-can
``virtual`` connection, in a thread); canopen's Network, with its own Notifier, is the master on
another connection of the same channel. The master reads and writes objects, remaps a TPDO and
the RPDOs, takes the drive from PRE-OPERATIONAL to OPERATION ENABLED in cyclic synchronous
torque, sends SYNC itself and receives the remapped TPDO on every SYNC.
"""

from __future__ import annotations

import threading
import uuid

import can
import canopen
import pytest
from canopen.profiles.p402 import BaseNode402
from canopen.sdo.exceptions import SdoAbortedError
from helpers import pdo_answer

from canrig.dbc.drive_od import EDS_PATH
from canrig.rig_sim.config import rig_setup_from_doc
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.service import RigService


@pytest.fixture
def master():
    channel = f"canopen-{uuid.uuid4().hex}"
    net = canopen.Network()
    net.connect(interface="virtual", channel=channel, receive_own_messages=False)
    node = BaseNode402(1, str(EDS_PATH))
    for attr in ("TIMEOUT_SWITCH_STATE_SINGLE", "TIMEOUT_SWITCH_STATE_FINAL", "TIMEOUT_SWITCH_OP_MODE"):
        setattr(node, attr, 5.0)  # a shared, loaded machine: the library's 0.4 s are tight
    net.add_node(node)
    node.sdo.RESPONSE_TIMEOUT = 2.0
    rig_bus = can.Bus(interface="virtual", channel=channel)
    rig = RigNode(rig_setup_from_doc({}))
    service = RigService(rig_bus, rig)
    stop = threading.Event()
    thread = threading.Thread(target=service.serve, args=(stop, 0.01), daemon=True)
    thread.start()
    service.start()  # boot-up heartbeat
    node.nmt.wait_for_bootup(5)
    yield net, node, rig
    stop.set()
    thread.join(5)
    net.disconnect()
    rig_bus.shutdown()


def test_base_node_402_brings_a_rig_drive_to_operation_enabled(master):
    net, node, rig = master
    # reads and writes objects
    assert node.sdo[0x1000].raw == 0x00020192
    assert node.sdo[0x1018][1].raw == 0x43524947
    assert node.sdo["Manufacturer device name"].raw == "canrig virtual drive"  # a segmented upload
    node.sdo[0x1006].raw = 2000
    assert node.sdo[0x1006].raw == 2000
    with pytest.raises(SdoAbortedError) as refused:
        node.sdo[0x6041].raw = 0
    assert refused.value.code == 0x06010002
    # canopen's NMT state comes from node guarding (the rig beats only while SYNCs run)
    node.nmt.start_node_guarding(0.05)
    node.nmt.wait_for_heartbeat(5)
    node.nmt.stop_node_guarding()
    assert node.nmt.state == "PRE-OPERATIONAL"
    # remap: a TPDO with position and torque on every SYNC, RPDOs without canrig's counter/CRC
    node.tpdo.read()
    node.rpdo.read()
    node.tpdo[1].clear()
    node.tpdo[1].add_variable(0x6064)
    node.tpdo[1].add_variable(0x6077)
    node.tpdo[1].trans_type = 1
    node.tpdo[1].enabled = True
    node.tpdo[2].clear()
    node.tpdo[2].add_variable(0x6041)
    node.tpdo[2].trans_type = 255
    node.tpdo[2].enabled = True
    node.rpdo[1].clear()
    node.rpdo[1].add_variable(0x6071)
    node.rpdo[1].trans_type = 1
    node.rpdo[1].enabled = True
    node.rpdo[2].clear()
    node.rpdo[2].add_variable(0x6040)
    node.rpdo[2].trans_type = 255
    node.rpdo[2].enabled = True
    node.tpdo.save()
    node.rpdo.save()
    assert node.sdo[0x1A00][2].raw == 0x60770010 and node.sdo[0x1A00][0].raw == 2
    node.setup_402_state_machine(read_pdos=False)
    node.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
    assert node.op_mode == "CYCLIC SYNCHRONOUS TORQUE"
    # the statusword PDO goes out on entering OPERATIONAL
    pdo_answer(node.tpdo[2], lambda: setattr(node.nmt, "state", "OPERATIONAL"))
    node.state = "OPERATION ENABLED"
    assert node.state == "OPERATION ENABLED"
    assert rig.drives[1].enabled
    # the mapping is frozen in OPERATIONAL
    with pytest.raises(SdoAbortedError) as frozen:
        node.sdo[0x1A00][0].raw = 0
    assert frozen.value.code == 0x08000022
    # cyclic synchronous torque: 100 per mille of the 10 Nm rated torque, latched at the next SYNC
    node.rpdo[1]["Target torque"].raw = 100
    node.rpdo[1].transmit()
    positions = []
    for counter in range(1, 6):
        assert pdo_answer(node.tpdo[1], lambda counter=counter: net.sync.transmit(counter)) is not None
        positions.append(node.tpdo[1]["Position actual value"].raw)
        node.rpdo[1].transmit()  # a command answers every SYNC (the drive's command timeout)
    assert node.tpdo[1]["Torque actual value"].raw == 100
    assert rig.drives[1].torque_nm == pytest.approx(1.0)
    assert rig.period_s == pytest.approx(0.002)  # the physics integrates the cycle period written above
    assert positions[-1] != positions[0]  # the motor turns under 1 Nm
    # a SYNC without counter (CiA 301 0x1019 = 0) is accepted too
    assert pdo_answer(node.tpdo[1], net.sync.transmit) is not None
    assert rig.syncs == 6 and not rig.faults
