"""``canrig identify``'s pure parts: discretisation, fit, intervals, window, tuning, excitation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from canrig.firmware_py.plan.excitation import MAX_STEP_RAD, ExcitationParams, ExcitationPlanner
from canrig.firmware_py.plan.fir import FirParams
from canrig.firmware_py.plan.zvdd import ZvddParams
from canrig.runtime.configfile import ParamError
from canrig.tools.identify.fit import FitError, _forced, fit_mode, log_decrement
from canrig.tools.identify.tuning import fir_for, retuned_doc, tune
from canrig.tools.identify.window import auto_window, select
from canrig.tools.run.config import resolve

T = 1e-3
LINK_COUNT = 2 * math.pi / 65536


@pytest.mark.parametrize(("omega", "zeta", "period"), [(11.5, 0.03, 1e-3), (300.0, 0.5, 1e-3), (2.0, 0.9, 4e-3)])
def test_forced_response_is_scipys_first_order_hold(omega, zeta, period):
    rng = np.random.default_rng(1)
    u = np.concatenate([[0.0], np.cumsum(rng.normal(size=1999)) * 1e-3])
    a = np.array([[0.0, 1.0], [-omega * omega, -2.0 * zeta * omega]])
    b = np.array([[0.0], [omega * omega]])
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, np.array([[1.0, 0.0]]), np.array([[0.0]])), period, method="foh")
    num, den = signal.ss2tf(ad, bd, cd, dd)
    ref = signal.lfilter(num[0], den, u)
    assert np.max(np.abs(_forced(u, omega, zeta, period) - ref)) < 1e-12 * max(1.0, np.max(np.abs(ref)))


def _smooth_step(t, t0, dur, height):
    x = np.clip((t - t0) / dur, 0.0, 1.0)
    return height * x * x * (3.0 - 2.0 * x)


def _link(omega, zeta, gain, n=3000, step_at=0.5, step=0.02, noise=0.0, rng=None, quantise=True):
    """The link equation driven by a smooth 40 ms motor step, integrated finely (independent of
    the fit's discretisation), sampled every T and quantised like the link encoder."""
    t = np.arange(n) * T
    theta = 0.78 + _smooth_step(t, step_at, 0.04, step)
    fine = np.arange(n * 10) * T / 10
    sys = signal.lti([gain * omega**2], [1.0, 2 * zeta * omega, omega**2])
    _, y, _ = signal.lsim(sys, _smooth_step(fine, step_at, 0.04, step), fine)
    wd = omega * math.sqrt(1.0 - zeta * zeta)
    q = 0.6 + 0.01 * np.exp(-zeta * omega * t) * np.cos(wd * t) + y[::10]
    if rng is not None and noise:
        q = q + rng.normal(scale=noise, size=n)
    if quantise:
        q = np.floor(q / LINK_COUNT) * LINK_COUNT
    return t, theta, q


def test_fit_recovers_a_simulated_link_to_a_fraction_of_a_percent():
    t, theta, q = _link(14.0, 0.04, 0.79)
    f = fit_mode(t, theta, q, T)
    assert f.omega_n.value == pytest.approx(14.0, rel=1e-3)
    assert f.zeta.value == pytest.approx(0.04, rel=0.02)
    assert f.gain is not None and f.gain.value == pytest.approx(0.79, rel=0.01)
    lo, hi = f.omega_n.ci95
    assert lo < f.omega_n.value < hi
    ld = log_decrement(f)
    assert ld is not None and ld.damping_ratio == pytest.approx(0.04, rel=0.1)


def test_motor_held_is_a_free_decay_without_gain():
    t = np.arange(3000) * T
    q = 0.6 + 0.01 * np.exp(-0.3 * t) * np.cos(10.0 * t)
    f = fit_mode(t, np.full_like(t, 0.78), np.floor(q / LINK_COUNT) * LINK_COUNT, T)
    assert f.gain is None
    wn = math.hypot(10.0, 0.3)
    assert f.omega_n.value == pytest.approx(wn, rel=1e-3)
    assert f.zeta.value == pytest.approx(0.3 / wn, rel=0.02)


def test_missing_samples_are_gaps_not_errors():
    t, theta, q = _link(12.0, 0.03, 0.79)
    keep = np.ones(t.size, dtype=bool)
    keep[[700, 701, 1500, 2222]] = False
    f = fit_mode(t[keep], theta[keep], q[keep], T)
    assert f.missing == 4 and f.samples == t.size - 4
    assert f.omega_n.value == pytest.approx(12.0, rel=1e-3)


def test_intervals_cover_the_truth_about_95_percent_with_correlated_noise():
    """The Newey-West intervals against white-noise-based ones: with AR(1) noise (rho 0.9) the
    plain Jacobian interval would cover far less often."""
    rng = np.random.default_rng(7)
    covered = 0
    trials = 60
    t, theta, q = _link(12.0, 0.03, 0.8, n=2000, quantise=False)  # the same truth for every trial
    for _ in range(trials):
        e = np.zeros(t.size)
        w = rng.normal(scale=2e-4, size=t.size)
        for k in range(1, t.size):
            e[k] = 0.9 * e[k - 1] + w[k]
        f = fit_mode(t, theta, q + e, T, omega_range=(5.0, 30.0))
        lo, hi = f.omega_n.ci95
        covered += lo <= 12.0 <= hi
    assert 0.85 * trials <= covered <= trials


def test_fit_refuses_what_cannot_identify_a_mode():
    t = np.arange(30) * T
    with pytest.raises(FitError, match="50 are needed"):
        fit_mode(t, np.zeros(30), np.zeros(30), T)
    t = np.arange(500) * T
    with pytest.raises(FitError, match="did not move"):
        fit_mode(t, np.zeros(500), np.full(500, 0.3), T)


def test_auto_window_starts_where_motor_and_link_settle():
    n = 1000
    theta = np.concatenate([np.linspace(0.0, 0.78, 400), np.full(600, 0.78)])
    q = theta * 0.77
    w = auto_window(theta, q)
    assert 300 < w.start <= 400 and w.stop == n
    assert select(np.arange(n) * T, 0.5, None).start == 500
    with pytest.raises(ValueError, match="no samples"):
        select(np.arange(n) * T, 5.0, 6.0)


def test_zvdd_is_retuned_to_the_identified_frequency_and_fir_keeps_its_duration():
    tu = tune(8.06, FirParams(), ZvddParams())
    assert tu.zvdd.omega_rad_s == pytest.approx(8.06)
    assert (tu.fir.n, tu.fir.tp_s, tu.fir.omega_b_rad_s) == (8, 1.0, 2.0)
    assert tu.fir.omega_c_rad_s < 8.5
    assert tu.fir_worst_after < tu.fir_worst_before and tu.zvdd_worst_after < tu.zvdd_worst_before
    # where the configured FIR-DF already has the mode in its stop band, it is kept
    for omega in (10.4, 11.52, 17.3):
        kept = tune(omega, FirParams(), ZvddParams())
        assert kept.fir_kept and kept.fir == FirParams()
    assert fir_for(11.52, FirParams()).omega_c_rad_s == pytest.approx(8.5, abs=1.0)


def test_retuned_configuration_runs_a_task_and_carries_both_planners():
    doc = resolve(None, {"law": "identify", "duration_s": 8.58}).doc
    tu = tune(14.0, FirParams(), ZvddParams())
    out = retuned_doc(doc, tu)
    assert out["run"]["law"] == "rise-fir" and "duration_s" not in out["run"]
    assert out["controller"]["zvdd"]["omega_rad_s"] == pytest.approx(14.0)
    assert out["controller"]["fir"]["omega_c_rad_s"] == tu.fir.omega_c_rad_s
    assert "excitation" not in out["controller"]
    assert doc["run"]["law"] == "identify"  # the input is not modified


def test_excitation_is_continuous_and_bounded():
    p = ExcitationParams()
    plan = ExcitationPlanner(0.0, 0.78, p)
    ts = np.arange(0.0, p.duration_s, 1e-4)
    pos = np.array([plan(t)[0] for t in ts])
    vel = np.array([plan(t)[1] for t in ts])
    assert np.max(np.abs(np.diff(pos))) < 1e-3  # no jumps
    assert plan(p.first_step_s - 1e-6)[0] == pytest.approx(0.78)
    assert plan(p.first_step_s + p.step_time_s + 0.1)[0] == pytest.approx(0.78 + p.step_rad)
    assert plan(p.duration_s)[0] == pytest.approx(0.78)
    assert np.max(np.abs(vel[ts > p.approach_s])) == pytest.approx(p.peak_speed_rad_s, rel=1e-3)
    assert p.duration_s == pytest.approx(8.58)


@pytest.mark.parametrize(
    ("key", "value"),
    [("step_rad", MAX_STEP_RAD * 1.01), ("step_rad", 0.0), ("step_time_s", 0.001), ("hold_s", 0.0), ("steps", 0)],
)
def test_excitation_refuses_an_unbounded_configuration(key, value):
    with pytest.raises(ParamError, match=key):
        ExcitationParams(**{key: value})
