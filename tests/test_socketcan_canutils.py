"""can-utils as real clients on vcan0: ``candump -L`` records a run and its log replays identical;
frames injected with ``cansend`` while a run goes are counted and rejected (marked ``socketcan``)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import can
import pytest
from helpers import sigint_default
from vcan_support import canrig, slow_config

from canrig.tools.replay import read_trace
from canrig.tools.replay.order import bus_order
from canrig.tools.trace.recorder import digest_frames

pytestmark = pytest.mark.socketcan

PROBE = "7EE#CA"  # not in the DBC: written before each recording to know candump is listening


class Candump:
    """``candump -L CHANNEL > FILE``, known to be listening once started; stopped by SIGINT."""

    def __init__(self, tools: dict[str, str], channel: str, path) -> None:
        self.path = path
        self.proc = subprocess.Popen(
            [tools["candump"], "-L", channel], stdout=open(path, "wb"), preexec_fn=sigint_default
        )
        deadline = time.monotonic() + 300
        while PROBE not in path.read_text():
            assert self.proc.poll() is None, "candump stopped"
            assert time.monotonic() < deadline, "candump never received the probe frame"
            subprocess.run([tools["cansend"], channel, PROBE], check=True)
            time.sleep(0.5)

    def stop(self) -> list[str]:
        """Stop candump; its lines, without the probe frames."""
        self.proc.send_signal(signal.SIGINT)
        self.proc.wait(60)
        return [line for line in self.path.read_text().splitlines() if line.strip() and PROBE not in line]


def test_candump_records_every_frame_and_its_log_replays_identical(tmp_path, vcan, can_utils):
    cfg = slow_config(tmp_path)
    dump = Candump(can_utils, vcan, tmp_path / "raw.log")
    try:
        code, _o, err = canrig(
            "run", "--config", cfg, "--duration", "0.3", "--rig", "process", "--bus", "external",
            "-i", "socketcan", "-c", vcan, "--out", tmp_path / "run", "--quiet",
        )  # fmt: skip
    finally:
        lines = dump.stop()
    assert code == 0, err
    log = tmp_path / "candump.log"
    log.write_text("\n".join(lines) + "\n")
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert len(lines) == m["trace"]["frames"], "candump did not record every frame of the run"
    # in timestamp order (the bus order) the log is the controller's trace, frame for frame
    frames, _note = bus_order(read_trace(log))
    assert digest_frames(f.msg for f in frames) == m["trace_digest"]
    code, text, err = canrig("replay", log, "--config", tmp_path / "run" / "config.toml")
    assert code == 0 and "IDENTICAL" in text, text + err


#: (cansend frame, what it breaks, where the controller counts it)
INJECTED = [
    ("181#0000000000000000", "bad CRC on ENCODERS_1", ("rejected", "crc")),
    ("181#00000000", "wrong DLC for ENCODERS_1 (4 of 8 bytes)", ("rejected", "dlc")),
    ("00000181#0000000000000000", "extended (29-bit) id", ("rejected", "extended_id")),
    ("555#0102", "id not in the DBC", ("ignored", None)),
]


def _torque_commands(probe: can.BusABC, run: subprocess.Popen, n: int, timeout_s: float = 600.0) -> bool:
    """Wait until *probe* has received *n* ``TORQUE_COMMAND_1`` frames: True; False as soon as the
    run has ended (a fault) instead."""
    deadline = time.monotonic() + timeout_s
    seen = 0
    while seen < n:
        if run.poll() is not None:
            return False
        assert time.monotonic() < deadline, f"{seen} of {n} torque commands within {timeout_s:g} s"
        msg = probe.recv(0.5)
        if msg is not None and not msg.is_extended_id and msg.arbitration_id == 0x201:
            seen += 1
    return True


def test_cansend_injected_frames_are_counted_and_rejected(tmp_path, vcan, can_utils):
    """A real-time run at 100 Hz (a functional check: real time under emulation measures nothing)
    takes in the injected frames and is then ended with Ctrl-C, once 20 more torque commands have
    gone out after the last of them (the loop takes in what arrived every tick, held or not), so the run is
    exposed to stalls of the emulated machine only while ``cansend`` runs, not for a fixed 20 s.
    A stall can still end it in a ``feedback_lost`` safe stop before it has taken in every
    injected frame (seen in the VM, 0.5 s): then the run is made again, up to five times."""
    cfg = slow_config(tmp_path, realtime=True)
    for attempt in range(5):
        out = tmp_path / f"run{attempt}"
        with can.Bus(interface="socketcan", channel=vcan) as probe:
            run = subprocess.Popen(
                [
                    sys.executable, "-m", "canrig.tools.cli.main", "run",
                    "--config", str(cfg), "--duration", "600",
                    "--rig", "process", "--bus", "external", "-i", "socketcan", "-c", vcan,
                    "--out", str(out), "--quiet",
                ],
                stdout=subprocess.DEVNULL, stderr=open(tmp_path / f"run{attempt}.log", "wb"),
                preexec_fn=sigint_default,
            )  # fmt: skip
            try:
                if _torque_commands(probe, run, 1):  # the first torque command: the loop is running
                    for frame, _what, _where in INJECTED:
                        subprocess.run([can_utils["cansend"], vcan, frame], check=True)
                    if _torque_commands(probe, run, 20) and run.poll() is None:
                        run.send_signal(signal.SIGINT)
                code = run.wait(600)
            finally:
                if run.poll() is None:
                    run.kill()
                    run.wait(60)
        m = json.loads((out / "metrics.json").read_text())
        if [f["reason"] for f in m["faults"]] == ["feedback_lost"]:
            # the emulated machine stalled (exit 1; or 130 when the Ctrl-C landed in the safe stop's
            # shut-down): run again
            continue
        break
    assert code == 130, (tmp_path / f"run{attempt}.log").read_text()
    # 21 commands or more went out; a stall of the emulated rig makes some of them held ones
    # (ticks counts those the loop computed from fresh feedback; one VM run had 1 and 20 held)
    sent = m["ticks"] + m["held_ticks"]
    assert m["interrupted"] and not m["faults"] and m["ticks"] >= 1 and sent >= 21, (attempt, m["faults"], sent)
    rejected = m["frames"]["rejected"]
    for _frame, what, (counter, reason) in INJECTED:
        if counter == "rejected":
            assert rejected.get(reason, 0) >= 1, f"{what}: not counted in frames.rejected.{reason}: {rejected}"
    assert m["frames"]["ignored"] >= 1, "the frame with an id not in the DBC was not counted as ignored"
    # the rig heard them too: ENCODERS_1 is not its to consume (ignored), the unknown id likewise
    assert m["rig"]["frames_ignored"] >= 1
