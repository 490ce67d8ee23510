"""Real-time scheduling logic with an injected fake clock: deadlines, waiting, overrun policies."""

from __future__ import annotations

import pytest

from canrig.firmware_py.scheduler import Overrun, RealtimeParams, Scheduler
from canrig.firmware_py.stats import percentile, summary_us
from canrig.runtime.configfile import ParamError


class FakeClock:
    """A clock that advances by *tick_s* on every read and jumps on sleep."""

    def __init__(self, t: float = 100.0, tick_s: float = 1e-6) -> None:
        self.t = t
        self.tick_s = tick_s
        self.slept: list[float] = []
        self.reads = 0

    def __call__(self) -> float:
        self.t += self.tick_s
        self.reads += 1
        return self.t

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.t += s


def test_deadlines_are_absolute():
    clk = FakeClock()
    s = Scheduler(0.001, clock=clk, sleep=clk.sleep)
    s.start(5.0)
    assert [s.deadline(k) for k in (0, 1, 1000)] == [5.0, 5.001, 6.0]


def test_wait_sleeps_until_the_spin_margin_then_spins():
    clk = FakeClock(t=0.0, tick_s=1e-6)
    s = Scheduler(0.001, spin_s=200e-6, clock=clk, sleep=clk.sleep)
    late = s.wait(0.010)
    assert len(clk.slept) == 1
    assert clk.slept[0] == pytest.approx(0.010 - 200e-6, abs=5e-6)
    assert 0.0 <= late < 5e-6
    assert clk.reads > 150  # it spun through the last 200 us one microsecond per read


def test_wait_without_spin_only_sleeps():
    clk = FakeClock(t=0.0, tick_s=1e-6)
    s = Scheduler(0.001, spin_s=0.0, clock=clk, sleep=clk.sleep)
    s.wait(0.005)
    assert clk.reads < 10


def test_wait_past_deadline_returns_lateness_without_sleeping():
    clk = FakeClock(t=1.0)
    s = Scheduler(0.001, clock=clk, sleep=clk.sleep)
    assert s.wait(0.5) == pytest.approx(0.5, abs=1e-5)
    assert clk.slept == []


def test_idle_gets_the_time_before_the_spin():
    clk = FakeClock(t=0.0)
    budgets = []
    s = Scheduler(0.001, spin_s=100e-6, clock=clk, sleep=clk.sleep)
    s.wait(0.001, idle=budgets.append)
    assert budgets and budgets[0] == pytest.approx(0.0009, abs=5e-6)


def test_on_time_advances_one_tick():
    s = Scheduler(0.001, clock=FakeClock(), sleep=lambda _: None)
    s.start(0.0)
    assert s.next_tick(3, now=0.0035) == 4 and s.misses == 0


def test_late_within_tolerance_runs_at_once():
    s = Scheduler(0.001, tolerance=0.5, clock=FakeClock(), sleep=lambda _: None)
    s.start(0.0)
    assert s.next_tick(3, now=0.0043) == 4
    assert s.misses == 0 and s.late_starts == 1
    assert s.latest_start(4) == pytest.approx(0.0045)


def test_skip_policy_resumes_at_the_next_future_deadline_never_bursts():
    s = Scheduler(0.001, policy="skip", clock=FakeClock(), sleep=lambda _: None)
    s.start(0.0)
    # tick 3 finished at 6.5 ms: deadlines 4, 5 and 6 ms are gone -> next is tick 7 at 7 ms
    assert s.next_tick(3, now=0.0065) == 7
    assert s.misses == 3
    assert s.deadline(7) == pytest.approx(0.007)
    # past the tolerance of tick 4 but before its successor's deadline: tick 4 is skipped
    s.start(0.0)
    assert s.next_tick(3, now=0.0046) == 5 and s.misses == 1


def test_delay_policy_shifts_the_time_base():
    s = Scheduler(0.001, policy="delay", clock=FakeClock(), sleep=lambda _: None)
    s.start(0.0)
    assert s.next_tick(3, now=0.0047) == 4
    assert s.misses == 1
    assert s.deadline(4) == pytest.approx(0.0047)
    assert s.deadline(5) == pytest.approx(0.0057)


def test_fault_policy_raises():
    s = Scheduler(0.001, policy="fault", clock=FakeClock(), sleep=lambda _: None)
    s.start(0.0)
    with pytest.raises(Overrun, match="tick 3 finished 700 us after the deadline of tick 4"):
        s.next_tick(3, now=0.0047)


def test_bad_scheduler_arguments():
    with pytest.raises(ValueError, match="period_s"):
        Scheduler(0.0)
    with pytest.raises(ValueError, match="policy"):
        Scheduler(0.001, policy="burst")


@pytest.mark.parametrize(
    "key,value", [("overrun", "burst"), ("spin_us", -1.0), ("sched_fifo_priority", 100), ("late_tolerance", 1.0)]
)
def test_realtime_params_validated(key, value):
    with pytest.raises(ParamError, match=key):
        RealtimeParams(**{key: value})


def test_statistics():
    vals = [i * 1e-6 for i in range(1, 1001)]  # 1..1000 us
    s = summary_us(vals)
    assert s["p50"] == pytest.approx(500) and s["p99"] == pytest.approx(990)
    assert s["p999"] == pytest.approx(999) and s["max"] == pytest.approx(1000) and s["n"] == 1000
    assert summary_us([])["p50"] is None
    assert percentile([1.0], 0.999) == 1.0
    with pytest.raises(ValueError):
        percentile([], 0.5)
