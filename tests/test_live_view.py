"""The live view as Foxglove sees it: a WebSocket client speaking the Foxglove protocol to a running graph."""

from __future__ import annotations

import itertools
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from websockets.sync.client import connect

pytestmark = pytest.mark.ros
BIN = Path(sys.executable).parent
PROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def _env(domain_id: int) -> dict[str, str]:
    import os

    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")


def _advertised(ws, schemas: dict | None = None) -> dict[str, int]:
    chans: dict[str, int] = {}
    deadline = time.monotonic() + 10
    while len(chans) < 7 and time.monotonic() < deadline:
        m = ws.recv(timeout=10)
        if isinstance(m, str) and json.loads(m)["op"] == "advertise":
            for c in json.loads(m)["channels"]:
                chans[c["topic"]] = c["id"]
                if schemas is not None:
                    schemas[c["topic"]] = c.get("schemaName")
    return chans


def _replies(ws, ids: set[str], seconds: float = 15.0) -> list[dict]:
    out, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline and not ids <= {r.get("id") for r in out if r["op"] == "parameterValues"}:
        m = ws.recv(timeout=seconds)
        if isinstance(m, str):
            out.append(json.loads(m))
    return out


@pytest.fixture(scope="module")
def live_graph(tmp_path_factory):
    """The sim configuration with the live view, on a DDS domain of this module's: (url, environment, process, output)."""
    import random

    tmp_path = tmp_path_factory.mktemp("live")
    env = _env(random.SystemRandom().randint(102, 160))
    out = tmp_path / "bringup.out"
    proc = subprocess.Popen([str(BIN / "trms"), "launch", "sim", "--duration", "180", "--live-view", "0"], env=env, cwd=tmp_path,
                            stdout=out.open("w"), stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 90
        while not (m := re.search(r"live view on ws://127\.0\.0\.1:(\d+)", out.read_text(errors="replace"))) or \
                "[trms launch] up:" not in out.read_text(errors="replace"):
            assert proc.poll() is None and time.monotonic() < deadline, out.read_text(errors="replace")[-3000:]
            time.sleep(0.1)
        yield f"ws://127.0.0.1:{m.group(1)}", env, proc, out
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=30)
    assert proc.returncode == 0, out.read_text(errors="replace")[-3000:]


