"""RISE law (eqs. 19-20 of Yin 2018) against a two-step example computed by hand."""

from __future__ import annotations

import pytest

from canrig.firmware_py.laws.rise import RiseGains, RiseLaw
from canrig.runtime.configfile import ParamError


def test_two_step_hand_computed_example():
    # l1 = 5, l2 = 10, alpha = 5, beta = 10, K = 21 Nm/rad, T = 1 ms
    law = RiseLaw(RiseGains(), stiffness_nm_per_rad=21.0, period_s=0.001)
    # step 0: e1 = 0.1, e2 = 0.2 + 5 * 0.1 = 0.7 = e2(0) -> tau1 = 0, spring = 0
    assert law.update(0.1, 0.2, 0.0, 0.0, 0.0) == pytest.approx(0.0, abs=1e-15)
    assert law.e2 == pytest.approx(0.7)
    # integral after step 0: T * (11 * 5 * 0.7 + 10 * sgn(0.7)) = 0.0485
    assert law.integral == pytest.approx(0.0485)
    # step 1: e1 = 0.15, e2 = (0.3 - 0.5) + 5 * 0.15 = 0.55
    # tau1 = 11 * (0.55 - 0.7) + 0.0485 = -1.6015 ; spring = 21 * (0.05 - 0.01) = 0.84
    tau = law.update(0.2, 0.3, 0.05, 0.5, 0.01)
    assert law.e1 == pytest.approx(0.15)
    assert law.e2 == pytest.approx(0.55)
    assert law.tau1 == pytest.approx(-1.6015)
    assert law.spring_nm == pytest.approx(0.84)
    assert tau == pytest.approx(-0.7615)
    assert law.integral == pytest.approx(0.0485 + 0.001 * (55 * 0.55 + 10))


def test_reset_restarts_from_t0():
    law = RiseLaw(RiseGains(), 21.0, 0.001)
    law.update(0.1, 0.2, 0.0, 0.0, 0.0)
    law.update(0.2, 0.3, 0.05, 0.5, 0.01)
    law.reset()
    assert law.integral == 0.0
    assert law.update(0.3, 0.0, 0.0, 0.0, 0.0) == pytest.approx(0.0)


def test_sign_term_pushes_against_negative_error():
    law = RiseLaw(RiseGains(l2=1.0, alpha=1.0, beta=100.0), 0.0, 0.01)
    law.update(-0.01, 0.0, 0.0, 0.0, 0.0)
    assert law.integral < 0


@pytest.mark.parametrize("key,value", [("alpha", 0.5), ("l1", 0.4), ("l2", 0.0), ("beta", -1.0)])
def test_stability_conditions_enforced(key, value):
    with pytest.raises(ParamError, match=key):
        RiseGains(**{key: value})
