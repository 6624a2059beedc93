"""trms param: a running node's parameters from the command line, as ros2 param does.

    trms param list /trms_pitch_controller
    trms param get /trms_pitch_controller kp
    trms param set /trms_pitch_controller kp 2.0
    trms param describe /trms_pitch_controller kp
    trms param dump /trms_pitch_controller > pitch.yaml
    trms param load /trms_pitch_controller pitch.yaml

The same services (``<node>/list_parameters``, ``get_parameters``, ``set_parameters``,
``describe_parameters``) and the same YAML as ``ros2 param``, on the caller's ROS domain, so either
works on any node. A value is read as YAML (``2.0``, ``true``, ``[main, tail]``) and checked against
the parameter's declared type (``describe``) before it is sent; an integer for a double is sent as
that double. A node's refusal is printed with its reason and exits 1; an unknown parameter is refused
with the node's list; a node that does not answer within ``--timeout`` is reported as not running.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

__all__ = ["main"]

TYPE_NAMES = {0: "not set", 1: "bool", 2: "integer", 3: "double", 4: "string", 5: "byte_array", 6: "bool_array", 7: "integer_array",
              8: "double_array", 9: "string_array"}
GET_LABELS = {1: "Boolean", 2: "Integer", 3: "Double", 4: "String", 5: "Byte values", 6: "Boolean values", 7: "Integer values",
              8: "Double values", 9: "String values"}


class ParamError(RuntimeError):
    """A refusal, an unknown name, a wrong type or a node that does not answer; exit status in ``code``."""

    def __init__(self, message: str, code: int = 1) -> None:
        super().__init__(message)
        self.code = code


class _Client:
    """A node of our own that calls the parameter services of ``target``."""

    def __init__(self, target: str, timeout_s: float) -> None:
        import rclpy

        from trms_sim.nodes.executor import LeanExecutor

        self.target = "/" + target.lstrip("/")
        self.timeout_s = timeout_s
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("trms_param_client", context=self.ctx)
        self.executor = LeanExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()

    def call(self, srv: Any, name: str, request: Any) -> Any:
        from trms_bringup.scripting import call_service

        try:
            return call_service(self.node, srv, f"{self.target}/{name}", request, self.timeout_s, self.executor)
        except TimeoutError:
            known = _graph_nodes()
            hint = "" if self.target.lstrip("/") in known else f" (the graph's nodes: {', '.join('/' + n for n in known)})"
            raise ParamError(f"node {self.target} is not running: no answer from {self.target}/{name} "
                             f"within {self.timeout_s:g} s{hint}") from None

    def names(self) -> list[str]:
        from rcl_interfaces.srv import ListParameters

        return sorted(self.call(ListParameters, "list_parameters", ListParameters.Request()).result.names)

    def describe(self, names: list[str]) -> list[Any]:
        from rcl_interfaces.srv import DescribeParameters

        return list(self.call(DescribeParameters, "describe_parameters", DescribeParameters.Request(names=names)).descriptors)

    def get(self, names: list[str]) -> list[Any]:
        from rcl_interfaces.srv import GetParameters

        return list(self.call(GetParameters, "get_parameters", GetParameters.Request(names=names)).values)

    def set(self, values: dict[str, Any]) -> list[Any]:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return list(self.call(SetParameters, "set_parameters", req).results)

    def known(self, name: str) -> None:
        """ParamError listing the node's parameters if it has no ``name``."""
        names = self.names()
        if name not in names:
            raise ParamError(f"node {self.target} has no parameter {name!r}; its parameters are {', '.join(names)}")


def _graph_nodes() -> list[str]:
    from trms_bringup.graph import GraphError, load_description

    try:
        return [n.name for n in load_description().nodes.values()]
    except GraphError:
        return []


def _python(value_msg: Any) -> Any:
    from rclpy.parameter import parameter_value_to_python

    v = parameter_value_to_python(value_msg)
    return list(v) if isinstance(v, tuple | list) or type(v).__name__ == "array" else v


def _as_type(name: str, value: Any, type_code: int) -> Any:
    """``value`` as declared type ``type_code``; ParamError (before anything is sent) when it is not one."""
    want = TYPE_NAMES.get(type_code, str(type_code))
    ok = {
        1: isinstance(value, bool),
        2: isinstance(value, int) and not isinstance(value, bool),
        3: isinstance(value, int | float) and not isinstance(value, bool),
        4: isinstance(value, str),
        6: isinstance(value, list) and all(isinstance(v, bool) for v in value),
        7: isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in value),
        8: isinstance(value, list) and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value),
        9: isinstance(value, list) and all(isinstance(v, str) for v in value),
    }.get(type_code, True)
    if not ok:
        raise ParamError(f"parameter {name!r} is {want}; {value!r} is not (nothing was sent)", code=2)
    if type_code == 3:
        return float(value)
    if type_code == 8:
        return [float(v) for v in value]
    return value


