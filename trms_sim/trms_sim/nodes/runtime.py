"""Small helpers every TRMS node uses: parameter declaration with descriptors, time stamps, main()."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from trms_sim.nodes.executor import LeanExecutor

__all__ = ["declare", "publisher_qos", "stamp_from_seconds", "seconds_from_stamp", "run_node", "ignore_interrupts", "StopRequest"]

PUBLISHER_DEPTH = 1000


def publisher_qos(depth: int = PUBLISHER_DEPTH) -> QoSProfile:
    """QoS of every TRMS data publisher: reliable, transient-local (a recorder that joins late still
    gets the last messages), and a deep history: a reliable reader loses samples only when it falls
    ``depth`` samples behind (1000: 1.4 s of a lock-step run at 7x real time), e.g. a recorder
    waiting on its disk. Volatile subscribers (the nodes, ``ros2 topic echo``) match it as well."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def declare(
    node: Node,
    name: str,
    default: Any,
    description: str,
    *,
    read_only: bool = False,
    float_range: tuple[float, float] | None = None,
    int_range: tuple[int, int] | None = None,
) -> Any:
    """Declare a parameter with a descriptor (shown by ``ros2 param describe``) and return its value."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if float_range is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(float_range[0]), to_value=float(float_range[1]))]
    if int_range is not None:
        desc.integer_range = [IntegerRange(from_value=int(int_range[0]), to_value=int(int_range[1]), step=1)]
    return node.declare_parameter(name, default, desc).value


def stamp_from_seconds(t: float) -> Time:
    """A builtin_interfaces/Time for t seconds, rounded to the nanosecond."""
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds_from_stamp(stamp: Time) -> float:
    """Seconds of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_key(stamp: Time) -> int:
    """A stamp as integer nanoseconds, for exact comparison."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ignore_interrupts() -> None:
    """From here on SIGINT does nothing: a shutdown in progress (destroying nodes, closing a bag) is
    not cut short by the KeyboardInterrupt that Python raises after rclpy's own handler has run."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class StopRequest:
    """SIGINT/SIGTERM noted, not acted on: the spin loop ends between callbacks and the nodes are destroyed
    while their context is still valid (rclpy's own handler shuts the context down under a running
    callback, so a publish fails and the nodes' last log lines cannot reach /rosout)."""

    def __init__(self) -> None:
        self.signal: int | None = None
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, self._on_signal)

    def _on_signal(self, signum: int, _frame: Any) -> None:
        self.signal = signum

    @property
    def requested(self) -> bool:
        """A stop was asked for."""
        return self.signal is not None


def init_rclpy(args: list[str] | None = None) -> StopRequest:
    """rclpy without its signal handlers, and a :class:`StopRequest` in their place."""
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return StopRequest()


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Initialise rclpy, spin the node until shutdown, clean up; exit status 1 on an error.

    A node with a ``finished`` future (an experiment) is spun until that future completes; its
    result, when an int, is the exit status. The executor is :class:`~trms_sim.nodes.executor.LeanExecutor`.
    """
    stop = init_rclpy(args)
    node = None
    status = 0
    executor = LeanExecutor()
    try:
        node = factory()
        executor.add_node(node)
        finished = getattr(node, "finished", None)
        while rclpy.ok() and not stop.requested and not (finished is not None and finished.done()):
            executor.spin_once(timeout_sec=0.5)  # returns at least every 20 ms (the executor's look at services)
        if finished is not None and finished.done():
            result = finished.result()
            status = result if isinstance(result, int) else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if not rclpy.ok():  # Ctrl-C or SIGTERM shut the context down under a running callback (a publish): a clean stop
            pass
        elif node is not None:
            node.get_logger().fatal(f"{type(exc).__name__}: {exc}")
            status = 1
        else:
            print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
            status = 1
    finally:
        ignore_interrupts()
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
