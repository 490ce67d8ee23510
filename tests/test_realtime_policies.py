"""Real-time policies under an injected clock: deadline misses, late feedback and overruns, forced.

The real :class:`~canrig.firmware_py.realtime.RealtimeLoop` runs against the real in-process rig on
a python-can ``virtual`` bus; only its clock and its sleep are injected (:class:`FakeTime`). The
rig answers when the script says its answer has arrived (``latency``), and the application takes
as long as the script says (``compute``), so every run is exactly reproducible and each policy's
documented behaviour (``firmware_py/scheduler.py``, ``firmware_py/realtime.py``) is asserted
exactly: which SYNC counters went out and when, what was held, what faulted, what metrics.json
says. Nothing here depends on the machine's load.
"""

from __future__ import annotations

import itertools
import json
import uuid
from dataclasses import dataclass, field

import can
import pytest

from canrig.dbc.canopen import Controlword, PowerState
from canrig.dbc.codec import get_codec
from canrig.firmware_py.config import build_app
from canrig.firmware_py.realtime import PROGRESS_PERIOD_S, RealtimeLoop
from canrig.firmware_py.scheduler import RealtimeParams
from canrig.rig_sim.node import RigNode
from canrig.rig_sim.service import RigService
from canrig.tools.run.config import resolve
from canrig.tools.run.folder import build_metrics

RATE = 100.0
PERIOD = 1.0 / RATE  # 10 ms; the tolerance (0.5 periods) is 5 ms
#: What one read of the fake clock costs (s): makes the spin before a deadline terminate.
READ_COST = 1e-6
SYNC = 0x080


class FakeTime:
    """A monotonic clock that moves only when read (a microsecond per read), slept, or told to."""

    def __init__(self) -> None:
        self.now = 1000.0

    def clock(self) -> float:
        self.now += READ_COST
        return self.now

    def sleep(self, dt: float) -> None:
        self.now += max(0.0, dt)

    def advance(self, dt: float) -> None:
        self.now += dt


@dataclass
class Frame:
    t: float
    tx: bool
    msg: can.Message


@dataclass
class Sink:
    """The loop's trace sink: every frame with the (fake) time it was seen."""

    time: FakeTime
    frames: list[Frame] = field(default_factory=list)

    def on_frame(self, msg: can.Message, tx: bool) -> None:
        self.frames.append(Frame(self.time.now, tx, msg))

    def service(self, budget_s: float) -> None:
        pass

    def sent(self, name: str) -> list[Frame]:
        fid = get_codec()[name].frame_id
        return [f for f in self.frames if f.tx and f.msg.arbitration_id == fid]


class World:
    """The real-time loop, the rig and a script of delays, on one fresh virtual channel."""

    def __init__(self, ticks: int, overrun: str, *, latency=None, compute=None, hold_ticks: int = 2) -> None:
        channel = f"rt-{uuid.uuid4().hex[:10]}"
        self.ctrl_bus = can.Bus(interface="virtual", channel=channel)
        self.rig_bus = can.Bus(interface="virtual", channel=channel)
        self.resolved = resolve(None, {"rate_hz": RATE, "duration_s": ticks / RATE})
        self.time = FakeTime()
        self.sink = Sink(self.time)
        self.latency: dict[int, float] = latency or {}
        self.compute: dict[int, float] = compute or {}
        self.rig = RigService(self.rig_bus, RigNode(self.resolved.rig))
        self.rig.start()
        self.app = build_app(self.resolved.controller)
        tick = self.app.tick

        def slow_tick(k, t, feedback):
            self.time.advance(self.compute.get(k, 0.0))
            return tick(k, t, feedback)

        self.app.tick = slow_tick  # type: ignore[method-assign]
        params = self.resolved.controller.controller
        if hold_ticks != params.hold_ticks:
            from dataclasses import replace

            params = replace(params, hold_ticks=hold_ticks)
        self.loop = RealtimeLoop(
            self.ctrl_bus,
            self.app,
            rate_hz=RATE,
            ticks=ticks,
            params=params,
            sink=self.sink,
            idle=self.idle,
            clock=self.time.clock,
            sleep=self.time.sleep,
            realtime=RealtimeParams(spin_us=200.0, overrun=overrun, sched_fifo_priority=0, late_tolerance=0.5),
        )
        self._sync_at: dict[int, float] = {}

    def idle(self) -> int | None:
        """Service the rig unless its answer to this tick's SYNC is, by the script, still on its way."""
        loop = self.loop
        k = loop._tick
        if k is not None and not loop.slots.consumed and k in self.latency:
            if k not in self._sync_at:
                self._sync_at[k] = self.sink.sent("SYNC")[-1].t
            due = self._sync_at[k] + self.latency[k]
            if self.time.now < due:
                self.time.advance(min(1e-4, due - self.time.now))
                return None  # nothing yet, and more may come: the loop keeps waiting until its deadline
        return self.rig.service()

    def run(self):
        try:
            self.result = self.loop.run()
        finally:
            self.rig.service()
            self.ctrl_bus.shutdown()
            self.rig_bus.shutdown()
        return self.result

    # -- what happened ---------------------------------------------------------------------
    def sync_counters(self) -> list[int]:
        return [f.msg.data[0] for f in self.sink.sent("SYNC")]

    def sync_times(self) -> list[float]:
        return [f.t for f in self.sink.sent("SYNC")]

    def torques(self) -> list[tuple[int, float]]:
        """(sync counter, target torque) of every torque command sent."""
        mc = get_codec()["TORQUE_COMMAND_1"]
        return [(int(v[1]), float(v[0])) for v in (mc.decode(f.msg.data) for f in self.sink.sent("TORQUE_COMMAND_1"))]

    def metrics(self) -> dict:
        m = build_metrics(
            self.resolved, self.result, trace_digest="", trace={}, rig=self.rig.metrics(), joints=self.app.joints
        )
        return json.loads(json.dumps(m))  # what metrics.json holds


