"""The demo's open-loop experiment over DDS: lock-step runs are bit-identical and equal the offline model."""

from __future__ import annotations

import numpy as np
import pytest

from trms_bringup.cli.demo import main as demo_main
from trms_bringup.cli.demo import run_open_loop
from trms_sim import default_params
from trms_sim.plant import PlantSimulator

pytestmark = pytest.mark.ros

CONFIG = {
    "simulator": {
        "clock_mode": "simulated", "rate_hz": 100.0, "substeps": 2,
        "pitch_noise_std_rad": 0.002, "yaw_noise_std_rad": 0.002,
        "encoder_quantum_rad": 2 * np.pi / 4096, "noise_seed": 11,
    },
    "experiment": {"times_s": [0.0, 0.5, 3.0], "u_main_v": [0.0, 1.2, 0.8], "u_tail_v": [0.0, 0.4, -0.3], "duration_s": 6.0},
}


def offline(config) -> np.ndarray:
    """The same experiment stepped in-process with the library, no ROS."""
    sim, exp = config["simulator"], config["experiment"]
    plant = PlantSimulator(default_params(), dt=1 / sim["rate_hz"], substeps=sim["substeps"],
                           noise_std_rad=(sim["pitch_noise_std_rad"], sim["yaw_noise_std_rad"]),
                           quantum_rad=sim["encoder_quantum_rad"], seed=sim["noise_seed"])
    rows = [plant.reading()]
    n = round(exp["duration_s"] * sim["rate_hz"])
    for k in range(n):
        t = k / sim["rate_hz"]
        i = max(j for j, t0 in enumerate(exp["times_s"]) if t0 <= t + 1e-9)
        rows.append(plant.step(exp["u_main_v"][i], exp["u_tail_v"][i]))
    return np.array([[r.t, r.pitch, r.yaw] for r in rows])


def test_two_lock_step_runs_are_bit_identical_and_equal_the_offline_simulation(tmp_path, domain_id):
    a, _ = run_open_loop(CONFIG, tmp_path / "a", domain_id=domain_id)
    _b, _ = run_open_loop(CONFIG, tmp_path / "b", domain_id=domain_id)
    assert (tmp_path / "a" / "open_loop.csv").read_bytes() == (tmp_path / "b" / "open_loop.csv").read_bytes()
    assert len(a["t"]) == 601
    ref = offline(CONFIG)
    assert np.array_equal(a["pitch"], ref[:, 1]) and np.array_equal(a["yaw"], ref[:, 2])
    assert np.ptp(a["pitch"]) > 0.1  # it did move


def test_demo_command_prints_what_happened_and_writes_a_plot(tmp_path, capsys, domain_id):
    assert demo_main(["--open-loop", "--out", str(tmp_path), "--domain-id", str(domain_id)]) == 0
    out = capsys.readouterr().out
    assert "open-loop experiment on the simulator: 4001 samples, 40.00 s of plant time" in out
    assert "lock-step over DDS" in out
    assert (tmp_path / "open_loop.png").read_bytes()[:4] == b"\x89PNG"
