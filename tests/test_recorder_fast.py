"""The trace recorder's own candump lines are byte for byte what python-can's CanutilsLogWriter
writes, for every kind of frame, stamp pattern and rate; its digest and counts are those of the
frames it was given; it never changes a message."""

from __future__ import annotations

import random

import can
import pytest

from canrig.dbc.codec import get_codec
from canrig.tools.recorder import TraceRecorder, digest_frames


def _reference(path, entries, period):
    """What the recorder did before it formatted lines itself: stamp, then CanutilsLogWriter."""
    w = can.CanutilsLogWriter(str(path), channel="canrig")
    syncs, last = 0, -1e-6
    sync_id = get_codec()["SYNC"].frame_id
    for msg, tx in entries:
        t = syncs * period if msg.arbitration_id == sync_id else last
        if msg.arbitration_id == sync_id:
            syncs += 1
        t = max(t, last + 1e-6)
        last = t
        copy = can.Message(
            timestamp=t,
            arbitration_id=msg.arbitration_id,
            is_extended_id=msg.is_extended_id,
            is_remote_frame=msg.is_remote_frame,
            is_error_frame=msg.is_error_frame,
            is_fd=msg.is_fd,
            bitrate_switch=msg.bitrate_switch,
            error_state_indicator=msg.error_state_indicator,
            dlc=msg.dlc,
            data=msg.data,
            channel="canrig",
            is_rx=not tx,
        )
        w.on_message_received(copy)
    w.stop()


def _frames(seed, ticks, burst_every=0):
    rng = random.Random(seed)
    sync_id = get_codec()["SYNC"].frame_id
    out = []
    for k in range(ticks):
        out.append((can.Message(arbitration_id=sync_id, data=bytes([k % 240 + 1]), is_extended_id=False), True))
        n = rng.choice([1, 2, 3, 5]) + (1200 if burst_every and k % burst_every == 0 else 0)
        for _ in range(n):
            kind = rng.random()
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
            if kind < 0.02:
                msg = can.Message(arbitration_id=rng.randrange(1 << 29), data=data, is_extended_id=True)
            elif kind < 0.03:
                msg = can.Message(arbitration_id=0x181, is_remote_frame=True, dlc=4, is_extended_id=False)
            elif kind < 0.04:
                msg = can.Message(is_error_frame=True, arbitration_id=0, is_extended_id=False)
            elif kind < 0.05:
                msg = can.Message(
                    arbitration_id=0x181, data=bytes(12), is_fd=True, bitrate_switch=True, is_extended_id=False
                )
            else:
                msg = can.Message(
                    arbitration_id=rng.choice([0x181, 0x201, 0x281, 0x701, 0x7FF]), data=data, is_extended_id=False
                )
            out.append((msg, rng.random() < 0.5))
    return out


@pytest.mark.parametrize("rate_hz", [1000.0, 128.0, 3.0, 7.0, 333.0, 10000.0, 1234.5])
@pytest.mark.parametrize("suffix", ["t.log", "t.log.gz"])
def test_lines_equal_python_cans_writer(tmp_path, rate_hz, suffix):
    entries = _frames(int(rate_hz), 3000 if rate_hz > 10 else 400, burst_every=997)
    ref = tmp_path / "ref.log"
    _reference(ref, entries, 1.0 / rate_hz)
    rec = TraceRecorder(tmp_path / suffix, sim_period_s=1.0 / rate_hz)
    snapshot = [(m.timestamp, m.is_rx, m.channel) for m, _ in entries]
    for msg, tx in entries:
        rec.on_frame(msg, tx)
    rec.close()
    if suffix.endswith(".gz"):
        import gzip

        got = gzip.decompress((tmp_path / suffix).read_bytes())
    else:
        got = (tmp_path / suffix).read_bytes()
    assert got == ref.read_bytes()
    assert rec.frames == len(entries) and rec.trace_digest == digest_frames(m for m, _ in entries)
    assert sum(rec.counts.values()) == len(entries)
    assert [(m.timestamp, m.is_rx, m.channel) for m, _ in entries] == snapshot  # messages untouched


def test_long_simulated_time_keeps_the_sixth_decimal(tmp_path):
    """Stamps late in a long run (t ~ 1e5 s), where float steps of 1e-6 are coarse."""
    sync_id = get_codec()["SYNC"].frame_id
    entries = []
    for k in range(2000):
        entries.append((can.Message(arbitration_id=sync_id, data=bytes([k % 240 + 1]), is_extended_id=False), True))
        entries += [(can.Message(arbitration_id=0x181, data=bytes(8), is_extended_id=False), False)] * 4
    rec = TraceRecorder(tmp_path / "t.log", sim_period_s=0.001)
    rec._syncs = 100_000_000  # as if 1e5 s had passed
    ref_rec = TraceRecorder(tmp_path / "u.log", sim_period_s=0.001)
    ref_rec._syncs = 100_000_000
    import canrig.tools.recorder as recorder_module

    for msg, tx in entries:
        rec.on_frame(msg, tx)
    rec.close()
    real = recorder_module._TimeText.split
    recorder_module._TimeText.split = staticmethod(lambda t, text: (None, 0))  # format every stamp
    try:
        for msg, tx in entries:
            ref_rec.on_frame(msg, tx)
        ref_rec.close()
    finally:
        recorder_module._TimeText.split = real
    assert (tmp_path / "t.log").read_bytes() == (tmp_path / "u.log").read_bytes()


@pytest.mark.parametrize("suffix", ["t.asc", "t.csv", "t.blf"])
def test_other_formats_go_through_python_can(tmp_path, suffix):
    entries = _frames(5, 200)
    rec = TraceRecorder(tmp_path / suffix, sim_period_s=0.001)
    for msg, tx in entries:
        rec.on_frame(msg, tx)
    rec.close()
    back = list(can.LogReader(str(tmp_path / suffix)))
    assert len(back) == len(entries)
    assert [b.arbitration_id for b in back] == [m.arbitration_id for m, _ in entries]
