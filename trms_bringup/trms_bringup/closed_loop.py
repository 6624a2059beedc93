"""The closed loop over topics: simulator, one controller per axis, set-point generator.

:func:`run_closed_loop` starts the four nodes as processes on a DDS domain of their own, records
the plant state, the set-points and the controllers' status from an in-process rclpy node until
``duration_s`` of plant time, optionally changes parameters at given plant times through the
parameter services (as ``ros2 param set`` would), and returns the recording.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from trms_bringup.launch import Graph, NodeSpec, isolated_env
from trms_sim.figures import save_figure

SIMULATOR = "trms_sim.nodes.simulator"
CONTROLLER = "trms_control.nodes.controller"
SETPOINTS = "trms_control.nodes.setpoint_generator"
RECORDER = "trms_identification.nodes.recorder"
RELEASE_GRACE_S = 0.5
NODE_NAMES = {"pitch_controller": "trms_pitch_controller", "yaw_controller": "trms_yaw_controller"}


@dataclass
class Recording:
    """What the recorder saw, as arrays keyed by name (t in s, angles in rad, voltages in V)."""

    state: dict[str, np.ndarray]
    status: dict[str, dict[str, np.ndarray]]
    actions: list[tuple[float, str, dict, list[Any]]] = field(default_factory=list)
    wall_s: float = 0.0
    bag: Path | None = None  # the rosbag2 bag the recorder node wrote, when asked for


def _collect(rows: list[tuple], names: tuple[str, ...]) -> dict[str, np.ndarray]:
    arr = np.array(rows, dtype=float) if rows else np.empty((0, len(names)))
    return {n: arr[:, i] for i, n in enumerate(names)}


def run_closed_loop(config: dict, out_dir: Path, *, domain_id: int | None = None, timeout_s: float = 600.0,
                    actions: list[tuple[float, str, dict]] | None = None, bag: Path | None = None,
                    storage: str = "mcap") -> Recording:
    """Run the graph for ``config['duration_s']`` of plant time; ``actions`` are (t_s, node key, {param: value}).

    With ``bag``, the recorder node (``trms_identification.nodes.recorder``) records every topic of
    the experiment to that new bag folder, with the set-point profile, the controllers' parameters
    and the model file as the experiment's metadata, and closes it at the end.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from trms_bringup.scripting import set_parameters
    from trms_interfaces.msg import ControllerStatus, PlantState

    env = isolated_env(domain_id)
    duration = float(config["duration_s"])
    pending = sorted(actions or [], key=lambda a: a[0])
    started = time.monotonic()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("trms_demo_recorder", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    states: list[tuple] = []
    status: dict[str, list[tuple]] = {"pitch": [], "yaw": []}
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    state_names = ("t", "pitch", "yaw", "pitch_rate", "yaw_rate", "u_main", "u_tail")
    status_names = ("t", "setpoint", "measurement", "output", "p", "i", "d", "ff", "saturated")

    def on_state(m: PlantState) -> None:
        t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
        if (not states or t > states[-1][0]) and t <= duration + 1e-9:
            states.append((t, m.pitch, m.yaw, m.pitch_rate, m.yaw_rate, m.u_main, m.u_tail))

    def on_status(axis: str):
        def cb(m: ControllerStatus) -> None:
            t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
            rows = status[axis]
            if m.active and (not rows or t > rows[-1][0]):
                rows.append((t, m.setpoint, m.measurement, m.output, m.p_term, m.i_term, m.d_term, m.ff_term, float(m.saturated)))
        return cb

    node.create_subscription(PlantState, "trms/state", on_state, qos)
    for axis in ("pitch", "yaw") if bag is None else ():  # with a bag, the recording is read back from it
        node.create_subscription(ControllerStatus, f"trms/controller/{axis}/status", on_status(axis), qos)
    done_actions = []
    graph = Graph(out_dir / "logs", env)
    try:
        if bag is not None:
            _start_recorder(graph, node, executor, config, Path(bag), storage, started + timeout_s)
        # the simulator holds t = 0 until commands arrive: start the rest once the recorder hears it,
        # so that the recording starts at t = 0; with a bag, the simulator is also paused until the
        # recorder has every topic
        graph.start(NodeSpec(SIMULATOR, "simulator", dict(config["simulator"], paused=bag is not None)))
        deadline = started + timeout_s
        while not states:
            executor.spin_once(timeout_sec=0.05)
            graph.check_alive()
            if time.monotonic() > deadline:
                raise TimeoutError(f"no plant state within {timeout_s:g} s; logs in {graph.run_dir}")
        graph.start(NodeSpec(CONTROLLER, "pitch_controller", dict(config["pitch_controller"]), NODE_NAMES["pitch_controller"]))
        graph.start(NodeSpec(CONTROLLER, "yaw_controller", dict(config["yaw_controller"]), NODE_NAMES["yaw_controller"]))
        graph.start(NodeSpec(SETPOINTS, "setpoints", {"profiles_yaml": yaml.safe_dump(config["setpoints"])}))
        if bag is not None:
            release_when_recorded(graph, node, executor, {"/trms/state": 1, "/clock": 1, "/trms/rotor_voltage": 2,
                                                          "/trms/setpoint/pitch": 1, "/trms/setpoint/yaw": 1,
                                                          "/trms/controller/pitch/status": 1, "/trms/controller/yaw/status": 1},
                                  deadline)
        while not states or states[-1][0] < duration - 1e-9:
            executor.spin_once(timeout_sec=0.05)
            if pending and states and states[-1][0] >= pending[0][0]:
                t_act, key, values = pending.pop(0)
                results = set_parameters(node, "/" + NODE_NAMES[key], values, executor=executor)
                done_actions.append((t_act, key, values, results))
            if time.monotonic() > deadline:
                raise TimeoutError(f"the closed loop reached t = {states[-1][0] if states else 0:.2f} s of {duration:g} s "
                                   f"within {timeout_s:g} s; logs in {graph.run_dir}")
            graph.check_alive()
        if bag is not None:  # the recorder ends itself once the experiment's last sample is in
            wait_for_recorder(graph, executor, deadline, "the closed loop")
    finally:
        graph.stop()
        executor.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
    wall = time.monotonic() - started
    if bag is not None:
        return recording_from_bag(Path(bag), done_actions, wall)
    return Recording(_collect(states, state_names), {a: _collect(r, status_names) for a, r in status.items()}, done_actions, wall)


def recording_from_bag(bag: Path, actions: list | None = None, wall_s: float = 0.0) -> Recording:
    """The :class:`Recording` of a closed-loop bag, read back with rosbags (one sample per plant time)."""
    from trms_identification.bag import read_topics

    topics = read_topics(bag, ["/trms/state", "/trms/controller/pitch/status", "/trms/controller/yaw/status"])

    def first_of_each_stamp(cols: dict[str, np.ndarray], mask: np.ndarray | None = None) -> np.ndarray:
        idx = np.flatnonzero(mask) if mask is not None else np.arange(cols["t"].size)
        t = cols["t"][idx]
        return idx[np.concatenate([[True], np.diff(t) > 0])] if t.size else idx

    st = topics["/trms/state"]
    i = first_of_each_stamp(st)
    state = {n: st[n][i] for n in ("t", "pitch", "yaw", "pitch_rate", "yaw_rate", "u_main", "u_tail")}
    status = {}
    for axis in ("pitch", "yaw"):
        c = topics[f"/trms/controller/{axis}/status"]
        j = first_of_each_stamp(c, c["active"] > 0)
        status[axis] = {"t": c["t"][j], "setpoint": c["setpoint"][j], "measurement": c["measurement"][j], "output": c["output"][j],
                        "p": c["p_term"][j], "i": c["i_term"][j], "d": c["d_term"][j], "ff": c["ff_term"][j],
                        "saturated": c["saturated"][j]}
    return Recording(state, status, list(actions or []), wall_s, bag)


def _start_recorder(graph: Graph, node: Any, executor: Any, config: dict, bag: Path, storage: str, deadline: float) -> None:
    """Start the recorder node for a closed-loop run (its metadata: profile, controllers, model file)."""
    meta = {
        "rig": "trms_sim",
        "profile": yaml.safe_dump(config["setpoints"], sort_keys=False),
        "model_file": str(config["simulator"].get("model_file", "") or "feedback_33_220 (default)"),
        "controller_parameters": yaml.safe_dump({k: config[k] for k in NODE_NAMES}, sort_keys=False),
    }
    start_recorder(graph, node, executor, bag, storage=storage, stop_at_s=float(config["duration_s"]), metadata=meta,
                   deadline=deadline, wait_for=("/trms/state", "/trms/controller/yaw/status", "/clock", "/trms/rotor_voltage"))


def wait_for_recorder(graph: Graph, executor: Any, deadline: float, what: str) -> None:
    """Spin until the recorder node has closed its bag and exited (at the experiment's end)."""
    while graph.procs["recorder"].poll() is None:
        executor.spin_once(timeout_sec=0.05)
        graph.check_alive()
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what}: the recorder did not finish in time; logs in {graph.run_dir}")
    graph.check_alive()


