"""On vcan0, the two tools a hardware user points at a real drive's bus: ``canrig drive`` against a
flagless standalone rig (as against a real drive), and ``canrig monitor`` listening to a run (marked
``socketcan``; docs/socketcan.md)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import can
import pytest
from helpers import sigint_default
from vcan_support import canrig, slow_config, wait_for_frame

from canrig.tools.replay.frames import is_controller_frame
from canrig.tools.trace.reader import read_trace
from canrig.tools.trace.recorder import digest_frames

pytestmark = pytest.mark.socketcan

HEARTBEAT_BOOTUP = (0x701, b"\x00")  # HEARTBEAT_1, NMT state boot-up


RIG = [sys.executable, "-m", "canrig.tools.cli.main", "rig"]


def test_drive_info_read_write_against_a_standalone_rig(tmp_path, vcan):
    """`canrig rig -i socketcan -c vcan0` with no other flag; `canrig drive info|read|write` over
    SDO through the kernel, as a user checks a real drive before the first run; a refused write
    exits with the drive's abort code."""
    bus = ("-i", "socketcan", "-c", vcan)
    with can.Bus(interface="socketcan", channel=vcan) as probe:
        rig = subprocess.Popen(
            [sys.executable, "-m", "canrig.tools.cli.main", "rig", *bus],
            stderr=open(tmp_path / "rig.log", "wb"),
            preexec_fn=sigint_default,
        )
        try:
            wait_for_frame(probe, *HEARTBEAT_BOOTUP)
            code, out, err = canrig("drive", "info", *bus)
            assert code == 0, err
            for needle in (
                "node 1: canrig virtual drive",
                "NMT state        PRE-OPERATIONAL",
                "device type      0x00020192",
                "mode             10 cyclic synchronous torque",
                "statusword       0x0250 switch on disabled",
                "cycle period     1000 µs (1000 Hz)",
            ):
                assert needle in out, out
            code, out, err = canrig("drive", "read", "0x1018:01", *bus)
            assert (code, out.strip()) == (0, "node 1: 0x1018:01 Identity object, Vendor-ID = 0x43524947 (1129466183)")
            code, out, err = canrig("drive", "write", "0x1017", "200", *bus)
            assert code == 0 and "(written, read back)" in out, out + err
            code, out, err = canrig("drive", "write", "0x6041", "5", *bus)  # the statusword is read-only
            assert (code, err.strip()) == (
                2,
                "canrig: error: node 1: 0x6041:00 Statusword = 5: "
                "SDO abort 0x06010002 (Attempt to write a read only object)",
            )
            dry = canrig("drive", "configure", "--dry-run", "--rate", "500", "--mode", "lockstep", *bus)
            assert dry[0] == 0 and "  write 0x2F10:00 Lockstep SYNC: 0x00 (0) -> 0x01 (1)" in dry[1], dry
            assert rig.poll() is None, "the standalone rig stopped"
        finally:
            rig.send_signal(signal.SIGTERM)
            code = rig.wait(120)
    assert code == 0, (tmp_path / "rig.log").read_text()


def test_monitor_decodes_every_frame_of_a_run(tmp_path, vcan):
    """`canrig monitor -i socketcan -c vcan0 --plain --record` beside a lockstep run over vcan0 (the
    rig a process): it decodes every frame of the run, and its record holds each sender's frames in
    the order that sender sent them (a third socket may see the two senders interleaved otherwise)."""
    cfg = slow_config(tmp_path)
    ready = tmp_path / "ready"
    monitor = subprocess.Popen(
        [
            sys.executable, "-m", "canrig.tools.cli.main", "monitor", "-i", "socketcan", "-c", vcan,
            "--plain", "--record", str(tmp_path / "rec.log"), "--idle-exit", "20", "--ready-file", str(ready),
        ],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=sigint_default,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 600
        while not ready.exists():
            assert monitor.poll() is None, monitor.communicate()
            assert time.monotonic() < deadline, "the monitor did not join the bus"
            time.sleep(0.1)
        code, _o, err = canrig(
            "run", "--config", cfg, "--duration", "0.1", "--rig", "process", "--bus", "external",
            "-i", "socketcan", "-c", vcan, "--out", tmp_path / "run", "--quiet",
        )  # fmt: skip
        assert code == 0, err
        out, err = monitor.communicate(timeout=600)
    finally:
        if monitor.poll() is None:
            monitor.send_signal(signal.SIGINT)
            monitor.wait(60)
    assert monitor.returncode == 0, err
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    counted = re.search(r"monitor: (\d+) frames in [\d.]+ s, (\d+) decoded", out)
    assert counted and int(counted[1]) == int(counted[2]) == m["trace"]["frames"], out[-2000:]
    rec = [f.msg for f in read_trace(tmp_path / "rec.log")]
    own = [f.msg for f in read_trace(tmp_path / "run" / "trace.log")]
    assert len(rec) == len(own)
    for sender in (True, False):
        mine = [x for x in own if is_controller_frame(x) is sender]
        seen = [x for x in rec if is_controller_frame(x) is sender]
        assert digest_frames(seen) == digest_frames(mine)
    assert "node 1: q" in out


def test_base_node_402_with_its_defaults_on_vcan0(tmp_path, vcan):
    """canopen's BaseNode402 with its library defaults takes a flagless rig on vcan0 from boot-up to
    OPERATION ENABLED in cyclic synchronous torque and turns the motor (tests/test_stock_master.py)."""
    import canopen
    from test_stock_master import drive_to_operation_enabled_and_turn

    net = canopen.Network()
    net.connect(interface="socketcan", channel=vcan)
    rig = subprocess.Popen(
        [*RIG, "--out", str(tmp_path / "rig"), "-i", "socketcan", "-c", vcan],
        stderr=open(tmp_path / "rig.log", "wb"),
        preexec_fn=sigint_default,
    )
    try:
        # the rig's start-up (imports) takes ~50x longer under QEMU's software emulation: only
        # that wait is widened; canopen's state-switch timeouts stay the library's
        emulated = os.environ.get("CANRIG_VM_EMULATED") == "1"
        drive_to_operation_enabled_and_turn(net, boot_timeout_s=900.0 if emulated else 60.0)
    finally:
        if rig.poll() is None:
            rig.send_signal(signal.SIGINT)
            rig.wait(15)
        net.disconnect()
    assert rig.returncode == 0, (tmp_path / "rig.log").read_text()