def t0(world: World) -> float:
    return world.loop.scheduler.t0


def counters(ticks) -> list[int]:
    return [k % 240 + 1 for k in ticks]


# -- no miss: the baseline ----------------------------------------------------------------------
def test_on_time_every_sync_leaves_at_its_deadline():
    w = World(20, "skip")
    res = w.run()
    assert res.faults == [] and res.ticks == 20 and res.deadline_misses == 0
    assert w.sync_counters() == counters(range(20))
    base = t0(w)
    for k, t in enumerate(w.sync_times()):
        assert 0.0 <= t - (base + k * PERIOD) < 20e-6  # at the deadline, to the spin's microseconds
    loop = res.loop
    assert (loop["skipped_ticks"], loop["late_starts"], loop["missed_feedback"], loop["late_commands_sent"]) == (
        0,
        0,
        0,
        0,
    )
    assert loop["lateness_us"]["n"] == 20 and loop["lateness_us"]["max"] < 20


def test_progress_and_the_abort_poll_come_every_quarter_second_of_run_time():
    """At 100 Hz every 25 ticks (the lockstep loop's 250 would be 2.5 s here); a child that died
    (``should_abort``) ends the run at the next poll, safely."""
    w = World(60, "skip")
    assert w.loop.progress_every == round(RATE * PROGRESS_PERIOD_S) == 25
    seen: list[int] = []
    w.loop.progress = lambda done, total: seen.append(done)
    w.loop.should_abort = lambda: "rig process exited" if len(seen) == 2 else None
    res = w.run()
    assert seen == [25, 50]
    (fault,) = res.faults
    assert fault.reason.value == "drive_fault" and fault.detail == "rig process exited" and fault.tick == 49


# -- skip: the counter jumps, never a burst ---------------------------------------------------------
def test_skip_jumps_the_counter_by_the_periods_that_passed_and_never_bursts():
    """Tick 5 computes for 23.5 ms: it ends 13.5 ms after tick 6's deadline, beyond the 5 ms
    tolerance. Ticks 6 and 7 are skipped (their deadlines passed), tick 8 runs at its own deadline:
    SYNC counter 6 is followed by 9, and the rig integrates the three periods that passed."""
    w = World(20, "skip", compute={5: 0.0235})
    res = w.run()
    ran = [*range(6), *range(8, 20)]
    assert w.sync_counters() == counters(ran)
    times = w.sync_times()
    base = t0(w)
    for k, t in zip(ran, times):
        assert 0.0 <= t - (base + k * PERIOD) < 20e-6, k  # every SYNC at its own deadline: no burst
    assert min(b - a for a, b in itertools.pairwise(times)) > PERIOD - 20e-6
    assert res.faults == [] and res.ticks == 18
    assert res.deadline_misses == 2
    loop = res.loop
    assert (loop["skipped_ticks"], loop["late_starts"], loop["missed_feedback"], loop["late_commands_sent"]) == (
        2,
        0,
        0,
        1,  # tick 5's command left after tick 6's deadline
    )
    node = w.rig.node
    assert node.periods == 19 and node.syncs == 18  # 19 periods integrated from 18 SYNCs
    assert node.physics_steps == 19 * node.substeps and node.late_commands == 0
    m = w.metrics()
    assert (m["deadline_misses"], m["loop"]["skipped_ticks"], m["loop"]["late_commands_sent"]) == (2, 2, 1)
    assert m["loop"]["overrun_policy"] == "skip" and m["ticks"] == 18 and m["late_commands"] == 0


