"""Process faults: the controller, the rig and the bus server killed mid-run, on the hardware path.

Each test runs the processes a hardware user runs — a python-can-remote server on 127.0.0.1, a
standalone rig (``canrig rig``), the controller alone (``python -m canrig.firmware_py --mode
realtime``) — proves from the bus that the run is healthy (SYNCs answered by encoder frames with
their counter, torque commands flowing), then kills one process with SIGKILL. Every wait is on an
event (tests/hil.py). The time to zero torque is reported in SYNC periods; no wall-clock bound
is asserted beyond the watchdog's order of magnitude.
"""

from __future__ import annotations

import json
import signal
import subprocess

import pytest
from hil import EVENT_TIMEOUT_S, PY, Bench, answered_syncs, emcy

from canrig.dbc.codec import get_codec

#: Slack enough that a shared machine (two CPU hogs and other users) does not fault before the kill:
#: 50 Hz, and the last command held for up to HOLD ticks (200 ms) when feedback is late.
RATE = 50.0
HOLD = 10
HEALTHY_TICKS = 50


@pytest.fixture
def bench(tmp_path):
    b = Bench(tmp_path)
    yield b
    b.close()


def controller(bench: Bench, *flags: str, duration: float = 30.0) -> subprocess.Popen:
    """The controller alone in real time; its [controller] table holds the tolerance (HOLD)."""
    cfg = bench.tmp / "controller.toml"
    if not flags:
        cfg.write_text(f"[controller]\nhold_ticks = {HOLD}\n")
        flags = ("--config", str(cfg))
    return bench.start(
        "controller",
        [
            PY,
            "-m",
            "canrig.firmware_py",
            "--mode",
            "realtime",
            "--rate",
            str(RATE),
            "--duration",
            str(duration),
            "--out",
            str(bench.tmp / "ctrl"),
            *flags,
            *bench.bus_args(),
        ],
    )


def healthy(bench: Bench, ctrl: subprocess.Popen) -> None:
    """The run is healthy: HEALTHY_TICKS SYNCs answered with their counter, commands flowing."""
    bench.listener.wait(
        lambda frames: answered_syncs(HEALTHY_TICKS)(frames) or ctrl.poll() is not None, "a healthy run"
    )
    if ctrl.poll() is not None:
        pytest.fail(
            f"the controller ended (exit {ctrl.returncode}) before it could be killed: {bench.text('controller')}"
        )


def test_controller_killed_configured_rig_zeroes_torque(bench):
    """A rig told the run's rate and mode: 10 SYNC periods of silence fault it (EMCY 0x8100)."""
    cfg = bench.tmp / "config.toml"
    cfg.write_text(f'[run]\nmode = "realtime"\nrate_hz = {RATE}\n[controller]\nhold_ticks = {HOLD}\n')
    rig = bench.rig("--config", str(cfg), "--out", str(bench.tmp / "rig"))
    ctrl = controller(bench, "--config", str(cfg))
    healthy(bench, ctrl)
    ctrl.send_signal(signal.SIGKILL)
    ctrl.wait(30)
    frame = bench.listener.wait(emcy(), "the rig's EMCY after the controller died")
    rig.send_signal(signal.SIGTERM)
    assert rig.wait(30) == 0
    m = json.loads((bench.tmp / "rig" / "rig-metrics.json").read_text())
    (fault,) = m["faults"]
    assert fault["reason"] == "sync_loss" and fault["code"] == "0x8100"
    # the configured 10 periods of silence (from the last valid command, latched a period before the
    # last SYNC), measured in SYNC periods of wall time
    assert fault["periods_to_zero_torque"] >= 9
    assert get_codec()["EMCY_1"].decode(frame.data)[3] == int(fault["periods_to_zero_torque"])
    print(f"controller killed: torque zero after {fault['periods_to_zero_torque']:.1f} SYNC periods")


