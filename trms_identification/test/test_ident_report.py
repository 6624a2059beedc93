"""The identification report (trms identify) and the bag export (trms bag export) on data of known models."""

from __future__ import annotations

import json
from pathlib import Path

import control as ct
import numpy as np
import pytest

from trms_identification.cli import bag_to_csv_main, identify_main
from trms_identification.datasets import load_bag, load_csv
from trms_identification.report import run_report

DT = 0.01
TRUE_PITCH = ct.tf([0.4], [0.2182, 0.2785, 0.8832, 1.0])  # eq. 3.1's dynamics, gain in rad/V


def _csv(path, *, tail_constant=True, seed=0):
    rng = np.random.default_rng(seed)
    n = 6000
    bits = np.repeat(rng.integers(0, 2, n // 100 + 1), 100)[:n]
    u_main = 0.5 + 1.0 * bits
    u_tail = np.zeros(n) if tail_constant else 0.5 + 0.5 * np.repeat(rng.integers(0, 2, n // 200 + 1), 200)[:n]
    t = DT * np.arange(n)
    pitch = 0.2 + ct.forced_response(ct.sample_system(TRUE_PITCH, DT, "zoh"), t, u_main - u_main[0]).outputs
    pitch = pitch + rng.normal(0, 0.002, n)
    rows = np.column_stack([t, u_main, u_tail, pitch, np.zeros(n)])
    np.savetxt(path, rows, delimiter=",", header="t,u_main,u_tail,pitch,yaw", comments="")
    return path


def test_report_compares_five_models_and_the_oe_fit_finds_the_true_poles(tmp_path):
    src = _csv(tmp_path / "prbs.csv")
    rep = run_report(src, tmp_path / "out", split=0.7)
    pitch = rep["axes"]["pitch"]
    assert set(pitch["methods"]) == {"oe", "arx", "armax", "fo1", "fo2"}
    oe = pitch["methods"]["oe"]
    assert oe["fit_estimation_percent"] > 95 and oe["fit_validation_percent"] > 95
    assert pitch["best"] in ("oe", "armax")
    assert rep["axes"]["yaw"]["identifiable"] is False and "not identifiable" in rep["axes"]["yaw"]["reason"]
    saved = json.loads((tmp_path / "out" / "report.json").read_text())
    assert saved["axes"]["pitch"]["methods"]["oe"] == oe
    for name in pitch["plots"]:
        assert (tmp_path / "out" / name).read_bytes()[:4] == b"\x89PNG"
    md = (tmp_path / "out" / "report.md").read_text()
    assert "| oe | OE 3 poles" in md and "Not identifiable" in md


def test_oe_model_of_the_report_has_the_poles_of_the_plant(tmp_path):
    from trms_identification.report import identify_axis

    results, failures = identify_axis(load_csv(_csv(tmp_path / "prbs.csv")), "pitch")
    oe = next(r for r in results if r.method == "oe")
    assert np.allclose(np.sort_complex(oe.model.tf.poles()), np.sort_complex(TRUE_PITCH.poles()), rtol=0.03)
    assert not failures or set(failures) <= {"arx"}


def test_identify_command_reports_bad_input_with_the_file_named(tmp_path, capsys):
    assert identify_main([str(tmp_path / "missing.csv"), "--out", str(tmp_path / "o")]) == 2
    assert "missing.csv: cannot read" in capsys.readouterr().err
    (tmp_path / "bad.csv").write_text("t,u_main,pitch\n0,0,0\n")
    assert identify_main([str(tmp_path / "bad.csv")]) == 2
    assert "missing column(s) u_tail, yaw" in capsys.readouterr().err
    assert identify_main([str(_csv(tmp_path / "ok.csv")), "--axes", "roll"]) == 2


def test_bag_to_csv_writes_what_the_bag_loader_reads(tmp_path, capsys):
    from trms_identification.bag import BagRecorder, typestore

    ts = typestore()
    T, H, PS = (ts.types[n] for n in ("builtin_interfaces/msg/Time", "std_msgs/msg/Header", "trms_interfaces/msg/PlantState"))
    rec = BagRecorder(tmp_path / "bag", {"/trms/state": "trms_interfaces/msg/PlantState"})
    for k in range(500):
        m = PS(header=H(stamp=T(sec=k // 50, nanosec=(k % 50) * 20_000_000), frame_id=""), pitch=0.001 * k, pitch_rate=0.0,
               yaw=-0.002 * k, yaw_rate=0.0, has_rotor_states=False, tau_main=0.0, tau_tail=0.0, x_cross=0.0, u_main=np.sin(0.1 * k),
               u_tail=0.3, flags=0, rejected_commands=0, clipped_commands=0)
        rec.write("/trms/state", ts.serialize_cdr(m, "trms_interfaces/msg/PlantState"))
    rec.close()
    assert bag_to_csv_main([str(tmp_path / "bag"), str(tmp_path / "out.csv")]) == 0
    assert "resampled" in capsys.readouterr().out  # 50 Hz in the bag, 100 Hz asked for
    a, b = load_bag(tmp_path / "bag"), load_csv(tmp_path / "out.csv")
    assert a.t.size == b.t.size == 999
    assert np.array_equal(a.u, b.u) and np.array_equal(a.y, b.y)
    assert pytest.approx(b.pitch[2]) == 0.001  # linearly interpolated at 0.02 s


REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"


@pytest.mark.skipif(not REAL.is_dir(), reason="shared/data/real is not beside the repository")
def test_report_runs_on_the_real_rig_open_loop_steps(tmp_path):
    rep = run_report(REAL / "aero_open_loop_steps.csv", tmp_path, input_scale=0.25)
    assert "resampled" in rep["data"]  # 500 Hz in the file
    for axis in ("pitch", "yaw"):
        entry = rep["axes"][axis]
        assert entry["identifiable"] and entry["best"] in entry["methods"]
        assert max(m["fit_estimation_percent"] for m in entry["methods"].values()) > 40
    assert "clipped" not in rep["nonlinear_model"]  # 10 V x 0.25 is inside the model's range
    assert (tmp_path / "yaw_three_models.png").exists()


def test_an_unstable_identified_model_is_a_failed_fit_not_a_fit_of_minus_millions():
    from trms_identification.identify import ArxModel
    from trms_identification.report import unstable_pole

    assert unstable_pole(ArxModel(np.array([1.0, -1.002]), np.array([0.01]), 1, DT), DT).real == pytest.approx(1.002)
    assert unstable_pole(ArxModel(np.array([1.0, -0.99]), np.array([0.01]), 1, DT), DT) is None
    from trms_identification.identify import OutputErrorModel

    rhp = OutputErrorModel(ct.tf([1.0], [1.0, -0.5, 1.0]), DT, 0.0, 0)  # poles 0.25 +- 0.97j: growing
    assert abs(unstable_pole(rhp, DT)) > 1.0 and unstable_pole(OutputErrorModel(TRUE_PITCH, DT, 0.0, 0), DT) is None


@pytest.mark.slow
def test_a_closed_loop_record_is_named_and_held_voltages_are_not(tmp_path):
    """A record under PID on both axes (the truth plant's controller: the voltage computed from the reading) is named
    closed loop, with what that means for each method and what fits; the same rig under held random voltages is not;
    a gap in a record is given in seconds from its start, not in the source's stamps."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    import truth_plant

    from trms_identification.datasets import write_csv
    from trms_identification.report import closed_loop_evidence

    closed = truth_plant.draw_case(3, "clean", excitation="closed_loop", duration_s=90.0, noise_rad=0.002)
    opened = truth_plant.draw_case(3, "clean", excitation="open_loop", duration_s=90.0, noise_rad=0.002)
    assert closed_loop_evidence(closed.data)["closed_loop"] and not closed_loop_evidence(opened.data)["closed_loop"]
    rep = run_report(write_csv(closed.data, tmp_path / "closed.csv"), tmp_path / "out")
    assert rep["loop"]["closed_loop"] and "yaw axis integrates" in rep["loop"]["meaning"]["nonlinear"]
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## A closed-loop record" in md and "set-point" in md
    for methods in (rep["axes"][a].get("methods", {}) for a in ("pitch", "yaw")):
        assert all(m["fit_estimation_percent"] > -1000 for m in methods.values())  # an unstable model is failed, not listed
    t = 1.797e9 + DT * np.arange(300)  # a real-time bag's stamps are wall-clock seconds
    t[150:] += 0.05
    cols = {"t": t, "u_main": np.ones(300), "u_tail": np.zeros(300), "pitch": np.zeros(300), "yaw": np.zeros(300)}
    from trms_identification.datasets import from_columns

    ds = from_columns("gap", cols)
    assert ds.t[0] == 0.0 and ds.report.gaps == [(pytest.approx(1.49), pytest.approx(1.55))]
    assert "1.490-1.550 s" in ds.report.summary() and "1797000000.000 s" in ds.report.summary()
