"""A PD law with static gravity compensation for the SEA, written against the public protocol only
(canrig.firmware_py.laws.protocol), as a user would: the tests run it through --law FILE:CLASS."""

from __future__ import annotations

import math
from dataclasses import dataclass

from canrig.firmware_py.laws.protocol import SeaInput
from canrig.runtime.configfile import require


@dataclass(frozen=True)
class PDParams:
    """Table ``[controller.law]``."""

    #: Proportional gain on the motor error (Nm/rad).
    kp: float = 8.0
    #: Derivative gain on the motor velocity error (Nm s/rad).
    kd: float = 1.8
    #: G = m g l of the link (Nm).
    gravity_nm: float = 6.7

    def __post_init__(self) -> None:
        require(self.kp > 0, "kp", self.kp, "must be > 0")


class PD:
    Params = PDParams
    plants = ("sea",)
    log_columns = ("e_rad",)

    def __init__(self, params: PDParams, period_s: float) -> None:
        self.p = params
        self.e = 0.0

    def reset(self) -> None:
        self.e = 0.0

    def update(self, x: SeaInput) -> float:
        p = self.p
        self.e = x.theta_d_rad - x.theta_rad
        return p.kp * self.e + p.kd * (x.theta_d_dot_rad_s - x.theta_dot_rad_s) + p.gravity_nm * math.sin(x.q_d_rad)

    def log_row(self) -> tuple[float, ...]:
        return (self.e,)
