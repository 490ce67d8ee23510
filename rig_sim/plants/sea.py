"""Series elastic actuator (paper A, eqs. 1-3 of Yin et al. 2018; :ref:`design-sea-plant`).

    link:   M q'' + C q' + G sin(q) = K (theta - q)                          (eq. 1, 3)
    motor:  J theta'' + tau_fm(theta') + K (theta - q) = tau_m                (eq. 2, 3)
    tau_fm(w) = b w + Fc tanh(w / eps)       (viscous + smoothed Coulomb gear friction)

State ``x = [q, q', theta, theta']`` (rad, rad/s), input ``u = [tau_m]`` (Nm at the output).
Both angles are 0 with the link hanging vertical.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from canrig.rig_sim.encoders import AbsoluteEncoder, IncrementalEncoder
from canrig.runtime.configfile import require

__all__ = ["SeaParams", "SeaPlant"]


@dataclass(frozen=True)
class SeaParams:
    """Physical parameters of the SEA rig (defaults: :ref:`design-sea-plant`)."""

    #: Fields scaled by ``rig.param_spread`` (model uncertainty).
    UNCERTAIN: ClassVar[tuple[str, ...]] = (
        "link_inertia_kg_m2",
        "link_damping_nm_s_per_rad",
        "gravity_nm",
        "stiffness_nm_per_rad",
        "motor_inertia_kg_m2",
        "viscous_friction_nm_s_per_rad",
        "coulomb_friction_nm",
    )

    #: M, link inertia (kg m^2). Ours: gives 11.5 rad/s at q = 0.6 rad.
    link_inertia_kg_m2: float = 0.20
    #: C, link viscous damping (Nm s/rad). Ours: damping ratio about 0.03.
    link_damping_nm_s_per_rad: float = 0.14
    #: G, gravity term m g l (Nm).
    gravity_nm: float = 6.7
    #: K, spring stiffness (Nm/rad): two tension springs of 3.62 N/mm.
    stiffness_nm_per_rad: float = 21.0
    #: J, rotor + harmonic drive inertia reflected through 100:1 (kg m^2).
    motor_inertia_kg_m2: float = 0.04
    #: b, viscous gear friction (Nm s/rad).
    viscous_friction_nm_s_per_rad: float = 0.2
    #: Fc, Coulomb gear friction (Nm).
    coulomb_friction_nm: float = 0.5
    #: eps, velocity scale of the tanh-smoothed Coulomb term (rad/s).
    coulomb_smoothing_rad_per_s: float = 0.001
    #: Motor-side incremental encoder, counts per output turn (1000 lines x4 x100).
    motor_counts_per_rev: int = 400_000
    #: Link-side absolute encoder, counts per turn (16 bit).
    link_counts_per_rev: int = 65_536
    #: Drive peak torque at the output (Nm); the drive clamps to it.
    peak_torque_nm: float = 20.0

    def __post_init__(self) -> None:
        for key in (
            "link_inertia_kg_m2",
            "stiffness_nm_per_rad",
            "motor_inertia_kg_m2",
            "coulomb_smoothing_rad_per_s",
            "peak_torque_nm",
        ):
            v = getattr(self, key)
            require(v > 0, key, v, "must be > 0")
        for key in (
            "link_damping_nm_s_per_rad",
            "gravity_nm",
            "viscous_friction_nm_s_per_rad",
            "coulomb_friction_nm",
        ):
            v = getattr(self, key)
            require(v >= 0, key, v, "must be >= 0")
        for key in ("motor_counts_per_rev", "link_counts_per_rev"):
            v = getattr(self, key)
            require(v > 0, key, v, "must be > 0")
        require(
            self.link_counts_per_rev <= 65536,
            "link_counts_per_rev",
            self.link_counts_per_rev,
            "must be <= 65536 (16-bit load_position in ENCODERS_1)",
        )


class SeaPlant:
    """The SEA as an ODE, with its encoders. Pure: no I/O, no clock."""

    name = "sea"
    #: The parameters (table ``[rig.sea]``).
    Params = SeaParams
    #: Drive nodes this plant uses, one torque input each.
    node_ids: tuple[int, ...] = (1,)
    #: Feedback frame role each node sends (see :func:`canrig.dbc.canopen.names_for_node`).
    feedback_role = "encoders"
    #: Largest RK4 step by default (s): the smoothed Coulomb term is stiff (h <= 0.16 ms); 0.1 ms
    #: (10 sub-steps at 1 kHz) reproduces a 40-sub-step reference count for count, 7 or fewer
    #: sub-steps leave 1-count differences.
    max_step_s = 1e-4

    def __init__(self, params: SeaParams | None = None) -> None:
        self.params = p = params or SeaParams()
        self._m, self._c, self._g, self._k = (
            p.link_inertia_kg_m2,
            p.link_damping_nm_s_per_rad,
            p.gravity_nm,
            p.stiffness_nm_per_rad,
        )
        self._j, self._b, self._fc, self._eps = (
            p.motor_inertia_kg_m2,
            p.viscous_friction_nm_s_per_rad,
            p.coulomb_friction_nm,
            p.coulomb_smoothing_rad_per_s,
        )
        self.encoders = ((IncrementalEncoder(p.motor_counts_per_rev), AbsoluteEncoder(p.link_counts_per_rev)),)
        self.peak_torque_nm: tuple[float, ...] = (p.peak_torque_nm,)

    def initial_state(self) -> list[float]:
        """At rest, hanging: q = q' = theta = theta' = 0 (:ref:`timing-startup`)."""
        return [0.0, 0.0, 0.0, 0.0]

    def derivatives(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """State derivative ``[q', q'', theta', theta'']`` for torque ``u[0]`` (Nm)."""
        q, qd, th, thd = x[0], x[1], x[2], x[3]
        spring = self._k * (th - q)
        qdd = (spring - self._c * qd - self._g * math.sin(q)) / self._m
        friction = self._b * thd + self._fc * math.tanh(thd / self._eps)
        thdd = (u[0] - friction - spring) / self._j
        return [qd, qdd, thd, thdd]

    def sensor_angles(self, x: Sequence[float]) -> tuple[tuple[float, ...], ...]:
        """Angles each node's encoders see: node 1 -> (theta, q)."""
        return ((x[2], x[0]),)

    def energy(self, x: Sequence[float]) -> float:
        """Kinetic + spring + gravity energy (J); constant when C = b = Fc = 0 and tau_m = 0."""
        q, qd, th, thd = x[0], x[1], x[2], x[3]
        return (
            0.5 * self._m * qd * qd
            + 0.5 * self._j * thd * thd
            + 0.5 * self._k * (th - q) ** 2
            + self._g * (1.0 - math.cos(q))
        )

    def link_frequency_rad_s(self, q: float) -> float:
        """Linearised link natural frequency sqrt((K + G cos q) / M) with the motor held."""
        return math.sqrt((self._k + self._g * math.cos(q)) / self._m)

    def advance(self, x: Sequence[float], u: Sequence[float], dt: float, substeps: int) -> list[float]:
        """RK4 over *dt* in *substeps* steps with *u* held: the same arithmetic as
        :func:`canrig.rig_sim.integrate.integrate` on :meth:`derivatives`, unrolled on scalars (3-4x faster)."""
        m, c, g, k, j, b, fc, eps = self._m, self._c, self._g, self._k, self._j, self._b, self._fc, self._eps
        sin, tanh = math.sin, math.tanh
        tau = u[0]
        h = dt / substeps
        hh, h6 = 0.5 * h, h / 6.0
        q, qd, th, thd = x[0], x[1], x[2], x[3]
        for _ in range(substeps):  # one assignment per name: no tuple is built in the loop
            s = k * (th - q)
            a1 = (s - c * qd - g * sin(q)) / m
            b1 = (tau - (b * thd + fc * tanh(thd / eps)) - s) / j
            q2 = q + hh * qd
            qd2 = qd + hh * a1
            th2 = th + hh * thd
            thd2 = thd + hh * b1
            s = k * (th2 - q2)
            a2 = (s - c * qd2 - g * sin(q2)) / m
            b2 = (tau - (b * thd2 + fc * tanh(thd2 / eps)) - s) / j
            q3 = q + hh * qd2
            qd3 = qd + hh * a2
            th3 = th + hh * thd2
            thd3 = thd + hh * b2
            s = k * (th3 - q3)
            a3 = (s - c * qd3 - g * sin(q3)) / m
            b3 = (tau - (b * thd3 + fc * tanh(thd3 / eps)) - s) / j
            q4 = q + h * qd3
            qd4 = qd + h * a3
            th4 = th + h * thd3
            thd4 = thd + h * b3
            s = k * (th4 - q4)
            a4 = (s - c * qd4 - g * sin(q4)) / m
            b4 = (tau - (b * thd4 + fc * tanh(thd4 / eps)) - s) / j
            # q before qd and th before thd: each update reads the old velocity
            q = q + h6 * (qd + 2.0 * qd2 + 2.0 * qd3 + qd4)
            qd = qd + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            th = th + h6 * (thd + 2.0 * thd2 + 2.0 * thd3 + thd4)
            thd = thd + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        return [q, qd, th, thd]


if TYPE_CHECKING:  # mypy checks the class against the plant protocol
    from canrig.rig_sim.plants.protocol import Plant

    _PLANT: type[Plant] = SeaPlant
