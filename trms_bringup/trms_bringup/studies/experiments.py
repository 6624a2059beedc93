"""Scripted identification experiments, each recorded as a rosbag2 bag.

``trms experiment NAME [--dwell 30] [--out DIR]`` runs one experiment on the simulator (lock-step,
simulated time, sensor noise and quantisation) with the open-loop node applying the voltage
schedule and the recorder node writing ``DIR/NAME`` (MCAP), the three composed in one process
(``--processes``: a process each). The schedules are the thesis's, in the
model's convention (0 V = rotor at rest; the card's 0-5 V is u + 2.5):

- ``static_main`` / ``static_tail``: the staircase -2.5 -> 2.5 -> -2.5 V in 0.5 V steps (card 0 -> 5 -> 0 V;
  ``--levels`` narrows it: the nominal model has no pitch stop, so beyond about +-2.2 V on the main
  rotor the beam goes over the top), ``dwell`` s per level (30 s or 100 s in the thesis), the other
  rotor at rest; yaw locked for the main rotor (elevation characteristic), pitch locked for the
  tail rotor. Then
  ``DIR/NAME_static.png`` plots the output at the end of each level against the voltage, increasing
  and decreasing course apart (thesis Figs. 3.5-3.12);
- ``step_main``: main 0.5 -> 1.5 V (thesis 3 -> 4 V), yaw locked; ``step_tail``: tail 0.5 -> 1.0 V
  (thesis 3 -> 3.5 V), pitch locked; the step comes after ``settle`` s at the first level;
- ``prbs_main`` / ``prbs_tail``: a PRBS between the step's two levels (bit time 1 s), the other axis locked.

On the hardware bridge the same schedules run unchanged (the bridge takes the simulator's place).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from trms_bringup.closed_loop import (
    COMPOSED_GRACE_S,
    RELEASE_GRACE_S,
    SIMULATOR,
    recorder_spec,
    release_when_recorded,
    wait_for_recorder,
    wait_for_subscribers,
)
from trms_bringup.launch import Graph, NodeSpec, isolated_env
from trms_control.profiles import profile_from_mapping, static_characteristic_staircase
from trms_sim.nodes.executor import LeanExecutor

__all__ = ["EXPERIMENTS", "Schedule", "schedule", "run_experiment", "static_characteristic", "plot_static_characteristic", "main"]

OPEN_LOOP = "trms_bringup.nodes.open_loop"
RECORDER_WAIT = ("/trms/state", "/clock", "/trms/rotor_voltage")  # the recorder subscribes to these before the run
EXPERIMENTS = ("static_main", "static_tail", "step_main", "step_tail", "prbs_main", "prbs_tail")
STEP_LEVELS_V = {"main": (0.5, 1.5), "tail": (0.5, 1.0)}
SIM_DEFAULTS = {"clock_mode": "simulated", "rate_hz": 100.0, "substeps": 2, "pitch_noise_std_rad": 0.0005,
                "yaw_noise_std_rad": 0.0005, "encoder_quantum_rad": 2 * np.pi / 4096, "noise_seed": 1}


@dataclass(frozen=True)
class Schedule:
    """A piecewise-constant voltage schedule (level i from times_s[i] on) and the axis locks it needs."""

    name: str
    times_s: list[float]
    u_main_v: list[float]
    u_tail_v: list[float]
    duration_s: float
    lock_pitch: bool
    lock_yaw: bool
    rotor: str  # the excited rotor: main or tail
    description: str


def schedule(name: str, *, dwell_s: float = 30.0, settle_s: float = 20.0, length_s: float = 60.0, seed: int = 3,
             levels_v: tuple[float, float] = (-2.5, 2.5)) -> Schedule:
    """The schedule of experiment ``name`` (see the module docstring); ``levels_v`` bounds a static staircase."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; one of {', '.join(EXPERIMENTS)}")
    kind, rotor = name.split("_")
    if kind == "static":
        lo, hi = levels_v
        if (lo, hi) == (-2.5, 2.5):
            prof = static_characteristic_staircase(dwell_s)  # the thesis's card 0 -> 5 -> 0 V
            up = [float(prof.value((i + 0.5) * dwell_s)) for i in range(11)]
        else:
            if not -2.5 <= lo < hi <= 2.5:
                raise ValueError(f"levels_v must satisfy -2.5 <= low < high <= 2.5 V, got {levels_v}")
            up = [float(v) for v in np.round(np.arange(lo, hi + 1e-9, 0.5), 10)]
        levels = up + up[-2::-1]
        times = [i * dwell_s for i in range(len(levels))]
        duration = len(levels) * dwell_s
        desc = (f"static characteristic of the {rotor} rotor: staircase {up[0]:g} -> {up[-1]:g} -> {up[0]:g} V in 0.5 V steps, "
                f"{dwell_s:g} s per level")
    elif kind == "step":
        lo, hi = STEP_LEVELS_V[rotor]
        times, levels, duration = [0.0, settle_s], [lo, hi], settle_s + length_s
        desc = f"step of the {rotor} rotor {lo:g} -> {hi:g} V at {settle_s:g} s (thesis {lo + 2.5:g} -> {hi + 2.5:g} V)"
    else:
        lo, hi = STEP_LEVELS_V[rotor]
        prbs = profile_from_mapping({"shape": "prbs", "amplitude": (hi - lo) / 2, "offset": (hi + lo) / 2, "bit_s": 1.0, "seed": seed,
                                     "t0": settle_s})
        times = [0.0] + [settle_s + k for k in range(int(length_s))]
        levels = [lo] + [float(prbs.value(t + 0.5)) for t in times[1:]]
        duration = settle_s + length_s
        desc = f"PRBS of the {rotor} rotor between {lo:g} and {hi:g} V (bit 1 s) from {settle_s:g} s"
    zeros = [0.0] * len(times)
    main_v, tail_v = (levels, zeros) if rotor == "main" else (zeros, levels)
    return Schedule(name, [float(t) for t in times], [float(v) for v in main_v], [float(v) for v in tail_v], float(duration),
                    lock_pitch=rotor == "tail", lock_yaw=rotor == "main", rotor=rotor, description=desc)


