"""Tests written to kill the mutants the rest of the suite let live (``make mutate``, docs/testing.md).

Each pins down a behaviour a surviving mutant changed without any test noticing: a boundary of a
configuration check and its one-line message (which names key, value and condition: bad input
gets a clear error), a counter, a branch of a law, a bound of a loop. Values are computed by hand
in the comments. Mutants that cannot be told apart from the original by any input are listed as
equivalent in docs/testing.md instead.
"""

from __future__ import annotations

import math

import pytest
from helpers import canrig_node

from canrig.firmware_py.apps.arm2 import Arm2Task
from canrig.firmware_py.estimate import PseudoVelocityParams
from canrig.firmware_py.laws.bounded import AtanGains, LinearGains, TanhGains
from canrig.firmware_py.laws.regulators import (
    EscGains,
    EscLaw,
    OgcGains,
    OgcLaw,
    SgcGains,
    SgcLaw,
    solve_link_equilibrium,
)
from canrig.firmware_py.laws.rise import RiseGains, RiseLaw
from canrig.firmware_py.limit import TorqueLimiter
from canrig.firmware_py.plan.fir import FirParams, FirPlanner, fir_coefficients, fir_impulses
from canrig.firmware_py.plan.reference import ArmReferenceParams
from canrig.firmware_py.plan.shaper import ImpulseShaper
from canrig.firmware_py.plan.trajectory import BangBangTrajectory, BaseTrajectoryParams
from canrig.firmware_py.plan.zvdd import ZvddParams
from canrig.rig_sim.plants.arm2 import Arm2Params
from canrig.rig_sim.plants.sea import SeaParams
from canrig.runtime.configfile import ParamError

# -- configuration checks: the boundary, and the exact one-line message --------------------------------
#: (class, key, value at the boundary that must be refused, the message, a value just inside)
BOUNDARIES = [
    (RiseGains, "l1", 0.5, "l1 = 0.5: must be > 1/2 (eq. 32 of Yin 2018)", 0.5000001),
    (RiseGains, "alpha", 0.5, "alpha = 0.5: must be > 1/2 (eq. 32 of Yin 2018)", 0.5000001),
    (RiseGains, "l2", 0.0, "l2 = 0.0: must be > 0 (eq. 32 of Yin 2018)", 0.5),
    (RiseGains, "beta", 0.0, "beta = 0.0: must be > 0 (eq. 32 of Yin 2018)", 0.5),
    (SgcGains, "kp", 0.0, "kp = 0.0: must be > 0", 0.5),
    (SgcGains, "kd", -1e-9, "kd = -1e-09: must be >= 0", 0.0),
    (OgcGains, "kp", 0.0, "kp = 0.0: must be > 0", 0.5),
    (OgcGains, "kd", -0.5, "kd = -0.5: must be >= 0", 0.5),
    (EscGains, "kp", 0.0, "kp = 0.0: must be > 0", 0.5),
    (EscGains, "kd", -0.5, "kd = -0.5: must be >= 0", 0.0),
    (EscGains, "tolerance_rad", 0.0, "tolerance_rad = 0.0: must be > 0", 0.5),
    (EscGains, "max_iterations", 0, "max_iterations = 0: must be >= 1", 1),
    (FirParams, "n", 0, "n = 0: must be an even integer >= 2 (even symmetry, eq. 14)", 2),
    (FirParams, "n", 3, "n = 3: must be an even integer >= 2 (even symmetry, eq. 14)", 4),
    (FirParams, "tp_s", 0.0, "tp_s = 0.0: must be > 0", 0.5),
    (FirParams, "omega_b_rad_s", -1e-9, "omega_b_rad_s = -1e-09: must be >= 0", 0.0),
    (FirParams, "omega_c_rad_s", 2.0, "omega_c_rad_s = 2.0: must be > omega_b_rad_s = 2.0", 2.5),
    (BaseTrajectoryParams, "accel_time_s", 0.0, "accel_time_s = 0.0: must be > 0", 0.5),
    (ZvddParams, "omega_rad_s", 0.0, "omega_rad_s = 0.0: must be > 0", 0.5),
    (PseudoVelocityParams, "mu", 0.0, "mu = 0.0: must be > 0 (eq. 2 of Liu 2009)", 0.5),
    (AtanGains, "ke", (1.0, 0.999), "ke = [1.0, 0.999]: every value must be >= 1 (eq. 3 of Liu 2009)", (1.0, 1.0)),
    (AtanGains, "kp", (4.5,), "kp = [4.5]: must have one value per joint (2)", (4.5, 4.0)),
    (TanhGains, "kd", (0.5, 0.0), "kd = [0.5, 0.0]: every value must be > 0 (eq. 3 of Liu 2009)", (0.5, 0.5)),
    (LinearGains, "kp", (0.0, 1.0), "kp = [0.0, 1.0]: every value must be > 0 (eq. 3 of Liu 2009)", (0.5, 0.5)),
    (ArmReferenceParams, "omega_rad_s", (6.0, 0.0), "omega_rad_s = [6.0, 0.0]: every value must be > 0", (6.0, 0.5)),
    (ArmReferenceParams, "step_deg", (60.0,), "step_deg = [60.0]: must have one value per joint (2)", (60.0, 1.0)),
    (SeaParams, "link_inertia_kg_m2", 0.0, "link_inertia_kg_m2 = 0.0: must be > 0", 0.5),
    (SeaParams, "coulomb_friction_nm", -1e-9, "coulomb_friction_nm = -1e-09: must be >= 0", 0.0),
    (SeaParams, "motor_counts_per_rev", 0, "motor_counts_per_rev = 0: must be > 0", 1),
    (
        SeaParams,
        "link_counts_per_rev",
        65537,
        "link_counts_per_rev = 65537: must be <= 65536 (16-bit load_position in ENCODERS_1)",
        65536,
    ),
    (
        Arm2Task,
        "viscous_nm_s_per_rad",
        (2.5, -1e-9),
        "viscous_nm_s_per_rad = [2.5, -1e-09]: every value must be >= 0 (the torque bound, eq. 4 of Liu 2009,"
        " assumes friction that dissipates)",
        (2.5, 0.0),
    ),
    (Arm2Params, "distal_inertia_kg_m2", 0.0, "distal_inertia_kg_m2 = 0.0: must be > 0", 0.05),
    (Arm2Params, "viscous_2_nm_s_per_rad", -1e-9, "viscous_2_nm_s_per_rad = -1e-09: must be >= 0", 0.0),
    (
        Arm2Params,
        "counts_per_rev",
        (1 << 24) + 1,
        "counts_per_rev = 16777217: must be in (0, 16777216] (24-bit position in JOINT_POSITION_n)",
        1 << 24,
    ),
    (
        Arm2Params,
        "counts_per_rev",
        0,
        "counts_per_rev = 0: must be in (0, 16777216] (24-bit position in JOINT_POSITION_n)",
        1,
    ),
]


