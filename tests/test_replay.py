"""``canrig replay``: a fresh run replays identical; a changed controller diverges where it changes;
broken traces are handled as documented."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import string
import subprocess
import sys
import tomllib
from pathlib import Path

import can
import pytest
from helpers import NO_PLOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from canrig.firmware_py.encode import CommandFrames
from canrig.rig_sim.frames import RigFrames
from canrig.tools.cli.main import main
from canrig.tools.replay import replay_trace
from canrig.tools.run import session
from canrig.tools.run.config import resolve, write_config


def canrig(*args: str) -> tuple[int, str, str]:
    """``canrig ARGS`` in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A 1 s lockstep run with the default configuration."""
    out = tmp_path_factory.mktemp("short")
    return session.run(resolve(None, {"duration_s": 1.0}), out, options=NO_PLOT)


def trace_lines(run) -> list[str]:
    return (run.out_dir / "trace.log").read_text().splitlines()


def write_copy(dst: Path, run, lines: list[str], name: str = "trace.log") -> Path:
    """A trace of *lines* in *dst* with the run's config.toml beside it (no metrics.json)."""
    dst.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run.out_dir / "config.toml", dst / "config.toml")
    path = dst / name
    path.write_text("\n".join(lines) + "\n")
    return path


def changed_config(run, dst: Path, table: str, key: str, factor: float) -> Path:
    doc = tomllib.loads((run.out_dir / "config.toml").read_text())
    doc["controller"][table][key] *= factor
    path = dst / f"{table}-{key}.toml"
    write_config(doc, path)
    return path


def index_of(lines: list[str], tick: int, frame_id: str) -> int:
    """Index of the first line with *frame_id* in tick *tick* (SYNC-counted)."""
    seen = -1
    for i, line in enumerate(lines):
        fid = line.split()[2].split("#")[0]
        if fid == "080":
            seen += 1
        if seen == tick and fid == frame_id:
            return i
    raise LookupError((tick, frame_id))


# -- identical --------------------------------------------------------------------------------
def test_a_fresh_lockstep_run_replays_identical(sea_run):
    report = replay_trace(sea_run.out_dir / "trace.log")
    m = sea_run.metrics
    assert report.identical and report.exit_code == 0 and report.divergences == []
    assert report.ticks_compared == m["ticks"] == 5000
    assert report.frames_compared == report.frames_identical == sum(m["frames"]["sent"].values())
    assert report.inputs_fed == sum(m["rig"]["frames_sent"].values())
    assert report.notes == [] and report.faults == [] and report.rejected == {}


def test_cli_prints_ticks_and_frames_compared(short_run):
    code, out, err = canrig("replay", str(short_run.out_dir / "trace.log"))
    assert code == 0, err
    assert "IDENTICAL: 1000 ticks, " in out and "controller frames compared byte for byte" in out
    code, out, _ = canrig("replay", str(short_run.out_dir / "trace.log"), "--json")
    doc = json.loads(out)
    assert code == 0 and doc["result"] == "identical" and doc["divergences"] == []
    assert doc["ticks_compared"] == 1000 and doc["frames_compared"] == doc["frames_identical"] > 2000


def test_candump_l_trace_without_direction_marks_replays_identical(short_run, tmp_path):
    # what `candump -l can0` writes: "(ts) can0 ID#DATA", no T/R, absolute time stamps
    lines = []
    for line in trace_lines(short_run):
        ts, _chan, frame, _dir = line.split()
        lines.append(f"({1700000000 + float(ts[1:-1]):.6f}) can0 {frame}")
    path = write_copy(tmp_path / "candump", short_run, lines, "candump-2024-01-01_000000.log")
    report = replay_trace(path)
    assert report.identical and report.ticks_compared == 1000


# -- a changed controller ---------------------------------------------------------------------
def first_difference(a: list[can.Message], b: list[can.Message]) -> tuple[int, int]:
    """(index, tick) of the first frame where traces *a* and *b* differ."""
    tick = -1
    for i, (x, y) in enumerate(zip(a, b)):
        if x.arbitration_id == 0x080:
            tick += 1
        if (x.arbitration_id, bytes(x.data)) != (y.arbitration_id, bytes(y.data)):
            return i, tick
    raise AssertionError("the traces do not differ")


