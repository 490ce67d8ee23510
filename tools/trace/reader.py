"""Reading bus traces for replay: every frame with the place it came from, or one clear error.

candump logs (``.log``, also gzip-compressed ``.log.gz``) are parsed here, line by line, so that a
broken line is reported as ``FILE:LINE: what is wrong`` instead of a traceback. Both flavours are
accepted: ``candump -l`` / ``-L`` (``(1436509052.249713) can0 123#DEADBEEF``, no direction) and
python-can's :class:`~can.CanutilsLogWriter` (the same with `` T``/`` R`` appended, as canrig's own
traces). Other formats (``.asc``, ``.csv``, ``.trc`` and their ``.gz`` forms, ``.blf``) are read
with python-can's readers; text formats still get a line number, binary ones a frame number.

Every frame is checked for what a CAN controller could actually have received: identifier range,
DLC consistent with the data, at most 8 data bytes for classic CAN (64 for CAN FD). Frames that
break the *DBC* (unknown id, wrong DLC for the message, bad CRC) are not read errors: they are
handed to the controller, which counts and rejects them as it would on the bus.
"""

from __future__ import annotations

import gzip
import math
import re
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import can

from canrig.runtime.errors import CanrigError
from canrig.tools.trace.formats import READABLE_SUFFIXES, split_suffix

__all__ = ["READABLE_SUFFIXES", "TraceError", "TraceFrame", "read_trace", "read_trace_head"]

#: python-can's readers of the text formats other than candump (read here, line by line)
_TEXT_READERS = {".asc": can.ASCReader, ".csv": can.CSVReader, ".trc": can.TRCReader}
_FD_LENGTHS = frozenset((0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64))
_CAN_ERR_FLAG = 0x20000000
_LINE = re.compile(r"^\((?P<ts>[^()\s]*)\)\s+(?P<ch>\S+)\s+(?P<frame>\S+)(?:\s+(?P<dir>[TtRr]))?$")
_HEX = re.compile(r"^[0-9A-Fa-f]*$")


class TraceError(CanrigError, ValueError):
    """A trace that cannot be read: *file*, *line* (1-based; or a frame number for binary formats)
    and what was wrong. ``str()`` gives the one-line message ``FILE:LINE: what``."""

    exit_code = 2

    def __init__(self, file: str | Path, line: int | None, what: str, *, unit: str = "line") -> None:
        self.file = str(file)
        self.line = line
        self.what = what
        self.unit = unit
        where = (
            self.file if line is None else (f"{self.file}:{line}" if unit == "line" else f"{self.file}: frame {line}")
        )
        super().__init__(f"{where}: {what}")


@dataclass(frozen=True)
class TraceFrame:
    """One recorded frame and where it was read from.

    :ivar msg: the frame (timestamp as recorded; only the order matters to replay).
    :ivar line: line number in a text trace, frame number (1-based) in a binary one.
    """

    msg: can.Message
    line: int

    @property
    def marked_tx(self) -> bool | None:
        """The trace's own direction mark (``T`` = sent by the recording node), if it has one."""
        return None if self.msg.is_rx is None else not self.msg.is_rx


def _open_text(path: Path, compressed: bool) -> TextIO:
    if compressed:
        return gzip.open(path, mode="rt", encoding="utf-8")
    return open(path, encoding="utf-8")


class _CountingLines:
    """A text file that counts the lines it hands out (so python-can's readers' errors get a line)."""

    def __init__(self, fh: TextIO) -> None:
        self._fh = fh
        self.line = 0

    def __iter__(self) -> _CountingLines:
        return self

    def __next__(self) -> str:
        text = next(self._fh)
        self.line += 1
        return text

    def readline(self) -> str:
        text = self._fh.readline()
        if text:
            self.line += 1
        return text

    def close(self) -> None:
        self._fh.close()

    @property
    def closed(self) -> bool:
        return self._fh.closed


