"""The bus trace: every frame on the bus, in bus order, written with python-can's writers.

The recorder is one more node on the bus that only listens. It stamps each frame (simulated time
in lockstep runs, so traces plot on the experiment's time axis; wall time since start otherwise),
marks frames the controller sent as transmitted (``T``) and the rest as received (``R``), as
``candump`` on the controller's interface would, and keeps the run's ``trace_digest``.

``trace_digest`` = SHA-256 over, for every frame in order, the 11-bit id as 4 big-endian bytes,
the DLC as 1 byte and the data bytes. Timestamps are excluded: equal digests mean identical runs.
:func:`digest_frames` computes it for any sequence of frames (e.g. read back from a trace).

The format follows the file's suffix (:data:`TRACE_FORMATS`, python-can's writers; the text
formats also gzip-compressed, e.g. ``trace.log.gz``). :func:`reconcile` checks that every frame
counted where it was sent was also recorded.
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
    """Record everything *bus* receives into *path*.

    :param bus: a listen-only connection to the bus (its own frames are never sent).
    :param path: trace file; the writer is chosen by extension (``.log`` candump, ``.asc``, ``.blf``,
        ``.csv``; ``.gz`` after a text format compresses it) through :func:`can.Logger`.
    :param tx_ids: ids sent by the controller (written as ``T``).
    :param sim_period_s: stamp frames with simulated time (SYNC count x period) if given, else
        wall time since the recorder started.
    :param channel: channel name written into the trace.
    :raises ValueError: for a suffix that is not a trace format (see :func:`trace_format`).
    """

    def __init__(self, bus: can.BusABC, path: str | Path, *, tx_ids: Iterable[int],
                 sim_period_s: float | None = None, channel: str = "canrig") -> None:
        self.bus = bus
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
        self.tx_ids = frozenset(tx_ids)
        self.sim_period_s = sim_period_s
        self.channel = channel
        self.counts: Counter[str] = Counter()
        self.frames = 0
        self._digest = hashlib.sha256()
        self._names = {fid: mc.name for fid, mc in get_codec().by_id.items()}
        self._sync_id = get_codec()["SYNC"].frame_id
        self._syncs = 0
        self._last_t = -1e-6
        self._t0 = time.monotonic()
        self._closed = False

    @property
    def trace_digest(self) -> str:
        """Digest of everything recorded so far (hex)."""
        return self._digest.hexdigest()

    def _stamp(self, msg: can.Message) -> float:
        if self.sim_period_s is None:
            t = time.monotonic() - self._t0
        else:
            if msg.arbitration_id == self._sync_id:
                t = self._syncs * self.sim_period_s
                self._syncs += 1
            else:
                t = self._last_t
            t = max(t, self._last_t + 1e-6)
        self._last_t = t
        return t

    def record(self, msg: can.Message) -> None:
        """Write one frame."""
        msg.timestamp = self._stamp(msg)
        msg.channel = self.channel
        msg.is_rx = msg.arbitration_id not in self.tx_ids
        self.writer.on_message_received(msg)
        self._digest.update(frame_digest_bytes(msg))
        self.counts[self._names.get(msg.arbitration_id, f"0x{msg.arbitration_id:03X}")] += 1
        self.frames += 1

    def drain(self) -> int:
        """Record every frame already queued, without blocking; returns how many."""
        n = 0
        recv = self.bus.recv
        while True:
            msg = recv(0.0)
            if msg is None:
                return n
            self.record(msg)
            n += 1

    def close(self) -> None:
        """Record what is left and flush the file (idempotent)."""
        if self._closed:
            return
        self.drain()
        self.writer.stop()
        if self._raw is not None:
            self._raw.close()
        self._closed = True