def test_foxglove_client_plots_live_states_and_changes_a_gain(live_graph):
    url, env, proc, _out = live_graph
    with connect(url, subprotocols=PROTOCOLS, open_timeout=10) as garbage:  # a client that sends nonsense is dropped
        garbage.send("{not json")
        garbage.send(b"\xff\x00\x01")
    with connect(url, subprotocols=PROTOCOLS, open_timeout=10) as ws:
        schemas: dict = {}
        chans = _advertised(ws, schemas)
        assert {"/trms/state", "/trms/rotor_voltage", "/trms/setpoint/pitch", "/trms/controller/pitch/status"} <= set(chans)
        assert schemas["/tf"] == "foxglove.FrameTransforms"  # the beam's joints for the 3D panel
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": chans["/trms/state"]},
                                                                 {"id": 8, "channelId": chans["/tf"]}]}))
        ws.send(json.dumps({"op": "fetchAsset", "uri": "package://trms_bringup/urdf/trms.urdf", "requestId": 5}))
        states, frames, asset, t0 = [], 0, None, time.monotonic()
        # at least 3 s and 250 states (a busy machine may start the plant late), at most 20 s
        while time.monotonic() - t0 < 20.0 and (time.monotonic() - t0 < 3.0 or len(states) < 250 or asset is None):
            msg = ws.recv(timeout=5)
            if isinstance(msg, bytes) and msg[0] == 1 and int.from_bytes(msg[1:5], "little") == 7:
                states.append(json.loads(msg[13:]))
            elif isinstance(msg, bytes) and msg[0] == 1 and int.from_bytes(msg[1:5], "little") == 8:
                frames += 1
            elif isinstance(msg, bytes) and msg[0] == 4:  # fetch-asset response: id, status, error length, error, data
                asset = msg
        assert frames >= 0.9 * len(states)
        assert asset is not None and int.from_bytes(asset[1:5], "little") == 5 and asset[5] == 0 and b"<robot" in asset
        stamps = [s["t"] for s in states]
        assert len(states) >= 250, f"{len(states)} states in {time.monotonic() - t0:.1f} s"
        rate_hz = (len(stamps) - 1) / (stamps[-1] - stamps[0])
        assert 60.0 < rate_hz < 130.0, rate_hz  # the plant's 100 Hz (no state lost, none repeated), decodable, in order
        assert all(b > a for a, b in itertools.pairwise(stamps)) and all(abs(s["pitch"]) < 1.0 for s in states)
        ws.send(json.dumps({"op": "setParameters", "id": "ok",
                            "parameters": [{"name": "/trms_pitch_controller.kp", "value": 2}]}))
        ws.send(json.dumps({"op": "setParameters", "id": "bad",
                            "parameters": [{"name": "/trms_pitch_controller.lambda", "value": 3.0}]}))
        ws.send(json.dumps({"op": "getParameters", "id": "get", "parameterNames": ["/trms_yaw_controller.kd"]}))
        replies = _replies(ws, {"ok", "bad", "get"})
    values = {r["id"]: {p["name"]: p["value"] for p in r["parameters"]} for r in replies if r["op"] == "parameterValues"}
    assert values["ok"]["/trms_pitch_controller.kp"] == 2.0
    assert values["bad"]["/trms_pitch_controller.lambda"] != 3.0  # unchanged
    assert any(r["op"] == "status" and r.get("id") == "bad" and "lambda must lie in (0, 2]" in r["message"] for r in replies)
    assert isinstance(values["get"]["/trms_yaw_controller.kd"], float)
    got = subprocess.run([str(BIN / "trms"), "param", "get", "/trms_pitch_controller", "kp"], env=env, capture_output=True, text=True,
                         timeout=60)
    assert "Double value is: 2.0" in got.stdout  # the gain reached the controller node
    assert proc.poll() is None  # the garbage client disturbed nothing


def test_a_client_offering_only_the_older_subprotocol_name_is_served(live_graph):
    """Clients written before foxglove-sdk offer only foxglove.websocket.v1 (the SDK's server alone answers them with
    HTTP 400): the live view's front serves them the same protocol under the name they asked for."""
    url, _, proc, _out = live_graph
    with connect(url, subprotocols=["foxglove.websocket.v1"], open_timeout=10) as ws:
        assert ws.subprotocol == "foxglove.websocket.v1"
        info = json.loads(ws.recv(timeout=10))
        assert info["op"] == "serverInfo" and "parameters" in info["capabilities"]
        assert {"/trms/state", "/tf"} <= set(_advertised(ws))
    with connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=10) as ws:  # the SDK's own name, as before
        assert ws.subprotocol == "foxglove.sdk.v1"
    assert proc.poll() is None


PUBLISH_WARNING = """
import time, rclpy
from trms_interfaces.msg import ControllerStatus
rclpy.init()
node = rclpy.create_node("trms_test_warning")
pub = node.create_publisher(ControllerStatus, "trms/controller/pitch/status", 10)
end = time.monotonic() + 6.0
while time.monotonic() < end:
    pub.publish(ControllerStatus(active=True, loop_delay_s=0.12, delay_margin_s=0.075,
                                 warning="the link's loop delay 120 ms is past this loop's delay margin 75 ms: the loop may oscillate"))
    time.sleep(0.05)
"""


def test_a_controller_s_link_warning_reaches_every_client_as_a_status(live_graph):
    """A pitch controller saying its link is too slow (here a stand-in publishing such statuses beside the real one):
    the live view shows it as the server's warning status, under one id, and takes it back when the warning clears."""
    url, env, proc, _out = live_graph
    with connect(url, subprotocols=["foxglove.websocket.v1"], open_timeout=10) as ws:
        _advertised(ws)
        pub = subprocess.Popen([sys.executable, "-c", PUBLISH_WARNING], env=env)
        try:
            seen, removed, deadline = [], False, time.monotonic() + 20
            while time.monotonic() < deadline and not (seen and removed):
                m = ws.recv(timeout=10)
                if isinstance(m, str):
                    r = json.loads(m)
                    if r["op"] == "status" and r.get("id") == "link-pitch":
                        seen.append(r)
                    elif r["op"] == "removeStatus" and "link-pitch" in r.get("statusIds", []):
                        removed = True
        finally:
            pub.wait(timeout=30)
    assert seen and seen[0]["level"] == 1 and "delay margin 75 ms" in seen[0]["message"], seen  # 1: warning
    assert removed  # the real controller's statuses carry no warning: cleared
    assert proc.poll() is None