@pytest.mark.parametrize("key", ["l1", "l2", "alpha", "beta"])
def test_a_one_percent_gain_change_diverges_at_the_tick_where_a_real_run_first_differs(short_run, tmp_path, key):
    cfg = changed_config(short_run, tmp_path, "rise", key, 1.01)
    report = replay_trace(short_run.out_dir / "trace.log", cfg)
    assert report.exit_code == 1 and len(report.divergences) == 1
    d = report.divergences[0]
    assert d.kind == "changed" and d.expected.msg.arbitration_id == 0x201
    # cross-check against the closed loop: run the changed controller against the rig; up to its
    # first differing frame both runs saw the same rig frames, so that frame is the replay's
    changed = session.run(resolve(cfg), tmp_path / "changed", options=NO_PLOT)
    ref = list(can.LogReader(str(short_run.out_dir / "trace.log")))
    new = list(can.LogReader(str(changed.out_dir / "trace.log")))
    i, tick = first_difference(ref, new)
    assert d.expected_tick == d.tick == tick
    assert bytes(d.expected.msg.data) == bytes(ref[i].data)
    assert bytes(d.produced.data) == bytes(new[i].data)
    assert report.frames_identical == sum(1 for m in ref[:i] if m.arbitration_id in CommandFrames((1,)).tx_ids)


def test_divergence_report_shows_tick_time_message_bytes_and_signals(short_run, tmp_path):
    cfg = changed_config(short_run, tmp_path, "rise", "l2", 1.01)
    code, out, _ = canrig("replay", str(short_run.out_dir / "trace.log"), "--config", str(cfg))
    assert code == 1
    lines = out.splitlines()
    assert (
        lines[1].startswith("DIVERGED at tick ") and "(t = 0.0" in lines[1] and "TORQUE_COMMAND_1 differs" in lines[1]
    )
    assert lines[2].lstrip().startswith("recorded  201#") and "target_torque=" in lines[2] and "crc=0x" in lines[2]
    assert "trace.log:" in lines[2]
    assert lines[3].lstrip().startswith("produced  201#") and "target_torque=" in lines[3]


def test_all_lists_every_divergence_and_json_has_them(short_run, tmp_path):
    cfg = changed_config(short_run, tmp_path, "rise", "l2", 1.01)
    first = replay_trace(short_run.out_dir / "trace.log", cfg)
    every = replay_trace(short_run.out_dir / "trace.log", cfg, all_divergences=True)
    assert len(every.divergences) > 1 and every.exit_code == 1
    assert every.divergences[0].expected.line == first.divergences[0].expected.line
    assert all(d.kind == "changed" for d in every.divergences)
    ticks = [d.tick for d in every.divergences]
    assert ticks == sorted(ticks) and every.ticks_compared == 1000
    code, out, _ = canrig(
        "replay", str(short_run.out_dir / "trace.log"), "--config", str(cfg), "--all-divergences", "--json"
    )
    doc = json.loads(out)
    assert code == 1 and doc["result"] == "diverged" and len(doc["divergences"]) == len(every.divergences)
    d0 = doc["divergences"][0]
    assert d0["tick"] == first.divergences[0].tick and d0["message"] == "TORQUE_COMMAND_1"
    assert d0["expected"]["frame"].startswith("201#") and "target_torque" in d0["expected"]["signals"]


def test_a_missing_and_an_extra_controller_frame(short_run, tmp_path):
    lines = trace_lines(short_run)
    hb = index_of(lines, 100, "77F")
    without = write_copy(tmp_path / "a", short_run, lines[:hb] + lines[hb + 1 :])
    d = replay_trace(without).divergences
    assert [(x.kind, x.tick, x.produced.arbitration_id) for x in d] == [("extra", 100, 0x77F)]
    cmd = index_of(lines, 201, "201")  # a tick without a heartbeat after the command
    doubled = write_copy(tmp_path / "b", short_run, [*lines[: cmd + 1], lines[cmd], *lines[cmd + 1 :]])
    d = replay_trace(doubled).divergences
    assert [(x.kind, x.expected_tick, x.expected.line) for x in d] == [("missing", 201, cmd + 2)]


