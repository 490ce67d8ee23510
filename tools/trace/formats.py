"""Every trace format canrig knows, by suffix: one registry for the recorder and the reader.

As python-can's ``can.io`` keeps one ``MESSAGE_READERS``/``MESSAGE_WRITERS`` table, canrig keeps
one :data:`FORMATS` table: per suffix, what the format is, whether a run can record it
(:class:`~canrig.tools.trace.recorder.TraceRecorder`, through python-can's writers), whether
replay can read it (:func:`~canrig.tools.trace.reader.read_trace`), and whether it is text (so
that a ``.gz`` after it compresses it). :data:`TRACE_FORMATS` and :data:`READABLE_SUFFIXES` are
views of it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["FORMATS", "READABLE_SUFFIXES", "TRACE_FORMATS", "TraceFormat", "split_suffix"]


@dataclass(frozen=True)
class TraceFormat:
    """One trace format."""

    #: what it is (shown in messages and docs)
    name: str
    #: a run can record it
    writable: bool
    #: replay can read it
    readable: bool
    #: a text format: ``.gz`` may follow the suffix (gzip-compressed)
    text: bool


#: Every format, by suffix.
FORMATS: dict[str, TraceFormat] = {
    ".log": TraceFormat("candump log (python-can CanutilsLogWriter)", writable=True, readable=True, text=True),
    ".asc": TraceFormat("Vector ASC", writable=True, readable=True, text=True),
    ".blf": TraceFormat("Vector BLF (compressed binary)", writable=True, readable=True, text=False),
    ".csv": TraceFormat("python-can CSV", writable=True, readable=True, text=True),
    ".trc": TraceFormat("PEAK TRC", writable=False, readable=True, text=True),
}

#: Trace formats a run can record, by suffix (python-can's writers, chosen by :func:`can.Logger`).
TRACE_FORMATS: dict[str, str] = {s: f.name for s, f in FORMATS.items() if f.writable}

#: Suffixes :func:`~canrig.tools.trace.reader.read_trace` understands (``.gz`` may follow every text format).
READABLE_SUFFIXES: tuple[str, ...] = tuple(s for s, f in FORMATS.items() if f.readable)


def split_suffix(path: str | Path) -> tuple[str, bool]:
    """The format suffix of *path* (lower case, ``""`` if none) and whether ``.gz`` follows it:
    ``trace.log.gz`` -> ``(".log", True)``. Says nothing about whether the format exists."""
    suffixes = [s.lower() for s in Path(path).suffixes]
    if suffixes and suffixes[-1] == ".gz":
        return (suffixes[-2] if len(suffixes) >= 2 else ""), True
    return (suffixes[-1] if suffixes else ""), False
