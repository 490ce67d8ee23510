"""SocketCAN on vcan: a lockstep run of each plant, a standalone rig, and the python-can options
canrig relies on. All marked ``socketcan`` (they skip without vcan0; `make test-socketcan` runs them
in a VM; docs/socketcan.md)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import can
import pytest
from helpers import NO_PLOT, sigint_default
from vcan_support import canrig, slow_config, wait_for_frame

from canrig.dbc import load_database
from canrig.tools.bus.specs import BusSpec
from canrig.tools.run import session
from canrig.tools.run.config import resolve

pytestmark = pytest.mark.socketcan

#: One law per plant through the kernel: what vcan adds is the kernel's transport of each plant's frame
#: ids (one drive, two drives); that every law's lockstep trace is the same on a process transport as
#: on the virtual bus is tested outside the VM, on the remote bus
#: (tests/test_topologies.py::test_every_laws_lockstep_digest_is_the_same_with_the_rig_a_process).
VCAN_LAWS = [("arm2", "atan"), ("sea", "rise-fir")]
DURATION_S = 0.1  # 100 ticks: start-up, enable, ticks, shut-down (an emulated machine is slow)
HEARTBEAT_BOOTUP = (0x701, b"\x00")  # HEARTBEAT_1, NMT state boot-up


@pytest.mark.parametrize(("plant", "law"), VCAN_LAWS, ids=[f"{p}-{w}" for p, w in VCAN_LAWS])
def test_lockstep_digest_on_vcan_equals_virtual(tmp_path, vcan, plant, law):
    """`canrig run --rig process --bus external -i socketcan -c vcan0`: the rig a process of its own,
    every frame through the kernel; the trace is the one of the in-process virtual bus."""
    cfg = slow_config(tmp_path)
    overrides = {"plant": plant, "law": law, "duration_s": DURATION_S}
    virtual = session.run(resolve(cfg, overrides), tmp_path / "virtual", options=NO_PLOT)
    assert virtual.exit_code == 0
    code, _out, err = canrig(
        "run", "--config", cfg, "--plant", plant, "--law", law, "--duration", DURATION_S,
        "--rig", "process", "--bus", "external", "-i", "socketcan", "-c", vcan, "--out", tmp_path / "vcan", "--quiet",
    )  # fmt: skip
    assert code == 0, err
    m = json.loads((tmp_path / "vcan" / "metrics.json").read_text())
    assert m["bus"] == "external" and m["rig_mode"] == "process"
    assert m["ticks"] == round(DURATION_S * 1000) and m["rig"]["syncs"] == m["ticks"]
    assert m["trace_digest"] == virtual.metrics["trace_digest"]
    assert m["trace"]["reconciliation"]["ok"], m["trace"]["reconciliation"]


def test_standalone_rig_and_run_rig_none(tmp_path, vcan):
    """`canrig rig -i socketcan -c vcan0` with no other flag, serving until SIGTERM, as a hardware
    user runs a drive; two `canrig run --rig none` against it, each booting it by NMT reset
    communication, each trace replaying identical."""
    cfg = slow_config(tmp_path)
    with can.Bus(interface="socketcan", channel=vcan) as probe:
        rig = subprocess.Popen(
            [sys.executable, "-m", "canrig.tools.cli.main", "rig", "-i", "socketcan", "-c", vcan],
            stderr=open(tmp_path / "rig.log", "wb"),
            preexec_fn=sigint_default,
        )
        try:
            wait_for_frame(probe, *HEARTBEAT_BOOTUP)  # the rig is up and listening
            for i in (1, 2):
                out = tmp_path / f"run{i}"
                code, _o, err = canrig(
                    "run", "--config", cfg, "--rig", "none", "-i", "socketcan", "-c", vcan,
                    "--duration", DURATION_S, "--out", out, "--quiet",
                )  # fmt: skip
                assert code == 0, err
                m = json.loads((out / "metrics.json").read_text())
                assert m["rig_mode"] == "none" and m["ticks"] == round(DURATION_S * 1000) and not m["faults"]
                # the drive beats on its own wall-clock timer from power-on (tests/test_hardware_path.py):
                # only its PRE-OPERATIONAL heartbeats may come before the controller's first frame
                frames = [line.split()[2] for line in (out / "trace.log").read_text().splitlines()]
                first = next(i for i, f in enumerate(frames) if not f.startswith("701#"))
                assert all(f == "701#7F" for f in frames[:first]), frames[:first]
                assert frames[first] == "000#8200", "the run must begin with NMT reset communication to all nodes"
                code, text, err = canrig("replay", out / "trace.log")
                assert code == 0 and "IDENTICAL" in text, text + err
            assert rig.poll() is None, "the standalone rig stopped"
        finally:
            rig.send_signal(signal.SIGTERM)
            code = rig.wait(120)
    assert code == 0, (tmp_path / "rig.log").read_text()


# -- python-can's SocketCAN options ---------------------------------------------------------------
def _bus(channel: str) -> can.BusABC:
    """A connection the way canrig opens one (run, rig and firmware use python-can's defaults)."""
    return BusSpec("external", "socketcan", channel).open()


def test_a_node_does_not_hear_its_own_frames_others_do(vcan):
    """receive_own_messages=False, local_loopback=True (python-can's defaults, which canrig keeps):
    the controller's trace would count its own frames twice otherwise, and the rig on the same host
    would not hear the controller at all without the loopback."""
    with _bus(vcan) as ctrl, _bus(vcan) as rig:
        ctrl.send(can.Message(arbitration_id=0x080, data=[1], is_extended_id=False))
        got = rig.recv(30.0)
        assert got is not None and got.arbitration_id == 0x080 and bytes(got.data) == b"\x01"
        assert ctrl.recv(0.5) is None


def test_canrig_sets_no_receive_filter(vcan):
    """canrig opens its buses without kernel filters: a foreign id reaches the node, which counts it
    as ignored (a run's frames.ignored, the rig's frames_ignored) and records it in the trace."""
    with _bus(vcan) as node, _bus(vcan) as other:
        assert node.filters is None
        other.send(can.Message(arbitration_id=0x7EE, data=[0xAA], is_extended_id=False))
        got = node.recv(30.0)
        assert got is not None and got.arbitration_id == 0x7EE


def test_kernel_filters_on_the_dbc_ids(vcan):
    """python-can's can_filters on SocketCAN filter in the kernel: a controller socket filtered on
    the ids the drives send (the DBC), and a rig socket on the ids the controller sends, each
    receive exactly their side's frames and nothing foreign. (canrig does not set them: see
    docs/socketcan.md.)"""
    db = load_database()
    from_ctrl = sorted(m.frame_id for m in db.messages if "CONTROLLER" in m.senders)
    from_drives = sorted(m.frame_id for m in db.messages if "CONTROLLER" not in m.senders)

    def filters(ids):
        return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]

    with (
        can.Bus(interface="socketcan", channel=vcan, can_filters=filters(from_drives)) as ctrl,
        can.Bus(interface="socketcan", channel=vcan, can_filters=filters(from_ctrl)) as rig,
        can.Bus(interface="socketcan", channel=vcan) as sender,
    ):
        for fid in [*from_ctrl, *from_drives, 0x7EE]:
            sender.send(can.Message(arbitration_id=fid, data=[0], is_extended_id=False))
        sender.send(can.Message(arbitration_id=from_drives[0], data=[0], is_extended_id=True))

        def drain(bus):
            ids = []
            while (msg := bus.recv(2.0)) is not None:
                ids.append(msg.arbitration_id)
            return ids

        assert drain(ctrl) == from_drives
        assert drain(rig) == from_ctrl
