"""``canrig bench``: the JSON keys, the table, the helpers. No timing is asserted."""

from __future__ import annotations

import contextlib
import io
import json
import os
import re

import pytest

from canrig.dbc import load_database
from canrig.dbc.busload import bus_load
from canrig.dbc.codec import get_codec
from canrig.tools.bench.codec import sample_values
from canrig.tools.bench.timing import TimingPlan, best_per_call_ns
from canrig.tools.cli.main import main

MESSAGES = [m.name for m in load_database().messages]


@pytest.fixture(scope="module")
def quick_bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["bench", "--quick", "--json", str(out)])
    return code, out, printed.getvalue()


def test_bench_writes_the_json_keys(quick_bench):
    code, out, _ = quick_bench
    assert code == 0
    data = json.loads(out.read_text())
    assert set(data["codec_speedup"]) == set(MESSAGES)
    for name, ratio in data["codec_speedup"].items():
        assert set(ratio) == {"encode", "decode"} and ratio["encode"] > 0 and ratio["decode"] > 0, name
        us = data["codec_us"][name]
        # what was measured is the codec both ends use: its strategy for this layout, every contender
        assert us["strategy"] == get_codec()[name].backend, name
        assert set(us) == {"strategy", "cantools", "compiled", "bits"}
        assert all(us[b][d] > 0 for b in ("cantools", "compiled", "bits") for d in ("encode", "decode")), name
    assert data["bus_load_pct"] == {
        "sea": pytest.approx(bus_load("sea").load_pct, abs=1e-3),
        "arm2": pytest.approx(bus_load("arm2").load_pct, abs=1e-3),
    }
    assert data["bench"]["quick"] is True


def test_bench_prints_both_tables(quick_bench):
    _, out, text = quick_bench
    assert "codec: us per frame" in text and "bus load: worst case" in text
    data = json.loads(out.read_text())
    for name in MESSAGES:
        assert f"\n{name} " in text
        # the printed row is the JSON's measurement (not another one), to the printed precision
        row = next(line for line in text.splitlines() if line.startswith(f"{name} ")).split()
        us, ratio = data["codec_us"][name], data["codec_speedup"][name]
        assert row[1] == us["strategy"]
        printed = [float(x) for x in row[2:]]
        want = [us[b]["encode"] for b in ("cantools", "compiled", "bits")] + [ratio["encode"]]
        want += [us[b]["decode"] for b in ("cantools", "compiled", "bits")] + [ratio["decode"]]
        assert printed == pytest.approx(want, abs=0.051), name
    # the footer names the slowest message per direction: its JSON speed-up is the smallest (the
    # JSON is rounded to 0.01, so a message within 0.01 of the smallest may be the one named)
    foot = re.search(r"slowest speed-up: encode ([\d.]+)x \((\w+)\), decode ([\d.]+)x \((\w+)\)", text)
    assert foot, text
    for direction, value, name in (("encode", *foot.group(1, 2)), ("decode", *foot.group(3, 4))):
        smallest = min(v[direction] for v in data["codec_speedup"].values())
        assert data["codec_speedup"][name][direction] <= smallest + 0.01, (direction, name)
        assert float(value) == pytest.approx(data["codec_speedup"][name][direction], abs=0.051)
    assert "sea       309.80   30.98" in text and "arm2      493.95   49.40" in text
    assert f"json: {out}" in text


def test_bench_refuses_a_json_path_in_a_missing_directory(tmp_path, capsys):
    assert main(["bench", "--quick", "--json", str(tmp_path / "nope" / "b.json")]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.parametrize("name", MESSAGES)
def test_sample_values_are_valid_frames(name):
    mc = get_codec()[name]
    values = sample_values(mc)
    assert mc.decode(mc.encode(values)) == values


def test_best_per_call_measures_every_contender():
    plan = TimingPlan(repeat=2, target_ns=200_000)
    got = best_per_call_ns({"a": (abs, -1), "b": (str, 5)}, plan)
    assert set(got) == {"a", "b"} and all(t > 0 for t in got.values())


def test_bench_json_has_the_lockstep_ratios_and_the_digest_check(quick_bench):
    _, out, text = quick_bench
    data = json.loads(out.read_text())
    for key in ("sea_rise_fir", "arm2_atan"):
        assert data["digest_check"][key]["ok"], data["digest_check"][key]
        assert set(data["lockstep_ticks_per_s_by_bus"][key]) == {
            "direct",
            "direct, trace in-process",
            "direct, no trace",
            "virtual",
        }
        assert data["lockstep_vs_raw_bus"][key] > 0 and data["lockstep_vs_raw_bus_cpu"][key] > 0
        # a median of paired differences: a share of the tick, which noise may push below zero
        assert -100 < data["recorder_pct_of_tick"][key] < 100
        assert -100 < data["recorder_in_process_pct_of_tick"][key] < 100
        inside = data["recorder_loop_thread_us_per_tick"][key]
        assert set(inside) == {"direct", "direct, trace in-process"} and all(v > 0 for v in inside.values())
        if os.cpu_count() and len(os.sched_getaffinity(0)) > 1:  # the default recorder used a writer process
            assert data["trace_writer_cpu_us_per_tick"][key] > 0
    assert "digest check, direct vs virtual: sea_rise_fir identical" in text


def test_bench_sweep_compares_workers_side_by_side(tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "sweep.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["bench", "--sweep", "--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data["sweep_runs_per_s"]) == {"local, 1 worker", "local, 2 workers", "dask LocalCluster, 2 workers"}
    assert all(c["identical_rows"] for c in data["sweep_scaling"]["contenders"].values())
    assert "sweep scaling" in printed.getvalue()


def test_bench_recorder_pairs_every_contender(tmp_path):
    """canrig bench --recorder: paired rounds; the figures are there and the traces agree."""
    out = tmp_path / "rec.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["bench", "--recorder", "--quick", "--rounds", "2", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    paired = data["recorder_paired"]
    assert paired["rounds"] == 2
    for key in ("sea_rise_fir", "arm2_atan"):
        assert data["digest_check"][key]["ok"]
        s = paired[key]
        assert set(s["share_pct"]) == {"in-process", "writer process"} and len(s["share_pct"]["in-process"]) == 3
        assert 0 <= s["writer_vs_in_process"]["writer_cheaper_rounds"] <= 2
        assert all(v > 0 for v in s["own_code_pct"].values())
    assert "the trace recorder's cost, paired: 2 rounds" in printed.getvalue()


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--rounds", "3"], "needs --recorder"),
        (["--recorder", "--rounds", "0"], "at least 1"),
        (["--recorder", "--sweep"], "pick one"),
    ],
)
def test_bench_recorder_flags_are_checked(argv, says, capsys):
    assert main(["bench", *argv]) == 2
    assert says in capsys.readouterr().err
