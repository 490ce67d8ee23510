"""The controller's configuration: ``[controller]``, ``[controller.<plant>]`` and the law's tables.

The controller also reads ``run.plant``, ``run.law`` (a law's spec, resolved through the one
registry, :mod:`canrig.firmware_py.laws.registry`), ``run.planner`` and ``run.reference`` (where
the law's reference comes from), ``run.rate_hz``, ``run.force`` (start even if a pre-flight check
refuses) and ``run.profile`` (the bus profile); ``[controller.drive]`` is what its bring-up
expects of the drives and writes to them; ``[controller.law]`` is a plug-in law's ``Params`` and
``[controller.reference]`` the reference's. Every other table belongs to someone else.

The controller never loads a plant: for a plant that is not one of the papers' (a plug-in, whose
spec only the rig reads), ``run.application`` names the application whose feedback it reports
(``sea``: motor and load encoder; ``arm2``: joint positions), and that application's table
(``[controller.sea]``, ``[controller.arm2]``) holds the controller's side of it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from canrig.dbc.profiles import PROFILES
from canrig.dbc.schedule import every_syncs
from canrig.firmware_py.apps import APPS, App, default_law
from canrig.firmware_py.apps.sea import PLANNERS
from canrig.firmware_py.bringup import BringupSettings, DriveParams
from canrig.firmware_py.laws.registry import LAW_GROUP, LAW_TABLE, law_plants, law_tables, load_law
from canrig.firmware_py.plan.references import load_reference
from canrig.firmware_py.scheduler import RealtimeParams
from canrig.runtime.configfile import ConfigError, bind, is_positive_number, locate, require, run_value, to_table
from canrig.runtime.plugins import PluginError, load, names

__all__ = ["ControllerParams", "ControllerSetup", "build_app", "controller_setup_from_doc"]


@dataclass(frozen=True)
class ControllerParams:
    """Table ``[controller]``: loop and supervision settings."""

    #: Watchdog on every expected answer (feedback, status) in lockstep mode (s, wall time).
    response_timeout_s: float = 1.0
    #: HEARTBEAT_CONTROLLER goes out every this many ticks. Default: the DBC's
    #: ``CanrigEverySyncs`` of HEARTBEAT_CONTROLLER (100).
    heartbeat_every: int = dataclasses.field(default_factory=lambda: every_syncs("HEARTBEAT_CONTROLLER"))
    #: How long to wait for the drives' boot-up heartbeats at start (s, wall time).
    bootup_timeout_s: float = 10.0
    #: Ticks the last command is held when feedback is missing or rejected; one more faults.
    hold_ticks: int = 2

    def __post_init__(self) -> None:
        require(self.response_timeout_s > 0, "response_timeout_s", self.response_timeout_s, "must be > 0")
        require(self.bootup_timeout_s > 0, "bootup_timeout_s", self.bootup_timeout_s, "must be > 0")
        require(self.hold_ticks >= 0, "hold_ticks", self.hold_ticks, "must be >= 0")
        require(self.heartbeat_every >= 1, "heartbeat_every", self.heartbeat_every, "must be >= 1")


@dataclass(frozen=True)
class ControllerSetup:
    """Everything the controller needs to start."""

    plant: str
    law: str
    rate_hz: float
    controller: ControllerParams
    task: Any
    tables: dict[str, Any]
    realtime: RealtimeParams = dataclasses.field(default_factory=RealtimeParams)
    #: Start even if :meth:`App.preflight` refuses (``run.force``).
    force: bool = False
    #: Bus profile (``run.profile``): ``canrig`` or ``cia402`` (:mod:`canrig.dbc.profiles`).
    profile: str = "canrig"
    #: What the bring-up expects of the drives and writes to them (``[controller.drive]``).
    drive: DriveParams = dataclasses.field(default_factory=DriveParams)
    #: The law's class, as the registry resolved ``law``.
    law_cls: type | None = None
    #: ``run.planner`` as given (``""``: the law's own, else the plant's default).
    planner: str = ""
    #: ``run.reference`` as given (``""``: the plant's default).
    reference: str = ""
    #: The application (:data:`~canrig.firmware_py.apps.APPS` key) of a plant that has none of its
    #: own (``run.application``); ``""``: the plant's.
    application: str = ""

    @property
    def app_name(self) -> str:
        """The application this run uses: the plant's, or ``application`` for a plug-in plant."""
        return self.application or self.plant

    @property
    def bringup(self) -> BringupSettings:
        """The bring-up's settings for this run."""
        return BringupSettings(profile=self.profile, drive=self.drive, plant=self.app_name)

    @property
    def period_s(self) -> float:
        """Control period (s)."""
        return 1.0 / self.rate_hz

    def to_doc(self) -> dict[str, Any]:
        """The controller's part of an effective configuration document."""
        table: dict[str, Any] = to_table(self.controller)
        table["realtime"] = to_table(self.realtime)
        table["drive"] = to_table(self.drive)
        table[self.app_name] = to_table(self.task)
        for name, params in self.tables.items():
            table[name] = to_table(params)
        return {"controller": table}


