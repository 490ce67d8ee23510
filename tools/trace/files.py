"""What a trace file is and how to check one: the formats a run records (by suffix), the
``trace_digest`` of a sequence of frames, and the reconciliation of recorded against sent counts.
(:mod:`canrig.tools.trace.recorder` re-exports all of it.)"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import can

__all__ = ["TRACE_FORMATS", "digest_frames", "frame_digest_bytes", "reconcile", "trace_format"]

#: Trace formats a run can record, by suffix (python-can's writers, chosen by :func:`can.Logger`).
TRACE_FORMATS: dict[str, str] = {
    ".log": "candump log (python-can CanutilsLogWriter)",
    ".asc": "Vector ASC",
    ".blf": "Vector BLF (compressed binary)",
    ".csv": "python-can CSV",
}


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
    valid = ", ".join([*list(TRACE_FORMATS), ".log.gz", ".asc.gz", ".csv.gz"])
    raise ValueError(
        f"trace file {str(path)!r}: unknown format {''.join(Path(path).suffixes) or '(no suffix)'!r} (valid: {valid})"
    )


def reconcile(
    controller_sent: Mapping[str, int], rig_sent: Mapping[str, int], recorded: Mapping[str, int]
) -> dict[str, Any]:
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
    return {
        "controller_sent": c,
        "rig_sent": r,
        "sent": c + r,
        "recorded": sum(recorded.values()),
        "ok": not mismatches,
        "mismatches": mismatches,
    }


def frame_digest_bytes(msg: can.Message) -> bytes:
    """The bytes a frame contributes to ``trace_digest``."""
    return msg.arbitration_id.to_bytes(4, "big") + bytes((msg.dlc,)) + bytes(msg.data)


def digest_frames(frames: Iterable[can.Message]) -> str:
    """``trace_digest`` of *frames* (hex)."""
    h = hashlib.sha256()
    for msg in frames:
        h.update(frame_digest_bytes(msg))
    return h.hexdigest()
