"""Impulse shaping: a base trajectory convolved with a finite train of impulses.

    theta_d(t) = sum_i A_i g(t - t_i)                          (eq. 6 of Yin et al. 2018)

Both shapers of paper A are such a train: the FIR digital filter (N + 1 impulses spaced T apart,
:mod:`canrig.firmware_py.plan.fir`) and the ZVDD input shaper (4 impulses, :mod:`canrig.firmware_py.plan.zvdd`).
The bare base trajectory is the one-impulse train ``((1, 0),)``. The residual vibration an
undamped mode of frequency ``omega`` keeps after the shaped motion, relative to the unshaped
one, is

    V(omega) = | sum_i A_i exp(-j omega t_i) |                  (eqs. 8, 13)

(for the even-symmetric FIR train this is ``|W(phi)|`` of eq. 14). Derivatives of the shaped
trajectory are exact: sums of the base trajectory's exact derivatives.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

__all__ = ["ConstantReference", "ImpulseShaper", "Impulses", "residual_ratio"]

#: An impulse train: ``((A_0, t_0), (A_1, t_1), ...)`` with amplitudes (1) and times (s).
Impulses = tuple[tuple[float, float], ...]

#: A trajectory: ``f(t) -> (position, velocity, acceleration)``.
Trajectory = Callable[[float], tuple[float, float, float]]


def residual_ratio(impulses: Sequence[tuple[float, float]], omega_rad_s: float) -> float:
    """``|sum A_i exp(-j omega t_i)|``: residual amplitude of an undamped mode at *omega*, per
    unit of the unshaped residual (eqs. 8, 13 of Yin 2018 with zeta = 0)."""
    re = sum(a * math.cos(omega_rad_s * t) for a, t in impulses)
    im = sum(a * math.sin(omega_rad_s * t) for a, t in impulses)
    return math.hypot(re, im)


class ImpulseShaper:
    """``theta_d(t) = sum A_i g(t - t_i)`` with exact derivatives.

    :param base: the base trajectory ``g(t) -> (pos, vel, acc)``, at rest after *base_duration_s*.
    :param impulses: ``((A_i, t_i), ...)``, ``t_i >= 0``.
    :param base_duration_s: when the base trajectory comes to rest (s).
    :raises ValueError: for an empty train or a negative impulse time.
    """

    def __init__(self, base: Trajectory, impulses: Sequence[tuple[float, float]], base_duration_s: float) -> None:
        if not impulses:
            raise ValueError("an impulse train needs at least one impulse")
        if min(t for _a, t in impulses) < 0.0:
            raise ValueError(f"impulse times must be >= 0: {impulses}")
        self.base = base
        self.impulses: Impulses = tuple((float(a), float(t)) for a, t in impulses)
        self._amps = tuple(a for a, _t in self.impulses)
        self._delays = tuple(t for _a, t in self.impulses)
        #: Time after which the shaped trajectory is at rest (s).
        self.end_s = base_duration_s + max(self._delays)
        # at rest before 0 and after end_s: the same sums, computed once
        self._rest_after = self._sum(self.end_s + 1.0)
        self._rest_before = self._sum(-1.0)
        self._after = self.end_s + 1e-9

    def __call__(self, t: float) -> tuple[float, float, float]:
        """``(theta_d, theta_d', theta_d'')`` at time *t* (s)."""
        if t >= self._after:
            return self._rest_after
        if t < 0.0:
            return self._rest_before
        return self._sum(t)

    def _sum(self, t: float) -> tuple[float, float, float]:
        shifted: Callable[[Sequence[float], Sequence[float], float], tuple[float, float, float]] | None = getattr(
            self.base, "shifted_sum", None
        )
        if shifted is not None:  # the base writes the sum out itself (same arithmetic, one call)
            return shifted(self._amps, self._delays, t)
        pos = vel = acc = 0.0
        base = self.base
        for c, d in zip(self._amps, self._delays):
            p, v, a = base(t - d)
            pos += c * p
            vel += c * v
            acc += c * a
        return pos, vel, acc


class ConstantReference:
    """A set point as a trajectory: ``(value, 0, 0)`` at every t (what a regulator holds).

    :param value: the set point (rad).
    """

    end_s = 0.0

    def __init__(self, value: float) -> None:
        self.value = value

    def __call__(self, t: float) -> tuple[float, float, float]:
        """``(value, 0, 0)``."""
        return self.value, 0.0, 0.0
