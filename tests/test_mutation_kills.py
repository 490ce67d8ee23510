"""Tests written to kill the mutants the rest of the suite let live (``make mutate``, docs/testing.md):
the configuration checks and the controller's pure parts (limiter, laws, planners, estimators). The
supervisor, the drive and the rig node have theirs in ``test_supervisor_mutation_kills.py``,
``test_drive_mutation_kills.py`` and ``test_rig_node_mutation_kills.py``.

Each pins down a behaviour a surviving mutant changed without any test noticing: a boundary of a
configuration check and its one-line message (which names key, value and condition: bad input
gets a clear error), a counter, a branch of a law, a bound of a loop. Values are computed by hand
in the comments. Mutants that cannot be told apart from the original by any input are listed as
equivalent in docs/testing.md instead.
"""

from __future__ import annotations

import math

import pytest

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
