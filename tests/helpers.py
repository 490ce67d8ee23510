"""Small helpers for tests that start processes."""

from __future__ import annotations

import signal


def __getattr__(name: str):
    """``NO_PLOT``: the options of a test's run whose ``plot.png`` nobody looks at (``canrig run
    --no-plot``): the plot is matplotlib's ~0.2 s of CPU a run, and the tests that check it
    (tests/test_closed_loop.py, tests/test_laws_closed_loop.py, tests/test_recording.py,
    tests/test_no_plot.py) still draw it. Made on first use, so that importing this module stays
    light (the VM's tests import it under emulation, where every import is ~50 times slower)."""
    if name == "NO_PLOT":
        from canrig.tools.run.session import RunOptions

        return RunOptions(plot=False)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def sigint_default() -> None:
    """``preexec_fn`` for a child that must see Ctrl-C: a shell that started the test run in the
    background ignores SIGINT, the child would inherit that and never raise KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def at_a_rate_the_machine_keeps(run, rates=(200.0, 100.0, 50.0)):
    """``run(rate)`` at each rate in turn until a run missed no deadline; returns ``(rate, result)``.

    For properties that hold only when real time kept up (a real-time trace equals the lockstep one):
    on a busy machine the rate is lowered instead of skipping the test, and if even the lowest rate
    missed (five times), the test fails, naming every attempt. *run* returns ``(result, missed)``
    (a repeated rate may reuse its output folder: a run overwrites it). Not below 50 Hz:
    the SEA's laws are tuned for 1 kHz and go unstable (implausible feedback) at 20 Hz.
    """
    attempts = []
    # the lowest rate five times: a host stall (the hypervisor's, 10-20 ms; 200 ms seen in a loaded
    # CI run) lands anywhere in a run, so more tries at the rate that leaves most slack beat failing
    # on one unlucky stall
    for rate in (*rates, *[rates[-1]] * 4):
        result, missed = run(rate)
        if not missed:
            return rate, result
        attempts.append(f"{rate:g} Hz: {missed}")
    raise AssertionError("every attempt missed deadlines: " + "; ".join(attempts))


def a_run_that_lasted(run, rates, check_faulted=None):
    """``run(rate)`` at each rate in turn until a run ended without a fault; returns that outcome.

    For fixtures whose tests need a whole real-time run (a gain change must reach a torque command,
    a count over the run must hold): a shared host that stops its CPUs for 10-20 ms at a time (the
    hypervisor; ``python -m canrig.tools.measure.stallprobe``) can make the drive's SYNC watchdog or the
    controller's feedback watchdog end a run within its first ticks. Such a run is no test of what
    the fixture is for, so the next, lower rate is tried; *check_faulted(outcome)* is asserted on
    each faulted attempt (its trace must replay identical all the same). Fails, naming every
    attempt, when even the lowest rate faulted.
    """
    attempts = []
    for rate in rates:
        outcome = run(rate)
        faults = outcome.metrics["faults"]
        if not faults:
            return outcome
        if check_faulted is not None:
            check_faulted(outcome)
        attempts.append(f"{rate:g} Hz: {faults[0]['reason']} at tick {faults[0]['tick']}")
    raise AssertionError("every rate faulted: " + "; ".join(attempts))


def slack_config(tmp_path, rate: float):
    """A configuration file for a real-time run at *rate* on a stalling host: at 250 Hz and below
    the controller holds its last command for up to 10 ticks instead of 2 (``[controller]
    hold_ticks``), so a 20-40 ms stall is ridden through rather than faulting the run; ``None``
    above (the defaults). For tests of what a run records and replays, not of the watchdog."""
    if rate > 250.0:
        return None
    path = tmp_path / f"slack-{rate:g}.toml"
    path.write_text("[controller]\nhold_ticks = 10\n", encoding="utf-8")
    return path


class LineReader:
    """Reads a text pipe in a thread: :meth:`wait` blocks until a line matches (an event, with a
    timeout that only matters when something is broken), :meth:`text` is everything, once closed."""

    def __init__(self, stream) -> None:
        import threading

        self.lines: list[str] = []
        self._cond = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._pump, args=(stream,), daemon=True)
        self._thread.start()

    def _pump(self, stream) -> None:
        for line in stream:
            with self._cond:
                self.lines.append(line)
                self._cond.notify_all()
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def wait(self, pattern: str, timeout_s: float = 120.0) -> str:
        import re
        import time

        regex, end = re.compile(pattern), time.monotonic() + timeout_s
        with self._cond:
            while True:
                for line in self.lines:
                    if regex.search(line):
                        return line
                left = end - time.monotonic()
                if self._closed or left <= 0:
                    raise AssertionError(f"no line matching {pattern!r} (closed: {self._closed}): {self.lines!r}")
                self._cond.wait(min(left, 1.0))

    def text(self, timeout_s: float = 120.0) -> str:
        self._thread.join(timeout_s)
        return "".join(self.lines)


def assert_drives_shut_down_last(frames, node_ids=(1,)) -> None:
    """The trace of an interrupted run ends with the drives' shut-down: after the last shut-down
    controlword (0x300 + node) the controller sent nothing, and each drive's last statusword
    (0x280 + node, the trace's last frame for the last node) says it left *operation enabled*.

    Between the controlword and that statusword the drive's frames of the tick the interrupt cut
    may still arrive (its status and encoders answering the SYNC already out): the safe stop goes
    out at once, without waiting for them.
    """
    from canrig.dbc.canopen import Controlword, PowerState, power_state
    from canrig.dbc.codec import get_codec

    codec = get_codec()
    ids = [f.arbitration_id for f in frames]
    controller_ids = {mc.frame_id for mc in codec.by_name.values() if "CONTROLLER" in mc.message.senders}
    for node in node_ids:
        cw_id, status_id = 0x300 + node, 0x280 + node
        assert cw_id in ids, f"no controlword of node {node} in the trace"
        last_cw = len(ids) - 1 - ids[::-1].index(cw_id)
        cw = codec.by_id[cw_id].decode(frames[last_cw].data)
        assert int(cw[0]) == Controlword.shutdown, f"last controlword of node {node} is 0x{int(cw[0]):04X}"
        after = ids[last_cw + 1 :]
        assert not controller_ids & set(after), [hex(i) for i in after]
        assert status_id in after, f"node {node}: no statusword after the shut-down: {[hex(i) for i in after]}"
        last_status = len(ids) - 1 - ids[::-1].index(status_id)
        sw = int(codec.by_id[status_id].decode(frames[last_status].data)[0])
        assert power_state(sw) is not PowerState.OPERATION_ENABLED, f"node {node}: statusword 0x{sw:04X}"
    assert ids[-1] == 0x280 + node_ids[-1], [hex(i) for i in ids[-4:]]


def canrig_node(*args, **kwargs):
    """A :class:`~canrig.rig_sim.node.RigNode` mapped as canrig's bring-up maps it (profile ``canrig``,
    the torque RPDO's 3-period deadline), for tests that drive a node frame by frame without a
    master: the drive itself powers on with the stock CiA 402 mapping."""
    from canrig.rig_sim.node import RigNode
    from canrig.rig_sim.objects import store_profile

    node = RigNode(*args, **kwargs)
    store_profile(node)
    return node


def pdo_answer(pdo, send, timeout_s: float = 5.0):
    """Call *send* (a SYNC, an NMT start) and wait for *pdo*'s answer to it: the time stamp of its
    reception, else ``None`` after *timeout_s*.

    canopen's ``PdoMap.wait_for_reception`` waits for the next PDO *after* it is called: when the
    drive answered before the waiting thread got there (a test process preempted on a busy host),
    the answer was missed and the wait ran out, with no SYNC left to answer. Here the PDO's receive
    condition is held from before *send*, so the answer cannot slip in unseen.
    """
    with pdo.receive_condition:
        pdo.is_received = False
        send()
        pdo.receive_condition.wait_for(lambda: pdo.is_received, timeout_s)
        return pdo.timestamp if pdo.is_received else None
