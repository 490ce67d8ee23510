"""The kill tests of tests/test_kill.py on vcan0: no bus server, the kernel is the bus. A real-time
rig process and controller process at 100 Hz, their watchdogs widened for an emulated machine
(the controller holds 50 ticks, the rig faults after 200 SYNC periods; a functional check: under
emulation real time measures nothing, see docs/socketcan.md); once the controller has run for 20
ticks, one of them is killed with SIGKILL (marked ``socketcan``)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import can
import pytest
from vcan_support import HOLD_TICKS, SYNC_TIMEOUT_PERIODS, slow_config, wait_for_frame

pytestmark = pytest.mark.socketcan

PY = sys.executable


class VcanRigup:
    """Rig process + controller process on *channel*, each started once the one before is up."""

    def __init__(self, tmp: Path, channel: str) -> None:
        self.tmp, self.channel = tmp, channel
        self.cfg = slow_config(tmp, realtime=True)
        self.procs: list[subprocess.Popen] = []
        self.probe = can.Bus(interface="socketcan", channel=channel)
        self.rig = self._start(
            [PY, "-m", "canrig.rig_sim", "--config", self.cfg, "--out", tmp / "rig", "-i", "socketcan", "-c", channel]
        )
        wait_for_frame(self.probe, 0x701, b"\x00")  # the rig's boot-up heartbeat: it listens

    def _start(self, argv) -> subprocess.Popen:
        p = subprocess.Popen([str(a) for a in argv], stderr=open(self.tmp / f"p{len(self.procs)}.log", "wb"))
        self.procs.append(p)
        return p

    def controller(self, duration: float = 60.0) -> subprocess.Popen:
        return self._start(
            [PY, "-m", "canrig.firmware_py", "--config", self.cfg, "--duration", duration,
             "--out", self.tmp / "ctrl", "-i", "socketcan", "-c", self.channel]
        )  # fmt: skip

    def wait_running(self, ctrl: subprocess.Popen) -> bool:
        """Until the controller has sent twenty torque commands (0.2 s at 100 Hz): True. False when
        the controller ended first in a ``feedback_lost`` safe stop (a stall of the emulated machine
        longer than the hold); fails at once, with both processes' logs, if a process ended first
        in any other way."""
        sent = 0
        while sent < 20:
            try:
                wait_for_frame(self.probe, 0x201, timeout_s=2.0)
                sent += 1
            except AssertionError:
                pass
            if ctrl.poll() is not None and self.rig.poll() is None and self._stalled():
                return False
            if ctrl.poll() is not None or self.rig.poll() is not None:
                raise AssertionError(f"after {sent} torque commands a process ended first:\n{self.logs()}")
        return True

    def _stalled(self) -> bool:
        path = self.tmp / "ctrl" / "controller.json"
        faults = json.loads(path.read_text())["faults"] if path.exists() else []
        return [f["reason"] for f in faults] == ["feedback_lost"]

    def logs(self) -> str:
        """The tail of each process's stderr."""
        return "\n".join(
            f"--- p{i}.log (exit {p.poll()}):\n{(self.tmp / f'p{i}.log').read_text(errors='replace')[-1500:]}"
            for i, p in enumerate(self.procs)
        )

    def rig_metrics(self) -> dict:
        return json.loads((self.tmp / "rig" / "rig-metrics.json").read_text())

    def close(self) -> None:
        self.probe.shutdown()
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


@pytest.fixture
def running(tmp_path, vcan):
    """A rig and a controller that has been running for 20 ticks: ``(rigup, controller)``. A pair
    whose controller a stall of the emulated machine ended first (``feedback_lost``) is set up
    again, up to five times."""
    for attempt in range(5):
        folder = tmp_path / f"attempt{attempt}"
        folder.mkdir()
        r = VcanRigup(folder, vcan)
        ctrl = r.controller()
        if r.wait_running(ctrl):
            break
        r.close()
    else:
        pytest.fail(f"five controllers in a row ended in a feedback_lost safe stop:\n{r.logs()}")
    yield r, ctrl
    r.close()


def test_controller_killed_rig_watchdog_zeroes_torque(running):
    rigup, ctrl = running
    ctrl.send_signal(signal.SIGKILL)
    ctrl.wait(30)
    wait_for_frame(rigup.probe, 0x081)  # EMCY_1: the rig's SYNC-loss watchdog fired
    rigup.rig.send_signal(signal.SIGTERM)
    assert rigup.rig.wait(60) == 0
    (fault,) = rigup.rig_metrics()["faults"]
    assert fault["reason"] == "sync_loss" and fault["code"] == "0x8100"
    assert fault["periods_to_zero_torque"] >= SYNC_TIMEOUT_PERIODS


def test_rig_killed_controller_faults_after_holding(running):
    rigup, ctrl = running
    rigup.rig.send_signal(signal.SIGKILL)
    assert ctrl.wait(120) == 1
    summary = json.loads((rigup.tmp / "ctrl" / "controller.json").read_text())
    fault = summary["faults"][0]
    # held HOLD_TICKS ticks, faulted on the next
    assert fault["reason"] == "feedback_lost" and fault["detection_ticks"] == HOLD_TICKS + 1
