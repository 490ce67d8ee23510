"""The two-link arm (docs/design.md, 'The two-link arm'): M symmetric positive definite, M' = C + C^T, energy conserved
without friction and torque; the rig's physics and the controller's model agree."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from canrig.firmware_py.models.arm2 import Arm2Model
from canrig.rig_sim.integrate import integrate
from canrig.rig_sim.plants.arm2 import Arm2Params, Arm2Plant
from canrig.runtime.configfile import ParamError

angle = st.floats(-2 * math.pi, 2 * math.pi)
speed = st.floats(-5.0, 5.0)

PLANT = Arm2Plant()
MODEL = Arm2Model(3.3, 0.12, 0.11, (48.02, 1.96), (2.5, 0.2))


def _rig_mass(q2: float) -> np.ndarray:
    m11, m12, m22 = PLANT.mass_matrix(q2)
    return np.array([[m11, m12], [m12, m22]])


@pytest.mark.parametrize(
    "mass", [_rig_mass, lambda q2: np.array(MODEL.mass_matrix((0.0, q2)))], ids=["rig", "firmware"]
)
@settings(max_examples=100, deadline=None)
@given(q2=angle)
def test_mass_matrix_symmetric_positive_definite(mass, q2):
    m = mass(q2)
    assert m[0, 1] == m[1, 0]
    assert np.all(np.linalg.eigvalsh(m) > 0.0)


def test_paper_values_of_m():
    assert MODEL.mass_matrix((0.0, 0.0)) == (pytest.approx((3.54, 0.23)), pytest.approx((0.23, 0.11)))
    assert PLANT.mass_matrix(math.pi / 2) == pytest.approx((3.3, 0.11, 0.11))


@settings(max_examples=100, deadline=None)
@given(q1=angle, q2=angle, v1=speed, v2=speed)
def test_m_dot_equals_c_plus_c_transpose(q1, q2, v1, v2):
    h = 1e-6
    # d/dt M(q(t)) along q' = v, by central differences
    m_dot = (_rig_mass(q2 + h * v2) - _rig_mass(q2 - h * v2)) / (2 * h)
    c = np.array(PLANT.coriolis_matrix(q2, v1, v2))
    assert np.allclose(m_dot, c + c.T, atol=1e-7)
    assert np.allclose(np.array(MODEL.coriolis_matrix((q1, q2), (v1, v2))), c, atol=0)


@pytest.mark.parametrize("x0", [[0.3, -0.5, 1.0, -2.0], [2.5, 1.0, 0.0, 0.0], [0.0, 3.0, -3.0, 4.0]])
def test_energy_conserved_without_friction_and_torque(x0):
    plant = Arm2Plant(dataclasses.replace(Arm2Params(), viscous_1_nm_s_per_rad=0.0, viscous_2_nm_s_per_rad=0.0))
    x, e0 = list(x0), plant.energy(x0)
    drift = 0.0
    for k in range(2000):  # 2 s at 1 kHz, 10 RK4 sub-steps: the rig's default
        x = integrate(plant.derivatives, k * 1e-3, x, [0.0, 0.0], 1e-3, 10)
        drift = max(drift, abs(plant.energy(x) - e0))
    assert drift < 1e-7 * max(1.0, abs(e0))


def test_friction_dissipates():
    x0 = [0.3, -0.5, 1.0, -2.0]
    x = integrate(PLANT.derivatives, 0.0, x0, [0.0, 0.0], 1.0, 1000)
    assert PLANT.energy(x) < PLANT.energy(x0)


@settings(max_examples=100, deadline=None)
@given(q1=angle, q2=angle, v1=speed, v2=speed, t1=st.floats(-100, 100), t2=st.floats(-20, 20))
def test_controller_model_inverts_the_rig_physics(q1, q2, v1, v2, t1, t2):
    """The law's feed-forward with (q, q', q'') of the rig returns the torque that produced them."""
    _, _, a1, a2 = PLANT.derivatives(0.0, [q1, q2, v1, v2], [t1, t2])
    tau = MODEL.feedforward((q1, q2), (0.0, 0.0), (v1, v2), (a1, a2))
    assert tau == pytest.approx((t1, t2), abs=1e-9)


def test_gravity_is_the_gradient_of_the_potential():
    h = 1e-6
    for q in [(0.3, 0.4), (-1.0, 2.0), (2.0, -0.5)]:

        def pot(a, b):
            return PLANT.energy([a, b, 0.0, 0.0])

        grad = (
            (pot(q[0] + h, q[1]) - pot(q[0] - h, q[1])) / (2 * h),
            (pot(q[0], q[1] + h) - pot(q[0], q[1] - h)) / (2 * h),
        )
        assert grad == pytest.approx(PLANT.gravity(*q), abs=1e-6)
        assert MODEL.gravity(q) == pytest.approx(PLANT.gravity(*q), abs=1e-12)


def test_maxima_over_q_match_a_grid():
    qs = np.linspace(-math.pi, math.pi, 721)
    for i in range(2):
        grid = max(math.hypot(*MODEL.mass_matrix((0.0, q2))[i]) for q2 in qs)
        assert MODEL.max_mass_row_norm(i) == pytest.approx(grid, rel=1e-9)
        gmax = max(abs(MODEL.gravity((a, b))[i]) for a in qs[::8] for b in qs[::8])
        assert gmax <= MODEL.max_gravity(i) + 1e-12 and gmax == pytest.approx(MODEL.max_gravity(i), rel=1e-3)
        v = (1.3, -2.1)
        cmax = max(math.hypot(*MODEL.coriolis_matrix((0.0, q2), v)[i]) for q2 in qs)
        assert MODEL.max_coriolis_row_norm(i, v) == pytest.approx(cmax, rel=1e-6)
    assert MODEL.max_gravity(0) == pytest.approx(49.98) and MODEL.max_gravity(1) == 1.96


def test_plant_interface():
    assert PLANT.node_ids == (1, 2) and PLANT.feedback_role == "joint_position"
    assert PLANT.peak_torque_nm == (120.0, 20.0)
    assert PLANT.sensor_angles([0.1, 0.2, 0.3, 0.4]) == ((0.1,), (0.2,))
    assert [e[0].counts_per_rev for e in PLANT.encoders] == [131072, 131072]


def test_params_validated():
    with pytest.raises(ParamError, match="positive definite"):
        Arm2Params(base_inertia_kg_m2=0.2)
    with pytest.raises(ParamError, match="counts_per_rev"):
        Arm2Params(counts_per_rev=1 << 25)
