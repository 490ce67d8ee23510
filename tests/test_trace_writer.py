"""The lockstep recorder's writer process (tools/trace/writer.py): the file it writes is the one
the recorder writes in-process, for every format and kind of frame; it is stopped at close; a
writer that dies or a stream cut short is reported, naming the file, and loses what was sent."""

from __future__ import annotations

import gzip
import json
import os
import signal
import subprocess
import sys

import can
import pytest
from trace_support import frames as _frames
from trace_support import reference as _reference

from canrig.tools.trace.recorder import TraceRecorder, digest_frames
from canrig.tools.trace.writer import HEADER, TraceWriterError


def _record(path, entries, period, process):
    rec = TraceRecorder(path, sim_period_s=period, process=process)
    for msg, tx in entries:
        rec.on_frame(msg, tx)
    rec.close()
    return rec


def _text(path):
    data = path.read_bytes()
    return gzip.decompress(data) if path.suffix == ".gz" else data


def _read_back(path):
    return [
        (
            b.timestamp,
            b.arbitration_id,
            b.is_extended_id,
            b.is_remote_frame,
            b.is_error_frame,
            b.is_fd,
            b.dlc,
            bytes(b.data),
            b.is_rx,
        )
        for b in can.LogReader(str(path))
    ]


@pytest.mark.parametrize("rate_hz", [1000.0, 128.0, 7.0])
@pytest.mark.parametrize("suffix", ["t.log", "t.log.gz", "t.csv", "t.asc", "t.blf"])
def test_the_writer_process_writes_the_in_process_file(tmp_path, rate_hz, suffix):
    """Every kind of frame (extended, remote, error and FD frames among them) and stamp pattern."""
    entries = _frames(int(rate_hz) + 3, 2000 if rate_hz > 10 else 300, burst_every=701)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, b = tmp_path / "a" / suffix, tmp_path / "b" / suffix
    child = _record(a, entries, 1.0 / rate_hz, process=True)
    here = _record(b, entries, 1.0 / rate_hz, process=False)
    assert child.writer_cpu_s is not None and here.writer_cpu_s is None  # the child really wrote it
    if suffix in ("t.asc", "t.blf"):  # their headers carry the wall-clock time of writing
        assert _read_back(a) == _read_back(b) and len(_read_back(a)) == len(entries)
    else:
        assert _text(a) == _text(b)
    assert child.trace_digest == here.trace_digest == digest_frames(m for m, _ in entries)
    assert child.counts == here.counts and child.frames == len(entries)
    if suffix in ("t.log", "t.log.gz"):
        _reference(tmp_path / "ref.log", entries, 1.0 / rate_hz)
        assert _text(a) == (tmp_path / "ref.log").read_bytes()


def test_real_time_and_single_core_record_in_process(tmp_path):
    assert TraceRecorder(tmp_path / "w.log", deferred=True)._process is None  # wall time
    rec = TraceRecorder(tmp_path / "s.log", sim_period_s=0.001, process=False)
    assert rec._process is None
    rec.close()


def test_the_writer_is_stopped_at_close(tmp_path):
    rec = TraceRecorder(tmp_path / "t.log", sim_period_s=0.001, process=True)
    proc = rec._process._proc
    assert proc.poll() is None
    rec.close()
    assert proc.returncode == 0
    rec.close()  # idempotent


def test_a_writer_that_dies_is_reported_naming_the_file(tmp_path):
    path = tmp_path / "t.log"
    rec = TraceRecorder(path, sim_period_s=0.001, process=True)
    os.kill(rec._process.pid, signal.SIGKILL)
    rec._process._proc.wait(timeout=30)
    with pytest.raises(TraceWriterError, match=str(path)):
        for msg, tx in _frames(3, 2000):  # a 1 MiB pipe: the death shows once it is written to
            rec.on_frame(msg, tx)
        rec.close()
    with pytest.raises(TraceWriterError, match=r"failed|ended"):
        rec._process.finish(rec.frames, rec.trace_digest, timeout_s=10)


def test_a_stream_cut_short_keeps_what_came_and_says_so(tmp_path):
    """What the writer sees when the run is killed inside a batch."""
    path = tmp_path / "t.log"
    full = TraceRecorder(tmp_path / "full.log", sim_period_s=0.001, process=False)
    entries = _frames(5, 100, burst_every=0)
    head = [
        e for e in entries if not (e[0].is_extended_id or e[0].is_remote_frame or e[0].is_error_frame or e[0].is_fd)
    ]
    head = head[:300]
    stream = bytearray()
    for k in range(0, 300, 100):
        batch = head[k : k + 100]
        buf, meta = bytearray(), bytearray()
        for msg, tx in batch:
            buf += msg.arbitration_id.to_bytes(4, "big") + bytes((msg.dlc,)) + msg.data
            meta.append(len(msg.data) | (0x80 if tx else 0))
            if k < 200:
                full.on_frame(msg, tx)
        stream += HEADER.pack(len(batch), len(buf), 0) + buf + meta
    cut = bytes(stream[: len(stream) - 7])  # the third batch loses its last bytes
    done = subprocess.run(
        [sys.executable, "-m", "canrig.tools.trace.writer", str(path), "--sim-period-s", "0.001"],
        input=cut,
        capture_output=True,
        timeout=120,
    )
    full.close()
    assert done.returncode == 1
    assert "ended inside a batch" in json.loads(done.stdout.decode().strip().splitlines()[-1])["error"]
    assert path.read_bytes() == (tmp_path / "full.log").read_bytes()  # the two whole batches, kept


