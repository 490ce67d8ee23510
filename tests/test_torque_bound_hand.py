"""``torque_bounds`` (eq. 4 of paper B) pinned on hand-computed cases.

A fake two-joint model and references known only on their time grid, so every maximum can be read
off a five-row table. All numbers are dyadic (sums, products and square roots of Pythagorean pairs
are exact in binary floating point), so the expected ``BoundTerms`` are compared exactly.

The fake model (:class:`FakeModel`)::

    ||M_1||_M = 2,  ||M_2||_M = 1        ||G_1||_M = 10,  ||G_2||_M = 3      f_v = (0.5, 0.25)
    ||C_1(v)||_M = |v_2|,  ||C_2(v)||_M = 0.5 |v_1|

so, with A = ||qd''(t)|| and S = ||qd'(t)||, the time-varying part of eq. 4 per joint is::

    J1(t) = 2 A + |v_2| S + 0.5 |v_1|        J2(t) = A + 0.5 |v_1| S + 0.25 |v_2|
"""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from canrig.firmware_py.laws.torque_bound import BoundTerms, torque_bounds


class FakeModel:
    fv = (0.5, 0.25)

    def max_mass_row_norm(self, i):
        return (2.0, 1.0)[i]

    def max_coriolis_row_norm(self, i, v):
        return abs(v[1]) if i == 0 else 0.5 * abs(v[0])

    def max_gravity(self, i):
        return (10.0, 3.0)[i]


class TableReference:
    """``t -> (qd, qd', qd'')`` defined only at the instants of *table* (``{t: (v, a)}``; any other
    t is a KeyError); records every instant it is asked for."""

    def __init__(self, table, horizon_s, transient_s=0.0, omega_rad_s=(2.0 * math.pi, 2.0 * math.pi)):
        self.table, self.horizon_s, self.transient_s = table, horizon_s, transient_s
        self.n = 2
        self.params = SimpleNamespace(omega_rad_s=omega_rad_s)
        self.calls = []

    def __call__(self, t):
        self.calls.append(t)
        v, a = self.table[t]
        return [0.0, 0.0], list(v), list(a)


GRID = [0.0, 0.25, 0.5, 0.75, 1.0]  # step 0.25 over a 1 s horizon: k = 0 .. steps = 4, both ends included
# (v, a) per instant, and the hand evaluation of A, S, J1, J2:
MAIN = {
    0.0: ((0, 0), (24, 32)),  # A = 40, S = 0:  J1 = 80 (inertia only),  J2 = 40
    0.25: ((3, 4), (0, 0)),  # A = 0, S = 5:    J1 = 4*5 + 0.5*3 = 21.5,  J2 = 0.5*3*5 + 0.25*4 = 8.5
    0.5: ((0, -2), (0, 1)),  # A = 1, S = 2:    J1 = 2 + 2*2 = 6,  J2 = 1 + 0.25*2 = 1.5
    0.75: ((-1, 0), (0, 0)),  # A = 0, S = 1:   J1 = 0.5,  J2 = 0.5
    1.0: ((8, 6), (0, 1)),  # A = 1, S = 10:    J1 = 2 + 6*10 + 0.5*8 = 66,  J2 = 1 + 0.5*8*10 + 0.25*6 = 42.5
}
FB = (1.5, 0.5)


def test_pointwise_hand_computed():
    """J1 peaks at t = 0 (the first grid point): 80 = inertia 80 + Coriolis 0 + friction 0.
    J2 peaks at t = 1 (the last grid point, k = steps): 42.5 = inertia 1*1 + Coriolis 4*10 + friction
    0.25*6. Then gravity and feedback are added: model 80 + 10 = 90 and 1 + 40 + 3 + 1.5 = 45.5,
    totals 91.5 and 46."""
    ref = TableReference(MAIN, horizon_s=1.0)
    b = torque_bounds(FakeModel(), ref, FB, "pointwise", step_s=0.25)
    assert b == (
        BoundTerms(1, "pointwise", 80.0, 0.0, 10.0, 0.0, 1.5, 0.0),
        BoundTerms(2, "pointwise", 1.0, 40.0, 3.0, 1.5, 0.5, 1.0),
    )
    assert [x.model_nm for x in b] == [90.0, 45.5]
    assert [x.total_nm for x in b] == [91.5, 46.0]
    assert ref.calls == GRID


