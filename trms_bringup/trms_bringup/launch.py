"""Start TRMS nodes as separate processes on an isolated DDS domain (the index has no ros2 launch).

Each node is ``python -m <module> --ros-args --params-file <file>`` with its parameters written
in the ROS 2 parameter-file format, so the same files work with ``ros2 run`` on a full install.
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a domain of the run's own keep two runs on one
machine (a test suite beside a demo, CI beside a developer) from seeing each other.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

__all__ = ["NodeSpec", "Graph", "isolated_env", "write_params_file"]


def isolated_env(domain_id: int | None = None, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for nodes of one run: its own ROS domain (random 1-101 unless given), localhost only."""
    env = dict(os.environ if base is None else base)
    if domain_id is None:
        domain_id = random.SystemRandom().randint(1, 101)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def write_params_file(path: Path, parameters: Mapping[str, Any]) -> Path:
    """Write parameters for any node name (``/**``) in the ROS 2 parameter-file format."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": dict(parameters)}}, sort_keys=False), encoding="utf-8")
    return path


@dataclass
class NodeSpec:
    """One node to start: its Python module (with a main()), a label, and its parameters."""

    module: str
    label: str
    parameters: dict[str, Any] = field(default_factory=dict)
    node_name: str = ""  # remaps the node's name (two controllers of one kind need two names)
    params_files: list[Path] = field(default_factory=list)  # read before ``parameters`` (the graph description's files)


class Graph:
    """Processes of one run; a context manager that stops every process it started."""

    def __init__(self, run_dir: Path, env: Mapping[str, str] | None = None) -> None:
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(env) if env is not None else isolated_env()
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs: dict[str, Any] = {}

    def start(self, spec: NodeSpec) -> subprocess.Popen:
        """Start a node; its output goes to ``<run_dir>/<label>.log``."""
        params = write_params_file(self.run_dir / f"{spec.label}.params.yaml", spec.parameters)
        cmd = [sys.executable, "-m", spec.module, "--ros-args"]
        for f in [*spec.params_files, params]:
            cmd += ["--params-file", str(f)]
        if spec.node_name:
            cmd += ["-r", f"__node:={spec.node_name}"]
        return self._spawn(spec.label, cmd)

    def start_composed(self, label: str, specs: list[NodeSpec]) -> subprocess.Popen:
        """Start several nodes in one process (:mod:`trms_bringup.container`); output to ``<run_dir>/<label>.log``.

        Each node keeps its parameter file and name; :meth:`log_text` of ``label`` has all their logs.
        """
        entries = []
        for spec in specs:
            params = write_params_file(self.run_dir / f"{spec.label}.params.yaml", spec.parameters)
            entries.append({"module": spec.module, "params_files": [str(f) for f in [*spec.params_files, params]],
                            "node_name": spec.node_name})
        composition = self.run_dir / f"{label}.composition.yaml"
        composition.write_text(yaml.safe_dump({"nodes": entries}, sort_keys=False), encoding="utf-8")
        return self._spawn(label, [sys.executable, "-m", "trms_bringup.container", str(composition)])

    def _spawn(self, label: str, cmd: list[str]) -> subprocess.Popen:
        """Run ``cmd`` in a session of its own, output to ``<run_dir>/<label>.log``, known as ``label``."""
        log = open(self.run_dir / f"{label}.log", "w")
        proc = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs[label] = proc
        self._logs[label] = log
        return proc

    def log_text(self, label: str) -> str:
        """What a node has printed so far."""
        if not self._logs[label].closed:
            self._logs[label].flush()
        return (self.run_dir / f"{label}.log").read_text(errors="replace")

    def wait(self, label: str, timeout_s: float) -> int:
        """Wait for a node to exit; raise TimeoutError naming it and showing its log's end."""
        try:
            return self.procs[label].wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            tail = "\n".join(self.log_text(label).splitlines()[-20:])
            raise TimeoutError(f"node {label!r} did not finish within {timeout_s:g} s; its log ends:\n{tail}") from None

    def wait_for_log(self, label: str, text: str, timeout_s: float, poll: Any = None) -> None:
        """Wait until node ``label`` has printed ``text`` (calling ``poll()`` meanwhile, e.g. to spin a node)."""
        deadline = time.monotonic() + timeout_s
        while text not in self.log_text(label):
            self.check_alive()
            if time.monotonic() > deadline:
                tail = "\n".join(self.log_text(label).splitlines()[-20:])
                raise TimeoutError(f"node {label!r} did not print {text!r} within {timeout_s:g} s; its log ends:\n{tail}")
            if poll is not None:
                poll()
            else:
                time.sleep(0.05)

    def check_alive(self) -> None:
        """Raise RuntimeError if a node has died with an error."""
        for label, proc in self.procs.items():
            code = proc.poll()
            if code not in (None, 0):
                raise RuntimeError(f"node {label!r} exited with status {code}:\n{self.log_text(label)[-3000:]}")

    def stop(self, timeout_s: float = 10.0) -> dict[str, int | None]:
        """SIGINT every running node (rclpy shuts down cleanly), then SIGKILL what remains."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        codes: dict[str, int | None] = {}
        for label, proc in self.procs.items():
            try:
                codes[label] = proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                codes[label] = proc.wait()
        for log in self._logs.values():
            log.close()
        return codes

    def __enter__(self) -> Graph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
