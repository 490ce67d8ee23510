"""The bus trace: every frame the controller's interface sees, in order, written with python-can's
writers — what ``candump`` on the controller's interface would record.

The controller loop reports each frame it sends or receives (:meth:`TraceRecorder.on_frame`); the
causal structure of the protocol (the rig answers a SYNC with its frames, encoder frame last, and
the controller sends its command only after that) makes this order the bus order, so the trace
is the same whichever transport carried it. A third node that listens (``python -m can.logger``)
records the same frames.

Lockstep traces are stamped with simulated time (SYNC count x period), so they plot on the
experiment's time axis; real-time traces with wall time since the recorder started. In real time
the frames are buffered and written while the loop waits for its next deadline
(:meth:`service`), so file I/O never delays a tick. In lockstep, asked for (``process=True``;
``canrig run --trace-writer process``), the file is written by a writer process beside the loop
(:mod:`canrig.tools.trace.writer`): the loop's process keeps the order, the counts and the digest
and hands each batch over as the digest's bytes, a third of what formatting the lines costs.
Frames the controller sent are marked ``T``, the rest ``R``.

``trace_digest`` = SHA-256 over, for every frame in order, the 11-bit id as 4 big-endian bytes,
the DLC as 1 byte and the data bytes. Timestamps are excluded: equal digests mean identical runs.
:func:`digest_frames` computes it for any sequence of frames (e.g. read back from a trace).

The format follows the file's suffix (:data:`TRACE_FORMATS`, python-can's writers; the text
formats also gzip-compressed, e.g. ``trace.log.gz``, written without a time stamp so equal runs
give byte-identical files). :func:`reconcile` checks that every frame counted where it was sent
was also recorded.
"""

from __future__ import annotations

import gzip
import hashlib
import io
import time
from collections import Counter
from pathlib import Path
from typing import Any, BinaryIO

import can

from canrig.dbc.codec import get_codec
from canrig.tools.trace.candump_batch import _DIGITS3, CandumpBatch, _TimeText
from canrig.tools.trace.files import TRACE_FORMATS, digest_frames, frame_digest_bytes, reconcile, trace_format
from canrig.tools.trace.stream import WriterProcess, encode_batch

__all__ = [
    "TRACE_FORMATS",
    "TRACE_WRITERS",
    "TraceRecorder",
    "digest_frames",
    "frame_digest_bytes",
    "reconcile",
    "trace_format",
]

#: Who writes a lockstep run's trace file (``canrig run --trace-writer``): the run itself, or a
#: writer process beside it (:mod:`canrig.tools.trace.writer`); the same bytes either way.
TRACE_WRITERS = ("run", "process")

_TEXT_WRITERS = {".log": can.CanutilsLogWriter, ".asc": can.ASCWriter, ".csv": can.CSVWriter}


