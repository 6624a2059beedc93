"""trms bag: record, play, inspect and export bags of a running graph, as ros2 bag does.

    trms bag record run2 [--topics /trms/state ...] [-a] [--duration S] [--storage mcap] [--overwrite]
    trms bag play run2 [--rate 1.0] [--topics ...] [--prefix /replay] [--loop]
    trms bag info run2
    trms bag export run2 [run2.csv] [--dt 0.01]

``record`` runs the recorder node (``trms_identification.nodes.recorder``) against the graph on
the caller's ROS domain: by default the TRMS topics, ``-a`` every topic whose type is installed
(types found in the running graph); it stops at Ctrl-C, SIGTERM or ``--duration`` and closes the
bag. ``play`` runs the player node. ``info`` prints what ``ros2 bag info`` prints (files, size,
storage, duration, start, end, messages, and per topic its type and count), read with rosbags.
``export`` writes the interchange CSV (:func:`trms_identification.datasets.write_csv`).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

__all__ = ["info_text", "main"]


def _size_text(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return f"{n} B"


def _when(ns: int) -> str:
    t = _dt.datetime.fromtimestamp(ns * 1e-9, _dt.UTC)
    return f"{t:%b %d %Y %H:%M:%S}.{ns // 1_000_000 % 1000:03d} ({ns * 1e-9:.9f})"


def info_text(bag: Path) -> str:
    """``ros2 bag info``'s text for ``bag`` (a bag folder); ValueError names the bag when it cannot be read."""
    from rosbags.rosbag2 import Reader

    bag = Path(bag)
    meta_file = bag / "metadata.yaml"
    if not meta_file.is_file():
        raise ValueError(f"{bag}: not a rosbag2 bag folder (no metadata.yaml; a bag of a killed recorder: trms_identification.bag.recover)")
    meta = (yaml.safe_load(meta_file.read_text(encoding="utf-8")) or {}).get("rosbag2_bagfile_information", {})
    try:
        reader = Reader(bag)
        reader.open()
    except Exception as exc:  # rosbags raises its own errors for damaged bags
        raise ValueError(f"{bag}: cannot be read ({exc})") from None
    try:
        files = [bag / f for f in meta.get("relative_file_paths", [])]
        size = sum(f.stat().st_size for f in files if f.is_file())
        start, end = reader.start_time, reader.end_time
        duration = reader.duration if reader.message_count else 0
        pad = " " * 19
        lines = [f"Files:             {(chr(10) + pad).join(f.name for f in files)}",
                 f"Bag size:          {_size_text(size)}",
                 f"Storage id:        {meta.get('storage_identifier', '?')}",
                 f"ROS Distro:        {meta.get('ros_distro', '?')}",
                 f"Duration:          {duration * 1e-9:.9f}s"]
        if reader.message_count:
            lines += [f"Start:             {_when(start)}", f"End:               {_when(end)}"]
        lines.append(f"Messages:          {reader.message_count}")
        conns = sorted(reader.connections, key=lambda c: c.topic)
        label = "Topic information: "
        for i, c in enumerate(conns):
            lines.append(f"{label if i == 0 else pad}Topic: {c.topic} | Type: {c.msgtype} | Count: {c.msgcount} | "
                         f"Serialization Format: {getattr(c.ext, 'serialization_format', 'cdr')}")
        if not conns:
            lines.append(label)
        return "\n".join(lines)
    finally:
        reader.close()


def _discover(types_wanted: list[str] | None, wait_s: float = 6.0) -> tuple[dict[str, str], bool]:
    """Topic -> type of every topic of the running graph whose type is installed (the TRMS typestore),
    and whether all their publishers offer transient-local durability (the recorder then matches it)."""
    import rclpy
    from rclpy.qos import DurabilityPolicy

    from trms_bringup.cli.topic import discover_topics
    from trms_identification.bag import typestore
    from trms_sim.nodes.executor import LeanExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("trms_bag_discovery", context=ctx)
    executor = LeanExecutor(context=ctx)
    executor.add_node(node)
    store = typestore()
    try:
        seen = discover_topics(node, executor, max_s=wait_s)
        out = {}
        for topic, types in seen.items():
            if topic in ("/rosout", "/parameter_events") or not types:
                continue
            if types[0] in store.fielddefs and (types_wanted is None or topic in types_wanted):
                out[topic] = types[0]
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                      for t in out for i in node.get_publishers_info_by_topic(t))
    finally:
        executor.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
    return out, latched