def run_experiment(sched: Schedule, bag: Path, *, storage: str = "mcap", simulator: dict[str, Any] | None = None,
                   domain_id: int | None = None, timeout_s: float = 3600.0, composed: bool = True) -> Path:
    """Run ``sched`` on the simulator and record it to the new bag folder ``bag``; returns the bag.

    ``composed`` (default): the simulator, the open-loop node and the recorder in one container
    process (:mod:`trms_bringup.container`); else a process each.
    """
    import rclpy

    env = isolated_env(domain_id)
    sim = dict(SIM_DEFAULTS, lock_pitch=sched.lock_pitch, lock_yaw=sched.lock_yaw, **(simulator or {}))
    started = time.monotonic()
    deadline = started + timeout_s
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("trms_experiment_runner", context=ctx)
    executor = LeanExecutor(context=ctx)
    executor.add_node(node)
    # counts as the 2nd /trms/state subscriber while the recorder is awaited; dropped when the run starts
    follower = node.create_subscription(_plant_state_type(), "/trms/state", lambda _m: None, 10)
    graph = Graph(bag.parent / f"{bag.name}-logs", env)
    label = "experiment" if composed else "recorder"
    try:
        meta = {"rig": "trms_sim", "profile": yaml.safe_dump({"experiment": sched.name, "description": sched.description,
                                                              "times_s": sched.times_s, "u_main_v": sched.u_main_v,
                                                              "u_tail_v": sched.u_tail_v}, sort_keys=False),
                "model_file": str(sim.get("model_file", "") or "feedback_33_220 (default)"),
                "metadata_yaml": yaml.safe_dump({"simulator": sim, "lock_pitch": sched.lock_pitch, "lock_yaw": sched.lock_yaw})}
        recorder = recorder_spec(bag, storage=storage, stop_at_s=sched.duration_s, metadata=meta)
        nodes = [NodeSpec(SIMULATOR, "simulator", dict(sim, paused=True)),
                 NodeSpec(OPEN_LOOP, "open_loop", {"times_s": sched.times_s, "u_main_v": sched.u_main_v,
                                                   "u_tail_v": sched.u_tail_v, "duration_s": sched.duration_s})]
        if composed:
            graph.start_composed(label, [recorder, *nodes])
            wait_for_subscribers(graph, node, executor, RECORDER_WAIT, deadline)
        else:
            graph.start(recorder)
            wait_for_subscribers(graph, node, executor, RECORDER_WAIT, deadline)
            for spec in nodes:
                graph.start(spec)
        # the simulator stays at t = 0 until the recorder has every topic
        release_when_recorded(graph, node, executor, {"/trms/state": 1, "/clock": 1, "/trms/rotor_voltage": 1}, deadline,
                              label=label, grace_s=COMPOSED_GRACE_S if composed else RELEASE_GRACE_S)
        node.destroy_subscription(follower)  # each state it heard would cost the graph a delivery to this process
        wait_for_recorder(graph, executor, deadline, f"experiment {sched.name}", label=label)
    finally:
        graph.stop()
        executor.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
    return bag


def _plant_state_type():
    from trms_interfaces.msg import PlantState

    return PlantState


