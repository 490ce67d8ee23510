"""SEA plant (docs/design.md, 'The series elastic actuator') and the RK4 integrator."""

from __future__ import annotations

import math

import pytest

from canrig.rig_sim.integrate import integrate
from canrig.rig_sim.plants.sea import SeaParams, SeaPlant

LOSSLESS = SeaParams(link_damping_nm_s_per_rad=0.0, viscous_friction_nm_s_per_rad=0.0, coulomb_friction_nm=0.0)


def test_energy_conserved_without_damping_and_friction():
    """10 s from a twisted, swinging start at 0.1 ms steps: relative energy drift < 1e-6."""
    plant = SeaPlant(LOSSLESS)
    x = [0.3, 0.5, 0.9, -1.0]
    e0 = plant.energy(x)
    worst = 0.0
    for k in range(10_000):
        x = integrate(plant.derivatives, k * 1e-3, x, [0.0], 1e-3, 10)
        worst = max(worst, abs(plant.energy(x) - e0) / e0)
    assert worst < 1e-6


def test_damping_dissipates_energy():
    plant = SeaPlant(SeaParams())
    x = [0.3, 0.0, 0.0, 0.0]
    e0 = plant.energy(x)
    for k in range(2000):
        x = integrate(plant.derivatives, k * 1e-3, x, [0.0], 1e-3, 10)
    assert plant.energy(x) < 0.5 * e0


def test_static_equilibrium_holds():
    """At theta_f = q_d + G sin(q_d)/K with the motor torque balancing the spring, nothing moves."""
    p = SeaParams()
    plant = SeaPlant(p)
    qd = 0.6
    th = qd + p.gravity_nm * math.sin(qd) / p.stiffness_nm_per_rad
    x = [qd, 0.0, th, 0.0]
    u = [p.stiffness_nm_per_rad * (th - qd)]
    rhs = plant.derivatives(0.0, x, u)
    assert rhs == pytest.approx([0.0, 0.0, 0.0, 0.0], abs=1e-12)


def test_link_frequency_matches_spec():
    assert SeaPlant().link_frequency_rad_s(0.6) == pytest.approx(11.5, abs=0.05)


def test_rk4_is_fourth_order():
    plant = SeaPlant(LOSSLESS)
    x0 = [0.2, 0.0, 0.0, 0.0]
    ref = integrate(plant.derivatives, 0.0, x0, [0.0], 0.5, 8000)
    errs = []
    for n in (100, 200):
        x = integrate(plant.derivatives, 0.0, x0, [0.0], 0.5, n)
        errs.append(max(abs(a - b) for a, b in zip(x, ref)))
    assert errs[0] / errs[1] == pytest.approx(16, rel=0.1)  # halving h divides the error by 2**4


@pytest.mark.parametrize(
    "bad",
    [
        {"link_inertia_kg_m2": 0.0},
        {"stiffness_nm_per_rad": -1.0},
        {"coulomb_friction_nm": -0.1},
        {"link_counts_per_rev": 70000},
    ],
)
def test_bad_parameters_rejected(bad):
    from canrig.runtime.configfile import ParamError

    with pytest.raises(ParamError):
        SeaParams(**bad)


def test_integrate_rejects_bad_steps():
    plant = SeaPlant()
    with pytest.raises(ValueError, match="substeps"):
        integrate(plant.derivatives, 0.0, [0.0] * 4, [0.0], 1e-3, 0)
    with pytest.raises(ValueError, match="dt"):
        integrate(plant.derivatives, 0.0, [0.0] * 4, [0.0], 0.0, 1)


@pytest.mark.parametrize(
    "x,u", [([0.1, 0.3, 0.2, -0.5], 2.0), ([0.0, 0.0, 0.0, 0.0], 0.0), ([0.6, 0.0, 0.78, 1e-4], 3.3)]
)
def test_unrolled_advance_is_the_same_rk4(x, u):
    """SeaPlant.advance (the rig's hot path) computes exactly what integrate(rhs) computes."""
    plant = SeaPlant()
    for substeps in (1, 10, 30):
        assert plant.advance(x, [u], 1e-3, substeps) == integrate(plant.derivatives, 0.0, x, [u], 1e-3, substeps)
