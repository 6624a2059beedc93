"""sim_lockstep: the same graph in simulated time, lock-step (/clock), as fast as the machine allows, bit-for-bit repeatable.

Generated from trms_bringup/data/graph.yaml by `python -m trms_bringup.graph --launch`; do not edit.
Start: ros2 launch trms_bringup sim_lockstep.launch.py (this install without ros2: trms launch sim_lockstep).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("trms_bringup"), "config", "params")
    return LaunchDescription([
        Node(package='trms_sim', executable='simulator', name='trms_simulator', output="screen",
             parameters=[os.path.join(config, 'simulator.yaml'), os.path.join(config, 'simulator_lockstep.yaml')]),
        Node(package='trms_control', executable='controller', name='trms_pitch_controller', output="screen",
             parameters=[os.path.join(config, 'pitch_controller.yaml'), os.path.join(config, 'controller_lockstep.yaml')]),
        Node(package='trms_control', executable='controller', name='trms_yaw_controller', output="screen",
             parameters=[os.path.join(config, 'yaw_controller.yaml'), os.path.join(config, 'controller_lockstep.yaml')]),
        Node(package='trms_control', executable='setpoint_generator', name='trms_setpoint_generator', output="screen",
             parameters=[os.path.join(config, 'setpoints.yaml')]),
    ])
