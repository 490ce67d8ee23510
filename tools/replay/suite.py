"""``canrig replay --all DIR``: a regression suite of recorded traces.

Every trace under *DIR* (recursively) is replayed into the controller its configuration
describes, one line per trace. Which files are traces: every file with a trace suffix (``.log``,
``.asc``, ``.blf``, ``.csv``, ``.trc``, text formats also ``.gz``); in a run folder (one with a
``metrics.json``) the trace it names and the others whose first line is a frame (a run folder also
holds process logs, ``rig.log``, ``busserver.log``). Each trace's configuration is ``STEM.toml``
beside it (``bench-2024-05-01.log`` -> ``bench-2024-05-01.toml``), else the ``config.toml`` of its
folder.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from canrig.runtime.errors import CanrigError
from canrig.tools.replay.engine import replay_trace
from canrig.tools.replay.report import ReplayReport, format_report
from canrig.tools.trace.reader import READABLE_SUFFIXES, TraceError, read_trace_head

__all__ = ["SuiteLine", "find_traces", "run_suite"]


@dataclass
class SuiteLine:
    """One trace of the suite: its report, or why it could not be replayed (*error*, exit 2)."""

    trace: Path
    report: ReplayReport | None = None
    error: str | None = None

    @property
    def exit_code(self) -> int:
        return 2 if self.report is None else self.report.exit_code

    def text(self, root: Path) -> str:
        """``PATH: IDENTICAL ...`` / ``PATH: DIVERGED at ...`` / ``PATH: error: ...``."""
        try:
            name = self.trace.relative_to(root).as_posix()
        except ValueError:
            name = str(self.trace)
        if self.report is None:
            return f"{name}: error: {self.error}"
        return f"{name}: {format_report(self.report).splitlines()[1]}"


def _is_trace_name(path: Path) -> bool:
    suffixes = [s.lower() for s in path.suffixes]
    if suffixes and suffixes[-1] == ".gz":
        suffixes = suffixes[:-1]
    return bool(suffixes) and suffixes[-1] in READABLE_SUFFIXES


def _named_by_metrics(folder: Path) -> Path | None:
    path = folder / "metrics.json"
    if not path.is_file():
        return None
    try:
        name = json.loads(path.read_text(encoding="utf-8"))["trace"]["file"]
    except (ValueError, KeyError, TypeError, OSError):
        return None
    trace = folder / Path(str(name)).name
    return trace if trace.is_file() else None


def _starts_with_a_frame(path: Path) -> bool:
    try:
        read_trace_head(path)
    except (TraceError, OSError, ValueError):
        return False
    return True


def find_traces(root: Path) -> list[Path]:
    """The traces under *root* (module docstring), sorted.

    :raises CanrigError: *root* is not a folder.
    """
    if not root.is_dir():
        raise _SuiteError(f"{root}: not a folder (canrig replay --all DIR replays every trace under DIR)")

    def walk(folder: Path) -> Iterator[Path]:
        run_folder = (folder / "metrics.json").is_file()
        named = _named_by_metrics(folder)
        entries = sorted(folder.iterdir())
        for p in entries:
            if p.is_file() and _is_trace_name(p) and (not run_folder or p == named or _starts_with_a_frame(p)):
                yield p
        for p in entries:
            if p.is_dir() and not p.name.startswith("."):
                yield from walk(p)

    return sorted(walk(root))


class _SuiteError(CanrigError, ValueError):
    exit_code = 2


def run_suite(
    root: Path, *, config: Path | None = None, on_line: Callable[[SuiteLine], None] | None = None
) -> list[SuiteLine]:
    """Replay every trace under *root*; *on_line* sees each result as it is done.

    :param config: one configuration for every trace (default: each trace's own).
    :raises CanrigError: *root* is not a folder or holds no trace.
    """
    traces = find_traces(root)
    if not traces:
        raise _SuiteError(f"{root}: no trace found (suffixes: {', '.join(READABLE_SUFFIXES)}, text formats also .gz)")
    lines = []
    for trace in traces:
        try:
            line = SuiteLine(trace, report=replay_trace(trace, config))
        except CanrigError as exc:
            if exc.exit_code != 2:
                raise
            line = SuiteLine(trace, error=str(exc))
        lines.append(line)
        if on_line is not None:
            on_line(line)
        if line.report is not None and line.report.interrupted:
            break  # Ctrl-C ends the suite, not only the trace it interrupted
    return lines
