"""The pinned trajectories (``pins.py``) come out bit for bit as recorded."""
import numpy as np
import pins
import pytest

PINNED = np.load(pins.PINS)


@pytest.fixture(scope='module')
def now():
    return pins.all_pins()


@pytest.mark.parametrize('name', PINNED.files)
def test_trajectory_is_bit_identical_to_the_pinned_one(now, name):
    assert now[name].shape == PINNED[name].shape
    assert np.array_equal(now[name], PINNED[name]), f'{name} differs from test/data/pins.npz'