def release_when_recorded(graph: Graph, node: Any, executor: Any, topics: dict[str, int], deadline: float) -> None:
    """Unpause the simulator once the recorder node has a message of every topic and sees its publishers.

    ``topics`` maps each topic to its number of publishers (two controllers share the command topic).

    While paused, the simulator publishes its held state again every 0.2 s and every node answers
    it, so each topic carries messages stamped t = 0 until the recorder has them all; only then
    does plant time start. (DDS discovery of a new process takes up to seconds on a loaded machine.)
    """
    from trms_bringup.scripting import set_parameters

    def missing() -> list[str]:
        text = graph.log_text("recorder")
        publishers: dict[str, int] = {}
        for line in text.splitlines():
            if "publishers of " in line:
                topic, _, n = line.split("publishers of ", 1)[1].rpartition(": ")
                publishers[topic] = int(n)
        return [t for t, n in topics.items() if f"first message on {t} " not in text or publishers.get(t, 0) < n]

    while gone := missing():
        graph.check_alive()
        if time.monotonic() > deadline:
            raise TimeoutError(f"the recorder had not every message and publisher of {', '.join(gone)} in time; "
                               f"logs in {graph.run_dir}")
        executor.spin_once(timeout_sec=0.05)
    settle = time.monotonic() + RELEASE_GRACE_S  # matching follows discovery within milliseconds
    while time.monotonic() < settle:
        executor.spin_once(timeout_sec=0.05)
    [result] = set_parameters(node, "/trms_simulator", {"paused": False}, executor=executor)
    if not result.successful:
        raise RuntimeError(f"the simulator refused to start: {result.reason}")


