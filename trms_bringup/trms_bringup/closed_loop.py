"""The closed loop over topics: simulator, one controller per axis, set-point generator.

:func:`run_closed_loop` starts the four nodes (composed in one container process, or a process
each) on a DDS domain of their own, runs them for ``duration_s`` of plant time, optionally changes
parameters at given plant times through the parameter services (as ``ros2 param set`` would), and
returns the recording: the recorder node's bag read back, or what an in-process node heard.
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
from trms_sim.nodes.executor import LeanExecutor

SIMULATOR = "trms_sim.nodes.simulator"
CONTROLLER = "trms_control.nodes.controller"
SETPOINTS = "trms_control.nodes.setpoint_generator"
RECORDER = "trms_identification.nodes.recorder"
RELEASE_GRACE_S = 0.5
COMPOSED_GRACE_S = 0.05
NODE_NAMES = {"pitch_controller": "trms_pitch_controller", "yaw_controller": "trms_yaw_controller"}
LOOP = "loop"  # label of the container process of a composed run
GRAPH_CONFIGURATION = "sim_lockstep"  # the configuration of the graph description a closed-loop run starts
RECORDER_TOPICS = ("/trms/state", "/trms/controller/yaw/status", "/clock", "/trms/rotor_voltage")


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
                    storage: str = "mcap", composed: bool = True) -> Recording:
    """Run the graph for ``config['duration_s']`` of plant time; ``actions`` are (t_s, node key, {param: value}).

    With ``bag``, the recorder node (``trms_identification.nodes.recorder``) records every topic of
    the experiment to that new bag folder, with the set-point profile, the controllers' parameters
    and the model file as the experiment's metadata, and closes it at the end.

    ``composed`` (default) runs the nodes (and the recorder) in one container process
    (:mod:`trms_bringup.container`), still separate nodes on DDS topics: several times faster in
    lock-step than one process per node (``composed=False``), which is how they run on separate machines.
    """
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from trms_bringup.scripting import set_parameters
    from trms_interfaces.msg import ControllerStatus, PlantState

    if bag is not None and Path(bag).exists():  # the recorder would refuse it and wait; say it before anything starts
        raise FileExistsError(f"{bag}: the bag folder exists already (remove it or record to another)")
    env = isolated_env(domain_id)
    duration = float(config["duration_s"])
    pending = sorted(actions or [], key=lambda a: a[0])
    started = time.monotonic()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("trms_demo_recorder", context=ctx)
    executor = LeanExecutor(context=ctx)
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
            if m.active and (not rows or t > rows[-1][0]) and t <= duration + 1e-9:
                rows.append((t, m.setpoint, m.measurement, m.output, m.p_term, m.i_term, m.d_term, m.ff_term, float(m.saturated)))
        return cb

    state_sub = node.create_subscription(PlantState, "trms/state", on_state, qos)
    for axis in ("pitch", "yaw") if bag is None else ():  # with a bag, the recording is read back from it
        node.create_subscription(ControllerStatus, f"trms/controller/{axis}/status", on_status(axis), qos)
    done_actions = []
    graph = Graph(out_dir / "logs", env)
    deadline = started + timeout_s
    topics = {"/trms/state": 1, "/clock": 1, "/trms/rotor_voltage": 2, "/trms/setpoint/pitch": 1,
              "/trms/setpoint/yaw": 1, "/trms/controller/pitch/status": 1, "/trms/controller/yaw/status": 1}
    recorder_label = LOOP if composed else "recorder"
    try:
        graph_specs = described_specs(config)
        if composed:  # every node in one process; the simulator holds t = 0 until released
            specs = list(graph_specs.values())
            if bag is not None:
                specs.append(recorder_spec(Path(bag), storage=storage, **_recorder_options(config)))
            graph.start_composed(LOOP, specs)
            if bag is not None:
                wait_for_subscribers(graph, node, executor, RECORDER_TOPICS, deadline)
        else:
            if bag is not None:
                graph.start(recorder_spec(Path(bag), storage=storage, **_recorder_options(config)))
                wait_for_subscribers(graph, node, executor, RECORDER_TOPICS, deadline)
            graph.start(graph_specs["simulator"])
            _spin_until(lambda: states, graph, executor, deadline, "no plant state")
            for key in NODE_NAMES:
                graph.start(graph_specs[key])
            graph.start(graph_specs["setpoints"])
        # the simulator holds t = 0 (publishing it again every 0.2 s, the controllers answering) until
        # whoever records has heard every topic: the recorder node, or else this node
        if bag is not None:
            release_when_recorded(graph, node, executor, topics, deadline, label=recorder_label,
                                  grace_s=COMPOSED_GRACE_S if composed else RELEASE_GRACE_S)
        else:
            _spin_until(lambda: states and all(status.values()), graph, executor, deadline,
                        "no plant state and status of both controllers")
            _unpause(node, executor)

        def reached(rows: list[tuple]) -> bool:
            return bool(rows) and rows[-1][0] >= duration - 1e-9

        # without a bag, this node records: until the last state and both controllers' last status;
        # with a bag, it follows the plant only for the actions (each state it hears costs the graph a
        # delivery to another process), then waits for the recorder
        while not (reached(states) and (bag is not None or all(reached(r) for r in status.values()))):
            if bag is not None and not pending:
                node.destroy_subscription(state_sub)
                break
            executor.spin_once(timeout_sec=0.05)
            if pending and states and states[-1][0] >= pending[0][0]:
                t_act, key, values = pending.pop(0)
                results = set_parameters(node, "/" + NODE_NAMES[key], values, executor=executor)
                done_actions.append((t_act, key, values, results))
            if time.monotonic() > deadline:
                raise TimeoutError(f"the closed loop reached t = {states[-1][0] if states else 0:.2f} s of {duration:g} s "
                                   f"within {timeout_s:g} s; logs in {graph.run_dir}")
            graph.check_alive()
        if bag is not None:  # the recorder ends itself once the experiment's last sample is in (and its container)
            wait_for_recorder(graph, executor, deadline, "the closed loop", label=recorder_label)
    finally:
        graph.stop()
        executor.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
    wall = time.monotonic() - started
    if bag is not None:
        return recording_from_bag(Path(bag), done_actions, wall)
    return Recording(_collect(states, state_names), {a: _collect(r, status_names) for a, r in status.items()}, done_actions, wall)


def described_specs(config: dict, configuration: str = GRAPH_CONFIGURATION) -> dict[str, NodeSpec]:
    """The nodes of ``configuration`` of the graph description (trms_bringup/data/graph.yaml), with the
    run's sections (``simulator``, ``pitch_controller``, ``yaw_controller``, ``setpoints``) over its parameter files.

    The simulator starts paused (it holds t = 0 until whoever records has every topic).
    """
    from trms_bringup.graph import load_description, resolve

    plan = resolve(load_description(), configuration)
    sections = {"simulator": dict(config["simulator"], paused=True), "pitch_controller": dict(config["pitch_controller"]),
                "yaw_controller": dict(config["yaw_controller"]),
                "setpoint_generator": {"profiles_yaml": yaml.safe_dump(config["setpoints"])}}
    labels = {"setpoint_generator": "setpoints"}
    specs = {}
    for n in plan.nodes:
        label = labels.get(n.decl.key, n.decl.key)
        specs[label] = NodeSpec(n.decl.module, label, sections.get(n.decl.key, {}), n.decl.name, list(n.params_files))
    return specs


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


def _recorder_options(config: dict) -> dict:
    """The recorder's stop time and the experiment's metadata: profile, controllers, model file."""
    meta = {
        "rig": "trms_sim",
        "profile": yaml.safe_dump(config["setpoints"], sort_keys=False),
        "model_file": str(config["simulator"].get("model_file", "") or "feedback_33_220 (default)"),
        "controller_parameters": yaml.safe_dump({k: config[k] for k in NODE_NAMES}, sort_keys=False),
    }
    return {"stop_at_s": float(config["duration_s"]), "metadata": meta}


def _spin_until(condition: Any, graph: Graph, executor: Any, deadline: float, what: str) -> None:
    while not condition():
        executor.spin_once(timeout_sec=0.05)
        graph.check_alive()
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} in time; logs in {graph.run_dir}")


def _unpause(node: Any, executor: Any) -> None:
    from trms_bringup.scripting import set_parameters

    [result] = set_parameters(node, "/trms_simulator", {"paused": False}, executor=executor)
    if not result.successful:
        raise RuntimeError(f"the simulator refused to start: {result.reason}")


def wait_for_recorder(graph: Graph, executor: Any, deadline: float, what: str, label: str = "recorder") -> None:
    """Spin until the recorder node has closed its bag and its process (``label``) exited, at the experiment's end."""
    while graph.procs[label].poll() is None:
        executor.spin_once(timeout_sec=0.05)
        graph.check_alive()
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what}: the recorder did not finish in time; logs in {graph.run_dir}")
    graph.check_alive()


