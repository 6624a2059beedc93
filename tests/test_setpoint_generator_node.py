"""The set-point generator over DDS: open-loop voltages per sample, bad profiles refused with the field named."""

from __future__ import annotations

import pytest
import yaml

pytestmark = pytest.mark.ros


def test_open_loop_profiles_are_published_per_state_and_bad_ones_are_refused(ros, graph):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from trms_bringup.launch import NodeSpec
    from trms_bringup.scripting import set_parameters
    from trms_interfaces.msg import PlantState, RotorVoltage
    from trms_sim.nodes.runtime import stamp_from_seconds

    bad = yaml.safe_dump({"main": {"shape": "triangle"}})
    graph.start(NodeSpec("trms_control.nodes.setpoint_generator", "sp", {"mode": "open_loop", "profiles_yaml": bad}, "sp"))
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    cmds = []
    ros.node.create_subscription(RotorVoltage, "trms/rotor_voltage", cmds.append, qos)
    pub = ros.node.create_publisher(PlantState, "trms/state", qos)
    ros.spin_until(lambda: "profiles_yaml.main.shape: unknown shape 'triangle'" in graph.log_text("sp"), 20, "the error in the log")
    ros.spin_until(lambda: pub.get_subscription_count() > 0, 20, "the generator's subscription")

    good = yaml.safe_dump({"main": {"shape": "staircase", "levels": [-2.5, -2.0, -1.5], "dwell_s": 1.0, "up_down": True},
                           "tail": {"shape": "step", "initial": 0.0, "final": 0.5, "t0": 1.5}})
    (res,) = set_parameters(ros.node, "/sp", {"profiles_yaml": good}, executor=ros.executor)
    assert res.successful, res.reason
    (res,) = set_parameters(ros.node, "/sp", {"profiles_yaml": yaml.safe_dump({"main": {"shape": "staircase", "dwell_s": -1.0}})},
                            executor=ros.executor)
    assert not res.successful and "main.dwell_s: a duration or time must be >= 0" in res.reason

    got = []
    for t in (0.0, 1.0, 2.0, 3.0, 4.5):
        m = PlantState()
        m.header.stamp = stamp_from_seconds(t)
        n = len(cmds)
        pub.publish(m)
        ros.spin_until(lambda n=n: len(cmds) > n, 5, f"the command for t = {t} s")
        c = cmds[-1]
        assert c.channels == RotorVoltage.CHANNEL_BOTH and c.header.stamp == m.header.stamp
        got.append((c.u_main, c.u_tail))
    assert got == [(-2.5, 0.0), (-2.0, 0.0), (-1.5, 0.5), (-2.0, 0.5), (-2.5, 0.5)]
