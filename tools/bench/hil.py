"""Hardware in the loop against a flagless standalone rig, compared with lockstep at the same rate.

``python -m canrig.tools.bench.hil [--rates 250,500,1000] [--profiles canrig,cia402] [--duration 3]
[--kill]``: for each rate and profile, start a python-can-remote server and a fresh ``canrig rig``
with no flags (it takes every setting from the controller's bring-up; the bench's harness
:class:`canrig.tools.measure.hil.StandaloneRig`, which the HIL tests and golden traces use too),
run ``canrig run --rig none --mode realtime`` against it (:func:`canrig.tools.measure.hil.hil_run`),
then the same experiment in lockstep with the rig in-process, and
print settling time and residual vibration of both, the deadline misses and the lateness. With
``--kill`` it also kills the controller (SIGKILL) mid-run and prints the rig's
``periods_to_zero_torque``. With ``--repeat N`` it instead runs the real-time experiment N times
against one standalone rig (as a user runs one controller after another against a drive that
stays on), and prints per run whether it completed or which fault ended it, and where in the run
its deadline misses fall (``loop.misses_by_window``). Every process it starts is stopped by its
PID. Timing depends on the load of the machine: read the deadline misses before the figures, and
``python -m canrig.tools.stallprobe`` beside them.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from canrig.tools.measure.hil import StandaloneRig, hil_run
from canrig.tools.run.procs import python_module

#: The bench's processes (bus server, rig) run under SCHED_FIFO at this priority where allowed.
_FIFO = 10


def _canrig(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(python_module("canrig.tools.cli.main", *args), capture_output=True, text=True, check=False)


def _figures(folder: Path) -> dict[str, Any]:
    m = json.loads((folder / "metrics.json").read_text())
    j = m["joints"][0]
    lat = (m.get("loop") or {}).get("lateness_us") or {}
    return {
        "settling_s": j["settling_time_s"],
        "residual_deg": None if j["residual_pp_rad"] is None else math.degrees(j["residual_pp_rad"]),
        "misses": m.get("deadline_misses"),
        "faults": [f["reason"] for f in m["faults"]],
        "lateness_p99_us": lat.get("p99"),
        "lateness_max_us": lat.get("max"),
    }


def _deg(fig: dict[str, Any]) -> str:
    return "-" if fig["residual_deg"] is None else f"{fig['residual_deg']:.4f}°"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m canrig.tools.bench.hil", description=__doc__.split("\n\n")[0])
    p.add_argument("--rates", default="250,500,1000", help="comma-separated rates in Hz")
    p.add_argument("--profiles", default="canrig,cia402", help="comma-separated bus profiles")
    p.add_argument("--duration", default="3", help="experiment length (s)")
    p.add_argument("--kill", action="store_true", help="also kill the controller mid-run (SIGKILL)")
    p.add_argument("--out", type=Path, help="keep the run folders here (default: a temporary folder)")
    p.add_argument(
        "--repeat",
        type=int,
        default=0,
        metavar="N",
        help="run the real-time experiment N times against one standalone rig, per rate and profile "
        "(no lockstep, no kill): completed or fault, and where the deadline misses fall",
    )
    args = p.parse_args(argv)
    if args.repeat < 0:
        p.error(f"--repeat {args.repeat}: must be 0 (off) or a number of runs")
    root = args.out or Path(tempfile.mkdtemp(prefix="canrig-hil-"))
    print(f"run folders under {root}")
    if args.repeat:
        return _repeat(root, args.rates.split(","), args.profiles.split(","), args.duration, args.repeat)
    dur = float(args.duration)
    for rate in args.rates.split(","):
        for profile in args.profiles.split(","):
            rt, ls = root / f"rt-{profile}-{rate}", root / f"ls-{profile}-{rate}"
            overrides = {"mode": "realtime", "rate_hz": float(rate), "profile": profile, "duration_s": dur}
            hil_run(overrides, rt, rig_sched_fifo=_FIFO)  # the standalone rig's logs go into rt too
            lockstep = ("--rate", rate, "--profile", profile, "--duration", args.duration, "--out", str(ls))
            _canrig("run", *lockstep, "--quiet")
            a, b = _figures(rt), _figures(ls)
            print(
                f"{rate:>5} Hz {profile:<7} realtime: settling {a['settling_s']} s, residual {_deg(a)}, "
                f"misses {a['misses']}, faults {a['faults'] or 'none'}, lateness p99/max {a['lateness_p99_us']}/"
                f"{a['lateness_max_us']} µs | lockstep: settling {b['settling_s']} s, residual {_deg(b)}",
                flush=True,
            )
            if args.kill:
                _kill(root / f"kill-{profile}-{rate}", rate, profile)
    return 0


def _repeat(root: Path, rates: list[str], profiles: list[str], duration: str, n: int) -> int:
    """*n* real-time runs per rate and profile against one standalone rig each (module docstring)."""
    for rate in rates:
        for profile in profiles:
            folder = root / f"repeat-{profile}-{rate}"
            completed = 0
            with StandaloneRig(folder, sched_fifo=_FIFO) as rig:
                for i in range(1, n + 1):
                    out = folder / f"run-{i:02d}"
                    argv = ["run", "--rig", "none", "--mode", "realtime", "--rate", rate, "--profile", profile]
                    done = _canrig(*argv, "--duration", duration, "-i", "remote", "-c", rig.url, "--out", str(out))
                    try:
                        m = json.loads((out / "metrics.json").read_text())
                    except (OSError, ValueError):
                        tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
                        print(f"{rate:>5} Hz {profile:<7} run {i:2d}: no metrics.json (exit {done.returncode}: {tail})")
                        continue
                    faults = m.get("faults") or []
                    loop = m.get("loop") or {}
                    completed += not faults
                    ended = "completed" if not faults else f"{faults[0]['reason']} at tick {faults[0].get('tick')}"
                    detail = f" ({faults[0]['detail']})" if faults and faults[0].get("detail") else ""
                    print(
                        f"{rate:>5} Hz {profile:<7} run {i:2d}: {ended}{detail}; misses {m.get('deadline_misses')} "
                        f"by window {loop.get('misses_by_window') or {}}, largest SYNC gap "
                        f"{loop.get('largest_sync_gap_us')} µs at tick {loop.get('largest_sync_gap_tick')}",
                        flush=True,
                    )
            print(f"{rate:>5} Hz {profile:<7} {completed} of {n} runs completed", flush=True)
    return 0


def _kill(folder: Path, rate: str, profile: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    with StandaloneRig(folder, sched_fifo=_FIFO) as rig:
        ctrl = rig.start(
            "controller",
            python_module(
                "canrig.firmware_py", "--mode", "realtime", "--rate", rate, "--profile", profile,
                "--duration", "30", "-i", "remote", "-c", rig.url,
            ),
            folder / "controller.log",
        ).proc  # fmt: skip
        import can

        with can.Bus(interface="remote", channel=rig.url) as bus:  # wait for a second of SYNCs
            seen, deadline = 0, time.monotonic() + 60
            while seen < int(float(rate)) and time.monotonic() < deadline and ctrl.poll() is None:
                msg = bus.recv(1.0)
                seen += msg is not None and msg.arbitration_id == 0x080
        ended = ctrl.poll()
        if ended is None:
            ctrl.send_signal(signal.SIGKILL)
        ctrl.wait(10)
        time.sleep(0.5)
    if ended is not None:  # it faulted (or stopped) before the kill: the drive is off already
        last = (folder / "controller.log").read_text(errors="replace").strip().splitlines()[-1:] or ["no output"]
        print(
            f"{rate:>5} Hz {profile:<7} controller ended by itself after {seen} SYNCs (exit {ended}: {last[0]}): "
            "not killed",
            flush=True,
        )
        return
    faults = json.loads((folder / "rig" / "rig-metrics.json").read_text())["faults"]
    shown = [(f["reason"], round(f["periods_to_zero_torque"], 2)) for f in faults]
    print(f"{rate:>5} Hz {profile:<7} controller killed after {seen} SYNCs: rig faults {shown}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
