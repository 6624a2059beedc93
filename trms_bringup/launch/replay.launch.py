"""replay: the player feeds a bag's recorded states and set-points to the controllers (no plant).

Generated from trms_bringup/data/graph.yaml by `python -m trms_bringup.graph --launch`; do not edit.
Start: ros2 launch trms_bringup replay.launch.py (this install without ros2: trms launch replay).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("trms_bringup"), "config", "params")
    return LaunchDescription([
        Node(package='trms_identification', executable='player', name='trms_player', output="screen",
             parameters=[os.path.join(config, 'player.yaml')]),
        Node(package='trms_control', executable='controller', name='trms_pitch_controller', output="screen",
             parameters=[os.path.join(config, 'pitch_controller.yaml')]),
        Node(package='trms_control', executable='controller', name='trms_yaw_controller', output="screen",
             parameters=[os.path.join(config, 'yaw_controller.yaml')]),
    ])
