"""config/rig.yaml is the default rig: it must say what the code's defaults are."""
import pathlib

import yaml

from stickslip_ros.core.params import iter_specs
from stickslip_ros.core.rig import RigConfig

ROOT = pathlib.Path(__file__).resolve().parents[1]


def flatten(d, prefix=''):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from flatten(v, prefix + k + '.')
        else:
            yield prefix + k, v


def test_rig_yaml_matches_defaults_and_validates():
    given = dict(flatten(yaml.safe_load((ROOT / 'config' / 'rig.yaml').read_text())['rig']['ros__parameters']))
    defaults = {name: value for name, value, _ in iter_specs(RigConfig())}
    assert given == defaults
    for name, value in given.items():   # ROS typing: a double is written as a float
        assert type(value) is type(defaults[name]), name
    RigConfig().with_changes(given)
