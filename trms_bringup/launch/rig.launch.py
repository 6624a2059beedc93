"""rig: the hardware bridge to the rig's gateway (set trms_bridge.rig_host and rig_port).

Generated from trms_bringup/data/graph.yaml by `python -m trms_bringup.graph --launch`; do not edit.
Start: ros2 launch trms_bringup rig.launch.py (this install without ros2: trms launch rig).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("trms_bringup"), "config", "params")
    return LaunchDescription([
        Node(package='trms_sim', executable='bridge', name='trms_bridge', output="screen",
             parameters=[os.path.join(config, 'bridge.yaml'), os.path.join(config, 'bridge_rig.yaml')]),
        Node(package='trms_control', executable='controller', name='trms_pitch_controller', output="screen",
             parameters=[os.path.join(config, 'pitch_controller.yaml')]),
        Node(package='trms_control', executable='controller', name='trms_yaw_controller', output="screen",
             parameters=[os.path.join(config, 'yaw_controller.yaml')]),
        Node(package='trms_control', executable='setpoint_generator', name='trms_setpoint_generator', output="screen",
             parameters=[os.path.join(config, 'setpoints.yaml'), os.path.join(config, 'setpoints_real_time.yaml')]),
    ])
