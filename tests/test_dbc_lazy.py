"""The DBC loads lazily: importing canrig reads no DBC, and a broken one is one error line (exit 2)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from canrig.dbc import DBC_PATH

PROBE = """
import sys
from pathlib import Path
import canrig.dbc
canrig.dbc.DBC_PATH = Path(sys.argv[1])  # the file every later load reads
from canrig.tools.cli.main import main   # imports every subcommand, the controller and the rig
print("imported", flush=True)
sys.exit(main(sys.argv[2:]))
"""


def _run(dbc: Path, *argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", PROBE, str(dbc), *argv], capture_output=True, text=True, timeout=120, cwd=cwd
    )


def _broken(tmp_path: Path, old: str, new: str) -> Path:
    text = DBC_PATH.read_text()
    assert old in text
    out = tmp_path / "canrig.dbc"
    out.write_text(text.replace(old, new, 1))
    return out


def test_a_dbc_syntax_error_is_one_line_naming_file_and_line(tmp_path):
    broken = _broken(tmp_path, "BO_ 385 ENCODERS_1: 8 DRIVE_1", "BO_ 385 ENCODERS_1 8 DRIVE_1")
    line = 1 + DBC_PATH.read_text().splitlines().index("BO_ 385 ENCODERS_1: 8 DRIVE_1")
    res = _run(broken, "run", "--duration", "0.05", "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert res.stdout.startswith("imported")  # importing read no DBC
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr
    assert res.stderr.startswith(f"canrig: error: {broken}:{line}: cannot load DBC:")


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (
            '15 "enable_operation" 128 "fault_reset"',
            '14 "enable_operation" 128 "fault_reset"',
            "CONTROLWORD_1.controlword",
        ),
        ('33360 "rpdo_timeout"', '33361 "rpdo_timeout"', "EMCY_1.error_code"),
    ],
)
def test_a_value_table_that_disagrees_with_cia_402_is_refused(tmp_path, old, new, expected):
    broken = _broken(tmp_path, old, new)
    res = _run(broken, "run", "--duration", "0.05", "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1
    assert f"canrig.dbc: value table of {expected} disagrees with" in res.stderr


def test_the_canonical_dbc_passes_its_vocabulary_check():
    from canrig.dbc import load_database
    from canrig.dbc.canopen import check_vocabulary

    check_vocabulary(load_database(), DBC_PATH)
