"""A hardware-in-the-loop bench on one machine, wired the way a hardware user wires one.

Nothing of it is started by the controller: a python-can-remote server
(``python -m canrig.tools.bus.server``, the bus), the rig as a standalone process (``canrig rig``
without bus flags or rate: its bus from python-can's own configuration, ``CAN_INTERFACE=remote
CAN_CHANNEL=URL`` in its environment, as a drive on a real bus is simply there, and configured
by the controller over SDO), optionally ``python -m can.logger`` as
third nodes recording the bus, and then the controller, ``canrig run --rig none -i remote -c URL``
(in this process): it resets the nodes (NMT reset-communication), waits for their boot-up
heartbeats and runs. Every process is stopped by its PID when the bench closes.

:func:`hil_run` is what the tests and the golden traces (``python tests/golden.py``) use.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from canrig.dbc.canopen import NmtState
from canrig.dbc.codec import get_codec
from canrig.tools.run.config import resolve
from canrig.tools.run.procs import ChildProcess, Children, python_module
from canrig.tools.run.session import RunOutcome, run

__all__ = ["HilOutcome", "StandaloneRig", "hil_run"]


@dataclass
class HilOutcome:
    """The controller's run, and the other nodes' traces of it."""

    outcome: RunOutcome
    logger_traces: list[Path]


def _wait_for_boot(url: str, node_ids: tuple[int, ...], timeout_s: float) -> None:
    """Block until every node's boot-up heartbeat has been seen on the bus at *url*."""
    codec = get_codec()
    want = {codec[f"HEARTBEAT_{n}"].frame_id for n in node_ids}
    bus = can.Bus(interface="remote", channel=url)
    try:
        deadline = time.monotonic() + timeout_s
        while want and time.monotonic() < deadline:
            msg = bus.recv(0.5)
            if msg is not None and msg.arbitration_id in want and bytes(msg.data) == bytes((NmtState.boot_up,)):
                want.discard(msg.arbitration_id)
    finally:
        bus.shutdown()
    if want:
        raise RuntimeError(f"the standalone rig sent no boot-up heartbeat within {timeout_s:g} s")


def _drain(bus: can.BusABC, frames: int, timeout_s: float) -> None:
    """Receive until *frames* frames came, or the bus was quiet for a second."""
    seen, quiet_since, deadline = 0, time.monotonic(), time.monotonic() + timeout_s
    while seen < frames and time.monotonic() < deadline and time.monotonic() - quiet_since < 1.0:
        if bus.recv(0.1) is not None:
            seen += 1
            quiet_since = time.monotonic()


