"""What a trace file is and how to check one: the format a run records a file in (by its suffix,
from the registry :mod:`canrig.tools.trace.formats`), the
``trace_digest`` of a sequence of frames, and the reconciliation of recorded against sent counts.
(:mod:`canrig.tools.trace.recorder` re-exports all of it.)"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import can

from canrig.tools.trace.formats import FORMATS, TRACE_FORMATS, split_suffix

__all__ = ["TRACE_FORMATS", "digest_frames", "frame_digest_bytes", "reconcile", "trace_format"]


def trace_format(path: str | Path) -> str:
    """The format suffix of trace file *path*: one a run can record (:data:`TRACE_FORMATS`), ``.gz``
    appended for a compressed text format (``.log.gz``, ``.asc.gz``, ``.csv.gz``).

    :raises ValueError: for any other suffix (the message lists the valid ones).
    """
    base, compressed = split_suffix(path)
    fmt = FORMATS.get(base)
    if fmt is not None and fmt.writable and (fmt.text or not compressed):
        return base + (".gz" if compressed else "")
    gz = [s + ".gz" for s, f in FORMATS.items() if f.writable and f.text]
    valid = ", ".join([*TRACE_FORMATS, *gz])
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
