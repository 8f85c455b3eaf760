from dataclasses import replace

import numpy as np
import pytest

from stickslip_ros.model import friction as fr
from stickslip_ros.model.friction import FrictionParams
from stickslip_ros.model.plant import Plant
from stickslip_ros.rig.config import RigConfig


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


@pytest.mark.parametrize('v', [-3e-4, -1e-4, 1e-4, 3e-4, 1e-3])
def test_lugre_steady_state_is_the_stribeck_curve(v):
    """
    The plant's carriage, sliding at v on settled bristles and pushed by steady_state(v), stays.

    The compiled plant's own bristle rate (sigma0 |v| / g(v)) and force, on both branches of the
    curve: started at z = g(v) sign(v) / sigma0 with the drive (a velocity source) at v, so that
    the belt stays relaxed, the speed, the deflection and the friction hold for 0.2 s. With
    another bristle rate or level z would move off at once (about v per second).
    """
    p = FrictionParams()
    plant = Plant(replace(RigConfig().with_changes({'drive.mode': 'velocity'}).mechanics(),
                          friction=p))
    force = float(fr.steady_state(p, v))
    z = float(np.sign(v) * fr.level(p, v) / p.sigma0)
    plant.reset(0.0, 0.0, v, z)
    for _ in range(200):
        s = plant.step(force, v)
    assert s.v == pytest.approx(v, rel=1e-6)
    assert s.z == pytest.approx(z, rel=1e-6)
    assert s.friction == pytest.approx(force, rel=1e-6)


def test_validation_names_the_parameter():
    with pytest.raises(ValueError, match='friction.coulomb'):
        FrictionParams(coulomb=-1.0).validate()
    with pytest.raises(ValueError, match='friction.static'):
        FrictionParams(coulomb=12.0).validate()
    with pytest.raises(ValueError, match='friction.model'):
        FrictionParams(model='dahl').validate()
    with pytest.raises(ValueError, match='finite'):
        FrictionParams(viscous=float('nan')).validate()
    with pytest.raises(ValueError, match='stribeck_velocity = 1000 m/s is above its maximum'):
        FrictionParams(stribeck_velocity=1000).validate()
    # a batch of simulated machines, one per element: one bad machine refuses the batch
    with pytest.raises(ValueError, match=r'friction.coulomb = \[ 1. -1.\] N is below its minimum'):
        FrictionParams(coulomb=np.array([1.0, -1.0])).validate()
    with pytest.raises(ValueError, match='friction.viscous .* is not a finite number'):
        FrictionParams(viscous=np.array([0.1, np.nan])).validate()


def test_past_the_kinetic_speed_the_stribeck_curve_is_its_kinetic_level_bit_for_bit():
    # the plant takes s Fc there without the power and the exponential: it must be the same number
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(300):
        fc = 10 ** rng.uniform(-3, 3)
        fs = fc * (1 + 10 ** rng.uniform(-6, 1))
        vs, delta = 10 ** rng.uniform(-6, -1), rng.uniform(0.1, 10.0)
        s = rng.uniform(0.5, 1.5)
        v_kin = fr.kinetic_from(fc, fs, vs, delta)
        # a real bound, not an infinite one that skips nothing: at most 60^(1/delta) vs
        assert v_kin <= vs * 60 ** (1 / delta)
        beyond = np.concatenate([np.array([1e-12, 1e-9]), 10 ** rng.uniform(-6, 2, 20)])
        for v in v_kin * (1 + beyond):
            for sv in (v, -v):
                assert fr.stribeck_curve(sv, s, fc, fs, vs, delta, False) == s * fc
                checked += 1
        # and the term is not nothing well below it
        assert fr.stribeck_curve(0.5 * v_kin, s, fc, fs, vs, delta, False) > s * fc or v_kin == 0
    assert checked == 300 * 44
    assert fr.kinetic_from(0.0, 1.0, 1e-3, 2.0) == np.inf    # no level: always the curve
    assert fr.kinetic_from(1.0, 1.0, 1e-3, 2.0) == 0.0       # no stiction drop: always Fc
