"""Who sent each frame of a trace, which tick it belongs to, and how the recorded run began and ended.

A trace is either the **controller's own view** (canrig's trace: every frame marked ``T``/``R``,
the ``T`` frames exactly the controller's, in the order the controller handled them) or a **bus
view** recorded by another node (``candump -l``, ``python -m can.logger``, a Vector tool: no marks,
or marks that are the logger's own). Which frames are the controller's comes from the DBC's
transmitters (sender ``CONTROLLER``) in both cases, never from the marks.

:func:`attribute` gives every frame a :class:`Role`: the controller's frames (compared), the
inputs (the drives' frames, error frames: fed to the controller), ids the DBC does not know and
frames on another channel than the controller's (both counted and ignored). It numbers the ticks
by their SYNC frames: in lockstep one tick per SYNC; in real time by the SYNC counter (CiA 301,
``k % 240 + 1``), with the time between two SYNCs deciding how many times it wrapped, so a skipped
tick keeps its number (a SYNC without a counter, as a stock CiA 402 bus has, is numbered by the
time since the last one alone). It also reads how the run started (``boot``: ``reset`` when the controller's
first frame is NMT reset-communication, the ``--rig none`` start-up) and how it ended
(:class:`Ending`).
"""

from __future__ import annotations

import enum
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from canrig.dbc.canopen import NMT, Controlword
from canrig.dbc.codec import get_codec
from canrig.dbc.e2e import SYNC_COUNTER_MAX
from canrig.tools.replay.frames import in_dbc, is_controller_frame, sync_id
from canrig.tools.trace.reader import TraceFrame

__all__ = ["Ending", "Role", "Tick", "TraceView", "attribute", "signal"]


class Role(enum.Enum):
    """What a recorded frame is to the replay."""

    #: Sent by the controller (DBC sender ``CONTROLLER``): compared byte for byte.
    CONTROLLER = "controller"
    #: Received by the controller (the drives' frames, error frames): fed to it in order.
    INPUT = "input"
    #: An id the DBC does not know (another node on the bus): counted, not fed.
    UNKNOWN = "unknown id"
    #: A frame on another channel than the controller's SYNCs: counted, not fed.
    OTHER_CHANNEL = "other channel"


@dataclass
class Tick:
    """One recorded tick: its SYNC and the controller frames that followed it.

    :ivar k: the tick number (0-based; the SYNC counter is ``k % 240 + 1``).
    :ivar sync: index of its SYNC frame in :attr:`TraceView.frames`.
    :ivar counter: the SYNC's counter (``None`` for a SYNC without one).
    :ivar stamp: the SYNC's time stamp (s, the trace's clock).
    :ivar ctrl: indices of the controller frames after the SYNC and before the next one.
    """

    k: int
    sync: int
    counter: int | None
    stamp: float
    ctrl: list[int] = field(default_factory=list)


@dataclass
class Ending:
    """How the recorded run ended, read from its last controller frames (and ``metrics.json``).

    :ivar faulted: the controller stopped on a fault (zero torque before the shut-down).
    :ivar fault_after_tick: it faulted after its last tick's commands (an overrun, an aborted run),
        not inside the tick; *fault_at* is then the index of the safe stop's first frame.
    :ivar shutdown_at: index of the first frame of a plain (unfaulted) shut-down, the trailing
        ``CONTROLWORD`` *shutdown* frames; ``None`` when the trace does not end with one.
    :ivar interrupted: the run was interrupted by Ctrl-C (``True``: metrics.json says so; ``None``:
        unknown, a trace of another tool).
    """

    faulted: bool = False
    fault_after_tick: bool = False
    fault_at: int | None = None
    shutdown_at: int | None = None
    interrupted: bool | None = None


