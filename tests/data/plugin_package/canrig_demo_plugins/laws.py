"""``demo-pd``: PD + static gravity compensation for the SEA; ``demo-ramp``: a link ramp."""

from __future__ import annotations

import math
from dataclasses import dataclass

from canrig.firmware_py.laws.protocol import SeaInput


@dataclass(frozen=True)
class DemoPDParams:
    """Table ``[controller.law]``."""

    #: (Nm/rad)
    kp: float = 8.0
    #: (Nm s/rad)
    kd: float = 1.8
    #: G = m g l (Nm)
    gravity_nm: float = 6.7


class DemoPD:
    Params = DemoPDParams
    plants = ("sea",)

    def __init__(self, params: DemoPDParams, period_s: float) -> None:
        self.p = params

    def reset(self) -> None:
        pass

    def update(self, x: SeaInput) -> float:
        p = self.p
        return (
            p.kp * (x.theta_d_rad - x.theta_rad)
            + p.kd * (x.theta_d_dot_rad_s - x.theta_dot_rad_s)
            + p.gravity_nm * math.sin(x.q_d_rad)
        )


class DemoRamp:
    """q_d rises at 0.2 rad/s to 0.4 rad, then holds."""

    Params = None
    motion_end_s = 2.0

    def __init__(self, params: None, period_s: float) -> None:
        pass

    def __call__(self, t_s: float) -> tuple[tuple[float], tuple[float], tuple[float]]:
        t = min(max(t_s, 0.0), 2.0)
        return (0.2 * t,), (0.2 if 0.0 <= t_s < 2.0 else 0.0,), (0.0,)
