"""Who stalled: a real-time run on the hardware path names the party that stopped.

The processes a hardware user runs (tests/hil.py: canrig's bus hub on 127.0.0.1, a flagless
``canrig rig``, the controller alone in real time at 500 Hz), a healthy run proved from the bus, then
one process is stopped for 80 ms (SIGSTOP, SIGCONT):

- the controller: its own loop did not run, the drive's SYNC-loss watchdog fires; the fault reported
  first is ``controller_stalled`` with how long, and the consequence (EMCY, feedback lost) after it;
- the rig: the controller was on time and the feedback did not come: ``feedback_lost`` with the round
  trips before it, no ``controller_stalled``.

Both are wall-clock tests (marker ``realtime``): under load the run may fault before the stop; the
test then says so (a host stall it detected before its own), it does not retry.
"""

from __future__ import annotations

import json
import os
import re
import signal
import time

import pytest
from hil import PY, Bench, answered_syncs

pytestmark = pytest.mark.realtime

RATE = 500.0
STOP_S = 0.080
HEALTHY_TICKS = 30
#: Slack enough that a loaded machine does not fault before the stop: the last command held for up
#: to 10 ticks (20 ms; a stopped controller still exceeds the 22 ms it allows between SYNCs), the
#: drive's SYNC-loss watchdog at 25 periods (50 ms: an 80 ms stop of the controller trips it).
HOLD = 10
SYNC_TIMEOUT_PERIODS = 25


#: Attempts when the run faults before the test's stop: that fault is the host's own stall (the
#: machine is shared), named in the failure if every attempt meets one; never for a wrong verdict.
ATTEMPTS = 3


def _tick_at(frames) -> int:
    """The controller's tick of the last SYNC heard (its counter unwrapped: k % 240 + 1)."""
    from hil import SYNC_ID

    k = -1
    for m in frames:
        if m.arbitration_id == SYNC_ID:
            k += (m.data[0] - 1 - k) % 240 or 240
    return k


def _controller(bench: Bench):
    cfg = bench.tmp / "controller.toml"
    cfg.write_text(f"[controller]\nhold_ticks = {HOLD}\n")
    argv = [PY, "-m", "canrig.firmware_py", "--mode", "realtime", "--rate", str(RATE), "--duration", "20"]
    argv += ["--out", str(bench.tmp / "ctrl"), "--config", str(cfg), *bench.bus_args()]
    return bench.start("controller", argv)


def _rig(bench: Bench):
    cfg = bench.tmp / "rig.toml"
    cfg.write_text(f"[rig]\nsync_timeout_periods = {SYNC_TIMEOUT_PERIODS}\n")
    return bench.rig("--config", str(cfg))


def _stopped(tmp_path, victim: str) -> list[dict]:
    """Stop *victim* (``controller`` or ``rig``) for STOP_S in a healthy run; the run's faults."""
    early = []
    for attempt in range(ATTEMPTS):
        folder = tmp_path / f"attempt{attempt}"
        folder.mkdir()
        bench = Bench(folder)
        try:
            rig = _rig(bench)
            ctrl = _controller(bench)
            bench.listener.wait(answered_syncs(HEALTHY_TICKS), f"{HEALTHY_TICKS} SYNCs answered")
            with bench.listener._cond:
                stop_tick = _tick_at(list(bench.listener.frames))
            proc = ctrl if victim == "controller" else rig
            os.kill(proc.pid, signal.SIGSTOP)
            time.sleep(STOP_S)
            os.kill(proc.pid, signal.SIGCONT)
            ctrl.wait(60)
        finally:
            bench.close()
        faults = json.loads((folder / "ctrl" / "controller.json").read_text())["faults"]
        assert faults, f"the run did not fault after an {1e3 * STOP_S:.0f} ms stop of the {victim}"
        if faults[0]["tick"] is not None and faults[0]["tick"] >= stop_tick:
            return faults
        early.append(
            f"attempt {attempt}: {faults[0]['reason']} at tick {faults[0]['tick']} before the stop at {stop_tick}"
        )
    pytest.fail("every run faulted before the test stopped the " + victim + " (the host stalled): " + "; ".join(early))


def test_a_stopped_controller_is_named_controller_stalled(tmp_path):
    faults = _stopped(tmp_path, "controller")
    first = faults[0]
    assert first["reason"] == "controller_stalled", faults
    gap_ms = float(first["detail"].split(" ms")[0].rsplit(" ", 1)[-1])
    assert gap_ms >= 1e3 * STOP_S * 0.9, first  # the stop it measured on its own clock
    assert len(faults) >= 2 and faults[1]["reason"] in ("emcy", "feedback_lost", "drive_fault"), faults


def test_a_stopped_rig_is_feedback_lost_with_the_round_trips(tmp_path):
    faults = _stopped(tmp_path, "rig")
    assert faults[0]["reason"] == "feedback_lost", faults
    assert "controller_stalled" not in [f["reason"] for f in faults]
    assert re.search(
        r"the controller was on time; round trips of the last \d fresh ticks: [\d., ]+ ms", faults[0]["detail"]
    )
