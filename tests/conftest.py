"""Fixtures for tests that start nodes: a DDS domain per test, and an in-process rclpy client."""

from __future__ import annotations

import os
import random
import time
from collections.abc import Callable
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
DOMAINS_PER_WORKER = 25  # xdist workers gw0..gw3 get 1-25, 26-50, 51-75, 76-100


@pytest.fixture
def domain_id(request) -> int:
    """A ROS domain of this test's own: a random one in the xdist worker's slice of 1-100."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int(worker[2:]) if worker.startswith("gw") else 0
    lo = 1 + (index % 4) * DOMAINS_PER_WORKER
    return random.SystemRandom().randint(lo, lo + DOMAINS_PER_WORKER - 1)


class RosClient:
    """A test node in its own rclpy context on the test's domain, with a spin-until helper."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("trms_test_client", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float, what: str = "condition") -> None:
        """Spin until ``predicate()`` holds; fail the test naming ``what`` after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout_s:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def ros(domain_id):
    client = RosClient(domain_id)
    yield client
    client.close()


@pytest.fixture
def graph(domain_id, tmp_path: Path):
    """Processes started by the test, on the test's domain; all stopped at the end."""
    from trms_bringup.launch import Graph, isolated_env

    g = Graph(tmp_path / "logs", isolated_env(domain_id))
    yield g
    g.stop()