@pytest.mark.parametrize("cls,key,bad,message,good", BOUNDARIES, ids=lambda x: x if isinstance(x, str) else "")
def test_a_check_refuses_its_boundary_with_its_message_and_accepts_inside(cls, key, bad, message, good):
    with pytest.raises(ParamError) as err:
        cls(**{key: bad})
    assert str(err.value) == message
    assert (err.value.key, err.value.value) == (key, list(bad) if isinstance(bad, tuple) else bad)
    assert getattr(cls(**{key: good}), key) == good


def test_the_arm_refuses_a_mass_matrix_that_is_not_positive_definite():
    # det M = (a + 2b s) c - (c + b s)^2 at s = -1 with a = 0.1, b = 0.12, c = 0.11: (-0.14)(0.11) - 0.0001 < 0
    with pytest.raises(ParamError, match=r"^base_inertia_kg_m2 = 0\.1: M\(q\) must be positive definite"):
        Arm2Params(base_inertia_kg_m2=0.1)


# -- the limiter ----------------------------------------------------------------------------------------
def test_limiter_counts_and_clamps_exactly():
    lim = TorqueLimiter(0.5)  # a limit below 1 Nm: the sign test must be against 0, not 1
    assert (lim.peak_demand_nm, lim.peak_command_nm, lim.hits, lim.non_finite) == (0.0, 0.0, 0, 0)
    assert lim(0.7) == 0.5 and lim(-0.7) == -0.5 and lim(0.5) == 0.5 and lim(-0.2) == -0.2
    assert lim.hits == 2  # exactly at the limit is not a hit
    assert (lim.peak_demand_nm, lim.peak_command_nm) == (0.7, 0.5)
    assert lim(math.nan) == 0.0 and lim(math.inf) == 0.0 and lim(-math.inf) == 0.0
    assert lim.non_finite == 3 and lim.hits == 2
    lim.reset()
    assert (lim.peak_demand_nm, lim.peak_command_nm, lim.hits, lim.non_finite) == (0.0, 0.0, 0, 0)
    assert lim(0.1) == 0.1 and (lim.peak_demand_nm, lim.peak_command_nm) == (0.1, 0.1)


def test_limiter_refuses_a_limit_that_is_not_positive():
    for bad in (0.0, -1.0):
        with pytest.raises(ValueError, match=rf"^limit_nm = {bad}: must be > 0$"):
            TorqueLimiter(bad)
    assert TorqueLimiter(0.5).limit_nm == 0.5


# -- RISE ----------------------------------------------------------------------------------------------
def test_rise_integral_uses_sgn_of_e2_and_is_zero_at_e2_zero():
    """One step by hand: l1 = 5, l2 = 10, alpha = 5, beta = 10, T = 1 ms. With e1 = e2 = 0 the
    integral does not move; with e2 = -0.1 it moves by T (11 * 5 * -0.1 - 10) = -0.0155."""
    law = RiseLaw(RiseGains(), 21.0, 0.001)
    assert (law.e1, law.e2, law.tau1, law.spring_nm, law.integral) == (0.0, 0.0, 0.0, 0.0, 0.0)
    law.update(0.0, 0.0, 0.0, 0.0, 0.0)  # e2 = 0: sgn(0) = 0
    assert law.integral == 0.0
    law.update(0.0, -0.1, 0.0, 0.0, 0.0)  # e1 = 0, e2 = -0.1
    assert law.integral == pytest.approx(0.001 * (11 * 5 * -0.1 - 10.0), abs=1e-15)
    law.update(0.0, 0.3, 0.0, 0.0, 0.0)  # e2 = 0.3 > 0: + T (11 * 5 * 0.3 + 10)
    assert law.integral == pytest.approx(0.001 * (11 * 5 * -0.1 - 10.0) + 0.001 * (11 * 5 * 0.3 + 10.0), abs=1e-15)


# -- the regulators ------------------------------------------------------------------------------------
def test_regulators_log_their_terms_and_reset_them():
    sgc = SgcLaw(SgcGains(), 21.0, 6.7, 0.6)
    assert sgc.log_row() == (0.0, 0.0)
    tau = sgc.update(0.0, 0.0, 0.1, 0.2, 0.0)
    theta_p = 0.6 + 6.7 * math.sin(0.6) / 21.0
    assert sgc.e == pytest.approx(theta_p - 0.1) and sgc.log_row() == (sgc.e, 6.7 * math.sin(0.6))
    assert tau == pytest.approx(8.0 * (theta_p - 0.1) - 1.8 * 0.2 + 6.7 * math.sin(0.6))
    sgc.reset()
    assert sgc.log_row() == (0.0, 0.0)
    ogc = OgcLaw(OgcGains(), 21.0, 6.7, 0.6)
    tau = ogc.update(0.0, 0.0, 0.1, 0.2, 0.0)
    grav = 6.7 * math.sin(0.1 - 6.7 * math.sin(0.6) / 21.0)
    assert ogc.log_row() == (pytest.approx(theta_p - 0.1), pytest.approx(grav))
    assert tau == pytest.approx(12.0 * (theta_p - 0.1) - 1.5 * 0.2 + grav)
    ogc.reset()
    assert ogc.log_row() == (0.0, 0.0)


def test_regulators_refuse_a_stiffness_that_is_not_positive():
    with pytest.raises(ValueError, match=r"^stiffness_nm_per_rad = 0\.0: must be > 0$"):
        SgcLaw(SgcGains(), 0.0, 6.7, 0.6)
    assert SgcLaw(SgcGains(), 0.5, 0.1, 0.6).k == 0.5  # a stiffness below 1 is a stiffness


def test_esc_needs_k_above_g():
    with pytest.raises(ValueError, match=r"^ESC needs K > G for a unique link equilibrium \(K = 6\.7, G = 6\.7\)$"):
        EscLaw(EscGains(), 6.7, 6.7, 0.6)
    EscLaw(EscGains(), 6.8, 6.7, 0.6)


