"""Hardware in the loop against a flagless standalone rig, compared with lockstep at the same rate.

``python -m canrig.tools.bench.hil [--rates 250,500,1000] [--profiles canrig,cia402] [--duration 3]
[--kill]``: for each rate and profile, start a python-can-remote server and a fresh ``canrig rig``
with no flags (it takes every setting from the controller's bring-up), run ``canrig run --rig none
--mode realtime`` against it, then the same experiment in lockstep with the rig in-process, and
print settling time and residual vibration of both, the deadline misses and the lateness. With
``--kill`` it also kills the controller (SIGKILL) mid-run and prints the rig's
``periods_to_zero_torque``. Every process it starts is stopped by its PID. Timing depends on the
load of the machine: read the deadline misses before the figures.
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

PY = sys.executable


def _canrig(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([PY, "-m", "canrig.tools.cli.main", *args], capture_output=True, text=True, check=False)


class _Standalone:
    """A bus server and a flagless rig process, stopped on exit."""

    def __init__(self, out: Path) -> None:
        self.server = subprocess.Popen(
            [PY, "-m", "canrig.tools.bus.server", "--sched-fifo", "10"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
        )
        assert self.server.stdout is not None
        self.url = self.server.stdout.readline().decode().strip()
        self.rig = subprocess.Popen(
            [
                PY,
                "-m",
                "canrig.tools.cli.main",
                "rig",
                "--sched-fifo",
                "10",
                "--out",
                str(out),
                "-i",
                "remote",
                "-c",
                self.url,
            ],
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 60
        while _canrig("drive", "read", "0x1000", "-i", "remote", "-c", self.url).returncode != 0:
            if time.monotonic() > deadline:
                raise RuntimeError("the rig did not answer within 60 s")
            time.sleep(0.2)

    def __enter__(self) -> _Standalone:
        return self

    def __exit__(self, *exc: object) -> None:
        for proc, sig in ((self.rig, signal.SIGINT), (self.server, signal.SIGTERM)):
            if proc.poll() is None:
                proc.send_signal(sig)
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()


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
    args = p.parse_args(argv)
    root = args.out or Path(tempfile.mkdtemp(prefix="canrig-hil-"))
    print(f"run folders under {root}")
    for rate in args.rates.split(","):
        for profile in args.profiles.split(","):
            rt, ls = root / f"rt-{profile}-{rate}", root / f"ls-{profile}-{rate}"
            with _Standalone(root / f"rig-{profile}-{rate}") as rig:
                _canrig(
                    "run", "--rig", "none", "--mode", "realtime", "--rate", rate, "--profile", profile,
                    "--duration", args.duration, "--out", str(rt), "--quiet", "-i", "remote", "-c", rig.url,
                )  # fmt: skip
            _canrig(
                "run", "--rate", rate, "--profile", profile, "--duration", args.duration, "--out", str(ls), "--quiet"
            )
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


def _kill(folder: Path, rate: str, profile: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    with _Standalone(folder / "rig") as rig, open(folder / "controller.log", "wb") as log:
        ctrl = subprocess.Popen(
            [
                PY, "-m", "canrig.firmware_py", "--mode", "realtime", "--rate", rate, "--profile", profile,
                "--duration", "30", "-i", "remote", "-c", rig.url,
            ],
            stdout=subprocess.DEVNULL, stderr=log,
        )  # fmt: skip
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
