"""PD + gravity compensation for the geared pendulum (``examples/pendulum.py``), and its swing-up.

The pendulum has one sensor, the motor encoder, which counts per link turn behind a rigid gear, so
the controller's link angle is the motor's: canrig runs it on the application of its feedback kind
(``sea``: the ``ENCODERS_1`` frame) with ``link_encoder = false``, and the law sees
``q_rad == theta_rad`` and ``q_dot_rad_s == theta_dot_rad_s`` (docs/design.md, "Plant plug-ins").

The law (Takegaki and Arimoto's PD plus gravity compensation, on the measured angle)::

    tau = kp (q_d - q) + kd (q_d' - q') + G sin(q)

and the reference, a quintic swing-up from rest at ``q = 0`` (hanging) to ``target_rad`` in
``duration_s``, at rest at both ends (velocity and acceleration zero)::

    s(u) = 10 u^3 - 15 u^4 + 6 u^5,  u = t / duration_s,  q_d = target_rad s(u)

Run it (``examples/pendulum.toml`` holds the three tables)::

    canrig run --plant examples/pendulum.py:Pendulum --law examples/pendulum_pd.py:PendulumPD \\
        --config examples/pendulum.toml --duration 3
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from canrig.firmware_py.laws.protocol import SeaInput
from canrig.runtime.configfile import require

__all__ = ["PendulumPD", "PendulumPDParams", "SwingUp", "SwingUpParams"]


@dataclass(frozen=True)
class PendulumPDParams:
    """Table ``[controller.law]``: the gains and the controller's gravity model."""

    #: kp, stiffness of the loop (Nm/rad); with J = 0.1 kg m^2, 10 Nm/rad closes it at 10 rad/s.
    kp_nm_per_rad: float = 10.0
    #: kd, damping of the loop (Nm s/rad); 1.9 plus the plant's 0.1 is critical damping at 10 rad/s.
    kd_nm_s_per_rad: float = 1.9
    #: G = m g l, the controller's gravity torque at q = 90 degrees (Nm).
    gravity_nm: float = 2.0

    def __post_init__(self) -> None:
        require(self.kp_nm_per_rad > 0, "kp_nm_per_rad", self.kp_nm_per_rad, "must be > 0")
        require(self.kd_nm_s_per_rad >= 0, "kd_nm_s_per_rad", self.kd_nm_s_per_rad, "must be >= 0")
        require(self.gravity_nm >= 0, "gravity_nm", self.gravity_nm, "must be >= 0")


class PendulumPD:
    """``tau = kp (q_d - q) + kd (q_d' - q') + G sin(q)`` (Nm at the output)."""

    Params: ClassVar[type | None] = PendulumPDParams
    #: Written for a plant of the ``sea`` application's feedback kind (motor encoder).
    plants = ("sea",)
    #: Extra ``samples.csv`` columns.
    log_columns = ("e_rad", "gravity_nm")

    def __init__(self, params: PendulumPDParams, period_s: float) -> None:
        self.p = params
        self.period_s = period_s
        self.reset()

    def reset(self) -> None:
        """No state but the last terms logged."""
        self._e = 0.0
        self._g = 0.0

    def update(self, x: SeaInput) -> float:
        """The torque demand for tick *x* (Nm)."""
        p = self.p
        self._e = x.q_d_rad - x.q_rad
        self._g = p.gravity_nm * math.sin(x.q_rad)
        return p.kp_nm_per_rad * self._e + p.kd_nm_s_per_rad * (x.q_d_dot_rad_s - x.q_dot_rad_s) + self._g

    def log_row(self) -> tuple[float, float]:
        """``e_rad, gravity_nm`` of the last update."""
        return (self._e, self._g)


@dataclass(frozen=True)
class SwingUpParams:
    """Table ``[controller.reference]``: where to and how fast."""

    #: The final link angle (rad; 0 hanging); 60 degrees by default.
    target_rad: float = math.pi / 3
    #: The time the swing-up takes, at rest at both ends (s).
    duration_s: float = 1.0

    def __post_init__(self) -> None:
        require(abs(self.target_rad) < math.pi / 2, "target_rad", self.target_rad, "must be within +/- pi/2")
        require(self.duration_s > 0, "duration_s", self.duration_s, "must be > 0")


class SwingUp:
    """A quintic swing-up from 0 to ``target_rad`` in ``duration_s`` (one joint)."""

    Params: ClassVar[type | None] = SwingUpParams
    plants = ("sea",)

    def __init__(self, params: SwingUpParams, period_s: float) -> None:
        self.p = params
        #: At rest from here on: the metrics measure settling and the residual from this time (s).
        self.motion_end_s = params.duration_s

    def __call__(self, t_s: float) -> tuple[Sequence[float], Sequence[float], Sequence[float]]:
        """``([q_d], [q_d'], [q_d''])`` at *t_s* (rad, rad/s, rad/s^2)."""
        T, a = self.p.duration_s, self.p.target_rad
        u = min(max(t_s / T, 0.0), 1.0)
        s = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
        ds = 30.0 * u**2 * (1.0 - u) ** 2 / T
        dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / T**2
        return (a * s,), (a * ds,), (a * dds,)


if TYPE_CHECKING:  # mypy checks the classes against canrig's law and reference protocols
    from canrig.firmware_py.laws.protocol import SeaLaw
    from canrig.firmware_py.plan.references import Reference

    _LAW: type[SeaLaw] = PendulumPD
    _REFERENCE: type[Reference] = SwingUp
