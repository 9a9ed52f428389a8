"""The demo as a ROS 2 launch file: platform_sim plays the manoeuvres scenario at 20x real time on
sim time and nav_correction_node corrects the INS from it, both with the installed parameter file
share/nav_correction/config/demo.yaml (the same run as config/launch/demo.yaml / scripts/demo.sh).

    ros2 launch nav_correction demo.launch.py [params:=FILE] [log_level:=debug] [discovery_range:=SUBNET]

Installed by scripts/install_ament.sh. When the simulator's scenario ends, the launch shuts down.
Network: both nodes get ROS_AUTOMATIC_DISCOVERY_RANGE from `discovery_range`, LOCALHOST by default,
so the demo stays on loopback whatever the shell says; SUBNET widens it (docs/ros.md, "Discovery and
the network").
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory('nav_correction'), 'config')
    params = LaunchConfiguration('params')
    log_level = LaunchConfiguration('log_level')
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': LaunchConfiguration('discovery_range')}
    return LaunchDescription([
        DeclareLaunchArgument('params', default_value=os.path.join(config, 'demo.yaml'),
                              description='parameter file of both nodes'),
        DeclareLaunchArgument('log_level', default_value='info'),
        DeclareLaunchArgument('discovery_range', default_value='LOCALHOST',
                              description='ROS_AUTOMATIC_DISCOVERY_RANGE of both nodes (LOCALHOST | SUBNET)'),
        Node(package='nav_correction', executable='nav_correction_node', name='nav_correction_node',
             parameters=[params], ros_arguments=['--log-level', log_level],
             additional_env=env, output='screen'),
        # required: the end of the scenario ends the launch (and so the node)
        Node(package='nav_correction', executable='platform_sim', name='platform_sim',
             parameters=[params], ros_arguments=['--log-level', log_level],
             additional_env=env, output='screen', on_exit=Shutdown()),
    ])
