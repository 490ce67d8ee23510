"""Trace replay: the regression harness.

A recorded bus trace is fed, frame by frame in recorded order, into a controller rebuilt from a
configuration, and every frame the controller sends is compared byte for byte with the recorded
one (:func:`~tools.replay.engine.replay_trace`). Modules: :mod:`~tools.replay.reader` (robust
trace reading), :mod:`~tools.replay.frames` (what the DBC says about a frame),
:mod:`~tools.replay.bus` (the replay bus: feeding, tick segmentation, comparison),
:mod:`~tools.replay.report` (text and JSON).
"""

from tools.replay.engine import ReplaySetupError, replay_trace
from tools.replay.reader import TraceError, read_trace
from tools.replay.report import ReplayReport, format_report, report_json

__all__ = ["replay_trace", "ReplaySetupError", "TraceError", "read_trace", "ReplayReport", "format_report",
           "report_json"]
