"""The rig's configuration: table ``[rig]`` and the plant's table (``[rig.plant]``, or
``[rig.<name>]`` for a plant registered by name: ``[rig.sea]``, ``[rig.arm2]``).

The rig also reads ``run.plant``, ``run.rate_hz`` (the power-on value of the cycle period 0x1006;
the master configures the one it integrates over the bus) and ``run.seed`` (its RNG); every other
table belongs to someone else. ``[rig]`` holds the drive's power-on setup (see
:mod:`canrig.rig_sim.objects`): what the master writes in PRE-OPERATIONAL takes precedence.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from canrig.dbc.drive_od import variable
from canrig.dbc.schedule import every_syncs
from canrig.rig_sim.plants import default_substeps, make_plant, param_tables, params_class, plant_names
from canrig.rig_sim.power import PowerParams
from canrig.runtime.configfile import ConfigError, bind, is_positive_number, locate, require, run_value, to_table
from canrig.runtime.errors import PluginError
from canrig.runtime.faultbus import FaultSpec, parse_fault

__all__ = ["RigParams", "RigSetup", "rig_setup_from_doc"]


@dataclass(frozen=True)
class RigParams:
    """Rig-wide settings (table ``[rig]``)."""

    #: RK4 sub-steps per SYNC period; 0 = the plant's default, which keeps the step at or below
    #: its ``max_step_s`` (sea 0.1 ms: its smoothed Coulomb term needs h <= 0.16 ms, 10 sub-steps
    #: at 1 kHz; arm2 0.5 ms, 2 at 1 kHz). The effective configuration holds the number used.
    substeps: int = 0
    #: STATUS_n goes out every this many SYNCs (and whenever the statusword changes) when the rig is
    #: given canrig's mapping without a master (:func:`~canrig.rig_sim.objects.store_pdos`); a master
    #: writes its own (canrig's bring-up: the DBC's). Default: the DBC's ``CanrigEverySyncs`` of
    #: STATUS_n (10).
    status_every: int = dataclasses.field(default_factory=lambda: every_syncs("STATUS_1"))
    #: HEARTBEAT_n goes out every this many SYNCs. Default: the DBC's, of HEARTBEAT_n (100).
    heartbeat_every: int = dataclasses.field(default_factory=lambda: every_syncs("HEARTBEAT_1"))
    #: Standard deviation of Gaussian encoder noise (counts), from the seeded RNG. 0: none.
    encoder_noise_counts: float = 0.0
    #: Relative parameter mismatch: every physical parameter is scaled by 1 + spread * U(-1, 1)
    #: drawn from the seeded RNG at start-up. 0: the nominal plant.
    param_spread: float = 0.0
    #: Heartbeat consumer: SYNCs without the controller's heartbeat before the drive faults (0: off).
    heartbeat_timeout_syncs: int = 300
    #: SYNC loss in real time: wall time without a SYNC, in cycle periods (0x1006), before the drive
    #: faults. 9, so that torque is zero within 10 periods of the last SYNC.
    sync_timeout_periods: float = 9.0
    #: SYNC loss in lockstep runs, where the period means nothing in wall time (s): the power-on
    #: value of object 0x2F11 (the master may write another).
    lockstep_sync_timeout_s: float = 2.0
    #: Power-on RPDO deadline of the torque RPDO (0x140x:05), in SYNC periods; 0 (default): off, as a
    #: stock drive powers on (canrig's bring-up writes the deadline itself, from ``[controller.drive]
    #: command_timeout_periods``). Kept so that configurations written before the deadline became an
    #: object of the drive (every run folder of earlier versions has ``command_timeout_syncs = 3``)
    #: still load and behave as they did; written to an effective configuration only when set.
    command_timeout_syncs: int = 0

    def __post_init__(self) -> None:
        require(self.substeps >= 0, "substeps", self.substeps, "must be >= 1 (or 0: the plant's default)")
        for key in ("status_every", "heartbeat_every"):
            v = getattr(self, key)
            require(v >= 1, key, v, "must be >= 1")
        require(self.status_every <= 240, "status_every", self.status_every, "must be <= 240 (a transmission type)")
        require(self.encoder_noise_counts >= 0, "encoder_noise_counts", self.encoder_noise_counts, "must be >= 0")
        require(0 <= self.param_spread < 1, "param_spread", self.param_spread, "must be in [0, 1)")
        require(
            self.heartbeat_timeout_syncs >= 0,
            "heartbeat_timeout_syncs",
            self.heartbeat_timeout_syncs,
            "must be >= 0 (0 disables the heartbeat consumer)",
        )
        require(self.sync_timeout_periods >= 2, "sync_timeout_periods", self.sync_timeout_periods, "must be >= 2")
        require(
            self.lockstep_sync_timeout_s > 0, "lockstep_sync_timeout_s", self.lockstep_sync_timeout_s, "must be > 0"
        )
        require(
            self.command_timeout_syncs >= 0,
            "command_timeout_syncs",
            self.command_timeout_syncs,
            "must be >= 0 (0: no RPDO deadline at power-on)",
        )


@dataclass(frozen=True)
class RigSetup:
    """Everything the rig needs to start."""

    #: The plant's spec: a registered name (``sea``, ``arm2``), ``FILE.py:CLASS`` or ``module:CLASS``.
    plant: str
    rate_hz: float
    seed: int
    rig: RigParams
    #: The plant's ``Params`` instance (``None``: the plant takes none, or its defaults).
    plant_params: Any
    #: ``lockstep`` or ``realtime``: the run's mode (informative; the master tells the drive over the
    #: bus, object 0x2F10, and the drive's SYNC-loss and heartbeat supervision follow that).
    mode: str = "lockstep"
    #: Faults injected on the rig's transmit side (``run.faults`` entries for side ``rig``).
    faults: tuple[FaultSpec, ...] = ()
    #: ``rig.substeps`` was 0 (the plant's default): recomputed for the cycle period the bus sets.
    substeps_auto: bool = False
    #: The drives' power stages at power-on (``[rig.power]``).
    power: PowerParams = dataclasses.field(default_factory=PowerParams)

    @property
    def period_s(self) -> float:
        """SYNC period (s)."""
        return 1.0 / self.rate_hz

    def to_doc(self) -> dict[str, Any]:
        """The rig's part of an effective configuration document."""
        table = to_table(self.rig)
        if not self.rig.command_timeout_syncs:  # the goldens' configurations pin every key written
            del table["command_timeout_syncs"]
        if self.plant_params is not None:
            table[param_tables(self.plant)[-1]] = to_table(self.plant_params)
        power = {key: value for key, value in to_table(self.power).items() if value}
        if power:  # the stock drives write no table (the goldens' configurations pin every key)
            table["power"] = power
        return {"rig": table}


