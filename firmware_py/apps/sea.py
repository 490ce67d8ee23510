"""The SEA application: encoders -> (theta, q) -> backward differences -> planner -> law -> limiter.

Paper A's experiment (Yin et al. 2018, section 4): bring the link from rest at 0 to
``q_d = 0.6 rad`` without residual vibration. The motor target is the static equilibrium
``theta_f = q_d + G sin(q_d) / K`` of the controller's model (0.780 rad with the paper's values).

Any law of the registry runs here (:mod:`canrig.firmware_py.laws.registry`): paper A's
(:mod:`canrig.firmware_py.laws.paper_a`: ``rise-fir``, ``rise-zvdd``, ``rise``, ``sgc``, ``ogc``,
``esc``, ``identify``) and a plug-in (:mod:`canrig.firmware_py.laws.protocol`). Each tick the law is
given a :class:`~canrig.firmware_py.laws.protocol.SeaInput`; its reference comes from the planner
(:data:`PLANNERS`: ``[run] planner``, else the law's own ``planner``, else ``fir``) or from a
reference plug-in (``[run] reference``, :mod:`canrig.firmware_py.plan.references`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from canrig.dbc.message_codec import Value
from canrig.firmware_py.apps.base import App, JointSpec, Plausibility, dbc_torque_max_nm
from canrig.firmware_py.decode import ENCODERS_LOAD_POSITION, ENCODERS_MOTOR_POSITION
from canrig.firmware_py.estimate import BackwardDifference
from canrig.firmware_py.feedback import UnwrappedAngle
from canrig.firmware_py.laws.guard import LawGuard
from canrig.firmware_py.laws.protocol import SeaInput
from canrig.firmware_py.laws.registry import build_law, law_tables, named_law
from canrig.firmware_py.limit import TorqueLimiter
from canrig.firmware_py.plan.excitation import ExcitationParams, ExcitationPlanner
from canrig.firmware_py.plan.fir import FirParams, FirPlanner, fir_coefficients
from canrig.firmware_py.plan.references import SeaMotorReference, load_reference
from canrig.firmware_py.plan.shaper import ConstantReference, Impulses, ImpulseShaper
from canrig.firmware_py.plan.trajectory import BangBangTrajectory, BaseTrajectoryParams
from canrig.firmware_py.plan.zvdd import ZvddParams, zvdd_impulses
from canrig.runtime.configfile import require

__all__ = ["DEFAULT_PLANNER", "PLANNERS", "SET_POINT_WINDOW_S", "SeaApp", "SeaTask"]

#: planner -> the ``[controller.<table>]`` tables it reads: ``fir`` (paper A's base trajectory, eq.
#: 37, through the FIR-DF, eqs. 6-18), ``zvdd`` (through the undamped ZVDD shaper), ``step`` (the
#: bare base trajectory), ``none`` (the set point theta_f), ``excitation`` (the identification
#: experiment of ``canrig identify``).
PLANNERS: dict[str, dict[str, type]] = {
    "fir": {"trajectory": BaseTrajectoryParams, "fir": FirParams},
    "zvdd": {"trajectory": BaseTrajectoryParams, "zvdd": ZvddParams},
    "step": {"trajectory": BaseTrajectoryParams},
    "none": {},
    "excitation": {"excitation": ExcitationParams},
}
#: The planner of a law that names none, when ``[run] planner`` is not given.
DEFAULT_PLANNER = "fir"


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
    #: The drive reports a link (load) encoder. ``false``: a plant with the motor encoder only
    #: behind a rigid gear (a plug-in such as ``examples/pendulum.py``; canrig writes this key, and
    #: the two counts, from the plant's encoders): the link is the motor, ``q = theta`` and
    #: ``q' = theta'`` (the motor encoder counts per output turn), the load encoder's field is
    #: ignored, and the motor reference is the link reference (no spring: the stiffness and
    #: gravity of this table are not used).
    link_encoder: bool = True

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
        """theta_f = q_d + G sin(q_d) / K (rad); q_d without a link encoder (a rigid joint)."""
        return self.target_rad + self.spring_gravity_nm * math.sin(self.target_rad) / self.stiffness_nm_per_rad

    @property
    def spring_gravity_nm(self) -> float:
        """The G deflecting the spring between motor and link: ``gravity_nm``, 0 for a rigid joint."""
        return self.gravity_nm if self.link_encoder else 0.0


#: A set-point reference (planner ``none``) plans no motion, so the residual-vibration window
#: starts where paper A's shaped motion ends (2 t1 + Tp = 1.6 s), the instant its Fig. 8 compares
#: the controllers at.
SET_POINT_WINDOW_S = 1.6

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

_Planner = Callable[[float], tuple[float, float, float]]


class SeaApp(App):
    """SEA position control: a planner (shaped trajectory, set point) or a reference, and a law.

    :param law: the law's spec (a registered name, ``FILE.py:CLASS``, ``MODULE:CLASS``) or class.
    :param task: target and model.
    :param tables: the bound parameter tables (see :meth:`tables_for`).
    :param period_s: control period T (s).
    :param planner: a key of :data:`PLANNERS`; ``None``: the law's own ``planner``, else
        :data:`DEFAULT_PLANNER`. Ignored with a *reference*.
    :param reference: a reference plug-in's spec or class (the link's q_d(t)), instead of a planner.
    :param name: how the run names the law (default: *law* if a spec, else ``module:class``).
    :raises PluginError: if the law or reference cannot be loaded.

    ``samples.csv`` columns: ``t_s, q_target_rad, q_rad, q_dot_rad_s, theta_d_rad,
    theta_d_dot_rad_s, theta_rad, theta_dot_rad_s``, then the law's ``log_columns`` (RISE:
    ``e1_rad, e2_rad_s``; SGC/OGC: ``e_rad, gravity_nm``; ESC: ``q_bar_rad, newton_iterations``),
    then ``tau_demand_nm, tau_cmd_nm``. ``q_target_rad`` is the link reference q_d.
    """

    plant = "sea"
    node_ids = (1,)
    feedback_role = "encoders"
    #: The law of ``run.plant = "sea"`` when ``run.law`` is not given.
    default_law = "rise-fir"

    @staticmethod
    def planner_for(law_cls: type, planner: str | None) -> str:
        """The planner a run of *law_cls* uses (``planner`` given, else the law's, else the default)."""
        return planner or getattr(law_cls, "planner", None) or DEFAULT_PLANNER

    @classmethod
    def tables_for(cls, law_cls: type, planner: str | None, reference_cls: type | None) -> dict[str, type]:
        """``[controller.<name>]`` -> dataclass, every table a run reads beside ``[controller.sea]``:
        the planner's (none with a reference), the reference's, the law's."""
        out: dict[str, type] = {}
        if reference_cls is not None:
            params = getattr(reference_cls, "Params", None)
            if params is not None:
                out["reference"] = params
        else:
            out.update(PLANNERS[cls.planner_for(law_cls, planner)])
        out.update(law_tables(law_cls))
        return out

    def __init__(
        self,
        law: str | type,
        task: SeaTask,
        tables: dict[str, Any],
        period_s: float,
        *,
        planner: str | None = None,
        reference: str | type | None = None,
        name: str | None = None,
    ) -> None:
        law_cls, law_name = named_law(law, name)
        #: How the run named the law (its spec), in messages and faults.
        self.law_name = law_name
        self.task = task
        self.period_s = period_s
        self._impulses: Impulses | None = None
        self._traj: BaseTrajectoryParams | None = tables.get("trajectory")
        self._fir: FirParams | None = None
        self._excitation: ExcitationParams | None = None
        self._reference: Any = None
        target: float | None = task.target_rad
        if reference is not None:
            ref_cls = load_reference(reference) if isinstance(reference, str) else reference
            params = tables.get("reference") if getattr(ref_cls, "Params", None) is not None else None
            self._reference = ref_cls(params, period_s)
            self.planner_name = "reference"
            motion_end = getattr(self._reference, "motion_end_s", None)
            target = None if motion_end is None else float(self._reference(motion_end)[0][0])
        else:
            self.planner_name = self.planner_for(law_cls, planner)
            if self.planner_name not in PLANNERS:
                raise ValueError(f"unknown SEA planner {self.planner_name!r} (valid: {', '.join(PLANNERS)})")
            motion_end = self._plan_tables(tables)
        self.law = LawGuard(build_law(law_cls, tables, period_s, task), self.law_name, 1)
        self.columns = _BASE_COLUMNS + self.law.log_columns + ("tau_demand_nm", "tau_cmd_nm")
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
                target_rad=target,
                motion_end_s=motion_end,
                position_col="q_rad",
                reference_col="q_target_rad",
                demand_col="tau_demand_nm",
                command_col="tau_cmd_nm",
                torque_limit_nm=task.torque_limit_nm,
            ),
        )
        self.reset()

    def _plan_tables(self, tables: dict[str, Any]) -> float:
        """Read the planner's tables; the time its motion ends (s)."""
        name = self.planner_name
        if name == "excitation":
            excitation: ExcitationParams = tables["excitation"]
            self._excitation = excitation
            return excitation.motion_end_s
        if name == "none":
            return SET_POINT_WINDOW_S
        if name == "fir":
            self._fir = tables["fir"]
            self._coeffs = fir_coefficients(self._fir)
            self._impulses = tuple((c, n * self._fir.spacing_s) for n, c in enumerate(self._coeffs))
        elif name == "zvdd":
            self._impulses = zvdd_impulses(tables["zvdd"])
        else:
            self._impulses = ((1.0, 0.0),)
        traj: BaseTrajectoryParams = tables["trajectory"]
        return 2.0 * traj.accel_time_s + max(t for _a, t in self._impulses)

    @property
    def impulses(self) -> Impulses | None:
        """The shaper's impulse train (``None`` without a shaped trajectory)."""
        return self._impulses

    def reset(self) -> None:
        self.law.reset()
        self.limiter.reset()
        self.motor.reset()
        self.link.reset()
        self.estimator.reset()
        self.ticks_done = 0
        self.planner: _Planner | None = None
        self.plausibility.reset()

    def _make_planner(self, theta0: float) -> _Planner:
        task = self.task
        if self._reference is not None:
            return SeaMotorReference(self._reference, task.stiffness_nm_per_rad, task.spring_gravity_nm)
        if self._excitation is not None:
            return ExcitationPlanner(theta0, task.motor_target_rad, self._excitation)
        if self._impulses is None:
            return ConstantReference(task.motor_target_rad)
        traj = self._traj
        assert traj is not None  # a shaped planner always has its trajectory table
        base = BangBangTrajectory(theta0, task.motor_target_rad, traj.accel_time_s)
        if self._fir is not None:
            return FirPlanner(base, self._coeffs, self._fir.spacing_s, base.duration_s)
        return ImpulseShaper(base, self._impulses, base.duration_s)

    def diagnostics(self) -> dict[str, object]:
        """The law's own counters, if it has any (``diagnostics()``; ESC: its Newton-Raphson)."""
        diagnostics = getattr(self.law.law, "diagnostics", None)
        return dict(diagnostics()) if diagnostics is not None else {}

    def tick(self, k: int, t_s: float, feedback: dict[int, tuple[Value, ...]]) -> tuple[list[float], tuple[float, ...]]:
        motor_raw, load_raw = feedback[1][ENCODERS_MOTOR_POSITION], feedback[1][ENCODERS_LOAD_POSITION]
        theta = self.motor.peek(int(motor_raw))
        q = self.link.peek(int(load_raw)) if self.task.link_encoder else theta
        elapsed = self.plausibility.check(k, (theta, q), ("motor", "link"))
        self.motor.commit()
        if self.task.link_encoder:
            self.link.commit()
        self.plausibility.accept(k, (theta, q))
        planner = self.planner
        if planner is None:
            planner = self.planner = self._make_planner(theta)
        theta_dot, q_dot = self.estimator.update([theta, q], elapsed)
        theta_d, theta_d_dot, _ = planner(t_s)
        if self._reference is not None:
            q_d, q_d_dot = planner.q_d, planner.q_d_dot  # type: ignore[attr-defined]  # SeaMotorReference
        else:
            q_d, q_d_dot = self.task.target_rad, 0.0
        x = SeaInput(t_s, theta, theta_dot, q, q_dot, theta_d, theta_d_dot, q_d, q_d_dot)
        law = self.law
        demand = law.scalar(k, x)
        cmd = self.limiter(demand)
        self.ticks_done = k + 1
        row = (t_s, q_d, q, q_dot, theta_d, theta_d_dot, theta, theta_dot, *law.log_row(), demand, cmd)
        return [cmd], row
