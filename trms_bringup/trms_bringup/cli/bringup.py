"""trms launch CONFIG: start one configuration of the graph description, as ros2 launch would.

    trms launch sim [--set trms_pitch_controller.kp=2.0 ...] [--record run1] [--duration 30] [--processes]

The nodes run on the caller's ``ROS_DOMAIN_ID`` and discovery settings, so other shells
(``trms param``, ``trms topic``, ``trms bag``, a full ``ros2``) see them; ``--isolated`` puts them on
a private domain instead. Every line a node prints comes out prefixed with its name (and goes to
``<logs>/<name>.log``). The command waits until every node is up, then runs until Ctrl-C, SIGTERM or
the end of ``--duration`` (wall time; plant time in ``sim_lockstep``), and stops in order: the
command sources first (set-point generator, controllers, player), then 0 V to both rotors, then the
recorder (the bag is closed), then the plant (simulator, or the bridge, which sends 0 V itself),
then the other processes. A node that dies takes the graph down: the exit status is 1 and the
message names the node. Bad input (an unknown configuration, node or parameter, a wrong type, a bag
folder that exists) is refused before anything starts, with the valid choices.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, TextIO

import yaml

from trms_bringup.graph import GraphError, Plan, PlannedNode, load_description, resolve
from trms_bringup.launch import isolated_env

__all__ = ["Bringup", "BringupError", "main"]

STOP_ORDER = ("live_view", "setpoint_generator", "pitch_controller", "yaw_controller", "player", "recorder", "simulator", "bridge")
UP_TIMEOUT_S = 60.0
RUN_MARKER = "TRMS_BRINGUP_RUN"  # environment variable naming the run's log folder in each of its processes
STOP_TIMEOUT_S = 10.0


class BringupError(RuntimeError):
    """The graph could not start or a node died; the message names the node."""


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the bring-up process ends (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the ordered stop still applies
        pass


class _Process:
    """One child process: its output prefixed to our stdout, kept in a log file and in memory."""

    def __init__(self, label: str, cmd: list[str], env: dict[str, str], log_dir: Path, out: TextIO, lock: threading.Lock) -> None:
        self.label = label
        self.log_path = log_dir / f"{label}.log"
        self._log = self.log_path.open("w", encoding="utf-8")
        self._text: list[str] = []
        # a session of its own: Ctrl-C in the terminal reaches us, not the children (we stop them in order);
        # and SIGTERM to the child if we die without stopping it (SIGKILL), so no node outlives the bring-up
        self.proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                                     start_new_session=True, preexec_fn=_die_with_parent)
        self._thread = threading.Thread(target=self._pump, args=(out, lock), daemon=True, name=f"log-{label}")
        self._thread.start()

    def _pump(self, out: TextIO, lock: threading.Lock) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._text.append(line)
            self._log.write(line)
            self._log.flush()
            with lock:
                out.write(f"[{self.label}] {line}")
                out.flush()

    def text(self) -> str:
        """What the process printed so far."""
        return "".join(self._text)

    def stop(self, timeout_s: float) -> int:
        """SIGINT, then SIGKILL of its process group after ``timeout_s``; its exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            code = self.proc.wait()
        self._thread.join(timeout=2.0)
        self._log.close()
        return code


