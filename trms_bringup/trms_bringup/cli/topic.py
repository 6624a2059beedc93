"""trms topic: the running graph's topics from the command line, as ros2 topic does.

    trms topic list [-t]
    trms topic echo /trms/state [--once] [-n 10]
    trms topic hz /trms/state [--window 100] [--duration 5]

On the caller's ROS domain. ``echo`` and ``hz`` take the topic's type from the running graph and
work for every topic whose type is installed (the TRMS messages, rosgraph_msgs, std_msgs, ...);
they subscribe best-effort, which matches reliable and best-effort publishers alike. ``echo``
prints each message as YAML separated by ``---``; ``hz`` prints the average rate, min, max and
standard deviation of the period over the last ``--window`` messages, once a second.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import time
from collections import deque
from typing import Any

import numpy as np
import yaml

__all__ = ["message_to_dict", "discover_topics", "main"]


def message_to_dict(msg: Any) -> Any:
    """A ROS message (rclpy class) as plain Python values, fields in declaration order."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: message_to_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, list | tuple) or type(msg).__name__ in ("array", "ndarray"):
        return [message_to_dict(v) for v in msg]
    if isinstance(msg, float | np.floating):
        return float(msg)
    if isinstance(msg, bytes):
        return list(msg)
    return msg


def discover_topics(node: Any, executor: Any, max_s: float = 8.0, quiet_s: float = 1.5, min_s: float = 2.5,
                    stop: Any = lambda: False) -> dict[str, list[str]]:
    """Topic -> types in the ROS graph once discovery has settled: other nodes seen and nothing new for
    ``quiet_s`` (after at least ``min_s``), at most ``max_s``. Discovery of other processes takes a moment
    and comes piecemeal (on a loaded machine, seconds): a topic list taken too early misses most of it."""
    started = stable_since = time.monotonic()
    seen: dict[str, list[str]] = {}
    nodes: set[tuple[str, str]] = set()
    while time.monotonic() - started < max_s and not stop():
        executor.spin_once(timeout_sec=0.1)
        now = dict(node.get_topic_names_and_types())
        now_nodes = set(node.get_node_names_and_namespaces())
        if now != seen or now_nodes != nodes:
            seen, nodes, stable_since = now, now_nodes, time.monotonic()
        elif (len(nodes) > 1 and time.monotonic() - started > min_s and time.monotonic() - stable_since > quiet_s):
            break
    return seen


def _msg_class(type_name: str) -> Any:
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class _Session:
    def __init__(self) -> None:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from trms_sim.nodes.executor import LeanExecutor

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("trms_topic_client", context=self.ctx)
        self.executor = LeanExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.stop = False
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, self._on_signal)

    def _on_signal(self, _signum: int, _frame: Any) -> None:
        self.stop = True

    def topics(self) -> dict[str, list[str]]:
        return discover_topics(self.node, self.executor, stop=lambda: self.stop)

    def type_of(self, topic: str, wait_s: float = 5.0) -> str:
        deadline = time.monotonic() + wait_s
        while not self.stop:
            found = dict(self.node.get_topic_names_and_types())
            if found.get(topic):
                return found[topic][0]
            if time.monotonic() > deadline:
                names = ", ".join(sorted(found)) or "none"
                raise LookupError(f"topic {topic} is not published in the running graph (topics now: {names})")
            self.executor.spin_once(timeout_sec=0.1)
        raise LookupError("interrupted")

    def subscribe(self, topic: str, callback: Any) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        type_name = self.type_of(topic)
        try:
            cls = _msg_class(type_name)
        except (ImportError, AttributeError, ValueError):
            raise LookupError(f"topic {topic}: its type {type_name} is not installed here") from None
        self.node.create_subscription(cls, topic, callback, QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def _echo(s: _Session, args: argparse.Namespace) -> int:
    count = [0]
    limit = 1 if args.once else args.n

    def cb(msg: Any) -> None:
        if limit and count[0] >= limit:
            return
        count[0] += 1
        sys.stdout.write(yaml.safe_dump(message_to_dict(msg), sort_keys=False, default_flow_style=False) + "---\n")
        sys.stdout.flush()

    s.subscribe(args.topic, cb)
    while not s.stop and not (limit and count[0] >= limit):
        s.executor.spin_once(timeout_sec=0.1)
    return 0


def _hz(s: _Session, args: argparse.Namespace) -> int:
    arrivals: deque[float] = deque(maxlen=args.window + 1)
    first: list[float] = []

    def on_message(_m: Any) -> None:
        arrivals.append(time.monotonic())
        if not first:
            first.append(arrivals[-1])

    s.subscribe(args.topic, on_message)
    started = time.monotonic()
    next_print = started + 1.0

    def done() -> bool:  # --duration counts from the first message (a busy machine's discovery does not eat it)
        now = time.monotonic()
        return bool(args.duration) and (now - first[0] >= args.duration if first else now - started >= args.duration + 10.0)

    while not s.stop and not done():
        s.executor.spin_once(timeout_sec=0.05)
        if time.monotonic() >= next_print:
            next_print += 1.0
            if len(arrivals) < 2:
                print("no new messages", flush=True)
                continue
            d = np.diff(np.array(arrivals))
            print(f"average rate: {1.0 / d.mean():.3f}\n\tmin: {d.min():.3f}s max: {d.max():.3f}s std dev: {d.std():.5f}s "
                  f"window: {d.size + 1}", flush=True)
    return 0


def main(argv: list[str] | None = None, prog: str = "trms topic") -> int:
    """Entry point of ``trms topic``."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    ls = sub.add_parser("list", help="topics of the running graph")
    ls.add_argument("-t", "--show-types", action="store_true")
    echo = sub.add_parser("echo", help="print a topic's messages")
    echo.add_argument("topic")
    echo.add_argument("--once", action="store_true")
    echo.add_argument("-n", type=int, default=0, help="stop after this many messages (0: never)")
    hz = sub.add_parser("hz", help="a topic's rate")
    hz.add_argument("topic")
    hz.add_argument("--window", type=int, default=100)
    hz.add_argument("--duration", type=float, default=0.0,
                    help="stop after this many s from the first message (10 s more without one; 0: at Ctrl-C)")
    args = ap.parse_args(argv)
    s = _Session()
    try:
        if args.command == "list":
            for topic, types in sorted(s.topics().items()):
                print(f"{topic} [{', '.join(types)}]" if args.show_types else topic)
            return 0
        return _echo(s, args) if args.command == "echo" else _hz(s, args)
    except LookupError as exc:
        print(f"trms topic: {exc}", file=sys.stderr)
        return 1
    finally:
        s.close()


if __name__ == "__main__":
    raise SystemExit(main())
