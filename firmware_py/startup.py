"""Start-up of the control loop: boot, the SDO bring-up of every drive, NMT start, the CiA 402
enable sequence (a mixin of :class:`~canrig.firmware_py.loop.ControlLoop`; the loop's bus
primitives ``_send``, ``_pump`` and ``_pump_until`` do the I/O).

The bring-up (:mod:`canrig.firmware_py.bringup`) runs in PRE-OPERATIONAL, node after node, through
canopen's SDO client waiting on the loop's pump (:mod:`canrig.firmware_py.sdo`): every request and
response goes through the loop's send and dispatch, so the trace holds them in bus order, the same
on every run and transport, and a replayed controller re-sends exactly the same requests.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from functools import partial
from typing import Any

from canrig.dbc.canopen import NMT, PowerState
from canrig.dbc.drive_od import load_od
from canrig.firmware_py.bringup import execute, plan
from canrig.firmware_py.errors import DriveFault, WatchdogTimeout
from canrig.firmware_py.sdo import LoopSdoClient
from canrig.firmware_py.supervisor import Phase

__all__ = ["StartupSequence"]


def _all_changed(sup: Any, before: dict[int, PowerState | None], nodes: tuple[int, ...]) -> bool:
    """Every drive of *nodes* left the power state it had *before*, or the supervisor faulted.

    Every drive's answer is awaited before the next step is computed: the controlwords of a step
    then depend only on the drives' states, never on which statusword happened to arrive first (with
    "some drive", a two-drive run's enable sequence differed with the transport's timing)."""
    return all(sup.drive_state[n] is not before[n] for n in nodes) or sup.faulted


class StartupSequence:
    """Boot -> bring-up -> NMT start -> enable sequence (needs the attributes of ``ControlLoop``)."""

    app: Any
    boot: str
    bringup: Any
    lockstep: bool
    params: Any
    period_s: float
    supervisor: Any
    tx: Any
    _booted: set[int]
    retries: Counter[str]
    _last_counter: int
    _sdo: dict[int, LoopSdoClient]
    _send: Callable[..., None]
    _pump: Callable[..., None]
    _pump_until: Callable[[Callable[[], bool], float], bool]
    clock: Callable[[], float]

    def _sdo_clients(self) -> dict[int, LoopSdoClient]:
        timeout, attempts = self.bringup.drive.sdo_timeout_s, self.bringup.drive.sdo_attempts
        return {
            n: LoopSdoClient(
                n, load_od(n), self._send, lambda done, t: self._pump_until(done, self.clock() + t), timeout, attempts
            )
            for n in self.app.node_ids
        }

    def _boot(self) -> None:
        nodes = set(self.app.node_ids)

        def booted() -> bool:
            return nodes <= self._booted

        what = "boot-up heartbeat from every drive"
        if self.boot == "reset":
            self._pump_until(lambda: False, self.clock())  # take what is already queued
            self._booted.clear()
            self._send(self.tx.nmt(NMT.reset_communication, 0))
            # a drive that is still starting announces itself with its own boot-up: wait as long
            what += " after NMT reset communication"
        timeout = self.params.bootup_timeout_s
        if self._pump_until(booted, self.clock() + timeout):
            return
        # a boot-up lost on the bus: reset the communication of the drives not heard, which
        # announce themselves again (at once in lockstep: the in-process drive is idle)
        for _ in range(2, self.bringup.drive.sdo_attempts + 1):
            for n in sorted(nodes - self._booted):
                self._send(self.tx.nmt(NMT.reset_communication, n))
            self.retries["boot"] += 1
            if self._pump_until(booted, self.clock() + self.params.response_timeout_s):
                return
        missing = ", ".join(str(n) for n in sorted(nodes - self._booted))
        raise WatchdogTimeout(
            f"no {what} within {timeout:g} s (drive {missing}; NMT reset communication sent "
            f"{self.bringup.drive.sdo_attempts - 1} more times)"
        )

    def _read_status(self, node: int) -> None:
        """Ask drive *node* its statusword and error code over SDO (its status PDO was lost)."""
        client = self._sdo[node]
        od = load_od(node)
        statusword = int(od[0x6041].decode_raw(client.upload(0x6041, 0)))
        error_code = int(od[0x603F].decode_raw(client.upload(0x603F, 0)))
        self.supervisor.on_status(node, statusword, error_code, None)

    def _confirm(
        self,
        done: Callable[[], bool],
        resend: Callable[[tuple[int, ...]], None],
        pending: Callable[[], tuple[int, ...]],
        what: str,
    ) -> None:
        """Wait for *done*; if it does not come, per attempt: send to the drives still *pending*
        again (*resend*: what they were sent may have been the lost frame), wait, then ask them over
        SDO (their answer may have been).

        :raises WatchdogTimeout: naming every attempt when none succeeds.
        """
        timeout = self.params.response_timeout_s
        if self._pump_until(done, self.clock() + timeout):
            return
        from canopen.sdo.exceptions import SdoCommunicationError

        tried = ["attempt 1: no answer"]
        for attempt in range(2, self.bringup.drive.sdo_attempts + 1):
            self.retries[what] += 1
            resend(pending())
            if self._pump_until(done, self.clock() + timeout):
                return
            silent = []
            for n in pending():
                try:
                    self._read_status(n)
                except SdoCommunicationError:
                    silent.append(f"drive {n} silent over SDO")
            if done():
                return
            tried.append(f"attempt {attempt}: no answer" + (f" ({', '.join(silent)})" if silent else ""))
        raise WatchdogTimeout(f"no {what} within {timeout:g} s ({', '.join(tried)})")

    def _bring_up(self) -> None:
        """Configure every drive over SDO (raises BringupRefused naming node, object, value, abort)."""
        limits = {j.node: j.torque_limit_nm for j in self.app.joints}
        for node in self.app.node_ids:
            steps = plan(
                self.bringup,
                node,
                rate_hz=1.0 / self.period_s,
                lockstep=self.lockstep,
                torque_limit_nm=limits[node],
                controller_heartbeat_every=self.params.heartbeat_every,
            )
            execute(self._sdo[node], load_od(node), node, steps)

    def _startup(self) -> None:
        sup = self.supervisor
        self._boot()
        sup.phase = Phase.PRE_OPERATIONAL
        self._bring_up()
        self._send(self.tx.nmt(NMT.start, 0))
        nodes = tuple(self.app.node_ids)

        def unknown() -> tuple[int, ...]:
            return tuple(n for n in nodes if sup.drive_state[n] is None)

        def restart(which: tuple[int, ...]) -> None:
            for n in which:
                self._send(self.tx.nmt(NMT.start, n))

        self._confirm(sup.all_known, restart, unknown, "statusword from every drive after NMT start")
        sup.phase = Phase.ENABLING
        for _ in range(8):
            if sup.faulted:
                raise DriveFault(sup.faults[-1].detail)
            if sup.all_in(PowerState.OPERATION_ENABLED):
                sup.phase = Phase.RUNNING
                return
            step = sup.enable_step()
            before = dict(sup.drive_state)

            def unchanged(step: dict[int, int] = step, before: dict[int, Any] = before) -> tuple[int, ...]:
                return tuple(n for n in step if sup.drive_state[n] is before[n])

            def again(which: tuple[int, ...], step: dict[int, int] = step) -> None:
                self._send(*(self.tx.controlword(n, step[n], self._last_counter) for n in which))

            # one burst: an answer to the first controlword must not land between two of them
            again(tuple(step))
            self._confirm(
                partial(_all_changed, sup, before, tuple(step)),
                again,
                unchanged,
                "statusword change during the enable sequence",
            )
        raise DriveFault(f"drives did not reach operation enabled: {sup.drive_state}")
