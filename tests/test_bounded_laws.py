"""Paper B's laws (eqs. 2, 20-22 of Liu 2009) against hand-computed values, the exact pseudo-velocity
filter, and the a-priori bound of eq. 4 (never exceeded; refuses a gain set that violates it)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from canrig.firmware_py.apps.arm2 import Arm2App, Arm2Task
from canrig.firmware_py.errors import StartupRefused
from canrig.firmware_py.estimate import PseudoVelocityFilter, PseudoVelocityParams
from canrig.firmware_py.laws.bounded import AtanGains, BoundedTrackingLaw, LinearGains, TanhGains
from canrig.firmware_py.laws.registry import load_law
from canrig.firmware_py.laws.torque_bound import torque_bounds
from canrig.firmware_py.models.arm2 import Arm2Model
from canrig.firmware_py.plan.reference import ArmReference, ArmReferenceParams
from canrig.rig_sim.integrate import integrate
from canrig.runtime.configfile import ParamError

MODEL = Arm2Model(3.3, 0.12, 0.11, (48.02, 1.96), (2.5, 0.2))
REF = ArmReference(ArmReferenceParams())
GAINS = {"atan": AtanGains(), "tanh": TanhGains(), "linear": LinearGains()}
ARM2_LAWS = ("atan", "tanh", "linear")


def _tables(law: str) -> dict:
    """The default tables a run of *law* reads (the registry's law and paper B's reference)."""
    return {name: cls() for name, cls in Arm2App.tables_for(load_law(law), None, None).items()}


def _app(law: str, **gains) -> Arm2App:
    if not gains and law in _APPS:
        return _APPS[law]
    tables = _tables(law)
    if gains:
        tables[law] = type(tables[law])(**gains)
    return Arm2App(law, Arm2Task(), tables, 0.001)


_APPS: dict[str, Arm2App] = {}
_APPS.update({law: _app(law) for law in ARM2_LAWS})


# -- the filter (eq. 2) -----------------------------------------------------------------------
def test_filter_starts_from_r_zero():
    f = PseudoVelocityFilter(PseudoVelocityParams(), 2, 0.001)
    e0 = [math.radians(5), math.radians(10)]
    assert f.update(e0) == pytest.approx([500 * e0[0], 500 * e0[1]])


def test_filter_hand_computed_two_steps():
    # mu = 500, T = 1 ms: a = exp(-0.5) = 0.60653066
    f = PseudoVelocityFilter(PseudoVelocityParams(), 1, 0.001)
    a = math.exp(-0.5)
    assert f.update([0.01]) == pytest.approx([5.0])  # xi0 = 0 + 500 * 0.01
    assert f.r == pytest.approx([-(1 - a) * 5.0])  # r1 = -(1 - a) 500 e0 = -1.9673467
    assert f.update([0.02]) == pytest.approx([-1.9673467 + 10.0], abs=1e-7)
    assert f.r == pytest.approx([a * -1.9673467 - (1 - a) * 10.0], abs=1e-7)


def test_filter_is_the_exact_zoh_discretisation():
    """Against the continuous filter integrated finely (RK4) with e held over each period."""
    mu, period = 500.0, 0.001
    f = PseudoVelocityFilter(PseudoVelocityParams(mu=mu), 1, period)
    es = [0.01 * math.sin(3.0 * k * period) + 0.002 * k * period for k in range(50)]
    r = [0.0]
    for k, e in enumerate(es):
        xi = f.update([e])[0]
        assert xi == pytest.approx(r[0] + mu * e, abs=1e-9)
        r = integrate(lambda _t, x, u: [-mu * (x[0] + mu * u[0])], k * period, r, [e], period, 100)
        assert f.r[0] == pytest.approx(r[0], abs=1e-9)


def test_filter_on_a_ramp_hand_computed():
    """e = v t: with r_k = -mu e_k + c the recursion gives xi_k = c = v mu T / (1 - exp(-mu T)),
    1.2707 v for mu T = 0.5: sampled right after each step of the held error, xi reads 27 %
    above the error's velocity (its average over the period is exactly v)."""
    f = PseudoVelocityFilter(PseudoVelocityParams(), 1, 0.001)
    xi = [f.update([0.5 * k * 0.001])[0] for k in range(200)]
    assert xi[-1] == pytest.approx(0.5 * 1.2707470, rel=1e-6)


def test_filter_mu_validated():
    with pytest.raises(ParamError, match="mu"):
        PseudoVelocityParams(mu=0.0)


