"""Reading traces for replay: every format canrig writes, candump's own, and broken files."""

from __future__ import annotations

import gzip
import re
import string

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from canrig.tools.trace.reader import TraceError, parse_candump_line, read_trace
from canrig.tools.trace.recorder import digest_frames


@pytest.fixture(scope="module")
def frames(sea_run):
    """The frames of the shared 5 s run, as python-can reads them."""
    return list(can.LogReader(str(sea_run.out_dir / "trace.log")))[:400]


def _write(path, frames):
    writer = can.Logger(str(path))
    for msg in frames:
        writer.on_message_received(msg)
    writer.stop()


@pytest.mark.parametrize("suffix", [".log", ".log.gz", ".asc", ".asc.gz", ".blf", ".csv", ".csv.gz", ".trc"])
def test_every_format_reads_back_the_same_frames(tmp_path, frames, suffix):
    path = tmp_path / f"t{suffix}"
    _write(path, frames)
    got = read_trace(path)
    assert len(got) == len(frames)
    assert digest_frames(f.msg for f in got) == digest_frames(frames)


def test_candump_l_lines_without_direction():
    msg = parse_candump_line("(1436509052.249713) can0 181#00000000000001AB\n")
    assert (msg.arbitration_id, bytes(msg.data), msg.is_extended_id) == (
        0x181,
        bytes.fromhex("00000000000001AB"),
        False,
    )
    assert msg.is_rx is None and msg.channel == "can0"
    t = parse_candump_line("(0.000001) canrig 000#0100 T")
    assert t.is_rx is False and bytes(t.data) == b"\x01\x00"
    assert parse_candump_line("   \n") is None


@pytest.mark.parametrize(
    "line,expected",
    [
        ("(0.1) can0 12345678#11", (0x12345678, True, False, b"\x11")),
        ("(0.1) can0 123#", (0x123, False, False, b"")),
        ("(0.1) can0 123#R", (0x123, False, True, b"")),
        ("(0.1) can0 123##1" + "00" * 12, (0x123, False, False, b"\x00" * 12)),
    ],
)
def test_other_frame_kinds(line, expected):
    msg = parse_candump_line(line)
    assert (msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, bytes(msg.data)) == expected


@pytest.mark.parametrize(
    "line,what",
    [
        ("(0.00100", "not a candump frame"),
        ("(0.001) can0", "not a candump frame"),
        ("(abc) can0 123#00", "bad timestamp"),
        ("(nan) can0 123#00", "bad timestamp"),
        ("(0.1) can0 12#00", "3 (11-bit) or 8 (29-bit) hex digits"),
        ("(0.1) can0 800#00", "exceeds the 11-bit range"),
        ("(0.1) can0 181#0000000", "odd number of hex digits"),
        ("(0.1) can0 181#00000000000000000000", "at most 8"),
        ("(0.1) can0 181#ZZ", "not hexadecimal"),
        ("(0.1) can0 181-00", "no '#'"),
        ("(0.1) can0 181#00 X", "not a candump frame"),
    ],
)
def test_broken_lines_are_explained(line, what):
    with pytest.raises(ValueError, match=re.escape(what)):
        parse_candump_line(line)


def test_a_broken_line_names_file_and_line(tmp_path):
    path = tmp_path / "trace.log"
    path.write_text("(0.0) can0 701#00\n\n(0.1) can0 080#01\n(0.2) can0 181#000\n")
    with pytest.raises(TraceError) as err:
        read_trace(path)
    assert str(err.value).startswith(f"{path}:4: ") and err.value.line == 4


@pytest.mark.parametrize(
    "content,what",
    [
        (b"", "holds no frames"),
        (b"(0.0) can0 701#00\n\xff\xfe\n", "invalid UTF-8"),
    ],
)
def test_empty_and_binary_files(tmp_path, content, what):
    path = tmp_path / "trace.log"
    path.write_bytes(content)
    with pytest.raises(TraceError, match=what):
        read_trace(path)


def test_unknown_format_and_missing_file(tmp_path):
    with pytest.raises(TraceError, match=r"unknown trace format '\.txt'"):
        read_trace(tmp_path / "x.txt")
    with pytest.raises(TraceError, match="not found"):
        read_trace(tmp_path / "x.log")


def test_truncated_gzip_names_the_line_it_reached(tmp_path, frames):
    path = tmp_path / "trace.log.gz"
    _write(path, frames)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(TraceError, match="ends early") as err:
        read_trace(path)
    assert err.value.line is not None and err.value.line > 1


