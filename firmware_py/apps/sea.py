"""The SEA application: encoders -> (theta, q) -> backward differences -> planner -> law -> limiter.

Paper A's experiment (Yin et al. 2018, section 4): bring the link from rest at 0 to
``q_d = 0.6 rad`` without residual vibration. The motor target is the static equilibrium
``theta_f = q_d + G sin(q_d) / K`` of the controller's model (0.780 rad with the paper's values).

The laws of paper A's comparison, by name (:data:`SEA_LAWS`):

- ``rise-fir``: the eq. 37 base trajectory through the FIR-DF (eqs. 6-18), tracked by RISE
  (eqs. 19-20): the paper's proposed "plan + control";
- ``rise-zvdd``: the base trajectory through the textbook undamped ZVDD shaper (paper's "IS");
- ``rise``: the bare base trajectory, no shaping, tracked by RISE (our addition: the unshaped
  reference point of the robustness sweep);
- ``sgc``, ``ogc``, ``esc``: the PD-type set-point regulators of eqs. 38-40;
- ``identify``: the identification experiment of ``canrig identify`` (ours): a slow approach to
  the operating point, then bounded motor-position steps, each followed by a hold while the link
  rings (:mod:`canrig.firmware_py.plan.excitation`), tracked by RISE.

Every law has one interface, ``update(theta_d, theta_d', theta, theta', q) -> tau``; the
regulators ignore the reference (the logged ``theta_d`` is their set point theta_p).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from canrig.dbc.message_codec import Value
from canrig.firmware_py.apps.base import App, JointSpec, Plausibility, dbc_torque_max_nm
from canrig.firmware_py.decode import ENCODERS_LOAD_POSITION, ENCODERS_MOTOR_POSITION
from canrig.firmware_py.estimate import BackwardDifference
from canrig.firmware_py.feedback import UnwrappedAngle
from canrig.firmware_py.laws.regulators import EscGains, EscLaw, OgcGains, OgcLaw, SgcGains, SgcLaw
from canrig.firmware_py.laws.rise import RiseGains, RiseLaw
from canrig.firmware_py.limit import TorqueLimiter
from canrig.firmware_py.plan.excitation import ExcitationParams, ExcitationPlanner
from canrig.firmware_py.plan.fir import FirParams, FirPlanner, fir_coefficients
from canrig.firmware_py.plan.shaper import ConstantReference, Impulses, ImpulseShaper
from canrig.firmware_py.plan.trajectory import BangBangTrajectory, BaseTrajectoryParams
from canrig.firmware_py.plan.zvdd import ZvddParams, zvdd_impulses
from canrig.runtime.configfile import require

__all__ = ["SEA_LAWS", "SET_POINT_WINDOW_S", "SeaApp", "SeaTask"]

#: Torque range of TORQUE_COMMAND_n in the DBC (Nm).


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
        require(
            0 < self.torque_limit_nm <= dbc_torque_max_nm(),
            "torque_limit_nm",
            self.torque_limit_nm,
            f"must be in (0, {dbc_torque_max_nm():g}] (range of TORQUE_COMMAND target_torque)",
        )
        require(self.max_speed_rad_s > 0, "max_speed_rad_s", self.max_speed_rad_s, "must be > 0")

    @property
    def motor_target_rad(self) -> float:
        """theta_f = q_d + G sin(q_d) / K (rad)."""
        return self.target_rad + self.gravity_nm * math.sin(self.target_rad) / self.stiffness_nm_per_rad


#: law name -> the ``[controller.<table>]`` tables it reads, with their dataclasses. The first law
#: is the plant's default.
SEA_LAWS: dict[str, dict[str, type]] = {
    "rise-fir": {"trajectory": BaseTrajectoryParams, "fir": FirParams, "rise": RiseGains},
    "rise-zvdd": {"trajectory": BaseTrajectoryParams, "zvdd": ZvddParams, "rise": RiseGains},
    "rise": {"trajectory": BaseTrajectoryParams, "rise": RiseGains},
    "sgc": {"sgc": SgcGains},
    "ogc": {"ogc": OgcGains},
    "esc": {"esc": EscGains},
    "identify": {"excitation": ExcitationParams, "rise": RiseGains},
}

#: The set-point regulators plan no motion, so their residual-vibration window starts where paper
#: A's shaped motion ends (2 t1 + Tp = 1.6 s), the instant its Fig. 8 compares the controllers at.
SET_POINT_WINDOW_S = 1.6

_REGULATORS = {"sgc": SgcLaw, "ogc": OgcLaw, "esc": EscLaw}

_BASE_COLUMNS = (
    "t_s",
    "q_target_rad",
    "q_rad",
    "q_dot_rad_s",
    "theta_d_rad",
    "theta_d_dot_rad_s",
    "theta_rad",
    "theta_dot_rad_s",
)


class SeaApp(App):
    """SEA position control: a planner (shaped trajectory or set point) and a law.

    :param law_name: a key of :data:`SEA_LAWS`.
    :param task: target and model.
    :param tables: the law's parameter tables (see :data:`SEA_LAWS`).
    :param period_s: control period T (s).

    ``samples.csv`` columns: ``t_s, q_target_rad, q_rad, q_dot_rad_s, theta_d_rad,
    theta_d_dot_rad_s, theta_rad, theta_dot_rad_s``, then the law's terms (RISE: ``e1_rad,
    e2_rad_s``; SGC/OGC: ``e_rad, gravity_nm``; ESC: ``q_bar_rad, newton_iterations``), then
    ``tau_demand_nm, tau_cmd_nm``.
    """

    node_ids = (1,)
    feedback_role = "encoders"

    def __init__(self, law_name: str, task: SeaTask, tables: dict[str, Any], period_s: float) -> None:
        if law_name not in SEA_LAWS:
            raise ValueError(f"unknown SEA law {law_name!r} (valid: {', '.join(SEA_LAWS)})")
        self.law_name = law_name
        self.task = task
        self.period_s = period_s
        k, g = task.stiffness_nm_per_rad, task.gravity_nm
        self._traj: BaseTrajectoryParams | None = tables.get("trajectory")
        self._impulses: Impulses | None = None
        self._fir: FirParams | None = tables.get("fir")
        self._excitation: ExcitationParams | None = tables.get("excitation")
        if law_name in _REGULATORS:
            gains = tables[law_name]
            self.law = _REGULATORS[law_name](gains, k, g, task.target_rad)
            motion_end = SET_POINT_WINDOW_S
        elif self._excitation is not None:
            self.law = RiseLaw(tables["rise"], k, period_s)
            motion_end = self._excitation.motion_end_s
        else:
            self.law = RiseLaw(tables["rise"], k, period_s)
            if self._fir is not None:
                self._coeffs = fir_coefficients(self._fir)
                self._impulses = tuple((c, n * self._fir.spacing_s) for n, c in enumerate(self._coeffs))
            elif "zvdd" in tables:
                self._impulses = zvdd_impulses(tables["zvdd"])
            else:
                self._impulses = ((1.0, 0.0),)
            motion_end = 2.0 * self._traj.accel_time_s + max(t for _a, t in self._impulses)  # type: ignore[union-attr]  # shaped laws have both
        self.columns = _BASE_COLUMNS + tuple(self.law.log_columns) + ("tau_demand_nm", "tau_cmd_nm")
        self.limiter = TorqueLimiter(task.torque_limit_nm)
        self.limiters = (self.limiter,)
        self.motor = UnwrappedAngle(task.motor_counts_per_rev, 1 << 32, signed_raw=True)
        self.link = UnwrappedAngle(task.link_counts_per_rev, task.link_counts_per_rev, signed_raw=False)
        self.estimator = BackwardDifference(2, period_s)
        self.plausibility = Plausibility(task.max_speed_rad_s, period_s)
        self.joints = (
            JointSpec(
                name="link",
                node=1,
                target_rad=task.target_rad,
                motion_end_s=motion_end,
                position_col="q_rad",
                reference_col="q_target_rad",
                demand_col="tau_demand_nm",
                command_col="tau_cmd_nm",
                torque_limit_nm=task.torque_limit_nm,
            ),
        )
        self.reset()

    @property
    def impulses(self) -> Impulses | None:
        """The shaper's impulse train (``None`` for a set-point regulator)."""
        return self._impulses

    def reset(self) -> None:
        self.law.reset()
        self.limiter.reset()
        self.motor.reset()
        self.link.reset()
        self.estimator.reset()
        self.ticks_done = 0
        self.planner: ImpulseShaper | ConstantReference | ExcitationPlanner | None = None
        self.plausibility.reset()

    def _make_planner(self, theta0: float) -> ImpulseShaper | ConstantReference | ExcitationPlanner:
        if self._excitation is not None:
            return ExcitationPlanner(theta0, self.task.motor_target_rad, self._excitation)
        if self._impulses is None:
            return ConstantReference(self.law.theta_p)
        traj = self._traj
        assert traj is not None  # a shaped law always has its trajectory table
        base = BangBangTrajectory(theta0, self.task.motor_target_rad, traj.accel_time_s)
        if self._fir is not None:
            return FirPlanner(base, self._coeffs, self._fir.spacing_s, base.duration_s)
        return ImpulseShaper(base, self._impulses, base.duration_s)

    def diagnostics(self) -> dict[str, object]:
        """ESC's Newton-Raphson counters (empty for the other laws)."""
        law = self.law
        if isinstance(law, EscLaw):
            return {
                "esc_newton": {
                    "ticks": self.ticks_done,
                    "total_iterations": law.total_iterations,
                    "max_iterations": law.max_iterations_seen,
                    "non_converged": law.non_converged,
                    "tolerance_rad": law.gains.tolerance_rad,
                    "cap": law.gains.max_iterations,
                }
            }
        return {}

    def tick(self, k: int, t_s: float, feedback: dict[int, tuple[Value, ...]]) -> tuple[list[float], tuple[float, ...]]:
        motor_raw, load_raw = feedback[1][ENCODERS_MOTOR_POSITION], feedback[1][ENCODERS_LOAD_POSITION]
        theta = self.motor.peek(int(motor_raw))
        q = self.link.peek(int(load_raw))
        elapsed = self.plausibility.check(k, (theta, q), ("motor", "link"))
        self.motor.commit()
        self.link.commit()
        self.plausibility.accept(k, (theta, q))
        if self.planner is None:
            self.planner = self._make_planner(theta)
        theta_dot, q_dot = self.estimator.update([theta, q], elapsed)
        theta_d, theta_d_dot, _ = self.planner(t_s)
        demand = self.law.update(theta_d, theta_d_dot, theta, theta_dot, q)
        cmd = self.limiter(demand)
        self.ticks_done = k + 1
        row = (
            t_s,
            self.task.target_rad,
            q,
            q_dot,
            theta_d,
            theta_d_dot,
            theta,
            theta_dot,
            *self.law.log_row(),
            demand,
            cmd,
        )
        return [cmd], row
