"""The first closed loop: SEA, FIR-DF planner + RISE, lockstep over a virtual CAN bus."""

from __future__ import annotations

import json
import math

import numpy as np
from helpers import NO_PLOT

from canrig.tools.run import session
from canrig.tools.run.config import resolve
from canrig.tools.trace.recorder import digest_frames

HALF_DEG = math.radians(0.5)


def test_link_settles_within_half_a_degree_from_1_4_s(sea_run):
    res = sea_run.result
    assert res.ticks == 5000 and not res.faulted
    cols = {c: i for i, c in enumerate(res.columns)}
    data = np.asarray(res.rows)
    t, q = data[:, cols["t_s"]], data[:, cols["q_rad"]]
    late = t >= 1.4
    assert np.max(np.abs(q[late] - 0.6)) < HALF_DEG
    residual = np.ptp(q[t >= 1.6])
    assert residual < math.radians(0.6)  # "well under 1 deg"
    link = sea_run.metrics["joints"][0]
    assert link["settling_time_s"] < 1.4
    assert link["residual_pp_rad"] == residual
    assert not link["limit_hit"] and link["peak_torque_nm"] < 20


def test_run_folder_contents(sea_run):
    out = sea_run.out_dir
    for name in ("metrics.json", "trace.log", "config.toml", "samples.csv", "plot.png"):
        assert (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    for key in (
        "plant",
        "law",
        "mode",
        "rate_hz",
        "duration_s",
        "ticks",
        "deadline_misses",
        "trace_digest",
        "faults",
        "frames",
        "joints",
    ):
        assert key in m, key
    assert set(m["frames"]) >= {"sent", "received", "rejected"}
    for key in (
        "name",
        "target_rad",
        "settling_time_s",
        "overshoot_rad",
        "residual_pp_rad",
        "steady_state_error_rad",
        "peak_demand_nm",
        "peak_torque_nm",
        "torque_limit_nm",
        "limit_hit",
        "rms_error_rad",
        "rms_error_after_2s_rad",
        "max_error_after_2s_rad",
    ):
        assert key in m["joints"][0], key
    assert m["faults"] == [] and m["frames"]["rejected"] == {}
    assert m["frames"]["sent"]["SYNC"] == 5000 and m["frames"]["received"]["ENCODERS_1"] == 5000


def test_trace_has_every_frame_and_matches_the_digest(sea_run):
    import can

    frames = list(can.LogReader(str(sea_run.out_dir / "trace.log")))
    m = sea_run.metrics
    assert len(frames) == m["trace"]["frames"]
    assert digest_frames(frames) == m["trace_digest"]
    # counted where sent (controller and rig) and where recorded: they reconcile
    ctrl_sent = sum(m["frames"]["sent"].values())
    rig_sent = sum(m["rig"]["frames_sent"].values())
    assert ctrl_sent + rig_sent == len(frames)
    assert sum(m["frames"]["received"].values()) == rig_sent
    assert sum(m["rig"]["frames_received"].values()) == ctrl_sent


def test_same_seed_same_digest_with_noise(tmp_path):
    def digest(seed, sub):
        r = resolve(None, {"duration_s": 0.5, "seed": seed})
        doc = r.doc
        doc["rig"]["encoder_noise_counts"] = 2.0
        cfg = tmp_path / f"{sub}.toml"
        from canrig.tools.run.config import write_config

        write_config(doc, cfg)
        return session.run(resolve(cfg), tmp_path / sub, options=NO_PLOT).metrics["trace_digest"]

    a = digest(7, "a")
    assert a == digest(7, "b")
    assert a != digest(8, "c")
