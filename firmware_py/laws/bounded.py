"""Paper B's position-feedback tracking laws for an n-joint arm (Liu et al. 2009).

With ``e = qd - q``, the pseudo-velocity error xi of eq. 2 (no velocity is measured) and the
controller's model:

    tau = M(q) qd'' + C(q, qd') qd' + G(q) + Fv qd'  +  Kp phi(Ke e) + Kd phi(Kxi xi)     (eq. 3)

- ``atan`` (eq. 20, the paper's law): ``phi = arctan`` with error gains Ke, Kxi >= 1; ``|phi| < p = pi/2``.
  (The paper writes "tan"; it means arctan, Fig. 1.)
- ``tanh`` (eq. 22, Santibanez and Kelly): ``Kp tanh(e) + Kd tanh(xi)``, i.e. phi = tanh with
  Ke = Kxi = I; ``|phi| < p = 1``.
- ``linear`` (eq. 21, Loria and Ortega): ``Kp e + Kd xi``: no saturation, hence no a-priori bound.

Paper gains (section 6): Kp = diag(4.5, 4), Kd = diag(1.5, 0.5), Ke = Kxi = diag(3, 2).
Gains are lists, one value per joint.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from canrig.runtime.configfile import require

__all__ = ["SATURATION_LEVEL", "AtanGains", "BoundedTrackingLaw", "LinearGains", "TanhGains"]

_N = 2  # joints of paper B's arm


def _check(gains: Any, positive: tuple[str, ...], at_least_one: tuple[str, ...] = ()) -> None:
    """One value per joint; *positive* gains > 0, *at_least_one* gains >= 1 (conditions of eq. 3)."""
    for key in positive + at_least_one:
        v = getattr(gains, key)
        require(len(v) == _N, key, list(v), f"must have one value per joint ({_N})")
        if key in at_least_one:
            require(all(x >= 1.0 for x in v), key, list(v), "every value must be >= 1 (eq. 3 of Liu 2009)")
        else:
            require(all(x > 0 for x in v), key, list(v), "every value must be > 0 (eq. 3 of Liu 2009)")


@dataclass(frozen=True)
class AtanGains:
    """Table ``[controller.atan]``: eq. 20 of Liu 2009."""

    #: Kp per joint: Kp atan(Ke e) is at most Kp pi/2 (Nm).
    kp: tuple[float, ...] = (4.5, 4.0)
    #: Kd per joint: Kd atan(Kxi xi) is at most Kd pi/2 (Nm).
    kd: tuple[float, ...] = (1.5, 0.5)
    #: Ke, error gain inside the saturation (>= 1).
    ke: tuple[float, ...] = (3.0, 2.0)
    #: K_xi, pseudo-velocity gain inside the saturation (>= 1).
    kxi: tuple[float, ...] = (3.0, 2.0)

    def __post_init__(self) -> None:
        _check(self, ("kp", "kd"), ("ke", "kxi"))


@dataclass(frozen=True)
class TanhGains:
    """Table ``[controller.tanh]``: eq. 22 of Liu 2009."""

    #: Kp per joint: Kp tanh(e) is at most Kp (Nm).
    kp: tuple[float, ...] = (4.5, 4.0)
    #: Kd per joint: Kd tanh(xi) is at most Kd (Nm).
    kd: tuple[float, ...] = (1.5, 0.5)

    def __post_init__(self) -> None:
        _check(self, ("kp", "kd"))


@dataclass(frozen=True)
class LinearGains:
    """Table ``[controller.linear]``: eq. 21 of Liu 2009."""

    #: Kp per joint, on the position error e (Nm/rad); unbounded: the limiter clamps.
    kp: tuple[float, ...] = (4.5, 4.0)
    #: Kd per joint, on the pseudo-velocity xi (Nm s/rad).
    kd: tuple[float, ...] = (1.5, 0.5)

    def __post_init__(self) -> None:
        _check(self, ("kp", "kd"))


#: Saturation function -> ``p = sup |phi|`` (property Q3); ``None``: unbounded.
SATURATION_LEVEL: dict[str, float | None] = {"atan": math.pi / 2.0, "tanh": 1.0, "linear": None}

_PHI: dict[str, Callable[[float], float]] = {"atan": math.atan, "tanh": math.tanh, "linear": lambda x: x}


class BoundedTrackingLaw:
    """Eq. 3 with the saturation *kind* (``atan``, ``tanh`` or ``linear``).

    :param kind: a key of :data:`SATURATION_LEVEL`.
    :param gains: :class:`AtanGains` for ``atan``; :class:`TanhGains`/:class:`LinearGains` (Ke = Kxi = 1).
    :param model: the controller's model, with ``feedforward(q, qd, qd', qd'')``.

    Terms of the last update, per joint: :attr:`feedforward_nm`, :attr:`p_term_nm`, :attr:`d_term_nm`.
    """

    def __init__(self, kind: str, gains: Any, model: Any) -> None:
        if kind not in _PHI:
            raise ValueError(f"unknown saturation {kind!r} (valid: {', '.join(_PHI)})")
        self.kind = kind
        self.gains = gains
        self.model = model
        self.phi = _PHI[kind]
        n = len(gains.kp)
        self.kp = tuple(gains.kp)
        self.kd = tuple(gains.kd)
        self.ke = tuple(getattr(gains, "ke", (1.0,) * n))
        self.kxi = tuple(getattr(gains, "kxi", (1.0,) * n))
        #: ``p = sup |phi|`` (``None`` for the linear law).
        self.level = SATURATION_LEVEL[kind]
        self.reset()

    def reset(self) -> None:
        """No state of its own (the filter holds r); clears the logged terms."""
        n = len(self.kp)
        self.feedforward_nm = [0.0] * n
        self.p_term_nm = [0.0] * n
        self.d_term_nm = [0.0] * n

    @property
    def feedback_bound_nm(self) -> tuple[float, ...] | None:
        """``(kp_i + kd_i) p`` per joint: the most the feedback terms can add (``None`` if unbounded)."""
        if self.level is None:
            return None
        return tuple((kp + kd) * self.level for kp, kd in zip(self.kp, self.kd))

    def update(
        self,
        q: Sequence[float],
        qd: Sequence[float],
        qd_dot: Sequence[float],
        qd_ddot: Sequence[float],
        xi: Sequence[float],
    ) -> list[float]:
        """Torque demand per joint (Nm).

        :param q: measured joint positions (rad).
        :param qd: desired positions (rad); *qd_dot*, *qd_ddot* their exact derivatives.
        :param xi: pseudo-velocity errors of eq. 2 (rad/s), from this tick's error.
        """
        phi = self.phi
        ff = self.model.feedforward(q, qd, qd_dot, qd_ddot)
        out = []
        for i in range(len(self.kp)):
            e = qd[i] - q[i]
            p = self.kp[i] * phi(self.ke[i] * e)
            d = self.kd[i] * phi(self.kxi[i] * xi[i])
            self.feedforward_nm[i], self.p_term_nm[i], self.d_term_nm[i] = ff[i], p, d
            out.append(ff[i] + p + d)
        return out