def test_newton_counts_its_steps_and_stops_at_the_cap():
    """G sin(qb) - K (theta - qb) = 0 from qb = 0, theta = 0.5, G = 6.7, K = 21: converges in a few
    steps; with a cap of 1 it stops after exactly one step, not converged."""
    full = solve_link_equilibrium(0.5, 6.7, 21.0, 0.0, 1e-12, 50)
    assert full.converged and 6.7 * math.sin(full.q_bar_rad) == pytest.approx(21.0 * (0.5 - full.q_bar_rad))
    one = solve_link_equilibrium(0.5, 6.7, 21.0, 0.0, 1e-12, 1)
    assert (one.iterations, one.converged) == (1, False)
    first = 0.0 - (6.7 * 0.0 - 21.0 * 0.5) / (6.7 * 1.0 + 21.0)  # one Newton step by hand
    assert one.q_bar_rad == pytest.approx(first, abs=1e-15)
    two = solve_link_equilibrium(0.5, 6.7, 21.0, 0.0, 1e-12, 2)
    assert (two.iterations, two.converged) == (2, False)
    # from the solution, the first step is below any tolerance: converged after one step
    exact = solve_link_equilibrium(0.5, 6.7, 21.0, full.q_bar_rad, 1.0, 5)
    assert (exact.iterations, exact.converged) == (1, True)


def test_esc_counters_warm_start_and_torque_by_hand():
    gains = EscGains()
    law = EscLaw(gains, 21.0, 6.7, 0.6)
    assert (law.q_bar, law.iterations, law.total_iterations, law.max_iterations_seen) == (0.0, 0, 0, 0)
    assert law.log_row() == (0.0, 0.0)
    tau = law.update(0.0, 0.0, 0.5, 0.1, 0.0)
    ref = solve_link_equilibrium(0.5, 6.7, 21.0, 21.0 * 0.5 / (21.0 + 6.7), 0.001, 20)
    qb = ref.q_bar_rad
    assert (law.q_bar, law.iterations) == (qb, ref.iterations) and law.log_row() == (qb, float(ref.iterations))
    assert law.total_iterations == law.max_iterations_seen == ref.iterations
    want = 6.7 * math.sin(qb) - 21.0 / (6.7 * math.cos(qb) + 21.0) * 20.0 * (qb - 0.6) - 1.8 * 0.1
    assert tau == pytest.approx(want, abs=1e-12)
    assert law.e == pytest.approx(0.6 + 6.7 * math.sin(0.6) / 21.0 - 0.5)  # theta_p - theta, logged
    law.update(0.0, 0.0, 0.5, 0.1, 0.0)  # warm start from qb: one step
    assert law.iterations == 1 and law.total_iterations == ref.iterations + 1
    assert law.max_iterations_seen == ref.iterations
    capped = EscLaw(EscGains(max_iterations=1, tolerance_rad=1e-15), 21.0, 6.7, 0.6)
    capped.update(0.0, 0.0, 0.5, 0.0, 0.0)
    assert capped.non_converged == 1 and capped.max_iterations_seen == 1
    capped.reset()
    assert (capped.non_converged, capped.total_iterations, capped.q_bar, capped.iterations) == (0, 0, 0.0, 0)


# -- the planners --------------------------------------------------------------------------------------
def test_fir_planner_keeps_its_coefficients_and_spacing():
    p = FirParams()
    c = fir_coefficients(p)
    fir = FirPlanner(BangBangTrajectory(0.0, 0.78, 0.3), c, p.spacing_s, 0.6)
    assert fir.coeffs == c and fir.spacing_s == 0.125
    assert fir_impulses(p) == tuple((cn, n * 0.125) for n, cn in enumerate(c))
    # the normalise flag of the table applies when none is passed
    raw = FirParams(normalise=False)
    assert sum(a for a, _t in fir_impulses(raw)) == pytest.approx(1.0607, abs=1e-4)
    assert sum(a for a, _t in fir_impulses(raw, normalise=True)) == pytest.approx(1.0)


def test_fir_coefficients_use_every_harmonic_up_to_n_over_2():
    """N = 2: L = 1, a_0 = (phi_B + phi_C)/pi, a_1 by eq. 18; c = (a_1/2, a_0/2, a_1/2)."""
    p = FirParams(n=2, tp_s=1.0, normalise=False)
    pb, pc = 2.0 * 0.5, 8.5 * 0.5
    a0 = (pb + pc) / math.pi
    a1 = 2 * (math.cos(pb) - math.cos(pc)) / (math.pi * (pc - pb))
    assert fir_coefficients(p) == pytest.approx((a1 / 2, a0 / 2, a1 / 2), abs=1e-15)


def test_bang_bang_trajectory_by_hand():
    """start 0.1, target 0.9, t1 = 0.3: a = 0.8 / 0.09 = 8.889 rad/s^2."""
    g = BangBangTrajectory(0.1, 0.9, 0.3)
    a = 0.8 / 0.09
    assert g.accel == pytest.approx(a) and g.duration_s == 0.6
    assert g(0.3) == pytest.approx((0.1 + 0.5 * a * 0.09, a * 0.3, a))  # the end of the rise: +a
    assert g(0.45) == pytest.approx((0.9 - 0.5 * a * 0.15**2, a * 0.15, -a))
    assert g(0.6) == (0.9, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"^accel_time_s = 0\.0: must be > 0$"):
        BangBangTrajectory(0.0, 1.0, 0.0)
    assert BangBangTrajectory(0.0, 1.0, 0.5).t1 == 0.5


def test_shaper_accelerates_until_its_end_and_names_an_empty_train():
    base = BangBangTrajectory(0.0, 0.78, 0.3)
    p = FirParams()
    sh = ImpulseShaper(base, fir_impulses(p), base.duration_s)
    # just before the end the last impulse's base still decelerates: the exact sum, not the rest value
    assert sh(sh.end_s - 5e-10)[2] == pytest.approx(-fir_coefficients(p)[-1] * base.accel)
    with pytest.raises(ValueError, match=r"^an impulse train needs at least one impulse$"):
        ImpulseShaper(base, (), 0.6)


# -- the supervisor ------------------------------------------------------------------------------------
def _sup(nodes=(1, 2)):
    from canrig.firmware_py.supervisor import Supervisor

    return Supervisor(nodes)


