"""The two-link arm plant (rig_sim/plants/arm2.py) stepped directly, against eq. 1 of its docstring written
out here with numpy (M, C, G, Fv), integrated by a classical RK4 written here and by scipy's DOP853 at
tight tolerance. Non-default parameters, all distinct, so that a slip between any two of them shows."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from canrig.rig_sim.plants import default_substeps
from canrig.rig_sim.plants.arm2 import Arm2Params, Arm2Plant
from canrig.runtime.configfile import ParamError

# a, b, c (kg m^2), g1, g2 (Nm), f1, f2 (Nm s/rad): none equal, none 0, none the paper's
A, B, C, G1, G2, F1, F2 = 2.1, 0.35, 0.27, 31.0, 4.3, 1.7, 0.45
PARAMS = Arm2Params(
    base_inertia_kg_m2=A,
    coupling_inertia_kg_m2=B,
    distal_inertia_kg_m2=C,
    gravity_1_nm=G1,
    gravity_2_nm=G2,
    viscous_1_nm_s_per_rad=F1,
    viscous_2_nm_s_per_rad=F2,
    counts_per_rev=4096,
    peak_torque_1_nm=75.0,
    peak_torque_2_nm=9.5,
)
PLANT = Arm2Plant(PARAMS)

# (x = [q1, q2, q1', q2'], u = [tau1, tau2]): every component non-zero and distinct
STATES = [
    ([0.4, -0.9, 1.3, -2.2], [7.5, -1.8]),
    ([2.6, 1.1, -0.7, 3.1], [-12.0, 2.4]),
    ([-1.2, 2.8, 2.5, 0.6], [20.0, -6.0]),
]


def m_matrix(q2: float) -> np.ndarray:
    return np.array([[A + 2 * B * math.cos(q2), C + B * math.cos(q2)], [C + B * math.cos(q2), C]])


def c_matrix(q2: float, v1: float, v2: float) -> np.ndarray:
    return np.array([[-B * v2 * math.sin(q2), -B * (v1 + v2) * math.sin(q2)], [B * v1 * math.sin(q2), 0.0]])


def g_vector(q1: float, q2: float) -> np.ndarray:
    return np.array([G1 * math.sin(q1) + G2 * math.sin(q1 + q2), G2 * math.sin(q1 + q2)])


def f_ref(x, u) -> np.ndarray:
    """x' for eq. 1: q'' = M^-1 (tau - C q' - G - Fv q')."""
    q1, q2, v1, v2 = x
    v = np.array([v1, v2])
    rhs = np.asarray(u, float) - c_matrix(q2, v1, v2) @ v - g_vector(q1, q2) - np.array([F1, F2]) * v
    return np.concatenate([v, np.linalg.solve(m_matrix(q2), rhs)])


def rk4_ref(x, u, dt: float, n: int) -> np.ndarray:
    """Classical RK4, n equal steps over dt, u held."""
    x, h = np.array(x, float), dt / n
    for _ in range(n):
        k1 = f_ref(x, u)
        k2 = f_ref(x + 0.5 * h * k1, u)
        k3 = f_ref(x + 0.5 * h * k2, u)
        k4 = f_ref(x + h * k3, u)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def exact(x, u, dt: float) -> np.ndarray:
    # DOP853 (8th order) at rtol = atol = 1e-13: error ~1e-12, far below the RK4 errors compared with it (>= 1e-9)
    sol = solve_ivp(lambda _t, y: f_ref(y, u), (0.0, dt), x, method="DOP853", rtol=1e-13, atol=1e-13)
    assert sol.success
    return sol.y[:, -1]


# The plant's unrolled RK4 and rk4_ref are the same method with the same steps: they differ only by
# rounding (Cramer's rule against LU for the 2x2 solve, a few ulp per stage, <= 50 steps: < 1e-13).
# A change of any coefficient, sign or argument changes a step by O(h^2) or more, >= 1e-8 here.
SAME_METHOD = {"rel": 1e-12, "abs": 1e-12}


def test_matrices_are_those_of_the_docstring():
    for x, _ in STATES:
        q1, q2, v1, v2 = x
        m11, m12, m22 = PLANT.mass_matrix(q2)
        assert np.array([[m11, m12], [m12, m22]]) == pytest.approx(m_matrix(q2), rel=1e-15)
        assert np.array(PLANT.coriolis_matrix(q2, v1, v2)) == pytest.approx(c_matrix(q2, v1, v2), rel=1e-15)
        assert PLANT.gravity(q1, q2) == pytest.approx(tuple(g_vector(q1, q2)), rel=1e-15)


def test_rhs_solves_eq_1():
    for x, u in STATES:
        # 2x2 solve, cond(M) < 30 here: agreement to a few hundred ulp at most
        assert PLANT.derivatives(0.0, x, u) == pytest.approx(list(f_ref(x, u)), rel=1e-13, abs=1e-13)
    # time-invariant: t is ignored
    assert PLANT.derivatives(7.0, *STATES[0]) == PLANT.derivatives(0.0, *STATES[0])


