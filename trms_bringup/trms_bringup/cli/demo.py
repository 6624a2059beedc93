"""The demo (make demo, trms demo): the TRMS node graph over real DDS topics, in simulated time.

By default the closed loop: simulator, FOPID pitch controller, IOPID yaw controller, set-point
generator and recorder as separate nodes composed in one container process (``--processes``: a
process each; gains in ``trms_bringup/data/demo_closed_loop.yaml``); it prints the step metrics of
both axes and writes ``<out>/closed_loop.png`` and the bag ``<out>/bag``. ``--open-loop`` runs the simulator
with an open-loop voltage schedule instead (``<out>/open_loop.csv``, ``<out>/open_loop.png``).
"""

from __future__ import annotations

import argparse
import csv
import shutil
import time
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from trms_bringup.closed_loop import SIMULATOR, plot_closed_loop, run_closed_loop
from trms_bringup.launch import Graph, NodeSpec, isolated_env
from trms_control.metrics import StepMetrics, step_metrics
from trms_sim.figures import save_figure

DEFAULT_CONFIG = Path(str(resources.files("trms_bringup") / "data" / "demo_open_loop.yaml"))
CLOSED_LOOP_CONFIG = Path(str(resources.files("trms_bringup") / "data" / "demo_closed_loop.yaml"))
OPEN_LOOP = "trms_bringup.nodes.open_loop"


def run_open_loop(
    config: dict, out_dir: Path, *, timeout_s: float = 300.0, domain_id: int | None = None
) -> tuple[dict[str, np.ndarray], float]:
    """Run the simulator and the open-loop experiment; return the recorded columns and the wall time, s."""
    csv_path = out_dir / "open_loop.csv"
    if csv_path.exists():
        csv_path.unlink()
    experiment = dict(config["experiment"], output_csv=str(csv_path))
    started = time.monotonic()
    with Graph(out_dir / "logs", isolated_env(domain_id)) as graph:
        graph.start(NodeSpec(SIMULATOR, "simulator", dict(config["simulator"])))
        graph.start(NodeSpec(OPEN_LOOP, "open_loop", experiment))
        code = graph.wait("open_loop", timeout_s)
        graph.check_alive()
        if code != 0:
            raise RuntimeError(f"the open-loop experiment failed (status {code}):\n{graph.log_text('open_loop')[-3000:]}")
    wall = time.monotonic() - started
    return read_csv(csv_path), wall


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of a CSV file written by the experiment node, as float arrays."""
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    return {name: body[:, i] for i, name in enumerate(header)}


def summarise(data: dict[str, np.ndarray], config: dict, wall_s: float) -> str:
    """A few lines a person reads: what was applied, how pitch and yaw answered, the speed."""
    t, pitch, yaw = data["t"], data["pitch"], data["yaw"]
    exp = config["experiment"]
    lines = [f"open-loop experiment on the simulator: {len(t)} samples, {t[-1]:.2f} s of plant time "
             f"in {wall_s:.1f} s of wall time ({t[-1] / wall_s:.1f}x real time, lock-step over DDS)"]
    steps = ", ".join(f"t={a:g} s: main {m:+.2f} V, tail {s:+.2f} V" for a, m, s in zip(exp["times_s"], exp["u_main_v"], exp["u_tail_v"]))
    lines.append(f"  schedule: {steps}")
    edges = [*list(exp["times_s"][1:]), t[-1]]
    for a, b in zip(exp["times_s"], edges):
        sel = (t >= a) & (t <= b)
        if sel.sum() < 2:
            continue
        p = pitch[sel]
        lines.append(f"  {a:6.2f}-{b:6.2f} s: pitch {p[0]:+.3f} -> {p[-1]:+.3f} rad (range {p.min():+.3f}..{p.max():+.3f}), "
                     f"yaw {yaw[sel][0]:+.2f} -> {yaw[sel][-1]:+.2f} rad, yaw rate at end {data['yaw_rate'][sel][-1]:+.2f} rad/s")
    return "\n".join(lines)


def plot(data: dict[str, np.ndarray], path: Path) -> Path:
    """PNG of voltages, pitch and yaw against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].step(data["t"], data["u_main"], where="pre", label="main u1")
    axes[0].step(data["t"], data["u_tail"], where="pre", label="tail u2")
    axes[0].set_ylabel("voltage [V]")
    axes[0].legend(loc="best")
    axes[1].plot(data["t"], data["pitch"])
    axes[1].set_ylabel("pitch [rad]")
    axes[2].plot(data["t"], data["yaw"])
    axes[2].set_ylabel("yaw [rad]")
    axes[2].set_xlabel("time [s]")
    return save_figure(fig, axes, "TRMS simulator, open-loop steps (over DDS, lock-step)", path)


