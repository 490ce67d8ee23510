"""``python -m canrig.tools.measure.faultmatrix``: run every injected fault and tabulate what the system did.

Each case is one lockstep SEA rise-fir run with one ``--fault`` spec. The table says, per fault:
the outcome (tolerated and counted, or detected and brought to a safe stop), how many ticks the
detection took, and the frames the injector affected against the frames the receivers counted —
they must reconcile. The tests (``tests/test_fault_matrix.py``) run the same cases and assert the
expected outcome of each; this command prints the numbers for a person.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["CASES", "Case", "add_arguments", "main", "run", "run_case"]

Metrics = dict[str, Any]


def _rig(m: Metrics, key: str) -> int:
    return int((m.get("rig") or {}).get(key) or 0)


@dataclass(frozen=True)
class Case:
    """One fault and what it should lead to."""

    spec: str
    #: ``tolerated``: the run completes, every injected fault is counted by a receiver;
    #: ``safe_stop``: a watchdog detects it and the run ends in a safe stop (exit 1).
    outcome: str
    #: What the receivers counted for the injected frames (compared with the injector's count).
    counted: Callable[[Metrics], int]
    #: Who counted it, for the table.
    counted_by: str
    #: Upper bound of the detection latency in ticks (safe stops).
    max_detection_ticks: int | None = None


def _rejected(reason: str) -> Callable[[Metrics], int]:
    return lambda m: int(m["frames"]["rejected"].get(reason, 0))


CASES: tuple[Case, ...] = (
    Case("drop=0.01@ENCODERS_1", "tolerated", lambda m: m["missing_feedback"], "controller: missing feedback (held)"),
    Case("corrupt=0.01@ENCODERS_1", "tolerated", _rejected("crc"), "controller: CRC rejections (held)"),
    Case("duplicate=0.01@ENCODERS_1", "tolerated", _rejected("duplicate"), "controller: duplicate rejections"),
    Case("reorder=0.01@ENCODERS_1", "tolerated", _rejected("stale"), "controller: stale rejections (held)"),
    Case("delay=0.01:2@ENCODERS_1", "tolerated", _rejected("stale"), "controller: stale rejections (held)"),
    Case("spike=1.0:100000", "tolerated", _rejected("implausible"), "controller: implausible rejections (held)"),
    Case(
        "burst=0.002:4@ENCODERS_1",
        "safe_stop",
        lambda m: m["missing_feedback"],
        "controller: missing feedback",
        max_detection_ticks=3,
    ),
    Case(
        "stuck=1.0:0.3",
        "safe_stop",
        _rejected("implausible"),
        "controller: implausible rejections",
        max_detection_ticks=3,
    ),
    Case(
        "ctrl:drop=0.01@TORQUE_COMMAND_1",
        "tolerated",
        lambda m: _rig(m, "missing_commands"),
        "drive: missing commands (torque held)",
    ),
    Case(
        "ctrl:corrupt=0.01@TORQUE_COMMAND_1",
        "tolerated",
        lambda m: int(((m.get("rig") or {}).get("frames_rejected") or {}).get("crc", 0)),
        "drive: CRC rejections",
    ),
    Case(
        "ctrl:drop=0.01@SYNC",
        "tolerated",
        lambda m: _rig(m, "late_commands"),
        "drive: late commands (SYNC lost, command answers a SYNC it never saw)",
    ),
    Case(
        "ctrl:burst=0.005:4@TORQUE_COMMAND_1",
        "safe_stop",
        lambda m: _rig(m, "missing_commands"),
        "drive: missing commands -> command timeout",
        max_detection_ticks=3,
    ),
)


def run_case(
    case: Case, out_dir: Path, duration_s: float = 2.0, seed: int = 1, *, plot: bool = False
) -> dict[str, Any]:
    """Run *case*; return its row (and the run's metrics under ``metrics``).

    :param plot: draw the run folder's ``plot.png`` (``canrig faultmatrix`` keeps no run folder).
    """
    from canrig.tools.run import session
    from canrig.tools.run.config import resolve

    resolved = resolve(None, {"duration_s": duration_s, "seed": seed, "faults": (case.spec,)})
    outcome = session.run(resolved, out_dir, options=session.RunOptions(plot=plot))
    m = outcome.metrics
    injected = sum(v for k, v in m["faults_injected"].items() if not k.endswith(":bursts"))
    faults = [f for f in m["faults"] if f["reason"] != "shutdown_unconfirmed"]
    rig_faults = (m.get("rig") or {}).get("faults") or []
    if faults:
        f = faults[0]
        detection = f.get("detection_ticks")
        if detection is None and rig_faults:
            detection = rig_faults[0]["periods_to_zero_torque"]
        what = f"{f['reason']} at tick {f['tick']}" + (f" (drive: {rig_faults[0]['reason']})" if rig_faults else "")
    else:
        detection, what = None, "completed"
    joint = m["joints"][0]
    return {
        "fault": case.spec,
        "expected": case.outcome,
        "outcome": "tolerated" if outcome.exit_code == 0 else "safe_stop",
        "what": what,
        "detection_ticks": detection,
        "injected": injected,
        "counted": case.counted(m),
        "counted_by": case.counted_by,
        "peak_torque_nm": joint["peak_torque_nm"],
        "torque_limit_nm": joint["torque_limit_nm"],
        "exit_code": outcome.exit_code,
        "metrics": m,
    }


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``canrig faultmatrix`` (and of ``python -m canrig.tools.faultmatrix``)."""
    p.add_argument("--duration", type=float, default=2.0, metavar="S", help="seconds per run (default 2)")
    p.add_argument("--seed", type=int, default=1, metavar="N", help="seed of the injectors (default 1)")
    p.add_argument(
        "--fault",
        action="append",
        metavar="SPEC",
        choices=[c.spec for c in CASES],
        help="run only this case of the matrix (repeatable; default: every case)",
    )


def main(argv: list[str] | None = None) -> int:
    """``python -m canrig.tools.measure.faultmatrix``: parse *argv* and run the matrix."""
    p = argparse.ArgumentParser(prog="python -m canrig.tools.measure.faultmatrix", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    return run(p.parse_args(argv))


def run(args: argparse.Namespace) -> int:
    """Run the cases of parsed *args*, print the table; 0 if every case ended as expected, else 1."""
    cases = [c for c in CASES if not args.fault or c.spec in args.fault]
    print(
        "| fault | expected | outcome | detection (ticks) | frames affected | counted | by | peak torque / limit (Nm) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for i, case in enumerate(cases):
            r = run_case(case, Path(tmp) / str(i), args.duration, args.seed)
            ok &= r["outcome"] == r["expected"]
            det = "-" if r["detection_ticks"] is None else f"{r['detection_ticks']:g}"
            print(
                f"| `{r['fault']}` | {r['expected']} | {r['outcome']}: {r['what']} | {det} | {r['injected']} | "
                f"{r['counted']} | {r['counted_by']} | {r['peak_torque_nm']:.2f} / {r['torque_limit_nm']:g} |",
                flush=True,
            )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