def test_supervisor_starts_in_boot_knowing_nothing():
    from canrig.firmware_py.supervisor import Phase

    sup = _sup()
    assert sup.phase is Phase.BOOT and sup.faults == [] and not sup.faulted
    assert sup.drive_state == {1: None, 2: None} and sup.statusword == {1: None, 2: None}
    assert sup.limit_active == {1: False, 2: False}
    assert not sup.all_known() and sup.enable_step() == {}


def test_supervisor_walks_the_enable_sequence_one_step_per_state():
    from canrig.dbc.canopen import Controlword, PowerState

    sup = _sup()
    sup.on_status(1, PowerState.SWITCH_ON_DISABLED.value, 0, None)
    assert not sup.all_known() and sup.enable_step() == {1: int(Controlword.shutdown)}
    sup.on_status(2, PowerState.READY_TO_SWITCH_ON.value, 0, None)
    assert sup.all_known() and not sup.all_in(PowerState.READY_TO_SWITCH_ON)
    assert sup.enable_step() == {1: int(Controlword.shutdown), 2: int(Controlword.switch_on)}
    sup.on_status(1, PowerState.SWITCHED_ON.value, 0, None)
    sup.on_status(2, PowerState.OPERATION_ENABLED.value, 0, None)
    assert sup.enable_step() == {1: int(Controlword.enable_operation)}
    sup.on_status(1, PowerState.NOT_READY_TO_SWITCH_ON.value, 0, None)
    assert sup.enable_step() == {}
    sup.on_status(1, PowerState.OPERATION_ENABLED.value | 0x0800, 0, None)  # bit 11: internal limit
    assert sup.all_in(PowerState.OPERATION_ENABLED) and sup.limit_active == {1: True, 2: False}
    assert sup.statusword[1] == 0x0A37 and not sup.faulted


def test_supervisor_resets_a_faulted_drive_once_then_refuses():
    from canrig.dbc.canopen import Controlword, PowerState
    from canrig.firmware_py.supervisor import Phase

    sup = _sup((1,))
    sup.on_status(1, PowerState.FAULT.value, 0x8250, None)  # not running yet: no fault recorded
    assert not sup.faulted and sup.drive_state[1] is PowerState.FAULT
    assert sup.enable_step() == {1: int(Controlword.fault_reset)}
    assert sup.enable_step() == {}  # a second fault reset is not sent...
    (fault,) = sup.faults  # ...the drive stays in fault: enabling ends
    assert (str(fault.reason), fault.node, fault.tick, fault.detail) == (
        "enable_refused",
        1,
        None,
        "drive stays in fault after a fault reset",
    )
    assert sup.phase is Phase.FAULT


def test_supervisor_faults_on_a_drive_fault_while_running_and_names_it():
    from canrig.dbc.canopen import PowerState
    from canrig.firmware_py.supervisor import Phase

    sup = _sup((1,))
    sup.phase = Phase.RUNNING
    sup.on_status(1, PowerState.FAULT.value, 0x8250, 17)
    (fault,) = sup.faults
    assert (str(fault.reason), fault.node, fault.tick) == ("drive_fault", 1, 17)
    assert fault.detail == "statusword 0x0218, error rpdo_timeout"
    sup2 = _sup((1,))
    sup2.phase = Phase.RUNNING
    sup2.on_status(1, PowerState.FAULT.value, 0x1234, 3)
    assert sup2.faults[0].detail == "statusword 0x0218, error 0x1234"


def test_supervisor_faults_on_an_implausible_statusword_and_keeps_the_last_state():
    from canrig.dbc.canopen import PowerState

    sup = _sup((1,))
    sup.on_status(1, PowerState.SWITCHED_ON.value, 0, None)
    sup.on_status(1, 0x0001, 0, 4)
    (fault,) = sup.faults
    assert (str(fault.reason), fault.node, fault.tick, fault.detail) == (
        "implausible_status",
        1,
        4,
        "statusword 0x0001",
    )
    assert sup.drive_state[1] is PowerState.SWITCHED_ON and sup.statusword[1] == 0x0001


def test_supervisor_emcy_zero_is_a_reset_and_others_fault():
    sup = _sup((1,))
    sup.on_emcy(1, 0, 5, 9)
    assert not sup.faulted
    sup.on_emcy(1, 0x8130, 7, 9)
    (fault,) = sup.faults
    assert (str(fault.reason), fault.node, fault.tick, fault.detail) == (
        "emcy",
        1,
        9,
        "error heartbeat_error (detail 7)",
    )


def test_supervisor_fault_record_keeps_every_field():
    from canrig.firmware_py.supervisor import Phase
    from canrig.runtime.faults import FaultReason

    sup = _sup((1,))
    rec = sup.fault(FaultReason.FEEDBACK_LOST, 12, node=1, detail="x", detection_ticks=3, cause=OSError)
    assert sup.faults == [rec] and sup.phase is Phase.FAULT and sup.faulted
    assert (rec.reason, rec.tick, rec.node, rec.detail, rec.detection_ticks, rec.cause) == (
        FaultReason.FEEDBACK_LOST,
        12,
        1,
        "x",
        3,
        OSError,
    )


# -- E2E ------------------------------------------------------------------------------------------------
def test_sync_counter_wraps_from_240_to_1_and_deltas_wrap_with_it():
    from canrig.dbc.e2e import CRC8_RESIDUE, SYNC_COUNTER_MAX, counter_delta, crc8, sync_counter

    assert SYNC_COUNTER_MAX == 240
    assert [sync_counter(k) for k in (0, 1, 238, 239, 240, 241, 480)] == [1, 2, 239, 240, 1, 2, 1]
    assert [counter_delta(a, b) for a, b in ((5, 5), (5, 6), (240, 1), (1, 240), (239, 2))] == [0, 1, 1, 239, 3]
    assert CRC8_RESIDUE == 0x3B
    # the identifier's high byte counts: 0x181 and 0x081 with the same payload give other CRCs
    assert crc8(0x181, b"\x00") != crc8(0x081, b"\x00") and crc8(0x7FF, b"") != crc8(0x0FF, b"")


# -- the drive -----------------------------------------------------------------------------------------
def _enabled(peak: float = 20.0):
    from canrig.dbc.canopen import Controlword
    from canrig.rig_sim.drive import Drive

    d = Drive(3, peak)
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        d.apply_controlword(int(cw))
    return d


