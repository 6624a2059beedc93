"""Talk to running TRMS nodes from a script: set and get parameters as ``ros2 param`` does.

These call the standard parameter services (``/<node>/set_parameters``, ``/<node>/get_parameters``),
so they work on any ROS 2 node, and report refusals with the node's reason.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python

from trms_sim.nodes.executor import LeanExecutor

__all__ = ["set_parameters", "get_parameters", "call_service"]


def call_service(node: Node, srv_type: Any, name: str, request: Any, timeout_s: float = 10.0,
                 executor: Executor | None = None) -> Any:
    """Call a service and wait for the answer; TimeoutError when none comes.

    ``executor`` is the one spinning ``node`` (a temporary one on the node's context if None).
    """
    if executor is None:
        executor = LeanExecutor(context=node.context)
        executor.add_node(node)
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise TimeoutError(f"service {name} is not available after {timeout_s:g} s")
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        if not future.done():
            raise TimeoutError(f"service {name} did not answer within {timeout_s:g} s")
        return future.result()
    finally:
        node.destroy_client(client)


def set_parameters(node: Node, target: str, values: Mapping[str, Any], timeout_s: float = 10.0,
                   executor: Executor | None = None) -> list[SetParametersResult]:
    """Set parameters of node ``target`` (e.g. ``/trms_simulator``); one result per parameter."""
    req = SetParameters.Request()
    req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
    return list(call_service(node, SetParameters, f"{target}/set_parameters", req, timeout_s, executor).results)


def get_parameters(node: Node, target: str, names: list[str], timeout_s: float = 10.0,
                   executor: Executor | None = None) -> dict[str, Any]:
    """Values of parameters of node ``target``, as Python values."""
    req = GetParameters.Request(names=list(names))
    res = call_service(node, GetParameters, f"{target}/get_parameters", req, timeout_s, executor)
    return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}
