"""Shared by the SocketCAN tests (``tests/test_socketcan_*.py``): watchdogs for a slow machine,
running canrig's CLI in this process, waiting for a node on a vcan bus.

Under `make test-socketcan` the tests run in a VM under software emulation, several times (on a
loaded host tens of times) slower than the host: a Python process takes seconds to start, and a
stall of a second is normal. `SLOW_MACHINE` widens the wall-clock watchdogs so that
lockstep runs do not fault on a stall; the frames (and so ``trace_digest``) do not depend on them.
"""

from __future__ import annotations

import contextlib
import copy
import io
import time
from pathlib import Path
from typing import Any

import can
import tomli_w

from canrig.tools.cli.main import main

#: Wall-clock watchdogs for a slow machine (seconds; they never change a frame of a lockstep run).
SLOW_MACHINE: dict[str, dict[str, Any]] = {
    "rig": {"lockstep_sync_timeout_s": 60.0},  # the most object 0x2F11 holds (60 000 ms)
    "controller": {"bootup_timeout_s": 300.0, "response_timeout_s": 60.0},
}
#: Real time at a low rate, with watchdogs counted in periods widened for stalls of an emulated
#: machine: the controller holds up to 50 ticks (0.5 s), the rig faults after 200 periods without
#: SYNC (2 s), the drive's heartbeat consumer waits 10 heartbeat periods (10 s). Holding longer
#: does not help: after a stall the loop skips ticks, the rig integrates them with the held torque,
#: and the next feedback is rejected as implausible (seen with 300 ticks in the VM).
REALTIME_RATE_HZ = 100.0
HOLD_TICKS = 50
SYNC_TIMEOUT_PERIODS = 200.0
HEARTBEAT_CONSUMER_PERIODS = 10


def slow_config(folder: Path, realtime: bool = False) -> Path:
    """A config file with :data:`SLOW_MACHINE` (and, with *realtime*, real time at
    :data:`REALTIME_RATE_HZ` with :data:`HOLD_TICKS` and :data:`SYNC_TIMEOUT_PERIODS`) in *folder*."""
    doc = copy.deepcopy(SLOW_MACHINE)
    if realtime:
        doc["run"] = {"mode": "realtime", "rate_hz": REALTIME_RATE_HZ}
        doc["controller"]["hold_ticks"] = HOLD_TICKS
        doc["controller"]["drive"] = {"heartbeat_consumer_periods": HEARTBEAT_CONSUMER_PERIODS}
        doc["rig"]["sync_timeout_periods"] = SYNC_TIMEOUT_PERIODS
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / ("realtime.toml" if realtime else "slow.toml")
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    return path


def canrig(*args: str) -> tuple[int, str, str]:
    """``canrig ARGS`` in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def wait_for_frame(bus: can.BusABC, arbitration_id: int, data: bytes | None = None, timeout_s: float = 600.0) -> None:
    """Block until *bus* receives a standard frame *arbitration_id* (with *data*, if given).

    :raises AssertionError: after *timeout_s* without it.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = bus.recv(1.0)
        if (
            msg is not None
            and not msg.is_extended_id
            and msg.arbitration_id == arbitration_id
            and (data is None or bytes(msg.data) == data)
        ):
            return
    raise AssertionError(f"no frame 0x{arbitration_id:03X} within {timeout_s:g} s")
