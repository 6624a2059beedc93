"""The graph description (``trms_bringup/data/graph.yaml``) and what one configuration of it starts.

Plain Python (no rclpy): reads the description, checks it, resolves a configuration with the
user's ``--set NODE.PARAM=VALUE`` overrides into the nodes and processes to start, each node with
its parameter files (ROS 2 format, later ones override earlier ones), and writes the launch files
for a full ROS 2 install from the same description. Names and types are checked against the
nodes' generated declarations (:mod:`trms_bringup.interfaces`), so a typo is refused with the list
of valid names before anything starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

__all__ = ["GraphError", "NodeDecl", "ProcessDecl", "Configuration", "Description", "PlannedNode", "Plan",
           "DESCRIPTION_FILE", "PARAMS_DIR", "LAUNCH_DIR", "load_description", "parse_set", "check_value", "resolve",
           "launch_file_text", "write_launch_files"]

DATA = Path(str(resources.files("trms_bringup") / "data"))
DESCRIPTION_FILE = DATA / "graph.yaml"
PARAMS_DIR = DATA / "params"
LAUNCH_DIR = Path(str(resources.files("trms_bringup"))).parent / "launch"  # trms_bringup/launch in the source tree


class GraphError(ValueError):
    """A description, configuration, node, parameter or value that cannot be used; the message says which and lists the valid ones."""


@dataclass(frozen=True)
class NodeDecl:
    """One node the graph can run."""

    key: str
    name: str
    package: str
    executable: str
    module: str
    description: str = ""


@dataclass(frozen=True)
class ProcessDecl:
    """A program of the graph that is not a ROS node (the rig emulator)."""

    key: str
    executable: str
    module: str
    args: tuple[str, ...] = ()
    ready: str = ""
    description: str = ""


@dataclass(frozen=True)
class Configuration:
    """Which nodes run (with their parameter files), composed or not, and what must be given."""

    name: str
    description: str
    nodes: dict[str, tuple[str, ...]]
    composed: bool = False
    processes: tuple[str, ...] = ()
    required: tuple[str, ...] = ()


@dataclass(frozen=True)
class Description:
    """The whole graph description."""

    nodes: dict[str, NodeDecl]
    processes: dict[str, ProcessDecl]
    configurations: dict[str, Configuration]
    source: Path

    def node_by_name(self, name: str) -> NodeDecl:
        """The node called ``name`` (with or without the leading slash); GraphError lists the names."""
        bare = name.lstrip("/")
        for n in self.nodes.values():
            if n.name == bare:
                return n
        raise GraphError(f"unknown node {name!r}; the graph's nodes are {', '.join('/' + n.name for n in self.nodes.values())}")

    def configuration(self, name: str) -> Configuration:
        """The configuration ``name``; GraphError lists the valid ones."""
        if name not in self.configurations:
            raise GraphError(f"unknown configuration {name!r}; one of {', '.join(self.configurations)}")
        return self.configurations[name]


@dataclass
class PlannedNode:
    """A node as one run starts it."""

    decl: NodeDecl
    params_files: list[Path]
    overrides: dict[str, Any] = field(default_factory=dict)

    def parameters(self) -> dict[str, Any]:
        """The node's parameters from its files and overrides (what it will see at start-up)."""
        values: dict[str, Any] = {}
        for f in self.params_files:
            values.update(params_in_file(f, self.decl.name))
        values.update(self.overrides)
        return values


@dataclass
class Plan:
    """What one run of a configuration starts."""

    configuration: Configuration
    nodes: list[PlannedNode]
    processes: list[tuple[ProcessDecl, list[str]]]
    composed: bool


def _need(mapping: Any, key: str, where: str, kind: type = str) -> Any:
    if not isinstance(mapping, dict) or key not in mapping or not isinstance(mapping[key], kind):
        raise GraphError(f"{where}: needs '{key}' ({kind.__name__})")
    return mapping[key]


