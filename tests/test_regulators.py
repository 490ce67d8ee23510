"""Paper A's PD-type regulators (eqs. 38-40 of Yin 2018) against hand-computed values; ESC's
Newton-Raphson: tolerance, cap, warm start."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from canrig.firmware_py.laws.regulators import (
    EscGains,
    EscLaw,
    OgcGains,
    OgcLaw,
    SgcGains,
    SgcLaw,
    solve_link_equilibrium,
)
from canrig.runtime.configfile import ParamError

K, G, QD = 21.0, 6.7, 0.6
THETA_P = QD + G * math.sin(QD) / K  # 0.780148


def test_set_point_is_the_static_equilibrium():
    assert SgcLaw(SgcGains(), K, G, QD).theta_p == pytest.approx(0.780148, abs=1e-6)


def test_sgc_hand_computed():
    # tau = 8 (0.780148 - 0.5) - 1.8 * 0.4 + 6.7 sin 0.6 = 2.241183 - 0.72 + 3.783105 = 5.304288
    law = SgcLaw(SgcGains(), K, G, QD)
    tau = law.update(123.0, 45.0, 0.5, 0.4, -9.0)  # reference and q are ignored
    assert tau == pytest.approx(8 * (THETA_P - 0.5) - 1.8 * 0.4 + 6.7 * math.sin(0.6), abs=1e-12)
    assert tau == pytest.approx(5.304288, abs=1e-6)
    assert law.e == pytest.approx(THETA_P - 0.5) and law.gravity_term == pytest.approx(3.783105, abs=1e-6)


def test_ogc_hand_computed():
    # theta~ = 0.5 - 0.180148 = 0.319852; G sin = 6.7 * 0.314426 = 2.106656
    # tau = 12 * 0.280148 - 1.5 * 0.4 + 2.106656 = 3.361774 - 0.6 + 2.106656 = 4.868430
    law = OgcLaw(OgcGains(), K, G, QD)
    assert law.update(0.0, 0.0, 0.5, 0.4, 0.0) == pytest.approx(4.868430, abs=1e-6)
    assert law.gravity_term == pytest.approx(G * math.sin(0.5 - G * math.sin(QD) / K), abs=1e-12)


def test_esc_hand_computed_at_the_target_equilibrium():
    # at theta = theta_p the link equilibrium is q_d itself: qb = 0.6, the Kp term vanishes,
    # tau = G sin(0.6) - Kd theta' = 3.783105 - 1.8 * 0.1
    law = EscLaw(EscGains(), K, G, QD)
    tau = law.update(0.0, 0.0, THETA_P, 0.1, 0.0)
    assert law.q_bar == pytest.approx(0.6, abs=1e-6)
    assert tau == pytest.approx(G * math.sin(0.6) - 0.18, abs=1e-5)


def test_esc_hand_computed_away_from_it():
    # theta = 0: qb = 0 exactly; tau = 0 - K/(G + K) * 20 * (0 - 0.6) - 0 = 21/27.7 * 12 = 9.097473
    law = EscLaw(EscGains(), K, G, QD)
    assert law.update(0.0, 0.0, 0.0, 0.0, 0.0) == pytest.approx(21.0 / 27.7 * 12.0, abs=1e-9)
    assert law.q_bar == 0.0


@settings(max_examples=200, deadline=None)
@given(theta=st.floats(-3.0, 3.0), start=st.floats(-3.0, 3.0))
def test_newton_converges_within_tolerance(theta, start):
    res = solve_link_equilibrium(theta, G, K, start, 0.001, 50)
    assert res.converged and res.iterations <= 50
    # the residual of the equilibrium equation, in radians of qb: |f| / f' <= tol (quadratic
    # convergence makes it far smaller than the last step)
    f = G * math.sin(res.q_bar_rad) - K * (theta - res.q_bar_rad)
    assert abs(f) / (K - G) < 0.001


def test_newton_respects_its_cap():
    res = solve_link_equilibrium(2.5, G, K, -2.0, 1e-15, 2)
    assert res.iterations == 2 and not res.converged
    law = EscLaw(EscGains(tolerance_rad=1e-300, max_iterations=3), K, G, QD)
    law.update(0.0, 0.0, 0.4, 0.0, 0.0)
    law.update(0.0, 0.0, 0.5, 0.0, 0.0)
    assert law.iterations == 3 and law.non_converged == 2 and law.max_iterations_seen == 3


def test_warm_start_needs_fewer_iterations():
    law = EscLaw(EscGains(), K, G, QD)
    law.update(0.0, 0.0, 0.78, 0.0, 0.0)
    cold = law.iterations
    law.update(0.0, 0.0, 0.7801, 0.0, 0.0)  # one tick later: the last solution is 1e-4 away
    assert law.iterations == 1 < cold
    assert law.total_iterations == cold + 1
    law.reset()
    assert law.total_iterations == 0 and law.non_converged == 0


def test_esc_needs_k_above_g():
    with pytest.raises(ValueError, match="K > G"):
        EscLaw(EscGains(), 5.0, 6.7, QD)


@pytest.mark.parametrize("cls", [SgcGains, OgcGains, EscGains])
def test_gains_validated(cls):
    with pytest.raises(ParamError, match="kp"):
        cls(kp=0.0)
    with pytest.raises(ParamError, match="kd"):
        cls(kd=-1.0)


@pytest.mark.parametrize("law_cls,gains", [(SgcLaw, SgcGains()), (OgcLaw, OgcGains()), (EscLaw, EscGains())])
def test_regulators_ignore_the_reference_and_the_link(law_cls, gains):
    a, b = law_cls(gains, K, G, QD), law_cls(gains, K, G, QD)
    assert a.update(0.0, 0.0, 0.3, 0.2, 0.1) == b.update(9.0, -9.0, 0.3, 0.2, -5.0)