def _known_tables(tables: dict[str, type]) -> set[str]:
    """Tables a configuration may hold: the plants', the planners', every registered law's and
    reference's, this run's."""
    known: set[str] = set(APPS) | {"realtime", "drive", LAW_TABLE, "reference"} | set(tables)
    for planner in PLANNERS.values():
        known.update(planner)
    for name in names(LAW_GROUP):
        try:
            known.update(law_tables(load(name, LAW_GROUP, kind="law")))
        except PluginError:
            continue
    return known


def _run_string(run: dict[str, Any], key: str, default: str, file: str | Path | None, source: str | None) -> str:
    value = run.get(key, default)
    if not isinstance(value, str):
        raise ConfigError(
            f"run.{key} = {value!r}: must be a string", file=file, line=locate(source, "run", key), key=f"run.{key}"
        )
    return value


def _laws_and_reference(
    run: dict[str, Any], plant: str, app: str, file: str | Path | None, source: str | None
) -> tuple[str, type, str, str, type | None]:
    """``(law spec, law class, planner, reference spec, reference class)`` of ``[run]``.

    :raises ConfigError: naming ``run.law``, ``run.planner`` or ``run.reference``.
    """

    def fail(key: str, message: str) -> ConfigError:
        return ConfigError(message, file=file, line=locate(source, "run", key), key=f"run.{key}")

    law = _run_string(run, "law", default_law(app), file, source)
    try:
        law_cls = load_law(law)
    except PluginError as exc:
        raise fail("law", f"run.law: {exc}") from None
    plants = law_plants(law_cls)
    if plants is not None and plant not in plants and app not in plants:
        raise fail("law", f"run.law = {law!r}: the law is written for plant {', '.join(plants)}, not {plant}")
    planner = _run_string(run, "planner", "", file, source)
    reference = _run_string(run, "reference", "", file, source)
    app_cls = APPS[app][0]
    if planner and app_cls.planner_for(law_cls, planner) != planner:
        raise fail(
            "planner", f"run.planner = {planner!r}: plant {plant} has no planner (its reference is run.reference)"
        )
    if planner and planner not in PLANNERS:
        raise fail("planner", f"run.planner = {planner!r}: must be one of {', '.join(PLANNERS)}")
    if planner and reference:
        raise fail("reference", f"run.reference = {reference!r}: give either run.planner or run.reference, not both")
    ref_cls = None
    if reference:
        try:
            ref_cls = load_reference(reference)
        except PluginError as exc:
            raise fail("reference", f"run.reference: {exc}") from None
        ref_plants = law_plants(ref_cls)
        if ref_plants is not None and plant not in ref_plants and app not in ref_plants:
            raise fail(
                "reference", f"run.reference = {reference!r}: written for plant {', '.join(ref_plants)}, not {plant}"
            )
    return law, law_cls, planner, reference, ref_cls


