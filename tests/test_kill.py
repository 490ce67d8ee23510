"""Process faults: the rig, the bus server and the controller killed mid-run.

Each runs the three real processes (python-can-remote server on 127.0.0.1, ``python -m rig_sim``,
``python -m firmware_py --mode realtime``) and kills one with SIGKILL. The time to zero torque is
reported in SYNC periods (``periods_to_zero_torque``); no wall-clock bound is asserted.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

PY = sys.executable


class Rigup:
    """Bus server + rig process (+ controller process) for one test; everything stopped after."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.cfg = tmp / "config.toml"
        # 250 Hz: slack enough that a slow, shared machine does not fault before the kill
        self.cfg.write_text('[run]\nmode = "realtime"\nrate_hz = 250.0\n')
        self.procs: list[subprocess.Popen] = []
        # as canrig starts them in real time: under SCHED_FIFO where allowed (they block, never spin)
        self.server = self._start([PY, "-m", "tools.busserver", "--sched-fifo", "10"], stdout=subprocess.PIPE)
        self.url = self.server.stdout.readline().decode().strip()
        self.rig = self._start([PY, "-m", "rig_sim", "--config", str(self.cfg), "--out", str(tmp / "rig"),
                                "--sched-fifo", "10", "-i", "remote", "-c", self.url])
        time.sleep(0.5)

    def _start(self, argv, **kw) -> subprocess.Popen:
        p = subprocess.Popen(argv, stderr=open(self.tmp / f"p{len(self.procs)}.log", "wb"), **kw)
        self.procs.append(p)
        return p

    def controller(self, duration: float = 5.0) -> subprocess.Popen:
        return self._start([PY, "-m", "firmware_py", "--config", str(self.cfg), "--duration", str(duration),
                            "--out", str(self.tmp / "ctrl"), "-i", "remote", "-c", self.url])

    def wait_running(self) -> None:
        """Let the controller boot, enable the drive and run about a second of ticks."""
        time.sleep(1.5)

    def rig_metrics(self) -> dict:
        return json.loads((self.tmp / "rig" / "rig-metrics.json").read_text())

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


@pytest.fixture
def rigup(tmp_path):
    r = Rigup(tmp_path)
    yield r
    r.close()


def test_controller_killed_rig_watchdog_zeroes_torque(rigup):
    ctrl = rigup.controller()
    rigup.wait_running()
    assert ctrl.poll() is None, "the controller ended before it could be killed"
    ctrl.send_signal(signal.SIGKILL)
    ctrl.wait(10)
    time.sleep(0.5)
    rigup.rig.send_signal(signal.SIGTERM)
    assert rigup.rig.wait(10) == 0
    m = rigup.rig_metrics()
    (fault,) = m["faults"]
    assert fault["reason"] == "sync_loss" and fault["code"] == "0x8100"
    # at least the configured 10 periods of silence, measured in SYNC periods of wall time
    assert fault["periods_to_zero_torque"] >= 10
    print(f"controller killed: torque zero after {fault['periods_to_zero_torque']:.1f} SYNC periods")


def test_rig_killed_controller_faults_after_holding(rigup):
    ctrl = rigup.controller()
    rigup.wait_running()
    rigup.rig.send_signal(signal.SIGKILL)
    assert ctrl.wait(30) == 1
    summary = json.loads((rigup.tmp / "ctrl" / "controller.json").read_text())
    fault = summary["faults"][0]
    assert fault["reason"] == "feedback_lost" and fault["detection_ticks"] == 3  # held 2 ticks, faulted on the 3rd
    print(f"rig killed: controller faulted at tick {fault['tick']} after {fault['detection_ticks']} ticks")


def test_bus_server_killed_both_ends_fault(rigup):
    ctrl = rigup.controller()
    rigup.wait_running()
    rigup.server.send_signal(signal.SIGKILL)
    assert ctrl.wait(30) == 1
    assert rigup.rig.wait(30) == 1
    m = rigup.rig_metrics()
    (fault,) = m["faults"]
    assert fault["reason"] == "bus_lost"
    summary = json.loads((rigup.tmp / "ctrl" / "controller.json").read_text())
    assert summary["faults"][0]["reason"] in ("bus_error", "feedback_lost")
    print(f"bus server killed: rig zero torque after {fault['periods_to_zero_torque']} periods; "
          f"controller: {summary['faults'][0]['reason']}")
