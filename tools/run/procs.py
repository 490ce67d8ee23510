"""Child processes of a run (bus server, rig): started in their own session, always stopped.

Children get their own process group, so a Ctrl-C in the terminal reaches only canrig, which then
shuts the drives down over the bus before it stops the children itself (SIGINT, then SIGTERM, then
SIGKILL). Every child is stopped by its PID on the way out, also when the run fails; on Linux a
child also gets SIGTERM if canrig itself dies (PR_SET_PDEATHSIG), so none is ever orphaned.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

__all__ = ["ChildProcess", "Children", "python_module"]


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Linux: the child gets SIGTERM when canrig dies, even by SIGKILL (prctl PR_SET_PDEATHSIG);
    and SIGINT, which a canrig started in the background ignores, is the child's to handle again
    (it is how :meth:`ChildProcess.stop` asks a child to finish its outputs)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def python_module(module: str, *args: str) -> list[str]:
    """argv that runs ``python -m module args`` with this interpreter."""
    return [sys.executable, "-m", module, *args]


class ChildProcess:
    """One child process.

    :param name: for messages (``rig``, ``bus server``).
    :param argv: command line.
    :param log: file receiving the child's stderr (and stdout unless *capture_stdout*).
    :param capture_stdout: read the child's stdout through :meth:`readline`.
    :param env: variables added to the child's environment.
    """

    def __init__(
        self,
        name: str,
        argv: Sequence[str],
        log: Path,
        capture_stdout: bool = False,
        env: dict[str, str] | None = None,
    ) -> None:
        self.name = name
        self.argv = list(argv)
        self.log_path = log
        self._log = open(log, "ab")  # noqa: SIM115 - the child writes to it until close()
        self.proc = subprocess.Popen(
            self.argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE if capture_stdout else self._log,
            bufsize=0,  # unbuffered: readline() reads only its line, so select() sees the next one
            stderr=self._log,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})},
            preexec_fn=_die_with_parent  # noqa: PLW1509 - PR_SET_PDEATHSIG must run in the child
            if sys.platform.startswith("linux")
            else None,
        )
        self.pid = self.proc.pid

    def readline(self, timeout_s: float) -> str:
        """The next stdout line; raises :class:`RuntimeError` if the child exits or times out."""
        import selectors

        assert self.proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        try:
            if not sel.select(timeout_s):
                raise RuntimeError(
                    f"{self.name} (pid {self.pid}) said nothing within {timeout_s:g} s; see {self.log_path}"
                )
            line = self.proc.stdout.readline().decode().strip()
        finally:
            sel.close()
        if not line:
            raise RuntimeError(f"{self.name} (pid {self.pid}) exited with {self.proc.wait()}; see {self.log_path}")
        return line

    def exited(self) -> int | None:
        """Exit status if the child has ended, else ``None``."""
        return self.proc.poll()

    def stop(self, grace_s: float = 5.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL, each after *grace_s*; returns the exit status."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(grace_s)
            except subprocess.TimeoutExpired:
                continue
        code = self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        self._log.close()
        return code


class Children:
    """The children of one run, stopped in reverse order of start."""

    def __init__(self) -> None:
        self.started: list[ChildProcess] = []
        #: name -> {"pid", "exit_status"} of every child stopped so far.
        self.exit_codes: dict[str, dict[str, int]] = {}

    def start(
        self, name: str, argv: Sequence[str], log: Path, capture_stdout: bool = False, env: dict[str, str] | None = None
    ) -> ChildProcess:
        child = ChildProcess(name, argv, log, capture_stdout, env)
        self.started.append(child)
        return child

    def dead(self) -> str | None:
        """A message naming the first child that exited early, else ``None``."""
        for child in self.started:
            code = child.exited()
            if code is not None:
                return f"{child.name} process (pid {child.pid}) exited with status {code}; see {child.log_path}"
        return None

    def stop_all(self) -> None:
        """Stop every child (idempotent)."""
        while self.started:
            child = self.started.pop()
            self.exit_codes[child.name] = {"pid": child.pid, "exit_status": child.stop()}

    def wait_until(self, predicate, timeout_s: float, poll_s: float = 0.02) -> bool:
        """Poll *predicate* until true or *timeout_s*; False if a child died meanwhile."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if predicate():
                return True
            if self.dead():
                return False
            time.sleep(poll_s)
        return predicate()
