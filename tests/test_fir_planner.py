"""FIR-DF planner (docs/design.md, 'FIR digital-filter planner'; eqs. 6-18 of Yin 2018): coefficients,
amplitude response, derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from canrig.firmware_py.plan.fir import FirParams, FirPlanner, amplitude_response, fir_coefficients
from canrig.firmware_py.plan.trajectory import BangBangTrajectory
from canrig.runtime.configfile import ParamError

P = FirParams()


def test_raw_coefficients_sum_to_the_papers_misprint():
    assert sum(fir_coefficients(P, normalise=False)) == pytest.approx(1.0607, abs=5e-5)


def test_normalised_coefficients_sum_to_one_and_are_symmetric():
    c = fir_coefficients(P)
    assert len(c) == P.n + 1
    assert sum(c) == pytest.approx(1.0, abs=1e-12)
    assert c == pytest.approx(tuple(reversed(c)), abs=1e-15)
    assert max(c) == c[P.n // 2]


def test_amplitude_below_5_percent_from_9_to_41_rad_s():
    c = fir_coefficients(P)
    for w in np.linspace(9.0, 41.0, 321):
        assert abs(amplitude_response(c, w, P.spacing_s)) < 0.05, w


@pytest.mark.parametrize("omega", [5.0, 45.0])
def test_amplitude_not_suppressed_outside_the_band(omega):
    c = fir_coefficients(P)
    assert abs(amplitude_response(c, omega, P.spacing_s)) > 0.05


def test_unit_gain_at_dc():
    c = fir_coefficients(P)
    assert amplitude_response(c, 0.0, P.spacing_s) == pytest.approx(1.0)


def test_band_edges_match_spec():
    """|W| crosses 5 % near 8.8 and 41.4 rad/s (docs/design.md, 'FIR digital-filter planner')."""
    c = fir_coefficients(P)
    w = np.linspace(6.0, 45.0, 39001)
    inside = np.array([abs(amplitude_response(c, x, P.spacing_s)) < 0.05 for x in w])
    lo, hi = w[inside][0], w[inside][-1]
    assert lo == pytest.approx(8.8, abs=0.1)
    assert hi == pytest.approx(41.4, abs=0.1)


@pytest.mark.parametrize("n", [3, 0, 7])
def test_odd_or_tiny_n_rejected(n):
    with pytest.raises(ParamError, match="even"):
        FirParams(n=n)


def _planner(start=0.0, target=0.78):
    base = BangBangTrajectory(start, target, 0.3)
    return FirPlanner(base, fir_coefficients(P), P.spacing_s, base.duration_s)


def test_planner_rest_to_rest_ends_at_1_6_s():
    pl = _planner()
    assert pl.end_s == pytest.approx(1.6)
    assert pl(-0.1) == (0.0, 0.0, 0.0)
    assert pl(0.0)[0] == 0.0
    pos, vel, acc = pl(1.6 + 1e-9)
    assert pos == pytest.approx(0.78, abs=1e-12) and vel == pytest.approx(0.0, abs=1e-9) and acc == 0.0


@pytest.mark.parametrize("t", np.linspace(0.01, 1.59, 60))
def test_planner_derivatives_match_finite_differences(t):
    pl = _planner(0.1, 0.9)
    h = 1e-6
    _pos, vel, acc = pl(t)
    p_plus, v_plus, _ = pl(t + h)
    p_minus, v_minus, _ = pl(t - h)
    assert (p_plus - p_minus) / (2 * h) == pytest.approx(vel, abs=1e-6)
    # acceleration jumps where an impulse switches the base phase; skip those instants
    switches = [d + s for d in np.arange(0, 1.0 + 1e-9, P.spacing_s) for s in (0.0, 0.3, 0.6)]
    if min(abs(t - s) for s in switches) > 2 * h:
        assert (v_plus - v_minus) / (2 * h) == pytest.approx(acc, abs=1e-4)


def test_base_trajectory_eq37_values():
    g = BangBangTrajectory(0.0, 0.780, 0.3)
    assert g.accel == pytest.approx(8.667, abs=1e-3)
    assert g(0.3)[0] == pytest.approx(0.39)
    assert g(0.3)[1] == pytest.approx(8.667 * 0.3, abs=1e-3)
    assert g(0.6) == (0.78, 0.0, 0.0)


def test_motor_target_from_the_static_equilibrium():
    from canrig.firmware_py.apps.sea import SeaTask

    assert SeaTask().motor_target_rad == pytest.approx(0.6 + 6.7 * math.sin(0.6) / 21, abs=1e-12)
    assert SeaTask().motor_target_rad == pytest.approx(0.780, abs=1e-3)