@dataclass
class TraceView:
    """A trace attributed for replay (see the module docstring)."""

    frames: list[TraceFrame]
    roles: list[Role]
    #: ``controller`` (canrig's own trace) or ``bus`` (recorded by another node).
    source: str
    #: The controller's channel as the trace names it (``None`` if the trace names none).
    channel: Any
    #: ``wait`` or ``reset`` (see :data:`canrig.firmware_py.loop.BOOT_MODES`).
    boot: str
    ticks: list[Tick]
    ending: Ending
    unknown_ids: Counter[str] = field(default_factory=Counter)
    other_channels: Counter[str] = field(default_factory=Counter)
    #: What the replay assumed about this trace, one sentence each (printed with the report).
    assumed: list[str] = field(default_factory=list)
    #: The codec of the run's bus profile (the frames' layouts).
    codec: Any = None

    def controller_indices(self) -> list[int]:
        """Indices of the controller's frames."""
        return [i for i, r in enumerate(self.roles) if r is Role.CONTROLLER]

    def input_indices(self) -> list[int]:
        """Indices of the frames fed to the controller."""
        return [i for i, r in enumerate(self.roles) if r is Role.INPUT]

    def tick_by_k(self) -> dict[int, Tick]:
        """The recorded ticks by number."""
        return {t.k: t for t in self.ticks}


def signal(index: int, frames: list[TraceFrame], name: str, codec: Any = None) -> float | int | None:
    """Signal *name* of frame *index* decoded with *codec* (default: the canonical DBC's; ``None``
    if the message has no such signal or the frame cannot be decoded)."""
    msg = frames[index].msg
    mc = (codec or get_codec()).by_id.get(msg.arbitration_id)
    if mc is None or name not in mc.signals:
        return None
    try:
        return mc.decode(bytes(msg.data))[mc.signals.index(name)]
    except (ValueError, IndexError):
        return None


def _channel_key(ch: Any) -> str:
    return "(none)" if ch is None else str(ch)


def _roles(frames: list[TraceFrame]) -> tuple[list[Role], Any, Counter[str], Counter[str]]:
    sid = sync_id()
    channel = next((f.msg.channel for f in frames if is_controller_frame(f.msg) and f.msg.arbitration_id == sid), None)
    several = len({_channel_key(f.msg.channel) for f in frames}) > 1
    roles: list[Role] = []
    unknown: Counter[str] = Counter()
    others: Counter[str] = Counter()
    for f in frames:
        msg = f.msg
        if several and _channel_key(msg.channel) != _channel_key(channel):
            roles.append(Role.OTHER_CHANNEL)
            others[_channel_key(msg.channel)] += 1
        elif msg.is_error_frame:
            roles.append(Role.INPUT)
        elif not in_dbc(msg):
            roles.append(Role.UNKNOWN)
            width = 8 if msg.is_extended_id else 3
            unknown[f"0x{msg.arbitration_id:0{width}X}"] += 1
        else:
            roles.append(Role.CONTROLLER if is_controller_frame(msg) else Role.INPUT)
    return roles, channel, unknown, others


def _source(frames: list[TraceFrame], roles: list[Role]) -> str:
    """``controller`` when the trace's own marks say exactly what the DBC says the controller sent."""
    for f, r in zip(frames, roles):
        if r is Role.UNKNOWN or r is Role.OTHER_CHANNEL:
            continue
        mark = f.marked_tx
        if mark is None or mark != (r is Role.CONTROLLER):
            return "bus"
    return "controller"


def _boot(frames: list[TraceFrame], roles: list[Role], codec: Any) -> str:
    first = next((i for i, r in enumerate(roles) if r is Role.CONTROLLER), None)
    if first is None or frames[first].msg.arbitration_id != get_codec()["NMT"].frame_id:
        return "wait"
    if signal(first, frames, "command", codec) == NMT.reset_communication:
        return "reset"
    return "wait"