# -- the laws (eqs. 20-22) ---------------------------------------------------------------------
Q, QD, QD1, QD2, XI = (0.2, -0.4), (0.25, -0.3), (0.8, -1.2), (2.0, 3.0), (4.0, -0.05)


def _ff():
    # M(q) qd'' + C(q, qd') qd' + G(q) + Fv qd' by hand with q2 = -0.4: cos = 0.921061, sin = -0.389418
    c, s = math.cos(-0.4), math.sin(-0.4)
    m11, m12, m22 = 3.3 + 0.24 * c, 0.11 + 0.12 * c, 0.11
    v1, v2 = QD1
    a1, a2 = QD2
    g12 = 1.96 * math.sin(0.2 - 0.4)
    ff1 = m11 * a1 + m12 * a2 - 0.12 * s * v2 * v1 - 0.12 * s * (v1 + v2) * v2 + 48.02 * math.sin(0.2) + g12 + 2.5 * v1
    ff2 = m12 * a1 + m22 * a2 + 0.12 * s * v1 * v1 + g12 + 0.2 * v2
    return ff1, ff2


def test_feedforward_hand_computed():
    ff1, ff2 = _ff()
    assert MODEL.feedforward(Q, QD, QD1, QD2) == pytest.approx((ff1, ff2), abs=1e-12)
    # row 1: 7.042109 + 0.661582 - 0.044861 + 0.022430 + 9.540101 - 0.389392 + 2.0
    assert ff1 == pytest.approx(18.831970, abs=1e-6)
    # row 2: M21 a1 + M22 a2 + C21 v1 + G2 + f2 v2 = 0.441055 + 0.33 - 0.029907 - 0.389392 - 0.24
    assert ff2 == pytest.approx(0.111755, abs=1e-6)


@pytest.mark.parametrize(
    "kind,fb",
    [
        # e = (0.05, 0.1); xi = (4, -0.05)
        (
            "atan",
            (
                4.5 * math.atan(3 * 0.05) + 1.5 * math.atan(3 * 4.0),
                4.0 * math.atan(2 * 0.1) + 0.5 * math.atan(2 * -0.05),
            ),
        ),
        ("tanh", (4.5 * math.tanh(0.05) + 1.5 * math.tanh(4.0), 4.0 * math.tanh(0.1) + 0.5 * math.tanh(-0.05))),
        ("linear", (4.5 * 0.05 + 1.5 * 4.0, 4.0 * 0.1 + 0.5 * -0.05)),
    ],
)
def test_each_law_hand_computed(kind, fb):
    law = BoundedTrackingLaw(kind, GAINS[kind], MODEL)
    tau = law.update(Q, QD, QD1, QD2, XI)
    ff = _ff()
    assert tau == pytest.approx([ff[0] + fb[0], ff[1] + fb[1]], abs=1e-12)
    assert law.feedforward_nm == pytest.approx(list(ff))
    assert [p + d for p, d in zip(law.p_term_nm, law.d_term_nm)] == pytest.approx(list(fb))


def test_atan_numbers():
    # 4.5 atan(3 * 0.05) = 0.670005; 1.5 atan(3 * 4) = 2.231483, close to its ceiling 1.5 pi/2 = 2.356
    law = BoundedTrackingLaw("atan", AtanGains(), MODEL)
    law.update(Q, QD, QD1, QD2, XI)
    assert law.p_term_nm[0] == pytest.approx(0.670005, abs=1e-6)
    assert law.d_term_nm[0] == pytest.approx(2.231483, abs=1e-6)


@pytest.mark.parametrize(
    "cls,key,value,match",
    [
        (AtanGains, "ke", (0.5, 2.0), ">= 1"),
        (AtanGains, "kp", (4.5,), "one value per joint"),
        (TanhGains, "kd", (0.0, 1.0), "> 0"),
        (LinearGains, "kp", (-1.0, 1.0), "> 0"),
    ],
)
def test_gains_validated(cls, key, value, match):
    with pytest.raises(ParamError, match=match):
        cls(**{key: value})


