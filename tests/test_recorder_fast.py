"""The trace recorder's own candump lines (in-process; tests/test_trace_writer.py runs the same through
the writer process) are byte for byte what python-can's CanutilsLogWriter
writes, for every kind of frame, stamp pattern and rate; its digest and counts are those of the
frames it was given; it never changes a message."""

from __future__ import annotations

import can
import pytest
from trace_support import frames as _frames
from trace_support import reference as _reference

from canrig.dbc.codec import get_codec
from canrig.tools.trace.recorder import TraceRecorder, digest_frames


@pytest.mark.parametrize("rate_hz", [1000.0, 128.0, 3.0, 7.0, 333.0, 10000.0, 1234.5])
@pytest.mark.parametrize("suffix", ["t.log", "t.log.gz"])
def test_lines_equal_python_cans_writer(tmp_path, rate_hz, suffix):
    entries = _frames(int(rate_hz), 3000 if rate_hz > 10 else 400, burst_every=997)
    ref = tmp_path / "ref.log"
    _reference(ref, entries, 1.0 / rate_hz)
    rec = TraceRecorder(tmp_path / suffix, sim_period_s=1.0 / rate_hz, process=False)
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
    rec = TraceRecorder(tmp_path / "t.log", sim_period_s=0.001, process=False)
    rec._syncs = 100_000_000  # as if 1e5 s had passed
    ref_rec = TraceRecorder(tmp_path / "u.log", sim_period_s=0.001, process=False)
    ref_rec._syncs = 100_000_000
    import canrig.tools.trace.recorder as recorder_module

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
    rec = TraceRecorder(tmp_path / suffix, sim_period_s=0.001, process=False)
    for msg, tx in entries:
        rec.on_frame(msg, tx)
    rec.close()
    back = list(can.LogReader(str(tmp_path / suffix)))
    assert len(back) == len(entries)
    assert [b.arbitration_id for b in back] == [m.arbitration_id for m, _ in entries]
