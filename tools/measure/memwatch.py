"""``python -m canrig.tools.measure.memwatch -- COMMAND...``: peak resident memory of a command and of every
process it starts.

Runs COMMAND, and every 0.5 s reads ``VmHWM`` (the kernel's high-water mark of resident memory) of
the command and each of its descendants from ``/proc/PID/status``; prints each process's peak
(the last value read before it exited: within 0.5 s of its end). Exit status: the command's.
Linux only. ``/usr/bin/time -v COMMAND`` gives the same for the command itself ("Maximum resident
set size").
"""

from __future__ import annotations

import subprocess
import sys
import time

__all__ = ["main", "watch"]


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(x) for x in fh.read().split()]
    except OSError:
        return []


def _tree(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += _children(p)
    return out


def _status(pid: int) -> tuple[str, int] | None:
    try:
        with open(f"/proc/{pid}/status") as fh:
            fields = dict(line.split(":", 1) for line in fh if ":" in line)
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            cmd = fh.read().replace(b"\0", b" ").decode(errors="replace").strip()
        return cmd, int(fields["VmHWM"].split()[0])
    except (OSError, KeyError, ValueError):
        return None


def main(argv: list[str] | None = None) -> int:
    """``python -m canrig.tools.measure.memwatch -- COMMAND...``; returns the command's exit status
    (2 without a command)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["--"]:
        args = args[1:]
    if not args:
        print("usage: python -m canrig.tools.measure.memwatch -- COMMAND [ARGS...]", file=sys.stderr)
        return 2
    return watch(args)


def watch(args: list[str]) -> int:
    """Run the command *args* (program and arguments), print the peaks; returns its exit status.

    :raises OSError: the command cannot be started.
    """
    proc = subprocess.Popen(args)
    peaks: dict[int, tuple[str, int]] = {}
    while proc.poll() is None:
        for pid in _tree(proc.pid):
            st = _status(pid)
            if st is not None:
                peaks[pid] = (st[0], max(st[1], peaks.get(pid, ("", 0))[1]))
        time.sleep(0.5)
    status = proc.returncode
    print("peak resident memory (VmHWM, sampled every 0.5 s):", file=sys.stderr)
    for pid, (cmd, kb) in sorted(peaks.items()):
        print(f"  {kb / 1024:8.1f} MB  pid {pid}  {cmd[:110]}", file=sys.stderr)
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())
