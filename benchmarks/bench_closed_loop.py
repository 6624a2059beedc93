"""Benchmark: the closed loop over DDS, in lock-step (speed against real time) and in real time (latency).

1. Lock-step: the demo's graph (simulator, two controllers, set-point generator) for 60 s of plant
   time; prints plant seconds per wall second (required: at least 10).
2. Real time at 100 Hz for ``--seconds``: a probe node hears each state and the controllers'
   commands answering it; prints the 50th/99th percentile of state -> command latency (required:
   under 2 ms at the 99th) and the periods the simulator missed (gaps over 1.5 periods).

    .venv/bin/python benchmarks/bench_closed_loop.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from trms_bringup.closed_loop import CONTROLLER, NODE_NAMES, SETPOINTS, SIMULATOR, run_closed_loop
from trms_bringup.demo import CLOSED_LOOP_CONFIG
from trms_bringup.launch import Graph, NodeSpec, isolated_env


def lockstep(config: dict, out: Path) -> dict:
    rec = run_closed_loop(config, out / "lockstep")
    plant = float(rec.state["t"][-1])
    return {"figure": "lockstep_closed_loop", "plant_s": plant, "wall_s": round(rec.wall_s, 2),
            "real_time_factor": round(plant / rec.wall_s, 2), "required_factor": 10}


def real_time(config: dict, out: Path, seconds: float) -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from trms_interfaces.msg import PlantState, RotorVoltage

    env = isolated_env()
    sim = dict(config["simulator"], clock_mode="real_time")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("trms_latency_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    heard: dict[int, float] = {}
    answered: dict[int, list[float]] = {}
    stamps: list[int] = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

    def on_state(m: PlantState) -> None:
        key = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        heard[key] = time.perf_counter()
        stamps.append(key)

    def on_cmd(m: RotorVoltage) -> None:
        key = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        if key in heard:
            answered.setdefault(key, []).append(time.perf_counter() - heard[key])

    node.create_subscription(PlantState, "trms/state", on_state, qos)
    node.create_subscription(RotorVoltage, "trms/rotor_voltage", on_cmd, qos)
    graph = Graph(out / "realtime" / "logs", env)
    try:
        for key in ("pitch_controller", "yaw_controller"):
            params = dict(config[key], sync_setpoint=False)
            graph.start(NodeSpec(CONTROLLER, key, params, NODE_NAMES[key]))
        graph.start(NodeSpec(SETPOINTS, "setpoints", {"profiles_yaml": yaml.safe_dump(config["setpoints"])}))
        graph.start(NodeSpec(SIMULATOR, "simulator", sim))
        t_end = None
        while t_end is None or time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.01)
            if t_end is None and len(answered) > 100:  # all nodes up: start counting
                heard.clear(), answered.clear(), stamps.clear()
                t_end = time.monotonic() + seconds
            graph.check_alive()
    finally:
        graph.stop()
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
    lat = np.array([max(v) for v in answered.values() if len(v) >= 2]) * 1e3  # both controllers answered
    gaps = np.diff(np.array(sorted(stamps))) * 1e-9
    return {"figure": "real_time_latency", "seconds": seconds, "states": len(stamps), "answered_by_both": int(lat.size),
            "latency_ms_p50": round(float(np.percentile(lat, 50)), 3), "latency_ms_p99": round(float(np.percentile(lat, 99)), 3),
            "required_p99_ms": 2.0, "missed_periods": int(np.sum(gaps > 0.015))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the real-time run, s")
    args = ap.parse_args()
    config = yaml.safe_load(CLOSED_LOOP_CONFIG.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        print(json.dumps(lockstep(config, Path(tmp))))
        print(json.dumps(real_time(config, Path(tmp), args.seconds)))


if __name__ == "__main__":
    main()
