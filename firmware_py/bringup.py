"""The drive bring-up: what the controller reads, checks and writes over SDO before NMT start.

:func:`plan` is pure: from the configuration, the run's rate and mode and the profile's DBC it
lists every SDO step for one drive, in order (CiA 301/402, in PRE-OPERATIONAL):

1. check the device type 0x1000 and the identity 0x1018 against ``[controller.drive]``;
2. write the communication cycle period 0x1006 from the run's rate, and (profile ``canrig``, or
   any lockstep run) tell the drive whether the master runs in lockstep (0x2F10, 0x2F11);
3. write the producer heartbeat 0x1017 and the consumer heartbeat 0x1016:01 (the controller,
   node 0x7F);
4. write modes of operation 0x6060 = 10 (cyclic synchronous torque), wait for 0x6061 = 10;
5. write the rated torque 0x6076 and the max torque 0x6072 (the joint's torque limit);
6. map every PDO as the profile's DBC says (:func:`canrig.dbc.profiles.pdo_plan`): COB-ID with
   bit 31 set, transmission type, (for the torque RPDO) its deadline 0x140x:05, mapping count 0,
   the entries, the count, the COB-ID re-enabled; the PDOs the plant does not use are left
   disabled. The drive powers on with a stock mapping of standard objects, so every mapping is
   written.

Every write is read back at once. :func:`execute` is the thin I/O: it runs a plan through an SDO
client and raises :class:`BringupRefused` (exit status 2) with one line naming the node, the
object (index:sub and name), the value and the abort code, or what differed; a request that got no
answer was sent again first (``sdo_attempts`` in all, :mod:`canrig.firmware_py.sdo`) and the line
names every attempt. The plan is the same
on every run, so the bring-up frames are too (``canrig replay`` re-sends them;
``canrig drive configure --dry-run`` shows the plan against what a drive holds).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from canrig.dbc.drive_od import abort_text, refusal
from canrig.dbc.profiles import PROFILES, pdo_plan
from canrig.dbc.schedule import every_syncs
from canrig.firmware_py.errors import FirmwareError
from canrig.runtime.configfile import require

__all__ = ["BringupRefused", "BringupSettings", "DriveParams", "Step", "execute", "plan"]

#: Cyclic synchronous torque (CiA 402 modes of operation).
CST = 10
#: The controller's node id, watched by the drives' heartbeat consumer.
CONTROLLER = 0x7F


class BringupRefused(FirmwareError, ValueError):
    """A drive disagreed during the bring-up: the start is refused before torque is possible."""

    exit_code = 2


@dataclass(frozen=True)
class DriveParams:
    """Table ``[controller.drive]``: what the controller expects of its drives and writes to them."""

    #: Expected device type 0x1000 (CiA 402 drive: low word 0x0192 = 402; 0: check the low word only).
    device_type: int = 0x00020192
    #: Expected identity 0x1018:01 (0: not checked). canrig's virtual drive: 0x43524947.
    vendor_id: int = 0x43524947
    #: Expected product code 0x1018:02 (0: not checked).
    product_code: int = 0x00000402
    #: Expected revision number 0x1018:03 (0: not checked).
    revision: int = 0
    #: Motor rated torque written to 0x6076 (mNm): torques travel in thousandths of it. Profile
    #: ``canrig``: fixed by the DBC's 0.01 Nm per bit (10 000 mNm).
    rated_torque_mnm: int = 10000
    #: Heartbeat consumer time written to the drives (0x1016:01): this many controller heartbeat
    #: periods. 0: not written, for a drive without 0x1016 (a Copley Accelnet supervises by node
    #: guarding instead).
    heartbeat_consumer_periods: int = 3
    #: RPDO deadline of the torque command (CiA 301 deadline monitoring): written to the event timer
    #: (sub 5) of the RPDO that maps the target torque, this many cycle periods in ms (at least 1 ms):
    #: a drive that gets no torque command for that long while enabled faults (EMCY 0x8250). 0: not
    #: written, for a drive without the event timer (a Copley Accelnet's records end at sub 2).
    command_timeout_periods: int = 3
    #: SYNC-loss time the drives use in lockstep runs (ms, wall time; object 0x2F11).
    lockstep_sync_loss_ms: int = 2000
    #: How long to wait for each SDO response (s; in lockstep with the in-process rig a lost answer
    #: is known at once, without waiting).
    sdo_timeout_s: float = 1.0
    #: SDO requests sent in all before a transfer is given up (a lost request or answer is sent
    #: again); also the attempts of NMT start and of each enable step.
    sdo_attempts: int = 3
    #: Reads of 0x6061 while waiting for the mode to be confirmed.
    mode_confirm_reads: int = 10

    def __post_init__(self) -> None:
        for key in ("device_type", "vendor_id", "product_code", "revision"):
            v = getattr(self, key)
            require(0 <= v <= 0xFFFFFFFF, key, v, "must be a 32-bit unsigned value")
        require(0 < self.rated_torque_mnm <= 0xFFFFFFFF, "rated_torque_mnm", self.rated_torque_mnm, "must be > 0")
        require(
            self.heartbeat_consumer_periods == 0 or self.heartbeat_consumer_periods >= 2,
            "heartbeat_consumer_periods",
            self.heartbeat_consumer_periods,
            "must be >= 2 (or 0: do not write 0x1016)",
        )
        require(
            1 <= self.lockstep_sync_loss_ms <= 60000, "lockstep_sync_loss_ms", self.lockstep_sync_loss_ms, "1..60000"
        )
        require(self.sdo_timeout_s > 0, "sdo_timeout_s", self.sdo_timeout_s, "must be > 0")
        require(
            0 <= self.command_timeout_periods <= 1000,
            "command_timeout_periods",
            self.command_timeout_periods,
            "0..1000 (0: no RPDO deadline)",
        )
        require(1 <= self.sdo_attempts <= 10, "sdo_attempts", self.sdo_attempts, "1..10")
        require(self.mode_confirm_reads >= 1, "mode_confirm_reads", self.mode_confirm_reads, "must be >= 1")

    @property
    def nm_per_permille(self) -> float:
        """Nm per thousandth of the rated torque."""
        return self.rated_torque_mnm / 1e6


@dataclass(frozen=True)
class BringupSettings:
    """What the bring-up needs besides the loop's own settings."""

    profile: str = "canrig"
    drive: DriveParams = dataclasses.field(default_factory=DriveParams)
    #: The plant whose PDOs are mapped (``CanrigPlants`` of the DBC).
    plant: str = "sea"

    def __post_init__(self) -> None:
        require(self.profile in PROFILES, "profile", self.profile, f"must be one of {', '.join(PROFILES)}")