@pytest.mark.parametrize("keep", [0.01, 0.5, 0.99])
def test_truncated_blf_is_reported(tmp_path, frames, keep):
    path = tmp_path / "trace.blf"
    _write(path, frames)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(TraceError, match=r"truncated|not a BLF file") as err:
        read_trace(path)
    assert str(err.value).startswith(str(path))


def test_not_gzip_at_all(tmp_path):
    path = tmp_path / "trace.log.gz"
    path.write_text("(0.0) can0 701#00\n")
    with pytest.raises(TraceError, match=str(path)):
        read_trace(path)


def test_csv_with_a_broken_row_names_its_line(tmp_path, frames):
    path = tmp_path / "trace.csv"
    _write(path, frames[:5])
    lines = path.read_text().splitlines()
    lines.insert(3, "0.5,181,0,0")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(TraceError) as err:
        read_trace(path)
    assert err.value.line == 4


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=string.printable + "#()", max_size=60))
def test_garbage_lines_never_raise_anything_else(text):
    try:
        msg = parse_candump_line(text)
    except ValueError:
        return
    if msg is not None:
        assert len(msg.data) <= 64


# Lines built part by part, each part valid or broken, so that every check of the parser is reached
# (free text mostly fails at the first one); the oracle below says from the candump format alone
# whether the line is a frame and which.
_TS = st.sampled_from([("(1436509052.249713)", True), ("(0.000001)", True), ("(abc)", False), ("(nan)", False)])
_ID = st.one_of(
    st.integers(0, 0x7FF).map(lambda i: (f"{i:03X}", i, False, True)),
    st.integers(0, 0x1FFFFFFF).map(lambda i: (f"{i:08X}", i, True, True)),
    st.sampled_from([("12", 0, False, False), ("800", 0, False, False), ("G12", 0, False, False)]),
)
_DATA = st.one_of(
    st.binary(max_size=8).map(lambda b: (b.hex().upper(), b, True)),
    st.binary(min_size=9, max_size=12).map(lambda b: (b.hex().upper(), b, False)),
    st.sampled_from([("0", b"", False), ("ZZ", b"", False), ("0G", b"", False)]),
)
_DIR = st.sampled_from([("", None, True), (" T", False, True), (" R", True, True), (" X", None, False)])


@settings(max_examples=400, deadline=None)
@given(_TS, st.sampled_from(["can0", "canrig"]), _ID, _DATA, _DIR)
def test_structured_lines_parse_exactly_or_are_refused(ts, channel, ident, data, direction):
    (ts_text, ts_ok), (id_text, fid, ext, id_ok), (data_text, payload, data_ok), (dir_text, is_rx, dir_ok) = (
        ts,
        ident,
        data,
        direction,
    )
    line = f"{ts_text} {channel} {id_text}#{data_text}{dir_text}"
    if ts_ok and id_ok and data_ok and dir_ok:
        msg = parse_candump_line(line)
        assert (msg.arbitration_id, msg.is_extended_id, bytes(msg.data), msg.is_rx) == (fid, ext, payload, is_rx)
        assert msg.channel == channel and msg.dlc == len(payload)
    else:
        with pytest.raises(ValueError):
            parse_candump_line(line)


@settings(max_examples=40, deadline=None)
@given(st.data())
def test_a_broken_line_in_a_gzip_trace_is_named(tmp_path_factory, data):
    """A valid gzip trace with one broken line: the error names that line, whatever precedes it."""
    good = data.draw(st.lists(st.integers(0, 0x7FF), min_size=1, max_size=30))
    lines = [f"({i}.000000) can0 {fid:03X}#{fid & 0xFF:02X}\n" for i, fid in enumerate(good)]
    at = data.draw(st.integers(0, len(lines)))
    lines.insert(at, data.draw(st.sampled_from(["(0.1) can0 181#0\n", "(x) can0 181#00\n", "(0.1) can0 181#ZZ\n"])))
    path = tmp_path_factory.mktemp("gz") / "trace.log.gz"
    path.write_bytes(gzip.compress("".join(lines).encode()))
    with pytest.raises(TraceError) as err:
        read_trace(path)
    assert err.value.line == at + 1 and str(err.value).startswith(f"{path}:{at + 1}: ")


@settings(max_examples=50, deadline=None)
@given(st.binary(max_size=200))
def test_garbage_gzip_files_give_a_trace_error(tmp_path_factory, blob):
    path = tmp_path_factory.mktemp("gz") / "trace.log.gz"
    path.write_bytes(gzip.compress(blob) if blob[:1] == b"\x00" else blob)
    try:
        read_trace(path)
    except TraceError as exc:
        assert str(exc).startswith(str(path))
