"""trms tune: gains tuned offline on a recorded experiment's model work on the nonlinear plant and load into the node."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from trms_bringup.cli.tune import main
from trms_control.controller import PIDController
from trms_identification.datasets import from_columns, write_csv
from trms_sim.params import load_config
from trms_sim.plant import PlantSimulator


def step_record(path, seconds: float = 40.0):
    """An open-loop main-rotor step (0.5 -> 1.5 V at 10 s), yaw locked, on the nonlinear model, as a CSV."""
    plant = PlantSimulator(load_config(None), lock_yaw=True, noise_std_rad=(5e-4, 0.0), seed=3)
    n = int(seconds / plant.dt)
    t = np.arange(n) * plant.dt
    u = np.where(t < 10.0, 0.5, 1.5)
    pitch = np.empty(n)
    pitch[0] = plant.reading().pitch
    for k in range(n - 1):
        pitch[k + 1] = plant.step(u[k], 0.0).pitch
    cols = {"t": t, "u_main": u, "u_tail": np.zeros(n), "pitch": pitch, "yaw": np.zeros(n)}
    return write_csv(from_columns(str(path), cols), path)


def test_tuned_gains_hold_the_nonlinear_plant_and_are_the_nodes_parameters(tmp_path, capsys):
    data = step_record(tmp_path / "step_main.csv")
    out = tmp_path / "tuning"
    code = main([str(data), "--axis", "pitch", "--mode", "fopid", "--method", "pso", "--criterion", "iae",
                 "--iterations", "6", "--population", "8", "--horizon", "20", "--from", "5", "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    report = json.loads((out / "tuning.json").read_text())
    assert report["model"]["fit_percent"] > 90 and report["evaluations"] == 56
    assert "pitch: FOPID by PSO under IAE" in printed and f"iae {report['criteria']['iae']:.6g}".upper() in printed.upper()
    assert (out / "tuning.png").read_bytes()[:4] == b"\x89PNG"

    # the parameter file is what the controller node loads, and it converts to the tuned law
    from trms_control.nodes.controller import config_from_params

    params = yaml.safe_load((out / "pitch_controller.yaml").read_text())["/**"]["ros__parameters"]
    cfg = config_from_params(params, None)
    assert cfg.kp == pytest.approx(report["parameters"]["kp"]) and cfg.lam == pytest.approx(report["parameters"]["lambda"])

    # model in the loop: the tuned law on the nonlinear plant (not the linear model it was tuned on),
    # from rest to 0.2 rad: it settles, with no more than a modest overshoot
    plant = PlantSimulator(load_config(None), lock_yaw=True)
    ctrl = PIDController(cfg)
    y = [plant.reading().pitch]
    for _ in range(3000):
        y.append(plant.step(ctrl.update(0.2, y[-1]).u, 0.0).pitch)
    y = np.array(y)
    assert abs(y[-500:] - 0.2).max() < 0.004  # within 2 % over the last 5 s
    assert y.max() < 0.2 * 1.5


def test_the_thesis_model_and_bad_input(tmp_path, capsys):
    out = tmp_path / "thesis"
    assert main(["--thesis-model", "--axis", "yaw", "--mode", "iopid", "--method", "nm", "--iterations", "3",
                 "--population", "5", "--horizon", "20", "--out", str(out), "--quiet"]) == 0
    report = json.loads((out / "tuning.json").read_text())
    assert report["model"]["source"] == "thesis eq. 3.2 (azimuth)" and report["bounds"]["kp"] == [0.0, 0.01]
    capsys.readouterr()
    assert main([str(tmp_path / "missing.csv"), "--axis", "pitch", "--out", str(out), "--quiet"]) == 2
    assert "missing.csv" in capsys.readouterr().err
    assert main(["--thesis-model", "--axis", "pitch", "--bounds", "kp=3", "--out", str(out), "--quiet"]) == 2
    assert "'kp=3' is not NAME=LO:HI" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--axis", "pitch"])  # neither data nor the thesis model
