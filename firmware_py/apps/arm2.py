"""The two-link arm application (paper B, Liu et al. 2009): joint encoders -> e -> pseudo-velocity
filter -> bounded tracking law -> limiter, one drive per joint (nodes 1 and 2).

Positions only: the law sees q (17-bit joint encoders), the reference's exact qd, qd', qd'' and
the pseudo-velocity xi of eq. 2; no velocity is measured or differenced.

Before the drives are enabled, :meth:`Arm2App.preflight` checks the a-priori bound of eq. 4
(:mod:`canrig.firmware_py.laws.torque_bound`) for the saturated laws: if a joint's bound exceeds its drive
limit the controller refuses to start (``StartupRefused``, exit 2), unless ``run.force`` is set
(``canrig run --force``). The linear law has no bound: it runs, and the limiter clamps it.

Any law of the registry runs here (:mod:`canrig.firmware_py.laws.registry`): paper B's
(:mod:`canrig.firmware_py.laws.paper_b`: ``atan``, ``tanh``, ``linear``) or a plug-in
(:mod:`canrig.firmware_py.laws.protocol`), given an :class:`~canrig.firmware_py.laws.protocol.ArmInput`
per tick; the reference is ``[run] reference`` (default ``paper-b``,
:mod:`canrig.firmware_py.plan.references`). A law without ``feedback_bound_nm`` (a plug-in) has no
a-priori bound, as the linear law: it runs, and the limiter clamps it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from canrig.dbc.message_codec import Value
from canrig.firmware_py.apps.base import App, JointSpec, Plausibility, dbc_torque_max_nm
from canrig.firmware_py.decode import JOINT_POSITION
from canrig.firmware_py.errors import StartupRefused
from canrig.firmware_py.estimate import BackwardDifference
from canrig.firmware_py.feedback import UnwrappedAngle
from canrig.firmware_py.laws.guard import LawGuard
from canrig.firmware_py.laws.protocol import ArmInput
from canrig.firmware_py.laws.registry import build_law, law_tables, named_law
from canrig.firmware_py.laws.torque_bound import BoundTerms, torque_bounds
from canrig.firmware_py.limit import TorqueLimiter
from canrig.firmware_py.models.arm2 import Arm2Model
from canrig.firmware_py.plan.references import load_reference
from canrig.runtime.configfile import require

__all__ = ["DEFAULT_REFERENCE", "Arm2App", "Arm2Task"]


@dataclass(frozen=True)
class Arm2Task:
    """Table ``[controller.arm2]``: the controller's model of the arm, its limits, the bound check."""

    #: a: M11 = a + 2 b cos q2 (kg m^2).
    base_inertia_kg_m2: float = 3.3
    #: b: cos q2 coupling of M and the Coriolis terms (kg m^2).
    coupling_inertia_kg_m2: float = 0.12
    #: c: M22 = c, M12 = c + b cos q2 (kg m^2).
    distal_inertia_kg_m2: float = 0.11
    #: g1, g2: G1 = g1 sin q1 + g2 sin(q1 + q2), G2 = g2 sin(q1 + q2) (Nm).
    gravity_nm: tuple[float, ...] = (48.02, 1.96)
    #: f_v1, f_v2 (Nm s/rad).
    viscous_nm_s_per_rad: tuple[float, ...] = (2.5, 0.2)
    #: Joint encoder counts per turn (must match the drives).
    counts_per_rev: int = 131_072
    #: Plausibility: a sample implying a faster joint motion is rejected (rad/s).
    max_speed_rad_s: float = 20.0
    #: The limiter's symmetric limits per joint (Nm): the drives' 120 and 20 Nm.
    torque_limit_nm: tuple[float, ...] = (120.0, 20.0)
    #: Reading of eq. 4 for the pre-flight check (see canrig.firmware_py.laws.torque_bound).
    torque_bound: Literal["pointwise", "printed"] = "pointwise"

    def __post_init__(self) -> None:
        for key in ("gravity_nm", "viscous_nm_s_per_rad", "torque_limit_nm"):
            v = getattr(self, key)
            require(len(v) == 2, key, list(v), "must have one value per joint (2)")
        require(
            all(x >= 0 for x in self.viscous_nm_s_per_rad),
            "viscous_nm_s_per_rad",
            list(self.viscous_nm_s_per_rad),
            "every value must be >= 0 (the torque bound, eq. 4 of Liu 2009, assumes friction that dissipates)",
        )
        require(self.base_inertia_kg_m2 > 0, "base_inertia_kg_m2", self.base_inertia_kg_m2, "must be > 0")
        require(self.distal_inertia_kg_m2 > 0, "distal_inertia_kg_m2", self.distal_inertia_kg_m2, "must be > 0")
        require(
            all(0 < x <= dbc_torque_max_nm() for x in self.torque_limit_nm),
            "torque_limit_nm",
            list(self.torque_limit_nm),
            f"every value must be in (0, {dbc_torque_max_nm():g}] (TORQUE_COMMAND range)",
        )
        require(self.max_speed_rad_s > 0, "max_speed_rad_s", self.max_speed_rad_s, "must be > 0")
        require(
            0 < self.counts_per_rev <= 1 << 24,
            "counts_per_rev",
            self.counts_per_rev,
            "must be in (0, 16777216] (24-bit JOINT_POSITION position)",
        )

    def model(self) -> Arm2Model:
        """The controller's model built from this table."""
        return Arm2Model(
            self.base_inertia_kg_m2,
            self.coupling_inertia_kg_m2,
            self.distal_inertia_kg_m2,
            self.gravity_nm,
            self.viscous_nm_s_per_rad,
        )


