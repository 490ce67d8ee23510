"""Tools nobody here wrote read what canrig writes: cantools decodes and plots its traces, and
python-can's own logger, attached as a third process to a remote bus, records the same frames."""

from __future__ import annotations

import gzip
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import can
from helpers import NO_PLOT, sigint_default

from canrig.dbc import DBC_PATH, load_database
from canrig.tools.run import session
from canrig.tools.run.config import resolve, write_config
from canrig.tools.trace.recorder import digest_frames

GOLDEN = Path(__file__).parent / "data" / "traces"


def _candump_text(path: Path) -> str:
    data = path.read_bytes()
    return (gzip.decompress(data) if path.suffix == ".gz" else data).decode()


def _traces(sea_run) -> list[Path]:
    """The golden traces (canrig's recorder wrote them), else a fresh one."""
    return sorted(GOLDEN.glob("*/trace.log.gz")) or [sea_run.out_dir / "trace.log"]


def test_cantools_decodes_every_frame(sea_run):
    """Every frame of every golden trace, decoded by ``cantools decode`` with the DBC. Decoding depends
    on a frame's id and data alone, so each distinct (id, data) is decoded once, all traces in one
    cantools process (87 000 lines, 56 000 distinct)."""
    db = load_database()
    line_re = re.compile(r"^\((\S+)\) \S+ ([0-9A-F]{3})#([0-9A-F]*) [TR] :: (\w+)\((.*)\)$")
    lines: dict[str, str] = {}  # "ID#DATA" -> the first line that holds it
    for path in _traces(sea_run):
        for line in _candump_text(path).splitlines():
            lines.setdefault(line.split()[2], line)
    text = "\n".join(lines.values()) + "\n"
    res = subprocess.run(
        [sys.executable, "-m", "cantools", "decode", "--single-line", str(DBC_PATH)],
        input=text,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    out = res.stdout.splitlines()
    assert len(out) == len(lines) > 0
    for line in out:
        m = line_re.match(line)
        assert m is not None, f"not decoded: {line}"
        assert m[4] == db.get_message_by_frame_id(int(m[2], 16)).name, line


def test_cantools_plots_a_trace_headless(sea_run, tmp_path):
    png = tmp_path / "plot.png"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "cantools",
            "plot",
            str(DBC_PATH),
            "ENCODERS_1.motor_position",
            "-",
            "TORQUE_COMMAND_1.target_torque",
            "-o",
            str(png),
        ],
        input=(sea_run.out_dir / "trace.log").read_text(),
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert res.returncode == 0, res.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


# -- python-can's logger as a third process on a remote bus ------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, proc: subprocess.Popen, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        assert proc.poll() is None, proc.communicate()
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            assert time.monotonic() < deadline, "the remote server did not start"
            time.sleep(0.05)


def _stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> None:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_can_logger_on_a_remote_bus_records_what_canrig_records(tmp_path):
    resolved = resolve(None, {"duration_s": 0.3})
    cfg = tmp_path / "config.toml"
    write_config(resolved.doc, cfg)
    reference = session.run(resolve(cfg), tmp_path / "lockstep", options=NO_PLOT)
    expected = reference.metrics["trace"]["frames"]

    port = _free_port()
    url = f"ws://127.0.0.1:{port}/"
    log = tmp_path / "can-logger.log"
    py = sys.executable
    procs: list[subprocess.Popen] = []
    witness = None
    try:
        server = subprocess.Popen(
            [
                py,
                "-c",
                "from can_remote import RemoteServer; RemoteServer('127.0.0.1', "
                f"{port}, channel='canrig-{uuid.uuid4().hex[:8]}', interface='virtual')"
                ".serve_forever()",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        procs.append(server)
        _wait_for_port(port, server)
        logger = subprocess.Popen(
            [py, "-m", "can.logger", "-i", "remote", "-c", url, "-f", str(log)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=sigint_default,
        )
        procs.append(logger)
        for line in logger.stdout:  # "Connected to RemoteBus ...", then "Can Logger (Started on ...)"
            if line.startswith("Can Logger"):
                break
        witness = can.Bus(interface="remote", channel=url)
        # canrig itself on that bus: it starts the rig as a process there and records its own trace
        out = tmp_path / "canrig-run"
        run = subprocess.run(
            [
                py,
                "-m",
                "canrig.tools.cli.main",
                "run",
                "--config",
                str(cfg),
                "--interface",
                "remote",
                "--channel",
                url,
                "--rig",
                "process",
                "--out",
                str(out),
                "--quiet",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert run.returncode == 0, run.stderr
        own = json.loads((out / "metrics.json").read_text())
        assert own["trace_digest"] == reference.metrics["trace_digest"]
        deadline = time.monotonic() + 60
        seen = 0
        while seen < expected and time.monotonic() < deadline:  # everything has gone round the server
            seen += witness.recv(0.5) is not None
        assert seen == expected
        time.sleep(0.5)
        _stop(logger)
        assert logger.returncode == 0
    finally:
        if witness is not None:
            witness.shutdown()
        for proc in reversed(procs):
            _stop(proc, signal.SIGINT if proc is not procs[0] else signal.SIGTERM)
    frames = list(can.LogReader(str(log)))
    assert len(frames) == expected
    assert digest_frames(frames) == reference.metrics["trace_digest"]
    from canrig.tools.replay import replay_trace

    assert replay_trace(log, cfg).identical  # and the logger's trace replays
