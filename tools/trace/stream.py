"""The stream between the trace recorder and its writer process, both ends of it.

The recorder's side (:class:`WriterProcess`, :func:`encode_batch`) starts the writer
(``python -m canrig.tools.trace.writer``, :mod:`canrig.tools.trace.writer`), sends it each batch
and checks its answer; the writer's side (:func:`decode_batch`, :func:`read_exact`) rebuilds the
frames. The format of a batch is described in :mod:`canrig.tools.trace.writer`. Both the recorder
and the writer process import this module, and neither imports the other at module level: the
writer process writes with the recorder's in-process formatter, which it imports when it starts.
"""

from __future__ import annotations

import contextlib
import json
import pickle
import struct
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = [
    "GATHER",
    "HEADER",
    "SPECIAL",
    "TraceWriterError",
    "WriterProcess",
    "decode_batch",
    "encode_batch",
    "read_exact",
    "special_fields",
]

#: A batch's header: frames, frame bytes, specials bytes.
HEADER = struct.Struct("<III")
#: The meta byte of a frame whose fields travel in the specials.
SPECIAL = 0x7F
#: Plain frames the writer gathers before formatting them at once.
GATHER = 4096
#: Linux fcntl: set a pipe's capacity (1 MiB lets the loop run ahead while the writer starts).
_F_SETPIPE_SZ = 1031
_PIPE_BYTES = 1 << 20

#: can.Message fields a frame that is not plain is rebuilt from.
_FIELDS = (
    "arbitration_id",
    "is_extended_id",
    "is_remote_frame",
    "is_error_frame",
    "is_fd",
    "bitrate_switch",
    "error_state_indicator",
    "dlc",
)


class TraceWriterError(OSError):
    """The writer process failed, ended early, or wrote other frames than the recorder saw."""


def special_fields(msg: Any, tx: bool) -> tuple:
    """What the writer needs to rebuild a frame that is not plain: its fields, data and direction."""
    return (*(getattr(msg, f) for f in _FIELDS), bytes(msg.data), bool(tx))


def encode_batch(
    frames: list[tuple], prefix: dict[int, bytes], new_prefix: Callable[[int], bytes]
) -> tuple[bytearray, bytearray, list[int], list[tuple]]:
    """A batch of ``(msg, tx)`` entries as the stream carries it: the frame bytes (which are the
    ``trace_digest`` bytes), the meta bytes, the ids in order and the fields of the frames that are
    not plain. This is all the loop's process does per frame (a third of formatting the line).

    :param prefix: the recorder's digest prefixes per ``id << 8 | DLC`` (4 big-endian id bytes, DLC).
    :param new_prefix: makes and keeps the prefix of a key not in *prefix* yet.
    """
    buf = bytearray()
    meta = bytearray()
    ids: list[int] = []
    specials: list[tuple] = []
    add_id, add_meta = ids.append, meta.append
    for msg, tx in frames:
        fid = msg.arbitration_id
        add_id(fid)
        data = msg.data
        key = fid << 8 | msg.dlc
        try:
            buf += prefix[key]
        except KeyError:
            buf += new_prefix(key)
        buf += data
        n = len(data)
        if msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame or msg.is_fd or n > 64:
            add_meta(SPECIAL)
            specials.append(special_fields(msg, tx))
        else:
            add_meta(n | 0x80 if tx else n)
    return buf, meta, ids, specials


