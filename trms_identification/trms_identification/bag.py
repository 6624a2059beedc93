"""rosbag2 files of TRMS experiments: writing, recovery after a kill, and reading back to arrays.

Writing goes through ``rosbags`` (MCAP by default, SQLite3 as an option, rosbag2 format version 9)
with every message definition embedded, so that any rosbag2 reader opens the bag without this
project's code. :class:`BagRecorder` takes already serialised CDR messages (what an rclpy
subscription with ``raw=True`` delivers), stamps them with their header stamp (plant time), and
*flushes* at most every ``flush_period_s`` of wall time: the pending MCAP chunk is closed and
written to the file (and ``fsync``-ed by a helper thread; SQLite3: the transaction is committed). A
recorder killed with SIGKILL therefore
loses at most the messages of the last ``flush_period_s`` (0.5 s by default) and keeps everything
before; :func:`recover` turns what is on disk into a readable bag (it adds the MCAP footer and
writes ``metadata.yaml``, which rosbag2 only writes on a clean close).

The experiment's metadata (profile, controller parameters, model file, rig, start time) is kept in
``trms_experiment.yaml`` in the bag folder from the start (so that a killed recording keeps it too)
and, on close, as one line of YAML in ``metadata.yaml``'s ``custom_data`` under ``trms_experiment``.

Reading (:func:`read_topics`) decodes messages made of a header, scalars and strings (every TRMS
message, ``Clock``) straight from the CDR bytes into NumPy arrays, one structured view per group of
messages with equal string lengths; other types go through ``rosbags``' deserialiser.
"""

from __future__ import annotations

import os
import struct
import sys
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = [
    "DEFAULT_TOPICS",
    "EXPERIMENT_FILE",
    "EXPERIMENT_KEY",
    "BagError",
    "BagRecorder",
    "RecoveryReport",
    "experiment_metadata",
    "header_stamp_ns",
    "read_topics",
    "recover",
    "typestore",
]

DEFAULT_TOPICS: dict[str, str] = {
    "/trms/state": "trms_interfaces/msg/PlantState",
    "/trms/rotor_voltage": "trms_interfaces/msg/RotorVoltage",
    "/trms/setpoint/pitch": "trms_interfaces/msg/AxisSetpoint",
    "/trms/setpoint/yaw": "trms_interfaces/msg/AxisSetpoint",
    "/trms/controller/pitch/status": "trms_interfaces/msg/ControllerStatus",
    "/trms/controller/yaw/status": "trms_interfaces/msg/ControllerStatus",
    "/trms/link": "trms_interfaces/msg/LinkStatus",
    "/clock": "rosgraph_msgs/msg/Clock",
}
EXPERIMENT_KEY = "trms_experiment"
EXPERIMENT_FILE = "trms_experiment.yaml"
_MCAP_MAGIC = b"\x89MCAP0\r\n"


class BagError(ValueError):
    """A bag cannot be written or read as asked; the message names the bag and the problem."""


def _interface_dirs() -> list[Path]:
    dirs = []
    for prefix in [*os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep), sys.prefix]:
        if prefix:
            dirs.append(Path(prefix) / "share" / "trms_interfaces" / "msg")
    dirs.append(Path(__file__).resolve().parents[2] / "trms_interfaces" / "msg")  # source tree
    return dirs


