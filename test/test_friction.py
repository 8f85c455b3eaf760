import numpy as np
import pytest

from stickslip_ros.model import friction as fr
from stickslip_ros.model.friction import FrictionParams


def test_stribeck_curve_limits_and_vectorised():
    p = FrictionParams(model='stribeck', viscous=0.0)
    v = np.array([-1.0, -1e-9, 1e-9, 1.0])
    f = fr.steady_state(p, v)
    assert f.shape == (4,)
    assert f[2] == pytest.approx(p.static) and f[3] == pytest.approx(p.coulomb)
    assert f[0] == -f[3] and f[1] == -f[2]       # odd in v


def test_coulomb_viscous_and_smooth_sign():
    p = FrictionParams(model='coulomb', viscous=10.0)
    assert fr.steady_state(p, 0.1) == pytest.approx(p.coulomb + 1.0)
    assert fr.steady_state(p, 0.0, smooth_velocity=1e-4) == 0.0
    assert fr.steady_state(p, 1e-3, smooth_velocity=1e-4) == pytest.approx(
        p.coulomb * np.tanh(10) + 1e-2
    )


def test_position_ripple_and_normal_load_scale_friction():
    p = FrictionParams(
        ripple_amplitude=0.2, ripple_period=0.01, normal_force=100.0, normal_force_nominal=50.0
    )
    assert fr.breakaway(p, 0.0025) == pytest.approx(2 * 1.2 * p.static)
    assert fr.breakaway(p, 0.0075) == pytest.approx(2 * 0.8 * p.static)


def test_lugre_steady_state_is_the_stribeck_curve():
    p = FrictionParams()
    v = 3e-4
    z = fr.level(p, v) / p.sigma0          # bristle deflection in steady sliding
    assert fr.lugre_rate(p, v, z) == pytest.approx(0.0, abs=1e-12)


def test_validation_names_the_parameter():
    with pytest.raises(ValueError, match='friction.coulomb'):
        FrictionParams(coulomb=-1.0).validate()
    with pytest.raises(ValueError, match='friction.static'):
        FrictionParams(coulomb=12.0).validate()
    with pytest.raises(ValueError, match='friction.model'):
        FrictionParams(model='dahl').validate()
    with pytest.raises(ValueError, match='finite'):
        FrictionParams(viscous=float('nan')).validate()
