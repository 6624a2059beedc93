"""A controller node over DDS: bad states are skipped and counted, a data gap gives 0 V, parameters are validated."""

from __future__ import annotations

import math

import pytest

pytestmark = pytest.mark.ros


def test_controller_node_skips_bad_states_times_out_to_zero_volts_and_validates_parameters(ros, graph):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from trms_bringup.launch import NodeSpec
    from trms_bringup.scripting import get_parameters, set_parameters
    from trms_interfaces.msg import AxisSetpoint, ControllerStatus, PlantState, RotorVoltage
    from trms_sim.nodes.runtime import stamp_from_seconds

    graph.start(NodeSpec("trms_control.nodes.controller", "ctl", {"axis": "pitch", "kp": 1.0, "data_timeout_s": 0.3}, "ctl"))
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    cmds, statuses = [], []
    ros.node.create_subscription(RotorVoltage, "trms/rotor_voltage", cmds.append, qos)
    ros.node.create_subscription(ControllerStatus, "trms/controller/pitch/status", statuses.append, qos)
    state_pub = ros.node.create_publisher(PlantState, "trms/state", qos)
    sp_pub = ros.node.create_publisher(AxisSetpoint, "trms/setpoint/pitch", qos)
    ros.spin_until(lambda: state_pub.get_subscription_count() > 0 and sp_pub.get_subscription_count() > 0, 20, "the controller")

    def state(t, pitch):
        m = PlantState(pitch=pitch)
        m.header.stamp = stamp_from_seconds(t)
        n = len(cmds)
        state_pub.publish(m)
        ros.spin_until(lambda: len(cmds) > n, 5, f"the answer to the state at {t} s")
        return cmds[-1]

    for _ in range(2):  # (a busy machine can take a while to deliver the first message of a new match)
        sp_pub.publish(AxisSetpoint(axis=AxisSetpoint.AXIS_PITCH, value=0.3))
        ros.spin_for(0.5)
    first = state(0.0, 0.1)
    assert first.channels == RotorVoltage.CHANNEL_MAIN and first.u_main == pytest.approx(0.2)  # kp * (0.3 - 0.1)
    assert state(0.01, math.nan).u_main == pytest.approx(0.2)  # NaN: skipped, last command held
    assert state(0.02, 0.2).u_main == pytest.approx(0.1)
    assert state(0.015, 0.0).u_main == pytest.approx(0.1)  # older than the last one used: skipped
    ros.spin_until(lambda: statuses and statuses[-1].skipped_samples == 2, 5, "the skip count in the status")

    ros.spin_until(lambda: not statuses[-1].active, 5, "the data timeout")  # no state for longer than 0.3 s
    assert "no plant state" in statuses[-1].reason and cmds[-1].u_main == 0.0
    assert state(0.03, 0.25).u_main == pytest.approx(0.05)  # recovers when data returns
    ros.spin_until(lambda: statuses[-1].active, 5, "the controller active again")

    (bad,) = set_parameters(ros.node, "/ctl", {"lambda": 3.0}, executor=ros.executor)
    assert not bad.successful and "lambda must lie in (0, 2]" in bad.reason
    (ok,) = set_parameters(ros.node, "/ctl", {"kp": 2.0}, executor=ros.executor)
    assert ok.successful
    assert get_parameters(ros.node, "/ctl", ["lambda", "kp"], executor=ros.executor) == {"lambda": 1.0, "kp": 2.0}
    assert graph.procs["ctl"].poll() is None