def _parse_value(text: str) -> Any:
    try:
        return yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError as exc:
        raise ParamError(f"value {text!r} is not YAML ({exc})", code=2) from None


def _set(client: _Client, values: dict[str, Any]) -> list[str]:
    """Check every name and type, then set; the failures' lines (empty when every value was taken)."""
    names = client.names()
    unknown = [k for k in values if k not in names]
    if unknown:
        raise ParamError(f"node {client.target} has no parameter {', '.join(map(repr, unknown))}; its parameters are {', '.join(names)}")
    descriptors = client.describe(list(values))
    typed = {k: _as_type(k, v, int(d.type)) for (k, v), d in zip(values.items(), descriptors)}
    failures = []
    for (k, _), r in zip(typed.items(), client.set(typed)):
        if not r.successful:
            failures.append(f"{k}: {r.reason or 'refused'}")
    return failures


def run(args: argparse.Namespace, out: Any = sys.stdout) -> int:
    """Carry out one ``trms param`` command; the exit status."""
    client = _Client(args.node, args.timeout)
    try:
        if args.command == "list":
            for n in client.names():
                print(f"  {n}", file=out)
        elif args.command == "get":
            client.known(args.name)
            [v] = client.get([args.name])
            print(f"{GET_LABELS.get(int(v.type), 'Value')} value is: {_python(v)}", file=out)
        elif args.command == "describe":
            client.known(args.name)
            [d] = client.describe([args.name])
            lines = [f"Parameter name: {d.name}", f"  Type: {TYPE_NAMES.get(int(d.type), d.type)}"]
            if d.description:
                lines.append(f"  Description: {d.description}")
            lines.append("  Constraints:")
            if d.read_only:
                lines.append("    Read only: true")
            for r in list(d.floating_point_range) + list(d.integer_range):
                lines += [f"    Min value: {r.from_value}", f"    Max value: {r.to_value}"]
                if r.step:
                    lines.append(f"    Step: {r.step}")
            print("\n".join(lines), file=out)
        elif args.command == "set":
            failures = _set(client, {args.name: _parse_value(args.value)})
            if failures:
                print(f"Setting parameter failed: {failures[0].split(': ', 1)[1]}", file=sys.stderr)
                return 1
            print("Set parameter successful", file=out)
        elif args.command == "dump":
            names = client.names()
            values = {n: _python(v) for n, v in zip(names, client.get(names))}
            print(yaml.safe_dump({client.target: {"ros__parameters": values}}, sort_keys=True), end="", file=out)
        elif args.command == "load":
            values = _load_file(Path(args.name), client.target)
            failures = _set(client, values)
            for f in failures:
                print(f"Setting parameter failed: {f}", file=sys.stderr)
            for k in values:
                if not any(f.startswith(f"{k}: ") for f in failures):
                    print(f"Set parameter {k} successful", file=out)
            return 1 if failures else 0
    except ParamError as exc:
        print(f"trms param: {exc}", file=sys.stderr)
        return exc.code
    finally:
        client.close()
    return 0


def _load_file(path: Path, target: str) -> dict[str, Any]:
    """The parameters a ROS 2 parameter file gives ``target`` (its section, or ``/**``)."""
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ParamError(f"{path}: cannot read the parameter file ({exc})", code=2) from None
    values: dict[str, Any] = {}
    for key in ("/**", target.lstrip("/"), target):
        section = raw.get(key) if isinstance(raw, dict) else None
        if isinstance(section, dict):
            values.update(section.get("ros__parameters") or {})
    if not values:
        raise ParamError(f"{path}: no parameters for {target} (expected '{target}: {{ros__parameters: ...}}' or '/**:')", code=2)
    return values


def main(argv: list[str] | None = None, prog: str = "trms param") -> int:
    """Entry point of ``trms param``."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the node's answer (default 5)")
    sub = ap.add_subparsers(dest="command", required=True)
    for cmd, extra in (("list", []), ("get", ["name"]), ("set", ["name", "value"]), ("describe", ["name"]), ("dump", []),
                       ("load", ["name"])):
        p = sub.add_parser(cmd)
        p.add_argument("node", help="node name, e.g. /trms_pitch_controller")
        for e in extra:
            p.add_argument(e, help={"name": "parameter name (load: the YAML file)", "value": "the value, as YAML"}[e])
    args = ap.parse_args(argv)
    return run(args)


if __name__ == "__main__":
    raise SystemExit(main())
