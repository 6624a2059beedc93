"""trms faults: faults injected into a running loop, survived and counted.

    trms faults [--out faults] [--quick]

Every scenario runs real processes over DDS and UDP on a private domain and measures what a user
would ask about: how far the loop got from its set-point, how long until the rotors were at 0 V,
what data was lost.

- **link faults**: the hardware bridge drives the rig emulator (yaw locked, pitch held at 0.2 rad by
  a FOPID) through :mod:`trms_sim.udp_proxy`, which drops 1-20 %, delays 10-150 ms or reorders 5 % of
  the datagrams in both directions; RMS and largest pitch error over the run's second half, the
  measurements the bridge counted lost, the loop delay the gateway measured against the loop's delay
  margin, and when the controller warned (past the margin) or rested the rotors (past its limit);
- **gateway killed** (SIGKILL mid-run): the time until the bridge reports the silence;
- **bridge killed** (SIGKILL mid-run): the time until the emulator's own watchdog puts the rotors at rest;
- **controller killed** (SIGKILL mid-run, simulator in real time): the time until the plant's state
  shows 0 V on the main rotor (``command_timeout_s`` = 0.5 s);
- **recorder at 1 kHz**: a publisher sends 1000 stamped states per second for ``--recorder-s`` s to
  the recorder node; how many reached the bag.

Writes ``faults.json`` and ``faults.md`` (the README's table). Each scenario takes ``domain_id``
(default: a random private one), so a test can keep it apart from the tests beside it.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from trms_bringup.launch import Graph, NodeSpec, isolated_env

__all__ = ["link_fault", "gateway_killed", "bridge_killed", "controller_killed", "recorder_1khz", "main"]

BRIDGE = "trms_sim.nodes.bridge"
CONTROLLER = "trms_control.nodes.controller"
SIMULATOR = "trms_sim.nodes.simulator"
PITCH = {"axis": "pitch", "mode": "fopid", "kp": 9.0, "ki": 2.3, "kd": 8.5, "lambda": 1.0, "mu": 1.2, "initial_setpoint": 0.2,
         "derivative_on_measurement": True}
SETPOINT = 0.2


class _Client:
    """A node of the study on the run's domain, recording the plant's states (monotonic time of arrival, pitch,
    u_main, the simulator's stamp in system time s)."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from trms_interfaces.msg import ControllerStatus, PlantState
        from trms_sim.nodes.executor import LeanExecutor

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("trms_fault_study", context=self.ctx)
        self.executor = LeanExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.rows: list[tuple[float, float, float, float]] = []
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(
            PlantState, "trms/state",
            lambda m: self.rows.append((time.monotonic(), m.pitch, m.u_main,
                                        m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)), qos)
        # the pitch controller's word on the link: (wall time, loop delay s, delay margin s, warning, resting)
        self.status: list[tuple[float, float, float, str, bool]] = []
        self.node.create_subscription(
            ControllerStatus, "trms/controller/pitch/status",
            lambda m: self.status.append((time.monotonic(), m.loop_delay_s, m.delay_margin_s, m.warning,
                                          not m.active and "delay" in m.reason)), qos)

    def spin(self, seconds: float, until: Any = None) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until and until()):
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def _spawn(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", *args], stdout=log.open("w"), stderr=subprocess.STDOUT, text=True)


def _wait_line(log: Path, pattern: str, timeout_s: float = 30.0) -> re.Match:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        m = re.search(pattern, log.read_text(errors="replace"))
        if m:
            return m
        time.sleep(0.05)
    raise TimeoutError(f"{log.name}: no line matching {pattern!r} within {timeout_s:g} s")


def _rig(folder: Path, graph: Graph, proxy_args: list[str] | None) -> tuple[subprocess.Popen, subprocess.Popen | None, int]:
    """The emulator (and the proxy in front of it); returns them and the port the bridge must use."""
    emu = _spawn(["trms_sim.emulator", "--port", "0", "--lock-yaw"], folder / "emulator.log")
    port = int(_wait_line(folder / "emulator.log", r"listening on [\d.]+:(\d+)").group(1))
    proxy = None
    if proxy_args is not None:
        proxy = _spawn(["trms_sim.udp_proxy", "--to", f"127.0.0.1:{port}", *proxy_args], folder / "proxy.log")
        port = int(_wait_line(folder / "proxy.log", r"proxy on [\d.]+:(\d+)").group(1))
    return emu, proxy, port


def _stop(*procs: subprocess.Popen | None) -> None:
    for p in procs:
        if p is not None and p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        if p is not None:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


def link_fault(folder: Path, label: str, proxy_args: list[str], duration_s: float = 16.0, domain_id: int | None = None) -> dict[str, Any]:
    """The pitch loop through a faulty link; errors over the second half, lost measurements."""
    folder.mkdir(parents=True, exist_ok=True)
    env = isolated_env(domain_id)
    graph = Graph(folder / "logs", env)
    client = _Client(int(env["ROS_DOMAIN_ID"]))
    emu = proxy = None
    try:
        emu, proxy, port = _rig(folder, graph, proxy_args)
        graph.start_composed("rig", [NodeSpec(BRIDGE, "bridge", {"rig_port": port}),
                                     NodeSpec(CONTROLLER, "pitch", PITCH, "trms_pitch_controller")])
        client.spin(30.0, until=lambda: len(client.rows) > 10)
        t0 = time.monotonic()
        client.spin(duration_s)
        graph.stop()
    finally:
        _stop(proxy, emu)
        client.close()
    rows = np.array(client.rows)
    half = rows[rows[:, 0] > t0 + duration_s / 2]
    err = half[:, 1] - SETPOINT
    status = client.status
    start = min(rows[0, 0], status[0][0]) if status else rows[0, 0]  # the loop's first message: faulty from there on
    warned = next((w for w, _, _, text, rest in status if text or rest), None)
    rested = next((w for w, _, _, _, rest in status if rest), None)
    delays = np.array([d for _, d, _, _, _ in status if math.isfinite(d)])
    margin = next((m for _, _, m, _, _ in reversed(status) if math.isfinite(m)), math.nan)
    log = graph.log_text("rig")
    m = re.search(r"bridge stopped: (\d+) measurements, (-?\d+) lost, \d+ bad datagrams, (\d+) late", log)
    proxy_line = (folder / "proxy.log").read_text().strip().splitlines()[-1] if proxy is not None else ""
    return {"fault": label, "injected": " ".join(proxy_args) or "none", "rms_error_rad": float(np.sqrt(np.mean(err ** 2))),
            "max_error_rad": float(np.max(np.abs(err))), "measurements": int(m.group(1)) if m else 0,
            "lost_measurements": int(m.group(2)) if m else -1, "late_measurements": int(m.group(3)) if m else -1, "proxy": proxy_line,
            "loop_delay_median_s": float(np.median(delays)) if delays.size else math.nan, "delay_margin_s": margin,
            "warned_after_s": None if warned is None else warned - start, "rested_after_s": None if rested is None else rested - start}


def gateway_killed(folder: Path, at_s: float = 6.0, domain_id: int | None = None) -> dict[str, Any]:
    """SIGKILL the emulator mid-run; the time until the bridge says the gateway is silent."""
    folder.mkdir(parents=True, exist_ok=True)
    env = isolated_env(domain_id)
    graph = Graph(folder / "logs", env)
    emu, _, port = _rig(folder, graph, None)
    try:
        graph.start(NodeSpec(BRIDGE, "bridge", {"rig_port": port, "measurement_timeout_s": 0.5}))
        graph.wait_for_log("bridge", "bridging to the rig's gateway", 60)
        time.sleep(at_s)
        emu.kill()
        killed = time.monotonic()
        graph.wait_for_log("bridge", "no measurement from the gateway", 30)
        reported = time.monotonic() - killed
        alive = graph.procs["bridge"].poll() is None
    finally:
        graph.stop()
        _stop(emu)
    return {"fault": "gateway killed mid-run (SIGKILL)", "injected": f"at {at_s:g} s", "time_to_report_s": reported,
            "bridge_kept_running": alive}


def bridge_killed(folder: Path, at_s: float = 6.0, domain_id: int | None = None) -> dict[str, Any]:
    """SIGKILL the bridge while it drives the emulator; the time until the emulator's watchdog rests the rotors."""
    folder.mkdir(parents=True, exist_ok=True)
    env = isolated_env(domain_id)
    graph = Graph(folder / "logs", env)
    emu, _, port = _rig(folder, graph, None)
    try:
        graph.start_composed("rig", [NodeSpec(BRIDGE, "bridge", {"rig_port": port}),
                                     NodeSpec(CONTROLLER, "pitch", PITCH, "trms_pitch_controller")])
        graph.wait_for_log("rig", "bridging to the rig's gateway", 60)
        time.sleep(at_s)
        graph.procs["rig"].kill()
        killed = time.monotonic()
        _wait_line(folder / "emulator.log", r"watchdog: no command", 30)
        rest = time.monotonic() - killed
    finally:
        graph.stop()
        _stop(emu)
    return {"fault": "bridge killed mid-run (SIGKILL)", "injected": f"at {at_s:g} s", "time_to_0V_s": rest}


def controller_killed(folder: Path, at_s: float = 6.0, domain_id: int | None = None) -> dict[str, Any]:
    """SIGKILL the pitch controller while the simulator runs in real time; the time until the state shows 0 V."""
    folder.mkdir(parents=True, exist_ok=True)
    env = isolated_env(domain_id)
    graph = Graph(folder / "logs", env)
    client = _Client(int(env["ROS_DOMAIN_ID"]))
    try:
        graph.start(NodeSpec(SIMULATOR, "simulator", {"clock_mode": "real_time", "lockstep_channels": ["main"],
                                                      "command_timeout_s": 0.5}))
        graph.start(NodeSpec(CONTROLLER, "pitch", PITCH, "trms_pitch_controller"))
        client.spin(60.0, until=lambda: len(client.rows) > 10 and abs(client.rows[-1][2]) > 0.05)
        client.spin(at_s)
        graph.procs["pitch"].kill()
        killed, killed_wall = time.monotonic(), time.time()
        client.spin(10.0, until=lambda: client.rows[-1][0] > killed and client.rows[-1][2] == 0.0)
        # the simulator's own stamp of its first 0 V state (system time, this host): what the rotor saw, without
        # the time this client took to receive it, which a loaded machine can stretch to seconds
        first = next(((t, stamp) for t, _, u, stamp in client.rows if t > killed and u == 0.0), None)
        zero = first[1] - killed_wall if first else float("nan")
        arrival = first[0] - killed if first else float("nan")
        alive = graph.procs["simulator"].poll() is None
    finally:
        graph.stop()
        client.close()
    return {"fault": "controller killed mid-run (SIGKILL), simulator in real time", "injected": f"at {at_s:g} s",
            "time_to_0V_s": zero, "seen_by_client_after_s": arrival, "simulator_kept_running": alive}


def recorder_1khz(folder: Path, seconds: float = 60.0, domain_id: int | None = None) -> dict[str, Any]:
    """1000 stamped states a second to the recorder node; how many reached the bag."""
    import rclpy

    from trms_bringup.closed_loop import recorder_spec
    from trms_identification.bag import read_topics
    from trms_interfaces.msg import PlantState
    from trms_sim.nodes.runtime import publisher_qos, stamp_from_seconds

    folder.mkdir(parents=True, exist_ok=True)
    env = isolated_env(domain_id)
    graph = Graph(folder / "logs", env)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("trms_fault_publisher", context=ctx)
    pub = node.create_publisher(PlantState, "/trms/state", publisher_qos())
    bag = folder / "bag"
    try:
        spec = recorder_spec(bag, storage="mcap", stop_at_s=0.0, metadata={})
        spec.parameters["topics"] = ["/trms/state"]
        graph.start(spec)
        end = time.monotonic() + 60
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            time.sleep(0.05)
        msg = PlantState()
        n = int(seconds * 1000)
        start = time.monotonic()
        for k in range(n):  # 1 kHz, paced by the wall clock
            while time.monotonic() < start + k * 1e-3:
                pass
            msg.header.stamp = stamp_from_seconds(k * 1e-3)
            msg.pitch = float(k)
            pub.publish(msg)
        rate = n / (time.monotonic() - start)
        time.sleep(2.0)
        graph.stop()
    finally:
        node.destroy_node()
        ctx.try_shutdown()
    got = read_topics(bag, ["/trms/state"])["/trms/state"]
    return {"fault": "recorder fed 1 kHz states", "injected": f"{n} states in {seconds:g} s ({rate:.0f} Hz achieved)",
            "published": n, "recorded": int(got["t"].size), "lost": int(n - np.unique(got["pitch"]).size)}


def format_table(rows: list[dict[str, Any]]) -> str:
    """The README's fault table."""
    out = ["| fault | injected | what the loop did | data lost |", "|---|---|---|---|"]
    for r in rows:
        if "rms_error_rad" in r:
            did = f"pitch error RMS {r['rms_error_rad'] * 1e3:.1f} mrad, largest {r['max_error_rad'] * 1e3:.1f} mrad (set-point 0.2 rad)"
            if math.isfinite(r.get("loop_delay_median_s", math.nan)):
                did += f"; loop delay {r['loop_delay_median_s'] * 1e3:.0f} ms (margin {r['delay_margin_s'] * 1e3:.0f} ms)"
            if r.get("rested_after_s") is not None:
                did += f"; rotors rested {r['rested_after_s']:.2f} s after the loop started (past the 250 ms limit)"
            elif r.get("warned_after_s") is not None:
                did += f"; the controller warned {r['warned_after_s']:.2f} s after the loop started"
            lost = f"{r['lost_measurements']} of {r['measurements'] + r['lost_measurements']} measurements"
            if r["late_measurements"]:
                lost += f" ({r['late_measurements']} more came late and were not published)"
        elif "time_to_report_s" in r:
            did = f"bridge reported the silence after {r['time_to_report_s']:.2f} s, kept running: {r['bridge_kept_running']}"
            lost = "the rest of the run (no gateway)"
        elif "time_to_0V_s" in r:
            tail = (f", simulator kept running: {r['simulator_kept_running']}" if "simulator_kept_running" in r
                    else " (the emulator's watchdog)")
            if "seen_by_client_after_s" in r:  # the simulator's own stamp; the client's arrival beside it
                tail = f" (the simulator's stamp; seen by the study's client after {r['seen_by_client_after_s']:.2f} s)" + tail
            did = f"rotors at 0 V after {r['time_to_0V_s']:.2f} s" + tail
            lost = "-"
        else:
            did = f"{r['recorded']} of {r['published']} recorded"
            lost = f"{r['lost']} states"
        out.append(f"| {r['fault']} | {r['injected']} | {did} | {lost} |")
    return "\n".join(out)


def main(argv: list[str] | None = None, prog: str = "trms faults") -> int:
    """Entry point of ``trms faults``."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("faults"))
    ap.add_argument("--recorder-s", type=float, default=60.0, help="seconds of the 1 kHz recorder run (default 60)")
    ap.add_argument("--quick", action="store_true", help="fewer link levels and a 10 s recorder run")
    args = ap.parse_args(argv)
    links = [("link: none", []), ("link: loss", ["--drop", "0.01"]), ("link: loss", ["--drop", "0.05"]),
             ("link: loss", ["--drop", "0.2"]), ("link: delay", ["--delay-ms", "10", "--jitter-ms", "5"]),
             ("link: delay", ["--delay-ms", "50", "--jitter-ms", "5"]), ("link: delay", ["--delay-ms", "150", "--jitter-ms", "5"]),
             ("link: reorder", ["--reorder", "0.05"])]
    if args.quick:
        links = [links[0], links[3], links[5], links[6]]
    from tqdm import tqdm

    rows = []
    steps = [(f"link {i}", lambda i=i, lab=lab, a=a: link_fault(args.out / f"link{i}", lab, [*a, "--seed", "1"]))
             for i, (lab, a) in enumerate(links)]
    steps += [("gateway", lambda: gateway_killed(args.out / "gateway")), ("bridge", lambda: bridge_killed(args.out / "bridge")),
              ("controller", lambda: controller_killed(args.out / "controller")),
              ("recorder", lambda: recorder_1khz(args.out / "recorder", 10.0 if args.quick else args.recorder_s))]
    for _, run in tqdm(steps, desc="faults", unit="run"):
        rows.append(run())
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "faults.json").write_text(json.dumps(rows, indent=1))
    table = format_table(rows)
    (args.out / "faults.md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
