"""The controller's side of a plug-in plant, resolved where both sides may be imported (the tools).

The controller never imports a plant (:mod:`canrig.firmware_py` reads only ``[run]`` and
``[controller...]``), so for a plant that is not one of the papers' (``run.plant =
"examples/pendulum.py:Pendulum"``) the effective configuration carries what the controller needs
of it, all the DBC contract allows:

- ``run.application``: the application of the plant's feedback kind (``encoders`` -> ``sea``,
  ``joint_position`` -> ``arm2``), which :func:`canrig.tools.run.config.resolve` finds from the
  plant's ``feedback_role`` and ``node_ids`` unless the configuration names it; a named one must
  report the plant's feedback (checked here);
- the application's encoder scaling, from the plant's built encoders (``[rig.plant]``): for
  ``sea``, ``[controller.sea]`` ``motor_counts_per_rev``, ``link_counts_per_rev`` and
  ``link_encoder`` (``false`` when the drive has the motor encoder only: the link is then the
  motor, see :class:`~canrig.firmware_py.apps.sea.SeaTask`); for ``arm2``, ``[controller.arm2]``
  ``counts_per_rev``. A value the configuration gives must agree with the plant's.

``config.toml`` stores the result, so ``python -m canrig.firmware_py --config config.toml`` (the
controller alone, hardware in the loop) runs the plant without reading it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from canrig.dbc.canopen import FEEDBACK_LAYOUTS
from canrig.firmware_py.apps import APPS
from canrig.rig_sim.config import RigSetup
from canrig.rig_sim.plants import make_plant, plant_class
from canrig.runtime.configfile import ConfigError, locate

__all__ = ["controller_scaling"]


def controller_scaling(doc: dict[str, Any], rig: RigSetup, file: str | Path | None, source: str | None) -> None:
    """Check ``doc["run"]["application"]`` against the plug-in plant's feedback role and write the
    plant's encoder scaling into ``doc["controller"][application]`` (in place).

    :raises ConfigError: for an application that does not report the plant's feedback, or a
        configured value that differs from the plant's, naming the key.
    """
    app = doc["run"].get("application", "")
    if not app or rig.plant in APPS:
        return
    cls: Any = plant_class(rig.plant)  # the protocol's properties are class attributes of a plant
    role: str = cls.feedback_role
    if APPS[app][0].feedback_role != role:
        raise ConfigError(
            f"run.application = {app!r}: plant {rig.plant} reports feedback role {role!r}, whose application is "
            f"{FEEDBACK_LAYOUTS[role]!r}",
            file=file,
            line=locate(source, "run", "application"),
            key="run.application",
        )
    encoders = make_plant(rig.plant, rig.plant_params).encoders
    values: dict[str, Any]
    if app == "sea":
        motor, *load = encoders[0]
        values = {"motor_counts_per_rev": motor.counts_per_rev, "link_encoder": bool(load)}
        if load:
            values["link_counts_per_rev"] = load[0].counts_per_rev
    else:
        counts = {enc[0].counts_per_rev for enc in encoders}
        if len(counts) != 1:
            raise ConfigError(
                f"run.plant = {rig.plant!r}: its joints' encoders count {sorted(counts)} per turn; the arm2 "
                "application takes one counts_per_rev for every joint",
                file=file,
                line=locate(source, "run", "plant"),
                key="run.plant",
            )
        values = {"counts_per_rev": counts.pop()}
    table = doc.setdefault("controller", {}).setdefault(app, {})
    for key, value in values.items():
        if key in table and table[key] != value:
            raise ConfigError(
                f"controller.{app}.{key} = {table[key]!r}: plant {rig.plant} reports {value!r} (canrig writes this "
                "key from the plant's encoders; remove it)",
                file=file,
                line=locate(source, f"controller.{app}", key),
                key=f"controller.{app}.{key}",
            )
        table[key] = value
