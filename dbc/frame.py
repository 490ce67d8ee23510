"""One builder for the classic data frames both nodes send: a :class:`can.Message` made without
the cost of its general constructor.

``can.Message(arbitration_id=i, data=d, is_extended_id=False)`` parses twelve keyword arguments
with defaults; the nodes send one such frame per message per tick, always with the same shape
(11-bit id, data frame, not FD). :func:`data_frame` fills the same slots directly, with the values
the constructor would give them, at about half the cost. It is checked against python-can's
``Message`` when this module is imported: if a python-can version has other slots than the ones
filled here, :func:`data_frame` is the constructor itself.
"""

from __future__ import annotations

import can

__all__ = ["data_frame"]

_SLOTS = frozenset(
    {
        "__weakref__",
        "arbitration_id",
        "bitrate_switch",
        "channel",
        "data",
        "dlc",
        "error_state_indicator",
        "is_error_frame",
        "is_extended_id",
        "is_fd",
        "is_remote_frame",
        "is_rx",
        "timestamp",
    }
)
_new = can.Message.__new__
_Message = can.Message


def _fast(arbitration_id: int, data: bytes) -> can.Message:
    m = _new(_Message)
    m.timestamp = 0.0
    m.arbitration_id = arbitration_id
    m.is_extended_id = False
    m.is_remote_frame = False
    m.is_error_frame = False
    m.channel = None
    m.is_fd = False
    m.is_rx = True
    m.bitrate_switch = False
    m.error_state_indicator = False
    m.data = bytearray(data)
    m.dlc = len(data)
    return m


def _constructor(arbitration_id: int, data: bytes) -> can.Message:
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)


def _same(a: can.Message, b: can.Message) -> bool:
    return all(getattr(a, s) == getattr(b, s) for s in _SLOTS - {"__weakref__"})


#: ``data_frame(arbitration_id, data)``: an 11-bit data frame carrying *data* (bytes-like, copied),
#: equal slot for slot to ``can.Message(arbitration_id=..., data=..., is_extended_id=False)``.
data_frame = (
    _fast
    if frozenset(getattr(can.Message, "__slots__", ())) == _SLOTS
    and _same(_fast(0x123, b"\x01\x02"), _constructor(0x123, b"\x01\x02"))
    else _constructor
)
