"""SEA laws that misbehave on purpose (tests/test_law_plugins.py): each must end in a safe stop
or be clamped, never reach a drive as asked."""

from __future__ import annotations

from dataclasses import dataclass

from canrig.firmware_py.laws.protocol import SeaInput


@dataclass(frozen=True)
class FailParams:
    """Table ``[controller.law]``."""

    #: The tick from which the law misbehaves.
    from_tick: int = 100


class _Base:
    Params = FailParams

    def __init__(self, params: FailParams, period_s: float) -> None:
        self.from_s = params.from_tick * period_s
        self.period_s = period_s

    def reset(self) -> None:
        pass

    def _pd(self, x: SeaInput) -> float:
        return 8.0 * (x.theta_d_rad - x.theta_rad) - 1.8 * x.theta_dot_rad_s


class Raises(_Base):
    def update(self, x: SeaInput) -> float:
        if x.t_s >= self.from_s - self.period_s / 2:
            raise ZeroDivisionError("the user's bug")
        return self._pd(x)


class ReturnsNan(_Base):
    def update(self, x: SeaInput) -> float:
        return float("nan") if x.t_s >= self.from_s - self.period_s / 2 else self._pd(x)


class ReturnsInf(_Base):
    def update(self, x: SeaInput) -> float:
        return float("inf") if x.t_s >= self.from_s - self.period_s / 2 else self._pd(x)


class Greedy(_Base):
    """Asks for ten times the limit (20 Nm by default) in the direction of the target."""

    def update(self, x: SeaInput) -> float:
        return 200.0 if x.theta_rad < x.theta_d_rad else -200.0
