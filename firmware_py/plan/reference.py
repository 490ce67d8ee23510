"""Paper B's joint trajectories (section 6 of Liu et al. 2009), with exact derivatives.

For joint i, in degrees as the paper writes them:

    qd_i(t) = A_i s_i(t) + B_i s_i(t) sin(w_i t) + C_i,      s_i(t) = 1 - exp(-a_i t^3)

    joint 1: A = 60, B = 20, w = 6 rad/s, a = 3 s^-3, C = 5
    joint 2: A = 75, B = 105, w = 1.5 rad/s, a = 2 s^-3, C = 10

The arm starts at q = 0, so the initial errors are C_1 = 5 deg and C_2 = 10 deg. Derivatives are
exact: ``s' = 3 a t^2 E``, ``s'' = (6 a t - 9 a^2 t^4) E`` with ``E = exp(-a t^3)``. Before t = 0 the
reference holds its t = 0 value.

For the a-priori torque bound (eq. 4) the maxima over every t >= 0 are needed. After the transient
(``E < 1e-12``) every joint is periodic; when the frequencies are commensurate (the paper's 6 and
1.5 rad/s: common period 2 pi / 1.5 = 4.19 s) the whole reference is periodic, so a grid over
``[0, transient + common period]`` sees every value it will ever take (:attr:`ArmReference.horizon_s`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import reduce

from canrig.runtime.configfile import require

__all__ = ["ArmReference", "ArmReferenceParams"]

_N = 2  # joints of paper B's arm


@dataclass(frozen=True)
class ArmReferenceParams:
    """Table ``[controller.reference]``: one value per joint in each list."""

    #: A_i, the step the reference rises by (deg).
    step_deg: tuple[float, ...] = (60.0, 75.0)
    #: B_i, amplitude of the sine riding on it (deg).
    sine_deg: tuple[float, ...] = (20.0, 105.0)
    #: w_i, frequency of the sine (rad/s).
    omega_rad_s: tuple[float, ...] = (6.0, 1.5)
    #: a_i, rate of the start-up envelope 1 - exp(-a t^3) (1/s^3).
    rate_per_s3: tuple[float, ...] = (3.0, 2.0)
    #: C_i, offset: the reference at t = 0, hence the initial error from q = 0 (deg).
    offset_deg: tuple[float, ...] = (5.0, 10.0)

    def __post_init__(self) -> None:
        for key in ("step_deg", "sine_deg", "omega_rad_s", "rate_per_s3", "offset_deg"):
            v = getattr(self, key)
            require(len(v) == _N, key, list(v), f"must have one value per joint ({_N})")
        for key in ("omega_rad_s", "rate_per_s3"):
            v = getattr(self, key)
            require(all(x > 0 for x in v), key, list(v), "every value must be > 0")


class ArmReference:
    """``t -> (qd, qd', qd'')`` for every joint (rad, rad/s, rad/s^2).

    :param p: the trajectory parameters.
    """

    def __init__(self, p: ArmReferenceParams) -> None:
        d = math.pi / 180.0
        self.params = p
        self.n = len(p.step_deg)
        self._joints = tuple(
            (p.step_deg[i] * d, p.sine_deg[i] * d, p.omega_rad_s[i], p.rate_per_s3[i], p.offset_deg[i] * d)
            for i in range(self.n)
        )

    def __call__(self, t: float) -> tuple[list[float], list[float], list[float]]:
        """``(qd, qd', qd'')`` at time *t* (s), one entry per joint."""
        t = max(t, 0.0)
        pos, vel, acc = [], [], []
        for step, amp, w, a, off in self._joints:
            e = math.exp(-a * t**3)
            s, s1, s2 = 1.0 - e, 3.0 * a * t * t * e, (6.0 * a * t - 9.0 * a * a * t**4) * e
            sn, cs = math.sin(w * t), math.cos(w * t)
            pos.append(step * s + amp * s * sn + off)
            vel.append(step * s1 + amp * (s1 * sn + s * w * cs))
            acc.append(step * s2 + amp * (s2 * sn + 2.0 * s1 * w * cs - s * w * w * sn))
        return pos, vel, acc

    @property
    def transient_s(self) -> float:
        """Time after which every start-up envelope is 1 within 1e-12 (s)."""
        return float(max((math.log(1e12) / j[3]) ** (1.0 / 3.0) for j in self._joints))

    @property
    def common_period_s(self) -> float | None:
        """Period of the whole reference after the transient (s); ``None`` if the frequencies are
        not commensurate (ratios p/q with q <= 1000)."""
        ws = [j[2] for j in self._joints if j[1] != 0.0]
        if not ws:
            return 0.0
        ratios = []
        for w in ws:
            r = Fraction(w / ws[0]).limit_denominator(1000)
            if abs(float(r) - w / ws[0]) > 1e-9 * (w / ws[0]):
                return None
            ratios.append(r)
        num = reduce(math.gcd, (r.numerator for r in ratios))
        den = reduce(lambda x, y: x * y // math.gcd(x, y), (r.denominator for r in ratios))
        base = ws[0] * num / den  # every w_i is an integer multiple of this
        return 2.0 * math.pi / base

    @property
    def horizon_s(self) -> float | None:
        """``transient + common period``: a grid over ``[0, horizon]`` covers every value the
        reference takes for t >= 0 (``None`` if it is not periodic)."""
        period = self.common_period_s
        return None if period is None else self.transient_s + period
