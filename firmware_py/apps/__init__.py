"""Controller applications by plant, and the laws each one offers."""

from __future__ import annotations

from canrig.firmware_py.apps.arm2 import ARM2_LAWS, Arm2App, Arm2Task
from canrig.firmware_py.apps.base import App, JointSpec
from canrig.firmware_py.apps.sea import SEA_LAWS, SeaApp, SeaTask

__all__ = ["APPS", "App", "JointSpec", "laws_for"]

#: plant -> (application class, ``[controller.<plant>]`` dataclass, law -> tables)
APPS: dict[str, tuple[type, type, dict[str, dict[str, type]]]] = {
    "sea": (SeaApp, SeaTask, SEA_LAWS),
    "arm2": (Arm2App, Arm2Task, ARM2_LAWS),
}


def laws_for(plant: str) -> tuple[str, ...]:
    """Law names available for *plant* (empty for an unknown plant)."""
    return tuple(APPS[plant][2]) if plant in APPS else ()
