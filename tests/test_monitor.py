"""``canrig monitor``: the decoded state, the views, and the monitor against running loops.

The acceptance: against a real-time run over the remote bus (rig process, python-can-remote
server on 127.0.0.1) the monitor decodes every frame (its count equals the run's trace frame
count), the run's trace is unchanged by its presence (it replays identical, misses and all; and
when the run has no deadline misses, which a 100 Hz sgc run has on most hosts, its frames equal the
same run's in lockstep), and the terminal view runs without a display. Ctrl-C ends it cleanly with
the record file complete.
"""

from __future__ import annotations

import io
import json
import re
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import can
import pytest
from helpers import sigint_default
from remote_bus import remote_server, stop

from canrig.dbc.codec import get_codec
from canrig.tools.cli.main import main
from canrig.tools.monitor.listen import ListenOnly, MonitorOptions, run_monitor
from canrig.tools.monitor.state import MonitorState
from canrig.tools.monitor.views import rich_view, status_line, summary_lines
from canrig.tools.replay import format_report, replay_trace
from canrig.tools.replay.frames import is_controller_frame
from canrig.tools.trace.reader import read_trace
from canrig.tools.trace.recorder import digest_frames

GOLDEN = Path(__file__).parent / "data" / "traces"


def _golden(name: str) -> tuple[list[can.Message], dict]:
    frames = [f.msg for f in read_trace(GOLDEN / name / "trace.log.gz")]
    return frames, json.loads((GOLDEN / name / "metrics.json").read_text())


def test_state_decodes_every_frame_of_a_run():
    frames, metrics = _golden("sea-rise-fir")
    st = MonitorState()
    for msg in frames:
        st.feed(msg)
    assert st.frames == st.decoded == metrics["trace"]["frames"] and not st.undecodable
    assert dict(st.per_message) == metrics["trace"]["per_message"]
    node = st.nodes[1]
    assert node.q_rad == pytest.approx(metrics["joints"][0]["final_position_rad"], abs=1e-4)
    assert node.theta_rad == pytest.approx(0.78, abs=0.01) and node.torque_cmd_nm is not None
    assert st.sync.nominal_s == pytest.approx(1e-3)  # the golden trace is stamped with SYNC time
    late = st.sync.lateness_us()
    assert late is not None and abs(late["p99"]) < 1.0
    assert [e.text for e in st.events if e.kind == "nmt"] == ["NMT start to all nodes"]
    assert any("OPERATION_ENABLED -> READY_TO_SWITCH_ON" in e.text for e in st.events)  # the shut-down
    assert not st.faults


def test_state_decodes_the_arm_and_reports_faults_and_bad_frames():
    frames, metrics = _golden("arm2-atan")
    st = MonitorState()
    for msg in frames:
        st.feed(msg)
    assert st.decoded == metrics["trace"]["frames"] and set(st.nodes) == {1, 2}
    assert st.nodes[2].q_rad is not None and st.nodes[2].theta_rad is None
    codec = get_codec()
    t = frames[-1].timestamp + 0.001
    emcy = codec["EMCY_1"]
    st.feed(
        can.Message(
            timestamp=t, arbitration_id=emcy.frame_id, data=emcy.encode((0x8250, 0x11, 7, 3)), is_extended_id=False
        )
    )
    status = codec["STATUS_1"]
    st.feed(
        can.Message(
            timestamp=t,
            arbitration_id=status.frame_id,
            data=status.encode((0x0218, 0.0, 0x8250, 7)),
            is_extended_id=False,
        )
    )
    assert [e.kind for e in st.faults] == ["emcy", "fault"]
    assert "RPDO" in st.faults[0].text.upper() or "0x8250" in st.faults[0].text
    bad = bytearray(status.encode((0x0237, 1.0, 0, 8)))
    bad[-1] ^= 0xFF
    st.feed(can.Message(timestamp=t, arbitration_id=status.frame_id, data=bytes(bad), is_extended_id=False))
    st.feed(can.Message(timestamp=t, arbitration_id=0x123, data=b"\x00", is_extended_id=False))
    assert st.undecodable == {"crc": 1, "not_in_dbc": 1}


def test_listen_only_cannot_send(channel):
    bus = can.Bus(interface="virtual", channel=channel)
    ro = ListenOnly(bus)
    assert not hasattr(ro, "send")
    ro.shutdown()


def test_views_render_without_a_display():
    frames, _ = _golden("sea-rise-fir")
    st = MonitorState()
    for msg in frames:
        st.feed(msg)
    assert "node 1: q" in status_line(st) and "lateness" in status_line(st)
    assert summary_lines(st)[0].startswith(f"monitor: {len(frames)} frames")
    from rich.console import Console

    buf = io.StringIO()
    Console(file=buf, width=160).print(rich_view(st))
    text = buf.getvalue()
    assert ("ENCODERS_1" in text and "OPERATION" in text) or "READY_TO_SWITCH_ON" in text