@lru_cache(maxsize=1)
def typestore():
    """The ROS 2 Jazzy type store of ``rosbags`` with the ``trms_interfaces`` messages registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for d in _interface_dirs():
        files = sorted(d.glob("*.msg"))
        if files:
            types: dict = {}
            for f in files:
                types.update(get_types_from_msg(f.read_text(), f"trms_interfaces/msg/{f.stem}"))
            store.register(types)
            return store
    raise BagError("cannot find the trms_interfaces message definitions (looked in " + ", ".join(map(str, _interface_dirs())) + ")")


def header_stamp_ns(raw: bytes | memoryview) -> int:
    """Stamp (ns) of a CDR message whose first field is a ``std_msgs/Header`` or ``builtin_interfaces/Time``."""
    little = raw[1] == 1
    sec, nsec = struct.unpack_from("<iI" if little else ">iI", raw, 4)
    return sec * 1_000_000_000 + nsec


def _stamped_first(msgtype: str) -> bool:
    fields = typestore().fielddefs[msgtype][1]
    return bool(fields) and fields[0][1][0].name == "NAME" and fields[0][1][1] in ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


def experiment_metadata(bag: str | Path) -> dict[str, Any]:
    """The experiment's metadata stored with a bag (empty dict when there is none).

    Read from ``trms_experiment.yaml`` in the bag folder, else from ``metadata.yaml``'s custom data.
    """
    p = Path(bag)
    side = p / EXPERIMENT_FILE
    if side.exists():
        return yaml.safe_load(side.read_text()) or {}
    meta = p / "metadata.yaml"
    if meta.exists():
        from ruamel.yaml import YAML  # rosbags writes metadata.yaml with ruamel

        info = (YAML(typ="safe").load(meta.read_text()) or {}).get("rosbag2_bagfile_information", {})
        text = (info.get("custom_data") or {}).get(EXPERIMENT_KEY)
        if text:
            return yaml.safe_load(text) or {}
    return {}


def _one_line(metadata: dict[str, Any]) -> str:
    """Metadata as one line of flow YAML: ruamel (rosbags' writer) folds escaped characters of
    multi-line strings wrongly, so texts that are YAML are stored parsed, and newlines become spaces."""
    def clean(v: Any) -> Any:
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        if isinstance(v, str):
            return " ".join(v.replace("\\", "/").split())
        return v
    return yaml.safe_dump(clean(metadata), default_flow_style=True, width=1_000_000, sort_keys=False).strip()


class BagRecorder:
    """Writes serialised messages of known topics to a new rosbag2 bag, flushing regularly (see module docstring)."""

    def __init__(self, path: str | Path, topics: dict[str, str] | None = None, *, storage: str = "mcap",
                 metadata: dict[str, Any] | None = None, flush_period_s: float = 0.5) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        plugins = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
        if storage not in plugins:
            raise BagError(f"storage {storage!r} is not one of {', '.join(plugins)}")
        if not flush_period_s > 0:
            raise BagError(f"flush_period_s must be > 0 s, got {flush_period_s!r}")
        self.path = Path(path)
        self.storage = storage
        self.flush_period_s = float(flush_period_s)
        self.metadata = dict(metadata or {})
        self.topics = dict(DEFAULT_TOPICS if topics is None else topics)
        store = typestore()
        unknown = [f"{t} ({m})" for t, m in self.topics.items() if m not in store.fielddefs]
        if unknown:
            raise BagError(f"{self.path}: unknown message type(s) {', '.join(unknown)}")
        try:
            self._writer = Writer(self.path, version=9, storage_plugin=plugins[storage])
            self._writer.open()
        except WriterError as exc:
            raise BagError(f"{self.path}: {exc}") from exc
        self._conns = {t: self._writer.add_connection(t, m, typestore=store) for t, m in self.topics.items()}
        self.stamped = {t: _stamped_first(m) for t, m in self.topics.items()}
        self.counts = {t: 0 for t in self.topics}
        self._unflushed = 0
        self._last_flush = time.monotonic()
        self._syncing: threading.Thread | None = None
        self.closed = False
        self.write_metadata_file()

    def write_metadata_file(self) -> None:
        """Write the experiment's metadata beside the storage file now (it survives a kill)."""
        tmp = self.path / (EXPERIMENT_FILE + ".tmp")
        tmp.write_text(yaml.safe_dump(self.metadata, sort_keys=False))
        tmp.replace(self.path / EXPERIMENT_FILE)

    def write(self, topic: str, raw: bytes | memoryview, timestamp_ns: int | None = None) -> None:
        """Append one CDR message of ``topic``; without ``timestamp_ns`` its header stamp is used."""
        if self.closed:
            raise BagError(f"{self.path}: the bag is closed")
        conn = self._conns.get(topic)
        if conn is None:
            raise BagError(f"{self.path}: topic {topic!r} is not recorded (recorded: {', '.join(self.topics)})")
        if timestamp_ns is None:
            if not self.stamped[topic]:
                raise BagError(f"{self.path}: {topic} has no header stamp; give timestamp_ns")
            timestamp_ns = header_stamp_ns(raw)
        self._writer.write(conn, max(0, int(timestamp_ns)), bytes(raw))
        self.counts[topic] += 1
        self._unflushed += 1
        if time.monotonic() - self._last_flush >= self.flush_period_s:
            self.flush()

    def flush(self) -> None:
        """Put every message written so far on disk (MCAP: close the chunk and fsync; SQLite3: commit)."""
        self._last_flush = time.monotonic()
        if self.closed or not self._unflushed:
            return
        st = self._writer.storage
        if self.storage == "mcap":
            st.close_chunk()
            st.bio.flush()  # in the kernel now: survives a kill of this process
            self._sync(st.bio.fileno())
        else:
            st.conn.commit()
        self._unflushed = 0

    def _sync(self, fd: int) -> None:
        """fsync in a helper thread (survives a power loss too) so that writing never waits on the disk."""
        if self._syncing is not None and self._syncing.is_alive():
            return  # the previous one still runs; the next flush syncs this data as well
        self._syncing = threading.Thread(target=os.fsync, args=(fd,), daemon=True)
        self._syncing.start()

    def close(self) -> None:
        """Finish the bag: index, summary and ``metadata.yaml`` (with the experiment's metadata)."""
        if self.closed:
            return
        self._writer.set_custom_data(EXPERIMENT_KEY, _one_line(self.metadata))
        if self._syncing is not None:
            self._syncing.join()
        self._writer.close()
        self.closed = True

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


@dataclass
class RecoveryReport:
    """What :func:`recover` did to a bag."""

    path: Path
    repaired: bool
    messages: int
    dropped_bytes: int = 0
    notes: list[str] = field(default_factory=list)


def _storage_file(bag: Path) -> Path:
    files = sorted(bag.glob("*.mcap")) + sorted(bag.glob("*.db3"))
    if not files:
        raise BagError(f"{bag}: no .mcap or .db3 file in the bag folder")
    return files[0]


def _repair_mcap(f: Path) -> tuple[int, list[str]]:
    """Cut a killed MCAP file after its last complete record and close it with a footer; bytes dropped."""
    data = f.read_bytes()
    if data[:8] != _MCAP_MAGIC:
        raise BagError(f"{f}: not an MCAP file (bad magic)")
    if data.endswith(_MCAP_MAGIC) and len(data) >= 8 + 37:
        return 0, ["the file was complete"]
    pos, end = 8, len(data)
    while pos + 9 <= end:
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if pos + 9 + length > end:
            break
        pos += 9 + length
    dropped = end - pos
    tail = data[pos:]
    if tail:
        f.with_suffix(f.suffix + ".tail").write_bytes(tail)  # kept, not destroyed
    with f.open("r+b") as fh:
        fh.truncate(pos)
        fh.seek(pos)
        fh.write(b"\x0f" + struct.pack("<QI", 4, 0))  # DataEnd
        fh.write(b"\x02" + struct.pack("<QQQI", 20, 0, 0, 0))  # Footer without summary
        fh.write(_MCAP_MAGIC)
    return dropped, [f"cut {dropped} bytes of an unfinished record (kept in {f.name}.tail)" if dropped else "no partial record"]


def recover(bag: str | Path) -> RecoveryReport:
    """Make a bag left by a killed recorder readable (footer, ``metadata.yaml``); a complete bag is left alone."""
    from rosbags.rosbag2.metadata import dump_qos_v9

    p = Path(bag)
    if not p.is_dir():
        raise BagError(f"{p}: not a bag folder")
    if (p / "metadata.yaml").exists():
        return RecoveryReport(p, False, -1, 0, ["metadata.yaml present: nothing to do"])
    f = _storage_file(p)
    if f.suffix == ".mcap":
        from rosbags.rosbag2.storage_mcap import McapReader

        dropped, notes = _repair_mcap(f)
        reader = McapReader(f)
        try:
            reader.open()
        except Exception as exc:  # rosbags raises several types for damaged files
            raise BagError(f"{f}: cannot be read after repair ({exc})") from exc
        conns = [(c.topic, c.msgtype, c.digest, c.msgcount) for c in reader.connections]
        start, duration, count = reader.metadata.start_time, reader.metadata.duration, reader.metadata.message_count
        reader.close()
        storage_id = "mcap"
    else:
        import sqlite3

        dropped, notes = 0, ["SQLite3: committed transactions kept"]
        db = sqlite3.connect(f)
        try:
            rows = db.execute("SELECT id, name, type, type_description_hash FROM topics ORDER BY id").fetchall()
            counts = dict(db.execute("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id").fetchall())
            lo, hi = db.execute("SELECT MIN(timestamp), MAX(timestamp) FROM messages").fetchone()
        finally:
            db.close()
        conns = [(name, typ, digest, counts.get(i, 0)) for i, name, typ, digest in rows]
        count = sum(counts.values())
        start, duration = (lo or 0), ((hi - lo + 1) if count else 0)
        storage_id = "sqlite3"
    custom = {}
    side = p / EXPERIMENT_FILE
    if side.exists():
        custom[EXPERIMENT_KEY] = _one_line(yaml.safe_load(side.read_text()) or {})
    info = {
        "version": 9,
        "storage_identifier": storage_id,
        "relative_file_paths": [f.name],
        "duration": {"nanoseconds": int(duration)},
        "starting_time": {"nanoseconds_since_epoch": int(start)},
        "message_count": int(count),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t, "type": m, "serialization_format": "cdr",
                                "offered_qos_profiles": dump_qos_v9([]), "type_description_hash": d},
             "message_count": int(n)}
            for t, m, d, n in conns
        ],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": f.name, "starting_time": {"nanoseconds_since_epoch": int(start)},
                   "duration": {"nanoseconds": int(duration)}, "message_count": int(count)}],
        "custom_data": custom or None,
        "ros_distro": "jazzy",
    }
    (p / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    return RecoveryReport(p, True, int(count), dropped, [*notes, "wrote metadata.yaml"])


# ---------------------------------------------------------------------------------------------- reading

_BASE = {"float64": "f8", "float32": "f4", "int8": "i1", "uint8": "u1", "bool": "u1", "byte": "u1", "char": "u1",
         "int16": "i2", "uint16": "u2", "int32": "i4", "uint32": "u4", "int64": "i8", "uint64": "u8"}


@lru_cache(maxsize=64)
def _plan(msgtype: str) -> tuple[tuple[str, str], ...] | None:
    """(name, numpy code or "str") of each CDR field of a message made of a header/stamp, scalars and strings; else None."""
    out: list[tuple[str, str]] = []
    for i, (name, (kind, spec)) in enumerate(typestore().fielddefs[msgtype][1]):
        if i == 0 and kind.name == "NAME" and spec == "std_msgs/msg/Header":
            out += [("sec", "i4"), ("nanosec", "u4"), ("frame_id", "str")]
        elif i == 0 and kind.name == "NAME" and spec == "builtin_interfaces/msg/Time":
            out += [("sec", "i4"), ("nanosec", "u4")]
        elif kind.name == "BASE" and spec[0] == "string" and spec[1] == 0:
            out.append((name, "str"))
        elif kind.name == "BASE" and spec[0] in _BASE and spec[1] == 0:
            out.append((name, _BASE[spec[0]]))
        else:
            return None
    return tuple(out)


@lru_cache(maxsize=64)
def _segments(msgtype: str) -> tuple[tuple[int, ...], ...]:
    """Per run of fixed-size fields before each string (and after the last): end position for each start mod 8."""
    plan = _plan(msgtype)
    assert plan is not None
    runs: list[list[int]] = [[]]
    for _, code in plan:
        if code == "str":
            runs.append([])
        else:
            runs[-1].append(int(code[1]))
    table = []
    for sizes in runs:
        ends = []
        for start in range(8):
            pos = start
            for size in sizes:
                pos = (pos + size - 1) // size * size + size
            ends.append(pos - start)
        table.append(tuple(ends))
    return tuple(table)


def _string_lengths(segments: tuple[tuple[int, ...], ...], raw: bytes, fmt: str) -> tuple[int, ...]:
    pos, lens = 0, []
    for seg in segments[:-1]:
        pos += seg[pos & 7]
        pos = (pos + 3) & ~3
        (n,) = struct.unpack_from(fmt, raw, 4 + pos)
        lens.append(n)
        pos += 4 + n
    return tuple(lens)


def _layout(msgtype: str, lens: tuple[int, ...], little: bool, size: int) -> tuple[np.dtype, list[str]]:
    """Structured dtype of whole CDR messages (encapsulation included) of one set of string lengths."""
    e = "<" if little else ">"
    names, formats, offsets = [], [], []
    pos, k = 0, 0
    for name, code in _plan(msgtype):
        if code == "str":
            pos = (pos + 3) & ~3
            pos += 4 + lens[k]
            k += 1
            continue
        width = int(code[1])
        pos = (pos + width - 1) // width * width
        names.append(name)
        formats.append(e + code)
        offsets.append(4 + pos)
        pos += width
    if 4 + pos > size:
        raise BagError(f"{msgtype}: message of {size} bytes is shorter than its layout ({4 + pos} bytes)")
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": size}), names


def _decode_fast(msgtype: str, raws: list[bytes]) -> dict[str, np.ndarray]:
    """Numeric fields of messages of a :func:`_plan` type, decoded by NumPy per group of equal layout."""
    segments = _segments(msgtype)
    one_layout = len(segments) == 1
    groups: dict[tuple, list[int]] = {}
    for i, r in enumerate(raws):
        little = r[1] == 1
        lens = () if one_layout else _string_lengths(segments, r, "<I" if little else ">I")
        groups.setdefault((lens, little, len(r)), []).append(i)
    names = [n for n, c in _plan(msgtype) if c != "str"]
    out = {n: np.empty(len(raws), dtype=float) for n in names}
    for (lens, little, size), idx in groups.items():
        dt, _ = _layout(msgtype, lens, little, size)
        arr = np.frombuffer(b"".join([raws[i] for i in idx]), dtype=dt)
        if len(idx) == len(raws):
            for n in names:
                out[n][:] = arr[n]
        else:
            sel = np.asarray(idx)
            for n in names:
                out[n][sel] = arr[n]
    return out


def _decode_generic(msgtype: str, raws: list[bytes]) -> dict[str, np.ndarray]:
    store = typestore()
    numeric = {}
    for raw in raws:
        msg = store.deserialize_cdr(raw, msgtype)
        stamp = getattr(msg, "header", None)
        stamp = stamp.stamp if stamp is not None else getattr(msg, "clock", None)
        row = {"sec": stamp.sec, "nanosec": stamp.nanosec} if stamp is not None else {}
        for name in msg.__dataclass_fields__:
            v = getattr(msg, name)
            if isinstance(v, bool | int | float | np.number):
                row[name] = float(v)
        for k, v in row.items():
            numeric.setdefault(k, []).append(v)
    return {k: np.asarray(v, dtype=float) for k, v in numeric.items()}


def read_topics(bag: str | Path, topics: Iterable[str] | None = None) -> dict[str, dict[str, np.ndarray]]:
    """Numeric fields of every message of ``topics`` (all when None), plus ``t`` (header stamp, s) and ``bag_t`` (s).

    A bag left by a killed recorder is first made readable with :func:`recover`; a bag that cannot
    be opened, or that lacks a requested topic, is a :class:`BagError` naming the bag and the problem.
    """
    from rosbags.highlevel import AnyReader

    p = Path(bag)
    if not p.exists():
        raise BagError(f"{p}: no such bag")
    if p.is_dir() and not (p / "metadata.yaml").exists():
        recover(p)
    try:
        with AnyReader([p], default_typestore=typestore()) as reader:
            available = {c.topic: c.msgtype for c in reader.connections}
            wanted = list(available) if topics is None else list(topics)
            missing = [t for t in wanted if t not in available]
            if missing:
                raise BagError(f"{p}: no topic(s) {', '.join(missing)} in the bag (it has {', '.join(sorted(available)) or 'none'})")
            conns = [c for c in reader.connections if c.topic in wanted]
            raws: dict[str, list[bytes]] = {t: [] for t in wanted}
            stamps: dict[str, list[int]] = {t: [] for t in wanted}
            for conn, ts, raw in reader.messages(connections=conns):
                raws[conn.topic].append(raw)
                stamps[conn.topic].append(ts)
    except BagError:
        raise
    except Exception as exc:  # rosbags' reader errors, truncated files, bad YAML
        raise BagError(f"{p}: cannot read the bag ({type(exc).__name__}: {exc})") from exc
    out = {}
    for t in wanted:
        msgtype = available[t]
        try:
            cols = _decode_fast(msgtype, raws[t]) if _plan(msgtype) is not None else _decode_generic(msgtype, raws[t])
        except (struct.error, ValueError, AssertionError) as exc:
            raise BagError(f"{p}: messages of {t} cannot be decoded ({exc})") from exc
        if "sec" in cols:
            cols["t"] = cols.pop("sec") + 1e-9 * cols.pop("nanosec")
        cols["bag_t"] = 1e-9 * np.asarray(stamps[t], dtype=float)
        out[t] = cols
    return out
