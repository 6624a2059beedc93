"""LeanExecutor runs what rclpy's executor runs: messages, timers, services, clients, parameters, coroutines."""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.ros


@pytest.fixture
def lean(domain_id):
    import rclpy

    from trms_sim.nodes.executor import LeanExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    ex = LeanExecutor(context=ctx)
    nodes = []

    def make(name: str):
        node = rclpy.create_node(name, context=ctx)
        ex.add_node(node)
        nodes.append(node)
        return node

    yield ex, make, ctx
    ex.shutdown()
    for n in nodes:
        n.destroy_node()
    ctx.try_shutdown()


def spin_until(ex, predicate, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        ex.spin_once(timeout_sec=0.05)


def test_messages_timers_and_entities_created_while_spinning(lean):
    from std_msgs.msg import Int32

    ex, make, _ = lean
    a, b = make("lean_a"), make("lean_b")
    got, late, ticks = [], [], []
    pub = a.create_publisher(Int32, "numbers", 10)
    b.create_subscription(Int32, "numbers", lambda m: got.append(m.data), 10)
    a.create_timer(0.01, lambda: ticks.append(1))
    spin_until(ex, lambda: pub.get_subscription_count() >= 1)
    for i in range(5):
        pub.publish(Int32(data=i))
        spin_until(ex, lambda i=i: i in got)
    assert got == [0, 1, 2, 3, 4]
    spin_until(ex, lambda: len(ticks) >= 5)
    sub = b.create_subscription(Int32, "numbers", lambda m: late.append(m.data), 10)  # after spinning began
    spin_until(ex, lambda: pub.get_subscription_count() >= 2)
    pub.publish(Int32(data=7))
    spin_until(ex, lambda: late == [7])
    b.destroy_subscription(sub)
    pub.publish(Int32(data=8))
    spin_until(ex, lambda: 8 in got)
    assert late == [7]  # a destroyed subscription hears nothing more


def test_a_service_and_a_client_on_one_executor_and_async_callbacks(lean):
    from std_msgs.msg import Int32

    from trms_interfaces.srv import ResetSim

    ex, make, _ = lean
    server, caller = make("lean_server"), make("lean_caller")
    server.create_service(ResetSim, "count", lambda req, resp: ResetSim.Response(success=len(req.initial_state) > 1,
                                                                                 message=f"{len(req.initial_state)} values"))
    client = caller.create_client(ResetSim, "count")
    spin_until(ex, client.service_is_ready)
    future = client.call_async(ResetSim.Request(initial_state=[1.0, 2.0, 3.0]))
    ex.spin_until_future_complete(future, timeout_sec=10.0)
    assert future.done() and future.result().success and future.result().message == "3 values"

    seen = []

    async def on_number(m: Int32) -> None:  # a coroutine callback that awaits a service call
        resp = await client.call_async(ResetSim.Request(initial_state=[0.0] * m.data))
        seen.append((m.data, resp.success))

    pub = caller.create_publisher(Int32, "ask", 10)
    server.create_subscription(Int32, "ask", on_number, 10)
    spin_until(ex, lambda: pub.get_subscription_count() >= 1)
    pub.publish(Int32(data=1))
    spin_until(ex, lambda: seen == [(1, False)])


def test_parameters_are_set_through_the_services_from_another_process_context(lean, ros):
    from rcl_interfaces.msg import SetParametersResult

    from trms_bringup.scripting import set_parameters

    ex, make, _ = lean
    node = make("lean_params")
    node.declare_parameter("gain", 1.0)
    node.add_on_set_parameters_callback(
        lambda ps: SetParametersResult(successful=all(p.value > 0 for p in ps), reason="gain must be positive"))
    results = {}

    def call():
        results["r"] = set_parameters(ros.node, "/lean_params", {"gain": 2.5}, executor=ros.executor)

    import threading

    t = threading.Thread(target=call)  # the caller spins its own executor; this one serves meanwhile
    t.start()
    spin_until(ex, lambda: not t.is_alive(), timeout_s=30.0)
    [ok] = results["r"]
    assert ok.successful and node.get_parameter("gain").value == 2.5
    t = threading.Thread(target=lambda: results.__setitem__("r", set_parameters(ros.node, "/lean_params", {"gain": -1.0},
                                                                                executor=ros.executor)))
    t.start()
    spin_until(ex, lambda: not t.is_alive(), timeout_s=30.0)
    [bad] = results["r"]
    assert not bad.successful and "positive" in bad.reason and node.get_parameter("gain").value == 2.5


def test_spin_ends_when_the_context_shuts_down(lean):
    ex, make, ctx = lean
    node = make("lean_stop")
    node.create_timer(0.05, ctx.shutdown)
    started = time.monotonic()
    ex.spin()  # returns once the context is down (SIGINT does the same through rclpy's handler)
    assert not ctx.ok() and time.monotonic() - started < 5.0