#: The reference of the arm when ``[run] reference`` is not given: paper B's trajectories.
DEFAULT_REFERENCE = "paper-b"

_COLUMNS = (
    "t_s",
    "q1_ref_rad",
    "q1_rad",
    "q2_ref_rad",
    "q2_rad",
    "q1_ref_dot_rad_s",
    "q2_ref_dot_rad_s",
    "e1_rad",
    "e2_rad",
)


class Arm2App(App):
    """Tracking on the two-link arm: paper B's bounded-torque laws, or any arm law.

    :param law: the law's spec (a registered name, ``FILE.py:CLASS``, ``MODULE:CLASS``) or class.
    :param task: the controller's model and limits.
    :param tables: the bound tables (see :meth:`tables_for`).
    :param period_s: control period T (s).
    :param reference: the reference's spec or class (default :data:`DEFAULT_REFERENCE`).
    :param name: how the run names the law (default: *law* if a spec, else ``module:class``).
    :raises PluginError: if the law or reference cannot be loaded.

    ``samples.csv`` columns: ``t_s, q1_ref_rad, q1_rad, q2_ref_rad, q2_rad, q1_ref_dot_rad_s,
    q2_ref_dot_rad_s, e1_rad, e2_rad``, the law's ``log_columns`` (paper B's: ``xi1_rad_s,
    xi2_rad_s, ff1_nm, ff2_nm``), then ``tau1_demand_nm, tau2_demand_nm, tau1_cmd_nm, tau2_cmd_nm``.
    """

    plant = "arm2"
    node_ids = (1, 2)
    feedback_role = "joint_position"
    #: The law of ``run.plant = "arm2"`` when ``run.law`` is not given.
    default_law = "atan"

    @staticmethod
    def planner_for(law_cls: type, planner: str | None) -> str:
        """The arm has no planner: its reference is ``[run] reference``."""
        return ""

    @classmethod
    def tables_for(cls, law_cls: type, planner: str | None, reference_cls: type | None) -> dict[str, type]:
        """``[controller.<name>]`` -> dataclass, every table a run reads beside ``[controller.arm2]``:
        the reference's (``reference``), the law's."""
        out: dict[str, type] = {}
        ref_cls = reference_cls if reference_cls is not None else load_reference(DEFAULT_REFERENCE)
        params = getattr(ref_cls, "Params", None)
        if params is not None:
            out["reference"] = params
        out.update(law_tables(law_cls))
        return out

    def __init__(
        self,
        law: str | type,
        task: Arm2Task,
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
        self.model = task.model()
        ref = reference if reference is not None else DEFAULT_REFERENCE
        ref_cls = load_reference(ref) if isinstance(ref, str) else ref
        self.reference = ref_cls(tables.get("reference") if getattr(ref_cls, "Params", None) else None, period_s)
        n = len(self.node_ids)
        self.law = LawGuard(build_law(law_cls, tables, period_s, task), self.law_name, n)
        self.columns = (
            _COLUMNS
            + self.law.log_columns
            + tuple(f"tau{i}_{kind}_nm" for kind in ("demand", "cmd") for i in self.node_ids)
        )
        feedback_bound = getattr(self.law.law, "feedback_bound_nm", None)
        #: Eq. 4 per joint (the model part also for a law without a bound, whose total is ``None``);
        #: empty when the reference cannot be bounded (it has no ``horizon_s``).
        self.bounds: tuple[BoundTerms, ...] = (
            torque_bounds(self.model, self.reference, feedback_bound, task.torque_bound, step_s=min(period_s, 1e-3))
            if hasattr(self.reference, "horizon_s")
            else ()
        )
        self.limiters = tuple(TorqueLimiter(lim) for lim in task.torque_limit_nm)
        self.angles = tuple(
            UnwrappedAngle(task.counts_per_rev, task.counts_per_rev, signed_raw=False) for _ in self.node_ids
        )
        self.estimator = BackwardDifference(n, period_s)
        self.plausibility = Plausibility(task.max_speed_rad_s, period_s)
        self.joints = tuple(
            JointSpec(
                name=f"joint{i}",
                node=i,
                target_rad=None,
                motion_end_s=None,
                position_col=f"q{i}_rad",
                reference_col=f"q{i}_ref_rad",
                demand_col=f"tau{i}_demand_nm",
                command_col=f"tau{i}_cmd_nm",
                torque_limit_nm=task.torque_limit_nm[i - 1],
                torque_bound_nm=self.bounds[i - 1].total_nm if self.bounds else None,
            )
            for i in self.node_ids
        )
        self.refusal: str | None = None
        self.reset()

    def reset(self) -> None:
        self.law.reset()
        self.estimator.reset()
        for lim in self.limiters:
            lim.reset()
        for a in self.angles:
            a.reset()
        self.plausibility.reset()

    def violations(self) -> list[str]:
        """Joints whose a-priori bound exceeds the limit, one sentence each (empty: none)."""
        out = []
        for b, j in zip(self.bounds, self.joints):
            total = b.total_nm
            if total is not None and total > j.torque_limit_nm:
                out.append(
                    f"joint {b.joint} (node {j.node}): a-priori torque bound {total:.2f} Nm "
                    f"(eq. 4 of Liu 2009, {b.mode}) exceeds the drive limit {j.torque_limit_nm:g} Nm"
                )
        return out

    def preflight(self) -> None:
        """Refuse to start a saturated law whose eq. 4 bound exceeds a drive limit (unless forced).

        :raises StartupRefused: naming joint, bound and limit.
        """
        found = self.violations()
        if not found:
            return
        self.refusal = "; ".join(found) + f" ({self.law_name} law)"
        if not self.forced:
            raise StartupRefused(self.refusal + "; lower kp/kd, or start anyway with --force")

    def diagnostics(self) -> dict[str, object]:
        """The bound check: per joint the bound and its terms, and whether a refusal was forced."""
        return {
            "torque_bound": {
                "mode": self.bounds[0].mode if self.bounds else None,
                "forced": bool(self.forced and self.refusal),
                "refusal": self.refusal,
                "joints": [
                    {
                        "joint": b.joint,
                        "bound_nm": b.total_nm,
                        "model_nm": b.model_nm,
                        "inertia_nm": b.inertia_nm,
                        "coriolis_nm": b.coriolis_nm,
                        "gravity_nm": b.gravity_nm,
                        "friction_nm": b.friction_nm,
                        "feedback_nm": b.feedback_nm,
                        "at_s": b.at_s,
                        "limit_nm": j.torque_limit_nm,
                    }
                    for b, j in zip(self.bounds, self.joints)
                ],
            }
        }

    def tick(self, k: int, t_s: float, feedback: dict[int, tuple[Value, ...]]) -> tuple[list[float], tuple[float, ...]]:
        q = tuple([a.peek(int(feedback[n][JOINT_POSITION])) for a, n in zip(self.angles, self.node_ids)])
        elapsed = self.plausibility.check(k, q, ("joint 1", "joint 2"))
        for a in self.angles:
            a.commit()
        self.plausibility.accept(k, q)
        q_dot = self.estimator.update(q, elapsed)
        qd, qd_dot, qd_ddot = self.reference(t_s)
        e = [qd[0] - q[0], qd[1] - q[1]]
        x = ArmInput(t_s, q, tuple(q_dot), tuple(qd), tuple(qd_dot), tuple(qd_ddot))
        law = self.law
        demand = law.vector(k, x)
        cmd = [lim(d) for lim, d in zip(self.limiters, demand)]
        row = (
            t_s,
            qd[0],
            q[0],
            qd[1],
            q[1],
            qd_dot[0],
            qd_dot[1],
            e[0],
            e[1],
            *law.log_row(),
            demand[0],
            demand[1],
            cmd[0],
            cmd[1],
        )
        return cmd, row