def static_characteristic(bag: Path, *, tail_fraction: float = 0.3) -> dict[str, Any]:
    """Per level of a static-characteristic bag: voltage, course (up/down), mean output and rate over the level's last part."""
    from trms_identification.bag import experiment_metadata
    from trms_identification.datasets import load_bag

    meta = experiment_metadata(bag)
    prof = meta["profile"] if isinstance(meta.get("profile"), dict) else yaml.safe_load(meta["profile"])
    ds = load_bag(bag)
    rotor = "main" if prof["experiment"].endswith("main") else "tail"
    col = 0 if rotor == "main" else 1
    volts = prof["u_main_v"] if rotor == "main" else prof["u_tail_v"]
    times = prof["times_s"] + [ds.t[-1]]
    rate = ds.extras.get("pitch_rate" if col == 0 else "yaw_rate")
    rows = []
    peak = int(np.argmax(volts))
    for i, v in enumerate(volts):
        a, b = times[i], times[i + 1]
        sel = (ds.t >= b - tail_fraction * (b - a)) & (ds.t < b)
        rows.append({"u_V": v, "course": "up" if i <= peak else "down", "output_rad": float(np.mean(ds.y[sel, col])),
                     "rate_rad_s": float(np.mean(rate[sel])) if rate is not None else float("nan")})
    return {"rotor": rotor, "output": "pitch" if col == 0 else "yaw", "levels": rows}


def plot_static_characteristic(char: dict[str, Any], path: Path) -> Path:
    """PNG: output (and its rate) at the end of each level against the voltage, increasing and decreasing course apart."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trms_sim.figures import save_figure

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for course, style in (("up", "o-"), ("down", "s--")):
        rows = [r for r in char["levels"] if r["course"] == course]
        u = [r["u_V"] for r in rows]
        axes[0].plot(u, [r["output_rad"] for r in rows], style, label=f"{'increasing' if course == 'up' else 'decreasing'} voltage")
        axes[1].plot(u, [r["rate_rad_s"] for r in rows], style, label=f"{'increasing' if course == 'up' else 'decreasing'} voltage")
    rotor = char["rotor"]
    axes[0].set_xlabel(f"{rotor} rotor voltage [V] (model convention; card = u + 2.5)")
    axes[0].set_ylabel(f"{char['output']} at the end of the level [rad]")
    axes[1].set_xlabel(f"{rotor} rotor voltage [V]")
    axes[1].set_ylabel(f"{char['output']} rate at the end of the level [rad/s]")
    for ax in axes:
        ax.legend(loc="best", fontsize=8)
    return save_figure(fig, list(axes), f"Static characteristic: {rotor} rotor -> {char['output']}", path)


def main(argv: list[str] | None = None, prog: str = "trms experiment") -> int:
    """Entry point of ``trms experiment``."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("name", choices=EXPERIMENTS)
    ap.add_argument("--out", type=Path, default=Path("experiments"), help="folder for the bag (DIR/NAME) and plots")
    ap.add_argument("--dwell", type=float, default=30.0, help="static characteristics: seconds per level (default 30)")
    ap.add_argument("--levels", default="-2.5,2.5", help="static characteristics: lowest,highest voltage (default -2.5,2.5 = card 0-5 V)")
    ap.add_argument("--settle", type=float, default=20.0, help="steps and PRBS: seconds at the first level before the change")
    ap.add_argument("--length", type=float, default=60.0, help="steps and PRBS: seconds after the change")
    ap.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    ap.add_argument("--model-file", default="", help="parameter file of the simulated plant (default: the Feedback set)")
    ap.add_argument("--domain-id", type=int, default=None)
    ap.add_argument("--processes", action="store_true", help="one process per node instead of one container process")
    args = ap.parse_args(argv)
    try:
        lo, hi = (float(v) for v in args.levels.split(","))
        sched = schedule(args.name, dwell_s=args.dwell, settle_s=args.settle, length_s=args.length, levels_v=(lo, hi))
    except ValueError as exc:
        print(f"trms experiment: --levels {args.levels}: {exc}", file=sys.stderr)
        return 2
    bag = args.out / args.name
    if bag.exists():
        shutil.rmtree(bag)
    started = time.monotonic()
    sim = {"model_file": args.model_file} if args.model_file else {}
    run_experiment(sched, bag, storage=args.storage, simulator=sim, domain_id=args.domain_id, composed=not args.processes)
    from trms_bringup.cli.demo import describe_bag

    print(f"{sched.description}: {sched.duration_s:g} s of plant time in {time.monotonic() - started:.1f} s")
    print(f"  recorded: {describe_bag(bag)}")
    if args.name.startswith("static"):
        char = static_characteristic(bag)
        print(f"  plot: {plot_static_characteristic(char, args.out / f'{args.name}_static.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