# -- the bound (eq. 4) -------------------------------------------------------------------------
def _eq4_by_numpy() -> tuple[list[float], list[float]]:
    """Eq. 4 of Liu et al. 2009 evaluated independently of canrig's code: the reference of section 6
    sampled every 0.1 ms over [0, transient + common period] = [0, 6.59 s], its derivatives by
    numerical differentiation (np.gradient, not the code's closed forms), the maxima over q on
    grids (q2 every 0.018 deg for the rows of M and C, (q1, q2) every 0.5 deg for G) instead of the
    closed forms; p = pi/2 (atan), k_p + k_d = 6.0 and 4.5. Returns (pointwise, printed) per joint."""
    a, b, c, g1, g2 = 3.3, 0.12, 0.11, 48.02, 1.96
    fv = np.array([2.5, 0.2])
    fb = np.array([6.0, 4.5]) * np.pi / 2
    d = np.pi / 180
    amp_a, amp_b, w, rate, off = (
        np.array([60, 75]) * d,
        np.array([20, 105]) * d,
        np.array([6.0, 1.5]),
        np.array([3.0, 2.0]),
        np.array([5, 10]) * d,
    )
    h = 1e-4
    t = np.arange(0.0, (np.log(1e12) / rate).max() ** (1 / 3) + 2 * np.pi / 1.5 + h, h)
    env = 1 - np.exp(-rate[:, None] * t**3)
    qd = amp_a[:, None] * env + amp_b[:, None] * env * np.sin(w[:, None] * t) + off[:, None]
    v = np.gradient(qd, h, axis=1, edge_order=2)
    acc = np.gradient(v, h, axis=1, edge_order=2)
    speed, accel = np.linalg.norm(v, axis=0), np.linalg.norm(acc, axis=0)
    q2 = np.linspace(0, 2 * np.pi, 20001)
    m_row = [np.hypot(a + 2 * b * np.cos(q2), c + b * np.cos(q2)).max(), np.hypot(c + b * np.cos(q2), c).max()]
    sin_max = np.abs(np.sin(q2)).max()
    c_row = [b * sin_max * np.hypot(v[1], v[0] + v[1]), b * sin_max * np.abs(v[0])]
    q1g, q2g = np.meshgrid(np.linspace(0, 2 * np.pi, 721), np.linspace(0, 2 * np.pi, 721))
    g_max = [np.abs(g1 * np.sin(q1g) + g2 * np.sin(q1g + q2g)).max(), np.abs(g2 * np.sin(q1g + q2g)).max()]
    pointwise = [
        float((m_row[i] * accel + c_row[i] * speed + fv[i] * np.abs(v[i])).max() + g_max[i] + fb[i]) for i in range(2)
    ]
    printed = [
        float(m_row[i] * accel.max() + c_row[i].max() * speed.max() + g_max[i] + fv[i] * np.abs(v[i]).max() + fb[i])
        for i in range(2)
    ]
    return pointwise, printed


def test_paper_gains_pass_pointwise_but_not_as_printed():
    """The pinned bounds (atan, the paper's gains) are not the code's own output: an independent
    numpy evaluation of eq. 4 (:func:`_eq4_by_numpy`) gives 116.5916 / 14.2464 Nm pointwise and
    123.4793 / 15.3094 Nm as printed, i.e. 116.59 / 14.25 and 123.48 / 15.31 to 0.01 Nm; the code's
    closed forms on its 1 ms grid must agree with it to 0.01 Nm."""
    pw_np, pr_np = _eq4_by_numpy()
    assert [round(x, 2) for x in pw_np] == [116.59, 14.25]
    assert [round(x, 2) for x in pr_np] == [123.48, 15.31]
    fb = (6.0 * math.pi / 2, 4.5 * math.pi / 2)
    pw = torque_bounds(MODEL, REF, fb, "pointwise")
    pr = torque_bounds(MODEL, REF, fb, "printed")
    assert [b.total_nm for b in pw] == pytest.approx(pw_np, abs=0.01)
    assert [b.total_nm for b in pr] == pytest.approx(pr_np, abs=0.01)
    assert pw[0].total_nm < 120 < pr[0].total_nm
    for a, b in zip(pw, pr):
        assert a.total_nm <= b.total_nm
        assert a.gravity_nm == b.gravity_nm and a.feedback_nm == b.feedback_nm


def test_bound_grid_is_fine_enough():
    fb = (6.0 * math.pi / 2, 4.5 * math.pi / 2)
    coarse = torque_bounds(MODEL, REF, fb, "pointwise", step_s=1e-3)
    fine = torque_bounds(MODEL, REF, fb, "pointwise", step_s=1e-4)
    for a, b in zip(coarse, fine):
        assert a.total_nm == pytest.approx(b.total_nm, rel=1e-5)