def _check_objects(rig: RigParams, rate_hz: float, file: str | Path | None, source: str | None) -> None:
    """The ``[rig]`` values the drive stores in its object dictionary at power-on fit those objects
    (their EDS data type and limits): the ``[rig]`` key is named, not the object's encoding error.

    :raises ConfigError: for a value its object cannot hold.
    """
    period_ms = 1000.0 / rate_hz
    # (key, value in the object's unit, index, subindex, unit, bound to the low 16 bits)
    stored = (
        ("heartbeat_every", rig.heartbeat_every * period_ms, 0x1017, 0, "ms", False),
        ("heartbeat_timeout_syncs", rig.heartbeat_timeout_syncs * period_ms, 0x1016, 1, "ms", True),
        ("lockstep_sync_timeout_s", rig.lockstep_sync_timeout_s * 1000.0, 0x2F11, 0, "ms", False),
    )
    for key, value, index, subindex, unit, low16 in stored:
        var = variable(index, subindex)
        lo = 0 if low16 or var.min is None else var.min
        hi = 0xFFFF if low16 else (var.max if var.max is not None else 0xFFFF)
        if not lo <= round(value) <= hi:
            shown = getattr(rig, key)
            raise ConfigError(
                f"rig.{key} = {shown!r}: the drive stores it in object 0x{index:04X}:{subindex:02X} "
                f"({var.name}) as {round(value)} {unit}, which holds {lo}..{hi} {unit}"
                + (f" at run.rate_hz = {rate_hz:g}" if key != "lockstep_sync_timeout_s" else ""),
                file=file,
                line=locate(source, "rig", key),
                key=f"rig.{key}",
            )


