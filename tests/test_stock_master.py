"""A stock CANopen master with its library defaults against a flagless standalone rig, as against a drive.

canopen's ``BaseNode402`` with nothing raised (its 0.4 s state-switch timeouts), no node guarding,
and the PDOs it reads from the drive itself (``setup_402_state_machine()``), over python-can-remote
against ``canrig rig`` with no flags: the boot-up message, a heartbeat from the drive's own 0x1017
timer before any SYNC, PRE-OPERATIONAL, cyclic synchronous torque, NMT start, the CiA 402 state
machine walked to OPERATION ENABLED through the stock mapping (controlword in RPDO1, statusword in
TPDO1 on change), a target torque set once in RPDO2 (no deadline monitoring at power-on: the drive
holds it) and the motor turning on SYNC, reported by TPDO2. The same on vcan0 in the VM
(tests/test_socketcan_drive.py, ``make test-socketcan``).
"""

from __future__ import annotations

import subprocess
import sys

import canopen
from canopen.profiles.p402 import BaseNode402
from helpers import pdo_answer, sigint_default
from remote_bus import remote_server, stop

from canrig.dbc.drive_od import EDS_PATH

RIG = [sys.executable, "-m", "canrig.tools.cli.main", "rig"]


def drive_to_operation_enabled_and_turn(net: canopen.Network, boot_timeout_s: float = 60.0) -> None:
    """*boot_timeout_s*: how long the rig process may take to start (its imports); every wait after
    that is the library's default or the test's own, whatever the machine."""
    node = BaseNode402(1, str(EDS_PATH))
    net.add_node(node)
    node.nmt.wait_for_bootup(boot_timeout_s)  # the drive announces itself when it starts
    node.nmt.wait_for_heartbeat(5)  # and beats on its own timer, no SYNC running
    assert node.nmt.state == "PRE-OPERATIONAL"
    node.setup_402_state_machine()  # reads the drive's PDO mappings
    assert 0x6040 in node.rpdo_pointers and 0x6041 in node.tpdo_values
    node.sdo[0x1006].raw = 50000  # a 50 ms cycle: SYNC loss after 450 ms, which this test's SYNCs keep
    node.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
    assert node.op_mode == "CYCLIC SYNCHRONOUS TORQUE"
    # the statusword goes out on entering OPERATIONAL
    pdo_answer(node.tpdo[1], lambda: setattr(node.nmt, "state", "OPERATIONAL"))
    node.state = "OPERATION ENABLED"
    assert node.state == "OPERATION ENABLED"
    node.rpdo[2]["Target torque"].raw = 100  # per mille of the rated torque, set once
    node.rpdo[2].transmit()
    positions = []
    for _ in range(20):  # the master's SYNC (canrig's bus hub has no periodic send: one at a time)
        assert pdo_answer(node.tpdo[2], net.sync.transmit) is not None
        positions.append(node.tpdo[2]["Position actual value"].raw)
    assert node.tpdo[2]["Torque actual value"].raw == 100
    assert positions[-1] != positions[0]  # the motor turns
    assert node.state == "OPERATION ENABLED"  # no deadline monitoring unless the master sets it
    node.state = "SWITCH ON DISABLED"


def test_base_node_402_with_its_defaults_over_remote(tmp_path):
    with remote_server() as url:
        net = canopen.Network()
        net.connect(interface="remote", channel=url)
        rig = subprocess.Popen(
            [*RIG, "--out", str(tmp_path / "rig"), "-i", "remote", "-c", url],
            stderr=open(tmp_path / "rig.log", "wb"),
            preexec_fn=sigint_default,
        )
        try:
            drive_to_operation_enabled_and_turn(net)
        finally:
            stop(rig)
            net.disconnect()
    assert rig.returncode == 0, (tmp_path / "rig.log").read_text()
