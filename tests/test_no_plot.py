"""``canrig run --no-plot``: the same run folder but ``plot.png``, and matplotlib never imported."""

from __future__ import annotations

import json
import subprocess
import sys

from canrig.tools.cli.main import main

RUN = ["run", "--duration", "0.3", "--quiet"]


def test_no_plot_writes_the_same_folder_but_the_plot(tmp_path, capsys):
    assert main([*RUN, "--out", str(tmp_path / "plotted")]) == 0
    assert main([*RUN, "--no-plot", "--out", str(tmp_path / "bare")]) == 0
    capsys.readouterr()
    plotted, bare = tmp_path / "plotted", tmp_path / "bare"
    assert (plotted / "plot.png").stat().st_size > 0
    assert not (bare / "plot.png").exists()
    for name in ("trace.log", "samples.csv", "config.toml"):
        assert (bare / name).read_bytes() == (plotted / name).read_bytes(), name
    a, b = (json.loads((d / "metrics.json").read_text()) for d in (plotted, bare))
    assert a["trace_digest"] == b["trace_digest"] and a["joints"] == b["joints"]


def test_a_folder_run_into_again_without_a_plot_keeps_no_older_plot(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*RUN, "--out", str(out)]) == 0
    assert (out / "plot.png").exists()
    assert main([*RUN, "--no-plot", "--out", str(out)]) == 0
    capsys.readouterr()
    assert not (out / "plot.png").exists()


def test_a_run_without_a_plot_never_imports_matplotlib(tmp_path):
    code = (
        "import sys\n"
        "from canrig.tools.cli.main import main\n"
        f"assert main({[*RUN, '--no-plot', '--out', str(tmp_path / 'run')]!r}) == 0\n"
        "assert 'matplotlib' not in sys.modules, 'a run without a plot imported matplotlib'\n"
        "assert main(['run', '--duration', '0.3', '--quiet', '--out', sys.argv[1]]) == 0\n"
        "assert 'matplotlib' in sys.modules\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "plotted")], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "plotted" / "plot.png").exists() and not (tmp_path / "run" / "plot.png").exists()
