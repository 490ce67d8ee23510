"""Real time and real processes: remote bus, rig process, digests across transports, Ctrl-C.

No timing is asserted: these machines are shared and noisy. Runs that depend on wall time assert
only what holds whatever the load (they end, they reap their processes, they report statistics).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import can
import pytest
from helpers import sigint_default

from tools import session
from tools.buses import socketcan_unavailable
from tools.recorder import digest_frames
from tools.runconfig import resolve


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_lockstep_digest_equal_over_virtual_and_remote(tmp_path):
    virtual = session.run(resolve(None, {"duration_s": 0.5}), tmp_path / "virtual")
    remote = session.run(resolve(None, {"duration_s": 0.5, "bus": "remote", "rig": "process"}), tmp_path / "remote")
    inproc_remote = session.run(resolve(None, {"duration_s": 0.5, "bus": "remote", "rig": "inproc"}),
                                tmp_path / "inproc-remote")
    assert virtual.exit_code == remote.exit_code == inproc_remote.exit_code == 0
    assert virtual.metrics["trace_digest"] == remote.metrics["trace_digest"] == inproc_remote.metrics["trace_digest"]
    # the rig process wrote its own metrics, and every child was stopped
    assert remote.metrics["rig"]["syncs"] == 500
    for child in remote.metrics["children"].values():
        assert not pid_alive(child["pid"])


def test_realtime_cross_process_run_completes_and_reports(tmp_path):
    out = session.run(resolve(None, {"duration_s": 1.0, "mode": "realtime"}), tmp_path / "rt")
    m = out.metrics
    assert m["mode"] == "realtime" and m["rig_mode"] == "process" and m["bus"] == "remote"
    for key in ("lateness_us", "compute_us", "roundtrip_us"):
        assert set(m["loop"][key]) >= {"p50", "p99", "p999", "max"}
    assert m["late_commands"] is not None and "deadline_misses" in m
    assert set(m["children"]) == {"rig", "bus server"}
    for child in m["children"].values():
        assert not pid_alive(child["pid"])
    frames = list(can.LogReader(str(out.out_dir / "trace.log")))
    assert digest_frames(frames) == m["trace_digest"] and len(frames) == m["trace"]["frames"]


def test_realtime_without_misses_matches_lockstep(tmp_path):
    """At 100 Hz a deadline miss is unlikely even on a loaded machine; if one happens the
    equality does not apply (and the test says so instead of passing silently)."""
    overrides = {"duration_s": 1.0, "rate_hz": 100.0}
    lock = session.run(resolve(None, overrides), tmp_path / "lock")
    rt = session.run(resolve(None, {**overrides, "mode": "realtime", "rig": "inproc", "bus": "virtual"}),
                     tmp_path / "rt")
    m = rt.metrics
    if m["deadline_misses"] or m["late_commands"]:
        pytest.skip(f"machine too loaded: {m['deadline_misses']} misses, {m['late_commands']} late commands")
    assert m["trace_digest"] == lock.metrics["trace_digest"]


def test_rig_process_refuses_virtual_bus():
    from dbc.configfile import ConfigError

    with pytest.raises(ConfigError, match="rig process cannot join the in-process virtual bus"):
        resolve(None, {"rig": "process", "bus": "virtual"})


def test_sigint_to_demo_leaves_no_child_and_a_readable_trace(tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli.main", "demo", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=sigint_default)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (out / "trace.log").exists():
        time.sleep(0.1)
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    m = json.loads((out / "metrics.json").read_text())
    for child in m["children"].values():
        assert not pid_alive(child["pid"])
    frames = list(can.LogReader(str(out / "trace.log")))
    assert len(frames) == m["trace"]["frames"] > 0
    assert digest_frames(frames) == m["trace_digest"]
    # the drives were shut down before the processes stopped: the last frames are the shut-down
    names = [f.arbitration_id for f in frames[-4:]]
    assert 0x301 in names
    if not m["interrupted"] and m["faults"]:
        # a machine too slow for 1 kHz: the run had faulted (and shut down) before the signal came;
        # the signal was still counted and the exit is 130, but the interruption itself is untested
        pytest.skip(f"the demo faulted before the Ctrl-C arrived: {m['faults'][0]['detail']}")
    assert m["interrupted"] is True


def test_rig_subcommand_serves_until_sigterm(tmp_path):
    """`canrig rig` on a python-can-remote server: exits 0 on SIGTERM and writes rig-metrics.json."""
    server = subprocess.Popen([sys.executable, "-m", "tools.busserver"], stdout=subprocess.PIPE, text=True)
    try:
        url = server.stdout.readline().strip()
        rig = subprocess.Popen([sys.executable, "-m", "tools.cli.main", "rig", "--plant", "sea", "-i", "remote",
                                "-c", url, "--out", str(tmp_path)])
        ctrl = subprocess.run([sys.executable, "-m", "firmware_py", "-i", "remote", "-c", url, "--duration", "0.3"],
                              capture_output=True, text=True, timeout=60)
        assert ctrl.returncode == 0, ctrl.stderr
        rig.send_signal(signal.SIGTERM)
        assert rig.wait(30) == 0
        m = json.loads((tmp_path / "rig-metrics.json").read_text())
        assert m["syncs"] == 300 and m["frames_received"]["TORQUE_COMMAND_1"] == 300
    finally:
        server.terminate()
        server.wait(10)


@pytest.mark.skipif(socketcan_unavailable("vcan0") is not None, reason=f"SocketCAN: {socketcan_unavailable('vcan0')}")
def test_socketcan_vcan0_rig_process_matches_virtual(tmp_path):
    virtual = session.run(resolve(None, {"duration_s": 0.5}), tmp_path / "virtual")
    vcan = session.run(resolve(None, {"duration_s": 0.5, "interface": "socketcan", "channel": "vcan0",
                                      "bus": "external", "rig": "process"}), tmp_path / "vcan")
    assert vcan.exit_code == 0
    assert vcan.metrics["trace_digest"] == virtual.metrics["trace_digest"]
