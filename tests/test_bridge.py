"""The hardware bridge node against the emulated rig gateway over real UDP, with a controller in the loop."""

from __future__ import annotations

import re
import socket
import subprocess
import sys

import numpy as np
import pytest

from trms_bringup.closed_loop import CONTROLLER
from trms_bringup.launch import NodeSpec

pytestmark = pytest.mark.ros
BRIDGE = "trms_sim.nodes.bridge"
TUNED_PITCH = {"axis": "pitch", "mode": "fopid", "kp": 9.0, "ki": 2.3, "kd": 8.5, "lambda": 1.0, "mu": 1.2,
               "initial_setpoint": 0.2, "derivative_on_measurement": True}


@pytest.fixture
def emulator():
    """The rig's gateway (nominal model, yaw locked) whose rest voltage, 2.6 V, is not the bridge's 2.5 V."""
    proc = subprocess.Popen([sys.executable, "-m", "trms_sim.emulator", "--port", "0", "--lock-yaw", "--rest-voltage", "2.6"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    line = proc.stdout.readline()
    m = re.match(r"listening on ([\d.]+):(\d+)", line)
    assert m, line
    yield int(m.group(2))
    proc.terminate()
    proc.wait(timeout=10)


def test_a_controller_holds_the_emulated_rig_through_the_bridge(graph, ros, emulator):
    from trms_interfaces.msg import PlantState

    graph.start_composed("rig", [
        NodeSpec(BRIDGE, "bridge", {"rig_port": emulator}),  # local port: any free one, logged
        NodeSpec(CONTROLLER, "pitch", TUNED_PITCH, "trms_pitch_controller"),
    ])
    graph.wait_for_log("rig", "(local port ", 60)
    bridge_port = int(re.search(r"\(local port (\d+)\)", graph.log_text("rig")).group(1))
    states = []
    ros.node.create_subscription(PlantState, "trms/state", states.append, 1000)
    ros.spin_until(lambda: len(states) > 10, 60, "states from the bridge")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # garbage on the bridge's port: dropped, counted
        for _ in range(3):
            s.sendto(b"\x00" * 32, ("127.0.0.1", bridge_port))
    ros.spin_for(10.0)
    graph.stop()
    t = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in states])
    pitch = np.array([m.pitch for m in states])
    assert not any(m.has_rotor_states for m in states)
    assert np.median(np.diff(t)) == pytest.approx(0.01, abs=0.002)  # the gateway's 100 Hz
    last = pitch[t > t[-1] - 2.0]
    assert abs(last - 0.2).max() < 0.01  # held at the set-point despite the 0.1 V offset the integral found
    log = graph.log_text("rig")
    assert "dropped a datagram from the gateway: measurement: magic" in log
    stopped = re.search(r"bridge stopped: (\d+) measurements, (\d+) lost, (\d+) bad datagrams", log)
    assert stopped and int(stopped.group(3)) == 3 and int(stopped.group(1)) > 500


def test_without_commands_the_bridge_sends_rest_and_says_when_the_gateway_is_silent(graph):
    from trms_sim.rig_protocol import decode_command

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gateway:  # a gateway that never answers
        gateway.bind(("127.0.0.1", 0))
        gateway.settimeout(5.0)
        graph.start(NodeSpec(BRIDGE, "bridge", {"rig_port": gateway.getsockname()[1], "measurement_timeout_s": 0.2}))
        graph.wait_for_log("bridge", "no measurement from the gateway for 0.2 s", 60)
        assert graph.procs["bridge"].poll() is None  # and it keeps running
        first = decode_command(gateway.recv(64))  # what the bridge sent, queued in the socket
    assert first.seq == 1 and (first.v_main, first.v_tail) == (2.5, 2.5)  # 0 V in the model convention: rotors at rest


def test_with_a_key_the_bridge_and_gateway_talk_and_forged_measurements_are_dropped(graph, ros, tmp_path):
    """Both sides keyed: states flow; measurements forged without the key, replayed ones, are dropped and counted."""
    from trms_interfaces.msg import PlantState
    from trms_sim.link_auth import MEAS_LABEL, Signer, private_key_file
    from trms_sim.rig_protocol import Measurement, encode_measurement

    key = private_key_file(tmp_path / "rig.key")
    emu = subprocess.Popen([sys.executable, "-m", "trms_sim.emulator", "--port", "0", "--lock-yaw", "--key-file", str(key)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = emu.stdout.readline()
        m = re.match(r"listening on ([\d.]+):(\d+) \(authenticated with the key", line)
        assert m, line
        graph.start(NodeSpec(BRIDGE, "bridge", {"rig_port": int(m.group(2)), "key_file": str(key)}))
        graph.wait_for_log("bridge", "authenticated with the key in", 60)
        bridge_port = int(re.search(r"\(local port (\d+)\)", graph.log_text("bridge")).group(1))
        states = []
        ros.node.create_subscription(PlantState, "trms/state", states.append, 1000)
        ros.spin_until(lambda: len(states) > 20, 60, "authenticated states from the bridge")
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            forger = Signer(b"\x01" * 32, MEAS_LABEL)
            fake = forger.seal(encode_measurement(Measurement(10**6, 10**9, 2000, 0)))  # pitch ~ 3 rad: a lie
            for _ in range(5):
                s.sendto(fake, ("127.0.0.1", bridge_port))
        ros.spin_for(2.0)
        graph.stop()
    finally:
        emu.terminate()
        emu.wait(timeout=10)
    assert max(abs(st.pitch) for st in states) < 0.5  # no forged pitch was published
    stopped = re.search(r"bridge stopped: (\d+) measurements.*dropped \{'unauthenticated': (\d+), 'replayed': (\d+)",
                        graph.log_text("bridge"))
    assert stopped and int(stopped.group(1)) > 100 and int(stopped.group(2)) == 5


def test_a_key_file_others_can_read_stops_the_bridge_at_start_with_the_reason(graph, tmp_path):
    key = tmp_path / "open.key"
    key.write_text("ab" * 32)
    key.chmod(0o644)
    graph.start(NodeSpec(BRIDGE, "bridge", {"key_file": str(key)}))
    assert graph.wait("bridge", 60) == 1
    assert "readable by group or others (mode 0644); chmod 600" in graph.log_text("bridge")


def test_a_gateway_address_that_cannot_be_resolved_stops_the_bridge_at_start(graph):
    graph.start(NodeSpec(BRIDGE, "bridge", {"rig_host": "no-such-gateway.invalid"}))
    assert graph.wait("bridge", 60) == 1
    assert "parameter rig_host: 'no-such-gateway.invalid' cannot be resolved" in graph.log_text("bridge")