def test_drive_refuses_a_peak_that_is_not_positive_and_starts_disabled():
    from canrig.dbc.canopen import PowerState
    from canrig.rig_sim.drive import Drive

    with pytest.raises(ValueError, match=r"^peak_torque_nm = 0: must be > 0$"):
        Drive(1, 0)
    d = Drive(7, 0.5)
    assert (d.node_id, d.peak_torque_nm, d.state, d.error_code) == (7, 0.5, PowerState.SWITCH_ON_DISABLED, 0)
    assert (d.command_nm, d.torque_nm, d.limit_active, d.saturations, d.enabled) == (0.0, 0.0, False, 0, False)


def test_drive_latches_clamps_and_counts_saturated_periods():
    d = _enabled(0.5)  # a peak below 1 Nm
    d.latch(0.7)
    assert (d.command_nm, d.torque_nm, d.limit_active, d.saturations) == (0.7, 0.5, True, 1)
    d.latch(-0.7)
    assert (d.torque_nm, d.saturations) == (-0.5, 2)
    d.latch(0.5)  # exactly the peak is not a saturation
    assert (d.torque_nm, d.limit_active, d.saturations) == (0.5, False, 2)
    d.latch(-0.2)
    assert d.torque_nm == -0.2 and d.statusword == 0x0237


def test_drive_limit_bit_and_torque_go_when_it_leaves_operation():
    from canrig.dbc.canopen import Controlword

    d = _enabled()
    d.latch(30.0)
    assert d.statusword == 0x0A37
    d.apply_controlword(int(Controlword.switch_on))  # disable operation: 0b0111
    assert (d.torque_nm, d.limit_active, d.statusword) == (0.0, False, 0x0233)
    d.latch(5.0)  # latched while not enabled: nothing applied, the limit bit stays clear
    assert (d.command_nm, d.torque_nm, d.limit_active) == (5.0, 0.0, False)


def test_drive_power_state_machine_transitions():
    from canrig.dbc.canopen import PowerState
    from canrig.rig_sim.drive import Drive

    d = Drive(1, 20.0)
    d.apply_controlword(0x0F)  # enable operation from switch on disabled: no transition
    assert d.state is PowerState.SWITCH_ON_DISABLED
    d.apply_controlword(0x06)
    d.apply_controlword(0x0F)  # from ready to switch on: switch on + enable operation (3 then 4)
    assert d.state is PowerState.OPERATION_ENABLED and d.taken == [3, 4]
    d.apply_controlword(0x06)  # shutdown from operation enabled: ready to switch on
    assert d.state is PowerState.READY_TO_SWITCH_ON
    e = _enabled()
    e.apply_controlword(0x0B)  # quick stop (bit 2 low), no torque to ramp: 0x605A = 2 ends in switch on disabled
    assert e.state is PowerState.SWITCH_ON_DISABLED and e.taken == [11, 12]
    f = _enabled()
    f.apply_controlword(0x0D)  # enable voltage low: switch on disabled
    assert f.state is PowerState.SWITCH_ON_DISABLED
    g = Drive(1, 20.0)
    g.apply_controlword(0x07)  # switch on from switch on disabled: not allowed
    assert g.state is PowerState.SWITCH_ON_DISABLED


def test_drive_fault_reset_acts_on_the_rising_edge_only():
    from canrig.dbc.canopen import PowerState

    d = _enabled()
    d.apply_controlword(0x80)  # a fault reset while not in fault: nothing, but the bit is now high
    d.fault(0x8130)
    assert (d.state, d.error_code, d.command_nm, d.torque_nm) == (PowerState.FAULT, 0x8130, 0.0, 0.0)
    d.apply_controlword(0x80)  # still high: no rising edge
    assert d.state is PowerState.FAULT and d.error_code == 0x8130
    d.apply_controlword(0x00)
    d.apply_controlword(0x80)  # the edge
    assert d.state is PowerState.SWITCH_ON_DISABLED and d.error_code == 0


# -- the watchdog --------------------------------------------------------------------------------------
def test_watchdog_command_timeout_counts_elapsed_periods():
    from canrig.rig_sim.watchdog import DriveWatchdog
    from canrig.runtime.faults import FaultReason

    wd = DriveWatchdog(3, 0)
    assert (wd.since_command, wd.since_heartbeat, wd.last_valid_period) == (0, 0, 0)
    assert wd.on_sync(True, False, 1, 1) is None and wd.on_sync(True, False, 1, 2) is None
    assert wd.on_sync(True, False, 1, 3) is FaultReason.COMMAND_TIMEOUT  # the 3rd SYNC without one
    wd.reset(10)
    assert (wd.since_command, wd.last_valid_period) == (0, 10)
    assert wd.on_sync(True, True, 1, 11) is None and wd.last_valid_period == 11
    assert wd.on_sync(True, False, 2, 13) is None and wd.since_command == 2  # a jump of 2 periods
    assert wd.on_sync(True, False, 1, 14) is FaultReason.COMMAND_TIMEOUT
    assert wd.on_sync(False, False, 5, 20) is None and (wd.since_command, wd.last_valid_period) == (0, 20)


def test_watchdog_heartbeat_timeout_is_strictly_more_than_its_syncs():
    from canrig.rig_sim.watchdog import DriveWatchdog
    from canrig.runtime.faults import FaultReason

    wd = DriveWatchdog(100, 3)
    for p in (1, 2, 3):
        assert wd.on_sync(True, True, 1, p) is None
    assert wd.since_heartbeat == 3
    assert wd.on_sync(True, True, 1, 4) is FaultReason.HEARTBEAT_LOST
    wd.heartbeat()
    assert wd.since_heartbeat == 0 and wd.on_sync(True, True, 2, 6) is None and wd.since_heartbeat == 2


# -- the rig node ---------------------------------------------------------------------------------------
def _node(**rig):
    from canrig.rig_sim.config import RigParams, RigSetup

    return canrig_node(RigSetup(plant="sea", rate_hz=1000.0, seed=0, rig=RigParams(**rig), plant_params=SeaParams()))


def _tx():
    from canrig.firmware_py.encode import CommandFrames

    return CommandFrames((1,))


def _names(frames):
    from canrig.dbc.codec import get_codec

    return [get_codec().by_id[m.arbitration_id].name for m in frames]


