"""The effective configuration of a run: defaults, then the ``--config`` file, then flags.

The document has three tables: ``[run]`` (this module), ``[rig...]`` (read by :mod:`rig_sim`) and
``[controller...]`` (read by :mod:`firmware_py`). :func:`resolve` validates all of it and returns the
complete document that ``config.toml`` stores, so ``canrig run --config DIR/config.toml`` repeats
a run exactly.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import tomli_w

from dbc.configfile import ConfigError, bind, locate, read_toml, require, to_table
from firmware_py.apps import APPS, laws_for
from firmware_py.config import ControllerSetup, controller_setup_from_doc
from rig_sim.config import RigSetup, rig_setup_from_doc

__all__ = ["RunParams", "Resolved", "resolve", "write_config", "MODES", "BUSES"]

MODES = ("lockstep",)
BUSES = ("virtual",)


@dataclass(frozen=True)
class RunParams:
    """Table ``[run]``."""

    plant: str = "sea"
    law: str = "rise-fir"
    mode: Literal["lockstep"] = "lockstep"
    bus: Literal["virtual"] = "virtual"
    #: Length of the experiment (s); ticks = round(duration_s * rate_hz).
    duration_s: float = 5.0
    #: Control rate = SYNC rate (Hz).
    rate_hz: float = 1000.0
    #: Seed of the rig's RNG (noise, parameter spread).
    seed: int = 0
    #: Start even if the controller's pre-flight check refuses (``canrig run --force``).
    force: bool = False

    def __post_init__(self) -> None:
        require(self.plant in APPS, "plant", self.plant, f"must be one of {', '.join(sorted(APPS))}")
        require(self.law in laws_for(self.plant), "law", self.law,
                f"must be one of {', '.join(laws_for(self.plant))} for plant {self.plant}")
        require(self.duration_s > 0, "duration_s", self.duration_s, "must be > 0")
        require(10.0 <= self.rate_hz <= 10000.0, "rate_hz", self.rate_hz, "must be in [10, 10000] Hz")
        require(self.seed >= 0, "seed", self.seed, "must be >= 0")

    @property
    def period_s(self) -> float:
        """Control period (s)."""
        return 1.0 / self.rate_hz

    @property
    def ticks(self) -> int:
        """Number of control ticks."""
        return max(1, round(self.duration_s * self.rate_hz))


@dataclass(frozen=True)
class Resolved:
    """A validated run: its parts and the complete document."""

    run: RunParams
    rig: RigSetup
    controller: ControllerSetup
    doc: dict[str, Any]


_TOP = ("run", "rig", "controller")


def resolve(config_file: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Resolved:
    """Merge defaults, *config_file* and *overrides* (``[run]`` keys from the command line).

    :raises ConfigError: naming file, line and key of the first invalid entry.
    """
    doc: dict[str, Any] = {}
    source = None
    if config_file is not None:
        doc, source = read_toml(config_file)
    for key in doc:
        if key not in _TOP:
            raise ConfigError(f"unknown table [{key}] (valid: {', '.join(_TOP)})",
                              file=config_file, line=locate(source, key), key=key)
        if not isinstance(doc[key], dict):
            raise ConfigError(f"{key} must be a table", file=config_file, line=locate(source, "", key), key=key)
    doc = copy.deepcopy(doc)
    run_table = doc.setdefault("run", {})
    for key, value in (overrides or {}).items():
        if value is not None:
            run_table[key] = value
    if "plant" in run_table and "law" not in run_table and run_table["plant"] in APPS:
        run_table["law"] = laws_for(run_table["plant"])[0]
    run = bind(RunParams, run_table, name="run", file=config_file, source=source)
    doc["run"] = to_table(run)
    rig = rig_setup_from_doc(doc, file=config_file, source=source)
    ctrl = controller_setup_from_doc(doc, file=config_file, source=source)
    full = {"run": to_table(run)}
    full.update(rig.to_doc())
    full.update(ctrl.to_doc())
    return Resolved(run=run, rig=rig, controller=ctrl, doc=full)


def write_config(doc: dict[str, Any], path: str | Path) -> None:
    """Write *doc* as TOML (the run folder's ``config.toml``)."""
    header = ("# canrig effective configuration: `canrig run --config <this file>` repeats the run.\n"
              "# Flags given with --config override these values.\n")
    Path(path).write_text(header + tomli_w.dumps(doc), encoding="utf-8")
