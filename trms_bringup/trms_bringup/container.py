"""A component container: several TRMS nodes in one process, on one executor.

The nodes stay separate rclpy nodes, each with its name, its parameter file and parameter services,
talking over the same DDS topics as when each is a process of its own; only the process is shared.
That is ROS 2's composition: messages between nodes of one process skip the transport (Fast DDS
delivers them in-process), and one thread runs every callback in turn, so a lock-step period costs
no context switches. ``trms_bringup.launch.Graph.start_composed`` starts one.

    python -m trms_bringup.container COMPOSITION.yaml

COMPOSITION.yaml lists the nodes: ``nodes: [{module: trms_sim.nodes.simulator, params_file: ...
(or params_files: [...]), node_name: ...}, ...]``; each module names its node class ``NODE_CLASS``. The container spins
until SIGINT/SIGTERM, or, when some nodes have a ``finished`` future (an experiment, a recorder with
``stop_at_s``), until all of those are done. A node that fails to start stops the container with
status 1 and the reason in the log.
"""

from __future__ import annotations

import gc
import importlib
import sys
from pathlib import Path
from typing import Any

import yaml

__all__ = ["load_composition", "main"]


def load_composition(path: Path) -> list[dict[str, Any]]:
    """The node entries of a composition file; ValueError names the file and the entry at fault."""
    try:
        spec = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: cannot read the composition ({exc})") from None
    nodes = spec.get("nodes") if isinstance(spec, dict) else None
    if not isinstance(nodes, list) or not nodes:
        raise ValueError(f"{path}: expected 'nodes:' with a list of {{module, params_file, node_name}}")
    for i, entry in enumerate(nodes):
        if not isinstance(entry, dict) or not isinstance(entry.get("module"), str):
            raise ValueError(f"{path}: nodes[{i}] needs a 'module' (a Python module with NODE_CLASS)")
    return nodes


def _node_args(entry: dict[str, Any]) -> list[str]:
    args = ["--ros-args"]
    files = entry.get("params_files") or ([entry["params_file"]] if entry.get("params_file") else [])
    for f in files:  # later files override earlier ones, as with ros2 run
        args += ["--params-file", str(f)]
    if entry.get("node_name"):
        args += ["-r", f"__node:={entry['node_name']}"]
    return args


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m trms_bringup.container COMPOSITION.yaml [--ros-args ...]``."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from trms_sim.nodes.executor import LeanExecutor
    from trms_sim.nodes.runtime import ignore_interrupts, init_rclpy

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0].startswith("-"):
        print("usage: python -m trms_bringup.container COMPOSITION.yaml", file=sys.stderr)
        return 2
    try:
        entries = load_composition(Path(argv[0]))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    stop = init_rclpy(argv[1:])
    executor = LeanExecutor()
    nodes: list[Any] = []
    status = 0
    try:
        for entry in entries:
            try:
                cls = importlib.import_module(entry["module"]).NODE_CLASS
                node = cls(cli_args=_node_args(entry), use_global_arguments=False)
            except Exception as exc:
                print(f"error: {entry['module']} ({entry.get('node_name') or 'default name'}) did not start: "
                      f"{type(exc).__name__}: {exc}", file=sys.stderr)
                return 1
            nodes.append(node)
            executor.add_node(node)
        gc.collect()
        gc.freeze()  # the start-up objects are for good: later collections need not scan them
        futures = [n.finished for n in nodes if getattr(n, "finished", None) is not None]
        while rclpy.ok() and not stop.requested and not (futures and all(f.done() for f in futures)):
            executor.spin_once(timeout_sec=0.5)
        for f in futures:
            result = f.result() if f.done() else 0
            status = max(status, result if isinstance(result, int) else 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if rclpy.ok():  # else Ctrl-C/SIGTERM shut the context down under a running callback: a clean stop
            print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
            status = 1
    finally:
        ignore_interrupts()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    raise SystemExit(main())
