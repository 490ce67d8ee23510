"""The trace recorder's writer process: the trace file written beside the loop, on another core.

In lockstep the loop, the rig and the recorder share one thread, and formatting a candump line
(the stamp, the id, the data in hex) costs three times what handing the frame over does. So a
lockstep recorder (:class:`canrig.tools.trace.recorder.TraceRecorder`) keeps in the loop's process
only what it must: the frames' order, the counts and ``trace_digest``; per batch it sends this
process the bytes the digest is computed over, one byte per frame for the direction and the data
length, and the full fields of any frame that is not plain. This process rebuilds the frames and
writes them with the recorder's own formatter, so the file is byte for byte the one the recorder
writes in-process (tests/test_recorder_fast.py compares both with python-can's writer). It is
what a ``candump`` beside the controller is on a real bus: a separate process that only writes.

At the end of the stream this process closes the file and answers with its frame count and
digest, which the recorder checks against its own (:meth:`WriterProcess.finish`). It runs in a
session of its own, so a Ctrl-C at the terminal reaches the run, which then closes the trace, and
not the writer; if the run dies, the writer sees the end of its input, writes what it received
and exits.

Stream (the process's standard input), per batch::

    header   struct "<III": frames, len(frame bytes), len(specials)
    frame bytes  per frame: 4 big-endian id bytes, the DLC, the data (the trace_digest bytes)
    meta     a byte per frame: bit 7 sent by the controller, bits 0-6 the data length;
             0x7F: not plain (extended id, remote, error or FD frame), its fields in specials
    specials pickle of a list of the fields of those frames, in order

Answer (standard output, JSON lines): ``{"ready": true}`` once started (its imports done, the file
open), and at the end ``{"frames": N, "trace_digest": hex, "cpu_s": s,
"frames_cpu_s": s, "frames_at_once": N}`` (its CPU time in all, and from the first frame on; the
frames it formatted a batch at a time, :mod:`canrig.tools.trace.candump_batch`), or
``{"error": "..."}`` (exit status 1).

Run as ``python -m canrig.tools.trace.writer PATH --sim-period-s S [--channel NAME]``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import pickle
import struct
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = ["GATHER", "HEADER", "SPECIAL", "TraceWriterError", "WriterProcess", "encode_batch", "main", "special_fields"]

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


def _entries(body: bytes, frames: int, nbytes: int, nspecial: int) -> list[tuple[Any, bool]]:
    """The batch's ``(frame, tx)`` entries, rebuilt."""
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


def _read(stream: IO[bytes], n: int) -> bytes:
    got = stream.read(n)
    if len(got) != n:
        raise EOFError(f"the trace stream ended inside a batch ({len(got)} of {n} bytes)")
    return got


def main(argv: list[str] | None = None) -> int:
    """The writer: read batches from standard input until it ends, answer on standard output."""
    ap = argparse.ArgumentParser(prog="python -m canrig.tools.trace.writer", description=__doc__.split("\n")[0])
    ap.add_argument("path", type=Path, help="the trace file to write")
    ap.add_argument("--sim-period-s", type=float, required=True, help="the SYNC period, s")
    ap.add_argument("--channel", default="canrig", help="the channel name written into the trace")
    args = ap.parse_args(argv)
    from canrig.tools.trace.recorder import TraceRecorder

    rec: TraceRecorder | None = None
    plain: list[tuple[bytes, bytes]] = []  # consecutive batches of plain frames, not written yet
    stdin = sys.stdin.buffer
    try:
        rec = TraceRecorder(args.path, sim_period_s=args.sim_period_s, channel=args.channel, process=False)
        sys.stdout.write(json.dumps({"ready": True}) + "\n")  # imported, file open (WriterProcess.wait_ready)
        sys.stdout.flush()
        on_frame = rec.on_frame
        started_cpu_s = time.process_time()  # the interpreter's start and the imports, before any frame

        def write_plain() -> None:
            """The gathered plain batches as one (numpy's calls cost per call, not per frame);
            where that is refused, batch by batch, and a batch refused frame by frame."""
            assert rec is not None
            batches = list(plain)
            plain.clear()
            if len(batches) > 1 and rec.write_plain(b"".join(b for b, _ in batches), b"".join(m for _, m in batches)):
                return
            for frame_bytes, meta in batches:
                if not rec.write_plain(frame_bytes, meta):
                    for msg, tx in _entries(frame_bytes + meta, len(meta), len(frame_bytes), 0):
                        on_frame(msg, tx)

        gathered = 0
        while head := stdin.read(HEADER.size):
            if len(head) != HEADER.size:
                raise EOFError("the trace stream ended inside a batch header")
            frames, nbytes, nspecial = HEADER.unpack(head)
            body = _read(stdin, nbytes + frames + nspecial)
            if not nspecial:
                plain.append((body[:nbytes], body[nbytes : nbytes + frames]))
                gathered += frames
                if gathered >= GATHER:
                    write_plain()
                    gathered = 0
                continue
            if plain:
                write_plain()
                gathered = 0
            for msg, tx in _entries(body, frames, nbytes, nspecial):
                on_frame(msg, tx)
        if plain:
            write_plain()
        rec.close()
        cpu_s = time.process_time()
        answer: dict[str, Any] = {
            "frames": rec.frames,
            "trace_digest": rec.trace_digest,
            "cpu_s": cpu_s,
            "frames_cpu_s": cpu_s - started_cpu_s,
            "frames_at_once": rec.frames_at_once,
        }
        code = 0
    except Exception as exc:  # noqa: BLE001 - reported to the recorder, which raises it
        if rec is not None:
            with contextlib.suppress(Exception):
                if plain:
                    write_plain()  # keep every whole batch that came
                rec.close()
        answer, code = {"error": f"{type(exc).__name__}: {exc}"}, 1
    sys.stdout.write(json.dumps(answer) + "\n")
    sys.stdout.flush()
    return code


if __name__ == "__main__":
    sys.exit(main())
