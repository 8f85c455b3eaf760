"""
Identification on the rig, recorded: ``ros2 launch stickslip_ros identify.launch.py``.

rig_node, identification_node (starts at once, writes ``output`` and exits)
and bag_recorder (``bag``: the bag folder, empty for a dated name; every topic of the
package). Arguments: ``rig`` (``carriage``: config/rig.yaml, an actuator on the carriage;
``belt``: config/rig_belt.yaml, the paper's rig, identified through the motor alone),
``rig_params`` (a parameter file in place of the one ``rig`` names), ``output``, ``bag``,
``namespace``.
"""

from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression


def generate_launch_description():
    arg = LaunchConfiguration
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'rig',
                default_value='carriage',
                choices=['carriage', 'belt'],
                description='carriage: config/rig.yaml; belt: config/rig_belt.yaml (motor only)',
            ),
            DeclareLaunchArgument(
                'rig_params',
                default_value=PathJoinSubstitution([
                    FindPackageShare('stickslip_ros'), 'config',
                    PythonExpression(["'rig_belt.yaml' if '", arg('rig'),
                                      "' == 'belt' else 'rig.yaml'"]),
                ]),
                description='rig_node parameter file (default: the one rig names)',
            ),
            DeclareLaunchArgument(
                'output', default_value='identified.yaml', description='parameter file written'
            ),
            DeclareLaunchArgument(
                'bag', default_value='', description='bag folder; empty: bag_<date>_<time>'
            ),
            DeclareLaunchArgument('namespace', default_value=''),
            Node(
                package='stickslip_ros',
                executable='rig_node',
                name='rig',
                namespace=arg('namespace'),
                parameters=[arg('rig_params')],
                output='screen',
            ),
            Node(
                package='stickslip_ros',
                executable='bag_recorder',
                name='bag_recorder',
                namespace=arg('namespace'),
                parameters=[{'output': ParameterValue(arg('bag'), value_type=str)}],
                output='screen',
            ),
            Node(
                package='stickslip_ros',
                executable='identification_node',
                name='identification',
                namespace=arg('namespace'),
                output='screen',
                parameters=[
                    {
                        'autostart': True,
                        'exit_when_done': True,
                        'output': ParameterValue(arg('output'), value_type=str),
                    }
                ],
            ),
        ]
    )
