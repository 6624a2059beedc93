"""Benchmark: message round trips between two nodes of one process, LeanExecutor against rclpy's executor.

Node A answers each PlantState on ``ping`` with a RotorVoltage on ``pong``; node B answers each
``pong`` with the next ``ping``. Both nodes on one executor; round trips per second for
``--seconds`` with ``trms_sim.nodes.executor.LeanExecutor`` and with rclpy's
``SingleThreadedExecutor`` (the baseline a node gets from ``rclpy.spin``), in the same run.

    .venv/bin/python benchmarks/bench_executor.py [--seconds 5]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

from trms_bringup.launch import isolated_env
from trms_interfaces.msg import PlantState, RotorVoltage
from trms_sim.nodes.executor import LeanExecutor
from trms_sim.nodes.runtime import publisher_qos


def round_trip_us(executor_class: type, seconds: float, domain_id: int) -> float:
    """Mean wall time of one ping -> pong -> ping round trip, us."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    ex = executor_class(context=ctx)
    a, b = rclpy.create_node("bench_echo", context=ctx), rclpy.create_node("bench_drive", context=ctx)
    try:
        for n in (a, b):
            ex.add_node(n)
        pong = a.create_publisher(RotorVoltage, "pong", publisher_qos())
        answer = RotorVoltage()

        def on_ping(m: PlantState) -> None:
            answer.header.stamp = m.header.stamp
            pong.publish(answer)

        a.create_subscription(PlantState, "ping", on_ping, 50)
        ping = b.create_publisher(PlantState, "ping", publisher_qos())
        count = [0]
        state = PlantState()

        def on_pong(_: RotorVoltage) -> None:
            count[0] += 1
            state.header.stamp.sec = count[0]
            ping.publish(state)

        b.create_subscription(RotorVoltage, "pong", on_pong, 50)
        while ping.get_subscription_count() < 1 or pong.get_subscription_count() < 1:
            ex.spin_once(timeout_sec=0.05)
        ping.publish(state)
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            ex.spin_once(timeout_sec=0.5)
        return (time.perf_counter() - start) / max(count[0], 1) * 1e6
    finally:
        ex.shutdown()
        a.destroy_node()
        b.destroy_node()
        ctx.try_shutdown()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="length of each measurement, s")
    ap.add_argument("--domain-id", type=int, default=None, help="ROS domain of the measurement (default: a random one)")
    args = ap.parse_args()
    env = isolated_env(args.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env["ROS_AUTOMATIC_DISCOVERY_RANGE"]  # before rclpy starts DDS
    args.domain_id = int(env["ROS_DOMAIN_ID"])
    lean = round_trip_us(LeanExecutor, args.seconds, args.domain_id)
    stock = round_trip_us(SingleThreadedExecutor, args.seconds, args.domain_id)
    print(json.dumps({"figure": "round_trip_two_nodes_one_process", "lean_executor_us": round(lean, 1),
                      "baseline_rclpy_single_threaded_us": round(stock, 1), "ratio": round(stock / lean, 2)}))


if __name__ == "__main__":
    main()