def test_a_recorded_watchdog_fault_replays_identically(short_run, tmp_path):
    # the rig stops answering at tick 300: the controller holds its last command for 2 ticks
    # (hold_ticks), faults on the 3rd, commands zero torque and shuts the drive down
    from canrig.dbc.codec import get_codec
    from canrig.dbc.e2e import sync_counter

    lines = trace_lines(short_run)
    sync = index_of(lines, 300, "080")
    last = lines[index_of(lines, 299, "201")].split()[2].split("#")[1]
    held = get_codec()["TORQUE_COMMAND_1"].decode(bytes.fromhex(last))[0]
    tx = CommandFrames((1,))

    def line(t, msg, d="T"):
        return f"({t:.6f}) canrig {msg.arbitration_id:03X}#{msg.data.hex().upper()} {d}"

    c300, c301, c302 = sync_counter(300), sync_counter(301), sync_counter(302)
    tail = [
        line(0.3001, tx.torque(1, held, c300)),
        line(0.3002, tx.heartbeat(5)),
        line(0.301, tx.sync(c301)),
        line(0.3011, tx.torque(1, held, c301)),
        line(0.302, tx.sync(c302)),
        line(0.3021, tx.torque(1, 0.0, c302)),
        line(0.3022, tx.controlword(1, 6, c302)),
        line(0.3023, RigFrames((1,)).status(1, 0x0231, 0.0, 0, c302), "R"),
    ]
    report = replay_trace(write_copy(tmp_path, short_run, lines[: sync + 1] + tail))
    assert report.identical, report.divergences
    assert [f.reason for f in report.faults] == ["feedback_lost"] and report.ticks_compared == 303


def test_a_trace_cut_short_is_compared_up_to_its_end(short_run, tmp_path):
    lines = trace_lines(short_run)
    report = replay_trace(write_copy(tmp_path, short_run, lines[: index_of(lines, 500, "181") + 1]))
    assert report.identical and report.ticks_compared == 501
    assert any("the trace ends during tick 500" in n for n in report.notes)


def test_a_trace_shorter_than_its_metrics_say_is_not_complete(short_run, tmp_path):
    lines = trace_lines(short_run)
    path = write_copy(tmp_path, short_run, lines[:-3])
    shutil.copyfile(short_run.out_dir / "metrics.json", tmp_path / "metrics.json")
    report = replay_trace(path)
    assert any("not the whole recorded run" in n for n in report.notes)
    assert any("digest differs" in n for n in report.notes)


# -- broken traces ----------------------------------------------------------------------------
def test_an_unknown_id_is_counted_and_ignored(short_run, tmp_path):
    lines = trace_lines(short_run)
    i = index_of(lines, 400, "181")
    path = write_copy(tmp_path, short_run, [*lines[:i], "(0.400001) canrig 123#DEADBEEF R", *lines[i:]])
    report = replay_trace(path)
    assert report.identical and dict(report.unknown_ids) == {"0x123": 1}
    code, out, _ = canrig("replay", str(path))
    assert code == 0 and "0x123 x1" in out


def test_a_wrong_dlc_on_a_periodic_status_is_rejected_and_changes_nothing(short_run, tmp_path):
    lines = trace_lines(short_run)
    i = index_of(lines, 500, "281")
    lines[i] = lines[i][:-4] + " R"  # drop the last byte (the CRC): 7 bytes instead of 8
    report = replay_trace(write_copy(tmp_path, short_run, lines))
    assert report.identical and report.rejected == {"dlc": 1}


def test_a_wrong_dlc_on_an_encoder_frame_is_rejected_and_the_command_held(short_run, tmp_path):
    lines = trace_lines(short_run)
    i = index_of(lines, 600, "181")
    lines[i] = lines[i][:-4] + " R"
    report = replay_trace(write_copy(tmp_path, short_run, lines))
    # the controller rejects and counts it, holds its last command for that tick (no fault), and
    # from there its commands differ from the recorded ones
    assert report.exit_code == 1 and report.rejected == {"dlc": 1} and report.faults == []
    d = report.divergences[0]
    assert d.tick >= 600 and d.expected.msg.arbitration_id == 0x201 and d.produced.arbitration_id == 0x201


