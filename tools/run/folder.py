"""The run folder: ``metrics.json``, ``trace.log``, ``config.toml``, ``samples.csv``, ``plot.png``."""

from __future__ import annotations

import csv
import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from canrig.runtime.faults import Fault, FaultReason
from canrig.tools.run.config import Resolved, write_config
from canrig.tools.run.metrics import joint_metrics
from canrig.tools.run.samples import SampleStream

__all__ = ["build_metrics", "default_run_dir", "write_run_folder"]


def default_run_dir(plant: str, law: str, root: str | Path = "runs") -> Path:
    """``runs/<plant>-<law>-<UTC timestamp>/`` (a suffix keeps it unique); a plug-in law's spec
    (``./my_pd.py:PD``), or a plug-in plant's, is named by its class (``PD``)."""
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")

    def label(spec: str) -> str:
        return "".join(c if c.isalnum() or c in "-_." else "_" for c in spec.rpartition(":")[2])

    base = Path(root) / f"{label(plant)}-{label(law)}-{stamp}"
    path, n = base, 1
    while path.exists():
        path = Path(f"{base}-{n}")
        n += 1
    return path


def build_metrics(
    resolved: Resolved,
    result: Any,
    *,
    trace_digest: str,
    trace: dict[str, Any],
    rig: dict[str, Any] | None,
    joints: Any,
) -> dict[str, Any]:
    """The ``metrics.json`` document (keys: README, "Reading a run folder")."""
    run = resolved.run
    return {
        "plant": run.plant,
        "law": run.law,
        "mode": run.mode,
        "bus": run.bus,
        "rig_mode": run.rig,
        "rate_hz": run.rate_hz,
        "duration_s": run.duration_s,
        "seed": run.seed,
        "ticks": result.ticks,
        "ticks_planned": run.ticks,
        "completed": not result.faulted and not result.interrupted,
        "interrupted": result.interrupted,
        "deadline_misses": result.deadline_misses,
        "missing_feedback": result.missing_feedback,
        "held_ticks": result.held_ticks,
        "late_commands": (rig or {}).get("late_commands"),
        "trace_digest": trace_digest,
        "faults": [f.to_json() for f in result.faults]
        + ([Fault(FaultReason.REFUSED, detail=result.refused).to_json()] if result.refused else []),
        "frames": {
            "sent": dict(sorted(result.frames_sent.items())),
            "received": dict(sorted(result.frames_received.items())),
            "rejected": dict(sorted(result.frames_rejected.items())),
            "ignored": result.frames_ignored,
        },
        "trace": trace,
        "rig": rig,
        "joints": [joint_metrics(result.columns, result.rows, j) for j in joints],
        "law_compute": {
            "law": run.law,
            **({"source": run.law_source, "source_sha256": run.law_source_sha256} if run.law_source else {}),
            "compute_us": getattr(result, "app_us", None),
        },
        **({"loop": result.loop} if result.loop is not None else {}),
    }


def write_run_folder(
    out_dir: Path, resolved: Resolved, result: Any, metrics: dict[str, Any], joints: Any, *, plot: bool = True
) -> None:
    """Write everything but the trace (the recorder writes it while the run goes).

    :param plot: draw ``plot.png`` (matplotlib is imported only then).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    write_config(resolved.doc, out_dir / "config.toml")
    rows = result.rows
    if isinstance(rows, SampleStream):  # streamed during the run: read back chunk by chunk
        rows.write_csv(out_dir / "samples.csv")
    else:
        with open(out_dir / "samples.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(result.columns)
            for row in rows:
                w.writerow([f"{v:.10g}" for v in row])
    if not plot:
        (out_dir / "plot.png").unlink(missing_ok=True)  # a folder run into again keeps no other run's plot
        return
    from canrig.tools.run.plots import plot_run  # matplotlib: imported by the runs that draw

    title = f"{resolved.run.plant} / {resolved.run.law} ({resolved.run.mode}, {resolved.run.rate_hz:g} Hz)"
    plot_run(result.columns, rows, joints, out_dir / "plot.png", title)