def test_a_long_tick_shows_in_where_the_misses_fall_and_in_the_sync_gaps():
    """Tick 5 computes for 43.5 ms (the controller itself stalls): SYNC 10 leaves 50 ms after SYNC 5,
    over the 30 ms a running controller leaves (hold_ticks 2 + 1 periods); the four skipped ticks are
    counted at tick 6's window, and without a fault nothing is relabelled."""
    w = World(40, "skip", compute={5: 0.0435})
    res = w.run()
    assert res.faults == [] and res.deadline_misses == 4
    loop = w.metrics()["loop"]
    assert loop["misses_by_window"] == {"0-9": 4}
    assert (loop["largest_sync_gap_tick"], loop["sync_gaps_over_allowance"]) == (10, 1)
    assert abs(loop["largest_sync_gap_us"] - 50_000.0) < 20.0 and loop["sync_gap_allowance_us"] == 30_000.0
    assert set(loop["host"]) == {"steal_ms", "runqueue_wait_ms", "cpu_ms", "cpu_pressure_ms"}


def test_feedback_lost_of_an_on_time_controller_names_the_round_trips():
    """No feedback from tick 10 on, the controller on time: feedback_lost, not controller_stalled,
    with the round trips of the last fresh ticks (the rig answers in 0 s of fake time)."""
    w = World(40, "skip", latency={k: 0.017 for k in range(10, 40)})
    (fault,) = w.run().faults
    assert fault.reason.value == "feedback_lost"
    assert "the controller was on time; round trips of the last 5 fresh ticks: 0.00, 0.00, 0.00, 0.00, 0.00 ms" in (
        fault.detail
    )


# -- delay: the time base shifts ----------------------------------------------------------------------
def test_delay_runs_the_late_tick_at_once_and_shifts_every_later_deadline():
    """The same 23.5 ms tick under ``delay``: no tick is dropped; tick 6 starts as soon as tick 5 is
    done, and every later deadline moves by the 13.5 ms lateness."""
    w = World(20, "delay", compute={5: 0.0235})
    res = w.run()
    assert w.sync_counters() == counters(range(20))
    times = w.sync_times()
    base = times[0]  # tick 0 left at its deadline (to 20 us): the original time base
    for k in range(6):
        assert times[k] - (base + k * PERIOD) == pytest.approx(0.0, abs=20e-6)
    shift = times[6] - (base + 6 * PERIOD)
    assert shift == pytest.approx(0.0135, abs=50e-6)
    moved = t0(w)  # the scheduler's time base after the run
    assert moved - base == pytest.approx(shift, abs=30e-6)
    for k in range(7, 20):
        assert 0.0 <= times[k] - (moved + k * PERIOD) < 20e-6, k
    assert res.faults == [] and res.ticks == 20 and res.deadline_misses == 1
    loop = res.loop
    # the scheduler counts the late tick as a miss ("skipped_ticks" = scheduler misses, whatever the policy)
    assert (loop["skipped_ticks"], loop["late_starts"], loop["late_commands_sent"]) == (1, 0, 1)
    assert w.rig.node.periods == 19 and w.rig.node.syncs == 20
    assert w.metrics()["loop"]["overrun_policy"] == "delay"


# -- fault: the safe stop ---------------------------------------------------------------------------
def test_fault_policy_stops_safely_at_the_first_miss():
    w = World(20, "fault", compute={5: 0.0235})
    res = w.run()
    assert w.sync_counters() == counters(range(6))
    (fault,) = res.faults
    assert fault.reason.value == "overrun" and fault.tick == 5
    assert fault.detail.startswith("tick 5 finished 135") and "after the deadline of tick 6" in fault.detail
    # after the last SYNC: the fresh command of tick 5, then zero torque, then the shut-down controlword
    last_sync = max(i for i, f in enumerate(w.sink.frames) if f.tx and f.msg.arbitration_id == SYNC)
    after = [f for f in w.sink.frames[last_sync + 1 :] if f.tx]
    names = [get_codec().by_id[f.msg.arbitration_id].name for f in after]
    assert names == ["TORQUE_COMMAND_1", "TORQUE_COMMAND_1", "CONTROLWORD_1"]
    assert w.torques()[-1] == (6, 0.0)
    assert get_codec()["CONTROLWORD_1"].decode(after[-1].msg.data)[0] == Controlword.shutdown
    drive = w.rig.node.drives[1]
    assert drive.state is PowerState.READY_TO_SWITCH_ON and drive.torque_nm == 0.0
    assert w.metrics()["faults"][0]["reason"] == "overrun" and w.metrics()["completed"] is False
    assert res.deadline_misses == 1


