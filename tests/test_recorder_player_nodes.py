"""The recorder and player nodes over real DDS: services, a real SIGKILL, replay of a bag."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from trms_bringup.launch import NodeSpec
from trms_identification.bag import BagRecorder, experiment_metadata, read_topics, recover, typestore

pytestmark = pytest.mark.ros

SIM = NodeSpec("trms_sim.nodes.simulator", "simulator", {"clock_mode": "real_time", "rate_hz": 100.0})


def _raw_subscriber(ros, topic, sink, msg_type=None):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from trms_interfaces.msg import PlantState

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    return ros.node.create_subscription(msg_type or PlantState, topic, lambda raw: sink.append((time.monotonic(), raw)), qos, raw=True)


def test_sigkill_loses_at_most_the_last_flush_period_and_the_rest_reads_back(ros, graph, tmp_path):
    flush = 0.2
    seen: list[tuple[float, bytes]] = []
    _raw_subscriber(ros, "/trms/state", seen)
    graph.start(SIM)
    ros.spin_until(lambda: len(seen) > 10, 30, "plant state")
    bag = tmp_path / "killed"
    proc = graph.start(NodeSpec("trms_identification.nodes.recorder", "recorder",
                                {"bag_path": str(bag), "topics": ["/trms/state"], "flush_period_s": flush, "rig": "kill test"}))
    mcap = bag / "killed.mcap"
    ros.spin_until(lambda: mcap.exists() and mcap.stat().st_size > 0, 30, "the recorder's first flush")
    ros.spin_for(3.0)
    t_kill = time.monotonic()
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()  # rosbag2 writes it only on a clean close

    report = recover(bag)
    assert report.repaired
    with AnyReader([bag], default_typestore=typestore()) as reader:  # an independent reader opens it
        raws = [bytes(raw) for _, _, raw in reader.messages()]
    assert experiment_metadata(bag)["rig"] == "kill test"
    by_bytes = {raw: i for i, (_, raw) in enumerate(seen)}
    known = [r in by_bytes for r in raws]
    first = known.index(True)
    assert all(known[first:])  # (the recorder joined with the publisher's history: what came before this client matched)
    idx = [by_bytes[r] for r in raws[first:]]  # every recorded message is one the plant really published...
    assert idx == list(range(idx[0], idx[0] + len(idx)))  # ...in order, without holes
    # everything that reached the recorder more than one flush period before the kill is on disk
    # (0.8 s more for the recorder's own delivery and work on this shared, busy machine)
    must_have = [i for i, (t, _) in enumerate(seen) if i >= idx[0] and t < t_kill - flush - 0.8]
    assert len(must_have) > 100 and must_have[-1] <= idx[-1]
    print(f"kill: {len(raws)} messages kept, {len(seen) - 1 - idx[-1]} published after the last one kept")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_recorder_starts_and_stops_by_service_and_keeps_running_on_a_bad_path(ros, graph, tmp_path, storage):
    from trms_bringup.scripting import call_service
    from trms_interfaces.srv import StartRecording, StopRecording

    graph.start(NodeSpec("trms_identification.nodes.recorder", "recorder",
                         {"autostart": False, "storage": storage, "topics": ["/trms/state"], "profile": "staircase"}))
    seen: list[tuple[float, bytes]] = []
    _raw_subscriber(ros, "/trms/state", seen)
    graph.start(SIM)
    # the plant publishing before the second of recording starts: a loaded machine took longer than that to start it
    # (a fresh clone's make test recorded 0 messages here)
    ros.spin_until(lambda: len(seen) > 10, 30, "plant state")
    bag = tmp_path / "by_service"
    req = StartRecording.Request(bag_path=str(bag), metadata_yaml="operator: test\nrun: 3")
    res = call_service(ros.node, StartRecording, "/trms_recorder/start", req, 30, ros.executor)
    assert res.success and res.bag_path == str(bag)
    ros.spin_for(1.0)
    stop = call_service(ros.node, StopRecording, "/trms_recorder/stop", StopRecording.Request(), 10, ros.executor)
    assert stop.success and stop.messages > 50
    with AnyReader([bag], default_typestore=typestore()) as reader:
        assert reader.message_count == stop.messages
    meta = experiment_metadata(bag)
    assert meta["operator"] == "test" and meta["run"] == 3 and meta["profile"] == "staircase" and meta["storage"] == storage
    again = call_service(ros.node, StopRecording, "/trms_recorder/stop", StopRecording.Request(), 10, ros.executor)
    assert not again.success and again.message == "not recording"
    refused = call_service(ros.node, StartRecording, "/trms_recorder/start", StartRecording.Request(bag_path=str(bag)), 10, ros.executor)
    assert not refused.success and "exists already" in refused.message
    bad_meta = StartRecording.Request(bag_path=str(tmp_path / "b2"), metadata_yaml="[1, 2]")
    refused = call_service(ros.node, StartRecording, "/trms_recorder/start", bad_meta, 10, ros.executor)
    assert not refused.success and "must be a YAML mapping" in refused.message
    graph.check_alive()  # the node is still there


def _bag_to_replay(path, n=300):
    """A bag of n plant states at 100 Hz and one status every 10 states, serialised by rclpy."""
    from rclpy.serialization import serialize_message

    from trms_interfaces.msg import ControllerStatus, PlantState

    rec = BagRecorder(path, {"/trms/state": "trms_interfaces/msg/PlantState",
                             "/trms/controller/pitch/status": "trms_interfaces/msg/ControllerStatus"})
    for k in range(n):
        m = PlantState(pitch=np.sin(0.01 * k), yaw=0.002 * k, u_main=0.01 * k, flags=k % 16)
        m.header.stamp.sec, m.header.stamp.nanosec = k // 100, (k % 100) * 10_000_000
        rec.write("/trms/state", serialize_message(m))
        if k % 10 == 0:
            s = ControllerStatus(mode="fopid", measurement=0.01 * k, reason="x" * (k % 3))
            s.header.stamp = m.header.stamp
            rec.write("/trms/controller/pitch/status", serialize_message(s))
    rec.close()
    return path


def test_player_replays_every_message_unchanged_at_the_recorded_pace_and_as_fast_as_possible(ros, graph, tmp_path):
    from trms_interfaces.msg import ControllerStatus

    bag = _bag_to_replay(tmp_path / "to_replay")
    with AnyReader([bag], default_typestore=typestore()) as reader:
        expected = [bytes(r) for _, _, r in reader.messages()]
    for rate in (0.0, 1.0):
        states: list = []
        status: list = []
        subs = [_raw_subscriber(ros, f"/replay{rate:g}/trms/state", states),
                _raw_subscriber(ros, f"/replay{rate:g}/trms/controller/pitch/status", status, ControllerStatus)]
        label = f"player{rate:g}"
        graph.start(NodeSpec("trms_identification.nodes.player", label,
                             {"bag_path": str(bag), "rate": rate, "topic_prefix": f"/replay{rate:g}", "wait_for_subscribers": 1,
                              "wait_for_topics": ["/trms/state", "/trms/controller/pitch/status"]}))
        ros.spin_until(lambda a=states, b=status: len(a) == 300 and len(b) == 30, 60, f"the replay at rate {rate:g}")
        assert graph.wait(label, 30) == 0
        got_states = [raw for _, raw in states]
        assert got_states == [r for r in expected if r in set(got_states)] and len(set(got_states)) == 300
        span = states[-1][0] - states[0][0]
        if rate == 1.0:
            assert 2.5 < span < 4.5, span  # 2.99 s recorded
        else:
            assert span < 2.0, span
        for s in subs:
            ros.node.destroy_subscription(s)


def test_read_back_of_a_player_bag_through_the_recorder_equals_the_source(ros, graph, tmp_path):
    """Player -> recorder round trip: the re-recorded bag holds the same plant states."""
    bag = _bag_to_replay(tmp_path / "source", n=200)
    out = tmp_path / "rerecorded"
    graph.start(NodeSpec("trms_identification.nodes.recorder", "recorder",
                         {"bag_path": str(out), "topics": ["/trms/state"], "durability": "volatile"}))
    ros.spin_until(lambda: (out / "trms_experiment.yaml").exists(), 30, "the recorder")
    graph.start(NodeSpec("trms_identification.nodes.player", "player", {"bag_path": str(bag), "rate": 0.0, "wait_for_subscribers": 1}))
    assert graph.wait("player", 60) == 0
    ros.spin_for(0.5)
    graph.stop()
    a = read_topics(bag, ["/trms/state"])["/trms/state"]
    b = read_topics(out, ["/trms/state"])["/trms/state"]
    for k in ("t", "pitch", "yaw", "u_main", "flags"):
        assert np.array_equal(a[k], b[k]), k


def test_a_topic_to_wait_for_that_the_bag_does_not_replay_is_refused_with_the_topics_it_does(ros, graph, tmp_path):
    bag = _bag_to_replay(tmp_path / "to_replay", n=20)
    graph.start(NodeSpec("trms_identification.nodes.player", "player",
                         {"bag_path": str(bag), "wait_for_subscribers": 1, "wait_for_topics": ["/trms/stat"]}))
    assert graph.wait("player", 30) == 1
    log = graph.log_text("player")
    assert "parameter wait_for_topics: /trms/stat not among the replayed topics (/trms/state" in log, log