def load_description(path: Path | None = None) -> Description:
    """Read and check the description: every configuration names known nodes and parameter files that exist."""
    path = Path(path or DESCRIPTION_FILE)
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise GraphError(f"{path}: cannot read the graph description ({exc})") from None
    nodes = {}
    for key, n in _need(raw, "nodes", str(path), dict).items():
        where = f"{path}: nodes.{key}"
        nodes[key] = NodeDecl(key, _need(n, "name", where), _need(n, "package", where), _need(n, "executable", where),
                              _need(n, "module", where), str(n.get("description", "")))
    processes = {}
    for key, p in (raw.get("processes") or {}).items():
        where = f"{path}: processes.{key}"
        processes[key] = ProcessDecl(key, _need(p, "executable", where), _need(p, "module", where),
                                     tuple(str(a) for a in p.get("args", [])), str(p.get("ready", "")), str(p.get("description", "")))
    configs = {}
    for name, c in _need(raw, "configurations", str(path), dict).items():
        where = f"{path}: configurations.{name}"
        cnodes = {}
        for key, files in _need(c, "nodes", where, dict).items():
            if key not in nodes:
                raise GraphError(f"{where}: unknown node {key!r}; one of {', '.join(nodes)}")
            for f in files:
                if not (PARAMS_DIR / f).is_file():
                    raise GraphError(f"{where}.{key}: parameter file {PARAMS_DIR / f} does not exist")
            cnodes[key] = tuple(files)
        for pkey in c.get("processes", []):
            if pkey not in processes:
                raise GraphError(f"{where}: unknown process {pkey!r}; one of {', '.join(processes) or 'none'}")
        configs[name] = Configuration(name, str(c.get("description", "")), cnodes, bool(c.get("composed", False)),
                                      tuple(c.get("processes", [])), tuple(c.get("required", [])))
    return Description(nodes, processes, configs, path)


def params_in_file(path: Path, node_name: str) -> dict[str, Any]:
    """The parameters a ROS 2 parameter file gives node ``node_name`` (its own section over ``/**``)."""
    try:
        raw = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise GraphError(f"{path}: cannot read the parameter file ({exc})") from None
    values: dict[str, Any] = {}
    for key in ("/**", node_name, "/" + node_name):
        section = raw.get(key)
        if isinstance(section, dict):
            values.update(section.get("ros__parameters") or {})
    return values


def parse_set(text: str) -> tuple[str, str, Any]:
    """``NODE.PARAM=VALUE`` -> (node, param, value); the value is read as YAML, as ``ros2 param set`` does."""
    target, sep, value = text.partition("=")
    node, dot, param = target.rpartition(".")
    if not sep or not dot or not node or not param:
        raise GraphError(f"--set {text!r}: expected NODE.PARAM=VALUE, e.g. trms_pitch_controller.kp=2.0")
    try:
        parsed = yaml.safe_load(value) if value.strip() else ""
    except yaml.YAMLError as exc:
        raise GraphError(f"--set {text!r}: the value is not YAML ({exc})") from None
    return node.lstrip("/"), param, parsed


def _type_of(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "double"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list | tuple):
        kinds = {_type_of(v) for v in value}
        if kinds <= {"integer", "double"} and "double" in kinds:
            return "double_array"
        return f"{kinds.pop()}_array" if len(kinds) == 1 else "mixed_array"
    return type(value).__name__


def check_value(node_name: str, param: str, value: Any, interfaces: dict[str, Any]) -> Any:
    """``value`` as the declared type of ``node_name``'s ``param`` (an integer for a double is taken as that double);
    GraphError names the node, the parameter and the expected type, or lists the valid names."""
    node = interfaces.get(node_name.lstrip("/"))
    if node is None:
        raise GraphError(f"unknown node /{node_name.lstrip('/')}; one of {', '.join('/' + n for n in interfaces)}")
    decl = node["parameters"].get(param)
    if decl is None:
        raise GraphError(f"/{node_name.lstrip('/')} has no parameter {param!r}; its parameters are {', '.join(node['parameters'])}")
    want, got = decl["type"], _type_of(value)
    if want == got:
        return list(value) if isinstance(value, tuple) else value
    if want == "double" and got == "integer":
        return float(value)
    if want == "double_array" and got == "integer_array":
        return [float(v) for v in value]
    if want.endswith("_array") and isinstance(value, list) and not value:
        return []
    raise GraphError(f"/{node_name.lstrip('/')} parameter {param!r} is {want}, got {value!r} ({got})")


