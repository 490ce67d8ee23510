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

import can
import pytest
from helpers import NO_PLOT, LineReader, assert_drives_shut_down_last, at_a_rate_the_machine_keeps, sigint_default
from hil import Bench

from canrig.firmware_py.apps import APPS
from canrig.firmware_py.laws.registry import laws_for
from canrig.tools.run import session
from canrig.tools.run.config import resolve
from canrig.tools.trace.recorder import digest_frames


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_lockstep_digest_equal_over_virtual_and_remote(tmp_path):
    virtual = session.run(resolve(None, {"duration_s": 0.5}), tmp_path / "virtual", options=NO_PLOT)
    remote = session.run(
        resolve(None, {"duration_s": 0.5, "bus": "remote", "rig": "process"}), tmp_path / "remote", options=NO_PLOT
    )
    inproc_remote = session.run(
        resolve(None, {"duration_s": 0.5, "bus": "remote", "rig": "inproc"}),
        tmp_path / "inproc-remote",
        options=NO_PLOT,
    )
    assert virtual.exit_code == remote.exit_code == inproc_remote.exit_code == 0
    assert virtual.metrics["trace_digest"] == remote.metrics["trace_digest"] == inproc_remote.metrics["trace_digest"]
    # the rig process wrote its own metrics, and every child was stopped
    assert remote.metrics["rig"]["syncs"] == 500
    assert remote.metrics["trace"]["reconciliation"]["ok"] and remote.metrics["late_commands"] == 0
    for child in remote.metrics["children"].values():
        assert not pid_alive(child["pid"])


LAWS = [(plant, law) for plant in sorted(APPS) for law in laws_for(plant)]


def test_every_law_is_tested():
    """The parametrisation below covers every law of every plant, the identification law included."""
    assert sorted(LAWS) == sorted(
        [("arm2", "atan"), ("arm2", "tanh"), ("arm2", "linear")]
        + [("sea", law) for law in ("rise-fir", "rise-zvdd", "rise", "sgc", "ogc", "esc", "identify")]
    )


@pytest.mark.parametrize(("plant", "law"), LAWS, ids=[f"{p}-{w}" for p, w in LAWS])
def test_every_laws_lockstep_digest_is_the_same_with_the_rig_a_process(tmp_path, plant, law):
    """Every law, 100 ticks with the rig a process of its own over the remote bus: the trace of the
    in-process virtual bus, every frame reconciled. (Through the kernel, one law per plant:
    tests/test_socketcan_bus.py, in `make test-socketcan`'s VM.)"""
    overrides = {"plant": plant, "law": law, "duration_s": 0.1}
    virtual = session.run(resolve(None, overrides), tmp_path / "virtual", options=NO_PLOT)
    remote = session.run(
        resolve(None, {**overrides, "rig": "process", "bus": "remote"}), tmp_path / "remote", options=NO_PLOT
    )
    assert virtual.exit_code == remote.exit_code == 0
    m = remote.metrics
    assert m["ticks"] == 100 and m["rig"]["syncs"] == m["ticks"]
    assert m["trace_digest"] == virtual.metrics["trace_digest"]
    assert m["trace"]["reconciliation"]["ok"], m["trace"]["reconciliation"]


def test_two_drive_enable_sequence_does_not_depend_on_the_transport(tmp_path):
    """The arm's two drives answer each enable step with a statusword each; the next step waits for
    both, so a rig process (whose two answers arrive with any delay between them) gives the virtual
    bus's trace. Waiting for either drive made this digest differ in about two runs of three."""
    overrides = {"plant": "arm2", "law": "atan", "duration_s": 0.2}
    virtual = session.run(resolve(None, overrides), tmp_path / "virtual", options=NO_PLOT)
    for i in range(3):
        remote = session.run(
            resolve(None, {**overrides, "rig": "process", "bus": "remote"}), tmp_path / f"remote{i}", options=NO_PLOT
        )
        assert remote.exit_code == 0
        assert remote.metrics["trace_digest"] == virtual.metrics["trace_digest"], f"run {i}"
    assert virtual.metrics["frames"]["sent"]["CONTROLWORD_1"] == virtual.metrics["frames"]["sent"]["CONTROLWORD_2"] == 4


def _after_nmt_start(path):
    """The frames from NMT start on, the drives' heartbeats aside: a drive on a real-time bus beats on
    its own (wall-clock) 0x1017 timer, in lockstep with the SYNC (docs/hardware.md)."""
    frames = [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(str(path))]
    start = frames.index((0x000, b"\x01\x00"))
    return [f for f in frames[start:] if f[0] not in (0x701, 0x702)]


def _tolerant(tmp_path, hold: int = 10):
    """A configuration that holds the last command for up to *hold* ticks (a shared machine)."""
    cfg = tmp_path / "tolerant.toml"
    cfg.write_text(f"[controller]\nhold_ticks = {hold}\n")
    return cfg