def release_when_recorded(graph: Graph, node: Any, executor: Any, topics: dict[str, int], deadline: float,
                          label: str = "recorder", grace_s: float = RELEASE_GRACE_S) -> None:
    """Unpause the simulator once the recorder node has a message of every topic and sees its publishers.

    ``topics`` maps each topic to its number of publishers (two controllers share the command topic);
    ``label`` is the recorder's process (a container's, when composed); ``grace_s``, the time left
    for matching to settle after the last discovery (nodes of one process match at once).

    While paused, the simulator publishes its held state again every 0.2 s and every node answers
    it, so each topic carries messages stamped t = 0 until the recorder has them all; only then
    does plant time start. (DDS discovery of a new process takes up to seconds on a loaded machine.)
    """
    def missing() -> list[str]:
        text = graph.log_text(label)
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
    settle = time.monotonic() + grace_s  # matching follows discovery within milliseconds
    while time.monotonic() < settle:
        executor.spin_once(timeout_sec=0.05)
    _unpause(node, executor)


def recorder_spec(bag: Path, *, storage: str, stop_at_s: float, metadata: dict) -> NodeSpec:
    """The recorder node (label ``recorder``) for a bag that ends at plant time ``stop_at_s``."""
    return NodeSpec(RECORDER, "recorder", {"bag_path": str(bag), "storage": storage, "stop_at_s": float(stop_at_s), **metadata})


def wait_for_subscribers(graph: Graph, node: Any, executor: Any, topics: tuple[str, ...], deadline: float) -> None:
    """Spin ``node`` until the recorder subscribes to every topic of ``topics``.

    ``node`` must not subscribe to those topics itself (its own subscription would count), except
    ``/trms/state``, for which two subscribers are awaited.
    """
    def subscribed() -> bool:
        return all(node.count_subscribers(t) >= (2 if t == "/trms/state" else 1) for t in topics)

    _spin_until(subscribed, graph, executor, deadline, "the recorder did not subscribe")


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