def _ticks(frames: list[TraceFrame], roles: list[Role], realtime: bool, period_s: float) -> list[Tick]:
    sid = sync_id()
    ticks: list[Tick] = []
    for i, (f, r) in enumerate(zip(frames, roles)):
        if r is not Role.CONTROLLER:
            continue
        msg = f.msg
        if msg.arbitration_id != sid:
            if ticks:
                ticks[-1].ctrl.append(i)
            continue
        counter = msg.data[0] if len(msg.data) else None
        stamp = float(msg.timestamp or 0.0)
        if not ticks:
            k = 0
        elif not realtime:
            k = ticks[-1].k + 1
        elif counter is None or ticks[-1].counter is None:  # a SYNC without a counter: time alone
            k = ticks[-1].k + max(1, round((stamp - ticks[-1].stamp) / period_s))
        else:
            prev = ticks[-1]
            assert prev.counter is not None
            step = (counter - prev.counter) % SYNC_COUNTER_MAX or SYNC_COUNTER_MAX
            # the counter says k mod 240; the time since the last SYNC says how often it wrapped
            periods = (stamp - prev.stamp) / period_s
            wraps = max(0, round((periods - step) / SYNC_COUNTER_MAX))
            k = prev.k + step + SYNC_COUNTER_MAX * wraps
        ticks.append(Tick(k, i, counter, stamp))
    return ticks


def _ending(
    frames: list[TraceFrame], roles: list[Role], ticks: list[Tick], metrics: dict | None, dcodec: Any
) -> Ending:
    end = Ending(interrupted=None if metrics is None else bool(metrics.get("interrupted")))
    ctrl = [i for i, r in enumerate(roles) if r is Role.CONTROLLER]
    codec = get_codec()
    j = len(ctrl)
    while j > 0:
        mc = codec.by_id.get(frames[ctrl[j - 1]].msg.arbitration_id)
        if mc is None or not mc.name.startswith("CONTROLWORD_"):
            break
        if signal(ctrl[j - 1], frames, "controlword", dcodec) != Controlword.shutdown:
            break
        j -= 1
    shutdown = ctrl[j] if j < len(ctrl) else None
    if ticks:
        last = ticks[-1]
        seen: set[str] = set()
        for i in last.ctrl:  # a node's torque twice in the tick: the second is the safe stop's zero
            name = codec.by_id[frames[i].msg.arbitration_id].name
            if name.startswith("TORQUE_COMMAND_"):
                if name in seen:
                    end.fault_after_tick, end.fault_at = True, i
                    break
                seen.add(name)
    end.faulted = bool(metrics.get("faults")) if metrics is not None else end.fault_after_tick
    if not end.faulted:
        end.shutdown_at = shutdown
    return end


def attribute(
    frames: list[TraceFrame],
    *,
    realtime: bool,
    period_s: float,
    metrics: dict[str, Any] | None = None,
    codec: Any = None,
) -> TraceView:
    """Attribute *frames* for replay.

    :param realtime: the run was a real-time run (ticks are numbered by their SYNC counters).
    :param period_s: the control period (s).
    :param metrics: the run's ``metrics.json`` when it lies beside its trace.
    :param codec: the codec of the run's bus profile (default: the canonical DBC's).
    """
    codec = codec or get_codec()
    roles, channel, unknown, others = _roles(frames)
    source = _source(frames, roles)
    ticks = _ticks(frames, roles, realtime, period_s)
    view = TraceView(
        frames=frames,
        roles=roles,
        source=source,
        channel=channel,
        boot=_boot(frames, roles, codec),
        ticks=ticks,
        ending=_ending(frames, roles, ticks, metrics, codec),
        unknown_ids=unknown,
        other_channels=others,
        codec=codec,
    )
    view.assumed.append(
        "the controller's own trace (its T/R marks are the DBC's transmitters), in the order it handled the frames"
        if source == "controller"
        else "a trace recorded by another node on the bus: the controller's frames are the DBC's "
        "CONTROLLER messages, every other known frame was received by it"
    )
    if others:
        view.assumed.append(
            f"the controller's channel is {_channel_key(channel)} (where its SYNCs are); frames on "
            + ", ".join(f"{k} (x{v})" for k, v in sorted(others.items()))
            + " are not fed"
        )
    view.assumed.append(
        "boot: reset (the controller's first frame is NMT reset-communication: the --rig none start-up)"
        if view.boot == "reset"
        else "boot: wait (for the drives' boot-up heartbeats, as with a rig canrig starts)"
    )
    return view