# -- late feedback ------------------------------------------------------------------------------------
def test_feedback_within_the_tolerance_is_used_late_and_counted():
    """Tick 7's feedback arrives 13 ms after its SYNC: after tick 8's deadline but within the 5 ms
    tolerance. The command is computed from it and sent late (late_commands_sent), tick 8 starts
    3 ms late (late_starts) and nothing is missed."""
    w = World(20, "skip", latency={7: 0.013})
    res = w.run()
    assert w.sync_counters() == counters(range(20))
    times = w.sync_times()
    assert times[8] - (t0(w) + 8 * PERIOD) == pytest.approx(0.003, abs=50e-6)
    loop = res.loop
    assert (loop["skipped_ticks"], loop["late_starts"], loop["missed_feedback"], loop["late_commands_sent"]) == (
        0,
        1,
        0,
        1,
    )
    assert res.deadline_misses == 0 and res.held_ticks == 0 and res.ticks == 20
    assert loop["lateness_us"]["max"] == pytest.approx(3000, abs=50)
    assert loop["roundtrip_us"]["max"] == pytest.approx(13000, abs=150)
    assert w.rig.node.late_commands == 0  # sent late, but before the next SYNC: the drive took it


def test_feedback_after_the_tolerance_holds_the_last_command():
    """Tick 10's feedback would arrive 17 ms after its SYNC, past tick 11's latest start: the loop
    holds tick 9's command (sent with tick 10's counter), counts a deadline miss, and, because the
    wait ran to tick 11's latest start, tick 11 is skipped too. Tick 12 gets fresh feedback; the
    stale answer to SYNC 11 that arrives with it is rejected."""
    w = World(20, "skip", latency={10: 0.017})
    res = w.run()
    ran = [*range(11), *range(12, 20)]
    assert w.sync_counters() == counters(ran)
    sent = dict(w.torques())
    assert sent[11] == sent[10]  # tick 10 (counter 11) held tick 9's torque
    assert res.held_ticks == 1 and res.missing_feedback == 1 and res.faults == []
    loop = res.loop
    assert (loop["missed_feedback"], loop["skipped_ticks"]) == (1, 1)
    assert res.deadline_misses == 2
    assert res.frames_rejected["stale"] == 1
    m = w.metrics()
    assert (m["held_ticks"], m["missing_feedback"], m["deadline_misses"]) == (1, 1, 2)


def test_more_held_ticks_than_allowed_fault_the_run():
    """From tick 10 on no feedback is ever in time: ticks 10, 12 and 14 are held (each followed by a
    skipped tick); the third consecutive one exceeds hold_ticks = 2 and faults the run, which stops
    with zero torque and the drive disabled."""
    w = World(40, "skip", latency={k: 0.017 for k in range(10, 40)})
    res = w.run()
    assert w.sync_counters() == counters([*range(11), 12, 14])
    (fault,) = res.faults
    assert fault.reason.value == "feedback_lost" and fault.tick == 14 and fault.detection_ticks == 3
    assert res.held_ticks == 2 and res.missing_feedback == 3
    torques = w.torques()
    assert torques[-1][1] == 0.0 and torques[-2][1] == torques[-3][1]  # held, held, then zero
    assert w.rig.node.drives[1].torque_nm == 0.0
    assert w.metrics()["faults"][0]["detection_ticks"] == 3


@pytest.mark.parametrize("hold", [0, 1])
def test_hold_ticks_sets_how_many_misses_are_tolerated(hold):
    w = World(40, "skip", latency={k: 0.017 for k in range(10, 40)}, hold_ticks=hold)
    res = w.run()
    (fault,) = res.faults
    assert fault.reason.value == "feedback_lost" and fault.detection_ticks == hold + 1
    assert res.held_ticks == hold and fault.tick == 10 + 2 * hold


def test_a_skipped_heartbeat_tick_passes_the_heartbeat_to_the_next_tick():
    """The controller's heartbeat rides on the commands of every 100th tick. Tick 99 computes for
    23.5 ms, so ticks 100 and 101 are skipped: the heartbeat due at tick 100 goes with tick 102's
    command instead of waiting for tick 200 (a drive's consumer allows 3 heartbeat periods, and a
    loop that skips many ticks must not starve it), and the next one is on schedule at tick 200."""
    w = World(210, "skip", compute={99: 0.0235})
    res = w.run()
    assert res.faults == [] and res.loop["skipped_ticks"] == 2
    cmd, beat = get_codec()["TORQUE_COMMAND_1"], get_codec()["HEARTBEAT_CONTROLLER"]
    frames = [f for f in w.sink.frames if f.tx]
    carried = [  # the SYNC counter of the command each heartbeat went out with
        int(cmd.decode(prev.msg.data)[1])
        for prev, f in itertools.pairwise(frames)
        if f.msg.arbitration_id == beat.frame_id and prev.msg.arbitration_id == cmd.frame_id
    ]
    assert carried == counters([0, 102, 200])
