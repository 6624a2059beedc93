"""open_loop: the simulator in real time with rotor voltages from the set-point generator's open-loop profiles.

Generated from trms_bringup/data/graph.yaml by `python -m trms_bringup.graph --launch`; do not edit.
Start: ros2 launch trms_bringup open_loop.launch.py (this install without ros2: trms launch open_loop).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("trms_bringup"), "config", "params")
    return LaunchDescription([
        Node(package='trms_sim', executable='simulator', name='trms_simulator', output="screen",
             parameters=[os.path.join(config, 'simulator.yaml'), os.path.join(config, 'simulator_real_time.yaml')]),
        Node(package='trms_control', executable='setpoint_generator', name='trms_setpoint_generator', output="screen",
             parameters=[os.path.join(config, 'open_loop.yaml')]),
    ])
