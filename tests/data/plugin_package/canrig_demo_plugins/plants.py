"""``demo-pendulum``: a copy of canrig's examples/pendulum.py registered by this package: a geared
pendulum, motor encoder only.

    J q'' = tau - b q' - G sin(q),        J = J_link + N^2 J_motor

``q`` is the link angle (rad, 0 hanging), ``tau`` the drive's torque at the output (Nm), ``N`` the
gear ratio (motor turns per link turn), ``J_link`` the link's inertia about the joint (m l^2 and
the rest, kg m^2), ``J_motor`` the rotor's inertia (kg m^2; reflected through the gear it counts
N^2 times), ``b`` the viscous friction at the output (Nm s/rad) and ``G = m g l`` the gravity
torque (Nm). The only sensor is the incremental encoder on the motor shaft: ``4 x lines x N``
counts per link turn (quadrature, behind the gear). The drive reports it in ``ENCODERS_1`` as the
SEA's drive does (feedback role ``encoders``); there is no load encoder, so ``load_position`` is 0.

Run it::

    canrig rig --plant examples/pendulum.py:Pendulum -i remote -c ws://127.0.0.1:54701/

with its parameters in the table ``[rig.plant]`` of a ``--config`` file (for example
``gear_ratio = 100.0``). The state is ``x = [q, q']`` (rad, rad/s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from canrig.rig_sim.encoders import IncrementalEncoder
from canrig.runtime.configfile import require

__all__ = ["Pendulum", "PendulumParams"]


@dataclass(frozen=True)
class PendulumParams:
    """Parameters of the geared pendulum (table ``[rig.plant]``)."""

    #: Fields ``rig.param_spread`` scales (model uncertainty).
    UNCERTAIN: ClassVar[tuple[str, ...]] = (
        "link_inertia_kg_m2",
        "motor_inertia_kg_m2",
        "gravity_nm",
        "viscous_friction_nm_s_per_rad",
    )

    #: N, motor turns per link turn.
    gear_ratio: float = 50.0
    #: J_link, the link's inertia about the joint (kg m^2).
    link_inertia_kg_m2: float = 0.05
    #: J_motor, the rotor's inertia (kg m^2); the link feels N^2 J_motor.
    motor_inertia_kg_m2: float = 2e-5
    #: G = m g l, the gravity torque at q = 90 degrees (Nm).
    gravity_nm: float = 2.0
    #: b, viscous friction at the output (Nm s/rad).
    viscous_friction_nm_s_per_rad: float = 0.1
    #: Lines per motor turn of the motor encoder (counted x4).
    encoder_lines: int = 500
    #: The drive's peak torque at the output (Nm).
    peak_torque_nm: float = 10.0

    def __post_init__(self) -> None:
        for key in ("gear_ratio", "link_inertia_kg_m2", "peak_torque_nm"):
            require(getattr(self, key) > 0, key, getattr(self, key), "must be > 0")
        for key in ("motor_inertia_kg_m2", "gravity_nm", "viscous_friction_nm_s_per_rad"):
            require(getattr(self, key) >= 0, key, getattr(self, key), "must be >= 0")
        require(self.encoder_lines > 0, "encoder_lines", self.encoder_lines, "must be > 0")
        counts = 4 * self.encoder_lines * self.gear_ratio
        require(
            abs(counts - round(counts)) < 1e-9,
            "gear_ratio",
            self.gear_ratio,
            f"4 x encoder_lines x gear_ratio must be a whole number of counts per link turn (is {counts:g})",
        )

    @property
    def inertia_kg_m2(self) -> float:
        """J = J_link + N^2 J_motor, the inertia the drive moves (kg m^2)."""
        return self.link_inertia_kg_m2 + self.gear_ratio**2 * self.motor_inertia_kg_m2

    @property
    def counts_per_rev(self) -> int:
        """Motor encoder counts per link turn: 4 x lines x N."""
        return round(4 * self.encoder_lines * self.gear_ratio)


class Pendulum:
    """The geared pendulum as an ODE, with its motor encoder. Pure: no I/O, no clock."""

    #: Its parameters (table ``[rig.plant]``).
    Params = PendulumParams
    #: One drive, node 1.
    node_ids: tuple[int, ...] = (1,)
    #: The drive reports ENCODERS_1 (the SEA's frame): motor position, no load encoder.
    feedback_role = "encoders"
    #: The pendulum is smooth and slow (sqrt(G/J) is about 4.5 rad/s): 1 ms steps are exact to
    #: far below one count.
    max_step_s = 1e-3

    def __init__(self, params: PendulumParams | None = None) -> None:
        self.params = p = params or PendulumParams()
        self._j = p.inertia_kg_m2
        self._b = p.viscous_friction_nm_s_per_rad
        self._g = p.gravity_nm
        self.encoders = ((IncrementalEncoder(p.counts_per_rev),),)
        self.peak_torque_nm: tuple[float, ...] = (p.peak_torque_nm,)

    def initial_state(self) -> list[float]:
        """At rest, hanging: q = q' = 0."""
        return [0.0, 0.0]

    def derivatives(self, t: float, x: Sequence[float], torques: Sequence[float]) -> list[float]:
        """``[q', q'']`` for the drive's torque ``torques[0]`` (Nm at the output)."""
        q, qd = x[0], x[1]
        return [qd, (torques[0] - self._b * qd - self._g * math.sin(q)) / self._j]

    def sensor_angles(self, x: Sequence[float]) -> tuple[tuple[float, ...], ...]:
        """The motor encoder's angle in link turns (its counts are per link turn): q."""
        return ((x[0],),)


if TYPE_CHECKING:  # mypy checks the class against canrig's plant protocol
    from canrig.rig_sim.plants.protocol import Plant

    _PLANT: type[Plant] = Pendulum
