"""Trace replay: the regression harness.

A recorded bus trace is fed, in the order the controller saw it, into a controller rebuilt from a
configuration, and every frame the controller sends is compared byte for byte with the recorded
one (:func:`~canrig.tools.replay.engine.replay_trace`). Modules: :mod:`~canrig.tools.trace.reader`
(robust trace reading), :mod:`~canrig.tools.replay.order` (a listener's log back in bus order),
:mod:`~canrig.tools.replay.frames` (what the DBC says about a frame),
:mod:`~canrig.tools.replay.view` (who sent each frame, the ticks, how the run began and ended),
:mod:`~canrig.tools.replay.timeline` (what the wall clock decided in a real-time run, and the
controller's order of another node's trace), :mod:`~canrig.tools.replay.clock` (the virtual
clock and the real-time scheduler fed from the trace), :mod:`~canrig.tools.replay.bus` (the replay
bus: feeding, tick segmentation, comparison), :mod:`~canrig.tools.replay.report` (text and JSON),
:mod:`~canrig.tools.replay.suite` (``canrig replay --all DIR``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from canrig.tools.replay.engine import ReplaySetupError, replay_trace
    from canrig.tools.replay.report import ReplayReport, format_report, report_json
    from canrig.tools.trace.reader import TraceError, read_trace

__all__ = [
    "ReplayReport",
    "ReplaySetupError",
    "TraceError",
    "format_report",
    "read_trace",
    "replay_trace",
    "report_json",
]

# Imported on first use (PEP 562): the pytest plugin (:mod:`canrig.tools.replay.pytest_plugin`)
# lives in this package and is loaded by every pytest run where canrig is installed, which should
# not pay for the controller, the rig and the DBC until a golden is replayed.
_WHERE = {
    "ReplayReport": "canrig.tools.replay.report",
    "ReplaySetupError": "canrig.tools.replay.engine",
    "TraceError": "canrig.tools.trace.reader",
    "format_report": "canrig.tools.replay.report",
    "read_trace": "canrig.tools.trace.reader",
    "replay_trace": "canrig.tools.replay.engine",
    "report_json": "canrig.tools.replay.report",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
