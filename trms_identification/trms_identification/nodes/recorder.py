"""Identification recorder node: the experiment's topics to a rosbag2 bag (MCAP, or SQLite3).

Subscribes to every topic of ``topics`` with ``raw=True`` (no deserialisation; the CDR bytes go to
the bag as they came), stamps each message with its header stamp (plant time), and writes through
:class:`trms_identification.bag.BagRecorder`, which flushes every ``flush_period_s`` of wall time
(so a SIGKILL loses at most that much). The experiment's metadata (``rig``, ``profile``,
``model_file``, ``controller_parameters``, ``metadata_yaml``, plus the wall-clock start time and
the recorded topics) goes into the bag.

Start: at start-up (``autostart``) or through ``~/start`` (``trms_interfaces/srv/StartRecording``).
Stop: ``~/stop`` (``StopRecording``); SIGINT/SIGTERM (rclpy's handlers); or the experiment's end:
once ``trms/state`` reaches plant time ``stop_at_s``, the node takes what is still on its way up to
that stamp (every stamped topic until it reaches it, or is quiet for 1 s), ignores anything stamped
later, closes the bag and exits. Every stop closes the bag properly. A bag that cannot be opened
(folder exists, bad storage) is logged and the node keeps running, waiting for a ``~/start``.
"""

from __future__ import annotations

import datetime as _dt
import time
from pathlib import Path
from typing import Any

import yaml
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from trms_identification.bag import DEFAULT_TOPICS, BagError, BagRecorder, header_stamp_ns, typestore
from trms_interfaces.srv import StartRecording, StopRecording
from trms_sim.nodes.runtime import declare, run_node

DRAIN_QUIET_S = 1.0  # at the experiment's end, wall time without messages after which topics still behind are given up
DRAIN_SETTLE_S = 0.2  # and after which the end is taken as complete once every topic reached it


