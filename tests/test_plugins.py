"""The plug-in loader: a class from ``FILE.py:CLASS``, ``module:CLASS`` or an entry-point name, and one
line naming the spec for everything that can go wrong."""

from __future__ import annotations

import sys
import textwrap

import pytest

from canrig.runtime.errors import CanrigError, PluginError
from canrig.runtime.plugins import is_file_spec, load, names

GROUP = "canrig.plants"


def _write(path, text):
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_a_file_spec_loads_its_class_once_under_a_stable_module_name(tmp_path, monkeypatch):
    _write(
        tmp_path / "my_plant.py",
        """
        from dataclasses import dataclass

        @dataclass(frozen=True)
        class Params:
            gain: float = 2.0

        class Mine:
            Params = Params
        """,
    )
    monkeypatch.chdir(tmp_path)
    cls = load("my_plant.py:Mine", GROUP)
    assert cls.__name__ == "Mine" and cls.Params().gain == 2.0
    assert load(f"{tmp_path}/my_plant.py:Mine", GROUP) is cls  # relative and absolute: the same file
    assert cls.__module__.startswith("canrig_plugin_my_plant_") and sys.modules[cls.__module__].Mine is cls
    assert is_file_spec("my_plant.py:Mine") and not is_file_spec("pkg.mod:Mine") and not is_file_spec("sea")


def test_a_module_spec_imports_the_module_and_follows_a_dotted_class(tmp_path, monkeypatch):
    pkg = tmp_path / "userpkg_plugins_test"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    _write(pkg / "plants.py", "class Outer:\n    class Inner:\n        pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert load("userpkg_plugins_test.plants:Outer.Inner", GROUP).__qualname__ == "Outer.Inner"


def test_a_plain_name_comes_from_the_entry_point_group():
    assert {"sea", "arm2"} <= set(names(GROUP))
    from canrig.rig_sim.plants.sea import SeaPlant

    assert load("sea", GROUP) is SeaPlant


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("missing.py:X", "plant 'missing.py:X': no file missing.py"),
        ("bad.py:X", "plant 'bad.py:X': importing bad.py failed: SyntaxError"),
        ("raises.py:X", "plant 'raises.py:X': importing raises.py failed: RuntimeError: no torque today"),
        ("good.py:Nope", "plant 'good.py:Nope': good.py has no class 'Nope'"),
        ("good.py:VALUE", "plant 'good.py:VALUE': 3 is not a class"),
        ("good.py:Good", "plant 'good.py:Good': class Good has no 'derivatives' (the plant protocol needs it)"),
        ("no_such_pkg_xyz.mod:X", "plant 'no_such_pkg_xyz.mod:X': no module named 'no_such_pkg_xyz'"),
        ("json:Nope", "plant 'json:Nope': json has no class 'Nope'"),
        ("pendulum2", "plant 'pendulum2': no such name in entry-point group canrig.plants (registered: "),
        (":X", "plant ':X': expected FILE.py:CLASS, module:CLASS or a name registered in canrig.plants"),
        ("good.py:", "plant 'good.py:': expected FILE.py:CLASS"),
    ],
)
def test_every_failure_is_one_line_naming_the_spec(tmp_path, monkeypatch, spec, expected):
    _write(tmp_path / "bad.py", "def broken(:\n")
    _write(tmp_path / "raises.py", "raise RuntimeError('no torque today')\n")
    _write(tmp_path / "good.py", "VALUE = 3\n\nclass Good:\n    node_ids = (1,)\n")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(PluginError) as err:
        load(spec, GROUP, kind="plant", members=("node_ids", "derivatives"))
    text = str(err.value)
    assert text.startswith(expected) and "\n" not in text
    assert isinstance(err.value, CanrigError) and err.value.exit_code == 2


def test_a_file_that_failed_to_import_is_not_left_half_imported(tmp_path, monkeypatch):
    path = _write(tmp_path / "flaky.py", "raise ValueError('first try')\n")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(PluginError):
        load("flaky.py:Fixed", GROUP)
    _write(path, "class Fixed:\n    pass\n")
    assert load("flaky.py:Fixed", GROUP).__name__ == "Fixed"