def test_reference_is_periodic_after_its_transient():
    assert REF.common_period_s == pytest.approx(2 * math.pi / 1.5)
    t0 = REF.transient_s
    for dt in (0.0, 0.37, 1.9):
        a, b = REF(t0 + dt), REF(t0 + dt + REF.common_period_s)
        for x, y in zip(a, b):
            assert x == pytest.approx(y, abs=1e-9)


def test_incommensurate_frequencies_fall_back_to_per_joint_maxima():
    ref = ArmReference(ArmReferenceParams(omega_rad_s=(6.0, math.sqrt(2.0))))
    assert ref.horizon_s is None
    b = torque_bounds(MODEL, ref, (1.0, 1.0), "pointwise")
    assert b[0].mode == "per-joint" and b[0].total_nm > 0


@settings(max_examples=300, deadline=None)
@given(
    kind=st.sampled_from(["atan", "tanh"]),
    t=st.floats(0.0, 20.0),
    q1=st.floats(-10, 10),
    q2=st.floats(-10, 10),
    xi1=st.floats(-1e4, 1e4),
    xi2=st.floats(-1e4, 1e4),
)
def test_saturated_laws_never_exceed_their_bound(kind, t, q1, q2, xi1, xi2):
    """Whatever the arm does (any q, any pseudo-velocity), |tau_i| <= eq. 4's bound."""
    app = _app(kind)
    qd, v, a = REF(t)
    tau = app.law.law.law.update((q1, q2), qd, v, a, (xi1, xi2))  # guard -> paper B adapter -> eq. 3
    for b, x in zip(app.bounds, tau):
        assert abs(x) <= b.total_nm


def test_linear_law_has_no_bound_and_runs():
    app = _app("linear")
    assert [j.torque_bound_nm for j in app.joints] == [None, None]
    app.preflight()  # no refusal


@pytest.mark.parametrize("law", ["atan", "tanh"])
def test_paper_gains_are_accepted(law):
    app = _app(law)
    app.preflight()
    assert app.violations() == []
    assert all(j.torque_bound_nm < j.torque_limit_nm for j in app.joints)


@pytest.mark.parametrize(
    "law,gains,joints",
    [
        ("atan", {"kp": (20.0, 4.0)}, [1]),
        ("atan", {"kp": (4.5, 10.0)}, [2]),
        ("tanh", {"kp": (30.0, 20.0), "kd": (1.5, 0.5)}, [1, 2]),
    ],
)
def test_bound_check_refuses_a_violating_gain_set(law, gains, joints):
    app = _app(law, **gains)
    with pytest.raises(StartupRefused) as exc:
        app.preflight()
    msg = str(exc.value)
    for j in joints:
        b = app.bounds[j - 1]
        assert f"joint {j}" in msg and f"{b.total_nm:.2f} Nm" in msg
        assert f"limit {app.joints[j - 1].torque_limit_nm:g} Nm" in msg
    assert "--force" in msg
    app.forced = True
    app.preflight()  # forced: runs, and says so
    assert app.diagnostics()["torque_bound"]["forced"] is True


def test_printed_mode_refuses_the_papers_own_gains():
    """123.48 Nm: eq. 4 as printed, derived independently in :func:`_eq4_by_numpy`."""
    tables = _tables("atan")
    app = Arm2App("atan", Arm2Task(torque_bound="printed"), tables, 0.001)
    with pytest.raises(StartupRefused, match=r"joint 1 .*123\.48 Nm"):
        app.preflight()


def test_linear_start_up_spike_hand_computed():
    """Tick 0: q = 0, qd(0) = (5, 10) deg, qd'(0) = qd''(0) = 0, r(0) = 0 so xi = 500 e:
    tau = Kp e + Kd 500 e = (4.5 + 750) 5 deg and (4 + 250) 10 deg = 65.85 and 44.33 Nm."""
    tables = _tables("linear")
    app = Arm2App("linear", Arm2Task(), tables, 0.001)  # fresh: tick 0 needs r(0) = 0, whatever ran before
    counts = {1: (0, 1), 2: (0, 1)}
    cmd, row = app.tick(0, 0.0, counts)
    cols = dict(zip(app.columns, row))
    assert cols["tau1_demand_nm"] == pytest.approx(754.5 * math.radians(5), abs=1e-9)
    assert cols["tau2_demand_nm"] == pytest.approx(254.0 * math.radians(10), abs=1e-9)
    assert cols["tau1_demand_nm"] == pytest.approx(65.85, abs=0.01)
    assert cmd == pytest.approx([65.85, 20.0], abs=0.01)  # joint 2 clamped by the limiter