def _plant_table(
    table: dict[str, Any], plant: str, pcls: type[Any] | None, file: str | Path | None, source: str | None
) -> tuple[str, dict[str, Any]]:
    """Take the plant's parameter table out of *table* (``[rig]``): ``[rig.plant]``, or
    ``[rig.<name>]`` for a registered plant; the tables of other registered plants are ignored
    (one file may hold every plant's parameters).

    :returns: the table's key under ``rig`` and its contents.
    :raises ConfigError: for a non-table, both names at once, or a table for a plant without parameters.
    """
    mine = param_tables(plant)
    others = [name for name in list(table) if name not in mine and name in plant_names()]
    for name in others:
        table.pop(name)
    given = [name for name in mine if name in table]
    for name in given:
        if not isinstance(table[name], dict):
            raise ConfigError(
                f"rig.{name} must be a table", file=file, line=locate(source, "rig", name), key=f"rig.{name}"
            )
    if len(given) > 1:
        raise ConfigError(
            f"rig.plant and rig.{plant} both given: the parameters of plant {plant!r} go in one of them",
            file=file,
            line=locate(source, f"rig.{given[1]}"),
            key=f"rig.{given[1]}",
        )
    key = given[0] if given else mine[-1]
    sub = table.pop(key, {}) if given else {}
    if pcls is None and sub:
        raise ConfigError(
            f"rig.{key}: plant {plant!r} takes no parameters (its Params is None)",
            file=file,
            line=locate(source, f"rig.{key}"),
            key=f"rig.{key}",
        )
    return key, sub


def _is_seed(value: Any) -> bool:
    """An int (not a bool) >= 0."""
    return not isinstance(value, bool) and isinstance(value, int) and value >= 0


def rig_setup_from_doc(doc: dict[str, Any], *, file: str | Path | None = None, source: str | None = None) -> RigSetup:
    """Build the rig's setup from a configuration document (parsed TOML).

    :raises ConfigError: naming file, line and key for anything invalid.
    """
    run = doc.get("run", {})
    plant = run.get("plant", "sea")
    if not isinstance(plant, str) or not plant:
        raise ConfigError(
            f"run.plant = {plant!r}: must be a plant name ({', '.join(plant_names())}), FILE.py:CLASS or module:CLASS",
            file=file,
            line=locate(source, "run", "plant"),
            key="run.plant",
        )
    try:
        pcls = params_class(plant)
    except PluginError as exc:
        raise ConfigError(
            f"run.plant: {exc}", file=file, line=locate(source, "run", "plant"), key="run.plant"
        ) from None
    rate = run_value(run, "rate_hz", 1000.0, is_positive_number, "must be a number > 0", file=file, source=source)
    seed = run_value(run, "seed", 0, _is_seed, "must be an integer >= 0", file=file, source=source)
    table = dict(doc.get("rig", {}))
    power_table = table.pop("power", {})
    if not isinstance(power_table, dict):
        raise ConfigError("rig.power must be a table", file=file, line=locate(source, "rig", "power"), key="rig.power")
    plant_key, plant_table = _plant_table(table, plant, pcls, file, source)
    rig = bind(RigParams, table, name="rig", file=file, source=source)
    auto = rig.substeps == 0
    if auto:
        rig = dataclasses.replace(rig, substeps=default_substeps(plant, 1.0 / float(rate)))
    _check_objects(rig, float(rate), file, source)
    plant_params: Any = None
    if pcls is not None:
        plant_params = bind(pcls, plant_table, name=f"rig.{plant_key}", file=file, source=source)
    try:  # the built plant against the protocol (encoders, peak torques, one evaluation), before anything starts
        built = make_plant(plant, plant_params)
    except PluginError as exc:
        raise ConfigError(
            f"run.plant: {exc}", file=file, line=locate(source, "run", "plant"), key="run.plant"
        ) from None
    power = bind(PowerParams, power_table, name="rig.power", file=file, source=source)
    nodes = len(built.node_ids)
    for key, values in to_table(power).items():
        if values and len(values) != nodes:
            raise ConfigError(
                f"rig.power.{key} = {list(values)}: plant {plant} has {nodes} drive(s), one value each "
                "(or an empty list: the stock drive)",
                file=file,
                line=locate(source, "rig.power", key),
                key=f"rig.power.{key}",
            )
    mode = run.get("mode", "lockstep")
    faults = []
    for spec in run.get("faults", ()):
        try:
            f = parse_fault(spec)
        except (ValueError, TypeError) as exc:
            raise ConfigError(
                f"run.faults: {exc}", file=file, line=locate(source, "run", "faults"), key="run.faults"
            ) from None
        if f.side == "rig":
            faults.append(f)
    return RigSetup(
        plant=plant,
        rate_hz=float(rate),
        seed=seed,
        rig=rig,
        plant_params=plant_params,
        mode=mode if mode in ("lockstep", "realtime") else "lockstep",
        faults=tuple(faults),
        substeps_auto=auto,
        power=power,
    )