def closed_loop_metrics(rec, config: dict) -> dict[str, StepMetrics]:
    """Step metrics of each axis's set-point step (the profiles must be steps)."""
    out = {}
    for axis in ("pitch", "yaw"):
        sp = config["setpoints"][axis]
        t, y = rec.state["t"], rec.state[axis]
        out[axis] = step_metrics(t, y, t_step=sp["t0"], setpoint=sp["final"], final_value=sp["final"])
    return out


OVERSHOOT_TARGET_PCT = 10.0  # the tuned demo's aims (issue: at most 10 % overshoot, 0.1 rad of yaw thrown off by the pitch step)
DISTURBANCE_TARGET_RAD = 0.1


def yaw_disturbance(rec, config: dict) -> float:
    """Largest yaw excursion from its set-point (rad) between the pitch step and the yaw step."""
    t, yaw = rec.state["t"], rec.state["yaw"]
    sp_p, sp_y = config["setpoints"]["pitch"], config["setpoints"]["yaw"]
    sel = (t >= sp_p["t0"]) & (t < sp_y["t0"])
    return float(np.max(np.abs(yaw[sel] - sp_y["initial"]))) if sel.any() else float("nan")


def targets_line(rec, config: dict, metrics: dict[str, StepMetrics]) -> str:
    """Whether the demo met its targets, or by how much it missed them."""
    parts = []
    for axis, m in metrics.items():
        ok = m.overshoot <= OVERSHOOT_TARGET_PCT
        parts.append(f"{axis} overshoot {m.overshoot:.1f} % {'<=' if ok else '>'} {OVERSHOOT_TARGET_PCT:g} %"
                     + ("" if ok else f" (gap {m.overshoot - OVERSHOOT_TARGET_PCT:.1f} %)"))
    d = yaw_disturbance(rec, config)
    ok = d <= DISTURBANCE_TARGET_RAD
    parts.append(f"yaw thrown off by the pitch step {d:.3f} rad {'<=' if ok else '>'} {DISTURBANCE_TARGET_RAD:g} rad"
                 + ("" if ok else f" (gap {d - DISTURBANCE_TARGET_RAD:.3f} rad)"))
    return "  targets: " + "; ".join(parts)


def summarise_closed_loop(rec, config: dict, metrics: dict[str, StepMetrics], composed: bool = True) -> str:
    """The step metrics a person reads, one axis a line."""
    t = rec.state["t"]
    how = "nodes composed in one process" if composed else "a process per node"
    lines = [f"closed loop over DDS (lock-step, {how}): {len(t)} samples, {t[-1]:.2f} s of plant time in {rec.wall_s:.1f} s "
             f"of wall time, start-up included ({t[-1] / rec.wall_s:.1f}x real time)"]
    for axis, m in metrics.items():
        sp = config["setpoints"][axis]
        c = config[f"{axis}_controller"]
        gains = f"{c['mode'].upper()} kp={c['kp']:g} ki={c['ki']:g} kd={c['kd']:g}"
        if c["mode"] == "fopid":
            gains += f" lambda={c['lambda']:g} mu={c['mu']:g}"
        lines.append(f"  {axis:5s} {gains}: step {sp['initial']:g} -> {sp['final']:g} rad at {sp['t0']:g} s: "
                     f"rise {m.rise_time:.2f} s, settling (2 %) {m.settling_time:.2f} s, overshoot {m.overshoot:.1f} %, "
                     f"final error {m.final_value - rec.state[axis][-1]:+.4f} rad")
    lines.append(targets_line(rec, config, metrics))
    return "\n".join(lines)


