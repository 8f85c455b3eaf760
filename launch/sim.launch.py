"""
The simulated rig and its controller: ``ros2 launch stickslip_ros sim.launch.py``.

Arguments: ``mode`` (the controller's law), ``lockstep`` (true: the rig is the
clock on /clock and the controller runs on sim time), ``rig_params`` and
``controller_params`` (parameter files; the shipped ones by default),
``namespace`` (both nodes under it; the shipped files apply in any namespace).
"""

from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution

CONFIG = PathJoinSubstitution([FindPackageShare('stickslip_ros'), 'config'])


def generate_launch_description():
    arg = LaunchConfiguration
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'mode',
                default_value='smc',
                description='control law: pid, pid_ff, adaptive_ff, smc, active_damping',
            ),
            DeclareLaunchArgument(
                'lockstep', default_value='false', description='true: sim time from the rig'
            ),
            DeclareLaunchArgument(
                'rig_params', default_value=PathJoinSubstitution([CONFIG, 'rig.yaml'])
            ),
            DeclareLaunchArgument(
                'controller_params',
                default_value=PathJoinSubstitution([CONFIG, 'controller.yaml']),
            ),
            DeclareLaunchArgument('namespace', default_value=''),
            Node(
                package='stickslip_ros',
                executable='rig_node',
                name='rig',
                namespace=arg('namespace'),
                parameters=[arg('rig_params'), {'lockstep': arg('lockstep')}],
                output='screen',
            ),
            Node(
                package='stickslip_ros',
                executable='controller_node',
                name='controller',
                namespace=arg('namespace'),
                parameters=[
                    arg('controller_params'),
                    {'mode': arg('mode'), 'use_sim_time': arg('lockstep')},
                ],
                output='screen',
            ),
        ]
    )