def controller_setup_from_doc(
    doc: dict[str, Any], *, file: str | Path | None = None, source: str | None = None
) -> ControllerSetup:
    """Build the controller's setup from a configuration document (parsed TOML).

    :raises ConfigError: naming file, line and key for anything invalid.
    """
    run = doc.get("run", {})
    plant = run.get("plant", "sea")
    application = "" if plant in APPS else _run_string(run, "application", "", file, source)
    if plant not in APPS and application not in APPS:
        key = "application" if application else "plant"
        raise ConfigError(
            f"run.plant = {plant!r}: the controller's applications are {', '.join(sorted(APPS))}; for another "
            "plant set run.application to the one whose feedback it reports: sea (motor and load encoder) or "
            "arm2 (joint positions)" + (f", not {application!r}" if application else ""),
            file=file,
            line=locate(source, "run", key),
            key=f"run.{key}",
        )
    law, law_cls, planner, reference, ref_cls = _laws_and_reference(run, plant, application or plant, file, source)
    rate = run_value(run, "rate_hz", 1000.0, is_positive_number, "must be a number > 0", file=file, source=source)
    force = run.get("force", False)
    if not isinstance(force, bool):
        raise ConfigError(
            f"run.force = {force!r}: must be true or false",
            file=file,
            line=locate(source, "run", "force"),
            key="run.force",
        )
    table = dict(doc.get("controller", {}))
    app_name = application or plant
    app_cls, task_cls = APPS[app_name]
    needed = app_cls.tables_for(law_cls, planner or None, ref_cls)
    known = _known_tables(needed)
    subs = {name: table.pop(name) for name in list(table) if isinstance(table[name], dict)}
    for name in subs:
        if name not in known:
            raise ConfigError(
                f"unknown table [controller.{name}] (valid: {', '.join(sorted(known))})",
                file=file,
                line=locate(source, f"controller.{name}"),
                key=f"controller.{name}",
            )
    params = bind(ControllerParams, table, name="controller", file=file, source=source)
    task: Any = bind(task_cls, subs.get(app_name, {}), name=f"controller.{app_name}", file=file, source=source)
    tables: dict[str, Any] = {
        name: bind(cls, subs.get(name, {}), name=f"controller.{name}", file=file, source=source)
        for name, cls in needed.items()
    }
    realtime = bind(RealtimeParams, subs.get("realtime", {}), name="controller.realtime", file=file, source=source)
    profile = run.get("profile", "canrig")
    if profile not in PROFILES:
        raise ConfigError(
            f"run.profile = {profile!r}: must be one of {', '.join(PROFILES)}",
            file=file,
            line=locate(source, "run", "profile"),
            key="run.profile",
        )
    drive = bind(DriveParams, subs.get("drive", {}), name="controller.drive", file=file, source=source)
    fixed = _canrig_rated_torque_mnm()
    if profile == "canrig" and drive.rated_torque_mnm != fixed:
        raise ConfigError(
            f"controller.drive.rated_torque_mnm = {drive.rated_torque_mnm}: profile canrig fixes it at {fixed} "
            f"(the DBC's target_torque counts 0.01 Nm = 1 per mille of {fixed / 1000:g} Nm); "
            'use run.profile = "cia402" for another rated torque',
            file=file,
            line=locate(source, "controller.drive", "rated_torque_mnm"),
            key="controller.drive.rated_torque_mnm",
        )
    return ControllerSetup(
        plant=plant,
        law=law,
        rate_hz=float(rate),
        controller=params,
        task=task,
        tables=tables,
        realtime=realtime,
        force=force,
        profile=profile,
        drive=drive,
        law_cls=law_cls,
        planner=planner,
        reference=reference,
        application=application,
    )


def _canrig_rated_torque_mnm() -> int:
    """The rated torque the canrig profile's DBC implies: 1 bit of target_torque = 1 per mille."""
    from canrig.dbc import message

    return round(message("TORQUE_COMMAND_1").get_signal_by_name("target_torque").scale * 1e6)


def build_app(setup: ControllerSetup) -> App:
    """Instantiate the application for *setup*."""
    app_cls = APPS[setup.app_name][0]
    app: App = app_cls(
        setup.law_cls or setup.law,
        setup.task,
        setup.tables,
        setup.period_s,
        planner=setup.planner or None,
        reference=setup.reference or None,
        name=setup.law,
    )
    app.forced = setup.force
    return app
