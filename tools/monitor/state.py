"""What the monitor knows about the bus: every frame decoded through the DBC, per node.

:meth:`MonitorState.feed` takes one received frame; time is the frame's own time stamp (the
receiving interface's), never a clock read here. It keeps

- counts: frames, frames decoded through the DBC, and the ones it could not decode (id not in the
  DBC, wrong length, CRC failed, error/remote/FD frames), per message name;
- per drive node: motor and link position from ``ENCODERS_n`` (counts to rad, unwrapped; the
  arm's ``JOINT_POSITION_n``), the torque demand sent (``TORQUE_COMMAND_n`` target torque), the
  torque the drive applies (``STATUS_n`` actual torque), its statusword and CiA 402 power state,
  its NMT state from the heartbeats;
- the SYNC timing: intervals between consecutive SYNCs against the nominal period (given, or the
  median of the first :data:`RATE_FROM_SYNCS` intervals), i.e. how late each SYNC arrived;
- events as they happen: EMCYs, drives entering or leaving FAULT, NMT commands, SYNC gaps;
- a history of positions and torques for plotting, and the last frame of every message (its
  signals are decoded with value tables when a view asks for them).
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field

import can
import numpy as np

from canrig.dbc.canopen import NMT, EmcyCode, NmtState, PowerState, power_state
from canrig.dbc.codec import get_codec
from canrig.dbc.errors import FrameError
from canrig.firmware_py.feedback import UnwrappedAngle

__all__ = ["RATE_FROM_SYNCS", "Event", "MonitorState", "NodeState", "SyncTiming"]

#: SYNC intervals whose median is taken as the nominal period when no rate is given.
RATE_FROM_SYNCS = 50
#: A SYNC interval beyond this many nominal periods is reported as a gap.
GAP_PERIODS = 1.5
_HISTORY = 20_000


def _name(enum_cls: type, value: int) -> str:
    try:
        return str(enum_cls(value).name)
    except ValueError:
        return f"0x{value:04X}"


@dataclass(frozen=True)
class Event:
    """Something that happened on the bus at time stamp *t* (s)."""

    t: float
    kind: str
    node: int | None
    text: str


@dataclass
class NodeState:
    """One drive node as the bus shows it."""

    node: int
    theta_rad: float | None = None
    q_rad: float | None = None
    torque_cmd_nm: float | None = None
    torque_actual_nm: float | None = None
    statusword: int | None = None
    power_state: str | None = None
    limit_active: bool = False
    nmt_state: str | None = None
    encoder_frames: int = 0


class SyncTiming:
    """SYNC intervals against the nominal period.

    :param rate_hz: the nominal SYNC rate; ``None``: the median of the first
        :data:`RATE_FROM_SYNCS` intervals.
    """

    def __init__(self, rate_hz: float | None = None) -> None:
        self.nominal_s: float | None = 1.0 / rate_hz if rate_hz else None
        self.given = rate_hz is not None
        self.count = 0
        self.last_t: float | None = None
        self.intervals: list[float] = []
        self.gaps = 0

    def feed(self, t: float) -> float | None:
        """A SYNC at time stamp *t*; returns its interval (s), ``None`` for the first."""
        self.count += 1
        prev, self.last_t = self.last_t, t
        if prev is None:
            return None
        d = t - prev
        self.intervals.append(d)
        if self.nominal_s is None and len(self.intervals) >= RATE_FROM_SYNCS:
            self.nominal_s = float(np.median(self.intervals[:RATE_FROM_SYNCS]))
        return d

    def lateness_us(self) -> dict[str, float] | None:
        """Interval minus the nominal period (us): ``p50``, ``p99``, ``max``, ``min``; ``None``
        before the period is known."""
        if self.nominal_s is None or not self.intervals:
            return None
        late = (np.asarray(self.intervals) - self.nominal_s) * 1e6
        return {
            "p50": float(np.percentile(late, 50)),
            "p99": float(np.percentile(late, 99)),
            "max": float(late.max()),
            "min": float(late.min()),
        }


@dataclass
class MonitorState:
    """Everything the monitor decoded so far.

    :param rate_hz: nominal SYNC rate (``None``: from the first SYNCs).
    :param counts_per_rev: ``(motor, link)`` counts per turn of the SEA encoders; the arm's
        joint encoders use *joint_counts_per_rev*.
    """

    rate_hz: float | None = None
    counts_per_rev: tuple[int, int] = (400_000, 65_536)
    joint_counts_per_rev: int = 131_072
    frames: int = 0
    decoded: int = 0
    undecodable: Counter[str] = field(default_factory=Counter)
    per_message: Counter[str] = field(default_factory=Counter)
    nodes: dict[int, NodeState] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)
    first_t: float | None = None
    last_t: float | None = None
    controller_nmt: str | None = None

    def __post_init__(self) -> None:
        self.sync = SyncTiming(self.rate_hz)
        self._codec = get_codec()
        self._last_msg: dict[str, can.Message] = {}
        self._angles: dict[tuple[int, str], UnwrappedAngle] = {}
        self.history: dict[str, deque[float]] = {
            k: deque(maxlen=_HISTORY) for k in ("t", "q", "theta", "cmd", "actual_t", "actual")
        }
        self._roles: dict[int, tuple[str, int]] = {}
        for fid, mc in self._codec.by_id.items():
            name = mc.name
            base, _, num = name.rpartition("_")
            if num.isdigit():
                self._roles[fid] = (base, int(num))
            else:
                self._roles[fid] = (name, 0)

    # -- input ------------------------------------------------------------------------------
    def feed(self, msg: can.Message) -> None:
        """Take one received frame."""
        self.frames += 1
        t = float(msg.timestamp or 0.0)
        if self.first_t is None:
            self.first_t = t
        self.last_t = t
        if msg.is_error_frame:
            self.undecodable["error_frame"] += 1
            return
        if msg.is_extended_id or msg.is_remote_frame or msg.is_fd:
            self.undecodable["extended_remote_or_fd"] += 1
            return
        mc = self._codec.by_id.get(msg.arbitration_id)
        if mc is None:
            self.undecodable["not_in_dbc"] += 1
            return
        try:
            values = mc.decode(msg.data)
        except FrameError as exc:
            self.undecodable[exc.reason] += 1
            return
        self.decoded += 1
        self.per_message[mc.name] += 1
        self._last_msg[mc.name] = msg
        kind, node = self._roles[msg.arbitration_id]
        v = dict(zip(mc.signals, values))
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is not None:
            handler(t, node, v)

    def _node(self, n: int) -> NodeState:
        if n not in self.nodes:
            self.nodes[n] = NodeState(n)
        return self.nodes[n]

    def _angle(self, node: int, which: str, raw: int, cpr: int, modulus: int, signed: bool) -> float:
        key = (node, which)
        if key not in self._angles:
            self._angles[key] = UnwrappedAngle(cpr, modulus, signed_raw=signed)
        return self._angles[key].update(raw)

    def _on_sync(self, t: float, _node: int, v: dict) -> None:
        d = self.sync.feed(t)
        nominal = self.sync.nominal_s
        if d is not None and nominal and d > GAP_PERIODS * nominal:
            self.sync.gaps += 1
            if self.sync.gaps <= 100:
                self.events.append(
                    Event(t, "sync_gap", None, f"SYNC {d * 1e3:.3f} ms after the last ({d / nominal:.1f} periods)")
                )

    def _on_encoders(self, t: float, node: int, v: dict) -> None:
        s = self._node(node)
        motor_cpr, link_cpr = self.counts_per_rev
        s.theta_rad = self._angle(node, "motor", int(v["motor_position"]), motor_cpr, 1 << 32, True)
        s.q_rad = self._angle(node, "link", int(v["load_position"]), link_cpr, link_cpr, False)
        s.encoder_frames += 1
        if node == min(self.nodes):
            self._record(t, s)

    def _on_joint_position(self, t: float, node: int, v: dict) -> None:
        s = self._node(node)
        cpr = self.joint_counts_per_rev
        s.q_rad = self._angle(node, "joint", int(v["position"]), cpr, cpr, False)
        s.encoder_frames += 1
        if node == min(self.nodes):
            self._record(t, s)

    def _record(self, t: float, s: NodeState) -> None:
        h = self.history
        h["t"].append(t)
        h["q"].append(s.q_rad if s.q_rad is not None else math.nan)
        h["theta"].append(s.theta_rad if s.theta_rad is not None else math.nan)
        h["cmd"].append(s.torque_cmd_nm if s.torque_cmd_nm is not None else math.nan)

    def _on_torque_command(self, _t: float, node: int, v: dict) -> None:
        self._node(node).torque_cmd_nm = float(v["target_torque"])

    def _on_status(self, t: float, node: int, v: dict) -> None:
        s = self._node(node)
        sw = int(v["statusword"])
        s.torque_actual_nm = float(v["actual_torque"])
        if node == min(self.nodes):
            self.history["actual_t"].append(t)
            self.history["actual"].append(s.torque_actual_nm)
        try:
            state = power_state(sw).name
        except ValueError:
            state = f"invalid 0x{sw:04X}"
        if state != s.power_state:
            if state == PowerState.FAULT.name:
                err = _name(EmcyCode, int(v["error_code"]))
                self.events.append(
                    Event(t, "fault", node, f"drive {node} entered FAULT (statusword 0x{sw:04X}, error {err})")
                )
            elif s.power_state == PowerState.FAULT.name:
                self.events.append(Event(t, "fault_cleared", node, f"drive {node} left FAULT -> {state}"))
            elif s.power_state is not None:
                self.events.append(Event(t, "state", node, f"drive {node}: {s.power_state} -> {state}"))
        s.statusword, s.power_state = sw, state
        s.limit_active = bool(sw & 0x0800)

    def _on_emcy(self, t: float, node: int, v: dict) -> None:
        code = int(v["error_code"])
        text = "error reset" if code == 0 else _name(EmcyCode, code)
        self.events.append(
            Event(
                t,
                "emcy",
                node,
                f"EMCY from drive {node}: {text} "
                f"(register 0x{int(v['error_register']):02X}, detail {int(v['detail'])})",
            )
        )

    def _on_heartbeat(self, t: float, node: int, v: dict) -> None:
        state = _name(NmtState, int(v["nmt_state"]))
        if node:
            s = self._node(node)
            if state != s.nmt_state and state == NmtState.boot_up.name:
                self.events.append(Event(t, "boot", node, f"drive {node} booted"))
            s.nmt_state = state
        else:
            self.controller_nmt = state

    def _on_heartbeat_controller(self, _t: float, _node: int, v: dict) -> None:
        self.controller_nmt = _name(NmtState, int(v["nmt_state"]))

    def _on_nmt(self, t: float, _node: int, v: dict) -> None:
        target = int(v["node_id"])
        self.events.append(
            Event(
                t,
                "nmt",
                target or None,
                f"NMT {_name(NMT, int(v['command']))} to {'all nodes' if not target else f'node {target}'}",
            )
        )

    # -- output -----------------------------------------------------------------------------
    def last_frames(self) -> dict[str, can.Message]:
        """The last frame of every message seen, by DBC name."""
        return dict(self._last_msg)

    @property
    def faults(self) -> list[Event]:
        """EMCYs (other than error resets) and drives entering FAULT."""
        return [e for e in self.events if e.kind == "fault" or (e.kind == "emcy" and "error reset" not in e.text)]

    def elapsed_s(self) -> float:
        """Time stamps covered so far (s)."""
        return 0.0 if self.first_t is None or self.last_t is None else self.last_t - self.first_t
