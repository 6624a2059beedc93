"""Launch helpers: parameter files in the ROS 2 format, isolated environments."""

from __future__ import annotations

import yaml

from trms_bringup.launch import isolated_env, write_params_file


def test_params_file_is_in_the_ros2_format_for_any_node(tmp_path):
    path = write_params_file(tmp_path / "p.yaml", {"rate_hz": 100.0, "lockstep_channels": ["main"]})
    assert yaml.safe_load(path.read_text()) == {"/**": {"ros__parameters": {"rate_hz": 100.0, "lockstep_channels": ["main"]}}}


def test_isolated_env_keeps_discovery_on_localhost_in_a_domain_of_its_own():
    env = isolated_env(42, base={"PATH": "/bin"})
    assert env["ROS_DOMAIN_ID"] == "42" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 1 <= int(isolated_env(None, base={})["ROS_DOMAIN_ID"]) <= 101
