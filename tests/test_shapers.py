"""Impulse shapers (docs/design.md, 'ZVDD input shaper' and 'Where the papers are misprinted'): ZVDD
amplitudes and times, the Table 1 misprint, and FIR-DF, ZVDD and the bare trajectory sharing one
implementation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from canrig.firmware_py.plan.fir import FirParams, FirPlanner, amplitude_response, fir_coefficients, fir_impulses
from canrig.firmware_py.plan.shaper import ConstantReference, ImpulseShaper, residual_ratio
from canrig.firmware_py.plan.trajectory import BangBangTrajectory
from canrig.firmware_py.plan.zvdd import TABLE1_AS_PRINTED, ZvddParams, zvdd_impulses
from canrig.runtime.configfile import ParamError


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
        assert residual_ratio(fir_impulses(p), w) == pytest.approx(
            abs(amplitude_response(c, w, p.spacing_s)), abs=1e-12
        )


def _base():
    return BangBangTrajectory(0.0, 0.78, 0.3)


def _fir_by_numpy(t: np.ndarray, target: float = 0.78, t1: float = 0.3) -> tuple[np.ndarray, ...]:
    """Eqs. 6, 16, 18 and 37 of Yin et al. 2018 evaluated independently of canrig's planner: the
    coefficients by numpy from eq. 18 (N = 8, Tp = 1 s, omega_B = 2, omega_C = 8.5 rad/s),
    normalised to sum 1 (eq. 9), and the bang-bang base g(t) of eq. 37 as numpy piecewise
    polynomials; theta_d(t) = sum_n c_n g(t - n T) with T = 1/8 s, and its exact derivatives."""
    n, tp = 8, 1.0
    spacing = tp / n
    pb, pc = 2.0 * spacing, 8.5 * spacing
    k = np.arange(1, n // 2 + 1)
    a = np.concatenate([[(pb + pc) / np.pi], 2 * (np.cos(k * pb) - np.cos(k * pc)) / (np.pi * k**2 * (pc - pb))])
    c = a[np.abs(np.arange(n + 1) - n // 2)] / 2
    c = c / c.sum()
    acc0 = target / t1**2
    pos, vel, acc = (np.zeros_like(t) for _ in range(3))
    for cn, delay in zip(c, np.arange(n + 1) * spacing):
        u = t - delay
        rise, fall, done = (u > 0) & (u <= t1), (u > t1) & (u < 2 * t1), u >= 2 * t1
        r = 2 * t1 - u
        pos += cn * np.select([rise, fall, done], [0.5 * acc0 * u**2, target - 0.5 * acc0 * r**2, target])
        vel += cn * np.select([rise, fall], [acc0 * u, acc0 * r])
        acc += cn * np.select([rise, fall], [acc0, -acc0])
    return pos, vel, acc


def test_fir_planner_against_an_independent_evaluation():
    """The FIR-DF planner on a 1 ms grid over [-0.1, 2] s against :func:`_fir_by_numpy`, to 1e-12;
    and what the paper says it must do: start at rest, land on the 0.78 rad target at 1.6 s."""
    p = FirParams()
    base = _base()
    fir = FirPlanner(base, fir_coefficients(p), p.spacing_s, base.duration_s)
    t = np.round(np.arange(-0.1, 2.0, 1e-3), 6)
    want = _fir_by_numpy(t)
    got = np.array([fir(float(x)) for x in t]).T
    for i, what in enumerate(("position", "velocity", "acceleration")):
        assert np.max(np.abs(got[i] - want[i])) < 1e-12, what
    assert fir.end_s == pytest.approx(1.6)
    assert fir(0.0) == (0.0, 0.0, 0.0) and fir(1.6 + 1e-6) == pytest.approx((0.78, 0.0, 0.0), abs=1e-12)
    assert want[0][t >= 1.6] == pytest.approx(0.78, abs=1e-12)


@pytest.mark.parametrize("t", np.linspace(-0.1, 2.0, 43))
def test_fir_planner_is_the_generic_shaper(t):
    """One implementation for both shapers: FirPlanner is an ImpulseShaper on the FIR train."""
    p = FirParams()
    base = _base()
    fir = FirPlanner(base, fir_coefficients(p), p.spacing_s, base.duration_s)
    gen = ImpulseShaper(base, fir_impulses(p), base.duration_s)
    assert isinstance(fir, ImpulseShaper) and fir(t) == gen(t)


@pytest.mark.parametrize(
    "name,impulses,end",
    [
        ("zvdd", zvdd_impulses(ZvddParams()), 0.6 + 3 * math.pi / 11.5),
        ("fir", fir_impulses(FirParams()), 1.6),
        ("bare", ((1.0, 0.0),), 0.6),
    ],
)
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