@pytest.mark.parametrize(
    "case,dt,n",
    [(0, 0.2, 3), (1, 0.05, 1), (2, 1e-3, 2), (2, 0.5, 50), (0, 0.01, 7), (1, 0.3, 4)],
)
def test_advance_is_classical_rk4_of_eq_1(case, dt, n):
    x, u = STATES[case]
    before = list(x)
    got = PLANT.advance(x, u, dt, n)
    assert isinstance(got, list) and len(got) == 4
    assert got == pytest.approx(list(rk4_ref(x, u, dt, n)), **SAME_METHOD)
    assert x == before  # the caller's state is not modified
    assert got != pytest.approx(x, rel=1e-6)  # it moved


def test_advance_accepts_tuples_and_splits_into_equal_steps():
    x, u = STATES[1]
    # n sub-steps over dt are n single steps over dt / n (same h, so the same arithmetic)
    y = tuple(x)
    for _ in range(5):
        y = tuple(PLANT.advance(y, tuple(u), 0.02, 1))
    assert list(y) == pytest.approx(PLANT.advance(x, u, 0.1, 5), rel=1e-14, abs=1e-14)


@pytest.mark.parametrize("case", range(len(STATES)))
def test_advance_converges_at_fourth_order_to_the_solution(case):
    # RK4 has global error K h^4 (+ O(h^5)): halving h divides the error by 16 in the asymptotic range.
    # At h = 25, 12.5, 6.25 ms the measured ratios are 15.8 to 17.4 (the O(h^5) term still shows, < 10 %):
    # 16 +/- 25 %, [12, 20], admits that and excludes order 3 (8) and order 5 (32).
    x, u = STATES[case]
    ref = exact(x, u, 0.2)
    err = [np.max(np.abs(np.array(PLANT.advance(x, u, 0.2, n)) - ref)) for n in (8, 16, 32)]
    assert err[2] > 1e-10  # far above the reference's own error
    for coarse, fine in itertools.pairwise(err):
        assert 12.0 < coarse / fine < 20.0


def test_default_step_is_half_a_millisecond_and_far_below_one_count():
    assert Arm2Plant.max_step_s == 5e-4
    assert default_substeps("arm2", 1e-3) == 2 and default_substeps("arm2", 5e-4) == 1
    # one 1 kHz period at the default 2 sub-steps: error ~K h^4 ~1e-13 rad, against 2 pi / 4096 = 1.5e-3
    # rad per count; bound it by 1e-9 rad (the RK4 error estimate with K < 1e3 here, as measured above)
    for x, u in STATES:
        assert np.max(np.abs(np.array(PLANT.advance(x, u, 1e-3, 2))[:2] - exact(x, u, 1e-3)[:2])) < 1e-9


def test_energy_is_kinetic_plus_potential():
    for x, _ in STATES:
        q1, q2, v1, v2 = x
        v = np.array([v1, v2])
        expect = 0.5 * v @ m_matrix(q2) @ v + G1 * (1 - math.cos(q1)) + G2 * (1 - math.cos(q1 + q2))
        assert PLANT.energy(x) == pytest.approx(expect, rel=1e-14)


def test_power_balance_along_advance():
    # dE/dt = q'^T tau - q'^T Fv q' (P1: M' = C + C^T), integrated over dt = 1 ms by Simpson's rule on the
    # power at t = 0, dt/2, dt: quadrature error dt^5 / 2880 max|P| ~ 1e-18 (|P| ~ 1e3 here), RK4
    # state error ~1e-13 (h = 0.25 ms) times |dE/dx| ~ 1e2: bound 1e-10 J. Trapezoid would be O(dt^3), 1e-8.
    dt = 1e-3
    for x, u in STATES:

        def power(s, u=u):
            return s[2] * u[0] + s[3] * u[1] - F1 * s[2] ** 2 - F2 * s[3] ** 2

        mid, end = PLANT.advance(x, u, dt / 2, 2), PLANT.advance(x, u, dt, 4)
        simpson = dt / 6 * (power(x) + 4 * power(mid) + power(end))
        assert PLANT.energy(end) - PLANT.energy(x) == pytest.approx(simpson, abs=1e-10)


def test_plant_exposes_its_interface_with_these_parameters():
    assert PLANT.params is PARAMS
    assert Arm2Plant().params == Arm2Params() and Arm2Plant(None).peak_torque_nm == (120.0, 20.0)
    assert PLANT.name == "arm2" and PLANT.node_ids == (1, 2) and PLANT.feedback_role == "joint_position"
    assert PLANT.peak_torque_nm == (75.0, 9.5)
    assert PLANT.initial_state() == [0.0, 0.0, 0.0, 0.0]
    x = [0.1, -0.2, 0.3, -0.4]
    assert PLANT.sensor_angles(x) == ((0.1,), (-0.2,))
    assert [len(e) for e in PLANT.encoders] == [1, 1]
    assert [e[0].counts_per_rev for e in PLANT.encoders] == [4096, 4096]
    # each joint's encoder: floor(q * N / 2 pi) wrapped into [0, N)
    for q in (0.0, 1.0, -0.5, 7.0, -7.0):
        want = math.floor(q * 4096 / (2 * math.pi)) % 4096
        assert PLANT.encoders[0][0].counts(q) == want and PLANT.encoders[1][0].counts(q) == want
    assert PLANT.encoders[0][0] is not PLANT.encoders[1][0]


