"""config/*.yaml are the defaults: each file must say what the code's defaults are."""
import pathlib

import pytest
import yaml

from stickslip_ros.core.controller import ControllerConfig
from stickslip_ros.core.params import iter_specs
from stickslip_ros.core.rig import RigConfig

ROOT = pathlib.Path(__file__).resolve().parents[1]


def flatten(d, prefix=''):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from flatten(v, prefix + k + '.')
        else:
            yield prefix + k, v


@pytest.mark.parametrize('file, node, config', [('rig.yaml', 'rig', RigConfig),
                                                 ('controller.yaml', 'controller', ControllerConfig)])
def test_yaml_matches_defaults_and_validates(file, node, config):
    given = dict(flatten(yaml.safe_load((ROOT / 'config' / file).read_text())[node]['ros__parameters']))
    defaults = {name: value for name, value, _ in iter_specs(config())}
    assert given == defaults
    for name, value in given.items():   # ROS typing: a double is written as a float
        assert type(value) is type(defaults[name]), name
    config().with_changes(given)
