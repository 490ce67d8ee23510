"""A drive that disagrees stops the start: exit 2 and one line naming node, object, value, abort code.

Each case runs ``canrig run`` (in-process rig, lockstep) against a drive that refuses one thing the
bring-up asks: a wrong identity, a read-only object, an impossible mapping, a rate it refuses, an
SDO that is never answered, a value that does not read back. No torque is ever commanded: the
trace holds no SYNC and no torque command.
"""

from __future__ import annotations

import json

from canrig.dbc.drive_od import load_od
from canrig.tools.cli.main import main


def _run(tmp_path, capsys, *args, config: str | None = None):
    argv = ["run", "--no-plot", "--duration", "0.2", "--out", str(tmp_path / "run"), "--quiet", *args]
    if config is not None:
        (tmp_path / "c.toml").write_text(config)
        argv += ["--config", str(tmp_path / "c.toml")]
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err  # one line, nothing else on stderr
    trace = (tmp_path / "run" / "trace.log").read_text().splitlines()
    ids = {line.split()[2].split("#")[0] for line in trace}
    assert "080" not in ids and "201" not in ids, "no SYNC, no torque command before the bring-up is done"
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["completed"] is False
    return code, err


def test_wrong_identity(tmp_path, capsys):
    code, err = _run(tmp_path, capsys, config="[controller.drive]\nvendor_id = 0xAB\n")
    assert code == 2
    assert err[-1] == (
        "canrig: error: refused to start: node 1: 0x1018:01 Identity object, Vendor-ID = 0x43524947: "
        "expected 0xab (controller.drive.vendor_id)"
    )


def test_a_rate_the_drive_refuses(tmp_path, capsys):
    code, err = _run(tmp_path, capsys, "--rate", "5000")
    assert code == 2
    assert err[-1] == (
        "canrig: error: refused to start: node 1: 0x1006:00 Communication cycle period = 200: "
        "SDO abort 0x06090032 (Value of parameter written too low)"
    )


def test_a_read_only_object(tmp_path, capsys, monkeypatch):
    # a drive whose max torque is fixed (read-only in its dictionary)
    monkeypatch.setattr(load_od(1)[0x6072], "access_type", "ro")
    code, err = _run(tmp_path, capsys)
    assert code == 2
    assert err[-1] == (
        "canrig: error: refused to start: node 1: 0x6072:00 Max torque = 2000: "
        "SDO abort 0x06010002 (Attempt to write a read only object)"
    )


def test_an_impossible_mapping(tmp_path, capsys, monkeypatch):
    # a drive that cannot map the 16-bit load encoder object the canrig profile's ENCODERS_1 needs
    monkeypatch.setattr(load_od(1)[0x2F03], "pdo_mappable", False)
    code, err = _run(tmp_path, capsys)
    assert code == 2
    assert err[-1] == (
        "canrig: error: refused to start: node 1: 0x1A00:02 TPDO1 mapping parameter, Mapped object 2 = "
        "0x2F030010: SDO abort 0x06040041 (Object cannot be mapped to the PDO)"
    )


def test_a_drive_locked_to_another_rate(tmp_path, capsys, monkeypatch):
    # canrig rig --rate 1000: the drive refuses any other cycle period
    from canrig.rig_sim import node as rig_node

    real = rig_node.RigNode.__init__

    def locked(self, setup, locked_period_us=None):
        real(self, setup, locked_period_us=1000)

    monkeypatch.setattr(rig_node.RigNode, "__init__", locked)
    code, err = _run(tmp_path, capsys, "--rate", "500")
    assert code == 2
    assert err[-1] == (
        "canrig: error: refused to start: node 1: 0x1006:00 Communication cycle period = 2000: "
        "SDO abort 0x06090030 (Value range of parameter exceeded)"
    )


def test_a_value_that_does_not_read_back(tmp_path, capsys, monkeypatch):
    from canrig.rig_sim import objects

    real = objects.power_on

    def clamping(od, *args, **kwargs):  # a drive that stores the heartbeat in units of 10 ms
        real(od, *args, **kwargs)
        od.live[(0x1017, 0)] = lambda: 90

    monkeypatch.setattr("canrig.rig_sim.node.power_on", clamping)
    code, err = _run(tmp_path, capsys)
    assert code == 2
    assert (
        err[-1]
        == "canrig: error: refused to start: node 1: 0x1017:00 Producer heartbeat time = 100: written, read back 0x5a"
    )


def test_an_sdo_nobody_answers(tmp_path, capsys, monkeypatch):
    from canrig.rig_sim import node as rig_node

    real = rig_node.RigNode.handle

    def mute(self, msg):  # the drive does not answer requests about 0x6076
        if msg.arbitration_id == 0x601 and msg.data[1:3] == b"\x76\x60":
            return []
        return real(self, msg)

    monkeypatch.setattr(rig_node.RigNode, "handle", mute)
    code, err = _run(tmp_path, capsys, config="[controller.drive]\nsdo_timeout_s = 0.2\n")
    assert code == 2
    assert err[-1] == (
        "canrig: error: refused to start: node 1: 0x6076:00 Motor rated torque = 10000: "
        "No SDO response received (attempt 1: no response, attempt 2: no response, attempt 3: no response; "
        "SDO abort 0x05040000 (Timeout of transfer communication detected) sent)"
    )
