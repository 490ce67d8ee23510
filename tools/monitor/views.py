"""Rendering :class:`~canrig.tools.monitor.state.MonitorState`: plain text lines, a rich view."""

from __future__ import annotations

import math
from typing import Any

from canrig.tools.monitor.state import Event, MonitorState
from canrig.tools.replay.frames import signals_text

__all__ = ["event_line", "rich_view", "status_line", "summary_lines"]


def _deg(x: float | None) -> str:
    return "-" if x is None else f"{math.degrees(x):8.3f}°"


def _nm(x: float | None) -> str:
    return "-" if x is None else f"{x:6.2f} Nm"


def _lateness(state: MonitorState) -> str:
    late = state.sync.lateness_us()
    if late is None:
        return "SYNC period: waiting for SYNCs" if state.sync.count < 2 else "SYNC period: estimating"
    nominal = state.sync.nominal_s or 0.0
    src = "given" if state.sync.given else "from the first SYNCs"
    return (
        f"SYNC {1.0 / nominal:g} Hz ({src}): lateness p50 {late['p50']:.0f} us, p99 {late['p99']:.0f} us, "
        f"max {late['max']:.0f} us; gaps {state.sync.gaps}"
    )


def status_line(state: MonitorState) -> str:
    """One line: time, frames, per node position/torque/state, SYNC lateness."""
    parts = [f"t {state.elapsed_s():7.3f} s", f"frames {state.frames} (decoded {state.decoded})"]
    for n, s in sorted(state.nodes.items()):
        pos = f"q {_deg(s.q_rad).strip()}"
        if s.theta_rad is not None:
            pos += f" theta {_deg(s.theta_rad).strip()}"
        parts.append(
            f"node {n}: {pos} cmd {_nm(s.torque_cmd_nm).strip()} actual {_nm(s.torque_actual_nm).strip()} "
            f"{s.power_state or '-'}{' LIMIT' if s.limit_active else ''}"
        )
    parts.append(_lateness(state))
    return " | ".join(parts)


def event_line(e: Event, t0: float | None) -> str:
    """An event as a line: ``[   1.234 s] EMCY from drive 1: ...``."""
    rel = e.t - (t0 or 0.0)
    mark = "FAULT " if e.kind in ("fault", "emcy") else ""
    return f"[{rel:9.3f} s] {mark}{e.text}"


def summary_lines(state: MonitorState, recorded: str | None = None) -> list[str]:
    """What the monitor saw, at the end."""
    out = [
        f"monitor: {state.frames} frames in {state.elapsed_s():.3f} s, {state.decoded} decoded through the DBC"
        + (
            f", {sum(state.undecodable.values())} not: "
            + ", ".join(f"{k} {v}" for k, v in sorted(state.undecodable.items()))
            if state.undecodable
            else ""
        ),
        "  per message: " + ", ".join(f"{k} {v}" for k, v in sorted(state.per_message.items())),
        "  " + _lateness(state),
        f"  faults and EMCYs: {len(state.faults)}",
    ]
    if recorded:
        out.append(f"  recorded: {recorded}")
    return out


def rich_view(state: MonitorState, max_events: int = 8) -> Any:
    """A rich renderable: nodes, SYNC timing, the last frame of every message, recent events."""
    from rich.console import Group
    from rich.panel import Panel
    from rich.table import Table

    nodes = Table(title="drives", expand=True)
    for col in ("node", "link q", "motor θ", "torque demand (cmd)", "torque actual", "state", "NMT"):
        nodes.add_column(col)
    for n, s in sorted(state.nodes.items()):
        nodes.add_row(
            str(n),
            _deg(s.q_rad),
            _deg(s.theta_rad),
            _nm(s.torque_cmd_nm),
            _nm(s.torque_actual_nm),
            (s.power_state or "-") + (" [bold red]LIMIT[/]" if s.limit_active else ""),
            s.nmt_state or "-",
        )
    frames = Table(title="last frame per message (decoded through the DBC)", expand=True)
    frames.add_column("message", no_wrap=True)
    frames.add_column("count", justify="right")
    frames.add_column("signals")
    last = state.last_frames()
    for name in sorted(last):
        frames.add_row(name, str(state.per_message[name]), signals_text(last[name]))
    recent = state.events[-max_events:]
    events = (
        "\n".join(
            ("[bold red]" if e.kind in ("fault", "emcy") else "")
            + event_line(e, state.first_t).replace("[", "\\[")
            + ("[/]" if e.kind in ("fault", "emcy") else "")
            for e in recent
        )
        or "(none yet)"
    )
    head = (
        f"t {state.elapsed_s():.3f} s   frames {state.frames}, decoded {state.decoded}"
        + (f", not decoded {sum(state.undecodable.values())}" if state.undecodable else "")
        + f"   controller NMT {state.controller_nmt or '-'}\n{_lateness(state)}"
    )
    return Group(Panel(head, title="canrig monitor"), nodes, frames, Panel(events, title="events (faults in red)"))
