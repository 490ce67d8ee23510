"""The rig under regression: the golden configurations re-run, the rig replayed alone, the defaults.

``test_golden.py`` replays the recorded *rig* frames into today's controller, so it cannot see a
change of the physics. These tests close that gap from three sides:

- every golden configuration is run again in lockstep (controller and rig, real frames) and must
  give the golden ``trace_digest``; a failure names the first frame that differs;
- ``replay_rig`` (``canrig replay --rig``) drives today's rig alone with the recorded controller
  frames and must answer with the recorded rig frames, byte for byte; a failure names the tick,
  the frame and the signals that moved;
- the golden ``config.toml`` files pin every gain and physical parameter, so a changed default in
  the code would be invisible to both: the defaults must equal what the goldens pin.
"""

from __future__ import annotations

import gzip
import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import can
import pytest
from golden import GOLDEN_DIR, TRACE_NAME
from helpers import NO_PLOT

from canrig.rig_sim.plants.arm2 import Arm2Plant
from canrig.rig_sim.plants.sea import SeaPlant
from canrig.tools.replay.frames import frame_text, message_name, signals_text, sync_id
from canrig.tools.replay.rig import format_rig_report, replay_rig
from canrig.tools.run import session
from canrig.tools.run.config import resolve
from canrig.tools.trace.reader import read_trace

GOLDEN = sorted(p.name for p in GOLDEN_DIR.iterdir() if (p / TRACE_NAME).is_file())


def _run_table(name: str) -> dict:
    return tomllib.loads((GOLDEN_DIR / name / "config.toml").read_text())["run"]


#: The goldens recorded in lockstep with the default configuration of their (plant, law): a rerun
#: gives them byte for byte. The real-time goldens (a run with missed deadlines, a hardware-in-the-loop
#: run) differ on every recording in their timing, so they are replayed (tests/test_golden.py) and
#: re-simulated on the rig side, not rerun.
LOCKSTEP = [n for n in GOLDEN if _run_table(n).get("mode", "lockstep") == "lockstep"]
#: Keys of [run] that say which golden run this is, not how canrig behaves.
RUN_SPECIFIC = ("plant", "law", "duration_s")
#: Keys of [run] that pick a transport: every transport gives the same trace (tests/test_topologies.py).
TRANSPORT = ("bus",)


def canrig(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", *args], capture_output=True, text=True, timeout=300
    )


def first_difference(recorded: list[can.Message], produced: list[can.Message]) -> str | None:
    """Where two frame sequences first differ: index, tick, both frames and their signals."""
    sid, tick = sync_id(), -1
    for i in range(max(len(recorded), len(produced))):
        a = recorded[i] if i < len(recorded) else None
        b = produced[i] if i < len(produced) else None
        ref = a if a is not None else b
        if ref is not None and ref.arbitration_id == sid:
            tick += 1
        same = (
            a is not None
            and b is not None
            and (a.arbitration_id, a.dlc, bytes(a.data)) == (b.arbitration_id, b.dlc, bytes(b.data))
        )
        if not same:
            rec = f"{frame_text(a)} {message_name(a)} {signals_text(a)}" if a is not None else "(the trace ended)"
            prod = f"{frame_text(b)} {message_name(b)} {signals_text(b)}" if b is not None else "(the run ended)"
            return f"frame {i + 1} (tick {tick}) differs:\n  golden  {rec}\n  rerun   {prod}"
    return None


@pytest.mark.parametrize("name", LOCKSTEP)
def test_golden_configuration_reruns_to_its_digest(name, tmp_path):
    """Controller and rig together, from the golden's own config.toml: the same frames, in order."""
    folder = GOLDEN_DIR / name
    golden = json.loads((folder / "metrics.json").read_text())
    out = session.run(resolve(folder / "config.toml"), tmp_path, trace_path=tmp_path / "trace.log", options=NO_PLOT)
    if out.metrics["trace_digest"] != golden["trace_digest"]:
        recorded = [f.msg for f in read_trace(folder / TRACE_NAME)]
        produced = list(can.LogReader(str(tmp_path / "trace.log")))
        pytest.fail(
            f"{name}: the rerun's trace_digest differs from the golden one; {first_difference(recorded, produced)}"
        )
    assert out.exit_code == 0 and out.metrics["ticks"] == golden["ticks"]


