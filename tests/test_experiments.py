"""Scripted experiments over DDS, recorded by the recorder node, read back and identified."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from trms_bringup.studies.experiments import plot_static_characteristic, run_experiment, schedule, static_characteristic
from trms_identification.bag import experiment_metadata, typestore
from trms_identification.report import run_report
from trms_sim.model import equilibrium_pitch_locked_yaw

pytestmark = pytest.mark.ros


def test_static_characteristic_of_the_main_rotor_follows_the_model_equilibrium(tmp_path, domain_id):
    sched = schedule("static_main", dwell_s=8.0, levels_v=(-1.0, 1.5))
    bag = run_experiment(sched, tmp_path / "static_main", domain_id=domain_id, timeout_s=300)
    with AnyReader([bag], default_typestore=typestore()) as reader:  # every sample of 88 s at 100 Hz, nothing lost
        stamps = {c.topic: {ts for _, ts, _ in reader.messages(connections=[c])} for c in reader.connections}
    assert len(stamps["/trms/state"]) == 8801 and len(stamps["/trms/rotor_voltage"]) == 8800
    assert experiment_metadata(bag)["profile"]["experiment"] == "static_main"
    char = static_characteristic(bag)
    levels = char["levels"]
    assert [r["u_V"] for r in levels] == [-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 1.0, 0.5, 0.0, -0.5, -1.0]
    assert [r["course"] for r in levels] == ["up"] * 6 + ["down"] * 5
    for r in levels:  # 8 s is not quite enough to settle: within 0.05 rad of the equilibrium
        assert abs(r["output_rad"] - equilibrium_pitch_locked_yaw(r["u_V"])) < 0.05, r
    assert plot_static_characteristic(char, tmp_path / "static.png").read_bytes()[:4] == b"\x89PNG"


def test_step_experiment_of_the_tail_rotor_identifies_and_the_nonlinear_model_matches(tmp_path, domain_id):
    sched = schedule("step_tail", settle_s=5.0, length_s=30.0)
    bag = run_experiment(sched, tmp_path / "step_tail", domain_id=domain_id, timeout_s=300, composed=False)  # a process a node
    rep = run_report(bag, tmp_path / "report", axes=("yaw",))
    yaw = rep["axes"]["yaw"]
    assert "pitch locked" in rep["nonlinear_model"]
    assert yaw["nonlinear_model_fit_percent"] > 97  # the same model, only sensor noise between them
    assert max(m["fit_estimation_percent"] for m in yaw["methods"].values()) > 90
    assert rep["operating_point"]["u_tail_V"] == 0.5
    assert np.isfinite([m["aic"] for m in yaw["methods"].values()]).all()