class Bringup:
    """A running configuration: its processes, a node of its own for readiness checks and the 0 V stop.

    Offers ``log_text``, ``check_alive``, ``procs`` and ``run_dir`` as :class:`trms_bringup.launch.Graph`
    does, so the lock-step release helpers of :mod:`trms_bringup.closed_loop` work on it.
    """

    def __init__(self, plan: Plan, env: dict[str, str], log_dir: Path, out: TextIO = sys.stdout) -> None:
        self.plan = plan
        self.env = env
        self.run_dir = log_dir
        self.out = out
        self._lock = threading.Lock()
        self.children: dict[str, _Process] = {}
        self.procs: dict[str, subprocess.Popen] = {}
        self._label_of: dict[str, str] = {}  # node name -> process label
        self.expected_end: set[str] = set()  # labels that may exit on their own (the recorder at the experiment's end)

    def say(self, text: str) -> None:
        """A line of the bring-up's own, prefixed like the nodes'."""
        with self._lock:
            self.out.write(f"[trms launch] {text}\n")
            self.out.flush()

    # --- starting ---------------------------------------------------------------------------------
    def _spawn(self, label: str, cmd: list[str]) -> _Process:
        p = _Process(label, cmd, self.env, self.run_dir, self.out, self._lock)
        self.children[label] = p
        self.procs[label] = p.proc
        return p

    def _override_file(self, node: PlannedNode) -> Path | None:
        if not node.overrides:
            return None
        path = self.run_dir / f"{node.decl.name}.overrides.yaml"
        path.write_text(yaml.safe_dump({node.decl.name: {"ros__parameters": node.overrides}}, sort_keys=False), encoding="utf-8")
        return path

    def _files(self, node: PlannedNode) -> list[str]:
        extra = self._override_file(node)
        return [str(f) for f in node.params_files] + ([str(extra)] if extra else [])

    def start_processes(self, timeout_s: float = 30.0) -> None:
        """Start the configuration's non-ROS processes (the rig emulator) and wait for their ready line."""
        for decl, args in self.plan.processes:
            p = self._spawn(decl.key, [sys.executable, "-m", decl.module, *args])
            deadline = time.monotonic() + timeout_s
            while decl.ready and decl.ready not in p.text():
                self.check_alive()
                if time.monotonic() > deadline:
                    raise BringupError(f"process {decl.key} did not print {decl.ready!r} within {timeout_s:g} s")
                time.sleep(0.05)

    def start_nodes(self, first: list[str] | None = None) -> None:
        """Start the nodes: one container for all when composed, else a process each (``first`` before the rest)."""
        nodes = self.plan.nodes
        if self.plan.composed:
            entries = [{"module": n.decl.module, "params_files": self._files(n), "node_name": n.decl.name} for n in nodes]
            composition = self.run_dir / "composition.yaml"
            composition.write_text(yaml.safe_dump({"nodes": entries}, sort_keys=False), encoding="utf-8")
            self._spawn("container", [sys.executable, "-m", "trms_bringup.container", str(composition)])
            for n in nodes:
                self._label_of[n.decl.name] = "container"
            return
        order = sorted(nodes, key=lambda n: 0 if n.decl.key in (first or []) else 1)
        for n in order:
            cmd = [sys.executable, "-m", n.decl.module, "--ros-args", "-r", f"__node:={n.decl.name}"]
            for f in self._files(n):
                cmd += ["--params-file", f]
            self._spawn(n.decl.name, cmd)
            self._label_of[n.decl.name] = n.decl.name

    def label_of(self, node_key: str) -> str:
        """The process label running the node with description key ``node_key``."""
        for n in self.plan.nodes:
            if n.decl.key == node_key:
                return self._label_of[n.decl.name]
        raise KeyError(node_key)

    # --- watching -----------------------------------------------------------------------------------
    def log_text(self, label: str) -> str:
        """What process ``label`` printed so far."""
        return self.children[label].text()

    def dead(self) -> tuple[str, int] | None:
        """(label, status) of a process that exited unexpectedly, if any."""
        for label, p in self.children.items():
            code = p.proc.poll()
            if code is not None and not (label in self.expected_end and code == 0):
                return label, code
        return None

    def check_alive(self) -> None:
        """Raise BringupError naming a process that died, with the end of its log."""
        gone = self.dead()
        if gone is not None:
            label, code = gone
            names = [n for n, lab in self._label_of.items() if lab == label] or [label]
            tail = "\n".join(self.log_text(label).splitlines()[-15:])
            raise BringupError(f"{', '.join('/' + n if n in self._label_of else n for n in names)} exited with status {code}; "
                               f"its log ({self.children[label].log_path}) ends:\n{tail}")

    def wait_until_up(self, node: Any, executor: Any, timeout_s: float = UP_TIMEOUT_S) -> None:
        """Spin ``node`` until every planned node is visible in the ROS graph."""
        want = {n.decl.name for n in self.plan.nodes}
        deadline = time.monotonic() + timeout_s
        while True:
            self.check_alive()
            seen = {name for name, ns in node.get_node_names_and_namespaces() if ns in ("/", "")}
            # a node that has done its work already (a player at full speed) counts as up
            seen |= {name for name, lab in self._label_of.items() if lab in self.expected_end and self.procs[lab].poll() == 0}
            if want <= seen:
                return
            if time.monotonic() > deadline:
                raise BringupError(f"not up within {timeout_s:g} s: {', '.join('/' + n for n in sorted(want - seen))}")
            executor.spin_once(timeout_sec=0.1)

    # --- stopping -----------------------------------------------------------------------------------
    def stop(self, node: Any = None, executor: Any = None) -> dict[str, int]:
        """Stop in order: command sources, 0 V to both rotors, recorder, plant, other processes."""
        codes: dict[str, int] = {}
        stopped: set[str] = set()

        def stop_label(label: str) -> None:
            if label in self.children and label not in stopped:
                stopped.add(label)
                codes[label] = self.children[label].stop(STOP_TIMEOUT_S)

        if self.plan.composed:
            stop_label("container")
        else:
            for key in STOP_ORDER:
                if key in ("recorder", "simulator", "bridge") and node is not None:
                    self._zero_volts(node, executor)
                    node = None  # once
                try:
                    stop_label(self.label_of(key))
                except KeyError:
                    continue
        for label in list(self.children):
            stop_label(label)
        return codes

    def _zero_volts(self, node: Any, executor: Any) -> None:
        """Publish 0 V on both channels (the plant's last command once the controllers are gone)."""
        from trms_interfaces.msg import RotorVoltage
        from trms_sim.nodes.runtime import publisher_qos

        pub = node.create_publisher(RotorVoltage, "/trms/rotor_voltage", publisher_qos(10))
        msg = RotorVoltage(channels=RotorVoltage.CHANNEL_MAIN | RotorVoltage.CHANNEL_TAIL, u_main=0.0, u_tail=0.0)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:  # until the plant node has matched it (it may be gone already)
            msg.header.stamp = node.get_clock().now().to_msg()
            pub.publish(msg)
            executor.spin_once(timeout_sec=0.05)
            if pub.get_subscription_count() > 0 and time.monotonic() > deadline - 0.7:
                break
        self.say("rotors set to 0 V")


