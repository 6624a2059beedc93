"""The simulator node as a separate process, exercised by a test client over real DDS."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.ros

SIM = "trms_sim.nodes.simulator"


def imports():
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from trms_interfaces.msg import PlantState, RotorVoltage
    from trms_interfaces.srv import ResetSim

    return QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE), Clock, PlantState, RotorVoltage, ResetSim


def command(RotorVoltage, u_main, u_tail, stamp=None, channels=3):
    msg = RotorVoltage(channels=channels, u_main=float(u_main), u_tail=float(u_tail))
    if stamp is not None:
        msg.header.stamp = stamp
    return msg


def test_real_time_mode_exchanges_states_and_commands_and_applies_the_safety_rules(ros, graph):
    qos, _, PlantState, RotorVoltage, _ = imports()
    graph.start(__import__("trms_bringup.launch", fromlist=["NodeSpec"]).NodeSpec(SIM, "simulator", {"command_timeout_s": 0.5}))
    states = []
    ros.node.create_subscription(PlantState, "trms/state", states.append, qos)
    pub = ros.node.create_publisher(RotorVoltage, "trms/rotor_voltage", qos)
    ros.spin_until(lambda: len(states) > 5, 20, "the first states")

    def send_for(seconds, u1, u2):
        n = int(seconds / 0.02)
        for _ in range(n):
            pub.publish(command(RotorVoltage, u1, u2))
            ros.spin_for(0.02)

    send_for(1.0, 1.0, 0.5)
    s = states[-1]
    assert (s.u_main, s.u_tail) == (1.0, 0.5) and s.pitch > 0.0 and s.has_rotor_states
    t = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in states[-20:]]
    assert 0.005 < (t[-1] - t[0]) / 19 < 0.02  # about 100 Hz

    pub.publish(command(RotorVoltage, math.nan, 0.5))
    pub.publish(command(RotorVoltage, math.inf, 0.5))
    send_for(0.2, 3.7, -0.5)
    s = states[-1]
    assert s.rejected_commands == 2 and s.clipped_commands >= 1
    assert (s.u_main, s.u_tail) == (2.5, -0.5)
    assert any(m.flags & PlantState.FLAG_REJECTED for m in states[-40:])
    assert any(m.flags & PlantState.FLAG_CLIPPED for m in states[-10:])

    n_before = len(states)
    ros.spin_for(1.0)  # no command for longer than the 0.5 s timeout
    late = states[n_before:]
    assert late[-1].u_main == 0.0 and late[-1].u_tail == 0.0
    assert any(m.flags & PlantState.FLAG_COMMAND_TIMEOUT for m in late)
    assert graph.procs["simulator"].poll() is None  # still running


def test_lock_step_waits_for_commands_publishes_clock_and_resets(ros, graph):
    qos, Clock, PlantState, RotorVoltage, ResetSim = imports()
    from trms_bringup.launch import NodeSpec
    from trms_bringup.scripting import call_service

    graph.start(NodeSpec(SIM, "simulator", {"clock_mode": "simulated", "lockstep_timeout_s": 30.0}))
    states, clocks = [], []
    ros.node.create_subscription(PlantState, "trms/state", states.append, qos)
    ros.node.create_subscription(Clock, "/clock", clocks.append, qos)
    pub = ros.node.create_publisher(RotorVoltage, "trms/rotor_voltage", qos)
    ros.spin_until(lambda: len(states) > 0, 20, "the initial state")
    ros.spin_for(0.5)
    assert all(m.header.stamp.sec == 0 and m.header.stamp.nanosec == 0 for m in states)  # waits at t = 0

    def answer(n, u1=1.0, u2=0.0, channels=(1, 2)):
        for _ in range(n):
            last = states[-1]
            count = len(states)
            for ch in channels:  # the two controllers answer separately
                pub.publish(command(RotorVoltage, u1, u2, last.header.stamp, channels=ch))
            ros.spin_until(lambda c=count, s=last.header.stamp: len(states) > c and states[-1].header.stamp != s, 10, "the next period")

    answer(100)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in states]
    assert stamps[-1] == 1_000_000_000  # exactly 100 periods of 10 ms
    ros.spin_until(lambda: clocks and clocks[-1].clock == states[-1].header.stamp, 5, "/clock at the last state's time")
    assert states[-1].pitch > 0.0 and states[-1].u_main == 1.0

    count = len(states)
    pub.publish(command(RotorVoltage, 1.0, 0.0, states[-1].header.stamp, channels=1))  # only main answers
    ros.spin_for(0.5)
    assert len(states) == count  # one channel missing: it does not advance

    req = ResetSim.Request(initial_state=[0.1, 0.0, 0.5, 0.0])
    res = call_service(ros.node, ResetSim, "/trms_simulator/reset", req, executor=ros.executor)
    assert res.success, res.message
    ros.spin_until(lambda: states[-1].header.stamp.sec == 0 and states[-1].header.stamp.nanosec == 0, 5, "the reset state")
    assert (states[-1].pitch, states[-1].yaw) == (0.1, 0.5)
    bad = call_service(ros.node, ResetSim, "/trms_simulator/reset", ResetSim.Request(initial_state=[1.0, 2.0]), executor=ros.executor)
    assert not bad.success and "x0" in bad.message


def test_a_bad_parameter_file_is_refused_naming_file_and_field_and_the_node_keeps_running(ros, graph, tmp_path: Path):
    qos, _, PlantState, _, _ = imports()
    from trms_bringup.launch import NodeSpec
    from trms_bringup.scripting import set_parameters

    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"base": "feedback_33_220", "parameters": {"I2": -0.02}}))
    misspelt = tmp_path / "misspelt.yaml"
    misspelt.write_text(yaml.safe_dump({"base": "feedback_33_220", "parameters": {"Tpp": 2.0}}))
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump({"base": "feedback_33_220", "parameters": {"I1": 0.07}}))

    graph.start(NodeSpec(SIM, "simulator", {"model_file": str(bad)}))
    states = []
    ros.node.create_subscription(PlantState, "trms/state", states.append, qos)
    ros.spin_until(lambda: "I2" in graph.log_text("simulator"), 20, "the error in the log")
    log = graph.log_text("simulator")
    assert str(bad) in log and "parameter 'I2': must be > 0" in log
    ros.spin_for(1.0)
    assert graph.procs["simulator"].poll() is None and not states  # running, publishing nothing

    (res,) = set_parameters(ros.node, "/trms_simulator", {"model_file": str(misspelt)}, executor=ros.executor)
    assert not res.successful and str(misspelt) in res.reason and "'Tpp'" in res.reason and "'Tp'" in res.reason
    (res,) = set_parameters(ros.node, "/trms_simulator", {"model_file": str(good)}, executor=ros.executor)
    assert res.successful, res.reason
    ros.spin_until(lambda: len(states) > 10, 10, "states from the good model")


def test_an_extended_parameter_file_from_a_diagnosis_runs_in_the_node(ros, graph, tmp_path):
    """diagnose, extend: the extended.yaml that trms diagnose writes is a model_file of the node."""
    from trms_bringup.launch import NodeSpec
    from trms_identification.diagnosis import Diagnosis
    from trms_identification.diagnosis.report import write_report
    from trms_sim.effects import SensorOffset, YawCable
    from trms_sim.params import load_config

    found = Diagnosis("explained", [], {}, {}, "windows", "split", effects=[SensorOffset("pitch", 0.1), YawCable(0.5, 0.3)])
    write_report(found, tmp_path / "diag", "test", load_config(None))
    qos, _, PlantState, _, _ = imports()
    graph.start(NodeSpec(SIM, "simulator", {"model_file": str(tmp_path / "diag" / "extended.yaml")}))
    states = []
    ros.node.create_subscription(PlantState, "trms/state", states.append, qos)
    ros.spin_until(lambda: len(states) > 150, 30, "1.5 s of states")
    s = states[-1]
    assert s.pitch == pytest.approx(0.1, abs=1e-3)  # at rest: the sensor's offset
    assert 0.2 < s.yaw < 0.4  # the cable pulls yaw from 0 to its rest angle of 0.3 rad (some overshoot)