@pytest.mark.parametrize("name", GOLDEN)
def test_golden_rig_replays_identical(name):
    """Today's rig, driven by the golden controller frames, answers with the golden rig frames."""
    report = replay_rig(GOLDEN_DIR / name / TRACE_NAME)
    assert report.identical, format_rig_report(report)
    golden = json.loads((GOLDEN_DIR / name / "metrics.json").read_text())
    # a real-time drive's own heartbeats (its wall-clock timer) are the frames not compared
    assert report.frames_identical + report.rig_frames_not_compared == report.rig_frames_in_trace > 0
    assert (report.rig_frames_not_compared > 0) == (golden["mode"] == "realtime")
    if golden["rig_mode"] != "none":  # a rig canrig started counts what it sent
        assert report.rig_frames_in_trace == golden["trace"]["reconciliation"]["rig_sent"]
    # every SYNC is a tick for the rig; the controller counts a held tick apart
    assert report.ticks_compared == golden["ticks"] + golden["held_ticks"]
    beats = [
        f"{report.rig_frames_not_compared} drive heartbeat(s) from its own wall-clock timer (real time): not compared"
    ]
    if golden["mode"] != "realtime":
        assert report.rig_frames_not_compared == 0  # a lockstep rig canrig started beats with the SYNC only
    if golden["rig_mode"] == "none":  # a standalone rig booted before the controller's trace began
        assert report.notes == [
            *beats,
            "the trace begins with the controller's frames: the rig booted before it (not compared)",
        ]
    else:
        assert report.notes == (beats if golden["mode"] == "realtime" else [])