def _enabled_node(**rig):
    from canrig.dbc.canopen import NMT, Controlword

    node, tx = _node(**rig), _tx()
    node.boot()
    node.handle(tx.nmt(NMT.start))
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        node.handle(tx.controlword(1, int(cw), 0))
    return node


def test_node_boots_pre_operational_and_announces_itself():
    from canrig.dbc.canopen import NmtState

    node = _node()
    assert node.nmt_state is NmtState.pre_operational
    (hb,) = node.boot()
    assert _names([hb]) == ["HEARTBEAT_1"] and bytes(hb.data) == b"\x00"
    assert (node.periods, node.syncs, node.last_counter, node.t) == (0, 0, 0, 0.0)
    assert (node.physics_steps, node.late_commands, node.missing_commands, node.duplicate_syncs, node.ignored) == (
        0,
        0,
        0,
        0,
        0,
    )


def test_node_nmt_commands():
    from canrig.dbc.canopen import NMT, NmtState

    node, tx = _node(), _tx()
    node.boot()
    assert _names(node.handle(tx.nmt(NMT.start))) == ["STATUS_1"]  # event PDOs once on entering operational
    assert node.handle(tx.nmt(NMT.start)) == []  # already operational: nothing again
    assert node.nmt_state is NmtState.operational
    node.handle(tx.nmt(NMT.stop))
    assert node.nmt_state is NmtState.stopped
    node.handle(tx.nmt(NMT.enter_pre_operational))
    assert node.nmt_state is NmtState.pre_operational
    assert node.handle(tx.nmt(NMT.start, 5)) == [] and node.nmt_state is NmtState.pre_operational  # not ours
    assert _names(node.handle(tx.nmt(NMT.start, 1))) == ["STATUS_1"]  # ours by id
    boot = node.handle(tx.nmt(NMT.reset_communication, 0))
    assert _names(boot) == ["HEARTBEAT_1"] and bytes(boot[0].data) == b"\x00"
    assert node.nmt_state is NmtState.pre_operational
    assert _names(node.handle(tx.nmt(NMT.reset_node, 1))) == ["HEARTBEAT_1"]


def test_node_status_and_heartbeat_schedule():
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node(status_every=3, heartbeat_every=4)
    tx = _tx()
    got = []
    for k in range(8):
        got.append(_names(node.handle(tx.sync(sync_counter(k)))))
        node.handle(tx.torque(1, 0.0, sync_counter(k)))
    assert got == [
        ["STATUS_1", "HEARTBEAT_1", "ENCODERS_1"],
        ["ENCODERS_1"],
        ["ENCODERS_1"],
        ["STATUS_1", "ENCODERS_1"],
        ["HEARTBEAT_1", "ENCODERS_1"],
        ["ENCODERS_1"],
        ["STATUS_1", "ENCODERS_1"],
        ["ENCODERS_1"],
    ]


def test_node_counts_missing_commands_and_rejects_an_out_of_range_sync():
    import can

    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    tx = _tx()
    node.handle(tx.sync(sync_counter(0)))
    node.handle(tx.sync(sync_counter(1)))  # no command for tick 0
    assert node.missing_commands == 1
    bad = can.Message(arbitration_id=0x080, data=b"\xf1", is_extended_id=False)  # counter 241
    assert node.handle(bad) == [] and node.rejected["range"] == 1 and node.syncs == 2
    zero = can.Message(arbitration_id=0x080, data=b"\x00", is_extended_id=False)
    assert node.handle(zero) == [] and node.rejected["range"] == 2


def test_node_sync_loss_faults_with_emcy_status_and_a_record():
    from canrig.dbc.codec import get_codec
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    tx = _tx()
    for k in range(5):
        node.handle(tx.sync(sync_counter(k)))
        node.handle(tx.torque(1, 1.0, sync_counter(k)))
    out = node.sync_lost(0.012)  # 12 ms at 1 kHz: 12 periods of silence after the last command
    assert _names(out) == ["EMCY_1", "STATUS_1"]
    code, register, counter, detail = get_codec()["EMCY_1"].decode(out[0].data)
    assert (code, register, counter, detail) == (0x8100, 0x11, sync_counter(4), 12)
    (fault,) = node.faults
    assert fault.to_json() == {
        "time_s": 0.004,
        "node": 1,
        "code": "0x8100",
        "reason": "sync_loss",
        "periods_to_zero_torque": pytest.approx(12.0),
    }
    assert node.drives[1].torque_nm == 0.0 and not node.any_enabled
    assert node.sync_lost(0.1) == []  # nothing enabled any more: nothing more to say


def test_node_bus_lost_faults_silently_and_metrics_hold_every_counter():
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    tx = _tx()
    node.handle(tx.sync(sync_counter(0)))
    node.handle(tx.torque(1, 30.0, sync_counter(0)))
    node.handle(tx.sync(sync_counter(1)))  # latched 30 Nm: clamped to 20, one saturation
    node.bus_lost("OSError: gone")
    (fault,) = node.faults
    assert (str(fault.reason), fault.detail, fault.code, fault.periods_to_zero_torque) == (
        "bus_lost",
        "OSError: gone",
        0x8100,
        0,
    )
    m = node.metrics()
    assert m["plant"] == "sea" and (m["syncs"], m["periods"], m["physics_steps"]) == (2, 1, 10)
    assert (m["late_commands"], m["missing_commands"], m["duplicate_syncs"], m["frames_ignored"]) == (0, 0, 0, 0)
    assert m["frames_received"] == {
        "CONTROLWORD_1": 3,
        "NMT": 1,
        "SYNC": 2,
        "TORQUE_COMMAND_1": 1,
    }
    assert m["frames_rejected"] == {} and m["saturations"] == {"1": 1}
    assert m["faults"] == [fault.to_json()]


def test_node_controller_heartbeat_feeds_every_watchdog():
    from canrig.dbc.canopen import NmtState

    node = _enabled_node()
    node.watchdogs[1].since_heartbeat = 42
    assert node.handle(_tx().heartbeat(NmtState.operational)) == []
    assert node.watchdogs[1].since_heartbeat == 0 and node.rx["HEARTBEAT_CONTROLLER"] == 1