def test_live_plot_draws_a_frame(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from canrig.tools.monitor.liveplot import draw, make_figure

    frames, _ = _golden("sea-rise-fir")
    st = MonitorState()
    for msg in frames:
        st.feed(msg)
    fig, art = make_figure()
    draw(st, art)
    fig.savefig(tmp_path / "frame.png")
    assert (tmp_path / "frame.png").stat().st_size > 20_000
    assert len(art["q"].get_xdata()) > 1000


def test_run_monitor_on_a_virtual_bus_records_the_same_frames(channel, tmp_path):
    frames, metrics = _golden("sea-rise-fir")
    rx = can.Bus(interface="virtual", channel=channel)
    tx = can.Bus(interface="virtual", channel=channel)
    for msg in frames:
        tx.send(msg)
    out = io.StringIO()
    code, st = run_monitor(rx, MonitorOptions(view="plain", record=tmp_path / "rec.blf", idle_exit_s=0.3), out=out)
    tx.shutdown()
    assert code == 0 and st.decoded == len(frames)
    rec = [f.msg for f in read_trace(tmp_path / "rec.blf")]
    assert digest_frames(rec) == metrics["trace_digest"]
    assert "monitor stopped: bus quiet" in out.getvalue()


def _monitor_proc(url: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "canrig.tools.cli.main", "monitor", "--url", url, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )


def _wait_ready(path: Path, proc: subprocess.Popen, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the monitor did not join the bus"
        time.sleep(0.02)


def _from_nmt_start(msgs: list) -> list[tuple[int, bytes]]:
    """From NMT start on, the drives' heartbeats aside (in real time they run on the drive's own timer)."""
    frames = [(m.arbitration_id, bytes(m.data)) for m in msgs]
    return [f for f in frames[frames.index((0x000, b"\x01\x00")) :] if f[0] not in (0x701, 0x702)]


def _counted(stdout: str) -> int:
    m = re.search(r"monitor: (\d+) frames in [\d.]+ s, (\d+) decoded", stdout)
    assert m, stdout[-2000:]
    assert m[1] == m[2], m[0]
    return int(m[2])


def test_monitor_against_a_real_time_run_over_the_remote_bus(tmp_path, sea_run):
    """Two monitors (plain, and the rich terminal view writing to a pipe) on the run's server."""
    cfg = tmp_path / "run.toml"
    # a low rate keeps the loaded machine from missing deadlines; the PD regulator sgc runs clean at
    # 100 Hz (RISE with its 1 kHz gains saturates there, and sgc at 50 Hz trips the plausibility check)
    # 1.5 s: the plain view's status line (every second) and the rich view need no more; the monitors
    # leave 1.5 s after the last frame (a host stall that long would end the 100 Hz run first)
    cfg.write_text('[run]\nlaw = "sgc"\nduration_s = 1.5\nrate_hz = 100.0\n', encoding="utf-8")
    assert main(["run", "--no-plot", "--config", str(cfg), "--out", str(tmp_path / "lockstep"), "--quiet"]) == 0
    for attempt in range(5):
        with remote_server(sched_fifo=10) as url:  # as canrig run starts its own for real time
            plain = _monitor_proc(
                url,
                "--plain",
                "--record",
                str(tmp_path / f"rec{attempt}.log"),
                "--idle-exit",
                "1.5",
                "--ready-file",
                str(tmp_path / f"p{attempt}"),
            )
            term = _monitor_proc(
                url, "--view", "terminal", "--idle-exit", "1.5", "--ready-file", str(tmp_path / f"t{attempt}")
            )
            try:
                _wait_ready(tmp_path / f"p{attempt}", plain)
                _wait_ready(tmp_path / f"t{attempt}", term)
                run_dir = tmp_path / f"rt{attempt}"
                argv = [
                    "run",
                    "--no-plot",
                    "--config",
                    str(cfg),
                    "--mode",
                    "realtime",
                    "-i",
                    "remote",
                    "-c",
                    url,
                    "--rig",
                    "process",
                ]
                # a host stall can fault the run (exit 1): the monitors must still have seen it all
                code = main([*argv, "--out", str(run_dir), "--quiet"])
                p_out, p_err = plain.communicate(timeout=60)
                t_out, t_err = term.communicate(timeout=60)
            finally:
                stop(plain)
                stop(term)
        m = json.loads((run_dir / "metrics.json").read_text())
        assert code == 0 or (code == 1 and m["faults"]), (code, m["faults"])
        frames = m["trace"]["frames"]
        assert plain.returncode == 0 and term.returncode == 0, (p_err, t_err)
        assert _counted(p_out) == frames and _counted(t_out) == frames
        rec = [f.msg for f in read_trace(tmp_path / f"rec{attempt}.log")]
        own = [f.msg for f in read_trace(run_dir / "trace.log")]
        assert len(rec) == frames
        # a third node may see the two senders' frames interleaved differently; each sender's own
        # frames arrive in the order it sent them
        for sender in (True, False):
            mine = [x for x in own if is_controller_frame(x) is sender]
            seen = [x for x in rec if is_controller_frame(x) is sender]
            assert digest_frames(seen) == digest_frames(mine)
        assert "canrig monitor" in t_out and "ENCODERS_1" in t_out  # the rich view, rendered to a pipe
        assert "node 1: q" in p_out
        # whatever the host did to the run, its trace is one the controller explains: the replay
        # reproduces its real-time decisions (misses, held ticks, a fault) frame for frame
        report = replay_trace(run_dir / "trace.log")
        assert report.identical, format_report(report)
        if code == 0 and m["deadline_misses"] == 0 and not m.get("late_commands"):
            # the bring-up tells the drive the mode (0x2F10), so the traces are equal from NMT start on
            ref = [f.msg for f in read_trace(tmp_path / "lockstep" / "trace.log")]
            assert _from_nmt_start(own) == _from_nmt_start(ref)
            return
    # a host that stalled all five runs: each was checked above against its own replay (which holds
    # whatever the misses); only the comparison with the lockstep run needs a clean one
    warnings.warn("five real-time runs at 100 Hz missed deadlines: compared with their replays only", stacklevel=1)


def test_ctrl_c_ends_the_monitor_with_its_record_complete(tmp_path):
    rec = tmp_path / "rec.log.gz"
    with remote_server() as url:
        mon = _monitor_proc(url, "--plain", "--record", str(rec), "--ready-file", str(tmp_path / "ready"))
        run = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "canrig.tools.cli.main",
                "run",
                "--no-plot",
                "--duration",
                "20",
                "-i",
                "remote",
                "-c",
                url,
                "--rig",
                "process",
                "--out",
                str(tmp_path / "run"),
                "--quiet",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            preexec_fn=sigint_default,
        )
        try:
            _wait_ready(tmp_path / "ready", mon)
            deadline = time.monotonic() + 60
            assert mon.stdout is not None
            for line in mon.stdout:  # a status line once frames are flowing
                flowing = re.match(r"t +[\d.]+ s \| frames (\d+)", line)
                if (flowing and int(flowing[1]) > 500) or time.monotonic() > deadline:
                    break
            mon.send_signal(signal.SIGINT)
            out, _err = mon.communicate(timeout=30)
        finally:
            stop(mon)
            stop(run)
    assert mon.returncode == 130
    assert "monitor stopped: interrupted" in out
    m = re.search(r"recorded: \S+ \((\d+) frames", out)
    assert m and int(m[1]) > 100
    assert len(read_trace(rec)) == int(m[1])  # the gzip file is complete and every line a frame


@pytest.mark.parametrize("bus", ["virtual", "remote"])
def test_run_monitor_leaves_the_trace_unchanged(tmp_path, bus):
    base = ["run", "--no-plot", "--duration", "0.5", "--quiet"]
    assert main([*base, "--out", str(tmp_path / "plain")]) == 0
    extra = ["--bus", "remote", "--rig", "process"] if bus == "remote" else []
    assert main([*base, *extra, "--monitor", "--out", str(tmp_path / "mon")]) == 0
    a = json.loads((tmp_path / "plain" / "metrics.json").read_text())
    b = json.loads((tmp_path / "mon" / "metrics.json").read_text())
    assert a["trace_digest"] == b["trace_digest"]


def test_bad_monitor_arguments_exit_2(tmp_path):
    assert main(["monitor", "--url", "ws://127.0.0.1:1/", "--record", str(tmp_path / "x.txt")]) == 2
    assert main(["monitor", "--url", "ws://127.0.0.1:1/", "-i", "virtual"]) == 2


def test_live_plot_window_on_a_virtual_display(tmp_path):
    """The matplotlib animation in a real window (TkAgg) on Xvfb, fed by python -m can.player
    replaying a golden trace onto a python-can-remote server."""
    import shutil

    if shutil.which("xvfb-run") is None:
        pytest.skip("no xvfb-run on this machine (apt-get install xvfb): the live plot needs a display")
    pytest.importorskip("tkinter", reason="the TkAgg backend needs tkinter")
    trace = GOLDEN / "sea-rise-fir" / "trace.log.gz"
    with remote_server() as url:
        mon = subprocess.Popen(
            [
                "xvfb-run",
                "-a",
                sys.executable,
                "-m",
                "canrig.tools.monitor",
                "--url",
                url,
                "--view",
                "plot",
                "--every",
                "0.2",
                "--idle-exit",
                "3",
                "--ready-file",
                str(tmp_path / "ready"),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**__import__("os").environ, "MPLBACKEND": "TkAgg"},
        )
        try:
            _wait_ready(tmp_path / "ready", mon)
            time.sleep(1.0)  # the window is up
            play = subprocess.run(
                [sys.executable, "-m", "can.player", "-i", "remote", "-c", url, str(trace)],
                capture_output=True,
                timeout=120,
            )
            assert play.returncode == 0, play.stderr
            out, err = mon.communicate(timeout=60)
        finally:
            stop(mon)
    assert mon.returncode == 0, err
    assert "monitor stopped: bus quiet" in out
    assert _counted(out) == len(read_trace(trace))