CLIENT = Path(__file__).parent / "foxglove_client"


@pytest.mark.skipif(not (CLIENT / "node_modules" / "@foxglove" / "ws-protocol").is_dir(),
                    reason="Foxglove's client library is not installed (tools/setup.sh installs it where node and npm are)")
def test_foxglove_s_own_client_library_opens_the_live_view(live_graph):
    """@foxglove/ws-protocol 0.8 from the npm registry, run with node: its default subprotocol, the channels, the
    plant's states, a gain set and read back, a refused order with the node's reason."""
    url, env, proc, _out = live_graph
    done = subprocess.run(["node", str(CLIENT / "client.js"), url, "8"], capture_output=True, text=True, timeout=60, cwd=CLIENT)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["protocol"] == "foxglove.websocket.v1" and not report["errors"], report
    assert {"/trms/state", "/trms/rotor_voltage", "/trms/setpoint/pitch", "/trms/setpoint/yaw", "/trms/controller/pitch/status",
            "/trms/controller/yaw/status", "/tf"} <= set(report["channels"])
    assert report["states"] >= 200, report["states"]  # 100 Hz over several seconds
    assert report["parameters"]["ok"]["/trms_pitch_controller.kp"] == 2.5
    assert report["parameters"]["bad"]["/trms_pitch_controller.lambda"] != 3.0
    assert any(st["id"] == "bad" and "lambda must lie in (0, 2]" in st["message"] for st in report["statuses"])
    assert isinstance(report["parameters"]["get"]["/trms_yaw_controller.kd"], int | float)  # a JavaScript number
    got = subprocess.run([str(BIN / "trms"), "param", "get", "/trms_pitch_controller", "kp"], env=env, capture_output=True, text=True,
                         timeout=60)
    assert "Double value is: 2.5" in got.stdout
    assert proc.poll() is None


def test_a_live_view_port_in_use_stops_the_node_with_the_reason(graph):
    import socket

    from trms_bringup.launch import NodeSpec

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        graph.start(NodeSpec("trms_bringup.nodes.live_view", "live_view", {"port": port}))
        assert graph.wait("live_view", 60) == 1
    assert f"live view: cannot serve on 127.0.0.1:{port}" in graph.log_text("live_view")


def test_the_joints_lift_the_main_rotor_with_positive_pitch_and_turn_with_yaw():
    import math

    from trms_bringup.nodes.live_view import frame_transforms, joint_rotations

    (yx, yy, yz, yw), (x, y, z, w) = joint_rotations(0.2, 0.5)
    # the beam's +x end (the main rotor) rotated by the pitch joint: its height is sin(pitch)
    assert 2.0 * (x * z - w * y) == pytest.approx(math.sin(0.2))
    assert 2.0 * math.atan2(yz, yw) == pytest.approx(0.5) and yx == yy == 0.0
    assert frame_transforms(0.2, 0.5, 1, 0) is not None  # the SDK takes them


def test_the_shipped_layout_plots_topics_the_live_view_serves():
    from importlib import resources

    from trms_bringup.nodes.live_view import TOPICS

    layout = json.loads((resources.files("trms_bringup") / "data" / "foxglove_layout.json").read_text())
    paths = [p["value"] for c in layout["configById"].values() for p in c.get("paths", [])]
    assert paths and all(p.rsplit(".", 1)[0] in TOPICS for p in paths)
    for p in paths:
        topic, field = p.rsplit(".", 1)
        assert field in TOPICS[topic][1] or field == "value"
    assert any(k.startswith("Parameters!") for k in layout["configById"])
