"""The supervisor: boot -> pre-operational -> enable sequence -> running -> stopping -> stopped,
or -> fault -> safe stop.

It tracks each drive's CiA 402 power state from its statusword, chooses the next controlword of
the enable sequence, and records every fault (what, when, how it was detected). Pure: the loop
feeds it decoded frames and sends what it asks for.
"""

from __future__ import annotations

import enum

from canrig.dbc.canopen import PDO_DROPPED, Controlword, EmcyCode, PowerState, StatusBits, power_state
from canrig.runtime.faults import Fault, FaultReason

__all__ = ["Phase", "Supervisor"]


class Phase(enum.Enum):
    """Supervisor phases."""

    BOOT = "boot"
    PRE_OPERATIONAL = "pre_operational"
    ENABLING = "enabling"
    RUNNING = "running"
    STOPPING = "stopping"
    STOPPED = "stopped"
    FAULT = "fault"
    SAFE_STOP = "safe_stop"


_NEXT_CONTROLWORD = {
    PowerState.FAULT: Controlword.fault_reset,
    PowerState.NOT_READY_TO_SWITCH_ON: None,
    PowerState.SWITCH_ON_DISABLED: Controlword.shutdown,
    PowerState.READY_TO_SWITCH_ON: Controlword.switch_on,
    PowerState.SWITCHED_ON: Controlword.enable_operation,
    PowerState.OPERATION_ENABLED: None,
    PowerState.QUICK_STOP_ACTIVE: Controlword.disable_voltage,  # transition 12, then enable from there
    PowerState.FAULT_REACTION_ACTIVE: None,  # wait: the drive enters FAULT by itself (transition 14)
}


def _emcy_name(code: int) -> str:
    try:
        return EmcyCode(code).name
    except ValueError:
        return f"0x{code:04X}"


class Supervisor:
    """Power-state bookkeeping for drive nodes *node_ids*."""

    def __init__(self, node_ids: tuple[int, ...]) -> None:
        self.node_ids = node_ids
        self.phase = Phase.BOOT
        self.drive_state: dict[int, PowerState | None] = {n: None for n in node_ids}
        self.statusword: dict[int, int | None] = {n: None for n in node_ids}
        self.limit_active: dict[int, bool] = {n: False for n in node_ids}
        self.faults: list[Fault] = []
        self._fault_reset_sent: set[int] = set()
        #: Per drive: EMCYs saying it dropped a PDO it received (wrong length, canrig CRC or counter).
        self.pdo_dropped: dict[int, int] = {}

    # -- inputs -----------------------------------------------------------------------------
    def on_status(self, node: int, statusword: int, error_code: int, tick: int | None) -> None:
        """A STATUS_n frame arrived."""
        self.statusword[node] = statusword
        self.limit_active[node] = bool(statusword & StatusBits.INTERNAL_LIMIT_ACTIVE)
        try:
            state = power_state(statusword)
        except ValueError:
            self.fault(FaultReason.IMPLAUSIBLE_STATUS, tick, node=node, detail=f"statusword 0x{statusword:04X}")
            return
        self.drive_state[node] = state
        if state is PowerState.FAULT and self.phase is Phase.RUNNING:
            self.fault(
                FaultReason.DRIVE_FAULT,
                tick,
                node=node,
                detail=f"statusword 0x{statusword:04X}, error {_emcy_name(error_code)}",
            )

    def on_emcy(self, node: int, error_code: int, detail: int, tick: int | None) -> None:
        """An EMCY_n frame arrived (error code 0 means 'error reset', not a fault; a PDO the drive
        dropped (:data:`~canrig.dbc.canopen.PDO_DROPPED`) is counted, the drive carries on)."""
        if error_code == 0:
            return
        if error_code in PDO_DROPPED:
            self.pdo_dropped[node] = self.pdo_dropped.get(node, 0) + 1
            return
        self.fault(FaultReason.EMCY, tick, node=node, detail=f"error {_emcy_name(error_code)} (detail {detail})")

    def fault(
        self,
        reason: FaultReason,
        tick: int | None,
        *,
        node: int | None = None,
        detail: str = "",
        detection_ticks: int | None = None,
        cause: type[BaseException] | None = None,
    ) -> Fault:
        """Record a fault and enter :attr:`Phase.FAULT`.

        :returns: the record.
        """
        entry = Fault(reason, node=node, detail=detail, tick=tick, detection_ticks=detection_ticks, cause=cause)
        self.faults.append(entry)
        self.phase = Phase.FAULT
        return entry

    # -- decisions --------------------------------------------------------------------------
    @property
    def faulted(self) -> bool:
        """True once any fault was recorded."""
        return bool(self.faults)

    def all_known(self) -> bool:
        """Every drive has reported a statusword."""
        return all(s is not None for s in self.drive_state.values())

    def all_in(self, state: PowerState) -> bool:
        """Every drive is in *state*."""
        return all(s is state for s in self.drive_state.values())

    def enable_step(self) -> dict[int, int]:
        """Controlwords that move each drive one step towards operation enabled.

        A drive in fault gets one fault reset; a second fault ends enabling with a fault.
        """
        out: dict[int, int] = {}
        for n, state in self.drive_state.items():
            if state is None:
                continue
            cw = _NEXT_CONTROLWORD[state]
            if cw is Controlword.fault_reset:
                if n in self._fault_reset_sent:
                    self.fault(
                        FaultReason.ENABLE_REFUSED, None, node=n, detail="drive stays in fault after a fault reset"
                    )
                    continue
                self._fault_reset_sent.add(n)
            if cw is not None:
                out[n] = int(cw)
        return out
