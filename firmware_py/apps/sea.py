"""The SEA application: encoders -> (theta, q) -> backward differences -> planner -> law -> limiter.

Paper A's experiment (Yin et al. 2018, section 4): bring the link from rest at 0 to
``q_d = 0.6 rad`` without residual vibration. The motor target is the static equilibrium
``theta_f = q_d + G sin(q_d) / K`` of the controller's model (0.780 rad with the paper's values).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dbc.configfile import require
from dbc.errors import FrameError
from firmware_py.apps.base import App, JointSpec
from firmware_py.estimate import BackwardDifference
from firmware_py.feedback import UnwrappedAngle
from firmware_py.limit import TorqueLimiter
from firmware_py.plan.fir import FirParams, FirPlanner, fir_coefficients
from firmware_py.plan.trajectory import BangBangTrajectory, BaseTrajectoryParams
from firmware_py.laws.rise import RiseGains, RiseLaw

__all__ = ["SeaTask", "SeaApp", "SEA_LAWS"]

#: Torque range of TORQUE_COMMAND_n in the DBC (Nm).
_DBC_TORQUE_MAX = 327.67


@dataclass(frozen=True)
class SeaTask:
    """Table ``[controller.sea]``: the task and the controller's model of the SEA."""

    #: q_d, link target (rad).
    target_rad: float = 0.6
    #: The controller's K (Nm/rad).
    stiffness_nm_per_rad: float = 21.0
    #: The controller's G = m g l (Nm).
    gravity_nm: float = 6.7
    #: Motor encoder counts per output turn (must match the drive).
    motor_counts_per_rev: int = 400_000
    #: Link encoder counts per turn (must match the drive).
    link_counts_per_rev: int = 65_536
    #: The limiter's symmetric torque limit (Nm).
    torque_limit_nm: float = 20.0
    #: Plausibility: a sample implying a faster motion of motor or link is rejected (rad/s).
    max_speed_rad_s: float = 20.0

    def __post_init__(self) -> None:
        require(abs(self.target_rad) < math.pi / 2, "target_rad", self.target_rad, "must be within +/- pi/2")
        require(self.stiffness_nm_per_rad > 0, "stiffness_nm_per_rad", self.stiffness_nm_per_rad, "must be > 0")
        require(self.gravity_nm >= 0, "gravity_nm", self.gravity_nm, "must be >= 0")
        require(self.motor_counts_per_rev > 0, "motor_counts_per_rev", self.motor_counts_per_rev, "must be > 0")
        require(self.link_counts_per_rev > 0, "link_counts_per_rev", self.link_counts_per_rev, "must be > 0")
        require(0 < self.torque_limit_nm <= _DBC_TORQUE_MAX, "torque_limit_nm", self.torque_limit_nm,
                f"must be in (0, {_DBC_TORQUE_MAX}] (range of TORQUE_COMMAND target_torque)")
        require(self.max_speed_rad_s > 0, "max_speed_rad_s", self.max_speed_rad_s, "must be > 0")

    @property
    def motor_target_rad(self) -> float:
        """theta_f = q_d + G sin(q_d) / K (rad)."""
        return self.target_rad + self.gravity_nm * math.sin(self.target_rad) / self.stiffness_nm_per_rad


#: law name -> the ``[controller.<table>]`` tables it reads, with their dataclasses.
SEA_LAWS: dict[str, dict[str, type]] = {
    "rise-fir": {"trajectory": BaseTrajectoryParams, "fir": FirParams, "rise": RiseGains},
}


class SeaApp(App):
    """SEA position control with a shaped motor trajectory and a tracking law.

    :param law_name: a key of :data:`SEA_LAWS`.
    :param task: target and model.
    :param tables: the law's parameter tables (see :data:`SEA_LAWS`).
    :param period_s: control period T (s).
    """

    node_ids = (1,)
    feedback_role = "encoders"
    columns = (
        "t_s", "q_target_rad", "q_rad", "q_dot_rad_s", "theta_d_rad", "theta_d_dot_rad_s",
        "theta_rad", "theta_dot_rad_s", "e1_rad", "e2_rad_s", "tau_demand_nm", "tau_cmd_nm",
    )

    def __init__(self, law_name: str, task: SeaTask, tables: dict[str, object], period_s: float) -> None:
        if law_name not in SEA_LAWS:
            raise ValueError(f"unknown SEA law {law_name!r} (valid: {', '.join(SEA_LAWS)})")
        self.law_name = law_name
        self.task = task
        self.period_s = period_s
        self._traj: BaseTrajectoryParams = tables["trajectory"]  # type: ignore[assignment]
        self._fir: FirParams = tables["fir"]  # type: ignore[assignment]
        self._coeffs = fir_coefficients(self._fir)
        self.law = RiseLaw(tables["rise"], task.stiffness_nm_per_rad, period_s)  # type: ignore[arg-type]
        self.limiter = TorqueLimiter(task.torque_limit_nm)
        self.limiters = (self.limiter,)
        self.motor = UnwrappedAngle(task.motor_counts_per_rev, 1 << 32, signed_raw=True)
        self.link = UnwrappedAngle(task.link_counts_per_rev, task.link_counts_per_rev, signed_raw=False)
        self.estimator = BackwardDifference(2, period_s)
        motion_end = 2.0 * self._traj.accel_time_s + self._fir.tp_s
        self.joints = (JointSpec(
            name="link", node=1, target_rad=task.target_rad, motion_end_s=motion_end,
            position_col="q_rad", reference_col="q_target_rad", demand_col="tau_demand_nm",
            command_col="tau_cmd_nm", torque_limit_nm=task.torque_limit_nm),)
        self.reset()

    def reset(self) -> None:
        self.law.reset()
        self.limiter.reset()
        self.motor.reset()
        self.link.reset()
        self.estimator.reset()
        self.planner: FirPlanner | None = None
        self._last_k: int | None = None
        self._last_pos = (0.0, 0.0)

    def _make_planner(self, theta0: float) -> FirPlanner:
        base = BangBangTrajectory(theta0, self.task.motor_target_rad, self._traj.accel_time_s)
        return FirPlanner(base, self._coeffs, self._fir.spacing_s, base.duration_s)

    def tick(self, k: int, t_s: float, feedback: dict[int, tuple]) -> tuple[list[float], tuple]:
        motor_raw, load_raw = feedback[1][0], feedback[1][1]
        theta = self.motor.peek(int(motor_raw))
        q = self.link.peek(int(load_raw))
        elapsed = 1
        if self._last_k is not None:
            elapsed = k - self._last_k
            step = self.task.max_speed_rad_s * elapsed * self.period_s
            if abs(theta - self._last_pos[0]) > step or abs(q - self._last_pos[1]) > step:
                raise FrameError("implausible", f"tick {k}: motor moved {theta - self._last_pos[0]:+.4f} rad, "
                                 f"link {q - self._last_pos[1]:+.4f} rad in {elapsed} period(s) "
                                 f"(limit {self.task.max_speed_rad_s:g} rad/s)")
        self.motor.commit()
        self.link.commit()
        self._last_k, self._last_pos = k, (theta, q)
        if self.planner is None:
            self.planner = self._make_planner(theta)
        theta_dot, q_dot = self.estimator.update([theta, q], elapsed)
        theta_d, theta_d_dot, _ = self.planner(t_s)
        demand = self.law.update(theta_d, theta_d_dot, theta, theta_dot, q)
        cmd = self.limiter(demand)
        row = (t_s, self.task.target_rad, q, q_dot, theta_d, theta_d_dot, theta, theta_dot,
               self.law.e1, self.law.e2, demand, cmd)
        return [cmd], row
