"""Player node: replays a rosbag2 bag onto its topics.

The serialised messages are published as they are in the bag (``Publisher.publish`` of bytes, no
deserialisation), in bag-time order, at ``rate`` times the recorded speed (1.0: as recorded;
0: as fast as possible, in bursts of ``burst`` messages with a short pause so that reliable
subscribers keep up). ``topic_prefix`` remaps every topic (``/replay`` turns ``/trms/state`` into
``/replay/trms/state``) so a recorded run can be compared live with a running simulator;
``topics`` selects some of them. ``wait_for_subscribers`` holds the start until the first topic (or each of
``wait_for_topics``) has that many subscribers: DDS matches each topic on its own, so a listener of two topics
wants both named, or it can miss the first messages of the one matched later. The node exits when the bag is
done (unless ``loop``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from trms_identification.bag import BagError, recover, typestore
from trms_identification.nodes.recorder import _ros_type
from trms_sim.nodes.runtime import declare, run_node

QOS_DEPTH = 1000
TICK_S = 0.002


class Player(Node):
    """Publishes a bag's messages with their recorded timing (scaled by ``rate``)."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__("trms_player", **node_options)  # options: e.g. cli_args in a container
        bag = declare(self, "bag_path", "", "Bag folder to replay", read_only=True)
        self.rate = declare(self, "rate", 1.0, "Replay speed relative to the recording; 0: as fast as possible", float_range=(0.0, 1000.0))
        topics = declare(self, "topics", [""], "Topics to replay (empty: all)", read_only=True)
        prefix = declare(self, "topic_prefix", "", "Prefix put before every replayed topic name (e.g. /replay)", read_only=True)
        self.loop = declare(self, "loop", False, "Start again at the end")
        self.burst = declare(self, "burst", 100, "Messages per burst when rate is 0", int_range=(1, 100000))
        self.wait_for = declare(self, "wait_for_subscribers", 0, "Subscribers the first topic must have before replay starts",
                                int_range=(0, 1000))
        wait_topics = declare(self, "wait_for_topics", [""], "Replayed topics (as recorded) that must each have "
                              "wait_for_subscribers subscribers before replay starts (empty: the first)", read_only=True)
        self.messages = self._load(Path(bag), [t for t in topics if t])
        qos = QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = {}
        for topic, msgtype in self.types.items():
            self.pubs[topic] = self.create_publisher(_ros_type(msgtype), prefix.rstrip("/") + topic if prefix else topic, qos)
        self.wait_topics = [t for t in wait_topics if t] or [next(iter(self.pubs))]
        unknown = [t for t in self.wait_topics if t not in self.pubs]
        if unknown:
            raise BagError(f"parameter wait_for_topics: {', '.join(unknown)} not among the replayed topics "
                           f"({', '.join(self.pubs)})")
        self.index = 0
        self.published = 0
        self.t0_wall: float | None = None
        self.finished = Future()
        self.timer = self.create_timer(TICK_S, self._tick)
        self.get_logger().info(f"replaying {len(self.messages)} messages of {len(self.pubs)} topics from {bag} at rate {self.rate:g}")

    def _load(self, path: Path, topics: list[str]) -> list[tuple[int, str, bytes]]:
        from rosbags.highlevel import AnyReader

        if not path.is_dir():
            raise BagError(f"parameter bag_path: {path} is not a bag folder")
        if not (path / "metadata.yaml").exists():
            report = recover(path)
            self.get_logger().warning(f"{path} was not closed properly: {'; '.join(report.notes)}")
        try:
            with AnyReader([path], default_typestore=typestore()) as reader:
                available = {c.topic: c.msgtype for c in reader.connections}
                missing = [t for t in topics if t not in available]
                if missing:
                    raise BagError(f"{path}: no topic(s) {', '.join(missing)} (it has {', '.join(sorted(available))})")
                conns = [c for c in reader.connections if not topics or c.topic in topics]
                self.types = {c.topic: c.msgtype for c in conns}
                msgs = [(ts, c.topic, bytes(raw)) for c, ts, raw in reader.messages(connections=conns)]
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f"{path}: cannot read the bag ({type(exc).__name__}: {exc})") from exc
        if not msgs:
            raise BagError(f"{path}: no messages to replay")
        return msgs

    def _tick(self) -> None:
        if self.finished.done():
            return
        if self.t0_wall is None:
            if any(self.pubs[t].get_subscription_count() < self.wait_for for t in self.wait_topics):
                return
            self.t0_wall = time.monotonic()
        ts0 = self.messages[0][0]
        n = len(self.messages)
        if self.rate == 0:
            end = min(n, self.index + self.burst)
        else:
            horizon = ts0 + (time.monotonic() - self.t0_wall) * self.rate * 1e9
            end = self.index
            while end < n and self.messages[end][0] <= horizon:
                end += 1
        for _, topic, raw in self.messages[self.index:end]:
            self.pubs[topic].publish(raw)
        self.published += end - self.index
        self.index = end
        if self.index >= n:
            if self.loop:
                self.index, self.t0_wall = 0, time.monotonic()
            else:
                for pub in self.pubs.values():  # reliable delivery of the last messages before the node goes
                    pub.wait_for_all_acked(Duration(seconds=5.0))
                self.get_logger().info(f"replay done: {self.published} messages")
                self.finished.set_result(0)


NODE_CLASS = Player  # what a container (trms_bringup.container) instantiates


def main(args: list[str] | None = None) -> int:
    """Entry point: ``player --ros-args -p bag_path:=run1 -p rate:=0``."""
    return run_node(Player, args)


if __name__ == "__main__":
    raise SystemExit(main())
