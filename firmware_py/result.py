"""What a control run did (the loop's result, for the metrics and the run folder), and the sinks
its rows and frames go to."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

import can

from canrig.runtime.faults import Fault

__all__ = ["FrameSink", "LoopResult", "RowSink"]


class FrameSink(Protocol):
    """Where the loop reports every frame it sends (``tx=True``) or receives, in order.

    A sink may also offer ``direct_queue``: a list the loop then appends ``(msg, tx)`` to itself
    (one C call per frame instead of a method call), calling ``flush_full()`` between ticks once
    the list holds the sink's ``batch`` frames; ``None`` (or no such attribute) means ``on_frame``.
    """

    def on_frame(self, msg: can.Message, tx: bool) -> None: ...

    def service(self, budget_s: float) -> None:
        """Housekeeping that fits in *budget_s* seconds (called while the loop waits)."""


class RowSink(Protocol):
    """Where the loop puts one row per tick: a list, or a stream to disk (``canrig run``)."""

    def append(self, row: tuple[float, ...], /) -> None: ...

    def __len__(self) -> int: ...

    def __iter__(self) -> Iterator[tuple[float, ...]]: ...


def _rows() -> RowSink:
    return []


@dataclass
class LoopResult:
    """What a run did, for metrics and the run folder."""

    ticks: int = 0
    #: One row per tick (``columns``): a list unless the loop was given a sink.
    rows: RowSink = field(default_factory=_rows)
    columns: tuple[str, ...] = ()
    frames_sent: Counter[str] = field(default_factory=Counter)
    frames_received: Counter[str] = field(default_factory=Counter)
    frames_rejected: Counter[str] = field(default_factory=Counter)
    #: Frames not addressed to the controller (its own echo, other nodes' traffic).
    frames_ignored: int = 0
    faults: list[Fault] = field(default_factory=list)
    deadline_misses: int = 0
    #: Ticks without the feedback frame of every node.
    missing_feedback: int = 0
    #: Ticks on which the last command was held (missing or rejected feedback).
    held_ticks: int = 0
    interrupted: bool = False
    refused: str | None = None
    #: The application's compute time per tick (us: ``p50``, ``p99``, ``p999``, ``max``, ``n``),
    #: measured by the loop on the perf clock; ``None`` before the run ends.
    app_us: dict[str, Any] | None = None
    #: Real-time statistics (``lateness_us``, ``compute_us``, ``roundtrip_us``, ...); ``None`` in lockstep.
    loop: dict[str, Any] | None = None

    @property
    def faulted(self) -> bool:
        """The run ended on a fault (or was refused before it started)."""
        return bool(self.faults) or self.refused is not None