def resolve(desc: Description, config_name: str, sets: list[str] | None = None, interfaces: dict[str, Any] | None = None,
            record: Path | None = None, processes: bool = False, live_view: int | None = None) -> Plan:
    """The nodes and processes ``config_name`` starts, with ``sets`` (``NODE.PARAM=VALUE``) applied.

    ``record``: add the recorder node writing that new bag folder. ``live_view``: add the live-view
    node on that port. ``processes``: a process per node even when the configuration composes them.
    GraphError for an unknown configuration, a node not in it, an unknown parameter, a value of the
    wrong type, or a required parameter left unset.
    """
    config = desc.configuration(config_name)
    nodes = [PlannedNode(desc.nodes[key], [PARAMS_DIR / f for f in files]) for key, files in config.nodes.items()]
    if record is not None:
        nodes.append(PlannedNode(desc.nodes["recorder"], [PARAMS_DIR / "recorder.yaml"], {"bag_path": str(record)}))
    if live_view is not None:
        nodes.append(PlannedNode(desc.nodes["live_view"], [], {"port": int(live_view)}))
    by_name = {n.decl.name: n for n in nodes}
    for text in sets or []:
        node_name, param, value = parse_set(text)
        if node_name not in by_name:
            raise GraphError(f"--set {text!r}: node /{node_name} is not in configuration {config_name!r}; "
                             f"its nodes are {', '.join('/' + n for n in by_name)}")
        if interfaces is not None:
            value = check_value(node_name, param, value, interfaces)
        by_name[node_name].overrides[param] = value
    for req in config.required:
        node_name, _, param = req.partition(".")
        if not by_name[node_name].parameters().get(param):
            raise GraphError(f"configuration {config_name!r} needs {req}: give it with --set {req}=VALUE")
    procs = []
    for pkey in config.processes:
        p = desc.processes[pkey]
        procs.append((p, [_substitute(a, by_name, pkey) for a in p.args]))
    return Plan(config, nodes, procs, config.composed and not processes)


def _substitute(arg: str, by_name: dict[str, PlannedNode], where: str) -> str:
    if not (arg.startswith("{") and arg.endswith("}")):
        return arg
    node_name, _, param = arg[1:-1].partition(".")
    if node_name not in by_name or param not in by_name[node_name].parameters():
        raise GraphError(f"process {where}: {arg} names no parameter of the configuration's nodes")
    return str(by_name[node_name].parameters()[param])


def launch_file_text(desc: Description, config_name: str) -> str:
    """A ``ros2 launch`` file (Python) of configuration ``config_name``, for a full ROS 2 install."""
    config = desc.configuration(config_name)
    lines = [
        f'"""{config_name}: {config.description}.',
        "",
        "Generated from trms_bringup/data/graph.yaml by `python -m trms_bringup.graph --launch`; do not edit.",
        f"Start: ros2 launch trms_bringup {config_name}.launch.py (this install without ros2: trms launch {config_name}).",
        '"""',
        "",
        "import os",
        "",
        "from ament_index_python.packages import get_package_share_directory",
        "from launch import LaunchDescription",
    ]
    if config.processes:
        lines.append("from launch.actions import ExecuteProcess")
    lines += [
        "from launch_ros.actions import Node",
        "",
        "",
        "def generate_launch_description():",
        '    config = os.path.join(get_package_share_directory("trms_bringup"), "config", "params")',
        "    return LaunchDescription([",
    ]
    for pkey in config.processes:
        p = desc.processes[pkey]
        by_name = {desc.nodes[k].name: PlannedNode(desc.nodes[k], [PARAMS_DIR / f for f in fs]) for k, fs in config.nodes.items()}
        args = [_substitute(a, by_name, pkey) for a in p.args]
        lines.append(f"        ExecuteProcess(name={pkey!r}, output=\"screen\",")
        lines.append(f"                       cmd={[*p.executable.split(), *args]!r}),")
    for key, files in config.nodes.items():
        n = desc.nodes[key]
        params = ", ".join(f"os.path.join(config, {f!r})" for f in files)
        lines.append(f"        Node(package={n.package!r}, executable={n.executable!r}, name={n.name!r}, output=\"screen\",")
        lines.append(f"             parameters=[{params}]),")
    lines += ["    ])", ""]
    return "\n".join(lines)


def write_launch_files(desc: Description | None = None, folder: Path | None = None) -> list[Path]:
    """Write ``<config>.launch.py`` for every configuration; the paths written."""
    desc = desc or load_description()
    folder = Path(folder or LAUNCH_DIR)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name in desc.configurations:
        path = folder / f"{name}.launch.py"
        path.write_text(launch_file_text(desc, name), encoding="utf-8")
        out.append(path)
    return out


if __name__ == "__main__":
    import sys

    if sys.argv[1:] == ["--launch"]:
        for p in write_launch_files():
            print(f"wrote {p}")
    else:
        print("usage: python -m trms_bringup.graph --launch", file=sys.stderr)
        raise SystemExit(2)
