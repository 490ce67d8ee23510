"""Velocity estimation by backward differences (as paper A's experiments do).

``v_k = (x_k - x_{k-1}) / T`` with ``v_0 = 0``; the period ``T`` is the fixed control period, never
a measured time, so the estimate is a pure function of the samples.
"""

from __future__ import annotations

__all__ = ["BackwardDifference"]


class BackwardDifference:
    """Backward-difference velocity of *n* channels.

    :param n: number of channels.
    :param period_s: sample period T (s), > 0.
    """

    def __init__(self, n: int, period_s: float) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s = {period_s}: must be > 0")
        self.n = n
        self._inv_t = 1.0 / period_s
        self._prev: list[float] | None = None
        self.velocity: list[float] = [0.0] * n

    def reset(self) -> None:
        """Forget the history: the next update returns zero velocity."""
        self._prev = None
        self.velocity = [0.0] * self.n

    def update(self, positions: list[float], elapsed_periods: int = 1) -> list[float]:
        """Feed positions (rad) of this tick; returns the velocities (rad/s).

        :param elapsed_periods: periods since the previous sample (more than 1 after a skipped
            or held tick).
        """
        prev = self._prev
        if prev is None:
            self.velocity = [0.0] * self.n
        else:
            inv = self._inv_t / elapsed_periods
            self.velocity = [(p - q) * inv for p, q in zip(positions, prev)]
        self._prev = list(positions)
        return self.velocity