def compare(config: dict, args: argparse.Namespace) -> int:
    """FOPID and IOPID pitch controllers on the same step (the yaw loop as in the demo); both printed, one plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {}
    for label, pitch in (("FOPID", config["pitch_controller"]), ("IOPID", config["compare_pitch_iopid"])):
        cfg = dict(config, pitch_controller=dict(pitch))
        rec = run_closed_loop(cfg, args.out / label.lower(), domain_id=args.domain_id, timeout_s=args.timeout, composed=not args.processes)
        m = closed_loop_metrics(rec, cfg)["pitch"]
        runs[label] = (rec, m)
        gains = f"kp={pitch['kp']:g} ki={pitch['ki']:g} kd={pitch['kd']:g}"
        if pitch["mode"] == "fopid":
            gains += f" lambda={pitch['lambda']:g} mu={pitch['mu']:g}"
        sp = cfg["setpoints"]["pitch"]
        print(f"pitch {label} {gains}: step {sp['initial']:g} -> {sp['final']:g} rad: rise {m.rise_time:.2f} s, "
              f"settling (2 %) {m.settling_time:.2f} s, overshoot {m.overshoot:.1f} %, "
              f"yaw thrown off {yaw_disturbance(rec, cfg):.3f} rad")
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, (rec, _) in runs.items():
        ax.plot(rec.state["t"], rec.state["pitch"], label=f"pitch, {label}")
    ax.axhline(config["setpoints"]["pitch"]["final"], linestyle="--", color="grey", label="set-point")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("pitch [rad]")
    ax.legend(loc="best")
    print(f"  plot: {save_figure(fig, [ax], 'FOPID and IOPID on pitch, same step (lock-step over DDS)', args.out / 'compare.png')}")
    return 0


def describe_bag(bag: Path) -> str:
    """One line on a bag as an independent reader (rosbags' AnyReader) sees it."""
    from rosbags.highlevel import AnyReader

    from trms_identification.bag import typestore

    with AnyReader([bag], default_typestore=typestore()) as reader:
        topics = ", ".join(f"{c.topic} {c.msgcount}" for c in reader.connections)
        return f"{bag} ({reader.message_count} messages, {reader.duration * 1e-9:.2f} s: {topics})"


def main(argv: list[str] | None = None, prog: str = "trms demo") -> int:
    """Entry point of ``trms demo`` (``make demo``)."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--open-loop", action="store_true", help="run the open-loop experiment instead of the closed loop")
    ap.add_argument("--config", type=Path, default=None, help="the demo's YAML (default: the packaged closed- or open-loop file)")
    ap.add_argument("--out", type=Path, default=Path("demo-output"), help="folder for the CSV, the plot and the node logs")
    ap.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit of the experiment, s")
    ap.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="storage of the recorded bag")
    ap.add_argument("--domain-id", type=int, default=None, help="ROS domain of the run (default: a random free-standing one)")
    ap.add_argument("--processes", action="store_true", help="closed loop: one process per node instead of one container")
    ap.add_argument("--compare", action="store_true",
                    help="the thesis's comparison: FOPID and IOPID on pitch, same step, one run each (gains in the demo's YAML)")
    args = ap.parse_args(argv)
    if args.compare:
        return compare(yaml.safe_load((args.config or CLOSED_LOOP_CONFIG).read_text()), args)
    if not args.open_loop:
        config = yaml.safe_load((args.config or CLOSED_LOOP_CONFIG).read_text())
        bag = args.out / "bag"
        if bag.exists():  # the demo's own output of an earlier run
            shutil.rmtree(bag)
        rec = run_closed_loop(config, args.out, domain_id=args.domain_id, timeout_s=args.timeout, bag=bag, storage=args.storage,
                              composed=not args.processes)
        print(summarise_closed_loop(rec, config, closed_loop_metrics(rec, config), composed=not args.processes))
        print(f"  plot: {plot_closed_loop(rec, args.out / 'closed_loop.png')}")
        print(f"  recorded: {describe_bag(bag)}")
        return 0
    config = yaml.safe_load((args.config or DEFAULT_CONFIG).read_text())
    data, wall = run_open_loop(config, args.out, timeout_s=args.timeout, domain_id=args.domain_id)
    print(summarise(data, config, wall))
    print(f"  recorded: {args.out / 'open_loop.csv'}; plot: {plot(data, args.out / 'open_loop.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