class WriterProcess:
    """The recorder's side: starts the writer, streams batches to it, collects its answer.

    :param path: the trace file (the writer opens and writes it).
    :param sim_period_s: the SYNC period the writer stamps frames with, s.
    :param channel: the channel name written into the trace.
    """

    def __init__(self, path: Path, sim_period_s: float, channel: str) -> None:
        self.path = path
        cmd = [sys.executable, "-m", "canrig.tools.trace.writer", str(path)]
        cmd += ["--sim-period-s", repr(sim_period_s), "--channel", channel]
        self._proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
        )
        assert self._proc.stdin is not None
        self._stdin: IO[bytes] = self._proc.stdin
        with contextlib.suppress(OSError):  # not Linux, or above /proc/sys/fs/pipe-max-size: 64 KiB
            import fcntl

            fcntl.fcntl(self._stdin.fileno(), _F_SETPIPE_SZ, _PIPE_BYTES)
        #: the writer's CPU time, s, in all and from its first frame on (known after :meth:`finish`)
        self.cpu_s: float | None = None
        self.frames_cpu_s: float | None = None
        #: frames the writer formatted at once (tools/trace/candump_batch.py), known after :meth:`finish`
        self.frames_at_once = 0

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        """Wait until the writer has started (its interpreter, its imports, the file open), e.g.
        so that a measurement of the loop does not include the writer's start on the other core.

        :raises TraceWriterError: it ended or did not get ready within *timeout_s*.
        """
        import select

        out = self._proc.stdout
        assert out is not None
        ready, _, _ = select.select([out], [], [], timeout_s)
        line = out.readline() if ready else b""
        if not line.strip().startswith(b'{"ready"'):
            raise TraceWriterError(f"trace file {self.path}: the writer process did not start: {self._reason()}")

    @property
    def pid(self) -> int:
        """The writer process's PID."""
        return self._proc.pid

    def send(self, frames: int, frame_bytes: bytes | bytearray, meta: bytes | bytearray, specials: list) -> None:
        """One batch.

        :raises TraceWriterError: the writer has ended (its error, if it said one).
        """
        sp = pickle.dumps(specials, protocol=pickle.HIGHEST_PROTOCOL) if specials else b""
        try:
            self._stdin.write(HEADER.pack(frames, len(frame_bytes), len(sp)))
            self._stdin.write(frame_bytes)
            self._stdin.write(meta)
            if sp:
                self._stdin.write(sp)
        except (BrokenPipeError, ValueError) as exc:
            raise TraceWriterError(f"trace file {self.path}: the writer process ended: {self._reason()}") from exc

    def finish(self, frames: int, trace_digest: str, timeout_s: float = 120.0) -> None:
        """End the stream, wait for the writer and check its answer against the recorder's own.

        :raises TraceWriterError: the writer failed, did not answer within *timeout_s*, or wrote
            another number of frames or another digest than *frames* and *trace_digest*.
        """
        try:  # flushes and closes the writer's input (the end of the stream), then waits
            out, err = self._proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired as exc:
            self.kill()
            raise TraceWriterError(
                f"trace file {self.path}: the writer process did not finish in {timeout_s:g} s"
            ) from exc
        answer = _last_json(out)
        if "error" in answer or self._proc.returncode != 0:
            why = answer.get("error") or err.decode(errors="replace").strip().splitlines()[-1:] or ["no answer"]
            raise TraceWriterError(
                f"trace file {self.path}: the writer process failed (exit {self._proc.returncode}): "
                f"{why if isinstance(why, str) else why[0]}"
            )
        self.cpu_s = float(answer.get("cpu_s", 0.0))
        self.frames_cpu_s = float(answer.get("frames_cpu_s", 0.0))
        self.frames_at_once = int(answer.get("frames_at_once", 0))
        if answer.get("frames") != frames or answer.get("trace_digest") != trace_digest:
            raise TraceWriterError(
                f"trace file {self.path}: the writer process wrote {answer.get('frames')} frames (digest "
                f"{str(answer.get('trace_digest'))[:16]}), the recorder saw {frames} (digest {trace_digest[:16]})"
            )

    def kill(self) -> None:
        """Stop the writer at once (what it has not written is lost); idempotent."""
        if self._proc.poll() is None:
            self._proc.kill()
        with contextlib.suppress(Exception):
            self._proc.communicate(timeout=10)

    def _reason(self) -> str:
        try:
            out, err = self._proc.communicate(timeout=10)
        except (subprocess.TimeoutExpired, ValueError):
            return f"exit {self._proc.poll()}"
        answer = _last_json(out or b"")
        text = (err or b"").decode(errors="replace").strip().splitlines()
        return str(answer.get("error") or (text[-1] if text else f"exit {self._proc.returncode}"))


def _last_json(out: bytes) -> dict[str, Any]:
    lines = out.decode(errors="replace").strip().splitlines()
    if not lines:
        return {}
    try:
        got = json.loads(lines[-1])
    except json.JSONDecodeError:
        return {}
    return got if isinstance(got, dict) else {}


class _Frame:
    """A plain frame as the recorder reads it (standard id, classic CAN, data frame)."""

    __slots__ = ("arbitration_id", "data", "dlc")
    is_extended_id = False
    is_remote_frame = False
    is_error_frame = False
    is_fd = False
    bitrate_switch = False
    error_state_indicator = False

    def __init__(self, arbitration_id: int, dlc: int, data: bytearray) -> None:
        self.arbitration_id, self.dlc, self.data = arbitration_id, dlc, data


def decode_batch(body: bytes, frames: int, nbytes: int, nspecial: int) -> list[tuple[Any, bool]]:
    """The batch's ``(frame, tx)`` entries, rebuilt (the writer process's side).

    :raises ValueError: the frame bytes do not add up to what the header announced.
    """
    import can

    buf = body[:nbytes]
    meta = body[nbytes : nbytes + frames]
    specials = iter(pickle.loads(body[nbytes + frames : nbytes + frames + nspecial]) if nspecial else ())
    out: list[tuple[Any, bool]] = []
    add = out.append
    o = 0
    for m in meta:
        if m == SPECIAL:
            *fields, data, tx = next(specials)
            kw = dict(zip(_FIELDS, fields))
            add((can.Message(data=data, check=False, **kw), tx))
            o += 5 + len(data)
            continue
        n = m & 0x7F
        add((_Frame(int.from_bytes(buf[o : o + 4], "big"), buf[o + 4], bytearray(buf[o + 5 : o + 5 + n])), m > 0x7F))
        o += 5 + n
    if o != nbytes:
        raise ValueError(f"batch of {frames} frames: {nbytes} frame bytes announced, {o} read")
    return out


def read_exact(stream: IO[bytes], n: int) -> bytes:
    """Exactly *n* bytes of *stream*.

    :raises EOFError: the stream ended first.
    """
    got = stream.read(n)
    if len(got) != n:
        raise EOFError(f"the trace stream ended inside a batch ({len(got)} of {n} bytes)")
    return got
