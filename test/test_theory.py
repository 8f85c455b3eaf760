"""The paper's theory (eqs. 2-8) against the event-driven simulation of eq. (1)."""
import math

import pytest

from stickslip_ros.theory import equations as theory
from stickslip_ros.theory import monitor
from stickslip_ros.theory import reference

M, K, DF = 5.0, 2.0e4, 2.0


def eq1(alpha_, c2=0.0):
    c1 = alpha_ * 2 * math.sqrt(K * M) + c2
    return reference.Eq1(M, K, c1, 10.0, 10.0 - DF, c2)


def test_critical_a_published_value():
    assert 1.46 < theory.critical_a(0.1) < 1.47


@pytest.mark.parametrize('alpha_', [0.02, 0.05, 0.1, 0.2, 0.3])
def test_onset_speed_from_simulation_matches_exact_critical_speed(alpha_):
    simulated = reference.onset_velocity(eq1(alpha_))
    exact = theory.critical_velocity(DF, alpha_, K, M, exact=True)
    assert simulated == pytest.approx(exact, rel=0.02)
    # and the same with a falling friction curve (c2 > 0), alpha fixed
    assert reference.onset_velocity(eq1(alpha_, c2=20.0)) == pytest.approx(exact, rel=0.02)


def test_published_eq4_approaches_exact_at_small_damping_and_departs_above():
    err = {a: theory.critical_a(a) / theory.critical_a(a, exact=True) - 1 for a in (0.02, 0.3)}
    assert abs(err[0.02]) < 1e-3          # small-damping form is right where it is meant to be
    assert err[0.3] < -0.03               # and underestimates A_c by >3 % at alpha = 0.3


def test_exact_jump_and_period_match_simulation():
    from stickslip_ros.theory import metrics
    al, v = 0.1, 0.002
    p = eq1(al)
    tr = reference.simulate(p, v, 2.0)
    st = metrics.stick_slip_stats(tr.t, tr.x, tr.w, v)
    assert st.cycles >= 10
    assert st.jump == pytest.approx(theory.jump(DF, K, M, al, v), rel=1e-4)
    assert st.period == pytest.approx(theory.stick_slip_period(DF, K, M, al, v), rel=1e-3)


def test_jump_tends_to_eq7_limit_at_low_speed():
    al = 0.05
    slow = theory.jump(DF, K, M, al, 1e-7)
    limit = DF / K * (1 + math.exp(-math.pi * al / math.sqrt(1 - al * al)))
    assert slow == pytest.approx(limit, rel=1e-4)
    # eq. (7) linearises it
    assert theory.jump_published(DF, K, al) == pytest.approx(limit, rel=0.01)
    assert theory.worst_position_error(DF, K) == pytest.approx(2 * DF / K)


def test_slip_displacement_is_integral_of_velocity():
    import numpy as np
    al, a, om, v = 0.1, 3.0, theory.omega0(K, M), 1e-3
    t = np.linspace(0, 0.1, 20001)
    w = theory.slip_velocity(t, v, al, a, om)
    x = theory.slip_displacement(t, v, al, a, om)
    assert x[-1] == pytest.approx(np.trapezoid(w, t), rel=1e-6)


def test_least_added_damping_is_the_threshold_in_simulation():
    al, v = 0.1, 0.5 * theory.critical_velocity(DF, 0.1, K, M, exact=True)
    c1 = al * 2 * math.sqrt(K * M)
    dc = theory.least_added_damping(DF, v, K, M, c1)
    assert dc > 0
    slides = reference.first_minimum_speed(reference.Eq1(M, K, c1 + 1.02 * dc, 10.0, 8.0), v)
    sticks = reference.first_minimum_speed(reference.Eq1(M, K, c1 + 0.98 * dc, 10.0, 8.0), v)
    assert slides > 0 > sticks
    # above v_c: nothing needed
    assert theory.least_added_damping(DF, 2 * v / 0.5, K, M, c1) == 0.0
    # A beyond A_c(0.95) (10^5 times the drop): damping to critical; a drop too small for the
    # search: none. Both had raised, ending controller_node in active_damping mode
    assert theory.least_added_damping(1e5 * DF, v, K, M, c1) == pytest.approx(
        2 * math.sqrt(K * M) - c1)
    assert theory.least_added_damping(1e-5 * DF, v, K, M, c1) == 0.0


def test_the_threshold_beyond_light_damping_is_every_speed_or_none():
    # no net damping: the sliding oscillation never decays, stick-slip at every speed
    for al in (-0.1, 0.0):
        assert theory.critical_a(al, True) == theory.critical_a_published(al) == 0.0
        assert theory.critical_velocity(DF, al, K, M, exact=True) == math.inf
    # overdamped, or A_c past 10^6 (alpha 0.98; it had raised from brentq): sliding at every speed
    for al in (0.98, 1.0, 7.0):
        assert theory.critical_a(al, True) == math.inf
        assert theory.critical_velocity(DF, al, K, M, exact=True) == 0.0
    assert theory.critical_a_published(1.0) == math.inf
    # the live monitor's margin v / v_c: infinite with nothing to stick-slip with (no stiction
    # drop; a controller's model with its normal force at 0 had raised ZeroDivisionError), or
    # overdamped even at rest
    assert monitor.prediction(0.0, K, M, 0.1, 2e-3).margin == math.inf
    assert monitor.prediction(DF, K, M, 7.0, 0.0).margin == math.inf
    # a slip, which needs an oscillating sliding motion, is refused with the reason
    with pytest.raises(ValueError, match='alpha must lie in'):
        theory.jump(DF, K, M, 1.2, 1e-3)