def _cpu_ticks(pid: int) -> int | None:
    """User + system CPU time of process *pid* (clock ticks), ``None`` if it cannot be read."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[11]) + int(fields[12])


def _wait_idle(pids: list[int], timeout_s: float, quiet_s: float = 0.5) -> None:
    """Until no process of *pids* has used CPU for *quiet_s*: a logger with frames still queued
    for it is busy writing them; an idle one has taken in everything the server sent it."""
    last = {pid: _cpu_ticks(pid) for pid in pids}
    since, deadline = time.monotonic(), time.monotonic() + timeout_s
    while time.monotonic() < deadline and time.monotonic() - since < quiet_s:
        time.sleep(0.05)
        now = {pid: _cpu_ticks(pid) for pid in pids}
        if now != last:
            last, since = now, time.monotonic()


class StandaloneRig:
    """The bench's other nodes: a python-can-remote server (``python -m canrig.tools.bus.server``)
    and a standalone, flagless rig on it (``canrig rig`` with its bus from python-can's
    configuration in its environment, no rate), up once its drives' boot-up heartbeats were seen.
    Used as a context manager; every process it started (:meth:`start` too) is stopped by its PID
    when it closes. The HIL runs of the tests and the golden traces (:func:`hil_run`) and the
    HIL bench (``python -m canrig.tools.bench.hil``) both stand on it.

    :param out_dir: the processes' logs (``busserver.log``, ``rig.log``) and the rig's
        ``rig/rig-metrics.json`` go here.
    :param plant: the plant the rig simulates.
    :param sched_fifo: the server's and the rig's SCHED_FIFO priority (0: none).
    :param timeout_s: how long each of them may take to come up.
    :raises RuntimeError: a process did not come up (nothing is left running).
    """

    def __init__(self, out_dir: Path, *, plant: str = "sea", sched_fifo: int = 0, timeout_s: float = 60.0) -> None:
        out_dir.mkdir(parents=True, exist_ok=True)
        self.out_dir = out_dir
        self.children = Children()
        fifo = ["--sched-fifo", str(sched_fifo)] if sched_fifo else []
        try:
            server = self.children.start(
                "bus server",
                python_module("canrig.tools.bus.server", *fifo),
                out_dir / "busserver.log",
                capture_stdout=True,
            )
            #: the bus's URL (``interface="remote"``, ``channel=url``)
            self.url = server.readline(timeout_s=timeout_s)
            # no bus flags (python-can's configuration) and no rate: the controller configures the
            # drive's cycle period over SDO; the plant only when it is not the default one
            args = [*([] if plant == "sea" else ["--plant", plant]), "--out", str(out_dir / "rig"), *fifo]
            self.children.start(
                "rig",
                python_module("canrig.tools.cli.main", "rig", *args),
                out_dir / "rig.log",
                env={"CAN_INTERFACE": "remote", "CAN_CHANNEL": self.url},
            )
            _wait_for_boot(self.url, (1, 2) if plant == "arm2" else (1,), timeout_s)
        except BaseException:
            self.close()
            raise

    def start(self, name: str, argv: list[str], log: Path, *, capture_stdout: bool = False) -> ChildProcess:
        """Start another process of the bench (a logger, a controller), stopped with the rest."""
        return self.children.start(name, argv, log, capture_stdout=capture_stdout)

    def close(self) -> None:
        """Stop every process of the bench, last started first (idempotent)."""
        with contextlib.suppress(Exception):
            self.children.stop_all()

    def __enter__(self) -> StandaloneRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def hil_run(
    overrides: dict[str, Any],
    out_dir: Path,
    *,
    trace_path: Path | None = None,
    logger_traces: Sequence[Path] = (),
    rig_sched_fifo: int = 0,
    timeout_s: float = 60.0,
) -> HilOutcome:
    """Run the controller against a standalone rig over a remote bus (module docstring).

    :param overrides: ``[run]`` keys of the controller's run (``mode``, ``rate_hz``, ``duration_s``,
        ``faults``, ...); ``rig``, ``bus``, ``interface`` and ``channel`` are the bench's.
    :param out_dir: the run folder (the bench's processes log into it too).
    :param trace_path: the controller's trace (default ``out_dir/trace.log``).
    :param logger_traces: record the bus with one ``python -m can.logger`` per file (its suffix
        picks the format: ``.log``, ``.asc``, ``.blf``, ``.log.gz`` ...).
    :param rig_sched_fifo: give the bus server and the rig this SCHED_FIFO priority (0: none), as
        ``canrig run`` gives the children it starts; on a loaded host a real-time controller under
        SCHED_FIFO otherwise starves them.
    :raises RuntimeError: a bench process did not come up.
    """
    plant = str(overrides.get("plant", "sea"))
    with StandaloneRig(out_dir, plant=plant, sched_fifo=rig_sched_fifo, timeout_s=timeout_s) as bench:
        resolved = resolve(
            None, {**overrides, "rig": "none", "bus": "external", "interface": "remote", "channel": bench.url}
        )
        witness = None
        logger_pids: list[int] = []
        for n, path in enumerate(logger_traces):
            logger = bench.start(
                f"can.logger {n + 1}",
                python_module("can.logger", "-i", "remote", "-c", bench.url, "-f", str(path)),
                out_dir / f"can-logger-{n + 1}.out",
                capture_stdout=True,
            )
            while not logger.readline(timeout_s=timeout_s).startswith("Can Logger"):
                pass
            logger_pids.append(logger.pid)
        if logger_traces:
            witness = can.Bus(interface="remote", channel=bench.url)
        try:
            outcome = run(resolved, out_dir, trace_path=trace_path)
            if witness is not None:  # everything has gone round the server before the loggers stop
                _drain(witness, outcome.metrics["trace"]["frames"], timeout_s)
                _wait_idle(logger_pids, timeout_s)
        finally:
            if witness is not None:
                witness.shutdown()
    return HilOutcome(outcome, list(logger_traces))
