"""One registry for every law (firmware_py/laws/registry.py): canrig's own laws are entry points
of canrig.laws like any package's; a law from a file is checked against the protocol and its
source is hashed; errors are one line naming the spec (the loader itself: tests/test_plugins.py)."""

from __future__ import annotations

import hashlib

import pytest

from canrig.firmware_py.apps import APPS, default_law
from canrig.firmware_py.laws.registry import LAW_GROUP, law_tables, laws_for, load_law, source_sha256
from canrig.firmware_py.plan.references import load_reference
from canrig.runtime.plugins import PluginError, names

PAPER_A = ("esc", "identify", "ogc", "rise", "rise-fir", "rise-zvdd", "sgc")
PAPER_B = ("atan", "linear", "tanh")


def test_canrig_registers_its_own_laws_by_entry_point():
    registered = names(LAW_GROUP)
    assert set(PAPER_A + PAPER_B) <= set(registered)
    assert load_law("rise-fir").__module__ == "canrig.firmware_py.laws.paper_a"
    assert load_law("atan").__module__ == "canrig.firmware_py.laws.paper_b"
    assert "paper-b" in names("canrig.references")
    assert load_reference("paper-b").__module__ == "canrig.firmware_py.plan.references"


def test_laws_for_a_plant_come_from_the_registry_and_the_default_is_registered():
    assert set(PAPER_A) <= set(laws_for("sea")) and not set(PAPER_B) & set(laws_for("sea"))
    assert set(PAPER_B) <= set(laws_for("arm2")) and not set(PAPER_A) & set(laws_for("arm2"))
    for plant in APPS:
        assert default_law(plant) in laws_for(plant)


def test_the_papers_laws_keep_their_tables():
    assert law_tables(load_law("rise-fir")) == {"rise": load_law("rise-fir").tables["rise"]}
    assert set(law_tables(load_law("atan"))) == {"pseudo_velocity", "atan"}


def test_a_law_from_a_file_and_its_source_hash(tmp_path):
    f = tmp_path / "my_law.py"
    f.write_text(
        "from dataclasses import dataclass\n@dataclass(frozen=True)\nclass P:\n    kp: float = 1.0\n"
        "class PD:\n    Params = P\n    def __init__(self, p, t): pass\n    def reset(self): pass\n"
        "    def update(self, x): return 0.0\n"
    )
    cls = load_law(f"{f}:PD")
    assert law_tables(cls) == {"law": cls.Params}
    assert source_sha256(cls) == hashlib.sha256(f.read_bytes()).hexdigest()


@pytest.mark.parametrize(
    "body,needle",
    [
        ("class PD:\n    def reset(self): pass\n", "class PD has no 'update'"),
        ("class PD:\n    Params = 3\n    def reset(self): pass\n    def update(self, x): return 0\n", "Params must be"),
    ],
)
def test_a_class_that_is_not_a_law_is_refused(tmp_path, body, needle):
    f = tmp_path / "law.py"
    f.write_text(body)
    with pytest.raises(PluginError) as exc:
        load_law(f"{f}:PD")
    assert "\n" not in str(exc.value) and needle in str(exc.value) and f"{f}:PD" in str(exc.value)


def test_an_unknown_name_lists_the_registered_laws():
    with pytest.raises(PluginError, match=r"law 'pid': no such name in entry-point group canrig\.laws .*rise-fir"):
        load_law("pid")


class _Fixed:
    """A law that returns what it is told (for the guard's checks)."""

    log_columns = ("a", "b")

    def __init__(self, out, row=(1.0, 2.0)):
        self.out, self.row = out, row

    def reset(self):
        pass

    def update(self, x):
        return self.out

    def log_row(self):
        return self.row


@pytest.mark.parametrize(
    "out,needle",
    [
        ([1.0], "returned [1.0], not 2 torques in Nm (one per joint)"),
        (3.0, "returned 3.0, not 2 torques"),
        ([1.0, "x"], "not 2 torques"),
        ([1.0, float("nan")], "returned nan for joint 2 (not finite)"),
        ([float("-inf"), 1.0], "returned -inf for joint 1 (not finite)"),
    ],
)
def test_the_guard_refuses_anything_but_one_finite_torque_per_joint(out, needle):
    from canrig.firmware_py.laws.guard import LawError, LawGuard

    with pytest.raises(LawError) as exc:
        LawGuard(_Fixed(out), "my.py:Arm", 2).vector(7, None)
    assert str(exc.value).startswith("law my.py:Arm at tick 7: update() ") and needle in str(exc.value)


def test_the_guard_passes_good_torques_and_checks_log_rows():
    from canrig.firmware_py.laws.guard import LawError, LawGuard

    g = LawGuard(_Fixed((1, 2.5)), "my.py:Arm", 2)
    assert g.vector(0, None) == [1.0, 2.5] and g.log_columns == ("a", "b") and g.log_row() == (1.0, 2.0)
    # finite torques whose sum overflows to inf are still finite torques (the limiter clamps them)
    assert LawGuard(_Fixed((1e308, 1e308)), "my.py:Arm", 2).vector(0, None) == [1e308, 1e308]
    assert LawGuard(_Fixed(4), "s", 1).scalar(0, None) == 4.0
    with pytest.raises(LawError, match="returned 'x', not a torque in Nm"):
        LawGuard(_Fixed("x"), "s", 1).scalar(0, None)
    with pytest.raises(LawError, match=r"log_row\(\) gave 1 values for 2 log_columns"):
        LawGuard(_Fixed(1.0, row=(1.0,)), "s", 1).log_row()
