"""The drive's watchdogs (CiA 301/402 behaviour, as ODrive and moteus users know it: a fault is
latched until an explicit fault reset).

Per drive, counted in SYNC periods so lockstep runs stay deterministic:

- **command timeout** (CiA 301 RPDO deadline monitoring): no valid torque command for
  ``command_timeout_syncs`` consecutive SYNCs while operation enabled -> fault (EMCY 0x8250 RPDO
  timeout); the node sets it from the event timer (sub 5) of the RPDO that maps the target torque,
  0 (off) at power-on;
- **heartbeat consumer**: no controller heartbeat for ``heartbeat_timeout_syncs`` SYNCs while
  operation enabled -> fault (EMCY 0x8130 heartbeat error); 0 disables it.

The SYNC-loss watchdog needs wall time, so it lives in the I/O layer
(:class:`canrig.rig_sim.service.RigService`), which calls :meth:`canrig.rig_sim.node.RigNode.sync_lost`.
"""

from __future__ import annotations

from canrig.runtime.faults import FaultReason

__all__ = ["DriveWatchdog"]


class DriveWatchdog:
    """Command and heartbeat supervision of one drive.

    :param command_timeout_syncs: SYNCs without a valid command that fault the drive (0: off).
    :param heartbeat_timeout_syncs: SYNCs without a controller heartbeat that fault it (0: off).
    """

    def __init__(self, command_timeout_syncs: int, heartbeat_timeout_syncs: int) -> None:
        self.command_timeout = command_timeout_syncs
        self.heartbeat_timeout = heartbeat_timeout_syncs
        self.reset(0)

    def reset(self, periods: int) -> None:
        """Re-arm (at enable, or after a fault reset) at rig period count *periods*."""
        self.since_command = 0
        self.since_heartbeat = 0
        #: Period count at which the last valid command was latched.
        self.last_valid_period = periods

    def heartbeat(self) -> None:
        """The controller's heartbeat arrived."""
        self.since_heartbeat = 0

    def on_sync(self, enabled: bool, got_command: bool, elapsed: int, periods: int) -> FaultReason | None:
        """Account one SYNC (*elapsed* periods since the previous one).

        :returns: :attr:`~FaultReason.COMMAND_TIMEOUT` or :attr:`~FaultReason.HEARTBEAT_LOST` when the drive must
            fault, else ``None``.
        """
        if not enabled:
            self.reset(periods)
            return None
        if got_command:
            self.since_command = 0
            self.last_valid_period = periods
        else:
            self.since_command += elapsed
        self.since_heartbeat += elapsed
        if self.command_timeout and self.since_command >= self.command_timeout:
            return FaultReason.COMMAND_TIMEOUT
        if self.heartbeat_timeout and self.since_heartbeat > self.heartbeat_timeout:
            return FaultReason.HEARTBEAT_LOST
        return None
