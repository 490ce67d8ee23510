"""Bus order of a trace written by a listener: its frames in timestamp order.

A tool that listens on the bus (``candump``, python-can's ``can.logger``) writes frames in the order
its own socket received them. On Linux (SocketCAN, vcan or a real interface) the kernel stamps a
frame once, when it enters the receive path, then hands it to every open socket in turn; when two
frames are in flight at once (one node's frame is still being handed out while another node,
already woken by it, sends its answer) a listener can receive the answer first. Its log then holds
the answer *before* the frame that caused it, with an earlier timestamp on the later line:

.. code-block:: text

    (1700000000.530800) vcan0 201#57011309     TORQUE_COMMAND_1 of tick k ...
    (1700000000.530700) vcan0 181#...          ... computed from this ENCODERS_1 of tick k

Replayed in file order, the controller would have to send the command before it has the encoder
frame it was computed from: it waits, its watchdog holds the last torque, and the replay reports a
divergence that never happened on the bus. The timestamps keep the bus order, so the replay uses
them where the file order contradicts them (:func:`bus_order`); canrig's own traces are written
by the controller in the order it handled the frames, with non-decreasing timestamps, and are
left as they are.
"""

from __future__ import annotations

from canrig.tools.trace.reader import TraceFrame

__all__ = ["MAX_REORDER_S", "bus_order"]

#: A timestamp further back than this (s) from the latest one before it is not a reception race but
#: a clock step or a concatenated file: the trace is then left in file order.
MAX_REORDER_S = 1.0


def bus_order(frames: list[TraceFrame]) -> tuple[list[TraceFrame], str | None]:
    """*frames* in timestamp order (a stable sort: frames with equal timestamps keep file order).

    :returns: the frames and a note for the report (``None`` when the file order already was the
        timestamp order).
    """
    latest = float("-inf")
    first_back: TraceFrame | None = None
    worst = 0.0
    for f in frames:
        ts = f.msg.timestamp
        if ts < latest:
            first_back = first_back or f
            worst = max(worst, latest - ts)
        else:
            latest = ts
    if first_back is None:
        return frames, None
    if worst > MAX_REORDER_S:
        return frames, (
            f"timestamps go back by up to {worst:.6f} s (first at line {first_back.line}): more than a reception "
            f"race ({MAX_REORDER_S:g} s), so the trace was replayed in file order"
        )
    ordered = sorted(frames, key=lambda f: f.msg.timestamp)
    moved = sum(a is not b for a, b in zip(frames, ordered))
    return ordered, (
        f"{moved} frames were written out of timestamp order (first at line {first_back.line}, by up to "
        f"{worst * 1e6:.0f} µs: the listener received them in another order than they entered the bus); "
        "replayed in timestamp order"
    )