class TraceRecorder:
    """Record frames into *path*.

    :param path: trace file; the writer is chosen by extension (``.log`` candump, ``.asc``, ``.blf``,
        ``.csv``; ``.gz`` after a text format compresses it) through :func:`can.Logger`.
    :param sim_period_s: stamp frames with simulated time (SYNC count x period) if given, else
        wall time since the recorder started.
    :param deferred: buffer frames and write them in :meth:`service` / :meth:`close` only (real
        time: file I/O never delays a tick); otherwise they are written in batches of
        :attr:`batch` frames as the run goes.
    :param channel: channel name written into the trace.
    :param process: in simulated time (and not *deferred*), write the file in a writer process
        (:mod:`canrig.tools.trace.writer`; the same bytes). By default the recorder writes it
        itself: timed as whole runs, the writer process made none faster (docs/performance.md).
    :raises ValueError: for a suffix that is not a trace format (see :func:`trace_format`).
    :raises OSError: the file cannot be opened for writing.
    :raises canrig.tools.trace.stream.TraceWriterError: (from a write or :meth:`close`) the writer
        process failed or wrote other frames than this recorder saw.

    Per frame, :meth:`on_frame` only queues the frame (and, in wall-time mode, reads the clock);
    stamping, the digest, the counts, formatting and writing happen per batch. candump lines
    (``.log``, ``.log.gz``) are formatted here, byte for byte as python-can's
    :class:`can.CanutilsLogWriter` writes them (tests/test_recorder_fast.py compares the two), at a
    fraction of its cost; every other format, and any error, extended, remote or FD frame, goes
    through python-can's writer itself. Messages are never changed (on the ``direct`` bus the
    controller and the rig share them). Memory is bounded by the batch (lockstep) or by what the
    loop's waits write (real time).
    """

    #: Frames per write in lockstep.
    batch = 256

    def __init__(
        self,
        path: str | Path,
        *,
        sim_period_s: float | None = None,
        deferred: bool = False,
        channel: str = "canrig",
        process: bool = False,
    ) -> None:
        self.path = Path(path)
        self.format = trace_format(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._raw: BinaryIO | None = None
        #: the writer process (lockstep; see :mod:`canrig.tools.trace.writer`), or None: written here
        self._process: WriterProcess | None = None
        #: the writer process's CPU time, s, in all and for the frames alone (after :meth:`close`;
        #: None when written in-process)
        self.writer_cpu_s: float | None = None
        self.writer_frames_cpu_s: float | None = None
        if process and sim_period_s is not None and not deferred:
            with open(self.path, "wb"):  # fail here, naming the file, if it cannot be written
                pass
            self._process = WriterProcess(self.path, sim_period_s, channel)
            self.writer: Any = None
        elif self.format.endswith(".gz"):
            # gzip without a time stamp in its header: equal runs give byte-identical files
            self._raw = open(self.path, "wb")  # noqa: SIM115 - open until close(), the run's lifetime
            text = io.TextIOWrapper(
                gzip.GzipFile(filename="", mode="wb", fileobj=self._raw, mtime=0), encoding="utf-8", newline="\n"
            )
            self.writer = _TEXT_WRITERS[self.format[:-3]](text)
        else:
            self.writer = can.Logger(str(self.path))
        #: candump: lines formatted here, written to the writer's own text file.
        self._candump = self.format in (".log", ".log.gz")
        self.sim_period_s = sim_period_s
        self.deferred = deferred
        self.channel = channel
        self._written = 0
        self._digest = hashlib.sha256()
        self._by_id: Counter[int] = Counter()
        codec = get_codec()
        self._names = {fid: mc.name for fid, mc in codec.by_id.items()}
        self._sync_id = codec["SYNC"].frame_id
        #: per (id, DLC): the digest prefix (4 big-endian id bytes, DLC); per id: the candump text
        #: between time stamp and data, e.g. `` canrig 181#``
        self._prefix: dict[int, bytes] = {}
        self._mid: dict[int, str] = {}
        self._syncs = 0
        self._last_t = -1e-6
        #: the last candump time stamp's text without its last 3 digits, and those as an int
        #: (``None``: the next stamp is formatted from its float)
        self._head: str | None = None
        self._low = 0
        self._t0 = time.perf_counter()
        #: queued frames: ``(msg, tx)`` (simulated time) or ``(msg, tx, t)`` (wall time)
        self._pending: list[tuple] = []
        self._closed = False
        #: write when this many frames are queued (never, when deferred: service() writes)
        self._limit = float("inf") if deferred else self.batch
        #: whole batches formatted at once (:meth:`write_plain`), made when first needed
        self._batcher: CandumpBatch | None = None
        #: frames :meth:`write_plain` formatted at once
        self.frames_at_once = 0
        if sim_period_s is None:
            self.on_frame = self._on_frame_wall  # type: ignore[method-assign]

    def wait_ready(self) -> None:
        """With a writer process: wait until it has started (nothing to wait for otherwise)."""
        if self._process is not None:
            self._process.wait_ready()

    @property
    def direct_queue(self) -> list[tuple[can.Message, bool]] | None:
        """The queue itself, for a loop that appends ``(msg, tx)`` without calling :meth:`on_frame`
        (and calls :meth:`flush_full` between ticks); ``None`` when stamps are wall time (they must
        be read as the frame passes) or the recorder is deferred."""
        return self._pending if self.sim_period_s is not None and not self.deferred else None

    def flush_full(self) -> None:
        """Write the queue once it holds :attr:`batch` frames or more."""
        pending = self._pending
        if len(pending) >= self.batch:
            self._write(pending)
            pending.clear()

    @property
    def frames(self) -> int:
        """Frames recorded so far (written or queued)."""
        return self._written + len(self._pending)

    @property
    def trace_digest(self) -> str:
        """Digest of everything recorded so far (hex)."""
        h = self._digest.copy()
        prefix = self._prefix
        for entry in self._pending:
            msg = entry[0]
            key = msg.arbitration_id << 8 | msg.dlc
            h.update(prefix.get(key) or self._new_prefix(key))
            h.update(msg.data)
        return h.hexdigest()

    @property
    def counts(self) -> Counter[str]:
        """Frames written so far, per message name (``0xNNN`` for ids outside the DBC)."""
        names = self._names
        out: Counter[str] = Counter()
        for fid, n in self._by_id.items():
            out[names.get(fid, f"0x{fid:03X}")] += n
        return out

    def on_frame(self, msg: can.Message, tx: bool) -> None:
        """A frame the controller sent (*tx*) or received. The message is not changed."""
        pending = self._pending
        pending.append((msg, tx))
        if len(pending) >= self._limit:
            self._write(pending)
            pending.clear()

    def _on_frame_wall(self, msg: can.Message, tx: bool) -> None:
        pending = self._pending
        pending.append((msg, tx, time.perf_counter() - self._t0))
        if len(pending) >= self._limit:
            self._write(pending)
            pending.clear()

    def _new_prefix(self, key: int) -> bytes:
        p = self._prefix[key] = (key >> 8).to_bytes(4, "big") + bytes((key & 0xFF,))
        return p

    def _write(self, frames: list[tuple]) -> None:
        """Stamp, digest, count and write *frames* (queued entries, in order)."""
        if not frames:
            return
        if self._process is not None:
            self._send(frames)
            return
        prefix, mid = self._prefix, self._mid
        dbuf = bytearray()
        ids: list[int] = []
        lines: list[str] = []
        append, add_id = lines.append, ids.append
        period, sync_id, syncs, last = self.sim_period_s, self._sync_id, self._syncs, self._last_t
        candump = self._candump
        head, low = self._head, self._low
        digits3 = _DIGITS3
        for entry in frames:
            msg = entry[0]
            fid = msg.arbitration_id
            add_id(fid)
            chained = True
            if period is None:
                t = entry[2]
                chained = False
            elif fid == sync_id:
                t = syncs * period
                syncs += 1
                chained = False
            else:
                t = last
            if t < last + 1e-6:
                t = last + 1e-6
                chained = True
            last = t
            data = msg.data
            key = fid << 8 | msg.dlc
            dbuf += prefix.get(key) or self._new_prefix(key)
            dbuf += data
            if candump and not (msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame or msg.is_fd):
                # the time stamp as %f prints it; a frame stamped 1 us after the one before is the
                # one before's text plus one microsecond (see _TimeText), without formatting a float
                if chained and head is not None and low < 999:
                    low += 1
                    ts = head + digits3[low]
                else:
                    ts = f"{t:f}"
                    head, low = _TimeText.split(t, ts)
                m = mid.get(fid)
                if m is None:
                    m = mid[fid] = f" {self.channel} {fid:03X}#"
                append(f"({ts}){m}{data.hex().upper()}{' T' if entry[1] else ' R'}\n")
                continue
            head = None
            if lines:
                self.writer.file.write("".join(lines))
                lines.clear()
            self.writer.on_message_received(self._stamped(t, msg, entry[1]))
        self._syncs, self._last_t, self._head, self._low = syncs, last, head, low
        if lines:
            self.writer.file.write("".join(lines))
        self._digest.update(dbuf)
        self._by_id.update(ids)
        self._written += len(frames)

    def _send(self, frames: list[tuple]) -> None:
        """Digest and count *frames* here, and send them to the writer process."""
        assert self._process is not None
        buf, meta, ids, specials = encode_batch(frames, self._prefix, self._new_prefix)
        self._process.send(len(frames), buf, meta, specials)
        self._digest.update(buf)
        self._by_id.update(ids)
        self._written += len(frames)

    def write_plain(self, frame_bytes: bytes, meta: bytes) -> bool:
        """Write a batch given as the writer process's stream carries it
        (:mod:`~canrig.tools.trace.stream`), all at once
        (:class:`~canrig.tools.trace.candump_batch.CandumpBatch`), leaving
        the stamps' state as :meth:`_write` would; ``False`` (nothing written) when it must go
        frame by frame: not candump in simulated time, a frame not plain, or stamps not provable."""
        period = self.sim_period_s
        if not self._candump or period is None or self._process is not None:
            return False
        if self._batcher is None:
            self._batcher = CandumpBatch(self.channel, self._sync_id)
        if self._pending:  # what came frame by frame goes first
            self._write(self._pending)
            self._pending.clear()
        head = self._head
        last_us = None if head is None else int(head.replace(".", "")) * 1000 + self._low
        b = self._batcher.lines(frame_bytes, meta, self._syncs, period, self._last_t, last_us)
        if b is None:
            return False
        self.writer.file.write(b.text)
        self._digest.update(frame_bytes)
        self._by_id.update(b.counts)
        self._written += b.frames
        self._syncs += b.syncs
        last = (self._syncs - 1) * period if b.syncs else self._last_t
        for _ in range(b.after_last_sync):  # the same float additions as _write's
            last += 1e-6
        self._last_t = last
        sec, frac = divmod(b.last_us, 1_000_000)
        self._head, self._low = f"{sec}.{frac // 1000:03d}", frac % 1000
        self.frames_at_once += b.frames
        return True

    def _stamped(self, t: float, msg: can.Message, tx: bool) -> can.Message:
        """A copy of *msg* as python-can's writers take it: stamped, direction and channel set."""
        return can.Message(
            timestamp=t,
            arbitration_id=msg.arbitration_id,
            is_extended_id=msg.is_extended_id,
            is_remote_frame=msg.is_remote_frame,
            is_error_frame=msg.is_error_frame,
            channel=self.channel,
            dlc=msg.dlc,
            data=msg.data,
            is_fd=msg.is_fd,
            is_rx=not tx,
            bitrate_switch=msg.bitrate_switch,
            error_state_indicator=msg.error_state_indicator,
            check=False,
        )

    def service(self, budget_s: float) -> None:
        """Write buffered frames while *budget_s* seconds last (about 1 us per candump frame)."""
        pending = self._pending
        if not pending:
            return
        end = time.perf_counter() + budget_s - 50e-6
        i, n = 0, len(pending)
        while i < n:
            j = min(n, i + 16)
            self._write(pending[i:j])
            i = j
            if time.perf_counter() > end:
                break
        del pending[:i]

    def close(self) -> None:
        """Write what is buffered and flush the file (idempotent)."""
        if self._closed:
            return
        if self._process is not None:
            self._closed = True
            try:
                self._write(self._pending)
                self._pending.clear()
            finally:
                self._process.finish(self._written, self._digest.hexdigest())
            self.writer_cpu_s, self.writer_frames_cpu_s = self._process.cpu_s, self._process.frames_cpu_s
            return
        self._write(self._pending)
        self._pending.clear()
        self.writer.stop()
        if self._raw is not None:
            self._raw.close()
        self._closed = True
