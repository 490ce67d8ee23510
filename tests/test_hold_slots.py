"""The loop's pure parts: the feedback slots, the hold policy, who stalled, the host's counters and
the tick windows of the deadline statistics."""

from __future__ import annotations

from pathlib import Path

from canrig.firmware_py.hold import HoldPolicy, StallWatch, stall_allowance_periods
from canrig.firmware_py.realtime import miss_window
from canrig.firmware_py.slots import FeedbackSlots
from canrig.runtime.faults import Fault, FaultReason
from canrig.runtime.hoststats import HostSample, host_delta
from canrig.tools.cli.run import host_stall_line

P = 0.002  # 500 Hz


def test_slots_keep_the_ticks_frame_and_reject_stale_and_duplicate():
    s = FeedbackSlots((1, 2), counted=True)
    assert s.offer(1, (0,), 1) == "stale"  # before tick 0
    s.begin(0, 1)
    assert s.offer(1, (5,), 2) == "stale"  # another tick's counter
    assert s.offer(1, (5,), 1) is None and not s.complete()
    assert s.offer(1, (6,), 1) == "duplicate"
    assert s.offer(2, (7,), 1) is None and s.complete()
    assert s.feedback == {1: (5,), 2: (7,)}
    s.consumed = True
    s.begin(1, 2)
    assert s.feedback == {} and not s.consumed


def test_slots_without_counter_owe_the_missed_frame():
    s = FeedbackSlots((1,), counted=False)
    s.begin(0, 1)
    s.missed()  # tick 0 completed without node 1's frame: the next one to arrive is that late frame
    s.begin(1, 2)
    assert s.offer(1, (1,), None) == "stale"
    assert s.offer(1, (2,), None) is None


def test_hold_policy_faults_one_tick_after_the_limit():
    h = HoldPolicy(2)
    assert [h.hold(), h.hold(), h.hold()] == [False, False, True]
    assert h.lost_detail("missing").startswith("no feedback for 3 consecutive ticks")
    h.fresh()
    assert h.held == 0 and not h.hold()
    assert "feedback rejected (implausible)" in h.lost_detail("implausible")


def test_allowance_is_hold_plus_one_and_at_least_three_periods():
    assert [stall_allowance_periods(h) for h in (0, 1, 2, 3, 10)] == [3, 3, 3, 4, 11]


def _watch(gaps_periods: list[float]) -> tuple[StallWatch, float]:
    w = StallWatch(P, 3 * P)
    t = 0.0
    for k, g in enumerate(gaps_periods):
        t += g * P
        w.on_sync(k, t)
    return w, t


def test_a_gap_over_the_allowance_names_the_controller():
    w, t = _watch([1, 1, 1, 40, 1])
    emcy = Fault(FaultReason.EMCY, tick=4, node=1, detail="error sync_timeout")
    stall = w.judge(t + 0.1 * P, emcy)
    assert stall is not None and stall.reason is FaultReason.CONTROLLER_STALLED and stall.tick == 4
    assert "the SYNC of tick 3 went out 80.0 ms after the one before" in stall.detail
    assert (w.largest_gap_tick, round(w.largest_gap_s, 6), w.stalls) == (3, 0.08, 1)


def test_silence_since_the_last_sync_counts_too():
    w, t = _watch([1, 1, 1])
    lost = Fault(FaultReason.FEEDBACK_LOST, tick=2)
    stall = w.judge(t + 0.05, lost)
    assert stall is not None and "after the SYNC of tick 2 it sent nothing for 50.0 ms" in stall.detail


def test_an_on_time_controller_is_not_blamed():
    w, t = _watch([1, 2, 1, 2, 1])  # held ticks followed by skips: 2 periods, within the allowance
    for r in (0.0003, 0.0004):
        w.on_fresh(r)
    lost = Fault(FaultReason.FEEDBACK_LOST, tick=4)
    assert w.judge(t + 1.5 * P, lost) is None
    assert w.roundtrips_text() == "the controller was on time; round trips of the last 2 fresh ticks: 0.30, 0.40 ms"
    # a fault the controller's stall cannot cause is never relabelled
    w2, t2 = _watch([1, 40])
    assert w2.judge(t2, Fault(FaultReason.INTERNAL_ERROR, tick=1)) is None


def test_host_counters_from_a_proc_tree(tmp_path: Path):
    (tmp_path / "self").mkdir()
    (tmp_path / "pressure").mkdir()

    def write(steal: int, run_ns: int, wait_ns: int, some_us: int) -> HostSample:
        (tmp_path / "stat").write_text(f"cpu  1 2 3 4 5 6 7 {steal} 0 0\ncpu0 0 0 0 0 0 0 0 0 0 0\n")
        (tmp_path / "self" / "schedstat").write_text(f"{run_ns} {wait_ns} 7\n")
        (tmp_path / "pressure" / "cpu").write_text(
            f"some avg10=1.00 avg60=0.50 avg300=0.10 total={some_us}\nfull avg10=0.00 avg60=0.00 avg300=0.00 total=0\n"
        )
        return HostSample.read(tmp_path)

    import os

    hz = os.sysconf("SC_CLK_TCK")
    a = write(100, 1_000_000, 2_000_000, 5_000)
    b = write(100 + hz // 10, 3_000_000, 12_000_000, 35_000)
    d = host_delta(a, b)
    assert d == {
        "steal_ms": round(1e3 * (hz // 10) / hz, 3),
        "runqueue_wait_ms": 10.0,
        "cpu_ms": 2.0,
        "cpu_pressure_ms": 30.0,
    }


def test_host_counters_missing_files_say_none(tmp_path: Path):
    d = host_delta(HostSample.read(tmp_path), HostSample.read(tmp_path))
    assert d == {"steal_ms": None, "runqueue_wait_ms": None, "cpu_ms": None, "cpu_pressure_ms": None}


def test_miss_windows_are_finer_at_the_start():
    assert [miss_window(k) for k in (0, 9, 10, 39, 40, 99, 999, 5000, 123456)] == [
        "0-9",
        "0-9",
        "10-39",
        "10-39",
        "40-99",
        "40-99",
        "400-999",
        "4000-9999",
        "100000-",
    ]


def test_canrig_run_prints_one_line_when_the_host_stalled():
    loop = {"sync_gaps_over_allowance": 0, "largest_sync_gap_us": 2100.0, "sync_gap_allowance_us": 6000.0}
    assert host_stall_line(loop) is None and host_stall_line(None) is None
    loop.update(sync_gaps_over_allowance=2, largest_sync_gap_us=81234.0, largest_sync_gap_tick=417)
    loop["host"] = {"steal_ms": 12.5, "runqueue_wait_ms": 90.0, "cpu_ms": 1.0, "cpu_pressure_ms": None}
    line = host_stall_line(loop)
    assert line == (
        "canrig: the host stalled the controller: SYNCs 81.2 ms apart at tick 417 (2 gaps over the 6.0 ms the "
        "watchdog allows); during the run: steal 12.5 ms, run-queue wait 90 ms: blame the machine, not the drive"
    )
