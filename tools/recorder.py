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
(:meth:`service`), so file I/O never delays a tick. Frames the controller sent are marked ``T``,
the rest ``R``.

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
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, BinaryIO

import can

from dbc.codec import get_codec

__all__ = ["TraceRecorder", "digest_frames", "frame_digest_bytes", "TRACE_FORMATS", "trace_format", "reconcile"]

#: Trace formats a run can record, by suffix (python-can's writers, chosen by :func:`can.Logger`).
TRACE_FORMATS: dict[str, str] = {
    ".log": "candump log (python-can CanutilsLogWriter)",
    ".asc": "Vector ASC",
    ".blf": "Vector BLF (compressed binary)",
    ".csv": "python-can CSV",
}

_TEXT_WRITERS = {".log": can.CanutilsLogWriter, ".asc": can.ASCWriter, ".csv": can.CSVWriter}


def trace_format(path: str | Path) -> str:
    """The format suffix of trace file *path*: one of :data:`TRACE_FORMATS`, ``.gz`` appended for a
    compressed text format (``.log.gz``, ``.asc.gz``, ``.csv.gz``).

    :raises ValueError: for any other suffix (the message lists the valid ones).
    """
    suffixes = [s.lower() for s in Path(path).suffixes]
    compressed = bool(suffixes) and suffixes[-1] == ".gz"
    base = (suffixes[-2] if len(suffixes) >= 2 else "") if compressed else (suffixes[-1] if suffixes else "")
    if base in TRACE_FORMATS and not (compressed and base == ".blf"):
        return base + (".gz" if compressed else "")
    valid = ", ".join(list(TRACE_FORMATS) + [".log.gz", ".asc.gz", ".csv.gz"])
    raise ValueError(f"trace file {str(path)!r}: unknown format {''.join(Path(path).suffixes) or '(no suffix)'!r} "
                     f"(valid: {valid})")


def reconcile(controller_sent: Mapping[str, int], rig_sent: Mapping[str, int],
              recorded: Mapping[str, int]) -> dict[str, Any]:
    """Frames counted where they were sent (controller, rig) against frames recorded, per message.

    :returns: ``controller_sent``, ``rig_sent``, ``sent`` (their sum), ``recorded``, ``ok`` (every
        message's sent count equals its recorded count) and ``mismatches`` (``{name: {sent,
        recorded}}`` for the messages that differ; empty when ``ok``).
    """
    names = set(controller_sent) | set(rig_sent) | set(recorded)
    mismatches = {}
    for name in sorted(names):
        sent = controller_sent.get(name, 0) + rig_sent.get(name, 0)
        rec = recorded.get(name, 0)
        if sent != rec:
            mismatches[name] = {"sent": sent, "recorded": rec}
    c, r = sum(controller_sent.values()), sum(rig_sent.values())
    return {"controller_sent": c, "rig_sent": r, "sent": c + r, "recorded": sum(recorded.values()),
            "ok": not mismatches, "mismatches": mismatches}




def frame_digest_bytes(msg: can.Message) -> bytes:
    """The bytes a frame contributes to ``trace_digest``."""
    return msg.arbitration_id.to_bytes(4, "big") + bytes((msg.dlc,)) + bytes(msg.data)


def digest_frames(frames: Iterable[can.Message]) -> str:
    """``trace_digest`` of *frames* (hex)."""
    h = hashlib.sha256()
    for msg in frames:
        h.update(frame_digest_bytes(msg))
    return h.hexdigest()


class TraceRecorder:
    """Record frames into *path*.

    :param path: trace file; the writer is chosen by extension (``.log`` candump, ``.asc``, ``.blf``,
        ``.csv``; ``.gz`` after a text format compresses it) through :func:`can.Logger`.
    :param sim_period_s: stamp frames with simulated time (SYNC count x period) if given, else
        wall time since the recorder started.
    :param deferred: buffer frames and write them in :meth:`service` / :meth:`close`.
    :param channel: channel name written into the trace.
    :raises ValueError: for a suffix that is not a trace format (see :func:`trace_format`).
    """

    def __init__(self, path: str | Path, *, sim_period_s: float | None = None, deferred: bool = False,
                 channel: str = "canrig") -> None:
        self.path = Path(path)
        self.format = trace_format(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._raw: BinaryIO | None = None
        if self.format.endswith(".gz"):
            # gzip without a time stamp in its header: equal runs give byte-identical files
            self._raw = open(self.path, "wb")
            text = io.TextIOWrapper(gzip.GzipFile(filename="", mode="wb", fileobj=self._raw, mtime=0),
                                    encoding="utf-8", newline="\n")
            self.writer = _TEXT_WRITERS[self.format[:-3]](text)
        else:
            self.writer = can.Logger(str(self.path))
        self.sim_period_s = sim_period_s
        self.deferred = deferred
        self.channel = channel
        self.counts: Counter[str] = Counter()
        self.frames = 0
        self._digest = hashlib.sha256()
        self._names = {fid: mc.name for fid, mc in get_codec().by_id.items()}
        self._sync_id = get_codec()["SYNC"].frame_id
        self._syncs = 0
        self._last_t = -1e-6
        self._t0 = time.perf_counter()
        self._pending: list[can.Message] = []
        self._closed = False

    @property
    def trace_digest(self) -> str:
        """Digest of everything recorded so far (hex)."""
        return self._digest.hexdigest()

    def _stamp(self, msg: can.Message) -> float:
        if self.sim_period_s is None:
            t = time.perf_counter() - self._t0
        else:
            if msg.arbitration_id == self._sync_id:
                t = self._syncs * self.sim_period_s
                self._syncs += 1
            else:
                t = self._last_t
        t = max(t, self._last_t + 1e-6)
        self._last_t = t
        return t

    def on_frame(self, msg: can.Message, tx: bool) -> None:
        """A frame the controller sent (*tx*) or received."""
        msg.timestamp = self._stamp(msg)
        msg.is_rx = not tx
        msg.channel = self.channel
        self.frames += 1
        self._digest.update(frame_digest_bytes(msg))
        if self.deferred:
            self._pending.append(msg)
        else:
            self._write(msg)

    def _write(self, msg: can.Message) -> None:
        self.writer.on_message_received(msg)
        self.counts[self._names.get(msg.arbitration_id, f"0x{msg.arbitration_id:03X}")] += 1

    def service(self, budget_s: float) -> None:
        """Write buffered frames while *budget_s* seconds last (about 10 us per frame)."""
        pending = self._pending
        if not pending:
            return
        end = time.perf_counter() + budget_s - 50e-6
        i = 0
        n = len(pending)
        while i < n:
            self._write(pending[i])
            i += 1
            if not i % 8 and time.perf_counter() > end:
                break
        del pending[:i]

    def close(self) -> None:
        """Write what is buffered and flush the file (idempotent)."""
        if self._closed:
            return
        for msg in self._pending:
            self._write(msg)
        self._pending.clear()
        self.writer.stop()
        if self._raw is not None:
            self._raw.close()
        self._closed = True
