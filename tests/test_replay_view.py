"""The parts of replay that read a trace: attribution, tick numbering, the bus-order fix, the scheduler.

Synthetic traces built with the real frame builders (exact bytes), so each rule is tested alone.
"""

from __future__ import annotations

import can
import pytest

from canrig.dbc.canopen import NMT
from canrig.dbc.e2e import sync_counter
from canrig.firmware_py.encode import CommandFrames
from canrig.firmware_py.scheduler import Overrun
from canrig.rig_sim.frames import RigFrames
from canrig.tools.replay.bus import classify
from canrig.tools.replay.clock import ReplayScheduler, VirtualClock
from canrig.tools.replay.timeline import END, FAULT, Decision, normalize
from canrig.tools.replay.view import Role, attribute
from canrig.tools.trace.reader import TraceFrame

TX, RX = CommandFrames((1,)), RigFrames((1,))
P = 1e-3


def frame(msg: can.Message, t: float, mark: str | None, channel: str = "can0") -> TraceFrame:
    msg = can.Message(
        timestamp=t,
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        data=bytes(msg.data),
        channel=channel,
        is_rx=None if mark is None else mark == "R",
    )
    return TraceFrame(msg, 0)


def test_roles_channel_unknown_ids_and_error_frames():
    frames = [
        frame(TX.nmt(NMT.start, 0), 0.0, None),
        frame(can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\1"), 0.1, None),
        frame(can.Message(arbitration_id=0x18FF0001, is_extended_id=True, data=b"\1"), 0.1, None),
        frame(TX.sync(1), 0.2, None),
        frame(RX.encoders(1, 10, 20, 1), 0.3, None, channel="can1"),
        frame(RX.encoders(1, 10, 20, 1), 0.3, None),
        TraceFrame(can.Message(timestamp=0.4, is_error_frame=True, channel="can0"), 0),
    ]
    view = attribute(frames, realtime=False, period_s=P)
    assert view.roles == [
        Role.CONTROLLER,
        Role.UNKNOWN,
        Role.UNKNOWN,
        Role.CONTROLLER,
        Role.OTHER_CHANNEL,
        Role.INPUT,
        Role.INPUT,
    ]
    assert dict(view.unknown_ids) == {"0x123": 1, "0x18FF0001": 1} and dict(view.other_channels) == {"can1": 1}
    assert view.source == "bus" and view.channel == "can0" and view.boot == "wait"


def test_own_trace_and_boot_reset_are_recognised():
    frames = [
        frame(TX.nmt(NMT.reset_communication, 0), 0.0, "T"),
        frame(RX.heartbeat(1, 0), 0.1, "R"),
        frame(TX.nmt(NMT.start, 0), 0.2, "T"),
    ]
    view = attribute(frames, realtime=False, period_s=P)
    assert view.source == "controller" and view.boot == "reset"
    frames[1] = frame(RX.heartbeat(1, 0), 0.1, "T")  # a mark that is not the DBC's: another node's trace
    assert attribute(frames, realtime=False, period_s=P).source == "bus"


def test_real_time_ticks_are_numbered_by_sync_counter_and_time():
    ks = [0, 1, 2, 5, 5 + 240, 5 + 240 + 3]  # a skip of 2, a stall of exactly 240 periods, a skip of 2
    frames = [frame(TX.sync(sync_counter(k)), k * P, "T") for k in ks]
    assert [t.k for t in attribute(frames, realtime=True, period_s=P).ticks] == ks
    assert [t.k for t in attribute(frames, realtime=False, period_s=P).ticks] == list(range(len(ks)))


def test_classify_timing_and_values():
    assert classify(TX.sync(5), TX.sync(6)) == "timing"  # another tick
    assert classify(TX.torque(1, 0.5, 7), TX.torque(1, 0.6, 7)) == "values"
    assert classify(TX.torque(1, 0.5, 7), TX.torque(1, 0.5, 8)) == "timing"
    assert classify(TX.torque(1, 0.5, 7), TX.controlword(1, 6, 7)) == "timing"


def _bus_tick(k: int, t_sync: float, t_fb: float, t_cmd: float, torque: float, fb_first: bool = True):
    c = sync_counter(k)
    sync = frame(TX.sync(c), t_sync, None)
    fb = frame(RX.encoders(1, 100 + k, 0, c), t_fb, None)
    cmd = frame(TX.torque(1, torque, c), t_cmd, None)
    return [sync, fb, cmd] if fb_first else [sync, cmd, fb]


def test_bus_order_late_feedback_is_moved_after_the_held_command():
    # tick 2's feedback is on the bus before its command, but after the latest start of tick 3
    # (deadline 3 ms + 0.5 ms): the controller held (same torque), skipped tick 3
    frames = (
        _bus_tick(0, 0.0, 0.0002, 0.0003, 0.10)
        + _bus_tick(1, 0.001, 0.0012, 0.0013, 0.20)
        + _bus_tick(2, 0.002, 0.0036, 0.0036, 0.20)
        + _bus_tick(4, 0.004, 0.0042, 0.0043, 0.30)
    )
    view = attribute(frames, realtime=True, period_s=P)
    out = normalize(view, (1,), P, 0.5, "skip")
    assert out.held == [2] and out.ambiguous == []
    ids = [f.msg.arbitration_id for f in out.frames[6:9]]
    assert ids == [0x080, 0x201, 0x181]  # the held command before the late encoder frame


def test_bus_order_certain_fresh_ticks_are_left_alone():
    frames = (
        _bus_tick(0, 0.0, 0.0002, 0.0003, 0.10)
        + _bus_tick(1, 0.001, 0.0036, 0.0037, 0.20)  # late on the bus, but another torque: fresh
        + _bus_tick(3, 0.003, 0.0032, 0.0033, 0.20)
    )
    out = normalize(attribute(frames, realtime=True, period_s=P), (1,), P, 0.5, "skip")
    assert out.held == [] and out.frames == frames


def test_bus_order_undecidable_ticks_are_counted_and_can_be_overridden():
    # feedback before the latest start on the bus, command after it, same torque, a skip follows
    frames = (
        _bus_tick(0, 0.0, 0.0002, 0.0003, 0.10)
        + _bus_tick(1, 0.001, 0.0024, 0.0026, 0.10)
        + _bus_tick(3, 0.003, 0.0032, 0.0033, 0.30)
    )
    view = attribute(frames, realtime=True, period_s=P)
    first = normalize(view, (1,), P, 0.5, "skip")
    assert first.ambiguous == [1] and first.held == []
    other = normalize(view, (1,), P, 0.5, "skip", overrides={1: True})
    assert other.held == [1] and [f.msg.arbitration_id for f in other.frames[3:6]] == [0x080, 0x201, 0x181]


class _Timeline:
    base = 0.0

    def __init__(self, decision: Decision) -> None:
        self.d = decision

    def after(self, k: int) -> Decision | None:
        return self.d if k == self.d.k else None


def _scheduler(policy: str, decision: Decision) -> ReplayScheduler:
    s = ReplayScheduler(
        P, policy=policy, tolerance=0.5, clock=VirtualClock(), timeline=_Timeline(decision), slack_s=5e-6
    )
    s.start(0.0)
    return s


def test_the_scheduler_takes_the_recorded_skip_when_its_policy_allows_it():
    # tick 3's last frame at 4.7 ms, the next SYNC (tick 5) at 5.0 ms: skip decided at 4.7 ms
    s = _scheduler("skip", Decision(3, 0.0047, 0.0050, 5))
    assert s.next_tick(3, 0.0) == 5 and s.misses == 1 and s.unmatched == []


def test_the_scheduler_under_another_policy_decides_otherwise_and_says_so():
    s = _scheduler("delay", Decision(3, 0.0047, 0.0050, 5))
    assert s.next_tick(3, 0.0) == 4 and s.unmatched == [3]
    s = _scheduler("fault", Decision(3, 0.0047, 0.0050, 5))
    with pytest.raises(Overrun):
        s.next_tick(3, 0.0)
    assert s.unmatched == [3]


def test_the_scheduler_reproduces_a_late_start_and_a_recorded_overrun():
    s = _scheduler("skip", Decision(3, 0.0041, 0.0042, 4))  # 0.1 ms late, within the tolerance
    assert s.next_tick(3, 0.0) == 4 and s.late_starts == 1 and s.misses == 0
    s = _scheduler("fault", Decision(3, 0.0047, 0.0049, FAULT))
    with pytest.raises(Overrun):
        s.next_tick(3, 0.0)
    assert s.unmatched == []
    s = _scheduler("fault", Decision(3, 0.0031, 0.0032, END))
    assert s.next_tick(3, 0.0) == 4 and s.unmatched == []


def test_bus_order_in_lockstep_feedback_after_the_watchdog_is_moved_after_the_held_command():
    # lockstep: the controller waits response_timeout_s (here 1 s) for a tick's feedback, then holds
    frames = (
        _bus_tick(0, 0.0, 0.0002, 0.0003, 0.10)
        + _bus_tick(1, 0.001, 1.0015, 1.0016, 0.10)  # logged 1.0005 s after its SYNC: too late
        + _bus_tick(2, 1.002, 1.0022, 1.0023, 0.30)
    )
    view = attribute(frames, realtime=False, period_s=P)
    out = normalize(view, (1,), P, 0.5, "skip", lockstep_timeout_s=1.0)
    assert out.held == [1] and [f.msg.arbitration_id for f in out.frames[3:6]] == [0x080, 0x201, 0x181]
    assert normalize(view, (1,), P, 0.5, "skip", lockstep_timeout_s=2.0).held == []


def test_real_time_ticks_of_syncs_without_a_counter_are_numbered_by_time():
    ks = [0, 1, 2, 5, 6, 300]
    frames = [frame(can.Message(arbitration_id=0x080, is_extended_id=False, data=b""), k * P + 2e-5, "T") for k in ks]
    assert [t.k for t in attribute(frames, realtime=True, period_s=P).ticks] == ks


def test_bus_order_feedback_before_a_safe_stop_is_moved_after_it():
    # tick 2's feedback came too late (the hold limit ran out): on the bus it precedes the stop
    c2 = sync_counter(2)
    frames = (
        _bus_tick(0, 0.0, 0.0002, 0.0003, 0.10)
        + _bus_tick(1, 0.001, 0.0012, 0.0013, 0.20)
        + [
            frame(TX.sync(c2), 0.002, None),
            frame(RX.encoders(1, 102, 0, c2), 0.0031, None),
            frame(TX.torque(1, 0.0, c2), 0.0032, None),
            frame(TX.controlword(1, 6, c2), 0.0033, None),
            frame(RX.status(1, 0x0231, 0.0, 0, c2), 0.0034, None),
        ]
    )
    view = attribute(frames, realtime=True, period_s=P)
    out = normalize(view, (1,), P, 0.5, "skip")
    assert out.held == [2] and [f.msg.arbitration_id for f in out.frames[6:]] == [0x080, 0x201, 0x301, 0x181, 0x281]
    assert normalize(view, (1,), P, 0.5, "skip", overrides={2: False}).held == []
