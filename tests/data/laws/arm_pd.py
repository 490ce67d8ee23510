"""A PD + gravity law for the two-link arm against the public protocol (one torque per joint)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from canrig.firmware_py.laws.protocol import ArmInput


@dataclass(frozen=True)
class ArmPDParams:
    """Table ``[controller.law]``."""

    #: Proportional gains per joint (Nm/rad).
    kp: tuple[float, ...] = (60.0, 15.0)
    #: Derivative gains per joint (Nm s/rad).
    kd: tuple[float, ...] = (8.0, 2.0)
    #: g1, g2 of G(q) (Nm).
    gravity_nm: tuple[float, ...] = (48.02, 1.96)


class ArmPD:
    Params = ArmPDParams
    plants = ("arm2",)

    def __init__(self, params: ArmPDParams, period_s: float) -> None:
        self.p = params

    def reset(self) -> None:
        pass

    def update(self, x: ArmInput) -> tuple[float, float]:
        p, q = self.p, x.q_rad
        g1, g2 = p.gravity_nm
        grav = (g1 * math.sin(q[0]) + g2 * math.sin(q[0] + q[1]), g2 * math.sin(q[0] + q[1]))
        return tuple(  # type: ignore[return-value]
            p.kp[i] * (x.qd_rad[i] - q[i]) + p.kd[i] * (x.qd_dot_rad_s[i] - x.q_dot_rad_s[i]) + grav[i]
            for i in range(2)
        )
