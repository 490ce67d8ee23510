"""A Copley-like CiA 402 drive in cyclic synchronous torque mode.

The drive runs the CiA 402 power state machine from the controlword bits (switch on, enable
voltage, quick stop, enable operation, fault reset), applies torque only in *operation enabled*,
clamps it to its peak and reports the clamp in statusword bit 11 (internal limit active).
Commands are latched at SYNC (see :class:`canrig.rig_sim.node.RigNode`).
"""

from __future__ import annotations

from canrig.dbc.canopen import PowerState, StatusBits

__all__ = ["Drive"]

_CW_SWITCH_ON = 0x01
_CW_ENABLE_VOLTAGE = 0x02
_CW_QUICK_STOP = 0x04  # active low
_CW_ENABLE_OPERATION = 0x08
_CW_FAULT_RESET = 0x80
#: Statusword bit 11, and the enabled state (read every SYNC: plain names, no enum lookups).
_LIMIT = int(StatusBits.INTERNAL_LIMIT_ACTIVE)
_ENABLED = PowerState.OPERATION_ENABLED


class Drive:
    """One drive node.

    :param node_id: CANopen node id.
    :param peak_torque_nm: clamp applied to every command (Nm, > 0).
    """

    def __init__(self, node_id: int, peak_torque_nm: float) -> None:
        if not peak_torque_nm > 0:
            raise ValueError(f"peak_torque_nm = {peak_torque_nm}: must be > 0")
        self.node_id = node_id
        self.peak_torque_nm = float(peak_torque_nm)
        self.state = PowerState.SWITCH_ON_DISABLED
        self.error_code = 0
        #: Torque latched at the last SYNC, before clamping (Nm).
        self.command_nm = 0.0
        #: Torque applied to the plant (Nm): clamped, and 0 unless operation enabled.
        self.torque_nm = 0.0
        self.limit_active = False
        #: SYNC periods in which the command was clamped.
        self.saturations = 0
        self._last_cw = 0

    # -- power state machine ---------------------------------------------------------------
    def apply_controlword(self, cw: int) -> None:
        """Run the CiA 402 transitions for controlword *cw* (acts immediately)."""
        rising_reset = bool(cw & _CW_FAULT_RESET) and not (self._last_cw & _CW_FAULT_RESET)
        self._last_cw = cw
        s = self.state
        if s is PowerState.FAULT:
            if rising_reset:
                self.state = PowerState.SWITCH_ON_DISABLED
                self.error_code = 0
            return
        if not cw & _CW_ENABLE_VOLTAGE or not cw & _CW_QUICK_STOP:  # disable voltage
            self.state = PowerState.SWITCH_ON_DISABLED
        elif not cw & _CW_SWITCH_ON:  # shutdown: 0b0110
            if s in (PowerState.SWITCH_ON_DISABLED, PowerState.SWITCHED_ON, PowerState.OPERATION_ENABLED):
                self.state = PowerState.READY_TO_SWITCH_ON
        elif not cw & _CW_ENABLE_OPERATION:  # switch on / disable operation: 0b0111
            if s in (PowerState.READY_TO_SWITCH_ON, PowerState.OPERATION_ENABLED):
                self.state = PowerState.SWITCHED_ON
        else:  # enable operation: 0b1111
            if s is PowerState.SWITCHED_ON:
                self.state = PowerState.OPERATION_ENABLED
            elif s is PowerState.READY_TO_SWITCH_ON:
                self.state = PowerState.SWITCHED_ON  # CiA 402 transition 3, then 4 on the next
        if self.state is not PowerState.OPERATION_ENABLED:
            self.torque_nm = 0.0
            self.limit_active = False

    def fault(self, error_code: int) -> None:
        """Enter FAULT with *error_code*: torque goes to zero and stays there until reset."""
        self.state = PowerState.FAULT
        self.error_code = error_code
        self.torque_nm = 0.0
        self.command_nm = 0.0
        self.limit_active = False

    @property
    def enabled(self) -> bool:
        """True in operation enabled."""
        return self.state is _ENABLED

    @property
    def statusword(self) -> int:
        """CiA 402 statusword of the current state (bit 11 when the clamp is active)."""
        word: int = self.state._value_  # the member's value (Enum's sunder attribute: no property call)
        return word | _LIMIT if self.limit_active else word

    # -- torque path -----------------------------------------------------------------------
    def latch(self, command_nm: float) -> None:
        """Latch a torque command at SYNC; clamp it; apply it only when enabled."""
        self.command_nm = command_nm
        if self.state is not _ENABLED:
            self.torque_nm = 0.0
            self.limit_active = False
            return
        peak = self.peak_torque_nm
        if command_nm > peak:
            self.torque_nm, self.limit_active = peak, True
        elif command_nm < -peak:
            self.torque_nm, self.limit_active = -peak, True
        else:
            self.torque_nm, self.limit_active = command_nm, False
        if self.limit_active:
            self.saturations += 1