def test_controller_killed_default_rig_zeroes_torque_within_10_periods(bench):
    """The rig a hardware user starts: ``canrig rig`` with bus arguments only. Left by a dead
    controller it must zero torque within 10 cycle periods (plus the detection latency of its
    receive poll): the EMCY's detail word carries the periods to zero torque."""
    bench.rig()
    ctrl = controller(bench)
    healthy(bench, ctrl)
    ctrl.send_signal(signal.SIGKILL)
    ctrl.wait(30)
    frame = bench.listener.wait(emcy(), "the rig's EMCY after the controller died", timeout_s=EVENT_TIMEOUT_S)
    code, _register, _counter, periods = get_codec()["EMCY_1"].decode(frame.data)
    if code != 0x8100:
        pytest.fail(f"expected EMCY 0x8100 (SYNC timeout), got 0x{code:04X}")
    print(f"default rig, controller killed: torque zero after {periods} periods")
    assert periods <= 10 + 10, f"torque zero only after {periods} periods (the cycle-period watchdog allows 10)"


def test_rig_killed_controller_faults_after_holding(bench):
    rig = bench.rig()
    ctrl = controller(bench)
    healthy(bench, ctrl)
    rig.send_signal(signal.SIGKILL)
    rig.wait(30)
    assert ctrl.wait(EVENT_TIMEOUT_S) == 1
    summary = json.loads((bench.tmp / "ctrl" / "controller.json").read_text())
    fault = summary["faults"][0]
    assert fault["reason"] == "feedback_lost" and fault["detection_ticks"] == HOLD + 1  # held HOLD, faulted on the next
    assert summary["ticks"] + summary["held_ticks"] >= HEALTHY_TICKS  # fresh or held: it ran that long
    print(f"rig killed: controller faulted at tick {fault['tick']} after {fault['detection_ticks']} ticks")


def test_bus_server_killed_both_ends_fault(bench):
    rig = bench.rig("--out", str(bench.tmp / "rig"))
    ctrl = controller(bench)
    healthy(bench, ctrl)
    bench.server.send_signal(signal.SIGKILL)
    assert ctrl.wait(EVENT_TIMEOUT_S) == 1
    assert rig.wait(EVENT_TIMEOUT_S) == 1
    m = json.loads((bench.tmp / "rig" / "rig-metrics.json").read_text())
    (fault,) = m["faults"]
    assert fault["reason"] == "bus_lost"
    summary = json.loads((bench.tmp / "ctrl" / "controller.json").read_text())
    assert summary["faults"][0]["reason"] in ("bus_error", "feedback_lost")
    assert "bus connection lost" in bench.text("rig")
    print(
        f"bus server killed: rig zero torque after {fault['periods_to_zero_torque']} periods; "
        f"controller: {summary['faults'][0]['reason']}"
    )


def test_a_killed_canrig_leaves_no_orphan(tmp_path):
    """README: children of `canrig run` die with it (PR_SET_PDEATHSIG), even when it is killed with
    SIGKILL and cannot stop them itself."""
    import os
    import time

    from helpers import LineReader

    cfg = tmp_path / "hold.toml"
    cfg.write_text(f"[controller]\nhold_ticks = {HOLD}\n")
    proc = subprocess.Popen(
        [
            PY,
            "-m",
            "canrig.tools.cli.main",
            "run",
            "--mode",
            "realtime",
            "--rate",
            str(RATE),
            "--duration",
            "120",
            "--config",
            str(cfg),
            "--out",
            str(tmp_path / "run"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    err = LineReader(proc.stderr)
    children: list[int] = []
    try:
        err.wait(r"\d+/6000 ticks")  # running: the bus server and the rig process are up
        children = [int(p) for p in open(f"/proc/{proc.pid}/task/{proc.pid}/children").read().split()]
        assert len(children) == 2, children  # bus server, rig
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        end = time.monotonic() + EVENT_TIMEOUT_S
        alive = children
        while alive and time.monotonic() < end:
            alive = [p for p in alive if os.path.exists(f"/proc/{p}") and "Z" not in _state(p)]
            time.sleep(0.05)
        assert alive == [], f"orphans left: {alive}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in children:  # a failed test must not leave them running either
            if os.path.exists(f"/proc/{pid}") and _state(pid) not in ("Z", "gone"):
                os.kill(pid, signal.SIGTERM)


def _state(pid: int) -> str:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "gone"
