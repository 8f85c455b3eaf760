import math

import numpy as np
import pytest

from stickslip_ros.model.safety import ERROR, WARN, ActuatorGuard, LimitParams
from stickslip_ros.model.sensors import SensorParams, Sensors, quantise


def test_quantise_to_counts():
    assert quantise(12.4e-6, 5e-6) == pytest.approx(10e-6)
    assert quantise(12.6e-6, 5e-6) == pytest.approx(15e-6)


def test_speed_observer_tracks_a_ramp_far_better_than_a_finite_difference():
    """
    On a 2 mm/s ramp the observer's scatter is a fraction of a bare position difference's.

    The difference of two readings with 1 um noise on 5 um counts scatters by about
    sqrt(2 (sigma^2 + q^2/12)) / dt = 2.6 mm/s; the observer, which also has the accelerometer,
    must stay below a tenth of that (it gives 0.15 mm/s) and have no bias.
    """
    s = Sensors(SensorParams(position_noise=1e-6, acceleration_noise=0.01), 1e-3, seed=1)
    v = 2e-3
    readings = [s.read(v * k * 1e-3, 0.0, 0.0) for k in range(2000)]
    est = np.array([r[1] for r in readings[500:]])
    difference = np.diff([r[0] for r in readings[499:]]) / 1e-3
    assert abs(est.mean() - v) < 1e-5
    assert difference.std() > 2e-3                  # the noise the observer has to beat
    assert (est - v).std() < 0.1 * difference.std()


def test_guard_refuses_nonfinite_saturates_and_times_out():
    g = ActuatorGuard(LimitParams(max_effort=10.0), command_timeout=0.1)
    assert g.accept(float('nan'), 0.0) is False
    assert g.effort(0.0, 0.0) == 0.0 and g.conditions['nonfinite'][0] == ERROR
    g.accept(25.0, 0.01)
    assert g.effort(0.0, 0.02) == 10.0 and g.conditions['saturation'][0] == WARN
    assert g.effort(0.0, 0.2) == 0.0 and 'timeout' in g.conditions
    g.accept(5.0, 0.3)
    assert g.effort(0.25, 0.3) == 0.0 and 'travel' in g.conditions      # beyond position_max
    assert g.effort(0.25, 0.3) == 0.0
    g.emergency_stop()
    g.accept(-5.0, 0.31)
    assert g.effort(0.0, 0.31) == 0.0 and g.drive_velocity(0.01, 0.0) == 0.0
    g.reset()
    g.accept(-5.0, 0.32)
    assert g.effort(0.0, 0.32) == -5.0
    assert math.isfinite(g.drive_velocity(float('inf'), 0.0))