def start_recorder(graph: Graph, node: Any, executor: Any, bag: Path, *, storage: str, stop_at_s: float, metadata: dict,
                   deadline: float, wait_for: tuple[str, ...] = ("/trms/state", "/clock", "/trms/rotor_voltage")) -> None:
    """Start the recorder node (label ``recorder``) and spin ``node`` until it subscribes to every topic of ``wait_for``.

    ``node`` must not subscribe to those topics itself (its own subscription would count), except
    ``/trms/state``, for which two subscribers are awaited.
    """
    params = {"bag_path": str(bag), "storage": storage, "stop_at_s": float(stop_at_s), **metadata}
    graph.start(NodeSpec(RECORDER, "recorder", params))

    def subscribed() -> bool:
        return all(node.count_subscribers(t) >= (2 if t == "/trms/state" else 1) for t in wait_for)

    while not subscribed():
        executor.spin_once(timeout_sec=0.05)
        graph.check_alive()
        if time.monotonic() > deadline:
            raise TimeoutError(f"the recorder did not subscribe in time; logs in {graph.run_dir}")


def plot_closed_loop(rec: Recording, path: Path) -> Path:
    """PNG: set-points and outputs of both axes, and the rotor voltages."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for ax, axis in zip(axes[:2], ("pitch", "yaw")):
        st = rec.status[axis]
        ax.plot(rec.state["t"], rec.state[axis], label=f"{axis} (measured)")
        ax.step(st["t"], st["setpoint"], where="post", linestyle="--", label="set-point")
        ax.set_ylabel(f"{axis} [rad]")
        ax.legend(loc="best")
    axes[2].step(rec.state["t"], rec.state["u_main"], where="pre", label="main u1")
    axes[2].step(rec.state["t"], rec.state["u_tail"], where="pre", label="tail u2")
    axes[2].set_ylabel("voltage [V]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="best")
    return save_figure(fig, axes, "TRMS closed loop over DDS (lock-step): FOPID pitch, IOPID yaw", path)
