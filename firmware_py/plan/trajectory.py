"""The base motor trajectory of paper A (eq. 37 of Yin et al. 2018).

A rest-to-rest move from ``start`` to ``target`` with constant acceleration ``+a`` on
``[0, t1]`` and ``-a`` on ``(t1, 2 t1]``, ``a = (target - start) / t1^2``; ``t1 = 0.3 s`` in the
paper (``a = 8.667 rad/s^2`` for the 0.780 rad move). Piecewise polynomial, so position, velocity
and acceleration are exact.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from canrig.runtime.configfile import require

__all__ = ["BangBangTrajectory", "BaseTrajectoryParams"]


@dataclass(frozen=True)
class BaseTrajectoryParams:
    """Table ``[controller.trajectory]``."""

    #: t1: duration of the acceleration phase (s); the move lasts 2 t1.
    accel_time_s: float = 0.3

    def __post_init__(self) -> None:
        require(self.accel_time_s > 0, "accel_time_s", self.accel_time_s, "must be > 0")


class BangBangTrajectory:
    """Eq. 37: ``g(t)``, with exact ``g'`` and ``g''``.

    :param start: position at ``t <= 0`` (rad).
    :param target: position at ``t >= 2 t1`` (rad).
    :param accel_time_s: ``t1`` (s).
    """

    def __init__(self, start: float, target: float, accel_time_s: float) -> None:
        if not accel_time_s > 0:
            raise ValueError(f"accel_time_s = {accel_time_s}: must be > 0")
        self.start = start
        self.target = target
        self.t1 = accel_time_s
        self.accel = (target - start) / (accel_time_s * accel_time_s)
        self.duration_s = 2.0 * accel_time_s

    def __call__(self, t: float) -> tuple[float, float, float]:
        """``(g, g', g'')`` at time *t* (s)."""
        t1, a = self.t1, self.accel
        if t <= 0.0:
            return self.start, 0.0, 0.0
        if t <= t1:
            return self.start + 0.5 * a * t * t, a * t, a
        if t < 2.0 * t1:
            r = 2.0 * t1 - t
            return self.target - 0.5 * a * r * r, a * r, -a
        return self.target, 0.0, 0.0

    def shifted_sum(self, amps: Sequence[float], delays: Sequence[float], t: float) -> tuple[float, float, float]:
        """``sum_i amps_i * g(t - delays_i)`` for position, velocity and acceleration: the impulse
        shaper's sum (eq. 6 of Yin 2018) with :meth:`__call__` written out, the same arithmetic in
        the same order (one call per tick instead of one per impulse)."""
        t1, a, start, target = self.t1, self.accel, self.start, self.target
        two_t1 = 2.0 * t1
        pos = vel = acc = 0.0
        for c, d in zip(amps, delays):
            s = t - d
            if s <= 0.0:
                pos += c * start
                vel += c * 0.0
                acc += c * 0.0
            elif s <= t1:
                pos += c * (start + 0.5 * a * s * s)
                vel += c * (a * s)
                acc += c * a
            elif s < two_t1:
                r = two_t1 - s
                pos += c * (target - 0.5 * a * r * r)
                vel += c * (a * r)
                acc += c * -a
            else:
                pos += c * target
                vel += c * 0.0
                acc += c * 0.0
        return pos, vel, acc
