"""The limiter: the last stage before a command leaves, whatever the law asked for."""

from __future__ import annotations

import math

__all__ = ["TorqueLimiter"]


class TorqueLimiter:
    """Clamp torque demands to +/- *limit_nm*; a non-finite demand becomes 0 and is counted.

    :param limit_nm: symmetric limit (Nm), > 0.
    :ivar peak_demand_nm: largest ``|demand|`` seen (what the law asked for).
    :ivar peak_command_nm: largest ``|command|`` sent.
    :ivar hits: ticks on which the demand exceeded the limit.
    :ivar non_finite: ticks on which the demand was NaN or infinite.
    """

    def __init__(self, limit_nm: float) -> None:
        if not limit_nm > 0:
            raise ValueError(f"limit_nm = {limit_nm}: must be > 0")
        self.limit_nm = float(limit_nm)
        self.reset()

    def reset(self) -> None:
        """Clear the statistics."""
        self.peak_demand_nm = 0.0
        self.peak_command_nm = 0.0
        self.hits = 0
        self.non_finite = 0

    def __call__(self, demand_nm: float) -> float:
        """The command for *demand_nm*."""
        if not math.isfinite(demand_nm):
            self.non_finite += 1
            return 0.0
        a = abs(demand_nm)
        if a > self.peak_demand_nm:
            self.peak_demand_nm = a
        lim = self.limit_nm
        if a > lim:
            self.hits += 1
            cmd = lim if demand_nm > 0 else -lim
        else:
            cmd = demand_nm
        if abs(cmd) > self.peak_command_nm:
            self.peak_command_nm = abs(cmd)
        return cmd
