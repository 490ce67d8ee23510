"""The effective configuration of a run: defaults, then the ``--config`` file, then flags.

The document has three tables: ``[run]`` (this module), ``[rig...]`` (read by :mod:`rig_sim`) and
``[controller...]`` (read by :mod:`firmware_py`). :func:`resolve` validates all of it and returns the
complete document that ``config.toml`` stores, so ``canrig run --config DIR/config.toml`` repeats
a run exactly.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import tomli_w

from canrig.firmware_py.apps import APPS, default_law
from canrig.firmware_py.config import ControllerSetup, controller_setup_from_doc
from canrig.firmware_py.laws.registry import source_file, source_sha256
from canrig.rig_sim.config import RigSetup, rig_setup_from_doc
from canrig.runtime.configfile import ConfigError, ParamError, bind, locate, read_toml, require, to_table
from canrig.runtime.faultbus import parse_fault
from canrig.tools.run.plugin_plant import controller_scaling

__all__ = ["BUSES", "MODES", "Resolved", "RunParams", "resolve", "resolve_doc", "write_config"]

#: ``lockstep``: SYNC k+1 as soon as command k is out; ``realtime``: SYNC k at t0 + k period.
MODES = ("lockstep", "realtime")
#: ``direct``: canrig's lean in-process bus (python-can interface ``canrig_direct``, no copy; the
#: default with an in-process rig); ``virtual``: python-can's in-process bus; ``remote``: a
#: python-can-remote server started on 127.0.0.1 for the run; ``external``: a bus given by
#: ``interface``/``channel`` (or python-can's own configuration), e.g. socketcan/vcan0, or
#: remote/ws://127.0.0.1:PORT/ of a running server. Every transport gives the same trace.
BUSES = ("direct", "virtual", "remote", "external")
#: The in-process buses (the rig must be ``inproc`` on them).
_IN_PROCESS = ("direct", "virtual")
#: ``inproc``: the rig in this process; ``process``: the rig as a child process; ``none``: no rig
#: (something else answers on the bus: another rig process, a real drive).
RIGS = ("inproc", "process", "none")


@dataclass(frozen=True)
class RunParams:
    """Table ``[run]``."""

    #: The plant the rig simulates: ``sea`` (paper A's series elastic actuator) or ``arm2``
    #: (paper B's two-link arm).
    plant: str = "sea"
    #: The control law: a registered name (``canrig.laws``: paper A's ``rise-fir``, ``rise-zvdd``,
    #: ``rise``, ``sgc``, ``ogc``, ``esc``, ``identify``; paper B's ``atan``, ``tanh``, ``linear``),
    #: ``FILE.py:CLASS`` or ``MODULE:CLASS`` (docs/running.md, "Your own law"); the plant's default
    #: law (``rise-fir``, ``atan``) when only ``plant`` is given.
    law: str = "rise-fir"
    #: SEA: where the law's motor reference comes from: ``fir``, ``zvdd``, ``step`` (the base
    #: trajectory, shaped or bare), ``none`` (the set point theta_f), ``excitation``; ``""``: the
    #: law's own (paper A's laws name theirs), else ``fir``. Not for the arm.
    planner: str = ""
    #: A reference plug-in (``FILE.py:CLASS``, ``MODULE:CLASS`` or a name in
    #: ``canrig.references``): the arm's joint references (``""``: ``paper-b``), or the SEA's link
    #: reference instead of a planner.
    reference: str = ""
    #: For a plant that is not one of the papers' (a plug-in the rig loads): the controller's
    #: application whose feedback it reports, ``sea`` (motor and load encoder) or ``arm2`` (joint
    #: positions); its ``[controller.<application>]`` table is the controller's side of the plant.
    #: ``canrig run`` fills it from the plant's feedback role, and the application's encoder keys
    #: from the plant's encoders (a value given must agree): ``canrig.tools.run.plugin_plant``.
    application: str = ""
    #: Written by canrig: the file defining a law that is not canrig's own ("" otherwise).
    law_source: str = ""
    #: Written by canrig: SHA-256 of that file when the run started (a replay can tell that the law
    #: changed since).
    law_source_sha256: str = ""
    #: ``lockstep``: SYNC k+1 as soon as command k is out; ``realtime``: SYNC k at t0 + k period.
    mode: Literal["lockstep", "realtime"] = "lockstep"
    #: Transport (see :data:`BUSES`); when not given: ``direct`` with an in-process rig,
    #: ``remote`` with a rig process, ``external`` when an interface or channel is given.
    bus: Literal["direct", "virtual", "remote", "external"] = "direct"
    #: Where the rig runs (see :data:`RIGS`); when not given: ``inproc`` in lockstep, ``process``
    #: in real time.
    rig: Literal["inproc", "process", "none"] = "inproc"
    #: python-can interface of an ``external`` bus ("" = python-can's configuration decides).
    interface: str = ""
    #: python-can channel of an ``external`` bus.
    channel: str = ""
    #: Bit rate passed to python-can for an ``external`` bus (0 = the interface's default).
    bitrate: int = 0
    #: Length of the experiment (s); ticks = round(duration_s * rate_hz).
    duration_s: float = 5.0
    #: Control rate = SYNC rate (Hz).
    rate_hz: float = 1000.0
    #: Seed of the rig's RNG (noise, parameter spread) and of the fault injectors.
    seed: int = 0
    #: Injected faults, ``[SIDE:]KIND=ARGS[@MESSAGE]`` each (see :mod:`canrig.runtime.faultbus`).
    faults: tuple[str, ...] = ()
    #: Start even if the controller's pre-flight check refuses (``canrig run --force``).
    force: bool = False
    #: Bus profile: ``canrig`` (canrig's frames, SYNC counter and CRC-8 as mapped manufacturer
    #: objects) or ``cia402`` (what a stock CiA 402 drive speaks). See docs/hardware.md.
    profile: Literal["canrig", "cia402"] = "canrig"

    def __post_init__(self) -> None:
        require(
            self.plant in APPS or self.application in APPS,
            "plant",
            self.plant,
            f"must be one of {', '.join(sorted(APPS))}, or a plug-in plant with run.application set to one of them",
        )
        require(
            not (self.plant in APPS and self.application),
            "application",
            self.application,
            f"applies to a plug-in plant only (plant {self.plant} has its own application)",
        )
        require(self.duration_s > 0, "duration_s", self.duration_s, "must be > 0")
        require(10.0 <= self.rate_hz <= 10000.0, "rate_hz", self.rate_hz, "must be in [10, 10000] Hz")
        require(self.seed >= 0, "seed", self.seed, "must be >= 0")
        require(
            not (self.bus in _IN_PROCESS and self.rig == "process"),
            "rig",
            self.rig,
            f'a rig process cannot join the in-process {self.bus} bus: use bus = "remote" or an interface',
        )
        require(
            not (self.bus in _IN_PROCESS and self.rig == "none"),
            "rig",
            self.rig,
            'with rig = "none" something else must answer: give an external bus (interface, channel)',
        )
        require(
            self.bus == "external" or not (self.interface or self.channel),
            "interface",
            self.interface,
            f'interface/channel apply to bus = "external" only (bus is {self.bus!r})',
        )
        require(self.bitrate >= 0, "bitrate", self.bitrate, "must be >= 0")
        for spec in self.faults:
            try:
                parse_fault(spec)
            except ValueError as exc:
                raise ParamError("faults", spec, str(exc)) from None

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
    return _resolve(doc, overrides, config_file, source)


def resolve_doc(doc: dict[str, Any], overrides: dict[str, Any] | None = None) -> Resolved:
    """:func:`resolve` for a document already read (``config.toml``'s tables as dicts, e.g. a
    sweep's run); *doc* is not changed.

    :raises ConfigError: naming the key of the first invalid entry.
    """
    return _resolve(doc, overrides, None, None)


def _resolve(
    doc: dict[str, Any], overrides: dict[str, Any] | None, config_file: str | Path | None, source: Any
) -> Resolved:
    for key in doc:
        if key not in _TOP:
            raise ConfigError(
                f"unknown table [{key}] (valid: {', '.join(_TOP)})", file=config_file, line=locate(source, key), key=key
            )
        if not isinstance(doc[key], dict):
            raise ConfigError(f"{key} must be a table", file=config_file, line=locate(source, "", key), key=key)
    doc = copy.deepcopy(doc)
    run_table = doc.setdefault("run", {})
    for key, value in (overrides or {}).items():
        if value is not None:
            run_table[key] = value
    _plugin_plant_application(run_table, config_file, source)
    if "plant" in run_table and "law" not in run_table and run_table["plant"] in APPS:
        run_table["law"] = default_law(run_table["plant"])
    _default_topology(run_table)
    run = bind(RunParams, run_table, name="run", file=config_file, source=source)
    doc["run"] = to_table(run)
    rig = rig_setup_from_doc(doc, file=config_file, source=source)
    controller_scaling(doc, rig, config_file, source)  # a plug-in plant's encoder counts, for the controller
    ctrl = controller_setup_from_doc(doc, file=config_file, source=source)
    run = _with_law_source(run, ctrl.law_cls)
    full = {"run": _run_table(run)}
    full.update(rig.to_doc())
    full.update(ctrl.to_doc())
    return Resolved(run=run, rig=rig, controller=ctrl, doc=full)


#: ``[run]`` keys written only when set: a paper law's run writes the ``config.toml`` it always did.
_OPTIONAL = ("planner", "reference", "application", "law_source", "law_source_sha256")


def _run_table(run: RunParams) -> dict[str, Any]:
    """``[run]`` as ``config.toml`` stores it: every key but the unset :data:`_OPTIONAL` ones."""
    return {k: v for k, v in to_table(run).items() if not (k in _OPTIONAL and v == "")}


def _plugin_plant_application(run: dict[str, Any], file: str | Path | None, source: str | None) -> None:
    """For a plug-in plant without ``application``: the controller's application of the plant's
    feedback kind (its class's ``feedback_role``; the rig reads the plant, here in the tools, so
    that the controller never has to). Loading errors are the rig's one-line ``run.plant`` error.

    :raises ConfigError: the plant cannot be loaded, or no application reports its feedback with its nodes.
    """
    plant = run.get("plant")
    if not isinstance(plant, str) or plant in APPS or run.get("application"):
        return
    from canrig.rig_sim.plants import plant_class
    from canrig.runtime.errors import PluginError

    def fail(message: str) -> ConfigError:
        return ConfigError(message, file=file, line=locate(source, "run", "plant"), key="run.plant")

    try:
        cls = plant_class(plant)
    except PluginError as exc:
        raise fail(f"run.plant: {exc}") from None
    plant_cls: Any = cls  # the protocol's members are class attributes (read before the plant is built)
    role: str = plant_cls.feedback_role
    nodes: tuple[int, ...] = tuple(plant_cls.node_ids)
    apps = [name for name, (app, _task) in APPS.items() if app.feedback_role == role and app.node_ids == nodes]
    if not apps:
        known = ", ".join(f"{n} ({a.feedback_role}, nodes {list(a.node_ids)})" for n, (a, _t) in APPS.items())
        raise fail(
            f"run.plant = {plant!r}: no controller application reports feedback {role!r} from nodes "
            f"{list(nodes)} (applications: {known})"
        )
    run["application"] = apps[0]


def _with_law_source(run: RunParams, law_cls: type | None) -> RunParams:
    """*run* with ``law_source`` and its hash for a law that is not canrig's own."""
    if law_cls is None or law_cls.__module__.startswith("canrig."):
        return dataclasses.replace(run, law_source="", law_source_sha256="")
    path = source_file(law_cls)
    return dataclasses.replace(
        run, law_source=str(path.resolve()) if path else "", law_source_sha256=source_sha256(law_cls)
    )


def _default_topology(run: dict[str, Any]) -> None:
    """Fill ``rig`` and ``bus`` from the mode when not given: lockstep -> in-process rig on the
    direct bus; real time -> a rig process on a python-can-remote server; an interface given ->
    the external bus."""
    if "rig" not in run:
        run["rig"] = "process" if run.get("mode") == "realtime" else "inproc"
    if "bus" not in run:
        if run.get("interface") or run.get("channel") or run["rig"] == "none":
            run["bus"] = "external"
        else:
            run["bus"] = "direct" if run["rig"] == "inproc" else "remote"


def write_config(doc: dict[str, Any], path: str | Path) -> None:
    """Write *doc* as TOML (the run folder's ``config.toml``)."""
    header = (
        "# canrig effective configuration: `canrig run --config <this file>` repeats the run.\n"
        "# Flags given with --config override these values.\n"
    )
    Path(path).write_text(header + tomli_w.dumps(doc), encoding="utf-8")
