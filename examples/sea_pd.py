"""A PD law with gravity compensation for the series elastic actuator (SEA), as a user writes one.

The motor follows the planner's motor reference theta_d with a PD on the motor encoder, and the
law adds the torque the spring must carry to hold the link against gravity where it is::

    tau = kp (theta_d - theta) + kd (theta_d' - theta') + G sin(q)

At rest the spring's torque K (theta - q) balances the link's gravity G sin(q), and so does the
motor's torque: the compensation term is the static load, and the PD only corrects the motion.
No model of the spring is needed; G is the link's m g l, here the rig's nominal 6.7 Nm.

Run it (from the repository, or anywhere with the path to this file)::

    canrig run --law ./examples/sea_pd.py:PDGravity --config examples/sea_pd.toml
    canrig compare --law rise-fir --law ./examples/sea_pd.py:PDGravity --out runs/cmp

Its gains are the ``[controller.law]`` table (examples/sea_pd.toml), bound to :class:`PDGravityParams`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from canrig.firmware_py.laws.protocol import SeaInput, SeaLaw
from canrig.runtime.configfile import require


@dataclass(frozen=True)
class PDGravityParams:
    """Table ``[controller.law]`` of :class:`PDGravity`."""

    #: Proportional gain on the motor position error theta_d - theta (Nm/rad).
    kp_nm_per_rad: float = 150.0
    #: Derivative gain on the motor velocity error theta_d' - theta' (Nm s/rad).
    kd_nm_s_per_rad: float = 4.0
    #: G = m g l of the link, the gravity torque at q = 90 deg (Nm); 0 switches the compensation off.
    gravity_nm: float = 6.7

    def __post_init__(self) -> None:
        require(self.kp_nm_per_rad > 0, "kp_nm_per_rad", self.kp_nm_per_rad, "must be > 0")
        require(self.kd_nm_s_per_rad >= 0, "kd_nm_s_per_rad", self.kd_nm_s_per_rad, "must be >= 0")
        require(self.gravity_nm >= 0, "gravity_nm", self.gravity_nm, "must be >= 0")


class PDGravity:
    """PD on the motor plus gravity compensation of the link (see the module docstring)."""

    # annotated as the protocol declares it (a class variable), so mypy can check the class against it
    Params: ClassVar[type | None] = PDGravityParams
    plants = ("sea",)
    #: Extra samples.csv columns: the two terms of the torque.
    log_columns = ("pd_nm", "gravity_comp_nm")

    def __init__(self, params: PDGravityParams, period_s: float) -> None:
        self.p = params
        self.period_s = period_s
        self.reset()

    def reset(self) -> None:
        """No state to forget but the logged terms."""
        self._pd = self._g = 0.0

    def update(self, x: SeaInput) -> float:
        """The motor torque for this tick (Nm)."""
        p = self.p
        self._pd = p.kp_nm_per_rad * (x.theta_d_rad - x.theta_rad) + p.kd_nm_s_per_rad * (
            x.theta_d_dot_rad_s - x.theta_dot_rad_s
        )
        self._g = p.gravity_nm * math.sin(x.q_rad)
        return self._pd + self._g

    def log_row(self) -> tuple[float, ...]:
        """The values of :attr:`log_columns` after the last :meth:`update`."""
        return (self._pd, self._g)


#: mypy checks the class against the law protocol (make lint)
_PROTOCOL: type[SeaLaw] = PDGravity
