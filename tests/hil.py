"""A hardware-in-the-loop bench for tests: a python-can-remote server, a listener on it, and the
processes a hardware user starts (a standalone ``canrig rig``, a controller), all stopped by PID.

Every wait is on an event seen on the bus (the rig's boot-up heartbeat, N SYNCs answered by
encoder frames, an EMCY) or on a line from a pipe, with a generous timeout that only matters when
something is broken; nothing sleeps for a fixed time.
"""

from __future__ import annotations

import gc
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import can

from canrig.dbc.codec import get_codec

PY = sys.executable
CODEC = get_codec()
SYNC_ID = CODEC["SYNC"].frame_id
#: Longest a test waits for an event that a healthy system produces in well under a second.
EVENT_TIMEOUT_S = 60.0


def _sigint_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Listener:
    """Every frame on the bus, in order, recorded by a thread; :meth:`wait` blocks on a condition."""

    def __init__(self, url: str) -> None:
        self.bus = can.Bus(interface="remote", channel=url)
        self.frames: list[can.Message] = []
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="listener", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.bus.recv(0.1)
            except Exception:  # noqa: BLE001 - the server was killed: nothing more to hear
                return
            if msg is not None:
                with self._cond:
                    self.frames.append(msg)
                    self._cond.notify_all()

    def wait(self, pred: Callable[[list[can.Message]], object], what: str, timeout_s: float = EVENT_TIMEOUT_S):
        """Block until ``pred(frames)`` is truthy (re-checked on every frame); return its value."""
        end = time.monotonic() + timeout_s
        with self._cond:
            while True:
                got = pred(self.frames)
                if got:
                    return got
                left = end - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"not seen on the bus within {timeout_s:g} s: {what}")
                self._cond.wait(min(left, 0.5))

    def count(self, name: str) -> int:
        fid = CODEC[name].frame_id
        with self._cond:
            return sum(1 for m in self.frames if m.arbitration_id == fid)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        try:
            self.bus.shutdown()
        except OSError:  # the server is gone; mark it closed so no finaliser tries again later
            self.bus._is_shutdown = True


def boot_up(node: int = 1) -> Callable[[list[can.Message]], bool]:
    """Predicate: the node's boot-up heartbeat (NMT state 0) was seen."""
    fid = CODEC[f"HEARTBEAT_{node}"].frame_id
    return lambda frames: any(m.arbitration_id == fid and bytes(m.data) == b"\x00" for m in frames)


def answered_syncs(n: int, node: int = 1) -> Callable[[list[can.Message]], int]:
    """Predicate: at least *n* SYNCs were each answered by the node's encoder frame with the SYNC's
    counter, and torque commands flowed: the run is healthy. Returns the number answered."""
    enc = CODEC[f"ENCODERS_{node}"]
    cmd = CODEC[f"TORQUE_COMMAND_{node}"].frame_id

    def pred(frames: list[can.Message]) -> int:
        counter, answered, commands = None, 0, 0
        for m in frames:
            if m.arbitration_id == SYNC_ID:
                counter = m.data[0]
            elif m.arbitration_id == enc.frame_id and counter is not None and m.data[6] == counter:
                answered += 1
            elif m.arbitration_id == cmd:
                commands += 1
        return answered if answered >= n and commands >= n - 1 else 0

    return pred


def emcy(node: int = 1) -> Callable[[list[can.Message]], can.Message | None]:
    """Predicate: the node's first EMCY frame with a non-zero error code."""
    fid = CODEC[f"EMCY_{node}"].frame_id
    return lambda frames: next(
        (m for m in frames if m.arbitration_id == fid and CODEC[f"EMCY_{node}"].decode(m.data)[0]), None
    )


class Bench:
    """Bus server + listener + the processes a test starts; everything stopped by PID in :meth:`close`."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: list[subprocess.Popen] = []
        self.server = self.start("busserver", [PY, "-m", "canrig.tools.bus.server"], stdout=subprocess.PIPE)
        line = self.server.stdout.readline().decode().strip()  # a line on a pipe: the server listens
        if not line.startswith("ws://"):
            raise RuntimeError(f"the bus server did not start: {line!r}; see {tmp / 'busserver.log'}")
        self.url = line
        self.listener = Listener(self.url)

    def start(self, name: str, argv: list[str], **kw) -> subprocess.Popen:
        log = open(self.tmp / f"{name}.log", "ab")
        kw.setdefault("stdout", log)
        p = subprocess.Popen(argv, stderr=log, preexec_fn=_sigint_default, **kw)
        self.procs.append(p)
        return p

    def bus_args(self) -> list[str]:
        return ["-i", "remote", "-c", self.url]

    def rig(self, *flags: str, name: str = "rig") -> subprocess.Popen:
        """``canrig rig`` with *flags* (none: the default rig a hardware user starts) on this bus,
        returned once its boot-up heartbeat was seen."""
        before = self.listener.count("HEARTBEAT_1")
        p = self.start(name, [PY, "-m", "canrig.tools.cli.main", "rig", *flags, *self.bus_args()])
        fid = CODEC["HEARTBEAT_1"].frame_id
        self.listener.wait(
            lambda frames: (
                sum(1 for m in frames if m.arbitration_id == fid and bytes(m.data) == b"\x00") > before
                or p.poll() is not None
            ),
            "the rig's boot-up heartbeat",
        )
        if p.poll() is not None:
            raise RuntimeError(f"the rig exited with {p.returncode}; see {self.tmp / (name + '.log')}")
        return p

    def text(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(errors="replace")

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        self.listener.close()
        gc.collect()  # finalise the remote connections now, not in the middle of a later import
