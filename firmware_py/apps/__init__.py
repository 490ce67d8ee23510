"""Controller applications by plant. Laws are not listed here: every law, the papers' included,
comes from one registry (:mod:`canrig.firmware_py.laws.registry`)."""

from __future__ import annotations

from canrig.firmware_py.apps.arm2 import Arm2App, Arm2Task
from canrig.firmware_py.apps.base import App, JointSpec
from canrig.firmware_py.apps.sea import SeaApp, SeaTask

__all__ = ["APPS", "App", "JointSpec", "default_law"]

#: plant -> (application class, ``[controller.<plant>]`` dataclass)
APPS: dict[str, tuple[type[SeaApp] | type[Arm2App], type]] = {
    "sea": (SeaApp, SeaTask),
    "arm2": (Arm2App, Arm2Task),
}


def default_law(plant: str) -> str:
    """The law of *plant* when ``run.law`` is not given (``""`` for an unknown plant)."""
    return APPS[plant][0].default_law if plant in APPS else ""