@dataclass(frozen=True)
class Step:
    """One SDO step. *op*: ``check`` (read, compare under *mask*), ``write`` (write, read back),
    ``wait`` (read until equal, at most *tries* times). *why* names where the value comes from."""

    op: str
    index: int
    subindex: int
    value: int
    why: str = ""
    mask: int = 0xFFFFFFFF
    tries: int = 1


def plan(
    settings: BringupSettings,
    node: int,
    *,
    rate_hz: float,
    lockstep: bool,
    torque_limit_nm: float,
    controller_heartbeat_every: int,
) -> list[Step]:
    """Every SDO step of drive *node*'s bring-up, in order (pure).

    :raises BringupRefused: if the rate is no whole number of microseconds.
    """
    d = settings.drive
    period_us = 1e6 / rate_hz
    if abs(period_us - round(period_us)) > 1e-6:
        raise BringupRefused(
            refusal(node, 0x1006, 0, f"{period_us:.3f} µs", f"run.rate_hz = {rate_hz:g} Hz is no whole number of µs")
        )
    period_ms = period_us / 1000.0
    steps = []
    if d.device_type:
        steps.append(Step("check", 0x1000, 0, d.device_type, "controller.drive.device_type"))
    else:
        steps.append(Step("check", 0x1000, 0, 0x0192, "a CiA 402 drive (profile number in the low word)", 0xFFFF))
    for sub, key in ((1, "vendor_id"), (2, "product_code"), (3, "revision")):
        if getattr(d, key):
            steps.append(Step("check", 0x1018, sub, getattr(d, key), f"controller.drive.{key}"))
    steps.append(Step("write", 0x1006, 0, round(period_us), "run.rate_hz"))
    if settings.profile == "canrig" or lockstep:
        steps.append(Step("write", 0x2F10, 0, int(lockstep), "run.mode (1: lockstep)"))
    if lockstep:
        steps.append(Step("write", 0x2F11, 0, d.lockstep_sync_loss_ms, "controller.drive.lockstep_sync_loss_ms"))
    beat = round(every_syncs(f"HEARTBEAT_{node}") * period_ms)
    steps.append(Step("write", 0x1017, 0, beat, "the DBC's heartbeat schedule at run.rate_hz"))
    consumer = round(d.heartbeat_consumer_periods * controller_heartbeat_every * period_ms)
    steps.append(
        Step(
            "write", 0x1016, 1, CONTROLLER << 16 | min(consumer, 0xFFFF), "controller.drive.heartbeat_consumer_periods"
        )
    )
    steps.append(Step("write", 0x6060, 0, CST, "cyclic synchronous torque"))
    steps.append(Step("wait", 0x6061, 0, CST, "the drive confirms the mode", tries=d.mode_confirm_reads))
    steps.append(Step("write", 0x6076, 0, d.rated_torque_mnm, "controller.drive.rated_torque_mnm"))
    steps.append(Step("write", 0x6072, 0, round(torque_limit_nm / d.nm_per_permille), "the joint's torque_limit_nm"))
    for pdo in pdo_plan(settings.profile, node, settings.plant):
        what = f"{pdo.message or 'unused'} ({pdo.kind.upper()}{pdo.number}, profile {settings.profile})"
        steps.append(Step("write", pdo.com_index, 1, pdo.cob_id | 0x80000000, what))
        if not pdo.enabled:
            continue
        steps.append(Step("write", pdo.com_index, 2, pdo.trans_type, what))
        if pdo.kind == "rpdo" and d.command_timeout_periods and any(e[:2] == (0x6071, 0) for e in pdo.entries):
            deadline = min(0xFFFF, max(1, round(d.command_timeout_periods * period_ms)))
            steps.append(Step("write", pdo.com_index, 5, deadline, "controller.drive.command_timeout_periods"))
        steps.append(Step("write", pdo.map_index, 0, 0, what))
        for sub, entry in enumerate(pdo.map_values, 1):
            steps.append(Step("write", pdo.map_index, sub, entry, what))
        steps.append(Step("write", pdo.map_index, 0, len(pdo.map_values), what))
        steps.append(Step("write", pdo.com_index, 1, pdo.cob_id, what))
    return steps


