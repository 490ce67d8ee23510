"""SEA laws that cannot be replay-tested, each for its own reason (tests/test_check_law.py)."""

from __future__ import annotations

import random
import time
from time import perf_counter

import numpy as np

from canrig.firmware_py.laws.protocol import SeaInput


class _PD:
    Params = None
    plants = ("sea",)

    def __init__(self, params: None, period_s: float) -> None:
        self.period_s = period_s

    def reset(self) -> None:
        pass

    def pd(self, x: SeaInput) -> float:
        return 8.0 * (x.theta_d_rad - x.theta_rad) - 1.8 * x.theta_dot_rad_s


class Clean(_PD):
    """Deterministic; seeds its own generator (its draws repeat)."""

    def __init__(self, params: None, period_s: float) -> None:
        super().__init__(params, period_s)
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(7)

    def update(self, x: SeaInput) -> float:
        return self.pd(x) + 1e-3 * float(self.rng.standard_normal())


class ReadsMonotonic(_PD):
    def update(self, x: SeaInput) -> float:
        self.t = time.monotonic()
        return self.pd(x)


class ReadsPerfCounter(_PD):
    def update(self, x: SeaInput) -> float:
        self.t = perf_counter()  # imported by name when the file loaded
        return self.pd(x)


class DrawsRandom(_PD):
    def update(self, x: SeaInput) -> float:
        return self.pd(x) + 1e-3 * random.random()


class UnseededGenerator(_PD):
    def __init__(self, params: None, period_s: float) -> None:
        super().__init__(params, period_s)
        self.rng = np.random.default_rng()

    def update(self, x: SeaInput) -> float:
        return self.pd(x) + 1e-3 * float(self.rng.standard_normal())


_CALLS = [0]


class ModuleState(_PD):
    """Counts ticks in a module global: a second instance starts where the first stopped."""

    def update(self, x: SeaInput) -> float:
        _CALLS[0] += 1
        return self.pd(x) + (1.0 if _CALLS[0] > 300 else 0.0)


class ForgetsReset(_PD):
    """An integral that reset() does not clear."""

    def __init__(self, params: None, period_s: float) -> None:
        super().__init__(params, period_s)
        self.integral = 0.0

    def update(self, x: SeaInput) -> float:
        self.integral += self.period_s * (x.theta_d_rad - x.theta_rad)
        return self.pd(x) + 2.0 * self.integral
