"""
The launch files, read by ros2/launch itself where it is installed.

There is no launch wheel on PyPI: CI skips this; doc/usage.md (Launch files) says how they were
tried with colcon.
"""

import pathlib

import pytest

launch = pytest.importorskip(
    'launch', reason='ros2/launch is not installed (no PyPI wheel): launch files untested'
)
launch_ros = pytest.importorskip(
    'launch_ros', reason='ros2/launch_ros is not installed: launch files untested'
)
from launch.launch_description_sources import (  # noqa: E402
    get_launch_description_from_python_launch_file,
)

LAUNCH = pathlib.Path(__file__).resolve().parents[1] / 'launch'


@pytest.mark.parametrize('file, executables', [
    ('sim.launch.py', ['rig_node', 'controller_node']),
    ('identify.launch.py', ['rig_node', 'bag_recorder', 'identification_node']),
    ('record.launch.py', ['bag_recorder']),
])
def test_launch_file_starts_the_packages_executables(file, executables):
    description = get_launch_description_from_python_launch_file(str(LAUNCH / file))
    nodes = [e for e in description.entities if isinstance(e, launch_ros.actions.Node)]
    assert [n.node_executable for n in nodes] == executables
    assert all(n.node_package == 'stickslip_ros' for n in nodes)
    arguments = {
        e.name for e in description.entities if isinstance(e, launch.actions.DeclareLaunchArgument)
    }
    assert 'namespace' in arguments


def test_identify_launch_takes_the_belt_rig_as_an_argument():
    description = get_launch_description_from_python_launch_file(
        str(LAUNCH / 'identify.launch.py'))
    rig = next(e for e in description.entities
               if isinstance(e, launch.actions.DeclareLaunchArgument) and e.name == 'rig')
    assert rig.choices == ['carriage', 'belt'] and rig.default_value[0].text == 'carriage'