def _flatten(doc: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in doc.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


@pytest.mark.parametrize("name", LOCKSTEP)
def test_code_defaults_are_what_the_goldens_pin(name, tmp_path):
    """The goldens pin every key, so a changed default would pass both tests above: compare the
    default configuration of the golden's (plant, law) key by key with its config.toml."""
    pinned = tomllib.loads((GOLDEN_DIR / name / "config.toml").read_text())
    run = pinned["run"]
    defaults = resolve(None, {k: run[k] for k in RUN_SPECIFIC}).doc
    want, got = _flatten(pinned), _flatten(json.loads(json.dumps(defaults)))  # tuples as lists, as TOML
    for key in TRANSPORT:
        want.pop(f"run.{key}", None)
        got.pop(f"run.{key}", None)
    diffs = [
        f"{key}: the code's default is {got.get(key, '(no such key)')!r}, {name}/config.toml pins "
        f"{want.get(key, '(no such key)')!r}"
        for key in sorted(set(want) | set(got))
        if want.get(key) != got.get(key)
    ]
    if diffs:  # where the defaults' run first leaves the golden one (run only when something differs)
        out = session.run(
            resolve(None, {k: run[k] for k in RUN_SPECIFIC}), tmp_path, trace_path=tmp_path / "t.log", options=NO_PLOT
        )
        recorded = [f.msg for f in read_trace(GOLDEN_DIR / name / TRACE_NAME)]
        where = first_difference(recorded, list(can.LogReader(str(tmp_path / "t.log"))))
        if out.exit_code == 0 and where is None:
            where = "the run with the defaults still gives the golden trace"
        pytest.fail(
            "a default differs from what the golden runs were recorded with (if the change is deliberate, "
            "record the goldens again: python tests/golden.py --write):\n  "
            + "\n  ".join(diffs)
            + f"\nthe defaults' run: {where}"
        )


# -- the harness catches a change of the physics (the mutations the issue names) ----------------------
def test_more_gear_coulomb_friction_is_caught_at_the_first_frame_that_moves(monkeypatch):
    """50 % more gear Coulomb friction in the SEA's integrator: the rig replay names the first
    encoder frame whose counts moved (the recorded and the produced value)."""
    advance = SeaPlant.advance

    def more_friction(self, x, u, dt, substeps):
        saved = self._fc
        self._fc = 1.5 * saved
        try:
            return advance(self, x, u, dt, substeps)
        finally:
            self._fc = saved

    monkeypatch.setattr(SeaPlant, "advance", more_friction)
    report = replay_rig(GOLDEN_DIR / "sea-rise-fir" / TRACE_NAME)
    assert not report.identical
    d = report.divergences[0]
    text = format_rig_report(report)
    assert d.kind == "changed" and message_name(d.expected.msg) == "ENCODERS_1" and d.tick > 0
    assert [s for s, _r, _p in d.signals] == ["motor_position"]
    assert f"DIVERGED at tick {d.tick} (t = {d.tick / 1000:.3f} s): ENCODERS_1 differs" in text
    assert "differs in motor_position (recorded " in text and f"trace.log.gz:{d.expected.line}" in text


@pytest.mark.parametrize("name", [n for n in GOLDEN if n.startswith("arm2-")][:1])
def test_a_changed_arm_is_caught(monkeypatch, name):
    """1 % more viscous friction on joint 2 of the arm: the rig replay names the joint frame."""
    init = Arm2Plant.__init__

    def heavier(self, params=None):
        init(self, params)
        self._f2 *= 1.01

    monkeypatch.setattr(Arm2Plant, "__init__", heavier)
    report = replay_rig(GOLDEN_DIR / name / TRACE_NAME)
    assert not report.identical
    d = report.divergences[0]
    assert d.kind == "changed" and message_name(d.expected.msg).startswith("JOINT_POSITION_"), format_rig_report(report)
    assert [s for s, _r, _p in d.signals] == ["position"]


# -- canrig replay --rig ------------------------------------------------------------------------------
def _copy_golden(name: str, dst: Path, edit=None) -> Path:
    dst.mkdir(parents=True)
    shutil.copyfile(GOLDEN_DIR / name / "config.toml", dst / "config.toml")
    lines = gzip.decompress((GOLDEN_DIR / name / TRACE_NAME).read_bytes()).decode().splitlines(keepends=True)
    if edit is not None:
        lines = edit(lines)
    (dst / "trace.log").write_text("".join(lines))
    return dst / "trace.log"


def test_cli_rig_replay_identical_and_diverged(tmp_path):
    trace = _copy_golden("sea-rise-fir", tmp_path / "same")
    res = canrig("replay", "--rig", str(trace))
    assert res.returncode == 0, res.stdout + res.stderr
    rig_sent = json.loads((GOLDEN_DIR / "sea-rise-fir" / "metrics.json").read_text())["trace"]["reconciliation"][
        "rig_sent"
    ]
    assert res.stdout.splitlines()[1].startswith(f"IDENTICAL: 2000 ticks, {rig_sent} rig frames compared")

    def nudge(lines):  # one encoder count more in the 300th encoder frame (its CRC now wrong)
        idx = [i for i, line in enumerate(lines) if " 181#" in line][299]
        head, data = lines[idx].split("#", 1)
        raw = bytearray.fromhex(data[:16])
        raw[0] = (raw[0] + 1) & 0xFF
        lines[idx] = f"{head}#{raw.hex().upper()}{data[16:]}"
        return lines

    trace = _copy_golden("sea-rise-fir", tmp_path / "nudged", nudge)
    res = canrig("replay", "--rig", str(trace))
    assert res.returncode == 1, res.stdout + res.stderr
    out = res.stdout.splitlines()
    assert out[1] == "DIVERGED at tick 299 (t = 0.299 s): ENCODERS_1 differs", res.stdout
    assert out[2].startswith("  recorded  181#") and "crc=" in out[2] and "BAD" in out[2]
    assert out[3].startswith("  produced  181#") and "ok" in out[3]
    assert out[4].startswith("  differs in motor_position (recorded ")
    res = canrig("replay", "--rig", "--json", str(trace))
    doc = json.loads(res.stdout)
    assert res.returncode == 1 and doc["replayed"] == "rig" and doc["result"] == "diverged"
    (d,) = doc["divergences"]
    assert (d["kind"], d["tick"], d["message"]) == ("changed", 299, "ENCODERS_1")
    assert d["signals"][0]["signal"] == "motor_position"
    res = canrig("replay", "--rig", "--all-divergences", str(trace))
    assert res.returncode == 1 and "DIVERGED: 1 divergences from tick 299 to tick 299" in res.stdout


def test_cli_rig_replay_bad_input_exits_2(tmp_path):
    trace = _copy_golden("sea-rise-fir", tmp_path / "bad", lambda lines: [*lines[:40], "(0.1) canrig 181#0\n"])
    res = canrig("replay", "--rig", str(trace))
    assert res.returncode == 2 and res.stderr.startswith(f"canrig: error: {trace}:41: ")
    lonely = tmp_path / "lonely" / "trace.log"
    lonely.parent.mkdir()
    shutil.copyfile(trace, lonely)
    (lonely.parent / "trace.log").write_text("(0.0) canrig 701#00 R\n")
    res = canrig("replay", "--rig", str(lonely))
    assert res.returncode == 2 and "no config.toml beside the trace" in res.stderr


def test_fault_injection_replays_with_the_runs_own_injectors(tmp_path):
    """Rig-side drops, duplicates and reorders, controller-side delays: the replay passes the frames
    through the same seeded injectors, so even a disturbed run replays identical."""
    faults = [
        "drop=0.01@ENCODERS_1",
        "duplicate=0.02@ENCODERS_1",
        "reorder=0.02@STATUS_1",
        "ctrl:delay=0.02:2@HEARTBEAT_CONTROLLER",
    ]
    out = session.run(resolve(None, {"duration_s": 0.5, "faults": faults, "seed": 3}), tmp_path, options=NO_PLOT)
    assert out.exit_code == 0 and out.metrics["ticks"] > 400, out.metrics["faults"]
    injected = out.metrics["faults_injected"]
    assert sum(v for k, v in injected.items() if k.startswith("rig:")) > 0, injected
    report = replay_rig(tmp_path / "trace.log")
    assert report.identical, format_rig_report(report)
    assert report.frames_identical == report.rig_frames_in_trace > 0 and not report.notes


def test_a_bring_up_refused_by_a_duplicated_sdo_answer_replays_identical(tmp_path):
    """A duplicated SDO answer during the bring-up is taken as the answer to the next request: the
    controller aborts (canopen's client, 0x05040001, named in the refusal) and stops receiving.
    The rig's answer to the request the abort cut off came after the recording ended: the rig
    replay says so in a note and compares everything before it."""
    out = session.run(
        resolve(None, {"duration_s": 0.5, "faults": ["duplicate=0.02"], "seed": 2}), tmp_path, options=NO_PLOT
    )
    (fault,) = out.metrics["faults"]
    assert out.exit_code == 2 and fault["reason"] == "refused", fault
    assert "SDO abort 0x05040001" in fault["detail"] and "sent" in fault["detail"], fault["detail"]
    last = list(can.LogReader(str(tmp_path / "trace.log")))[-1]
    assert (last.arbitration_id, bytes(last.data)) == (0x601, bytes.fromhex("8000000001000405"))  # the abort
    report = replay_rig(tmp_path / "trace.log")
    assert report.identical, format_rig_report(report)
    assert report.frames_identical == report.rig_frames_in_trace > 0
    assert any("after the recording ended" in n for n in report.notes), report.notes


def test_feedback_recorded_after_later_syncs_still_matches(tmp_path):
    """In real time the rig's answer to SYNC k can reach the recorder after the controller sent SYNC
    k+1 (it held tick k): the trace then numbers that frame with a later tick. What the rig sent,
    and in which order, is unchanged, so the rig replay matches it; here an encoder frame of a
    golden trace is moved past the next SYNC, as it would have arrived late."""

    def late(lines, after=3000):
        i = next(n for n in range(after, len(lines)) if " 181#" in lines[n])
        frame = lines.pop(i)
        j = next(n for n in range(i, len(lines)) if " 080#" in lines[n])
        return [*lines[: j + 1], frame, *lines[j + 1 :]]

    report = replay_rig(_copy_golden("sea-rise-fir", tmp_path / "late", late))
    assert report.identical, format_rig_report(report)
    assert report.frames_identical == report.rig_frames_in_trace


def test_a_rig_that_went_silent_is_not_taken_for_the_end_of_the_recording(tmp_path):
    """The controller's frames after the last recorded rig frame are SYNCs and commands (it waited
    on ticks): what the replay's rig answers to them is compared, so a rig that stopped answering
    mid-run diverges (the past-the-end rule covers only a tail without SYNC)."""

    def silent_after(lines, n=3000):
        return [line for i, line in enumerate(lines) if i < n or not line.rstrip().endswith(" R")]

    report = replay_rig(_copy_golden("sea-rise-fir", tmp_path / "silent", silent_after))
    assert not report.identical and report.divergences[0].kind == "extra", format_rig_report(report)
    assert not any("after the recording ended" in n for n in report.notes)


def test_a_real_time_run_replays_identical_on_the_rig_side(tmp_path):
    """The rig integrates by SYNC count: a real-time run over a rig process replays identical on the
    rig side whatever the wall clock did (skipped ticks are counter jumps, held ticks are frames)."""
    out = session.run(
        resolve(None, {"duration_s": 0.5, "rate_hz": 200.0, "mode": "realtime"}), tmp_path, options=NO_PLOT
    )
    assert out.metrics["rig_mode"] == "process" and out.metrics["ticks"] > 0
    report = replay_rig(tmp_path / "trace.log")
    assert report.identical, format_rig_report(report)
    sent = sum(out.metrics["rig"]["frames_sent"].values())
    # all but the drive's own heartbeats, which in real time run on its wall-clock timer
    assert report.frames_identical + report.rig_frames_not_compared == report.rig_frames_in_trace == sent