def test_realtime_cross_process_run_completes_and_reports(tmp_path):
    out = session.run(
        resolve(_tolerant(tmp_path), {"duration_s": 1.0, "mode": "realtime", "rate_hz": 100.0}),
        tmp_path / "rt",
        options=NO_PLOT,
    )
    m = out.metrics
    assert out.exit_code == 0 and m["completed"] and m["faults"] == [], m["faults"]
    assert m["mode"] == "realtime" and m["rig_mode"] == "process" and m["bus"] == "remote"
    # every planned tick ran (a fresh or a held command) or was skipped by the overrun policy
    assert m["ticks"] + m["held_ticks"] + m["loop"]["skipped_ticks"] == m["ticks_planned"] == 100
    assert m["rig"]["syncs"] == m["ticks"] + m["held_ticks"]
    for key in ("lateness_us", "compute_us", "roundtrip_us"):
        assert set(m["loop"][key]) >= {"p50", "p99", "p999", "max"}
        assert m["loop"][key]["n"] == m["ticks"] + m["held_ticks"] * (key == "lateness_us")
    assert m["late_commands"] == m["rig"]["late_commands"] == 0 and m["trace"]["reconciliation"]["ok"]
    assert set(m["children"]) == {"rig", "bus server"}
    for child in m["children"].values():
        assert not pid_alive(child["pid"]) and child["exit_status"] == 0
    frames = list(can.LogReader(str(out.out_dir / "trace.log")))
    assert digest_frames(frames) == m["trace_digest"] and len(frames) == m["trace"]["frames"]


def test_realtime_without_misses_matches_lockstep(tmp_path):
    """A real-time run that missed no deadline is the lockstep run, frame for frame. On a busy
    machine the rate is lowered until a run keeps up (never skipped)."""

    def attempt(rate: float):
        overrides = {"duration_s": 50 / rate, "rate_hz": rate}  # 50 ticks
        rt = session.run(
            resolve(None, {**overrides, "mode": "realtime", "rig": "inproc", "bus": "virtual"}),
            tmp_path / f"rt-{rate:g}",
            options=NO_PLOT,
        )
        m = rt.metrics
        missed = m["deadline_misses"] or m["late_commands"] or m["held_ticks"]
        return (overrides, rt), (f"{m['deadline_misses']} misses, {m['held_ticks']} held" if missed else None)

    rate, (overrides, _rt) = at_a_rate_the_machine_keeps(attempt, rates=(200.0, 100.0, 50.0))
    session.run(resolve(None, overrides), tmp_path / "lock", options=NO_PLOT)
    # the bring-up tells the drive the mode (0x2F10: 1 in lockstep, 0 in real time); from NMT start
    # on, the two traces are the same frames but the drive's heartbeats (its own timer in real time)
    lock_frames = _after_nmt_start(tmp_path / "lock" / "trace.log")
    rt_frames = _after_nmt_start(tmp_path / f"rt-{rate:g}" / "trace.log")
    assert rt_frames == lock_frames and len(lock_frames) > 100


def test_rig_process_refuses_virtual_bus():
    from canrig.runtime.configfile import ConfigError

    with pytest.raises(ConfigError, match="rig process cannot join the in-process virtual bus"):
        resolve(None, {"rig": "process", "bus": "virtual"})


def test_sigint_to_a_real_time_run_leaves_no_child_and_a_readable_trace(tmp_path):
    """The demo's topology (real time, a rig process on a python-can-remote server that canrig
    starts; ``canrig demo`` is this at 1 kHz) at a rate a shared machine keeps: Ctrl-C once the run
    reports progress (a line on its stderr pipe) interrupts it at a safe point."""
    out = tmp_path / "rt"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "canrig.tools.cli.main",
            "run",
            "--mode",
            "realtime",
            "--rate",
            "100",
            "--duration",
            "120",
            "--config",
            str(_tolerant(tmp_path)),
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )
    err = LineReader(proc.stderr)
    try:
        err.wait(r"\d+/12000 ticks")  # the progress line: the loop is running
        proc.send_signal(signal.SIGINT)
        proc.stdout.read()
        assert proc.wait(120) == 130, err.text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    m = json.loads((out / "metrics.json").read_text())
    assert m["interrupted"] is True and m["faults"] == [], m["faults"]
    assert 0 < m["ticks"] < 12000
    for child in m["children"].values():
        assert not pid_alive(child["pid"])
    frames = list(can.LogReader(str(out / "trace.log")))
    assert len(frames) == m["trace"]["frames"] > 0
    assert digest_frames(frames) == m["trace_digest"] and m["trace"]["reconciliation"]["ok"]
    # the drives were shut down before the processes stopped: the trace ends with the shut-down
    assert_drives_shut_down_last(frames)


def test_rig_subcommand_serves_until_sigterm(tmp_path):
    """`canrig rig` on a python-can-remote server: exits 0 on SIGTERM and writes rig-metrics.json."""
    bench = Bench(tmp_path)
    try:
        rig = bench.rig("--plant", "sea", "--out", str(tmp_path / "rig"))  # returns once it booted
        ctrl = subprocess.run(
            [sys.executable, "-m", "canrig.firmware_py", *bench.bus_args(), "--duration", "0.3"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert ctrl.returncode == 0, ctrl.stderr
        rig.send_signal(signal.SIGTERM)
        assert rig.wait(30) == 0
        m = json.loads((tmp_path / "rig" / "rig-metrics.json").read_text())
        assert m["syncs"] == 300 and m["frames_received"]["TORQUE_COMMAND_1"] == 300
    finally:
        bench.close()