def execute(client: Any, od: Any, node: int, steps: list[Step]) -> None:
    """Run *steps* through the SDO *client* (canopen's API) of drive *node*.

    :raises BringupRefused: on an abort, a timeout, a failed check or a read-back that differs.
    """
    from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

    def var(step: Step) -> Any:
        obj = od[step.index]
        return obj[step.subindex] if hasattr(obj, "subindices") else obj

    def read(step: Step) -> int:
        return int(var(step).decode_raw(client.upload(step.index, step.subindex)))

    def run(step: Step) -> None:
        if step.op == "write":
            client.download(step.index, step.subindex, var(step).encode_raw(step.value))
            got = read(step)
            if got != step.value:
                raise BringupRefused(
                    refusal(node, step.index, step.subindex, step.value, f"written, read back {got:#x}")
                )
        elif step.op == "check":
            got = read(step)
            if got & step.mask != step.value:
                raise BringupRefused(
                    refusal(node, step.index, step.subindex, got, f"expected {step.value:#x} ({step.why})")
                )
        else:
            for _ in range(step.tries):
                got = read(step)
                if got == step.value:
                    return
            raise BringupRefused(
                refusal(node, step.index, step.subindex, got, f"still not {step.value} after {step.tries} reads")
            )

    # the abort codes canopen's client sends (a timeout, an unexpected answer): the refusal names
    # the one that went on the bus (canopen only logs it), or says that none did
    aborts: list[int] = []
    send_abort = client.abort

    def abort(abort_code: int = 0x08000000) -> None:
        aborts.append(abort_code)
        send_abort(abort_code)

    client.abort = abort
    try:
        for step in steps:
            del aborts[:]
            try:
                run(step)
            except SdoAbortedError as exc:
                raise BringupRefused(
                    refusal(node, step.index, step.subindex, step.value, abort_text(exc.code))
                ) from None
            except SdoCommunicationError as exc:
                sent = f"{abort_text(aborts[-1])} sent" if aborts else "no abort sent"
                tried = getattr(client, "describe_attempts", lambda: "")()
                why = f"{exc} ({tried}; {sent})" if tried else f"{exc} ({sent})"
                raise BringupRefused(refusal(node, step.index, step.subindex, step.value, why)) from None
    finally:
        del client.abort  # the class's own again