def parse_candump_line(text: str) -> can.Message | None:
    """One line of a candump log as a frame (``None`` for a blank line).

    :raises ValueError: with a short explanation for anything that is not a frame.
    """
    body = text.strip()
    if not body:
        return None
    m = _LINE.match(body)
    if m is None:
        raise ValueError(f"not a candump frame (expected '(TIMESTAMP) CHANNEL ID#DATA [T|R]'): {body[:60]!r}")
    try:
        ts = float(m["ts"])
    except ValueError:
        raise ValueError(f"bad timestamp {m['ts']!r}") from None
    if not math.isfinite(ts):
        raise ValueError(f"bad timestamp {m['ts']!r}")
    frame = m["frame"]
    if "#" not in frame:
        raise ValueError(f"frame {frame!r} has no '#' between identifier and data")
    id_text, data_text = frame.split("#", 1)
    if len(id_text) not in (3, 8) or not _HEX.match(id_text):
        raise ValueError(f"identifier {id_text!r} must be 3 (11-bit) or 8 (29-bit) hex digits")
    can_id = int(id_text, 16)
    is_rx: bool | None = None if m["dir"] is None else m["dir"].upper() == "R"
    channel = m["ch"]
    if len(id_text) == 8 and can_id & _CAN_ERR_FLAG:
        return can.Message(
            timestamp=ts, is_error_frame=True, channel=channel, is_rx=is_rx if is_rx is not None else True
        )
    if len(id_text) == 3 and can_id > 0x7FF:
        raise ValueError(f"identifier {id_text} exceeds the 11-bit range (0x7FF)")
    if len(id_text) == 8 and can_id > 0x1FFFFFFF:
        raise ValueError(f"identifier {id_text} exceeds the 29-bit range (0x1FFFFFFF)")
    is_fd = remote = False
    dlc = None
    if data_text.startswith("#"):
        is_fd = True
        if len(data_text) < 2 or not _HEX.match(data_text[1]):
            raise ValueError("CAN FD frame without its flags digit after '##'")
        data_text = data_text[2:]
    elif data_text[:1] in ("R", "r"):
        remote = True
        rest = data_text[1:]
        if rest and not (rest.isdigit() and int(rest) <= 8):
            raise ValueError(f"remote frame DLC {rest!r} must be 0..8")
        dlc = int(rest) if rest else 0
        data_text = ""
    if not _HEX.match(data_text):
        raise ValueError(f"data {data_text[:40]!r} is not hexadecimal")
    if len(data_text) % 2:
        raise ValueError(f"data {data_text[:40]!r} has an odd number of hex digits (truncated line?)")
    data = bytes.fromhex(data_text)
    if is_fd and len(data) not in _FD_LENGTHS:
        raise ValueError(f"CAN FD frame of {len(data)} bytes (valid: {sorted(_FD_LENGTHS)})")
    if not is_fd and len(data) > 8:
        raise ValueError(f"{len(data)} data bytes: a classic CAN frame has at most 8")
    return can.Message(
        timestamp=ts,
        arbitration_id=can_id,
        is_extended_id=len(id_text) == 8,
        is_remote_frame=remote,
        is_fd=is_fd,
        dlc=dlc if dlc is not None else len(data),
        data=data,
        channel=channel,
        is_rx=is_rx,  # type: ignore[arg-type]  # None: the log does not say (python-can accepts it)
    )


def _check(msg: can.Message) -> None:
    """What any CAN controller guarantees about a received frame."""
    if msg.is_error_frame:
        return
    limit = 0x1FFFFFFF if msg.is_extended_id else 0x7FF
    if not 0 <= msg.arbitration_id <= limit:
        raise ValueError(
            f"identifier 0x{msg.arbitration_id:X} outside the {29 if msg.is_extended_id else 11}-bit range"
        )
    n = len(msg.data)
    if msg.is_fd:
        if n not in _FD_LENGTHS:
            raise ValueError(f"CAN FD frame of {n} bytes")
    elif msg.is_remote_frame:
        if n or not 0 <= msg.dlc <= 8:
            raise ValueError(f"remote frame with DLC {msg.dlc} and {n} data bytes")
    elif n > 8 or msg.dlc != n:
        raise ValueError(f"DLC {msg.dlc} with {n} data bytes (a classic CAN frame has DLC = bytes <= 8)")
    if msg.timestamp is not None and not math.isfinite(msg.timestamp):
        raise ValueError(f"bad timestamp {msg.timestamp}")


