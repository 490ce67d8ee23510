"""Long runs in bounded memory: samples streamed to disk, metrics and plot made from the stream,
real-time statistics in fixed-width histograms. (Peak memory itself is measured, not asserted:
docs/performance.md.)"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from canrig.firmware_py.stats import Histogram, percentile
from canrig.tools.run import metrics as metrics_module
from canrig.tools.run.metrics import joint_metrics
from canrig.tools.run.samples import SampleStream


def test_the_stream_gives_back_every_row_bit_for_bit(tmp_path):
    rng = random.Random(1)
    cols = ("t_s", "a", "b")
    rows = [(k / 1000, rng.gauss(0, 1), float(k % 7)) for k in range(10_001)]
    s = SampleStream(tmp_path / ".s.f64", cols, chunk_rows=333)
    for r in rows:
        s.append(r)
    assert len(s) == len(rows)
    assert [tuple(r) for r in s] == rows
    assert np.array_equal(np.asarray(s), np.asarray(rows))
    s.write_csv(tmp_path / "samples.csv")
    text = (tmp_path / "samples.csv").read_text().splitlines()
    assert text[0] == "t_s,a,b" and text[1] == ",".join(f"{v:.10g}" for v in rows[0]) and len(text) == len(rows) + 1
    path = s.path
    del s
    assert not path.exists()  # the spill file goes with the stream


def test_metrics_from_chunks_equal_the_one_pass_metrics(sea_run, monkeypatch):
    res = sea_run.result
    rows = np.asarray(res.rows)
    joint = _joint(sea_run)
    whole = joint_metrics(res.columns, [tuple(r) for r in rows], joint)
    assert whole == sea_run.metrics["joints"][0]  # the streamed run's metrics: one chunk, identical
    monkeypatch.setattr(metrics_module, "CHUNK_ROWS", 377)  # many chunks, boundaries everywhere
    chunked = joint_metrics(res.columns, res.rows, joint)
    for key, value in whole.items():
        if isinstance(value, float) and key.startswith("rms"):
            assert chunked[key] == pytest.approx(value, rel=1e-12), key  # sums added in another order
        else:
            assert chunked[key] == value, key


def _joint(run):
    from canrig.firmware_py.config import build_app
    from canrig.tools.run.config import resolve

    return build_app(resolve(run.out_dir / "config.toml").controller).joints[0]


def test_long_runs_plot_an_envelope(tmp_path):
    from canrig.tools.run import plots

    cols = ("t_s", "x")
    s = SampleStream(tmp_path / ".s.f64", cols)
    n = plots.MAX_POINTS * 3 + 17
    for k in range(n):
        s.append((k * 1e-3, math.sin(k * 1e-3) + (5.0 if k == 123_457 else 0.0)))
    env = plots._table(cols, s)
    assert len(env) <= plots.MAX_POINTS + 4
    assert env[:, 1].max() == pytest.approx(5.0 + math.sin(123.457))  # the spike survives decimation
    assert env[0, 0] == 0.0 and env[-1, 0] <= (n - 1) * 1e-3


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_histogram_percentiles_are_exact_to_the_bin_width(seed):
    rng = random.Random(seed)
    values = [rng.lognormvariate(math.log(300e-6), 0.6) for _ in range(20_000)]
    values += [0.0, 1e-9, 0.015, 0.5, 12.0]  # first bin, coarse tier, overflow
    h = Histogram()
    for v in values:
        h.add(v)
    exact = sorted(values)
    for q in (0.5, 0.9, 0.99, 0.999):
        e = percentile(exact, q)
        got = h.percentile(q)
        width = Histogram.fine_s if e < Histogram.split_s else Histogram.coarse_s
        assert e <= got + 1e-15 and got - e <= width + 1e-15, q
    s = h.summary_us()
    assert s["n"] == len(values) and s["max"] == max(values) * 1e6
    assert Histogram().summary_us() == {"p50": None, "p99": None, "p999": None, "max": None, "n": 0}
