"""The SDO bring-up replays like every other frame: requests are the controller's, responses inputs.

Before NMT start the controller reads and writes each drive's object dictionary over SDO
(requests on 0x600 + node, responses on 0x580 + node, both in the DBC). Replay compares every
request byte for byte; a changed drive setting in the configuration diverges at the request that
writes it, in values, before any torque was commanded. Also with ``--rig none`` (NMT
reset-communication first) and with the stock CiA 402 profile.
"""

from __future__ import annotations

import tomllib

from helpers import NO_PLOT

from canrig.dbc.codec import get_codec
from canrig.tools.replay import format_report, replay_trace
from canrig.tools.run import session
from canrig.tools.run.config import resolve, write_config
from canrig.tools.trace.reader import read_trace

SDO_REQUEST_1 = get_codec()["SDO_REQUEST_1"].frame_id


def _changed(config, dst, key: str, factor: float):
    doc = tomllib.loads(config.read_text())
    doc["controller"]["drive"][key] = round(doc["controller"]["drive"][key] * factor)
    write_config(doc, dst)
    return dst


def _sdo_requests(trace) -> int:
    return sum(1 for f in read_trace(trace) if f.msg.arbitration_id == SDO_REQUEST_1)


def test_the_bring_up_replays_and_a_changed_drive_setting_diverges_at_its_sdo_write(tmp_path):
    run = session.run(resolve(None, {"duration_s": 0.2}), tmp_path / "run", options=NO_PLOT)
    trace = run.out_dir / "trace.log"
    assert _sdo_requests(trace) > 10
    report = replay_trace(trace)
    assert report.identical, format_report(report)
    changed = _changed(run.out_dir / "config.toml", tmp_path / "loss.toml", "lockstep_sync_loss_ms", 1.01)
    d = replay_trace(trace, changed).divergences[0]
    assert (d.kind, d.aspect, d.expected_tick) == ("changed", "values", -1), d
    assert d.expected.msg.arbitration_id == SDO_REQUEST_1 and d.produced.arbitration_id == SDO_REQUEST_1
    text = format_report(replay_trace(trace, changed))
    assert "DIVERGED at start-up (before tick 0): SDO_REQUEST_1 differs in values (data" in text


def test_a_rig_none_start_up_with_its_bring_up_replays(tmp_path):
    # --rig none against a rig in this process on the same bus: reset-communication, boot-ups, SDO
    from canrig.tools.measure.hil import hil_run

    got = hil_run({"mode": "realtime", "rate_hz": 200.0, "duration_s": 0.5}, tmp_path / "run")
    trace = got.outcome.out_dir / "trace.log"
    frames = read_trace(trace)
    # the standalone drive beats on its own (wall-clock) timer: only its heartbeats may come first
    first = next(i for i, f in enumerate(frames) if f.msg.arbitration_id != 0x701)
    assert all(bytes(f.msg.data) == b"\x7f" for f in frames[:first])  # PRE-OPERATIONAL
    assert frames[first].msg.arbitration_id == 0x000 and frames[first].msg.data[0] == 0x82  # reset-communication
    assert _sdo_requests(trace) > 10
    report = replay_trace(trace)
    assert report.identical, format_report(report)
    assert any(a.startswith("boot: reset") for a in report.assumed)


def test_the_cia402_profile_replays_and_decodes_in_its_own_layout(tmp_path):
    run = session.run(
        resolve(None, {"profile": "cia402", "mode": "realtime", "rate_hz": 200.0, "duration_s": 0.5}),
        tmp_path / "run",
        options=NO_PLOT,
    )
    trace = run.out_dir / "trace.log"
    assert replay_trace(trace).identical
    doc = tomllib.loads((run.out_dir / "config.toml").read_text())
    doc["controller"]["rise"]["l2"] *= 1.01
    write_config(doc, tmp_path / "l2.toml")
    report = replay_trace(trace, tmp_path / "l2.toml")
    d = report.divergences[0]
    assert (d.aspect, d.expected.msg.arbitration_id, len(d.expected.msg.data)) == ("values", 0x201, 2)
    assert "target_torque" in format_report(report) and "permille" in format_report(report)