def test_node_a_controlword_reports_a_change_only_when_operational():
    from canrig.dbc.canopen import NMT, Controlword

    node, tx = _node(), _tx()
    node.boot()
    assert node.handle(tx.controlword(1, int(Controlword.shutdown), 0)) == []  # pre-operational: silent
    node.handle(tx.nmt(NMT.start))
    assert _names(node.handle(tx.controlword(1, int(Controlword.switch_on), 0))) == ["STATUS_1"]
    assert node.handle(tx.controlword(1, int(Controlword.switch_on), 0)) == []  # no change, no status


def test_supervisor_steps_every_drive_it_can_even_after_one_it_cannot():
    from canrig.dbc.canopen import Controlword, PowerState
    from canrig.runtime.faults import FaultReason

    sup = _sup((1, 2))
    assert sup.node_ids == (1, 2)
    sup.on_status(2, PowerState.SWITCH_ON_DISABLED.value, 0, None)  # node 1 not heard from yet
    assert sup.enable_step() == {2: int(Controlword.shutdown)}
    sup.on_status(1, PowerState.FAULT.value, 0x8250, None)
    assert sup.enable_step() == {1: int(Controlword.fault_reset), 2: int(Controlword.shutdown)}
    assert sup.enable_step() == {2: int(Controlword.shutdown)}  # node 1 refused, node 2 still stepped
    assert [str(f.reason) for f in sup.faults] == ["enable_refused"]
    rec = sup.fault(FaultReason.WATCHDOG, 3)
    assert (rec.detail, rec.node, rec.detection_ticks, rec.cause) == ("", None, None, None)


def test_drive_edges_a_first_fault_reset_and_a_fault_clears_the_limit_bit():
    from canrig.dbc.canopen import PowerState
    from canrig.rig_sim.drive import Drive

    fresh = Drive(1, 20.0)
    fresh.apply_controlword(0x80)  # the very first controlword is a fault reset: nothing to reset
    assert fresh.state is PowerState.SWITCH_ON_DISABLED
    d = _enabled(0.5)
    d.latch(-0.5)  # exactly minus the peak is not a saturation either
    assert (d.torque_nm, d.limit_active, d.saturations) == (-0.5, False, 0)
    d.latch(0.9)
    assert d.limit_active is True and d.statusword == 0x0A37
    d.fault(0x8250)
    assert d.limit_active is False and d.statusword == 0x0218


# -- the estimators ------------------------------------------------------------------------------------
def test_backward_difference_by_hand():
    from canrig.firmware_py.estimate import BackwardDifference

    with pytest.raises(ValueError, match=r"^period_s = 0\.0: must be > 0$"):
        BackwardDifference(2, 0.0)
    bd = BackwardDifference(2, 0.5)  # T = 0.5 s: a period below 1 s
    assert (bd.n, bd.velocity) == (2, [0.0, 0.0])
    assert bd.update([1.0, 2.0]) == [0.0, 0.0]  # v_0 = 0
    assert bd.update([1.5, 1.0]) == [1.0, -2.0]  # (x_k - x_{k-1}) / T
    assert bd.update([2.5, 1.0], elapsed_periods=2) == [1.0, 0.0]  # over the two periods that passed
    assert bd.velocity == [1.0, 0.0]
    bd.reset()
    assert bd.velocity == [0.0, 0.0] and bd.update([9.0, 9.0]) == [0.0, 0.0]
    assert bd.update([9.5, 8.0]) == [1.0, -2.0]


def test_pseudo_velocity_filter_state_and_reset():
    from canrig.firmware_py.estimate import PseudoVelocityFilter

    with pytest.raises(ValueError, match=r"^period_s = 0: must be > 0$"):
        PseudoVelocityFilter(PseudoVelocityParams(), 2, 0)
    f = PseudoVelocityFilter(PseudoVelocityParams(mu=2.0), 2, 0.5)  # mu T = 1: a = exp(-1)
    assert (f.mu, f.n, f.a) == (2.0, 2, pytest.approx(math.exp(-1.0)))
    assert f.r == [0.0, 0.0] and f.xi == [0.0, 0.0]
    assert f.update([0.5, -1.0]) == [1.0, -2.0] and f.xi == [1.0, -2.0]  # xi_0 = mu e_0
    a = math.exp(-1.0)
    assert f.r == pytest.approx([-(1 - a) * 1.0, (1 - a) * 2.0])  # r_1 = a r_0 - (1 - a) mu e_0
    f.reset()
    assert f.r == [0.0, 0.0] and f.xi == [0.0, 0.0]


# -- the bounded laws ----------------------------------------------------------------------------------
def test_bounded_law_construction_names_and_terms():
    from canrig.firmware_py.laws.bounded import BoundedTrackingLaw

    with pytest.raises(ValueError, match=r"^unknown saturation 'sat' \(valid: atan, tanh, linear\)$"):
        BoundedTrackingLaw("sat", TanhGains(), None)
    law = BoundedTrackingLaw("tanh", TanhGains(), None)
    assert (law.kind, law.gains, law.ke, law.kxi) == ("tanh", TanhGains(), (1.0, 1.0), (1.0, 1.0))
    assert law.feedforward_nm == law.p_term_nm == law.d_term_nm == [0.0, 0.0]
    assert law.feedback_bound_nm == pytest.approx((6.0, 4.5))
    assert BoundedTrackingLaw("linear", LinearGains(), None).feedback_bound_nm is None
    with pytest.raises(ParamError, match=r"^kd = \[1\.0\]: must have one value per joint \(2\)$"):
        TanhGains(kd=(1.0,))
    with pytest.raises(ParamError, match=r"^kxi = \[1\.0, 0\.5\]: every value must be >= 1 \(eq\. 3 of Liu 2009\)$"):
        AtanGains(kxi=(1.0, 0.5))
    assert AtanGains(ke=(1.0, 1.0)).ke == (1.0, 1.0)


def test_node_generic_integrator_is_the_plants_own():
    """A plant without its own unrolled RK4 is integrated by the generic one: the same numbers."""
    from canrig.dbc.e2e import sync_counter

    fast, generic = _enabled_node(), _enabled_node()
    generic.world.advance = None
    tx = _tx()
    for k in (0, 1, 2, 3, 5, 6):  # tick 4 skipped: two periods in one step
        for node in (fast, generic):
            node.handle(tx.sync(sync_counter(k)))
            node.handle(tx.torque(1, 3.0, sync_counter(k)))
    assert generic.x == pytest.approx(fast.x, rel=1e-12, abs=1e-15) and generic.x != [0.0] * 4
    assert generic.physics_steps == fast.physics_steps == 6 * 10


