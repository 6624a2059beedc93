"""Open-loop experiment node: applies a voltage schedule to both rotors and records the response.

It answers every ``trms/state`` message with a ``trms/rotor_voltage`` command stamped like that
state (so it follows the simulator's lock-step), holds each level of the schedule from its start
time on, and stops after ``duration_s`` of plant time, writing what it saw to ``output_csv``
(columns ``t, u_main, u_tail, pitch, yaw, pitch_rate, yaw_rate``) when one is given.
"""

from __future__ import annotations

import bisect
import csv
import math
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from trms_interfaces.msg import PlantState, RotorVoltage
from trms_sim.nodes.runtime import declare, publisher_qos, run_node, seconds_from_stamp, stamp_key

QOS_DEPTH = 50


class OpenLoopExperiment(Node):
    """Publishes a piecewise-constant voltage schedule and records the plant's state."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__("trms_open_loop", **node_options)  # options: e.g. cli_args in a container
        self.times = list(declare(self, "times_s", [0.0], "Start time of each level of the schedule, s (increasing)", read_only=True))
        self.u_main = list(declare(self, "u_main_v", [0.0], "Main rotor voltage of each level, V", read_only=True))
        self.u_tail = list(declare(self, "u_tail_v", [0.0], "Tail rotor voltage of each level, V", read_only=True))
        self.duration_s = declare(
            self, "duration_s", 10.0, "Plant time after which the experiment ends, s", read_only=True, float_range=(0.0, 1e6)
        )
        self.output_csv = declare(self, "output_csv", "", "Where to write the recorded response (empty: nowhere)", read_only=True)
        state_topic = declare(self, "state_topic", "trms/state", "Topic of the plant state", read_only=True)
        command_topic = declare(self, "command_topic", "trms/rotor_voltage", "Topic of the rotor voltage commands", read_only=True)
        n = len(self.times)
        if not (len(self.u_main) == len(self.u_tail) == n) or n == 0:
            raise ValueError(
                f"times_s, u_main_v and u_tail_v must have the same non-zero length, got {n}, {len(self.u_main)}, {len(self.u_tail)}"
            )
        if any(b <= a for a, b in zip(self.times, self.times[1:])):
            raise ValueError(f"times_s must increase strictly, got {self.times}")
        qos = QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(RotorVoltage, command_topic, publisher_qos())
        self.create_subscription(PlantState, state_topic, self._on_state, qos)
        self.rows: list[tuple[float, ...]] = []
        self._last_key = -1
        self.finished = Future()

    def level(self, t: float) -> tuple[float, float]:
        """Voltages (V) the schedule gives at plant time t (s); 0 V before its first level."""
        i = bisect.bisect_right(self.times, t + 1e-9) - 1
        return (0.0, 0.0) if i < 0 else (self.u_main[i], self.u_tail[i])

    def _on_state(self, msg: PlantState) -> None:
        if self.finished.done():
            return
        t = seconds_from_stamp(msg.header.stamp)
        key = stamp_key(msg.header.stamp)
        if key > self._last_key:  # a re-published state (same stamp) is answered but not recorded twice
            self._last_key = key
            self.rows.append((t, msg.u_main, msg.u_tail, msg.pitch, msg.yaw, msg.pitch_rate, msg.yaw_rate))
        if t >= self.duration_s - 1e-9:
            self._finish()
            return
        u1, u2 = self.level(t)
        cmd = RotorVoltage(channels=RotorVoltage.CHANNEL_BOTH, u_main=float(u1), u_tail=float(u2))
        cmd.header.stamp = msg.header.stamp
        cmd.header.frame_id = "trms"
        self.pub.publish(cmd)

    def _finish(self) -> None:
        if self.output_csv:
            path = Path(self.output_csv)
            path.parent.mkdir(parents=True, exist_ok=True)
            with path.open("w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["t", "u_main", "u_tail", "pitch", "yaw", "pitch_rate", "yaw_rate"])
                w.writerows([[repr(v) for v in row] for row in self.rows])
        last = self.rows[-1] if self.rows else (math.nan,) * 7
        self.get_logger().info(
            f"experiment done: {len(self.rows)} samples to t = {last[0]:.2f} s; "
            f"pitch {last[3]:.4f} rad, yaw {last[4]:.3f} rad"
        )
        self.finished.set_result(0)


NODE_CLASS = OpenLoopExperiment  # what a container (trms_bringup.container) instantiates


def main(args: list[str] | None = None) -> int:
    """Entry point: ``open_loop_experiment --ros-args --params-file experiment.yaml``."""
    return run_node(OpenLoopExperiment, args)


if __name__ == "__main__":
    raise SystemExit(main())
