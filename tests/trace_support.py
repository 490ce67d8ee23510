"""Frames for the trace recorder's tests, and what python-can's own writer makes of them."""

from __future__ import annotations

import random

import can

from canrig.dbc.codec import get_codec

__all__ = ["frames", "reference"]


def reference(path, entries, period):
    """What the recorder did before it formatted lines itself: stamp, then CanutilsLogWriter."""
    w = can.CanutilsLogWriter(str(path), channel="canrig")
    syncs, last = 0, -1e-6
    sync_id = get_codec()["SYNC"].frame_id
    for msg, tx in entries:
        t = syncs * period if msg.arbitration_id == sync_id else last
        if msg.arbitration_id == sync_id:
            syncs += 1
        t = max(t, last + 1e-6)
        last = t
        copy = can.Message(
            timestamp=t,
            arbitration_id=msg.arbitration_id,
            is_extended_id=msg.is_extended_id,
            is_remote_frame=msg.is_remote_frame,
            is_error_frame=msg.is_error_frame,
            is_fd=msg.is_fd,
            bitrate_switch=msg.bitrate_switch,
            error_state_indicator=msg.error_state_indicator,
            dlc=msg.dlc,
            data=msg.data,
            channel="canrig",
            is_rx=not tx,
        )
        w.on_message_received(copy)
    w.stop()


def frames(seed, ticks, burst_every=0):
    rng = random.Random(seed)
    sync_id = get_codec()["SYNC"].frame_id
    out = []
    for k in range(ticks):
        out.append((can.Message(arbitration_id=sync_id, data=bytes([k % 240 + 1]), is_extended_id=False), True))
        n = rng.choice([1, 2, 3, 5]) + (1200 if burst_every and k % burst_every == 0 else 0)
        for _ in range(n):
            kind = rng.random()
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
            if kind < 0.02:
                msg = can.Message(arbitration_id=rng.randrange(1 << 29), data=data, is_extended_id=True)
            elif kind < 0.03:
                msg = can.Message(arbitration_id=0x181, is_remote_frame=True, dlc=4, is_extended_id=False)
            elif kind < 0.04:
                msg = can.Message(is_error_frame=True, arbitration_id=0, is_extended_id=False)
            elif kind < 0.05:
                msg = can.Message(
                    arbitration_id=0x181, data=bytes(12), is_fd=True, bitrate_switch=True, is_extended_id=False
                )
            else:
                msg = can.Message(
                    arbitration_id=rng.choice([0x181, 0x201, 0x281, 0x701, 0x7FF]), data=data, is_extended_id=False
                )
            out.append((msg, rng.random() < 0.5))
    return out
