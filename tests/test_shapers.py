"""Impulse shapers (SPEC 3.1): ZVDD amplitudes and times, the Table 1 misprint, and FIR-DF, ZVDD
and the bare trajectory sharing one implementation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dbc.configfile import ParamError
from firmware_py.plan.fir import FirParams, FirPlanner, amplitude_response, fir_coefficients, fir_impulses
from firmware_py.plan.shaper import ConstantReference, ImpulseShaper, residual_ratio
from firmware_py.plan.trajectory import BangBangTrajectory
from firmware_py.plan.zvdd import TABLE1_AS_PRINTED, ZvddParams, zvdd_impulses


def test_zvdd_amplitudes_and_times_at_11_5_rad_s():
    imp = zvdd_impulses(ZvddParams())
    assert [a for a, _t in imp] == [0.125, 0.375, 0.375, 0.125]
    # T = 2 pi / 11.5 = 0.54636 s: 0, T/2, T, 3T/2 (Table 1's 0, 0.273, 0.546, 0.819 s)
    assert [t for _a, t in imp] == pytest.approx([0.0, 0.273182, 0.546364, 0.819546], abs=1e-6)
    # the paper's times are these, truncated to 1 ms
    assert [math.floor(t * 1000) / 1000 for _a, t in imp] == [t for _a, t in TABLE1_AS_PRINTED]


@pytest.mark.parametrize("omega", [8.0, 11.5, 13.0])
def test_zvdd_cancels_its_mode_with_zero_slope_and_curvature(omega):
    imp = zvdd_impulses(ZvddParams(omega_rad_s=omega))
    h = 1e-3 * omega
    v = [residual_ratio(imp, omega + k * h) for k in (-1, 0, 1)]
    assert v[1] == pytest.approx(0.0, abs=1e-12)
    # V(w) = |cos(pi w / (2 omega))|^3: third-order zero, so +/-0.1 % off gives ~1e-9
    assert max(v[0], v[2]) < 1e-8
    w = omega * 1.1
    assert residual_ratio(imp, w) == pytest.approx(abs(math.cos(math.pi * w / (2 * omega))) ** 3, abs=1e-12)


def test_table1_as_printed_is_not_a_zvdd_shaper():
    assert sum(a for a, _t in TABLE1_AS_PRINTED) == pytest.approx(1.0)
    assert TABLE1_AS_PRINTED[0][0] == 0.0  # no impulse at t = 0: a pure delay
    # it does cancel 11.5 rad/s (to the rounding of its times) but only to first order
    assert residual_ratio(TABLE1_AS_PRINTED, 11.5) < 1e-3
    textbook = zvdd_impulses(ZvddParams())
    for w in (10.35, 12.65):  # +/-10 %
        assert residual_ratio(TABLE1_AS_PRINTED, w) > 10 * residual_ratio(textbook, w)


def test_zvdd_frequency_validated():
    with pytest.raises(ParamError, match="omega_rad_s"):
        ZvddParams(omega_rad_s=0.0)


def test_residual_ratio_of_the_fir_train_is_abs_w():
    p = FirParams()
    c = fir_coefficients(p)
    for w in np.linspace(0.0, 50.0, 51):
        assert residual_ratio(fir_impulses(p), w) == pytest.approx(abs(amplitude_response(c, w, p.spacing_s)),
                                                                   abs=1e-12)


def _base():
    return BangBangTrajectory(0.0, 0.78, 0.3)


@pytest.mark.parametrize("t", np.linspace(-0.1, 2.0, 43))
def test_fir_planner_is_the_generic_shaper(t):
    p = FirParams()
    base = _base()
    fir = FirPlanner(base, fir_coefficients(p), p.spacing_s, base.duration_s)
    gen = ImpulseShaper(base, fir_impulses(p), base.duration_s)
    assert fir(t) == gen(t)
    assert fir.end_s == gen.end_s == pytest.approx(1.6)


@pytest.mark.parametrize("name,impulses,end", [
    ("zvdd", zvdd_impulses(ZvddParams()), 0.6 + 3 * math.pi / 11.5),
    ("fir", fir_impulses(FirParams()), 1.6),
    ("bare", ((1.0, 0.0),), 0.6),
])
def test_every_shaper_is_rest_to_rest_and_lands_on_target(name, impulses, end):
    base = _base()
    sh = ImpulseShaper(base, impulses, base.duration_s)
    assert sh.end_s == pytest.approx(end)
    assert sh(0.0) == (0.0, 0.0, 0.0)
    pos, vel, acc = sh(end + 1e-9)
    assert pos == pytest.approx(0.78, abs=1e-12) and vel == pytest.approx(0.0, abs=1e-9) and acc == 0.0


def test_bare_shaper_is_the_base_trajectory():
    base = _base()
    sh = ImpulseShaper(base, ((1.0, 0.0),), base.duration_s)
    for t in np.linspace(0, 1, 11):
        assert sh(t) == base(t)


def test_shaper_rejects_bad_trains():
    with pytest.raises(ValueError, match="at least one"):
        ImpulseShaper(_base(), (), 0.6)
    with pytest.raises(ValueError, match=">= 0"):
        ImpulseShaper(_base(), ((1.0, -0.1),), 0.6)


def test_constant_reference():
    ref = ConstantReference(0.78)
    assert ref(0.0) == ref(10.0) == (0.78, 0.0, 0.0)
