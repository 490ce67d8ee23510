"""The commands that were ``python -m canrig.tools.X`` only are ``canrig`` subcommands too (the
aliases stay): each runs through ``canrig`` and does its job."""

from __future__ import annotations

import ast
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from canrig.tools.cli.main import main

CANRIG = [str(Path(sys.executable).with_name("canrig"))]


@pytest.mark.parametrize("command", ["faultmatrix", "stallprobe", "busserver", "memwatch"])
def test_each_has_a_help_that_explains(command, capsys):
    with pytest.raises(SystemExit) as ended:
        main([command, "--help"])
    assert ended.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: canrig {command}") and "exit status" in out.lower()


def test_faultmatrix_runs_a_chosen_case(capsys):
    assert main(["faultmatrix", "--fault", "corrupt=0.01@ENCODERS_1", "--duration", "0.5"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| `")]
    assert len(rows) == 1 and "corrupt=0.01@ENCODERS_1" in rows[0] and "tolerated: completed" in rows[0]


def test_faultmatrix_refuses_a_case_it_does_not_have(capsys):
    with pytest.raises(SystemExit) as ended:
        main(["faultmatrix", "--fault", "drop=0.5"])
    assert ended.value.code == 2 and "invalid choice" in capsys.readouterr().err


def test_stallprobe_reports_every_cpu(capsys):
    assert main(["stallprobe", "--duration", "0.2"]) == 0
    out = capsys.readouterr().out
    assert out.count("  cpu") >= 1 and "steal" in out


def test_memwatch_passes_the_exit_status_on(capsys):
    code = "import sys; sys.exit(3)"
    assert main(["memwatch", "--", sys.executable, "-c", code]) == 3
    assert "peak resident memory" in capsys.readouterr().err
    assert main(["memwatch"]) == 2


def test_busserver_serves_until_sigterm():
    proc = subprocess.Popen(
        [*CANRIG, "busserver"],
        stdout=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert proc.stdout is not None
        url = proc.stdout.readline().strip()
        assert url.startswith("ws://127.0.0.1:") and url.endswith("/")
        import can

        with can.Bus(interface="remote", channel=url) as bus:
            bus.send(can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False))
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(20) == 0


def test_each_subcommand_is_defined_by_the_module_named_for_it():
    """``canrig.tools.cli.main.SUBCOMMANDS`` maps each name to the module that registers it: a parser
    of that module alone knows exactly that subcommand, and the whole parser knows them all."""
    import argparse

    from canrig.tools.cli.main import SUBCOMMANDS, build_parser

    def names(parser):
        return list(next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices)

    assert names(build_parser()) == list(SUBCOMMANDS)
    for command in SUBCOMMANDS:
        assert names(build_parser(command)) == [command]


def test_a_subcommand_imports_only_its_own_module():
    code = (
        "import sys; from canrig.tools.cli.main import main\n"
        "try: main(['rig', '--help'])\n"
        "except SystemExit: pass\n"
        "print(sorted(m for m in sys.modules if m.startswith('canrig.tools.cli.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    loaded = ast.literal_eval(out.strip().splitlines()[-1])
    assert "canrig.tools.cli.rig" in loaded
    assert not {"canrig.tools.cli.run", "canrig.tools.cli.sweep", "canrig.tools.cli.identify"} & set(loaded)