def test_bad_arguments_name_the_option():
    done = subprocess.run(
        [sys.executable, "-m", "canrig.tools.trace.writer", "t.log", "--sim-period-s", "fast"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and "--sim-period-s" in done.stderr


def _writers_of(pid):
    """PIDs of running trace writer processes started by process *pid*."""
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{d}/cmdline", "rb") as fh:
                cmd = fh.read()
        except OSError:
            continue
        if ppid == pid and b"canrig.tools.trace.writer" in cmd:
            found.append(int(d))
    return found


def test_a_lockstep_run_asked_for_a_writer_process_writes_through_it_and_stops_it(tmp_path):
    from canrig.tools.cli.main import main

    out, own = tmp_path / "run", tmp_path / "own"
    assert (
        main(["run", "--no-plot", "--duration", "0.5", "--out", str(out), "--quiet", "--trace-writer", "process"]) == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["trace"]["written_by"] == "writer process"
    frames = list(can.LogReader(str(out / "trace.log")))
    assert len(frames) == m["trace"]["frames"] and digest_frames(frames) == m["trace_digest"]
    assert _writers_of(os.getpid()) == []  # stopped and reaped
    # by default the run writes its trace itself: the same bytes, no process
    assert main(["run", "--no-plot", "--duration", "0.5", "--out", str(own), "--quiet"]) == 0
    assert json.loads((own / "metrics.json").read_text())["trace"]["written_by"] == "run"
    assert (own / "trace.log").read_bytes() == (out / "trace.log").read_bytes()


def test_a_writer_that_does_not_exist_is_refused_naming_the_valid_ones(capsys):
    from canrig.tools.cli.main import main
    from canrig.tools.run.session import RunOptions

    with pytest.raises(ValueError, match="trace_writer 'Process': expected one of run, process"):
        RunOptions(trace_writer="Process")
    with pytest.raises(SystemExit) as ended:
        main(["run", "--trace-writer", "thread"])
    assert ended.value.code == 2 and "invalid choice: 'thread'" in capsys.readouterr().err


def _plain(seed, ticks, burst_every=0):
    """SYNC-led ticks of plain frames (standard ids, classic data frames), after a few SDO frames."""
    import random

    from canrig.dbc.codec import get_codec

    rng = random.Random(seed)
    sync_id = get_codec()["SYNC"].frame_id
    out = [(can.Message(arbitration_id=0x601, data=bytes(8), is_extended_id=False), True)] * 7
    for k in range(ticks):
        out.append((can.Message(arbitration_id=sync_id, data=bytes([k % 240 + 1]), is_extended_id=False), True))
        for _ in range(rng.choice([1, 2, 3, 5]) + (1200 if burst_every and k % burst_every == 0 else 0)):
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
            fid = rng.choice([0x181, 0x201, 0x281, 0x701, 0x7FF, 0x0])
            out.append((can.Message(arbitration_id=fid, data=data, is_extended_id=False), rng.random() < 0.5))
    return out


@pytest.mark.parametrize("burst_every", [0, 997])
@pytest.mark.parametrize("rate_hz", [1000.0, 128.0, 7.0, 333.0, 10000.0, 1234.5, 1e6])
def test_batches_formatted_at_once_are_python_cans_lines(tmp_path, rate_hz, burst_every):
    """Plain frames: the writer formats whole batches with numpy (tools/trace/candump_batch.py) where it
    can prove the stamps, frame by frame where not (128 Hz and 1234.5 Hz stamps sit near half
    microseconds, 1 MHz SYNCs 1 us apart); either way python-can's bytes."""
    entries = _plain(int(rate_hz) + burst_every, 3000, burst_every)
    rec = _record(tmp_path / "t.log", entries, 1.0 / rate_hz, process=True)
    _reference(tmp_path / "ref.log", entries, 1.0 / rate_hz)
    assert (tmp_path / "t.log").read_bytes() == (tmp_path / "ref.log").read_bytes()
    assert rec.trace_digest == digest_frames(m for m, _ in entries) and rec.frames == len(entries)
    if rate_hz in (1000.0, 10000.0):
        assert rec._process.frames_at_once > 0.9 * len(entries)  # the fast path ran


def test_batches_at_once_late_in_a_long_run(tmp_path, monkeypatch):
    """At 2e4 s of simulated time, against every stamp formatted from its float."""
    import canrig.tools.trace.recorder as recorder_module
    from canrig.tools.trace.writer import encode_batch

    entries = _plain(9, 3000)
    fast = TraceRecorder(tmp_path / "a.log", sim_period_s=0.001, process=False)
    slow = TraceRecorder(tmp_path / "b.log", sim_period_s=0.001, process=False)
    fast._syncs = slow._syncs = 20_000_000
    for k in range(0, len(entries), 256):
        batch = entries[k : k + 256]
        buf, meta, _ids, _sp = encode_batch(batch, fast._prefix, fast._new_prefix)
        if not fast.write_plain(bytes(buf), bytes(meta)):
            for msg, tx in batch:
                fast.on_frame(msg, tx)
    fast.close()
    assert fast.frames_at_once > 0.9 * len(entries)
    monkeypatch.setattr(recorder_module._TimeText, "split", staticmethod(lambda t, text: (None, 0)))
    for msg, tx in entries:
        slow.on_frame(msg, tx)
    slow.close()
    assert (tmp_path / "a.log").read_bytes() == (tmp_path / "b.log").read_bytes()
    assert fast.trace_digest == slow.trace_digest
