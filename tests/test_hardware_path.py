"""The hardware path: ``canrig run --rig none`` against a standalone rig over python-can-remote.

This is the path a hardware user takes — something canrig did not start answers on an external
bus — run end to end by the suite: a bus server, a default (flagless) ``canrig rig``, and
``canrig run --rig none -i remote -c URL``. The run must complete with every metrics key filled
(``rig`` and ``late_commands`` from what the bus showed, tools/bus/view.py) and its counts must
reconcile. Both start orders: the rig up first (the controller resets it with NMT reset
communication and gets its boot-up heartbeat), and the controller first (the rig boots later and
announces itself). Waits are events on the bus (tests/hil.py).
"""

from __future__ import annotations

import json
import subprocess

import can
import pytest
from hil import PY, Bench, boot_up

from canrig.dbc.codec import get_codec
from canrig.tools.replay.rig import format_rig_report, replay_rig
from canrig.tools.trace.recorder import digest_frames

CODEC = get_codec()
NMT_RESET = bytes((0x82, 0x00))  # NMT reset communication, all nodes


@pytest.fixture
def bench(tmp_path):
    b = Bench(tmp_path)
    yield b
    b.close()


def run_none(bench: Bench, *flags: str) -> list[str]:
    return [
        PY,
        "-m",
        "canrig.tools.cli.main",
        "run",
        "--no-plot",
        "--rig",
        "none",
        *bench.bus_args(),
        "--out",
        str(bench.tmp / "run"),
        "--quiet",
        *flags,
    ]


def check_run_folder(bench: Bench, mode: str) -> dict:
    """Every metrics key filled, the counts reconciled, the trace complete."""
    out = bench.tmp / "run"
    m = json.loads((out / "metrics.json").read_text())
    assert m["completed"] and m["faults"] == [] and m["mode"] == mode and m["rig_mode"] == "none"
    empty = sorted(k for k, v in m.items() if v is None)
    assert empty == [], f"metrics keys without a value on the hardware path: {empty}"
    assert ("loop" in m) == (mode == "realtime")
    rec = m["trace"]["reconciliation"]
    assert rec["ok"], rec["mismatches"]
    assert rec["rig_sent"] == sum(m["rig"]["frames_sent"].values()) > 0
    assert rec["sent"] == rec["recorded"] == m["trace"]["frames"]
    rig = m["rig"]
    assert rig["source"] == "bus" and rig["faults"] == [] and m["late_commands"] == rig["late_commands"] == 0
    # every SYNC answered by an encoder frame; each SYNC a fresh or a held command (real time may hold)
    assert rig["frames_sent"]["ENCODERS_1"] == rig["syncs"] == m["ticks"] + m["held_ticks"]
    assert rig["frames_received"] == m["frames"]["sent"]
    frames = list(can.LogReader(str(out / "trace.log")))
    assert len(frames) == m["trace"]["frames"] and digest_frames(frames) == m["trace_digest"]
    return m


@pytest.mark.parametrize(
    "mode,flags",
    [
        ("lockstep", ["--duration", "0.5"]),
        # 50 Hz, the last command held for up to 10 ticks (200 ms): slack that a shared machine keeps
        ("realtime", ["--mode", "realtime", "--rate", "50", "--duration", "1", "--config", "TOLERANT"]),
    ],
    ids=["lockstep", "realtime"],
)
def test_rig_none_against_a_standalone_rig_booted_first(bench, mode, flags):
    """The rig is up before the controller: the controller's NMT reset communication makes it boot
    again. At the default rate (the one a flagless rig assumes) the rig replays identical from the
    controller's own trace (``canrig replay --rig``)."""
    bench.rig()
    tolerant = bench.tmp / "tolerant.toml"
    tolerant.write_text("[controller]\nhold_ticks = 10\n")
    flags = [str(tolerant) if f == "TOLERANT" else f for f in flags]
    res = subprocess.run(run_none(bench, *flags), capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    m = check_run_folder(bench, mode)
    frames = list(can.LogReader(str(bench.tmp / "run" / "trace.log")))
    # the drive beats on its own wall-clock timer from power-on: only its heartbeats may come first
    first = next(i for i, f in enumerate(frames) if f.arbitration_id != 0x701)
    assert all(bytes(f.data) == b"\x7f" for f in frames[:first])
    assert frames[first].arbitration_id == CODEC["NMT"].frame_id and bytes(frames[first].data) == NMT_RESET
    if mode == "lockstep":
        report = replay_rig(bench.tmp / "run" / "trace.log")
        assert report.identical, format_rig_report(report)
        # all but its wall-clock heartbeats before its master said "lockstep" (no SYNC before them)
        assert report.frames_identical + report.rig_frames_not_compared == sum(m["rig"]["frames_sent"].values())


def test_a_default_rig_integrates_the_runs_period(bench):
    """At 500 Hz the rig must integrate 2 ms per SYNC: its answers then replay identical against the
    run's own configuration. Today the flagless rig integrates 1 ms and the replay says where its
    answer first moved."""
    bench.rig()
    res = subprocess.run(run_none(bench, "--rate", "500", "--duration", "0.5"), capture_output=True, text=True)
    if res.returncode != 0:
        pytest.fail(res.stderr)
    report = replay_rig(bench.tmp / "run" / "trace.log")
    print(format_rig_report(report))
    assert report.identical, format_rig_report(report)


def test_rig_none_waits_for_a_rig_that_boots_after_it(bench):
    """The controller starts first (a drive powered on later): its NMT reset reaches nobody, and it
    waits (bootup_timeout_s) for the boot-up heartbeat the rig sends when it comes up."""
    ctrl = bench.start("run", run_none(bench, "--duration", "0.5"))
    bench.listener.wait(
        lambda frames: any(f.arbitration_id == 0 and bytes(f.data) == NMT_RESET for f in frames) or ctrl.poll(),
        "the controller's NMT reset communication",
    )
    assert ctrl.poll() is None, bench.text("run")
    bench.rig()
    assert ctrl.wait(300) == 0, bench.text("run")
    check_run_folder(bench, "lockstep")
    assert bench.listener.wait(boot_up(), "the rig's boot-up")
