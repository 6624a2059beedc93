"""The whole graph over DDS: simulator, FOPID pitch and IOPID yaw controllers, set-point generator."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from trms_bringup.cli.demo import CLOSED_LOOP_CONFIG
from trms_bringup.closed_loop import run_closed_loop
from trms_identification.bag import experiment_metadata, typestore

pytestmark = pytest.mark.ros


def test_both_axes_settle_and_parameter_changes_are_validated_and_bumpless(tmp_path, domain_id):
    config = yaml.safe_load(CLOSED_LOOP_CONFIG.read_text())
    config["duration_s"] = 50.0
    config["setpoints"]["yaw"]["t0"] = 10.0
    actions = [
        (30.0, "yaw_controller", {"ki": 1.6}),  # valid: applied without a jump
        (32.0, "pitch_controller", {"lambda": 3.0}),  # invalid: refused, nothing changes
        (34.0, "pitch_controller", {"band_low_rad_s": 10.0, "band_high_rad_s": 1.0}),
    ]
    rec = run_closed_loop(config, tmp_path, domain_id=domain_id, actions=actions, timeout_s=300, bag=tmp_path / "bag")
    # the recording is the recorder node's bag, read back: every topic complete from t = 0 to 50 s
    # (at t = 0 more than once: the paused simulator publishes its state again until the recorder has every topic)
    with AnyReader([rec.bag], default_typestore=typestore()) as reader:
        stamps = {c.topic: {ts for _, ts, _ in reader.messages(connections=[c])} for c in reader.connections}
        [cmd] = [c for c in reader.connections if c.topic == "/trms/rotor_voltage"]
        commands = {(ts, reader.deserialize(raw, cmd.msgtype).channels) for _, ts, raw in reader.messages(connections=[cmd])}
    assert all(len(stamps[t]) == 5001 for t in ("/trms/state", "/trms/controller/yaw/status", "/trms/setpoint/pitch", "/clock"))
    assert len(commands) == 2 * 5001  # both channels of every sample
    meta = experiment_metadata(rec.bag)
    assert meta["controller_parameters"]["yaw_controller"]["kp"] == config["yaw_controller"]["kp"]
    t, s = rec.state["t"], rec.state
    assert len(t) == 5001 and t[0] == 0.0

    last = t > 45.0
    assert np.max(np.abs(s["pitch"][last] - 0.2)) < 0.004  # within 2 % of the pitch step
    assert np.max(np.abs(s["yaw"][last] - 0.5)) < 0.01  # within 2 % of the yaw step

    (_, _, _, [ok]), (_, _, _, [bad]), (_, _, _, band) = rec.actions
    assert ok.successful
    assert not bad.successful and "lambda must lie in (0, 2]" in bad.reason
    # set_parameters applies one parameter at a time (as ros2 param set): 10 rad/s < 1000 is a valid
    # band, then 1 rad/s under 10 is refused
    assert band[0].successful and not band[1].successful and "wb < wh" in band[1].reason

    yaw = rec.status["yaw"]
    k = int(np.searchsorted(yaw["t"], 30.0))
    change = next(i for i in range(k, len(yaw["t"]) - 1) if yaw["i"][i + 1] != yaw["i"][i])  # the new gain acts from here on
    steps = np.abs(np.diff(yaw["output"][k - 200:k + 400]))
    assert abs(yaw["i"][k]) > 0.2  # a controller that restarted its integrator would jump by this much (10x the bound below)
    assert steps.max() < 0.02  # V per 10 ms: no jump when the gain changed
    assert change < len(yaw["t"]) - 1

    # the identification report reads the recorded bag (closed-loop data: the controllers' voltages as inputs)
    from trms_identification.report import run_report

    report = run_report(rec.bag, tmp_path / "identification", axes=("pitch",))
    assert report["axes"]["pitch"]["methods"]["oe"]["fit_estimation_percent"] > 80
    assert report["axes"]["pitch"]["nonlinear_model_fit_percent"] > 95  # the simulator's own model

    # and the diagnosis reads it too: the simulator's own nominal model explains it
    from trms_identification.datasets import load_bag
    from trms_identification.diagnosis import diagnose

    assert diagnose(load_bag(rec.bag)).verdict == "none"


def test_one_process_per_node_gives_the_composed_run_bit_for_bit(tmp_path, domain_id):
    config = yaml.safe_load(CLOSED_LOOP_CONFIG.read_text())
    config["duration_s"] = 8.0
    config["setpoints"]["yaw"]["t0"] = 2.0
    composed = run_closed_loop(config, tmp_path / "composed", domain_id=domain_id, timeout_s=200)
    processes = run_closed_loop(config, tmp_path / "processes", domain_id=domain_id, timeout_s=200, composed=False)
    for rec in (composed, processes):
        assert rec.state["t"].size == 801 and rec.status["yaw"]["t"].size == 801
    for name in ("pitch", "yaw", "u_main", "u_tail"):
        assert np.array_equal(composed.state[name], processes.state[name]), name  # lock-step: the same commands, the same run
    assert np.ptp(composed.state["yaw"]) > 0.1  # the yaw step was followed
