"""Benchmark: a recorded bag of 100 000 messages to arrays (required: at least 150 000 messages/s).

The bag has the demo's mix per plant sample (state, two commands, two set-points, two controller
status messages, /clock), written by the recorder's library. Ours: :func:`trms_identification.bag.read_topics`
on every topic (and, reported beside, the dataset of the state, :func:`trms_identification.datasets.load_bag`).
Baseline: what a user would otherwise write: rosbags' ``AnyReader``, ``deserialize`` of every
message, and the numeric fields collected into arrays. Prints one JSON line.

    .venv/bin/python benchmarks/bench_bag.py
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from trms_identification.bag import DEFAULT_TOPICS, BagRecorder, read_topics, typestore
from trms_identification.datasets import load_bag

N_MESSAGES = 100_000


def write_bag(path: Path) -> int:
    """A bag of the demo's message mix; returns its message count."""
    ts = typestore()
    T, H = ts.types["builtin_interfaces/msg/Time"], ts.types["std_msgs/msg/Header"]
    PS, RV, SP, CS, CL = (ts.types[DEFAULT_TOPICS[t]] for t in ("/trms/state", "/trms/rotor_voltage", "/trms/setpoint/pitch",
                                                                  "/trms/controller/pitch/status", "/clock"))
    rec = BagRecorder(path, DEFAULT_TOPICS)
    ser = ts.serialize_cdr
    k = 0
    while rec.message_count < N_MESSAGES:
        st = T(sec=k // 100, nanosec=(k % 100) * 10_000_000)
        h = H(stamp=st, frame_id="trms")
        state = PS(header=h, pitch=np.sin(0.01 * k), pitch_rate=0.0, yaw=0.001 * k, yaw_rate=0.0, has_rotor_states=True, tau_main=0.0,
                   tau_tail=0.0, x_cross=0.0, u_main=1.0, u_tail=0.5, flags=0, rejected_commands=0, clipped_commands=0)
        rec.write("/trms/state", ser(state, DEFAULT_TOPICS["/trms/state"]))
        for ch in (1, 2):
            rec.write("/trms/rotor_voltage", ser(RV(header=h, channels=ch, u_main=1.0, u_tail=0.5), DEFAULT_TOPICS["/trms/rotor_voltage"]))
        for axis, name in ((0, "pitch"), (1, "yaw")):
            rec.write(f"/trms/setpoint/{name}", ser(SP(header=h, axis=axis, value=0.2, rate=0.0), DEFAULT_TOPICS["/trms/setpoint/pitch"]))
            status = CS(header=h, axis=axis, mode="fopid", setpoint=0.2, measurement=0.1, error=0.1, output=1.0, output_unsaturated=1.0,
                        p_term=0.1, i_term=0.2, d_term=0.0, ff_term=0.5, saturated=False, active=True, reason="", skipped_samples=0)
            rec.write(f"/trms/controller/{name}/status", ser(status, DEFAULT_TOPICS["/trms/controller/pitch/status"]))
        rec.write("/clock", ser(CL(clock=st), DEFAULT_TOPICS["/clock"]))
        k += 1
    rec.close()
    return rec.message_count


def baseline(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """rosbags' reader and deserialiser, fields gathered into arrays."""
    cols: dict[str, dict[str, list]] = {}
    with AnyReader([path], default_typestore=typestore()) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            c = cols.setdefault(conn.topic, {})
            for name in msg.__dataclass_fields__:
                v = getattr(msg, name)
                if isinstance(v, bool | int | float):
                    c.setdefault(name, []).append(v)
    return {t: {k: np.asarray(v, dtype=float) for k, v in c.items()} for t, c in cols.items()}


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bench"
        n = write_bag(bag)
        best_ours, best_base, best_ds = np.inf, np.inf, np.inf
        for _ in range(3):
            start = time.perf_counter()
            ours = read_topics(bag)
            best_ours = min(best_ours, time.perf_counter() - start)
            start = time.perf_counter()
            load_bag(bag)
            best_ds = min(best_ds, time.perf_counter() - start)
            start = time.perf_counter()
            base = baseline(bag)
            best_base = min(best_base, time.perf_counter() - start)
        assert np.array_equal(ours["/trms/state"]["pitch"], base["/trms/state"]["pitch"])
        assert np.array_equal(ours["/trms/controller/yaw/status"]["output"], base["/trms/controller/yaw/status"]["output"])
    print(json.dumps({"figure": "bag_to_arrays_100k_messages", "messages": n, "trms_identification_s": round(best_ours, 3),
                      "messages_per_s": round(n / best_ours), "required_messages_per_s": 150_000,
                      "baseline_rosbags_deserialize_s": round(best_base, 3), "baseline_messages_per_s": round(n / best_base),
                      "ratio": round(best_base / best_ours, 1), "dataset_of_the_state_s": round(best_ds, 3)}))


if __name__ == "__main__":
    main()