def test_printed_hand_computed():
    """Each factor at its own maximum over the table: ||qd''||_M = 40 (t = 0), ||qd'||_M = 10 (t = 1),
    max |v| = (8, 6), ||C_1||_M = max |v_2| = 6, ||C_2||_M = max 0.5 |v_1| = 4. Joint 1: 2*40 = 80,
    6*10 = 60, 10, 0.5*8 = 4 (model 154, total 155.5); joint 2: 1*40 = 40, 4*10 = 40, 3,
    0.25*6 = 1.5 (model 84.5, total 85). No instant: at_s is None."""
    ref = TableReference(MAIN, horizon_s=1.0)
    b = torque_bounds(FakeModel(), ref, FB, "printed", step_s=0.25)
    assert b == (
        BoundTerms(1, "printed", 80.0, 60.0, 10.0, 4.0, 1.5, None),
        BoundTerms(2, "printed", 40.0, 40.0, 3.0, 1.5, 0.5, None),
    )
    assert [x.model_nm for x in b] == [154.0, 84.5]
    assert [x.total_nm for x in b] == [155.5, 85.0]
    assert ref.calls == GRID


# Joint maxima at different instants: max |a| = (3, 4) (t = 0, 0.25), max |v| = (6, 8) (t = 0.5, 0.75).
PER_JOINT = {
    0.0: ((0, 0), (3, 0)),
    0.25: ((0, 0), (0, 4)),
    0.5: ((6, 0), (0, 0)),
    0.75: ((0, 8), (0, 0)),
    1.0: ((0, 0), (0, 0)),
}


@pytest.mark.parametrize("mode", ["pointwise", "printed"])
def test_per_joint_fallback_hand_computed(mode):
    """No common period (horizon_s None): horizon = transient 0.5 + the longest joint period
    2 pi / (4 pi) = 0.5 (the other is 2 pi / (8 pi) = 0.25), i.e. 1.0, the same five instants. Then
    ||qd''||_M <= sqrt(3^2 + 4^2) = 5 (the largest norm at one instant is only 4), ||qd'||_M <=
    sqrt(6^2 + 8^2) = 10 (at one instant 8), ||C_i|| taken at v = (6, 8): |8| = 8 and 0.5*6 = 3.
    Joint 1: 2*5 = 10, 8*10 = 80, 10, 0.5*6 = 3 (model 103); joint 2: 1*5 = 5, 3*10 = 30, 3,
    0.25*8 = 2 (model 40). Either requested mode gives mode "per-joint", no instant."""
    ref = TableReference(PER_JOINT, horizon_s=None, transient_s=0.5, omega_rad_s=(4.0 * math.pi, 8.0 * math.pi))
    b = torque_bounds(FakeModel(), ref, FB, mode, step_s=0.25)
    assert b == (
        BoundTerms(1, "per-joint", 10.0, 80.0, 10.0, 3.0, 1.5, None),
        BoundTerms(2, "per-joint", 5.0, 30.0, 3.0, 2.0, 0.5, None),
    )
    assert [x.model_nm for x in b] == [103.0, 40.0]
    assert [x.total_nm for x in b] == [104.5, 40.5]
    assert ref.calls == GRID


# A slow reference: every factor and every J below 1, and the maximum reached twice (t = 0 and 0.75).
SLOW = {
    0.0: ((0, 0), (0.25, 0)),  # A = 0.25, S = 0:  J1 = 0.5, J2 = 0.25
    0.25: ((0, 0), (0, 0)),  # J1 = J2 = 0
    0.5: ((0.5, 0), (0, 0)),  # S = 0.5:  J1 = 0.5*0.5 = 0.25,  J2 = 0.5*0.5*0.5 = 0.125
    0.75: ((0, 0), (0.25, 0)),  # as t = 0
    1.0: ((0, 0), (0, 0)),
}


def test_slow_reference_pointwise_keeps_the_first_instant_of_a_tie():
    """J1 = 0.5 and J2 = 0.25, both inertia only, both reached at t = 0 and again at t = 0.75: the
    earliest instant is reported (maxima below 1 Nm are found too)."""
    b = torque_bounds(FakeModel(), TableReference(SLOW, horizon_s=1.0), FB, "pointwise", step_s=0.25)
    assert b == (
        BoundTerms(1, "pointwise", 0.5, 0.0, 10.0, 0.0, 1.5, 0.0),
        BoundTerms(2, "pointwise", 0.25, 0.0, 3.0, 0.0, 0.5, 0.0),
    )


