"""A Copley-like CiA 402 drive in cyclic synchronous torque mode.

The drive runs the CiA 402 power state machine (CiA 402 / IEC 61800-7-201, transitions 0-16) from
the controlword, applies torque only while its bridge is on (operation enabled, and while a quick
stop or a fault reaction ramps the torque down), clamps it to the torque limit (0x6072 and the
rig's peak) and passes it through the power stage (:mod:`canrig.rig_sim.power`: current limits,
I²t foldback, rate limit, current-loop lag). Statusword bit 11 (internal limit active) is set while
any limit acts. Commands are latched at SYNC (see :class:`canrig.rig_sim.node.RigNode`), and
every ramp advances by the SYNC period the node passes: the drive reads no clock.

Controlword commands (bits 7, 3, 2, 1, 0; CiA 402): shutdown ``0xxx x110``, switch on ``0xxx
0111``, switch on + enable operation ``0xxx 1111`` (transitions 3 + 4), enable operation ``0xxx
1111``, disable operation ``0xxx 0111``, disable voltage ``0xxx xx0x``, quick stop ``0xxx x01x``,
fault reset: the rising edge of bit 7.

Quick stop (0x605A) in cyclic synchronous torque: 0 switches the bridge off at once (transition
11 then 12); 1 and 2 ramp the torque to zero at the torque slope 0x6087 and then switch the bridge
off (12); 5 and 6 ramp and stay in quick stop active (holding zero torque; enable operation
resumes, transition 16); 3, 4 (7, 8), "stop at the current (voltage) limit", take the torque to zero
at once and then act as 2 (6). Fault reaction (0x605E): 0 switches the bridge off at once; 1 and 2
ramp at 0x6087 in fault reaction active, then FAULT (14); 3 and 4 zero the torque at once.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from canrig.dbc.canopen import PowerState, StatusBits
from canrig.rig_sim.power import PowerStage, StageRating

__all__ = ["Drive", "StopSetup"]

_CW_FAULT_RESET = 0x80
#: Statusword bit 11, and the enabled state (read every SYNC: plain names, no enum lookups).
_LIMIT = int(StatusBits.INTERNAL_LIMIT_ACTIVE)
_ENABLED = PowerState.OPERATION_ENABLED
_QSA = PowerState.QUICK_STOP_ACTIVE
_FRA = PowerState.FAULT_REACTION_ACTIVE
_S = PowerState

#: A stage that never limits (a drive built without objects: the rig's peak clamp only).
_IDEAL = StageRating(1.0, float("inf"), float("inf"), 1.0)


class StopSetup:
    """How the drive stops: 0x605A, 0x605E and the torque slope 0x6087 in Nm/s."""

    __slots__ = ("fault_reaction", "quick_stop", "torque_slope_nm_per_s")

    def __init__(self, quick_stop: int = 2, fault_reaction: int = 0, torque_slope_nm_per_s: float = 100.0) -> None:
        self.quick_stop = quick_stop
        self.fault_reaction = fault_reaction
        self.torque_slope_nm_per_s = torque_slope_nm_per_s


class Drive:
    """One drive node.

    :param node_id: CANopen node id.
    :param peak_torque_nm: clamp applied to every command (Nm, > 0).
    :param rating: its power stage (default: ideal, no current limit).
    """

    def __init__(self, node_id: int, peak_torque_nm: float, rating: StageRating | None = None) -> None:
        if not peak_torque_nm > 0:
            raise ValueError(f"peak_torque_nm = {peak_torque_nm}: must be > 0")
        self.node_id = node_id
        self.peak_torque_nm = float(peak_torque_nm)
        self.stage = PowerStage(rating or _IDEAL)
        self.stop = StopSetup()
        self.error_code = 0
        #: Torque latched at the last SYNC, before clamping (Nm).
        self.command_nm = 0.0
        #: Torque applied to the plant (Nm): limited, and 0 unless the bridge is on.
        self.torque_nm = 0.0
        self.limit_active = False
        #: SYNC periods in which a limit acted; of them, those in which the I²t foldback acted.
        self.saturations = 0
        self.foldback_syncs = 0
        #: CiA 402 transitions taken by the last call that took any (0 and 1 at power-on: the
        #: self-test passed; :meth:`latch` ends a ramp with 12 or 14).
        self.taken: list[int] = [0]
        self._last_cw = 0
        self._ramp_nm = self._ramp_from_nm = self._ramp_s = 0.0
        self.state = PowerState.NOT_READY_TO_SWITCH_ON
        self._go(PowerState.SWITCH_ON_DISABLED, 1)

    def configure(self, get: Callable[[int], Any]) -> None:
        """Take the stop setup (0x605A, 0x605E, 0x6087) and the power stage from the objects, read
        with ``get(index)``; the state, the I²t sum and the torque are kept."""
        nm_per_permille = int(get(0x6076)) / 1e6
        self.stop = StopSetup(int(get(0x605A)), int(get(0x605E)), int(get(0x6087)) * nm_per_permille)
        self.stage.configure(StageRating.from_objects(get))

    def _go(self, state: PowerState, transition: int) -> None:
        self.state = state
        self.taken.append(transition)

    # -- power state machine ---------------------------------------------------------------
    def apply_controlword(self, cw: int) -> None:
        """Run the CiA 402 transitions for controlword *cw* (acts immediately)."""
        self.taken = []
        rising_reset = bool(cw & _CW_FAULT_RESET) and not (self._last_cw & _CW_FAULT_RESET)
        self._last_cw = cw
        s = self.state
        if s is _S.FAULT:
            if rising_reset:
                self.error_code = 0
                self._go(_S.SWITCH_ON_DISABLED, 15)
            return
        if s is _FRA or s is _S.NOT_READY_TO_SWITCH_ON:
            return  # commands wait for the reaction (the self-test) to end
        low = cw & 0x0F
        if not cw & 0x02:  # disable voltage: xxxx xx0x
            target = {_S.READY_TO_SWITCH_ON: 7, _S.SWITCHED_ON: 10, _ENABLED: 9, _QSA: 12}.get(s)
            if target is not None:
                self._go(_S.SWITCH_ON_DISABLED, target)
        elif not cw & 0x04:  # quick stop: xxxx x01x
            if s is _S.READY_TO_SWITCH_ON or s is _S.SWITCHED_ON:
                self._go(_S.SWITCH_ON_DISABLED, 7 if s is _S.READY_TO_SWITCH_ON else 10)
            elif s is _ENABLED:
                self._quick_stop()
        elif not cw & 0x01:  # shutdown: xxxx x110
            target = {_S.SWITCH_ON_DISABLED: 2, _S.SWITCHED_ON: 6, _ENABLED: 8}.get(s)
            if target is not None:
                self._go(_S.READY_TO_SWITCH_ON, target)
        elif low == 0x07:  # switch on / disable operation: xxxx 0111
            if s is _S.READY_TO_SWITCH_ON:
                self._go(_S.SWITCHED_ON, 3)
            elif s is _ENABLED:
                self._go(_S.SWITCHED_ON, 5)
        else:  # enable operation (switch on + enable operation): xxxx 1111
            if s is _S.READY_TO_SWITCH_ON:
                self._go(_S.SWITCHED_ON, 3)
                self._go(_ENABLED, 4)
            elif s is _S.SWITCHED_ON:
                self._go(_ENABLED, 4)
            elif s is _QSA and self.stop.quick_stop >= 5:
                self._go(_ENABLED, 16)
        if not self.energized:
            self._bridge_off()

    def _quick_stop(self) -> None:
        """Transition 11, and what 0x605A says to do in quick stop active."""
        self._go(_QSA, 11)
        option = self.stop.quick_stop
        if option == 0:
            self._go(_S.SWITCH_ON_DISABLED, 12)
            return
        self._start_ramp(0.0 if option in (3, 4, 7, 8) else self.torque_nm)
        if self._ramp_nm == 0.0:
            self._ramp_done()

    def _ramp_done(self) -> None:
        self.torque_nm = 0.0
        self.stage.reset()
        self.limit_active = False
        if self.state is _FRA:
            self._go(_S.FAULT, 14)
        elif self.stop.quick_stop < 5:
            self._go(_S.SWITCH_ON_DISABLED, 12)

    def fault(self, error_code: int, immediate: bool = False) -> float:
        """A fault (transition 13): the reaction 0x605E, then FAULT (14); torque stays zero there
        until a fault reset.

        :param immediate: switch the bridge off at once whatever 0x605E says (no SYNC is coming to
            clock a ramp: SYNC loss, bus lost).
        :returns: how long the reaction's ramp takes to zero torque (s; 0: at once).
        """
        self.taken = []
        was_on = self.energized
        self.error_code = error_code
        self.command_nm = 0.0
        self._go(_FRA, 13)
        option = self.stop.fault_reaction
        if immediate or not was_on or option not in (1, 2) or self.torque_nm == 0.0:
            self._ramp_done()
            return 0.0
        self._start_ramp(self.torque_nm)
        return abs(self._ramp_nm) / self.stop.torque_slope_nm_per_s

    def _start_ramp(self, from_nm: float) -> None:
        """The torque ramps from *from_nm* to zero at 0x6087, clocked by the SYNCs that follow."""
        self._ramp_nm = self._ramp_from_nm = from_nm
        self._ramp_s = 0.0
        self.torque_nm = from_nm

    def _bridge_off(self) -> None:
        self.torque_nm = 0.0
        self.limit_active = False
        self.stage.reset()

    @property
    def enabled(self) -> bool:
        """True in operation enabled."""
        return self.state is _ENABLED

    @property
    def energized(self) -> bool:
        """The bridge is on: operation enabled, or a quick stop or fault reaction in progress."""
        s = self.state
        return s is _ENABLED or s is _QSA or s is _FRA

    @property
    def statusword(self) -> int:
        """CiA 402 statusword of the current state (bit 11 while a limit acts)."""
        word: int = self.state._value_  # the member's value (Enum's sunder attribute: no property call)
        return word | _LIMIT if self.limit_active else word

    # -- torque path -----------------------------------------------------------------------
    def latch(self, command_nm: float | None, dt_s: float = 0.0) -> None:
        """A SYNC: latch a torque command (``None``: none arrived, the last one holds), advance the
        ramps and the power stage by *dt_s* (the periods since the last SYNC), and apply the torque
        only while the bridge is on.
        """
        if command_nm is not None:
            self.command_nm = command_nm
        s = self.state
        if s is _ENABLED:
            demand = self.command_nm
        elif (s is _QSA or s is _FRA) and self._ramp_nm != 0.0:
            self._ramp_s += dt_s
            start = self._ramp_from_nm
            left = abs(start) - self.stop.torque_slope_nm_per_s * self._ramp_s
            self._ramp_nm = 0.0 if left <= 1e-12 * abs(start) else (left if start > 0 else -left)
            if self._ramp_nm == 0.0:
                self.stage.cool(dt_s)
                self.taken = []
                self._ramp_done()
                return
            demand = self._ramp_nm
        else:
            self.stage.cool(dt_s)
            self._bridge_off()
            return
        stage = self.stage
        self.torque_nm = stage.step(demand, dt_s, self.peak_torque_nm)
        self.limit_active = stage.limited
        if stage.limited:
            self.saturations += 1
            if stage.folded:
                self.foldback_syncs += 1
