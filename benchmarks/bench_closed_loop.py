"""Benchmark: the closed loop over DDS, in lock-step (speed against real time) and in real time (latency).

Both compare the nodes composed in one container process (``trms_bringup.container``, the default
of ``run_closed_loop``) with the baseline a user would otherwise run: one process per node.

1. Lock-step: the demo's graph (simulator, two controllers, set-point generator) for 60 s of plant
   time, wall time from the first process start to the last sample (start-up included); prints
   plant seconds per wall second (required: at least 10), also with the recorder writing a bag.
2. Real time at 100 Hz for ``--seconds``: the simulator times its own loop (``trms_sim.timing``):
   from publishing each state to the arrival of both controllers' commands stamped like it, and the
   periods its timer missed (gaps over 1.5 periods); required: p99 under 2 ms, no missed period.
   Beside it, in the same run, the machine's floor: how late a bare busy-waiting Python loop meets
   its 10 ms deadlines, counted the same way.

    .venv/bin/python benchmarks/bench_closed_loop.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import json
import re
import tempfile
import time
from pathlib import Path

import yaml

from trms_bringup.cli.demo import CLOSED_LOOP_CONFIG
from trms_bringup.closed_loop import CONTROLLER, LOOP, NODE_NAMES, SETPOINTS, SIMULATOR, run_closed_loop
from trms_bringup.launch import Graph, NodeSpec, isolated_env
from trms_sim.timing import LoopTiming

SUMMARY = re.compile(r"real time over the run: (\d+) periods, state->command latency p50 (\S+) ms, p99 (\S+) ms, "
                     r"max (\S+) ms \((\d+) answered, (\d+) not; (\d+) over 2 ms\), (\d+) missed periods")


def lockstep(config: dict, out: Path) -> dict:
    figures = {}
    for name, kwargs in (("composed", {}), ("composed_with_bag", {"bag": out / "bag"}), ("processes", {"composed": False})):
        rec = run_closed_loop(config, out / name, **kwargs)
        plant = float(rec.state["t"][-1])
        figures[name] = {"plant_s": plant, "wall_s": round(rec.wall_s, 2), "real_time_factor": round(plant / rec.wall_s, 2)}
    return {"figure": "lockstep_closed_loop_60s", **figures, "required_factor": 10,
            "ratio_composed_to_processes": round(figures["composed"]["real_time_factor"] / figures["processes"]["real_time_factor"], 2)}


def real_time_run(config: dict, out: Path, seconds: float, composed: bool) -> dict:
    """Run the graph in real time for ``seconds`` of wall time; the simulator's own timing summary."""
    sim = dict(config["simulator"], clock_mode="real_time", timing_report_s=0.0)
    specs = [NodeSpec(CONTROLLER, key, dict(config[key], sync_setpoint=False), NODE_NAMES[key]) for key in NODE_NAMES]
    specs.append(NodeSpec(SETPOINTS, "setpoints", {"profiles_yaml": yaml.safe_dump(config["setpoints"])}))
    specs.append(NodeSpec(SIMULATOR, "simulator", sim))  # last: the others are there when it starts ticking
    graph = Graph(out / "logs", isolated_env())
    try:
        if composed:
            graph.start_composed(LOOP, specs)
        else:
            for spec in specs:
                graph.start(spec)
                time.sleep(1.0 if spec.module == SIMULATOR else 0.0)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            time.sleep(0.5)
            graph.check_alive()
    finally:
        graph.stop()
    label = LOOP if composed else "simulator"
    match = SUMMARY.search(graph.log_text(label))
    if match is None:
        raise RuntimeError(f"no timing summary in the simulator's log {graph.run_dir / (label + '.log')}")
    periods, p50, p99, mx, answered, unanswered, over, missed = match.groups()
    return {"periods": int(periods), "answered": int(answered), "unanswered": int(unanswered), "over_2ms": int(over),
            "latency_ms_p50": float(p50), "latency_ms_p99": float(p99), "latency_ms_max": float(mx), "missed_periods": int(missed)}


def machine_floor(seconds: float, period_s: float = 0.01) -> dict:
    """What the machine allows any program: a Python loop that busy-waits for each 10 ms deadline.

    Its lateness is the scheduler's (a virtual machine's host taking the CPU away); no node can do
    better than this loop, which does nothing else. Counted like the simulator's loop
    (:class:`trms_sim.timing.LoopTiming`): lateness as the latency, gaps over 1.5 periods as missed.
    """
    timing = LoopTiming(period_s, {0})
    t0 = time.perf_counter()
    for k in range(int(seconds / period_s)):
        target = t0 + (k + 1) * period_s
        while (now := time.perf_counter()) < target:
            pass
        timing.tick(now)
        timing.sent(k, target)
        timing.answered(k, 0, now)
    s = timing.summary()
    return {"seconds": seconds, "periods": s.periods, "lateness_ms_p50": round(s.latency_ms_p50, 3),
            "lateness_ms_p99": round(s.latency_ms_p99, 3), "lateness_ms_max": round(s.latency_ms_max, 3),
            "over_2ms": s.over_deadline, "missed_periods": s.missed_periods}


def real_time(config: dict, out: Path, seconds: float) -> dict:
    floor = machine_floor(seconds)
    composed = real_time_run(config, out / "rt_composed", seconds, True)
    processes = real_time_run(config, out / "rt_processes", seconds, False)
    return {"figure": "real_time_latency_100Hz", "seconds": seconds, "composed": composed, "processes": processes,
            "machine_floor_busy_loop": floor,
            "required_p99_ms": 2.0, "required_missed_periods": 0,
            "ratio_p99_processes_to_composed": round(processes["latency_ms_p99"] / composed["latency_ms_p99"], 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of each real-time run, s")
    args = ap.parse_args()
    config = yaml.safe_load(CLOSED_LOOP_CONFIG.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        print(json.dumps(lockstep(config, Path(tmp))), flush=True)
        print(json.dumps(real_time(config, Path(tmp), args.seconds)), flush=True)


if __name__ == "__main__":
    main()
