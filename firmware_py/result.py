"""What a control run did: the loop's result, for the metrics and the run folder."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

__all__ = ["LoopResult"]


@dataclass
class LoopResult:
    """What a run did, for metrics and the run folder."""

    ticks: int = 0
    rows: list[tuple] = field(default_factory=list)
    columns: tuple[str, ...] = ()
    frames_sent: Counter = field(default_factory=Counter)
    frames_received: Counter = field(default_factory=Counter)
    frames_rejected: Counter = field(default_factory=Counter)
    #: Frames not addressed to the controller (its own echo, other nodes' traffic).
    frames_ignored: int = 0
    faults: list[dict[str, Any]] = field(default_factory=list)
    deadline_misses: int = 0
    #: Ticks without the feedback frame of every node.
    missing_feedback: int = 0
    #: Ticks on which the last command was held (missing or rejected feedback).
    held_ticks: int = 0
    interrupted: bool = False
    refused: str | None = None
    #: Real-time statistics (``lateness_us``, ``compute_us``, ``roundtrip_us``, ...); ``None`` in lockstep.
    loop: dict[str, Any] | None = None

    @property
    def faulted(self) -> bool:
        """The run ended on a fault (or was refused before it started)."""
        return bool(self.faults) or self.refused is not None