def test_node_counts_add_up_one_by_one():
    import can

    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    tx = _tx()
    foreign = can.Message(arbitration_id=0x5A5, data=b"\x01", is_extended_id=False)
    node.handle(foreign)
    node.handle(foreign)
    node.handle(can.Message(arbitration_id=0x201, data=b"\x00\x00", is_extended_id=False))
    node.handle(can.Message(arbitration_id=0x201, data=b"\x00\x00", is_extended_id=False))
    node.handle(tx.sync(sync_counter(0)))
    node.handle(tx.sync(sync_counter(239)))  # counter 240 is a valid counter
    node.handle(tx.sync(sync_counter(239)))
    node.handle(tx.sync(sync_counter(239)))
    node.handle(tx.torque(1, 1.0, sync_counter(5)))
    node.handle(tx.torque(1, 1.0, sync_counter(6)))
    bad = can.Message(arbitration_id=0x080, data=b"\xf1", is_extended_id=False)
    node.handle(bad)
    node.handle(bad)
    assert (node.ignored, node.rejected["dlc"], node.duplicate_syncs, node.late_commands) == (2, 2, 2, 2)
    assert node.rejected["range"] == 2 and node.periods == 239 and node.physics_steps == 2390


def test_node_perturbs_every_uncertain_parameter_by_the_seeded_spread():
    import random

    from canrig.rig_sim.config import RigParams, RigSetup

    node = canrig_node(
        RigSetup(plant="sea", rate_hz=1000.0, seed=7, rig=RigParams(param_spread=0.1), plant_params=SeaParams())
    )
    rng, nominal = random.Random(7), SeaParams()
    for field in SeaParams.UNCERTAIN:
        want = getattr(nominal, field) * (1.0 + 0.1 * rng.uniform(-1.0, 1.0))
        assert getattr(node.plant.params, field) == want, field
    assert node.plant.params.peak_torque_nm == 20.0  # not an uncertain parameter
    same = _node(param_spread=0.0)
    assert same.plant.params == SeaParams()


def test_node_command_timeout_record_and_capped_emcy_detail():
    from canrig.dbc.codec import get_codec
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    node.od[1].set(0x1400, 5, 2)  # the torque RPDO's deadline (CiA 301 event timer): 2 ms, 2 periods
    node._configure_pdos()
    tx = _tx()
    node.handle(tx.sync(sync_counter(0)))
    node.handle(tx.torque(1, 1.0, sync_counter(0)))
    node.handle(tx.sync(sync_counter(1)))  # latched: last valid command at period 1
    node.handle(tx.sync(sync_counter(2)))
    out = node.handle(tx.sync(sync_counter(3)))  # the 2nd SYNC without a command: fault
    assert _names(out)[:2] == ["EMCY_1", "STATUS_1"]
    (fault,) = node.faults
    assert (str(fault.reason), fault.code, fault.periods_to_zero_torque, fault.time_s) == (
        "command_timeout",
        0x8250,
        2,
        0.003,
    )
    assert node.drives[1].node_id == 1
    big = _enabled_node()
    big.handle(tx.sync(sync_counter(0)))
    (emcy, _status) = big.sync_lost(1e9)  # ~1e12 periods: the 32-bit detail word is capped
    assert get_codec()["EMCY_1"].decode(emcy.data)[3] == 0xFFFFFFFF


def test_node_sync_loss_sends_nothing_unless_operational():
    from canrig.dbc.canopen import NMT
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    node.handle(_tx().sync(sync_counter(0)))
    node.handle(_tx().nmt(NMT.stop))
    assert node.sync_lost(0.5) == [] and node.faults[0].reason.value == "sync_loss"


def test_node_enable_rearms_the_watchdog_and_reset_makes_new_drives():
    from canrig.dbc.canopen import NMT, Controlword
    from canrig.dbc.e2e import sync_counter

    node = _enabled_node()
    tx = _tx()
    for k in range(5):
        node.handle(tx.sync(sync_counter(k)))
        node.handle(tx.torque(1, 0.0, sync_counter(k)))
    node.handle(tx.controlword(1, int(Controlword.switch_on), 0))  # disable operation
    node.handle(tx.controlword(1, int(Controlword.enable_operation), 0))  # enabled again at period 4
    assert node.watchdogs[1].last_valid_period == 4 and node.watchdogs[1].since_command == 0
    node.handle(tx.controlword(1, int(Controlword.enable_operation), 0))  # no change: no re-arm
    node.handle(tx.nmt(NMT.reset_node, 0))
    drive = node.drives[1]
    assert drive.node_id == 1 and drive.peak_torque_nm == 20.0 and not drive.enabled


def test_arm_node_reports_each_joint_in_its_own_frame():
    from canrig.dbc.canopen import NMT, Controlword
    from canrig.dbc.codec import get_codec
    from canrig.dbc.e2e import sync_counter
    from canrig.firmware_py.encode import CommandFrames
    from canrig.rig_sim.config import RigParams, RigSetup

    node = canrig_node(RigSetup(plant="arm2", rate_hz=1000.0, seed=0, rig=RigParams(), plant_params=Arm2Params()))
    tx = CommandFrames((1, 2))
    node.boot()
    node.handle(tx.nmt(NMT.start))
    node.x = [0.5, -0.25, 0.0, 0.0]  # joint 1 at +0.5 rad, joint 2 at -0.25 rad
    out = node.handle(tx.sync(sync_counter(0)))
    frames = {get_codec().by_id[m.arbitration_id].name: m for m in out}
    pos1 = get_codec()["JOINT_POSITION_1"].decode(frames["JOINT_POSITION_1"].data)
    pos2 = get_codec()["JOINT_POSITION_2"].decode(frames["JOINT_POSITION_2"].data)
    assert pos1 == (math.floor(0.5 * 131072 / (2 * math.pi)), 1)
    assert pos2 == (math.floor(-0.25 * 131072 / (2 * math.pi)) % 131072, 1)
    assert _names(out)[-2:] == ["JOINT_POSITION_1", "JOINT_POSITION_2"]
    for cw in (Controlword.shutdown, Controlword.switch_on, Controlword.enable_operation):
        node.handle(tx.controlword(2, int(cw), 0))
    assert node.drives[2].enabled and not node.drives[1].enabled