def test_slow_reference_printed_and_per_joint():
    """||qd''||_M = 0.25, ||qd'||_M = 0.5, max |v| = (0.5, 0), max |a| = (0.25, 0), ||C_1||_M = 0,
    ||C_2||_M = 0.5*0.5 = 0.25. Joint 1: 2*0.25 = 0.5, 0*0.5 = 0, 10, 0.5*0.5 = 0.25; joint 2:
    1*0.25 = 0.25, 0.25*0.5 = 0.125, 3, 0.25*0 = 0. The per-joint combination is the same here:
    sqrt(0.25^2 + 0^2) = 0.25, sqrt(0.5^2 + 0^2) = 0.5, ||C_i|| at v = (0.5, 0) = 0 and 0.25."""
    printed = torque_bounds(FakeModel(), TableReference(SLOW, horizon_s=1.0), FB, "printed", step_s=0.25)
    assert printed == (
        BoundTerms(1, "printed", 0.5, 0.0, 10.0, 0.25, 1.5, None),
        BoundTerms(2, "printed", 0.25, 0.125, 3.0, 0.0, 0.5, None),
    )
    ref = TableReference(SLOW, horizon_s=None, transient_s=0.5, omega_rad_s=(4.0 * math.pi, 8.0 * math.pi))
    per_joint = torque_bounds(FakeModel(), ref, FB, "printed", step_s=0.25)
    assert per_joint == (
        BoundTerms(1, "per-joint", 0.5, 0.0, 10.0, 0.25, 1.5, None),
        BoundTerms(2, "per-joint", 0.25, 0.125, 3.0, 0.0, 0.5, None),
    )


@pytest.mark.parametrize("mode", ["pointwise", "printed"])
def test_linear_law_has_no_feedback_term_and_no_total(mode):
    """feedback_bound_nm None (linear law): feedback and total are None, the model part unchanged
    (90 / 45.5 pointwise, 154 / 84.5 printed, as above)."""
    b = torque_bounds(FakeModel(), TableReference(MAIN, horizon_s=1.0), None, mode, step_s=0.25)
    assert [(x.feedback_nm, x.total_nm) for x in b] == [(None, None), (None, None)]
    assert [x.model_nm for x in b] == {"pointwise": [90.0, 45.5], "printed": [154.0, 84.5]}[mode]


def test_grid_covers_a_horizon_that_is_not_a_multiple_of_the_step():
    """horizon 0.9, step 0.25: ceil(3.6) = 4 steps, so the last instant is 1.0 >= 0.9."""
    ref = TableReference(MAIN, horizon_s=0.9)
    torque_bounds(FakeModel(), ref, FB, "pointwise", step_s=0.25)
    assert ref.calls == GRID


@pytest.mark.parametrize("mode", ["bogus", "per-joint", "Pointwise"])
def test_unknown_mode_is_refused_before_the_reference_is_used(mode):
    ref = TableReference(MAIN, horizon_s=1.0)
    expected = f"unknown bound mode {mode!r} (valid: pointwise, printed)"
    with pytest.raises(ValueError, match=f"^{re.escape(expected)}$"):
        torque_bounds(FakeModel(), ref, FB, mode, step_s=0.25)
    assert ref.calls == []


def test_random_table_against_numpy_brute_force():
    """A seeded random 2-joint table (17 instants, step 1/16 over 1 s), eq. 4 evaluated with numpy on
    the whole table at once, independently of the loop in the code."""
    rng = np.random.default_rng(20090101)
    v, a = rng.uniform(-3.0, 3.0, (17, 2)), rng.uniform(-20.0, 20.0, (17, 2))
    table = {k / 16: (tuple(v[k]), tuple(a[k])) for k in range(17)}
    m, g, fv = np.array([2.0, 1.0]), np.array([10.0, 3.0]), np.array([0.5, 0.25])
    speed, accel = np.linalg.norm(v, axis=1), np.linalg.norm(a, axis=1)
    c = np.stack([np.abs(v[:, 1]), 0.5 * np.abs(v[:, 0])], axis=1)  # ||C_i(v(t))||, rows t
    j = m * accel[:, None] + c * speed[:, None] + fv * np.abs(v)  # J_i(t)
    k_best = j.argmax(axis=0)
    pointwise = torque_bounds(FakeModel(), TableReference(table, 1.0), FB, "pointwise", step_s=1 / 16)
    for i, b in enumerate(pointwise):
        k = k_best[i]
        assert b.at_s == k / 16
        expected = (m[i] * accel[k], c[k, i] * speed[k], fv[i] * abs(v[k, i]))
        assert (b.inertia_nm, b.coriolis_nm, b.friction_nm) == pytest.approx(expected, rel=1e-12)
        assert b.total_nm == pytest.approx(j[k, i] + g[i] + FB[i], rel=1e-12)
    printed = torque_bounds(FakeModel(), TableReference(table, 1.0), FB, "printed", step_s=1 / 16)
    for i, b in enumerate(printed):
        expected = (m[i] * accel.max(), c[:, i].max() * speed.max(), fv[i] * np.abs(v[:, i]).max())
        assert (b.inertia_nm, b.coriolis_nm, b.friction_nm) == pytest.approx(expected, rel=1e-12)
        assert pointwise[i].total_nm <= b.total_nm
