"""``canrig drive`` against a flagless standalone rig over python-can-remote, as against a real drive;
then a lockstep run against the same rig process (``--rig none``): the bring-up tells the drive it is
in lockstep, so a slow host does not trip its wall-time watchdogs, and the samples equal those of the
in-process lockstep run."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import sigint_default

PY = sys.executable


@pytest.fixture
def standalone(tmp_path):
    procs = []
    server = subprocess.Popen([PY, "-m", "canrig.tools.bus.server"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    procs.append(server)
    url = server.stdout.readline().decode().strip()
    rig = subprocess.Popen(
        [PY, "-m", "canrig.tools.cli.main", "rig", "--out", str(tmp_path / "rig"), "-i", "remote", "-c", url],
        stderr=open(tmp_path / "rig.log", "wb"),
        preexec_fn=sigint_default,
    )
    procs.append(rig)
    yield url, tmp_path
    rig.send_signal(signal.SIGINT)
    for p in reversed(procs):
        if p.poll() is None:
            p.send_signal(signal.SIGTERM) if p is server else None
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def canrig(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "canrig.tools.cli.main", *args], capture_output=True, text=True, timeout=timeout)


def _wait_for_rig(url: str) -> None:
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if canrig("drive", "read", "0x1000", "-i", "remote", "-c", url).returncode == 0:
            return
        time.sleep(0.2)
    raise AssertionError("the rig never answered")


def test_drive_commands_and_a_lockstep_run_against_a_flagless_rig(standalone):
    url, tmp = standalone
    bus = ["-i", "remote", "-c", url]
    _wait_for_rig(url)
    info = canrig("drive", "info", *bus)
    assert info.returncode == 0, info.stderr
    out = info.stdout
    for needle in (
        "node 1: canrig virtual drive",
        "NMT state        PRE-OPERATIONAL",
        "device type      0x00020192",
        "vendor 0x43524947",
        "mode             10 cyclic synchronous torque",
        "statusword       0x0250 switch on disabled",
        "error history (last EMCYs, newest first): empty",
        "PDOs dropped     length 0, canrig CRC 0, canrig SYNC counter 0 (0x2F30)",
        "cycle period     1000 µs (1000 Hz)",
        # the stock mapping a CiA 402 drive ships with: standard objects only
        "RPDO1  0x201 valid    type 255  0x6040:00 Controlword (16 bit)",
        "RPDO2  0x301 valid    type 1    0x6071:00 Target torque (16 bit)",
        "TPDO1  0x181 valid    type 255  0x6041:00 Statusword (16 bit)",
        "TPDO2  0x281 valid    type 1    0x6064:00 Position actual value (32 bit), 0x6077:00 Torque actual value",
    ):
        assert needle in out, out
    read = canrig("drive", "read", "0x1018:01", *bus)
    assert read.stdout.strip() == "node 1: 0x1018:01 Identity object, Vendor-ID = 0x43524947 (1129466183)"
    write = canrig("drive", "write", "0x1017", "200", *bus)
    assert write.stdout.strip() == "node 1: 0x1017:00 Producer heartbeat time = 0x00C8 (200) (written, read back)"
    refused = canrig("drive", "write", "0x6041", "5", *bus)
    assert refused.returncode == 2
    assert refused.stderr.strip() == (
        "canrig: error: node 1: 0x6041:00 Statusword = 5: SDO abort 0x06010002 (Attempt to write a read only object)"
    )
    dry = canrig("drive", "configure", "--dry-run", "--rate", "500", "--mode", "lockstep", *bus)
    assert dry.returncode == 0, dry.stderr
    assert "  write 0x1006:00 Communication cycle period: 0x000003E8 (1000) -> 0x000007D0 (2000)" in dry.stdout
    assert "  write 0x2F10:00 Lockstep SYNC: 0x00 (0) -> 0x01 (1)" in dry.stdout
    # canrig's own profile against the stock mapping: the counter and CRC mapped, the deadline set
    assert "  write 0x1600:01 RPDO1 mapping parameter, Mapped object 1: 0x60400010 (1614807056) -> " in dry.stdout
    assert "  write 0x1400:05 RPDO1 communication parameter, Event timer: 0x0000 (0) -> 0x0006 (6)" in dry.stdout
    assert "  write 0x1017:00 Producer heartbeat time: 0x00C8 (200) -> 0x00C8 (200)" not in dry.stdout
    assert "dry run: nothing written" in dry.stdout
    assert canrig("drive", "read", "0x1006", *bus).stdout.strip().endswith("(1000)")  # nothing was written
    # a lockstep run over the bus against the rig process: the same samples as in-process
    run = canrig(
        "run",
        "--no-plot",
        "--rig",
        "none",
        "--mode",
        "lockstep",
        "--rate",
        "500",
        "--duration",
        "1",
        "--out",
        str(tmp / "ext"),
        "--quiet",
        *bus,
    )
    assert run.returncode == 0, run.stderr
    ref = canrig("run", "--no-plot", "--rate", "500", "--duration", "1", "--out", str(tmp / "ref"), "--quiet")
    assert ref.returncode == 0, ref.stderr
    assert (tmp / "ext" / "samples.csv").read_text() == (tmp / "ref" / "samples.csv").read_text()
    after = canrig("drive", "read", "0x2F10", *bus)
    assert after.stdout.strip() == "node 1: 0x2F10:00 Lockstep SYNC = 0x01 (1)"
    assert Path(tmp / "rig.log").exists()