def _candump(path: Path, compressed: bool) -> Iterator[TraceFrame]:
    with _open_text(path, compressed) as fh:
        lines = _CountingLines(fh)
        try:
            for text in lines:
                try:
                    msg = parse_candump_line(text)
                except ValueError as exc:
                    raise TraceError(path, lines.line, str(exc)) from None
                if msg is not None:
                    yield TraceFrame(msg, lines.line)
        except UnicodeDecodeError:
            raise TraceError(path, lines.line + 1, "not text (invalid UTF-8)") from None
        except (OSError, EOFError, zlib.error) as exc:
            what = (
                "the compressed file ends early (truncated?)"
                if isinstance(exc, EOFError)
                else f"cannot read the file: {type(exc).__name__}: {exc}"
            )
            raise TraceError(path, lines.line + 1, what) from None


def _python_can(path: Path, suffix: str, compressed: bool) -> Iterator[TraceFrame]:
    if suffix == ".blf":
        if compressed:
            raise TraceError(path, None, "gzip-compressed BLF is not supported (BLF compresses itself)")
        try:
            reader, counter, unit = can.BLFReader(str(path)), None, "frame"
        except Exception as exc:  # noqa: BLE001 - python-can raises several types on a bad header
            raise TraceError(path, None, f"not a BLF file: {type(exc).__name__}: {exc}") from None
        size = path.stat().st_size
        if reader.file_size > size:
            reader.stop()
            raise TraceError(
                path, None, f"truncated: the BLF header declares {reader.file_size} bytes, the file has {size}"
            )
    else:
        counter = _CountingLines(_open_text(path, compressed))
        cls = _TEXT_READERS[suffix]
        reader, unit = cls(counter), "line"
    n = 0
    try:
        for msg in reader:
            n += 1
            where = counter.line if counter is not None else n
            try:
                _check(msg)
            except ValueError as exc:
                raise TraceError(path, where, str(exc), unit=unit) from None
            yield TraceFrame(msg, where)
    except TraceError:
        raise
    except Exception as exc:  # noqa: BLE001 - third-party parsers raise anything on a broken file
        where = counter.line if counter is not None else n + 1
        raise TraceError(
            path, where, f"cannot read the {suffix[1:]} trace: {type(exc).__name__}: {exc}", unit=unit
        ) from None
    finally:
        reader.stop()


def read_trace(path: str | Path, *, allow_empty: bool = False) -> list[TraceFrame]:
    """Every frame of the trace at *path*, in recorded order.

    :param allow_empty: a trace without frames is not an error (a run interrupted before the
        controller's first frame records one).
    :raises TraceError: the file is missing, of an unknown format, empty, or has a line that is not
        a frame; the error names the file, the line (frame number for ``.blf``) and what was wrong.
    """
    path = Path(path)
    suffix, compressed = split_suffix(path)
    if suffix not in READABLE_SUFFIXES:
        raise TraceError(
            path,
            None,
            f"unknown trace format {''.join(path.suffixes) or '(no suffix)'!r} "
            f"(readable: {', '.join(READABLE_SUFFIXES)}, text formats also as .gz)",
        )
    if not path.is_file():
        raise TraceError(path, None, "trace file not found")
    frames_iter = _candump(path, compressed) if suffix == ".log" else _python_can(path, suffix, compressed)
    try:
        frames = list(frames_iter)
    except TraceError:
        raise
    except (OSError, EOFError, zlib.error) as exc:
        raise TraceError(path, None, f"cannot read the file: {type(exc).__name__}: {exc}") from None
    if not frames and not allow_empty:
        raise TraceError(path, None, "the trace holds no frames")
    return frames


def read_trace_head(path: str | Path) -> TraceFrame:
    """The first frame of the trace at *path* (to tell a trace from another file with its suffix).

    :raises TraceError: as :func:`read_trace`, for what comes before the first frame.
    """
    path = Path(path)
    suffix, compressed = split_suffix(path)
    if suffix not in READABLE_SUFFIXES or not path.is_file():
        raise TraceError(path, None, "not a trace")
    frames = _candump(path, compressed) if suffix == ".log" else _python_can(path, suffix, compressed)
    try:
        for frame in frames:
            return frame
    except (OSError, EOFError, zlib.error) as exc:
        raise TraceError(path, None, f"cannot read the file: {type(exc).__name__}: {exc}") from None
    finally:
        close = getattr(frames, "close", None)
        if close is not None:
            close()
    raise TraceError(path, None, "the trace holds no frames")