def _run_child(cmd: list[str], duration: float | None) -> int:
    """Run a node process until it exits, Ctrl-C/SIGTERM (passed on as SIGINT) or ``duration`` s."""
    proc = subprocess.Popen(cmd, env=dict(os.environ, PYTHONUNBUFFERED="1"), start_new_session=True)
    stop: list[int] = []
    old = {s: signal.signal(s, lambda signum, _f: stop.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    started = time.monotonic()
    try:
        while proc.poll() is None:
            if stop or (duration and time.monotonic() - started >= duration):
                proc.send_signal(signal.SIGINT)
                try:
                    return proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    return proc.wait()
            time.sleep(0.1)
        return proc.returncode
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _params_file(values: dict[str, Any], node_name: str) -> Path:
    fd, path = tempfile.mkstemp(prefix=f"{node_name}-", suffix=".yaml")
    with os.fdopen(fd, "w") as fh:
        yaml.safe_dump({node_name: {"ros__parameters": values}}, fh, sort_keys=False)
    return Path(path)


def _record(args: argparse.Namespace) -> int:
    from trms_identification.bag import DEFAULT_TOPICS

    if args.bag.exists():
        if not args.overwrite:
            print(f"trms bag: {args.bag}: the folder exists (give --overwrite to replace it, or another folder)", file=sys.stderr)
            return 2
        shutil.rmtree(args.bag)
    if args.all or any(t not in DEFAULT_TOPICS for t in args.topics or []):
        found, latched = _discover(None if args.all else args.topics)
        missing = [t for t in args.topics or [] if t not in found and t not in DEFAULT_TOPICS]
        if missing:
            print(f"trms bag: no running publisher of {', '.join(missing)} with an installed type; "
                  f"topics now: {', '.join(sorted(found)) or 'none'}", file=sys.stderr)
            return 2
        topics = {**{t: DEFAULT_TOPICS[t] for t in args.topics or [] if t in DEFAULT_TOPICS}, **found}
        # a transient-local reader does not match a volatile writer
        durability = "transient_local" if latched else "volatile"
    else:
        topics = {t: DEFAULT_TOPICS[t] for t in (args.topics or DEFAULT_TOPICS)}
        durability = "transient_local"
    extra = [t for t in topics if t not in DEFAULT_TOPICS]
    params = {"bag_path": str(args.bag), "storage": args.storage,
              "topics": [t for t in topics if t in DEFAULT_TOPICS] + extra,  # the known ones, then those typed in topic_types
              "topic_types": [topics[t] for t in extra] or [""], "durability": durability}
    pf = _params_file(params, "trms_recorder")
    print(f"recording {len(topics)} topics to {args.bag} ({args.storage}); Ctrl-C stops", flush=True)
    code = _run_child([sys.executable, "-m", "trms_identification.nodes.recorder", "--ros-args", "--params-file", str(pf)], args.duration)
    pf.unlink(missing_ok=True)
    if (args.bag / "metadata.yaml").is_file():
        print(info_text(args.bag))
    return code


def _play(args: argparse.Namespace) -> int:
    if not (args.bag / "metadata.yaml").is_file():
        print(f"trms bag: {args.bag}: not a rosbag2 bag folder", file=sys.stderr)
        return 2
    params = {"bag_path": str(args.bag), "rate": float(args.rate), "topics": args.topics or [""], "topic_prefix": args.prefix,
              "loop": bool(args.loop)}
    pf = _params_file(params, "trms_player")
    code = _run_child([sys.executable, "-m", "trms_identification.nodes.player", "--ros-args", "--params-file", str(pf)], None)
    pf.unlink(missing_ok=True)
    return code


def main(argv: list[str] | None = None, prog: str = "trms bag") -> int:
    """Entry point of ``trms bag``."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="record topics of the running graph to a new bag folder")
    rec.add_argument("bag", type=Path)
    rec.add_argument("--topics", nargs="+", default=None, help="topics to record (default: the TRMS topics)")
    rec.add_argument("-a", "--all", action="store_true", help="every topic of the running graph whose type is installed")
    rec.add_argument("--duration", type=float, default=None, help="stop after this many s of wall time")
    rec.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    rec.add_argument("--overwrite", action="store_true", help="replace the folder if it exists")
    play = sub.add_parser("play", help="replay a bag onto its topics")
    play.add_argument("bag", type=Path)
    play.add_argument("--rate", type=float, default=1.0, help="speed relative to the recording (0: as fast as possible)")
    play.add_argument("--topics", nargs="+", default=None)
    play.add_argument("--prefix", default="", help="put this before every topic name (e.g. /replay)")
    play.add_argument("--loop", action="store_true")
    inf = sub.add_parser("info", help="what a bag holds")
    inf.add_argument("bag", type=Path)
    exp = sub.add_parser("export", help="the interchange CSV (t, u_main, u_tail, pitch, yaw, extras)")
    exp.add_argument("bag", type=Path)
    exp.add_argument("csv", type=Path, nargs="?")
    exp.add_argument("--dt", type=float, default=0.01, help="sample time of the CSV, s")
    args = ap.parse_args(argv)
    if args.command == "info":
        try:
            print(info_text(args.bag))
        except ValueError as exc:
            print(f"trms bag: {exc}", file=sys.stderr)
            return 2
        return 0
    if args.command == "export":
        from trms_identification.cli import bag_to_csv_main

        return bag_to_csv_main([str(args.bag), *([str(args.csv)] if args.csv else []), "--dt", str(args.dt)])
    if args.command == "record":
        return _record(args)
    return _play(args)


if __name__ == "__main__":
    raise SystemExit(main())