def _parse(argv: list[str] | None, prog: str) -> argparse.Namespace:
    try:
        desc = load_description()
        configs = ", ".join(f"{k} ({c.description})" for k, c in desc.configurations.items())
    except GraphError as exc:
        configs = str(exc)
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0],
                                 epilog=f"configurations: {configs}")
    ap.add_argument("config", help="configuration of trms_bringup/data/graph.yaml (sim, sim_lockstep, hil, rig, replay, open_loop)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE", help="a parameter of a node (repeatable)")
    ap.add_argument("--record", type=Path, default=None, metavar="DIR", help="record the run's topics to the new bag folder DIR")
    ap.add_argument("--overwrite", action="store_true", help="with --record: replace DIR if it exists")
    ap.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="storage of the recorded bag")
    ap.add_argument("--duration", type=float, default=None, metavar="S",
                    help="stop after S seconds (wall time; plant time in sim_lockstep); default: until Ctrl-C")
    ap.add_argument("--processes", action="store_true", help="a process per node even where the configuration composes them")
    ap.add_argument("--live-view", nargs="?", type=int, const=8765, default=None, metavar="PORT",
                    help="serve the graph to Foxglove on ws://localhost:PORT (default 8765)")
    ap.add_argument("--isolated", action="store_true", help="run on a private DDS domain (localhost only) instead of the caller's")
    ap.add_argument("--logs", type=Path, default=None,
                    help="folder for the node logs (default: DIR-logs with --record, else a temporary folder)")
    ap.add_argument("--dry-run", action="store_true", help="print what would start, start nothing")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None, prog: str = "trms launch") -> int:
    """Entry point of ``trms launch``."""
    args = _parse(argv, prog)
    from trms_bringup.interfaces import load_interfaces

    try:
        if args.duration is not None and not args.duration > 0:
            raise GraphError(f"--duration must be positive, got {args.duration:g}")
        desc = load_description()
        plan = resolve(desc, args.config, args.set, load_interfaces(), record=args.record, processes=args.processes,
                       live_view=args.live_view)
        if args.record is not None:
            if args.record.exists() and not args.overwrite:
                raise GraphError(f"--record {args.record}: the folder exists (give --overwrite to replace it, "
                                 "or another folder)")
            for n in plan.nodes:
                if n.decl.key == "recorder":
                    n.overrides.setdefault("storage", args.storage)
    except GraphError as exc:
        print(f"trms launch: {exc}", file=sys.stderr)
        return 2
    lockstep = any(n.decl.key == "simulator" and n.parameters().get("clock_mode") == "simulated" for n in plan.nodes)
    if args.dry_run:
        how = "composed in one process" if plan.composed else "a process each"
        print(f"{args.config}: {plan.configuration.description} ({how})")
        for decl, pargs in plan.processes:
            print(f"  process {decl.key}: {decl.executable} {' '.join(pargs)}")
        for n in plan.nodes:
            print(f"  /{n.decl.name}: {n.decl.package} {n.decl.executable}, parameters from "
                  f"{', '.join(f.name for f in n.params_files)}{', --set ' + str(n.overrides) if n.overrides else ''}")
        return 0
    if args.record is not None and args.record.exists():
        shutil.rmtree(args.record)
    env = isolated_env() if args.isolated else dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if args.isolated:  # this process's own node must see the graph
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env["ROS_AUTOMATIC_DISCOVERY_RANGE"]
    if args.logs:
        log_dir = args.logs
    else:
        log_dir = args.record.parent / f"{args.record.name}-logs" if args.record else Path(tempfile.mkdtemp(prefix="trms-bringup-"))
    log_dir = log_dir.resolve()
    log_dir.mkdir(parents=True, exist_ok=True)
    env[RUN_MARKER] = str(log_dir)  # every process of this run carries it (a test looks for leftovers by it)
    if lockstep and args.record is not None:
        for n in plan.nodes:  # the bag starts at t = 0: the plant waits until the recorder has every topic
            if n.decl.key == "simulator":
                n.overrides["paused"] = True
            if n.decl.key == "recorder" and args.duration:
                n.overrides["stop_at_s"] = float(args.duration)
    return _run(plan, env, log_dir, args, lockstep, int(env.get("ROS_DOMAIN_ID", "0") or 0))


