"""Composition: several nodes in one container process keep their names, parameters and topics."""

from __future__ import annotations

import subprocess
import sys

import pytest

from trms_bringup.closed_loop import CONTROLLER, SIMULATOR
from trms_bringup.launch import NodeSpec
from trms_bringup.scripting import get_parameters, set_parameters

pytestmark = pytest.mark.ros


def test_composed_nodes_answer_as_separate_nodes(graph, ros):
    from trms_interfaces.msg import ControllerStatus

    graph.start_composed("loop", [
        NodeSpec(SIMULATOR, "simulator", {"clock_mode": "simulated", "lockstep_channels": ["main", "tail"]}),
        NodeSpec(CONTROLLER, "pitch", {"axis": "pitch", "kp": 3.0, "initial_setpoint": 0.1}, "trms_pitch_controller"),
        NodeSpec(CONTROLLER, "yaw", {"axis": "yaw", "kp": 1.5}, "trms_yaw_controller"),
    ])
    status = []
    ros.node.create_subscription(ControllerStatus, "trms/controller/pitch/status", status.append, 100)
    ros.spin_until(lambda: len(status) > 50, 60, "the composed loop running")
    names = {"trms_simulator", "trms_pitch_controller", "trms_yaw_controller"}
    # (the graph's node names travel on their own discovery topic and may come after the first data on a busy machine)
    ros.spin_until(lambda: names <= set(ros.node.get_node_names()), 30, f"{sorted(names)} in the ROS graph")
    assert get_parameters(ros.node, "/trms_pitch_controller", ["kp", "axis"], executor=ros.executor) == {"kp": 3.0, "axis": "pitch"}
    assert get_parameters(ros.node, "/trms_yaw_controller", ["kp", "axis"], executor=ros.executor) == {"kp": 1.5, "axis": "yaw"}
    [bad] = set_parameters(ros.node, "/trms_yaw_controller", {"mu": -1.0}, executor=ros.executor)
    assert not bad.successful and "mu" in bad.reason
    assert max(s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in status) > 0.4  # plant time advanced
    assert all(abs(s.setpoint - 0.1) < 1e-12 for s in status)


def test_a_node_that_cannot_start_stops_the_container_naming_it(graph):
    graph.start_composed("loop", [
        NodeSpec(SIMULATOR, "simulator", {"clock_mode": "simulated"}),
        NodeSpec(CONTROLLER, "roll", {"axis": "roll"}, "trms_roll_controller"),
    ])
    assert graph.wait("loop", 60) == 1
    log = graph.log_text("loop")
    assert "trms_control.nodes.controller (trms_roll_controller) did not start" in log and "'roll'" in log


def test_a_bad_composition_file_is_named(tmp_path):
    bad = tmp_path / "c.yaml"
    bad.write_text("nodes:\n  - params_file: x.yaml\n")
    result = subprocess.run([sys.executable, "-m", "trms_bringup.container", str(bad)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and f"{bad}: nodes[0] needs a 'module'" in result.stderr


def test_the_simulator_times_a_real_time_loop_and_reports_it_at_the_end(graph):
    import re
    import time

    graph.start_composed("loop", [
        NodeSpec(CONTROLLER, "pitch", {"axis": "pitch", "kp": 3.0}, "trms_pitch_controller"),
        NodeSpec(CONTROLLER, "yaw", {"axis": "yaw", "kp": 1.5}, "trms_yaw_controller"),
        NodeSpec(SIMULATOR, "simulator", {"clock_mode": "real_time", "rate_hz": 100.0, "timing_report_s": 1.0}),
    ])
    graph.wait_for_log("loop", "real time: ", 60)  # the periodic report
    time.sleep(1.0)
    graph.stop()
    m = re.search(r"real time over the run: (\d+) periods, state->command latency p50 (\S+) ms, .*\((\d+) answered",
                  graph.log_text("loop"))
    assert m is not None, graph.log_text("loop")[-2000:]
    periods, p50, answered = int(m.group(1)), float(m.group(2)), int(m.group(3))
    assert periods >= 100 and answered >= 0.9 * periods  # both controllers answered (nearly) every state
    assert 0.0 < p50 < 10.0  # ms: a pairing of the wrong stamps would give 10 ms or more
