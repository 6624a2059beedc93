"""trms compare through the real graph: MIL (the lock-step graph) against HIL (the rig configuration: bridge, controllers,
set-points and recorder in real time against the rig emulator over UDP), the diagnosis of the HIL bag and the retune.

The emulated rig is drawn here, from this file's seed, and written to a parameter file only the emulator reads: the
comparison sees the HIL bag, never the draw."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from trms_bringup.studies.compare import CompareError, _load, compare, like, load_experiment

pytestmark = [pytest.mark.ros, pytest.mark.cost(50)]


def _trajectory_rms_rad(out) -> tuple[float, float]:
    """RMS (rad) of HIL minus MIL per axis, the records laid over each other at their first step."""
    mil = _load(out / "mil" / "bag")
    hil = like(_load(out / "hil" / "bag"), mil)
    n = min(mil.t.size, hil.t.size)
    e = hil.y[:n] - mil.y[:n]
    return float(np.sqrt(np.mean(e[:, 0] ** 2))), float(np.sqrt(np.mean(e[:, 1] ** 2)))


def test_mil_and_hil_agree_on_the_nominal_emulator(tmp_path):
    exp = load_experiment(None, None, 40.0)
    r = compare(exp, tmp_path, progress=False)
    assert [row["step"] for row in r["mil"]] == [row["step"] for row in r["hil"]]
    for m, h in zip(r["mil"], r["hil"], strict=True):  # the same steps, the same responses
        assert abs(h["itae"] - m["itae"]) <= 0.1 * m["itae"] + 0.05, (m, h)
        # 3 points, or 15 % of a large overshoot: the yaw step starts from the limit cycle on the encoder's counts,
        # in whatever phase real time gives it (44.0 % in MIL against 49.7 % in one HIL run, its ITAE 6 % apart)
        assert abs(h["overshoot_pct"] - m["overshoot_pct"]) <= max(3.0, 0.15 * m["overshoot_pct"]), (m, h)
    assert abs(r["cost_hil"] - r["cost_mil"]) <= 0.1 * r["cost_mil"]
    pitch, yaw = _trajectory_rms_rad(tmp_path)
    # the encoder's 1.5 mrad counts, and yaw's limit cycle on them: a yaw step starts from it in whatever phase real
    # time gives it, and the 0.5 rad step's overshoot may differ as allowed above (6.6 points of 44 %: 33 mrad).
    # Four HIL runs beside two CPU-bound processes: pitch 0.43-0.73 mrad; yaw 3.1, 8.8, 10.2 and 12.3 mrad, most of
    # it in the 10 s around the 0.5 rad step (16-17 mrad RMS there in two runs, 3.6 in another)
    assert pitch < 0.002 and yaw < 0.02, (pitch, yaw)
    # the bridge's conversion and timing add nothing the diagnosis would name as a cause
    assert r["diagnosis"]["findings"] == [], r["diagnosis"]
    for name in ("compare.md", "compare.json", "compare.png", "diagnosis/report.md"):
        assert (tmp_path / name).stat().st_size > 0


def _drawn_rig(path, seed: int) -> dict:
    """A rig several things off at once: a main-rotor dead zone, a yaw cable, a heavier yaw friction."""
    rng = np.random.default_rng(seed)
    truth = {"dead_zone": float(rng.uniform(0.12, 0.2)), "stiffness": float(rng.uniform(0.015, 0.03)),
             "rest_rad": float(rng.uniform(-0.15, 0.15)), "B1phi_factor": float(rng.uniform(1.0, 1.2))}
    from trms_sim.params import default_params

    b1phi = default_params().B1phi * truth["B1phi_factor"]
    path.write_text(yaml.safe_dump({
        "name": "a rig drawn by the test", "base": "feedback_33_220", "parameters": {"B1phi": b1phi},
        "effects": {"dead_zone": {"channel": "main", "threshold_v": truth["dead_zone"]},
                    "yaw_cable": {"stiffness_nm_per_rad": truth["stiffness"], "rest_rad": truth["rest_rad"]}}}))
    return truth


def test_the_comparison_names_the_drawn_rig_and_the_retune_lowers_its_cost(tmp_path):
    rig = tmp_path / "secret" / "rig.yaml"
    rig.parent.mkdir()
    truth = _drawn_rig(rig, 20261218)
    out = tmp_path / "compare"
    r = compare(load_experiment(None), out, model_file=str(rig), improve=True, progress=False)
    # MIL and HIL differ where the rig says: pitch lags behind the dead zone, yaw is held by the cable
    pitch, yaw = _trajectory_rms_rad(out)
    assert pitch > 0.003 and yaw > 0.02, (pitch, yaw)
    named = {f.split(":")[0] for f in r["diagnosis"]["findings"]}
    assert {"dead_zone on main", "yaw_cable on yaw"} <= named, (r["diagnosis"], truth)
    dz = next(f for f in r["diagnosis"]["findings"] if f.startswith("dead_zone on main"))
    assert abs(float(dz.split("threshold_v ")[1].split()[0]) - truth["dead_zone"]) < 0.3 * truth["dead_zone"], (dz, truth)
    imp = r["improve"]
    assert imp["done"], imp
    assert imp["extended_cost_new"] < imp["extended_cost_old"]
    assert imp["rig_cost_after"] < imp["rig_cost_before"], imp  # better on the rig itself, not only on the model
    assert (out / "improved_controllers.yaml").exists() and (out / "hil_improved" / "bag" / "metadata.yaml").exists()


def test_an_earlier_comparison_is_not_overwritten_unasked(tmp_path):
    (tmp_path / "mil").mkdir()
    with pytest.raises(CompareError, match="earlier comparison"):
        compare(load_experiment(None), tmp_path, progress=False)
    assert (tmp_path / "mil").is_dir()


def test_a_bad_experiment_is_named(tmp_path):
    bad = tmp_path / "exp.yaml"
    bad.write_text("duration_s: 60\nsetpoints: {pitch: {shape: zigzag}}\n")
    with pytest.raises(CompareError, match=r"exp\.yaml"):
        load_experiment(bad)
    with pytest.raises(CompareError, match="at least 30 s"):
        load_experiment(None, None, 10.0)
