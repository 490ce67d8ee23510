"""What the wall clock decided in a recorded real-time run, read back from its trace.

The real-time loop makes two kinds of decisions on the wall clock (:mod:`canrig.firmware_py.realtime`):

- **which tick comes next** (the overrun policy: ``skip`` jumps the SYNC counter over the missed
  deadlines, ``delay`` shifts the time base, ``fault`` stops): the trace holds the outcome, the next
  SYNC's counter, and the time window in which the loop took it (from its last frame of the tick to
  the next SYNC). :class:`Timeline` hands both to the replay's scheduler
  (:class:`~canrig.tools.replay.clock.ReplayScheduler`), which runs the real policy on a time chosen
  inside that window, so a changed policy, period or tolerance diverges where it would have
  decided otherwise;
- **whether a tick's feedback came in time**, before the latest start of the next tick, or the last
  command was held. In the controller's own trace the order says it (a held command goes out
  before anything that arrived after the deadline is taken in). A trace recorded by another node
  shows the bus's order, where late feedback may still precede the held command; there
  :func:`normalize` decides from the time stamps and moves such feedback after the command, into
  the order the controller saw. Certain: a tick followed by no missed deadline did not hold (a held
  tick always ends after the next tick's latest start); a command with another torque than the last
  one was fresh (a held command repeats it); a command logged before the latest start was fresh.
  Otherwise the feedback's time stamp against the latest start decides (late: logged after it; or
  the command followed the feedback faster than any fresh command did), and the tick is counted as
  *ambiguous*: the trace's clock is not the controller's, so a frame that arrived within about one
  bus round trip of its deadline cannot be told apart.

Times are the trace's own (its clock, whatever it is): the time base is where the SYNC frames say
the deadlines were (a SYNC never leaves before its deadline), ``min(stamp(SYNC k) - k * period)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from canrig.dbc.canopen import Controlword, names_for_node
from canrig.dbc.codec import get_codec
from canrig.tools.replay.view import Role, Tick, TraceView, signal
from canrig.tools.trace.reader import TraceFrame

__all__ = ["Decision", "Normalized", "Timeline", "normalize", "spread"]

#: Outcomes of a tick besides "tick k' next": the run ended normally, the loop faulted after the
#: tick (an overrun under the ``fault`` policy), or the trace does not say (it ends there).
END, FAULT, UNKNOWN = "end", "fault", "unknown"


@dataclass(frozen=True)
class Decision:
    """What the recorded scheduler decided after tick *k*: *outcome* (the next tick, or one of
    ``end``, ``fault``, ``unknown``), taken at a time between *lo* and *hi* (s, the trace's clock)."""

    k: int
    lo: float
    hi: float
    outcome: int | str


def _burst_end(view: TraceView, t: Tick) -> int | None:
    """Index of the last frame of tick *t*'s command burst (before a shut-down that follows it)."""
    codec = get_codec()
    seen: set[str] = set()
    last = None
    for i in t.ctrl:
        if view.ending.shutdown_at is not None and i >= view.ending.shutdown_at:
            break
        name = codec.by_id[view.frames[i].msg.arbitration_id].name
        if name.startswith("TORQUE_COMMAND_"):
            if name in seen:
                break
            seen.add(name)
        last = i
    return last


class Timeline:
    """The recorded scheduler's decisions, tick by tick (see the module docstring).

    :param view: the attributed trace (real time: ticks numbered by SYNC counter).
    :param period_s: the control period (s).
    """

    def __init__(self, view: TraceView, period_s: float, *, external_stop: bool = False) -> None:
        self.period_s = period_s
        ticks = view.ticks
        #: The trace's time of tick 0's deadline (s).
        self.base = min((t.stamp - t.k * period_s for t in ticks), default=0.0)
        self.decisions: dict[int, Decision] = {}
        for n, t in enumerate(ticks):
            end = _burst_end(view, t)
            lo = view.frames[end].msg.timestamp if end is not None else t.stamp
            if n + 1 < len(ticks):
                self.decisions[t.k] = Decision(t.k, lo, ticks[n + 1].stamp, ticks[n + 1].k)
                continue
            nxt = next((i for i in t.ctrl if end is None or i > end), None)
            hi = view.frames[nxt].msg.timestamp if nxt is not None else math.inf
            if view.ending.fault_after_tick and not external_stop:
                outcome: int | str = FAULT
            elif view.ending.shutdown_at is not None or view.ending.interrupted:
                outcome = END
            else:
                outcome = UNKNOWN
            self.decisions[t.k] = Decision(t.k, lo, hi, outcome)

    def after(self, k: int) -> Decision | None:
        """The recorded decision after tick *k* (``None``: no such recorded tick)."""
        return self.decisions.get(k)


@dataclass
class Normalized:
    """The frames in the order the controller saw them, and how that was decided."""

    frames: list[TraceFrame]
    #: Ticks whose feedback was judged late (the recorded controller held its command).
    held: list[int] = field(default_factory=list)
    #: Ticks whose decision the time stamps could not settle (held or not, as :attr:`held` says).
    ambiguous: list[int] = field(default_factory=list)
    #: :func:`spread` of the trace (s).
    clock_spread_s: float = 0.0


def _feedback_ids(node_ids: tuple[int, ...]) -> dict[int, int]:
    codec = get_codec()
    out = {}
    for n in node_ids:
        names = names_for_node(n)
        for role in ("encoders", "joint_position"):
            out[codec[names[role]].frame_id] = n
    return out


def normalize(
    view: TraceView,
    node_ids: tuple[int, ...],
    period_s: float,
    tolerance: float,
    policy: str,
    overrides: dict[int, bool] | None = None,
    *,
    lockstep_timeout_s: float | None = None,
    own: bool = False,
) -> Normalized:
    """The frames of a bus-view trace in the controller's order (module docstring).

    :param tolerance: ``late_tolerance`` (fraction of a period).
    :param policy: the overrun policy (under ``skip`` a tick followed by the next one did not hold).
    :param lockstep_timeout_s: a lockstep run: a tick's feedback was late when it came after this
        watchdog (``response_timeout_s``) from the tick's SYNC, not by a deadline.
    :param overrides: tick -> held, for ticks whose decision is ambiguous (the replay tries the
        other reading when the first one diverges there or after).
    :param own: the controller's own trace, recorded before the safe stop went out at once: only a
        tick's feedback before its safe stop is moved (it came after the decision to stop; since the
        stop goes out at once, the recorder puts it after the stop).
    """
    overrides = overrides or {}
    frames, roles, ticks = view.frames, view.roles, view.ticks
    fb_ids = _feedback_ids(node_ids)
    torque_names = {get_codec()[names_for_node(n)["torque_command"]].frame_id: n for n in node_ids}
    eps = 20e-6  # rounding of time stamps, a SYNC's own lateness
    base = _suffix_base(ticks, period_s)
    out = Normalized(frames=list(frames), clock_spread_s=spread(ticks, period_s))
    last_torque: dict[int, float | int | None] = {n: 0.0 for n in node_ids}
    moves: dict[int, list[int]] = {}  # burst end index -> input indices to put after it
    moved: set[int] = set()
    for n, t in enumerate(ticks):
        cmds = [i for i in t.ctrl if frames[i].msg.arbitration_id in torque_names]
        if not cmds:
            continue
        c = cmds[0]
        torques = {
            torque_names[frames[i].msg.arbitration_id]: signal(i, frames, "target_torque", view.codec) for i in cmds
        }
        repeats = all(torques.get(node) == last_torque[node] for node in node_ids)
        last_torque.update(torques)
        first_of_node: dict[int, int] = {}
        for i in range(t.sync + 1, c):
            node = fb_ids.get(frames[i].msg.arbitration_id)
            if node is None or node in first_of_node or roles[i] is not Role.INPUT:
                continue
            ctr = signal(i, frames, "sync_counter", view.codec)
            if ctr is None or ctr == t.counter:  # without a counter: the first after the SYNC
                first_of_node[node] = i
        if len(first_of_node) < len(node_ids):
            continue  # the command went out before the tick's feedback was on the bus: held
        f = max(first_of_node.values())
        s_f, s_c = frames[f].msg.timestamp, frames[c].msg.timestamp
        if lockstep_timeout_s is not None:
            ls = t.stamp + lockstep_timeout_s
        else:
            ls = base[n] + (t.k + 1 + tolerance) * period_s
        nxt = ticks[n + 1] if n + 1 < len(ticks) else None
        if nxt is None and _stops_at(view, t, c):
            # the run's safe stop instead of a command (zero torque, then shutdown): most likely the
            # feedback never came (the hold limit ran out); the other reading is tried if need be
            held = True if own or s_f > ls + eps else overrides.get(t.k, True)
            if not own and s_f <= ls + eps:
                out.ambiguous.append(t.k)
            end: int | None = t.ctrl[-1]
        elif own:
            continue
        else:
            if lockstep_timeout_s is None and policy == "skip" and nxt is not None and nxt.k == t.k + 1:
                continue  # a held tick always ends after the next tick's latest start: a skip follows
            if not repeats or s_c < ls - eps:
                continue  # a held command repeats the last torque, and never leaves before the latest start
            if s_f > ls + eps:
                held = True  # on the bus after the latest start: at the controller later still
            else:
                held = overrides.get(t.k, False)
                out.ambiguous.append(t.k)
            end = _burst_end(view, t)
        if held:
            out.held.append(t.k)
            late = [i for i in range(f, c) if roles[i] is Role.INPUT]
            moves.setdefault(end if end is not None else c, []).extend(late)
            moved.update(late)
    if moves:
        order: list[TraceFrame] = []
        for i, fr in enumerate(frames):
            if i not in moved:
                order.append(fr)
            for j in moves.get(i, ()):
                order.append(frames[j])
        out.frames = order
    return out


def _stops_at(view: TraceView, t: Tick, c: int) -> bool:
    """Tick *t*'s controller frames from *c* on are a faulted safe stop: zero torques, then the
    controlword *shutdown* (and nothing else)."""
    codec = get_codec()
    rest = [i for i in t.ctrl if i >= c]
    for i in rest:
        name = codec.by_id[view.frames[i].msg.arbitration_id].name
        if name.startswith("TORQUE_COMMAND_"):
            if signal(i, view.frames, "target_torque", view.codec) != 0:
                return False
        elif not (
            name.startswith("CONTROLWORD_")
            and signal(i, view.frames, "controlword", view.codec) == Controlword.shutdown
        ):
            return False
    return any(codec.by_id[view.frames[i].msg.arbitration_id].name.startswith("CONTROLWORD_") for i in rest)


def _suffix_base(ticks: list[Tick], period_s: float) -> list[float]:
    """Per tick, the least ``stamp(SYNC j) - j * period`` over it and the ticks after it: where its
    deadline was (a SYNC never leaves before its deadline; under ``delay`` the base only moves on)."""
    base = [0.0] * len(ticks)
    running = math.inf
    for n in range(len(ticks) - 1, -1, -1):
        running = min(running, ticks[n].stamp - ticks[n].k * period_s)
        base[n] = running
    return base


def spread(ticks: list[Tick], period_s: float) -> float:
    """The latest a SYNC was stamped after its deadline (s): how far the trace's clock strays from
    the controller's (its own lateness in the controller's trace; plus the relay's in another's)."""
    base = _suffix_base(ticks, period_s)
    return max((t.stamp - b - t.k * period_s for t, b in zip(ticks, base)), default=0.0)
