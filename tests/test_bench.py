"""``canrig bench``: the JSON keys, the table, the helpers. No timing is asserted."""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from dbc import load_database
from dbc.codec import get_codec
from tools.bench.codec import sample_values
from tools.bench.timing import TimingPlan, best_per_call_ns
from tools.busload import bus_load
from tools.cli.main import main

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
        assert ratio["encode"] == pytest.approx(us["cantools"]["encode"] / us["compiled"]["encode"], rel=0.01)
    assert data["bus_load_pct"] == {"sea": pytest.approx(bus_load("sea").load_pct, abs=1e-3),
                                    "arm2": pytest.approx(bus_load("arm2").load_pct, abs=1e-3)}
    assert data["bench"]["quick"] is True


def test_bench_prints_both_tables(quick_bench):
    _, out, text = quick_bench
    assert "codec: us per frame" in text and "bus load: worst case" in text
    for name in MESSAGES:
        assert f"\n{name} " in text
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