def test_uncertain_fields_are_the_seven_physical_parameters():
    assert Arm2Params.UNCERTAIN == (
        "base_inertia_kg_m2",
        "coupling_inertia_kg_m2",
        "distal_inertia_kg_m2",
        "gravity_1_nm",
        "gravity_2_nm",
        "viscous_1_nm_s_per_rad",
        "viscous_2_nm_s_per_rad",
    )


POSITIVE = ["base_inertia_kg_m2", "distal_inertia_kg_m2", "peak_torque_1_nm", "peak_torque_2_nm"]
NON_NEGATIVE = [
    "coupling_inertia_kg_m2",
    "gravity_1_nm",
    "gravity_2_nm",
    "viscous_1_nm_s_per_rad",
    "viscous_2_nm_s_per_rad",
]


@pytest.mark.parametrize("key", POSITIVE)
def test_positive_fields_refuse_zero(key):
    with pytest.raises(ParamError) as err:
        Arm2Params(**{key: 0.0})
    assert str(err.value) == f"{key} = 0.0: must be > 0"
    assert (err.value.key, err.value.value) == (key, 0.0)


@pytest.mark.parametrize("key", NON_NEGATIVE)
def test_non_negative_fields_refuse_below_zero_and_accept_zero(key):
    with pytest.raises(ParamError) as err:
        Arm2Params(**{key: -0.5})
    assert str(err.value) == f"{key} = -0.5: must be >= 0"
    assert (err.value.key, err.value.value) == (key, -0.5)
    assert getattr(Arm2Params(**{key: 0.0}), key) == 0.0


def test_mass_matrix_must_be_positive_definite_at_every_q2():
    # det M = (a + 2 b cos q2) c - (c + b cos q2)^2 = a c - c^2 - b^2 cos^2 q2: with b = c = 1 it is
    # a - 1 - cos^2 q2, exactly 0 at a = 2, cos q2 = +/-1 (refused), 0.001 at a = 2.001 (accepted)
    with pytest.raises(ParamError) as err:
        Arm2Params(base_inertia_kg_m2=2.0, coupling_inertia_kg_m2=1.0, distal_inertia_kg_m2=1.0)
    assert str(err.value) == (
        "base_inertia_kg_m2 = 2.0: M(q) must be positive definite for every q2 (min det = 0 with b = 1.0, c = 1.0)"
    )
    assert (err.value.key, err.value.value) == ("base_inertia_kg_m2", 2.0)
    Arm2Params(base_inertia_kg_m2=2.001, coupling_inertia_kg_m2=1.0, distal_inertia_kg_m2=1.0)
    with pytest.raises(ParamError, match=r"= 0\.1: .*\(min det = -0\.0155 with b = 0\.12, c = 0\.11\)$"):
        Arm2Params(base_inertia_kg_m2=0.1)


def test_a_mass_matrix_singular_to_rounding_is_refused():
    # a c - c^2 - b^2 is -5.5e-17 in exact arithmetic for these doubles (not positive definite). Evaluated in
    # floating point, (a + 2 b) c - (c + b)^2 (cos q2 = 1) rounds to +5.6e-17 and (a - 2 b) c - (c - b)^2
    # (cos q2 = -1) to -5.6e-17: checking both signs of cos q2 is what refuses it.
    a, b, c = 0.9514090909090906, 0.426, 0.264
    assert Fraction(a) * Fraction(c) - Fraction(c) ** 2 - Fraction(b) ** 2 < 0
    with pytest.raises(ParamError, match="must be positive definite"):
        Arm2Params(base_inertia_kg_m2=a, coupling_inertia_kg_m2=b, distal_inertia_kg_m2=c)


@pytest.mark.parametrize("counts,ok", [(0, False), (1, True), (1 << 24, True), ((1 << 24) + 1, False)])
def test_counts_per_rev_fits_24_bits(counts, ok):
    if ok:
        assert Arm2Params(counts_per_rev=counts).counts_per_rev == counts
        return
    with pytest.raises(ParamError) as err:
        Arm2Params(counts_per_rev=counts)
    why = "must be in (0, 16777216] (24-bit position in JOINT_POSITION_n)"
    assert str(err.value) == f"counts_per_rev = {counts}: {why}"
    assert (err.value.key, err.value.value) == ("counts_per_rev", counts)