def test_a_wrong_dlc_on_a_recorded_command_is_a_divergence(short_run, tmp_path):
    lines = trace_lines(short_run)
    i = index_of(lines, 700, "201")
    lines[i] = lines[i][:-4] + " T"
    code, out, _ = canrig("replay", str(write_copy(tmp_path, short_run, lines)))
    assert code == 1 and "DIVERGED at tick 700" in out and "cannot decode: TORQUE_COMMAND_1 needs 4 bytes" in out


def test_a_truncated_line_exits_2_naming_file_and_line_without_a_traceback(short_run, tmp_path):
    lines = trace_lines(short_run)
    lines[41] = lines[41][:20]
    path = write_copy(tmp_path, short_run, lines)
    res = subprocess.run(
        [sys.executable, "-m", "canrig.tools.cli.main", "replay", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.startswith(f"canrig: error: {path}:42: ") and res.stderr.count("\n") == 1
    assert "Traceback" not in res.stderr
    code, out, _ = canrig("replay", str(path), "--json")
    assert code == 2 and json.loads(out)["result"] == "unreadable" and f"{path}:42:" in json.loads(out)["error"]


def test_no_config_beside_the_trace_exits_2(short_run, tmp_path):
    path = tmp_path / "trace.log"
    shutil.copyfile(short_run.out_dir / "trace.log", path)
    code, _, err = canrig("replay", str(path))
    assert code == 2 and "no config.toml beside the trace" in err and "--config" in err


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A 50-tick run, its trace lines and a folder for variants of it."""
    out = tmp_path_factory.mktemp("tiny")
    run = session.run(resolve(None, {"duration_s": 0.05}), out, options=NO_PLOT)
    return run, trace_lines(run), tmp_path_factory.mktemp("variants")


_counter = iter(range(10**9))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_garbage_anywhere_never_raises(tiny, data):
    run, lines, root = tiny
    pos = data.draw(st.integers(0, len(lines)))
    junk = data.draw(
        st.one_of(
            st.text(alphabet=string.printable.translate({ord(c): None for c in "\n\r\x0b\x0c"}), max_size=50),
            st.builds(
                lambda i, d: f"(0.01) canrig {i:03X}#{d.hex().upper()}", st.integers(0, 0x7FF), st.binary(max_size=8)
            ),
            st.just(lines[min(pos, len(lines) - 1)][: data.draw(st.integers(0, 30))]),
        )
    )
    path = write_copy(root / str(next(_counter)), run, [*lines[:pos], junk, *lines[pos:]])
    code, out, err = canrig("replay", str(path))
    assert code in (0, 1, 2)
    if code == 2:
        assert err.startswith(f"canrig: error: {path}:{pos + 1}: ") and err.count("\n") == 1
    else:
        assert out.splitlines()[1].startswith(("IDENTICAL", "DIVERGED"))


@pytest.mark.parametrize(
    "topology",
    [{"rig": "inproc", "bus": "virtual"}, {"rig": "process", "bus": "remote"}],
    ids=["inproc-virtual", "process-remote"],
)
def test_a_short_real_time_run_replays_identical(tmp_path, topology):
    """A real-time run (wall-clock deadlines, wall-time stamps) replays identical, whatever deadlines
    it missed on this machine (tests/test_replay_realtime.py forces misses)."""
    out = session.run(
        resolve(None, {"duration_s": 1.0, "rate_hz": 200.0, "mode": "realtime", **topology}),
        tmp_path / "rt",
        options=NO_PLOT,
    )
    m = out.metrics
    report = replay_trace(out.out_dir / "trace.log")
    assert report.identical, report.divergences[:1]
    assert report.ticks_compared == report.ticks_in_trace and report.frames_compared == sum(
        m["frames"]["sent"].values()
    )