def _run(plan: Plan, env: dict[str, str], log_dir: Path, args: argparse.Namespace, lockstep: bool, domain_id: int) -> int:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from trms_sim.nodes.executor import LeanExecutor

    stop_reason: list[str] = []

    def on_signal(signum: int, _frame: Any) -> None:
        stop_reason.append(signal.Signals(signum).name)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("trms_bringup", context=ctx)
    executor = LeanExecutor(context=ctx)
    executor.add_node(node)
    run = Bringup(plan, env, log_dir)
    status = 0
    plant_t = [0.0]
    try:
        names = ", ".join("/" + n.decl.name for n in plan.nodes)
        run.say(f"{args.config}: {plan.configuration.description}; domain {domain_id}; logs in {log_dir}")
        run.start_processes()
        run.start_nodes(first=["recorder"])
        if any(n.decl.key == "player" for n in plan.nodes):
            run.expected_end.add(run.label_of("player"))  # the end of the bag ends a replay
        run.wait_until_up(node, executor)
        if lockstep:
            node.create_subscription(Clock, "/clock", lambda m: plant_t.__setitem__(0, m.clock.sec + 1e-9 * m.clock.nanosec),
                                     QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        if lockstep and args.record is not None:
            from trms_bringup.closed_loop import COMPOSED_GRACE_S, RELEASE_GRACE_S, release_when_recorded

            topics = _recorded_topics(plan)
            label = run.label_of("recorder")
            run.expected_end.add(label)
            release_when_recorded(run, node, executor, topics, time.monotonic() + UP_TIMEOUT_S, label=label,
                                  grace_s=COMPOSED_GRACE_S if plan.composed else RELEASE_GRACE_S)
        run.say(f"up: {names}" + (f"; recording to {args.record}" if args.record else "")
                + (f"; stopping after {args.duration:g} s of {'plant' if lockstep else 'wall'} time" if args.duration
                   else "; Ctrl-C stops"))
        started = time.monotonic()
        while not stop_reason:
            executor.spin_once(timeout_sec=0.1)
            run.check_alive()
            ended = [lab for lab in run.expected_end if run.children[lab].proc.poll() is not None]
            if ended:
                stop_reason.append(f"{ended[0]} finished: the end of the {'bag' if 'player' in ended[0] else 'run'}")
            elif args.duration and not run.expected_end and (plant_t[0] if lockstep else time.monotonic() - started) >= args.duration:
                # (a lock-step recording ends itself at the plant time: the recorder takes the last sample's messages first)
                stop_reason.append(f"--duration {args.duration:g} s")
        run.say(f"stopping ({stop_reason[0]})")
    except BringupError as exc:
        run.say(f"FAILED: {exc}")
        status = 1
    finally:
        codes = run.stop(node, executor)
        bad = {lab: c for lab, c in codes.items() if c not in (0, -signal.SIGINT)}
        if bad and status == 0:
            run.say("exited with errors: " + ", ".join(f"{lab} status {c}" for lab, c in bad.items()))
            status = 1
        executor.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    if args.record is not None and status == 0:
        run.say(f"recorded {args.record}")
    run.say("stopped" if status == 0 else "stopped after a failure")
    return status


def _recorded_topics(plan: Plan) -> dict[str, int]:
    """Topic -> publishers the recorder must see before a lock-step run is released."""
    keys = {n.decl.key for n in plan.nodes}
    topics = {"/trms/state": 1, "/clock": 1}
    commanders = sum(k in keys for k in ("pitch_controller", "yaw_controller"))
    if "setpoint_generator" in keys:
        mode = next(n for n in plan.nodes if n.decl.key == "setpoint_generator").parameters().get("mode", "setpoint")
        if mode == "open_loop":
            commanders += 1
        else:
            topics.update({"/trms/setpoint/pitch": 1, "/trms/setpoint/yaw": 1})
    if commanders:
        topics["/trms/rotor_voltage"] = commanders
    for axis, key in (("pitch", "pitch_controller"), ("yaw", "yaw_controller")):
        if key in keys:
            topics[f"/trms/controller/{axis}/status"] = 1
    return topics


if __name__ == "__main__":
    raise SystemExit(main())
