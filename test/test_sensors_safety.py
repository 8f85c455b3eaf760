import math

import numpy as np
import pytest

from stickslip_ros.model.safety import ERROR, WARN, ActuatorGuard, LimitParams
from stickslip_ros.model.sensors import SensorParams, Sensors, quantise


def test_quantise_to_counts():
    assert quantise(12.4e-6, 5e-6) == pytest.approx(10e-6)
    assert quantise(12.6e-6, 5e-6) == pytest.approx(15e-6)


def test_speed_observer_tracks_a_ramp_within_a_count_per_sample():
    s = Sensors(SensorParams(position_noise=1e-6, acceleration_noise=0.01), 1e-3, seed=1)
    v = 2e-3
    est = [s.read(v * k * 1e-3, 0.0, 0.0)[1] for k in range(2000)]
    err = np.array(est[500:]) - v
    assert abs(err.mean()) < 1e-5
    assert err.std() < 5e-6 / 1e-3     # far better than one count per sample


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
