"""trms-diagnose: its report, the extended parameter file, and what it refuses."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hidden_effects import make_case

from trms_identification.datasets import from_columns, write_csv
from trms_identification.diagnose import diagnose
from trms_identification.diagnose_report import main
from trms_sim import simulate
from trms_sim.effects import build_effects
from trms_sim.params import load_config


def test_command_writes_report_plots_and_an_extended_model_that_reproduces_the_data(tmp_path, capsys):
    case = make_case(1, "open_loop")  # a cross-coupling gain of 1.66
    csv = write_csv(case.data, tmp_path / "run.csv")
    assert main([str(csv), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["verdict"] == "explained"
    [f] = rep["findings"]
    assert (f["effect"], f["channel"]) == ("cross_coupling", "yaw") and f["parameters"]["gain"]["unit"] == "-"
    assert f["gain"]["yaw"] > 2 and "validation windows" in f["evidence"]
    assert rep["fit"]["extended"]["yaw"] > rep["fit"]["nominal"]["yaw"]
    assert "windows" in rep["simulation_scheme"] and "validate" in rep["data_split"]
    for name in rep["plots"]:
        assert (tmp_path / "out" / name).read_bytes()[:4] == b"\x89PNG"
    assert "verdict: explained" in capsys.readouterr().out
    cfg = load_config(tmp_path / "out" / "extended.yaml")  # diagnose, extend: the simulator runs it
    [effect] = build_effects(cfg.effects)
    assert effect.name == "cross_coupling" and effect.gain == pytest.approx(1.66, rel=0.05)
    u = case.data.u[:3000]
    extended = simulate(u, 0.01, params=cfg.params, effects=[effect])
    nominal = simulate(u, 0.01, params=cfg.params)
    truth = simulate(u, 0.01, effects=case.effects)
    assert np.max(np.abs(extended.yaw - truth.yaw)) < 0.2 * np.max(np.abs(nominal.yaw - truth.yaw))


def test_too_short_or_unexcited_data_is_not_identifiable():
    n = 2000
    cols = {"t": 0.01 * np.arange(n), "u_main": np.full(n, 0.5), "u_tail": np.zeros(n), "pitch": np.zeros(n), "yaw": np.zeros(n)}
    assert diagnose(from_columns("short", cols)).verdict == "not_identifiable"  # 20 s: too few windows
    n = 12000
    cols = {"t": 0.01 * np.arange(n), "u_main": np.zeros(n), "u_tail": np.zeros(n), "pitch": np.zeros(n), "yaw": np.zeros(n)}
    d = diagnose(from_columns("still", cols))
    assert d.verdict == "not_identifiable" and "no excitation" in d.reason


def test_bad_input_is_refused_with_the_file_and_the_problem_named(tmp_path, capsys):
    n = 3000
    t = 0.01 * np.arange(n)
    base = np.column_stack([t, np.full(n, 1.0), np.zeros(n), np.zeros(n), np.zeros(n)])
    hot = base.copy()
    hot[1500, 1] = 12.0
    np.savetxt(tmp_path / "hot.csv", hot, delimiter=",", header="t,u_main,u_tail,pitch,yaw", comments="")
    assert main([str(tmp_path / "hot.csv"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "hot.csv: u_main = 12 V at t = 15.000 s is outside the model's range" in err and "--input-scale" in err
    assert not (tmp_path / "o" / "report.json").exists()  # no verdict built on it
    back = base.copy()
    back[2000, 0] = 1.0
    np.savetxt(tmp_path / "back.csv", back, delimiter=",", header="t,u_main,u_tail,pitch,yaw", comments="")
    assert main([str(tmp_path / "back.csv")]) == 2 and "goes backwards" in capsys.readouterr().err
    nan = base.copy()
    nan[100:120, 3] = np.nan
    np.savetxt(tmp_path / "nan.csv", nan, delimiter=",", header="t,u_main,u_tail,pitch,yaw", comments="")
    assert main([str(tmp_path / "nan.csv")]) == 2 and "'pitch' has NaN" in capsys.readouterr().err
    (tmp_path / "cols.csv").write_text("t,u_main,pitch\n0,0,0\n")
    assert main([str(tmp_path / "cols.csv")]) == 2 and "missing column(s) u_tail, yaw" in capsys.readouterr().err
    assert main([str(tmp_path / "none.csv")]) == 2 and "none.csv: cannot read" in capsys.readouterr().err
    assert main([str(tmp_path / "hot.csv"), "--params", str(tmp_path / "nope.yaml")]) == 2
    assert "nope.yaml" in capsys.readouterr().err
