"""rosbag2 writing, recovery and reading (trms_identification.bag), checked with rosbags' own reader."""

from __future__ import annotations

import shutil
import sqlite3

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from trms_identification.bag import BagError, BagRecorder, experiment_metadata, read_topics, recover, typestore
from trms_identification.datasets import DatasetError, load, load_bag

STATE = "trms_interfaces/msg/PlantState"
TOPICS = {"/trms/state": STATE, "/trms/controller/pitch/status": "trms_interfaces/msg/ControllerStatus",
          "/trms/setpoint/pitch": "trms_interfaces/msg/AxisSetpoint"}


def _state(k: int, frame: str = "trms", u: float | None = None):
    ts = typestore()
    T, H, PS = (ts.types[n] for n in ("builtin_interfaces/msg/Time", "std_msgs/msg/Header", STATE))
    u1 = 0.5 + 0.01 * k if u is None else u
    msg = PS(header=H(stamp=T(sec=k // 100, nanosec=(k % 100) * 10_000_000), frame_id=frame), pitch=np.sin(0.01 * k),
             pitch_rate=0.1, yaw=0.002 * k, yaw_rate=0.2, has_rotor_states=True, tau_main=0.3, tau_tail=0.4, x_cross=0.5,
             u_main=u1, u_tail=-0.25, flags=k % 16, rejected_commands=k, clipped_commands=7)
    return ts.serialize_cdr(msg, STATE)


def _status(k: int, reason: str):
    ts = typestore()
    T, H, CS = (ts.types[n] for n in ("builtin_interfaces/msg/Time", "std_msgs/msg/Header", "trms_interfaces/msg/ControllerStatus"))
    msg = CS(header=H(stamp=T(sec=k // 100, nanosec=(k % 100) * 10_000_000), frame_id=""), axis=0, mode="fopid", setpoint=0.2,
             measurement=0.01 * k, error=0.2 - 0.01 * k, output=1.0, output_unsaturated=1.5, p_term=0.1, i_term=0.2, d_term=0.3,
             ff_term=0.4, saturated=k % 2 == 0, active=True, reason=reason, skipped_samples=k,
             loop_delay_s=0.001 * k, delay_margin_s=0.1, warning="slow link" if k % 7 == 0 else "")
    return ts.serialize_cdr(msg, "trms_interfaces/msg/ControllerStatus")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_written_bag_reads_back_through_rosbags_and_the_fast_decoder(tmp_path, storage):
    bag = tmp_path / "run"
    rec = BagRecorder(bag, TOPICS, storage=storage, metadata={"rig": "bench", "profile": "step 0 -> 0.2"})
    frames = ["", "trms", "a_longer_frame_id"]  # different CDR layouts in one topic
    for k in range(300):
        rec.write("/trms/state", _state(k, frames[k % 3]))
        rec.write("/trms/controller/pitch/status", _status(k, "x" * (k % 5)))
    rec.close()

    ts = typestore()
    with AnyReader([bag], default_typestore=ts) as reader:  # the independent reader
        msgs = [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
        assert {c.topic: c.msgcount for c in reader.connections}["/trms/state"] == 300
    states = [m for topic, _, m in msgs if topic == "/trms/state"]
    got = read_topics(bag)
    st = got["/trms/state"]
    for name in ("pitch", "yaw", "u_main", "u_tail", "tau_main", "x_cross", "flags", "rejected_commands", "clipped_commands"):
        assert np.array_equal(st[name], [float(getattr(m, name)) for m in states]), name
    assert np.array_equal(st["t"], [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in states])
    assert np.allclose(st["bag_t"], st["t"])  # stamped with the header stamp (plant time)
    cs = got["/trms/controller/pitch/status"]
    assert np.array_equal(cs["measurement"], 0.01 * np.arange(300)) and np.array_equal(cs["saturated"], np.arange(300) % 2 == 0)
    assert np.allclose(cs["loop_delay_s"], 0.001 * np.arange(300))  # the fields after the strings decode too
    assert experiment_metadata(bag) == {"rig": "bench", "profile": "step 0 -> 0.2"}
    assert got["/trms/setpoint/pitch"]["bag_t"].size == 0


def test_dataset_from_a_bag_shifts_the_applied_voltage_to_the_period_it_starts_and_counts_repeats(tmp_path):
    bag = tmp_path / "run"
    rec = BagRecorder(bag, TOPICS)
    for k in range(200):
        rec.write("/trms/state", _state(k, u=float(k)))  # the state at t_k reports the voltage of [t_(k-1), t_k)
        if k == 50:
            rec.write("/trms/state", _state(k, u=float(k)))  # a re-published state
    rec.close()
    ds = load(bag)
    assert ds.report.duplicates == 1 and ds.t.size == 200 and ds.dt == 0.01
    assert np.array_equal(ds.u[:-1, 0], np.arange(1.0, 200.0))  # held from t_k on: the next state's report
    assert np.allclose(ds.pitch, np.sin(0.01 * np.arange(200)))
    assert "pitch_rate" in ds.extras and "pitch_ref" not in ds.extras


def test_recover_keeps_every_flushed_message_of_a_killed_mcap_recording(tmp_path):
    src = tmp_path / "run"
    rec = BagRecorder(src, TOPICS, metadata={"rig": "killed"}, flush_period_s=1e9)
    for k in range(1000):
        rec.write("/trms/state", _state(k))
        if k in (299, 699):
            rec.flush()  # what the wall-clock flush does
    rec._writer.storage.bio.flush()  # whatever else reached the file before the kill
    size = (src / "run.mcap").stat().st_size  # no close(): no summary, no metadata.yaml, like after SIGKILL
    for cut in (size, size - 37, size - 5000):  # also killed in the middle of writing a chunk
        bag = tmp_path / f"cut{cut}"
        bag.mkdir()
        (bag / "run.mcap").write_bytes((src / "run.mcap").read_bytes()[:cut])
        shutil.copy(src / "trms_experiment.yaml", bag)
        report = recover(bag)
        assert report.repaired and report.messages in (700, 1000)
        with AnyReader([bag], default_typestore=typestore()) as reader:
            assert reader.message_count == report.messages
        st = read_topics(bag, ["/trms/state"])["/trms/state"]
        assert np.array_equal(st["rejected_commands"], np.arange(report.messages))  # a prefix, nothing out of place
        assert experiment_metadata(bag) == {"rig": "killed"}
    assert not recover(bag).repaired  # a second call leaves the bag alone


def test_recover_reads_the_committed_part_of_a_killed_sqlite3_recording(tmp_path):
    bag = tmp_path / "run"
    rec = BagRecorder(bag, TOPICS, storage="sqlite3", flush_period_s=1e9)
    for k in range(500):
        rec.write("/trms/state", _state(k))
        if k == 399:
            rec.flush()
    rec._writer.storage.conn.close()  # killed: the open transaction is lost
    shutil.copytree(bag, tmp_path / "copy")
    report = recover(tmp_path / "copy")
    assert report.messages == 400
    assert read_topics(tmp_path / "copy")["/trms/state"]["t"].size == 400
    with sqlite3.connect(tmp_path / "copy" / "run.db3") as db:
        assert db.execute("SELECT COUNT(*) FROM messages").fetchone()[0] == 400


def test_bad_bags_are_refused_with_the_bag_and_the_problem_named(tmp_path):
    bag = tmp_path / "run"
    rec = BagRecorder(bag, TOPICS)
    for k in range(10):
        rec.write("/trms/controller/pitch/status", _status(k, ""))
    rec.close()
    with pytest.raises(DatasetError, match=r"run: /trms/state has 0 message\(s\)"):
        load_bag(bag)
    other = BagRecorder(tmp_path / "other", {"/trms/setpoint/pitch": "trms_interfaces/msg/AxisSetpoint"})
    other.close()
    with pytest.raises(DatasetError, match=r"other: no topic\(s\) /trms/state in the bag \(it has /trms/setpoint/pitch\)"):
        load_bag(tmp_path / "other")
    with pytest.raises(BagError, match="exists already"):
        BagRecorder(bag, TOPICS)
    with pytest.raises(BagError, match="topic '/other' is not recorded"):
        BagRecorder(tmp_path / "b2", TOPICS).write("/other", b"")
    with pytest.raises(BagError, match="unknown message type"):
        BagRecorder(tmp_path / "b3", {"/x": "pkg/msg/Nope"})
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "corrupt.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match=r"corrupt\.mcap: not an MCAP file"):
        read_topics(corrupt)
    with pytest.raises(DatasetError, match="no such bag"):
        load_bag(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(DatasetError, match=r"no \.mcap or \.db3 file"):
        load(empty)
