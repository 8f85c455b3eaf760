"""
Record the package's topics.

``ros2 launch stickslip_ros record.launch.py [bag:=run1] [storage:=sqlite3]``.
"""

from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration


def generate_launch_description():
    arg = LaunchConfiguration
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'bag', default_value='', description='bag folder; empty: bag_<date>_<time>'
            ),
            DeclareLaunchArgument('storage', default_value='mcap', description='mcap or sqlite3'),
            DeclareLaunchArgument('namespace', default_value=''),
            Node(
                package='stickslip_ros',
                executable='bag_recorder',
                name='bag_recorder',
                namespace=arg('namespace'),
                parameters=[
                    {
                        'output': ParameterValue(arg('bag'), value_type=str),
                        'storage': arg('storage'),
                    }
                ],
                output='screen',
            ),
        ]
    )
