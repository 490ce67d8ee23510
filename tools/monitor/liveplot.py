"""The monitor's live plot: a matplotlib animation of positions, torques and SYNC lateness.

Needs a display (``DISPLAY`` or ``WAYLAND_DISPLAY``) and an interactive matplotlib backend; the
frames arrive in a receiving thread, the figure lives in the main thread. :func:`draw` is the
animation's frame function, usable on its own (the tests draw a frame with the Agg backend).
"""

from __future__ import annotations

import os
import threading
from typing import Any

import numpy as np

from canrig.tools.monitor.state import MonitorState

__all__ = ["display_available", "draw", "make_figure"]

#: Seconds of history shown.
WINDOW_S = 10.0


def display_available() -> bool:
    """A display a matplotlib window can open on."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def make_figure() -> tuple[Any, dict[str, Any]]:
    """The figure and its artists."""
    import matplotlib.pyplot as plt

    fig, (ax, bx, cx) = plt.subplots(3, 1, figsize=(9, 8), sharex=False)
    art = {
        "q": ax.plot([], [], label="link q")[0],
        "theta": ax.plot([], [], label="motor θ", alpha=0.7)[0],
        "cmd": bx.plot([], [], label="torque demand (TORQUE_COMMAND)")[0],
        "actual": bx.plot([], [], ".", ms=3, label="torque actual (STATUS)")[0],
        "late": cx.plot([], [], lw=0.7, label="SYNC interval − nominal")[0],
        "title": fig.suptitle("canrig monitor"),
        "axes": (ax, bx, cx),
    }
    ax.set_ylabel("position (deg)")
    bx.set_ylabel("torque (Nm)")
    cx.set_ylabel("lateness (µs)")
    cx.set_xlabel("SYNC number")
    for a in (ax, bx, cx):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8, loc="upper left")
    ax.set_xlabel("time (s)")
    bx.set_xlabel("time (s)")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return fig, art


def draw(state: MonitorState, art: dict[str, Any], lock: threading.Lock | None = None) -> None:
    """Update the artists from *state* (the last :data:`WINDOW_S` seconds)."""
    if lock is not None:
        with lock:
            h = {k: np.asarray(v) for k, v in state.history.items()}
            intervals = np.asarray(state.sync.intervals[-5000:])
            nominal = state.sync.nominal_s
            n_sync = state.sync.count
            title = f"canrig monitor: {state.frames} frames, {len(state.faults)} faults/EMCYs"
    else:
        h = {k: np.asarray(v) for k, v in state.history.items()}
        intervals = np.asarray(state.sync.intervals[-5000:])
        nominal, n_sync = state.sync.nominal_s, state.sync.count
        title = f"canrig monitor: {state.frames} frames, {len(state.faults)} faults/EMCYs"
    ax, bx, cx = art["axes"]
    t0 = state.first_t or 0.0
    if h["t"].size:
        t = h["t"] - t0
        keep = t >= t[-1] - WINDOW_S
        art["q"].set_data(t[keep], np.degrees(h["q"][keep]))
        art["theta"].set_data(t[keep], np.degrees(h["theta"][keep]))
        art["cmd"].set_data(t[keep], h["cmd"][keep])
        ta = h["actual_t"] - t0
        ka = ta >= t[-1] - WINDOW_S
        art["actual"].set_data(ta[ka], h["actual"][ka])
        for a in (ax, bx):
            a.relim()
            a.autoscale_view()
    if intervals.size and nominal:
        x = np.arange(n_sync - intervals.size, n_sync)
        art["late"].set_data(x, (intervals - nominal) * 1e6)
        cx.relim()
        cx.autoscale_view()
    art["title"].set_text(title + ("" if not nominal else f", SYNC {1.0 / nominal:g} Hz"))