def _ros_type(msgtype: str):
    """The rclpy message class of a ``pkg/msg/Name`` type."""
    import importlib

    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class Recorder(Node):
    """Records the experiment's topics to a bag; see the module docstring."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__("trms_recorder", **node_options)  # options: e.g. cli_args in a container
        self.bag_path = declare(self, "bag_path", "", "Bag folder to write (must not exist); empty: bags/trms_<date>_<time>")
        self.storage = declare(self, "storage", "mcap", "Storage of the bag: mcap or sqlite3")
        topics = declare(self, "topics", list(DEFAULT_TOPICS), "Topics to record (absolute names)", read_only=True)
        types = declare(self, "topic_types", [""], "Message type of each topic of `topics` not known by default (pkg/msg/Name), in order",
                        read_only=True)
        self.autostart = declare(self, "autostart", True, "Start recording at start-up", read_only=True)
        self.stop_at_s = declare(self, "stop_at_s", 0.0, "Plant time (s) at which the experiment ends and the node exits; 0: never",
                                 float_range=(0.0, 1e9))
        self.flush_period_s = declare(self, "flush_period_s", 0.5, "Wall time between flushes to disk, s (bounds the loss on a kill)",
                                      float_range=(0.01, 60.0))
        self.meta_params = {
            "rig": declare(self, "rig", "trms_sim", "Name of the rig (trms_sim for the simulator)"),
            "profile": declare(self, "profile", "", "The experiment's profile (YAML text or a file name)"),
            "model_file": declare(self, "model_file", "", "The model parameter file of the simulator, if any"),
            "controller_parameters": declare(self, "controller_parameters", "", "The controllers' parameters (YAML text)"),
        }
        self.metadata_yaml = declare(self, "metadata_yaml", "", "Further metadata, a YAML mapping")
        self.topic_types: dict[str, str] = {}
        extra = [t for t in types if t]
        for topic in topics:
            name = topic if topic.startswith("/") else "/" + topic
            if name in DEFAULT_TOPICS:
                self.topic_types[name] = DEFAULT_TOPICS[name]
            elif extra:
                self.topic_types[name] = extra.pop(0)
            else:
                raise ValueError(f"parameter topics: {topic!r} has no known type; give it in topic_types")
        store = typestore()
        for t, m in self.topic_types.items():
            if m not in store.fielddefs:
                raise ValueError(f"parameter topic_types: {m!r} (topic {t}) is not a known message type")
        self.rec: BagRecorder | None = None
        self._end_ns = round(self.stop_at_s * 1e9) if self.stop_at_s > 0 else None
        self._last_stamp: dict[str, int] = {}
        self._last_write = time.monotonic()
        self._drain_timer = None
        self.finished = Future()
        durability = declare(self, "durability", "transient_local",
                             "transient_local (matches the TRMS publishers and takes their first messages) or volatile (any publisher)",
                             read_only=True)
        if durability not in ("transient_local", "volatile"):
            raise ValueError(f"parameter durability: {durability!r} is not transient_local or volatile")
        # keep-all: the DDS layer takes (and acknowledges) every sample at once, however far this
        # Python callback lags behind on a busy machine; a keep-last reader would drop the oldest
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if durability == "transient_local" else DurabilityPolicy.VOLATILE)
        for topic, msgtype in self.topic_types.items():
            self.create_subscription(_ros_type(msgtype), topic, self._writer_for(topic), qos, raw=True)
        self._publisher_counts: dict[str, int] = {}
        self.create_timer(0.1, self._log_publishers)
        self.create_service(StartRecording, "~/start", self._on_start)
        self.create_service(StopRecording, "~/stop", self._on_stop)
        if self.autostart:
            ok, message, _ = self.start(self.bag_path, "")
            if not ok:  # keep running: a corrected ~/start call can still record
                self.get_logger().error(f"not recording: {message}; call ~/start")

    def _log_publishers(self) -> None:
        """Log each change of a recorded topic's publisher count (scripts wait for these lines before a run starts)."""
        for topic in self.topic_types:
            n = self.count_publishers(topic)
            if n != self._publisher_counts.get(topic, 0):
                self._publisher_counts[topic] = n
                self.get_logger().info(f"publishers of {topic}: {n}")

    # ------------------------------------------------------------------ recording
    def start(self, bag_path: str, metadata_yaml: str) -> tuple[bool, str, str]:
        """Open a new bag; (success, message, bag path)."""
        if self.rec is not None:
            return False, f"already recording to {self.rec.path}", str(self.rec.path)
        path = Path(bag_path or self.bag_path or f"bags/trms_{_dt.datetime.now():%Y%m%d_%H%M%S}")
        meta: dict[str, Any] = {}
        for k, v in self.meta_params.items():
            if v:
                try:  # YAML texts (profile, controller parameters) are kept as their structure
                    parsed = yaml.safe_load(v)
                except yaml.YAMLError:
                    parsed = v
                meta[k] = parsed if isinstance(parsed, dict | list) else v
        for source, text in (("parameter metadata_yaml", self.metadata_yaml), ("request metadata_yaml", metadata_yaml)):
            if text:
                try:
                    extra = yaml.safe_load(text)
                except yaml.YAMLError as exc:
                    return False, f"{source}: not YAML ({exc})", str(path)
                if not isinstance(extra, dict):
                    return False, f"{source}: must be a YAML mapping, got {type(extra).__name__}", str(path)
                meta.update(extra)
        meta.update({"start_time": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
                     "topics": dict(self.topic_types), "storage": self.storage})
        try:
            self.rec = BagRecorder(path, self.topic_types, storage=self.storage, metadata=meta, flush_period_s=self.flush_period_s)
        except BagError as exc:
            self.get_logger().error(str(exc))
            return False, str(exc), str(path)
        self.get_logger().info(f"recording {len(self.topic_types)} topics to {path} ({self.storage})")
        return True, f"recording to {path}", str(path)

    def stop(self) -> tuple[bool, str, str, int]:
        """Close the bag being written; (success, message, bag path, messages)."""
        if self.rec is None:
            return False, "not recording", "", 0
        rec, self.rec = self.rec, None
        rec.close()
        counts = ", ".join(f"{t} {n}" for t, n in rec.counts.items() if n)
        self.get_logger().info(f"closed {rec.path}: {rec.message_count} messages ({counts or 'none'})")
        return True, f"closed {rec.path} with {rec.message_count} messages", str(rec.path), rec.message_count

    def _writer_for(self, topic: str):
        is_state = topic == "/trms/state"

        def cb(raw: bytes) -> None:
            rec = self.rec
            if rec is None:
                return
            try:
                stamped = rec.stamped[topic]
                ts = header_stamp_ns(raw) if stamped else self.get_clock().now().nanoseconds
                if self._end_ns is not None and ts > self._end_ns:
                    return  # after the experiment's end
                rec.write(topic, raw, ts)
            except (BagError, IndexError, ValueError) as exc:  # a malformed message: log, keep recording
                self.get_logger().warning(f"{topic}: message not recorded ({exc})", throttle_duration_sec=5.0)
                return
            if rec.counts[topic] == 1:  # a handshake for scripts: the topic reaches the bag
                self.get_logger().info(f"first message on {topic} (stamp {ts * 1e-9:.3f} s)")
            if stamped:
                self._last_stamp[topic] = ts
            self._last_write = time.monotonic()
            if is_state and self._end_ns is not None and ts >= self._end_ns and self._drain_timer is None:
                # the plant reached the end: take what is still on its way (commands, status of that sample)
                self._drain_timer = self.create_timer(0.05, self._drain)
        return cb

    def _drain(self) -> None:
        rec = self.rec
        if rec is None or self.finished.done():
            return
        behind = [t for t, n in rec.counts.items() if n and rec.stamped[t] and self._last_stamp.get(t, -1) < self._end_ns]
        quiet = time.monotonic() - self._last_write
        if quiet < (DRAIN_QUIET_S if behind else DRAIN_SETTLE_S):  # (a topic of two publishers can be half-way there)
            return
        if behind:
            self.get_logger().info(f"end of experiment: {', '.join(behind)} did not reach t = {self.stop_at_s:g} s")
        self.stop()
        self.finished.set_result(0)

    def _on_start(self, req: StartRecording.Request, res: StartRecording.Response) -> StartRecording.Response:
        res.success, res.message, res.bag_path = self.start(req.bag_path, req.metadata_yaml)
        return res

    def _on_stop(self, _req: StopRecording.Request, res: StopRecording.Response) -> StopRecording.Response:
        res.success, res.message, res.bag_path, res.messages = self.stop()
        return res

    def destroy_node(self) -> None:
        if self.rec is not None:
            self.stop()
        super().destroy_node()


NODE_CLASS = Recorder  # what a container (trms_bringup.container) instantiates


def main(args: list[str] | None = None) -> int:
    """Entry point: ``recorder --ros-args -p bag_path:=run1 -p stop_at_s:=60``."""
    return run_node(Recorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
