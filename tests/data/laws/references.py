"""Reference plug-ins for the tests: a slow sine for the SEA link, a hold-then-move for the arm."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class SineParams:
    """Table ``[controller.reference]``."""

    #: Amplitude of the link's sine (rad).
    amplitude_rad: float = 0.3
    #: Its frequency (rad/s).
    omega_rad_s: float = 2.0


class LinkSine:
    """q_d = A (1 - cos w t): starts at rest at 0."""

    Params = SineParams

    def __init__(self, params: SineParams, period_s: float) -> None:
        self.a, self.w = params.amplitude_rad, params.omega_rad_s

    def __call__(self, t_s: float) -> tuple[tuple[float], tuple[float], tuple[float]]:
        a, w = self.a, self.w
        return (a * (1 - math.cos(w * t_s)),), (a * w * math.sin(w * t_s),), (a * w * w * math.cos(w * t_s),)


class ArmSteps:
    """Both joints to (0.2, -0.1) rad along a smoothstep over 1 s, then at rest."""

    Params = None
    motion_end_s = 1.0

    def __init__(self, params: None, period_s: float) -> None:
        pass

    def __call__(self, t_s: float) -> tuple[list[float], list[float], list[float]]:
        s = min(max(t_s, 0.0), 1.0)
        pos, vel, acc = 3 * s * s - 2 * s**3, (6 * s - 6 * s * s) if t_s < 1 else 0.0, (6 - 12 * s) if t_s < 1 else 0.0
        ends = (0.2, -0.1)
        return [e * pos for e in ends], [e * vel for e in ends], [e * acc for e in ends]
