"""config/*.yaml are the defaults: each file must say what the code's defaults are."""
import pathlib

import pytest
import yaml

from stickslip_ros.backends import backend_class
from stickslip_ros.control.controller import ControllerConfig
from stickslip_ros.params import iter_specs
from stickslip_ros.rig.config import RigConfig
from stickslip_ros.tools.control_study import RIGS, SETTINGS

ROOT = pathlib.Path(__file__).resolve().parents[1]


def flatten(d, prefix=''):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from flatten(v, prefix + k + '.')
        else:
            yield prefix + k, v


def backend_groups():
    """
    Return the built-in hardware backends' own parameter groups and their defaults.

    ``serial.*``, ``daq.*``.
    """
    out = {}
    for name in ('serial', 'nidaqmx'):
        cls = backend_class(name)
        out.update({n: v for n, v, _ in iter_specs(cls.PARAMS(), cls.PREFIX + '.')})
    return out


@pytest.mark.parametrize(
    'file, node, config, extra',
    [
        ('rig.yaml', 'rig', RigConfig, backend_groups),
        ('controller.yaml', 'controller', ControllerConfig, dict),
    ],
)
def test_yaml_matches_defaults_and_validates(file, node, config, extra):
    doc = yaml.safe_load((ROOT / 'config' / file).read_text())
    assert list(doc) == [f'/**/{node}']   # the node of that name in any namespace
    given = dict(flatten(doc[f'/**/{node}']['ros__parameters']))
    defaults = {name: value for name, value, _ in iter_specs(config())}
    defaults.update(extra())
    assert given == defaults
    for name, value in given.items():   # ROS typing: a double is written as a float
        assert type(value) is type(defaults[name]), name
    config().with_changes(
        {k: v for k, v in given.items() if k in {n for n, _, _ in iter_specs(config())}}
    )


@pytest.mark.parametrize(
    'file, base, node, changes',
    [
        ('rig_belt.yaml', 'rig.yaml', 'rig', RIGS['belt drive']),
        (
            'controller_belt.yaml',
            'controller.yaml',
            'controller',
            {'mode': 'two_mass', **SETTINGS['belt drive']},
        ),
    ],
)
def test_the_papers_rig_configs_are_the_defaults_with_the_belt_drive_study_settings(
    file, base, node, changes
):
    """
    config/*_belt.yaml hold the paper's rig as the closed-loop study runs it.

    The motor is the only actuator.
    """
    def values(name):
        return dict(
            flatten(
                yaml.safe_load((ROOT / 'config' / name).read_text())[f'/**/{node}'][
                    'ros__parameters'
                ]
            )
        )
    belt, default = values(file), values(base)
    assert set(belt) == set(default)
    assert {k: v for k, v in belt.items() if default[k] != v} == {
        k: v for k, v in changes.items() if default[k] != v
    }
    config = RigConfig if node == 'rig' else ControllerConfig
    config().with_changes(
        {k: v for k, v in belt.items() if k in {n for n, _, _ in iter_specs(config())}}
    )
