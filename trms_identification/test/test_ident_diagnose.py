"""trms diagnose: its report, the extended parameter file, and what it refuses."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hidden_effects import make_case

from trms_identification.datasets import from_columns, write_csv
from trms_identification.diagnosis import Finding, calibrate, candidates, change_point, diagnose, pure_simulation_rms
from trms_identification.diagnosis.cli import main
from trms_identification.diagnosis.findings import note_admission
from trms_identification.diagnosis.fitting import RESIDUAL_CAP, lsq, overrides, residuals
from trms_identification.diagnosis.report import parameters_text
from trms_identification.diagnosis.statistics import few_windows_vouch, noise_level, paired_test
from trms_identification.diagnosis.windows import ABOVE_NOISE_MIN, Windows, gain, zoh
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


def test_a_wrong_parameter_is_a_finding_in_the_spec_form_and_extended_yaml_carries_it(tmp_path):
    case = make_case(103, "open_loop", 120.0, n_effects=0, n_groups=2)  # pitch inertia and yaw inertia off
    csv = write_csv(case.data, tmp_path / "run.csv")
    assert main([str(csv), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["verdict"] == "explained"
    pitch = next(f for f in rep["findings"] if f["channel"] == "pitch")
    assert pitch["effect"] == "parameter" and pitch["group"] == "pitch_inertia"
    entry = pitch["parameters"]["I1"]
    assert set(entry) == {"value", "nominal", "ci95", "unit"} and entry["unit"] == "kg m^2" and entry["nominal"] == 0.068
    true_i1 = 0.068 * case.factors["I1"]
    assert entry["value"] == pytest.approx(true_i1, rel=0.02) and entry["ci95"][0] < entry["value"] < entry["ci95"][1]
    assert not entry["ci95"][0] <= entry["nominal"] <= entry["ci95"][1]  # named: its interval leaves the nominal value out
    assert pitch["gain"]["pitch"] > 10 and "validation windows" in pitch["evidence"]
    assert "the record fixes their ratios only" in pitch["evidence"]  # a1, b1, Mg, B1psi, B2psi, I1: one common factor
    yaw = next(f for f in rep["findings"] if f["channel"] == "yaw")
    assert "one factor" not in yaw["evidence"]
    assert all(f["effect"] == "parameter" for f in rep["findings"])  # no effect blamed
    cfg = load_config(tmp_path / "out" / "extended.yaml")  # the corrected parameters run as any parameter file
    assert cfg.params.I1 == pytest.approx(entry["value"], rel=1e-5) and not cfg.effects
    u = case.data.u[:3000]
    truth = simulate(u, 0.01, params=load_config().params.replace(**{k: getattr(load_config().params, k) * f
                                                                      for k, f in case.factors.items()}))
    extended, nominal = simulate(u, 0.01, params=cfg.params), simulate(u, 0.01)
    assert np.max(np.abs(extended.pitch - truth.pitch)) < 0.2 * np.max(np.abs(nominal.pitch - truth.pitch))


def test_a_main_thrust_finding_gives_the_beam_it_cannot_be_told_from():
    """The pitch's equation is the same with a1, b1, Mg, B1psi, B2psi and I1 times one factor: a main rotor 12 %
    weaker is said to be as well a rotor of nominal thrust on a beam heavier by 1/0.88 in gravity, inertia and
    friction."""
    from trms_identification.diagnosis.findings import pitch_scale_text

    text = pitch_scale_text({"a1": 0.88, "b1": 0.88})
    assert "nominal thrust" in text and "x 1.14" in text
    assert "x 1.14" not in pitch_scale_text({"Mg": 0.88})


def test_a_findings_line_gives_a_terms_interval_without_a_nominal_value():
    """A missing term has no nominal value (the nominal model lacks it); its interval is still given. Reports with a
    term and an interval once failed to be written (KeyError)."""
    term = parameters_text({"tau2": {"value": -0.0545, "ci95": [-0.0576, -0.0514], "unit": "N m"}})
    assert term == "tau2 = -0.0545 N m (95 % -0.0576..-0.0514)"
    wrong = parameters_text({"I1": {"value": 0.1, "nominal": 0.068, "ci95": [0.09, 0.11], "unit": "kg m^2"},
                             "B1psi": {"value": 0.5, "nominal": 0.006, "ci95": None, "unit": "N m s/rad"}}, ["B1psi"])
    assert wrong == ("I1 = 0.1 kg m^2 (nominal 0.068, 95 % 0.09..0.11), "
                     "B1psi = 0.5 N m s/rad (nominal 0.006) [at the search's bound: not a physical estimate]")


def test_calibration_fits_every_parameter_at_once_and_flags_a_bound():
    case = make_case(101, "closed_loop_calm", 180.0, n_effects=0, n_groups=3)  # main lag, main and tail thrust off
    p, rec = calibrate(case.data, starts=2)  # every calibrated parameter at once
    assert rec["status"] == "converged" and rec["fit_after"]["pitch"] > max(95.0, rec["fit_before"]["pitch"] + 10)
    assert "least squares" in rec["method"] and len(rec["starts"]) == 4  # two starts, each sign of kc
    nominal = load_config().params
    assert p.T11 == pytest.approx(nominal.T11 * case.factors["T11"], rel=0.05)
    lo, hi = rec["parameters"]["T11"]["ci95"]
    assert lo < p.T11 < hi
    # the main rotor's torque at tau = 1 (the tail's trades against the cross reaction in a closed yaw loop)
    assert p.a1 + p.b1 == pytest.approx((nominal.a1 + nominal.b1) * case.factors["a1"], rel=0.05)
    assert rec["fit_after"]["yaw"] > rec["fit_before"]["yaw"]
    p, rec = calibrate(case.data, names=("T11",), starts=1, bound_factor=1.05)  # the truth (x 1.18) lies outside
    assert rec["status"] == "at_bound" and rec["at_bound"] == ["T11"] and rec["parameters"]["T11"]["at_bound"]
    assert p.T11 == pytest.approx(1.1 * 1.05, rel=1e-3) and "not physical estimates" in rec["message"]


def test_whole_record_calibration_lowers_the_error_of_one_simulation_of_the_record():
    case = make_case(122, "open_loop", 60.0, n_effects=0, n_groups=2)  # main rotor lag and thrust off
    before = pure_simulation_rms(case.data)
    p, rec = calibrate(case.data, whole=True, names=("T11", "b1", "a1"), starts=1)
    after = pure_simulation_rms(case.data, p)
    assert "whole record" in rec["method"] and rec["parameters"]["T11"]["ci95"] is None  # one window: no interval
    assert after["pitch"] < 0.2 * before["pitch"]
    assert p.T11 == pytest.approx(1.1 * case.factors["T11"], rel=0.05)


REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
AERO = ["--input-limit", "24", "--input-scale", "0.104", "--window", "3", "--quiet"]


@pytest.mark.slow
@pytest.mark.skipif(not REAL.is_dir(), reason="shared/data/real is not beside the repository")
def test_known_changes_on_the_real_rig_are_named_as_the_right_kind_of_parameter(tmp_path):
    """One rig, one controller, calibrated on the nominal record. The added-mass record is the nominal one
    until the mass is put on the hovering beam (the pitch leaves its set-point at 32.3 s, the main rotor's
    holding voltage rises from 11.6 to 16.3 V; the report says where the error changes): that first part names
    nothing against the calibrated model;
    the whole record comes out as inertia (a friction at the search's bound is flagged there, not an
    estimate), the added friction as friction; no vocabulary effect on either."""
    assert main([str(REAL / "aero_pid_nominal.csv"), *AERO, "--calibrate", "--out", str(tmp_path / "nominal")]) == 0
    calibrated = str(tmp_path / "nominal" / "calibrated.yaml")
    reports = {}
    for run, part in (("added_mass", []), ("friction", []), ("before", ["--to", "32"])):
        record = "friction" if run == "friction" else "added_mass"
        assert main([str(REAL / f"aero_pid_{record}.csv"), *AERO, "--params", calibrated, *part, "--out", str(tmp_path / run)]) == 0
        reports[run] = json.loads((tmp_path / run / "report.json").read_text())
    kinds = {run: {f["group"]: bool(f.get("at_bound")) for f in rep["findings"]} for run, rep in reports.items()}
    for run in ("added_mass", "friction"):
        rep = reports[run]
        assert rep["findings"] and all(f["effect"] == "parameter" for f in rep["findings"])
        within = all(v["extended_times_noise"] <= 5.0 for v in rep["left"].values())  # the verdict says how much is left
        assert rep["verdict"] == ("explained" if within else "partly_explained")
    assert {"pitch_inertia"} <= set(kinds["added_mass"])
    assert all(g in ("pitch_inertia", "yaw_inertia", "gravity") or at_bound for g, at_bound in kinds["added_mass"].items())
    assert not reports["before"]["findings"]
    assert 30.0 <= reports["added_mass"]["change_point"]["at_s"] <= 36.0  # said in the report: the mass went on at 32.3 s
    assert reports["before"]["change_point"] is None
    assert "pitch_friction" in kinds["friction"]  # the added friction, named as friction
    # A known miss since the backlash became a gear play after the rotor's lag (2026-12-23): the friction record's yaw,
    # which no account brings below 280 times the 0.1 mrad quantum, takes a main backlash (1.3 V) or, as fitted on
    # parts, a yaw inertia "change" at 24 s beside a pitch inertia; the rig had friction added throughout
    extra = set(kinds["friction"]) - {"pitch_friction", "yaw_friction"}
    change = reports["friction"]["change_point"]
    if change is not None or extra:
        pytest.xfail(f"the friction record also names {sorted(extra)} and a change {change and change.get('group')} "
                     f"at {change and change.get('at_s')} s (friction was added throughout)")


@pytest.mark.skipif(not REAL.is_dir(), reason="shared/data/real is not beside the repository")
def test_the_real_rigs_rate_columns_are_not_late_and_stay_the_windows_start():
    """The real rig's pitch and yaw rates are not behind their angles' derivatives (a late column, as the truth
    plant's filtered differences are, gives the pitch's start to the angle: windows.RATE_FROM_ANGLE_IF_LATE)."""
    from trms_identification.datasets import load_csv
    from trms_identification.diagnosis.windows import rate_lag_s
    from trms_sim.params import default_params

    for name in ("nominal", "added_mass", "friction"):
        ds = load_csv(REAL / f"aero_pid_{name}.csv")
        assert all(abs(rate_lag_s(ds, i)) < 0.003 for i in (0, 1)), name
        assert Windows(ds, default_params(), 3.0, False, False).rate_source == {"pitch": "column", "yaw": "column"}


def test_the_command_refuses_a_time_range_without_samples(tmp_path, capsys):
    csv = write_csv(make_case(1, "open_loop", 30).data, tmp_path / "run.csv")
    assert main([str(csv), "--from", "20", "--to", "10"]) == 2
    assert "--to 10 s is not after --from 20 s" in capsys.readouterr().err
    assert main([str(csv), "--from", "40", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "run.csv: no samples between --from and --to" in err and "from 0 s to 29.99 s" in err
    assert not (tmp_path / "o").exists()


def test_a_finding_accepted_over_two_folds_says_so_in_its_evidence():
    """The p of a finding's evidence is taken over its validation windows after the final refit; with three
    of them it cannot go below 0.125, so a finding that the two-fold test accepted says which test did."""
    def finding(effect, channel, p, group=""):
        return Finding(effect, channel, {}, {"pitch": 50.0}, "lower error in 3 of 3 validation windows (p = 0.1)", p, group=group)
    dz, grav, ok, other = (finding("dead_zone", "main", 0.125), finding("parameter", "pitch", 0.125, "gravity+pitch_inertia"),
                           finding("backlash", "tail", 0.001), finding("input_delay", "main", 0.125))
    tested = [{"effect": "dead_zone", "channel": "main", "p_value": 0.125, "folds": 1},
              {"effect": "dead_zone", "channel": "main", "p_value": 0.0156, "folds": 2},
              {"effect": "parameter", "channel": "pitch", "group": "pitch_inertia", "p_value": 0.0078, "folds": 2},
              {"effect": "backlash", "channel": "tail", "p_value": 0.001, "folds": 1},
              {"effect": "input_delay", "channel": "main", "p_value": 0.0156, "folds": 2, "path": 2},  # a path not kept
              {"effect": "input_delay", "channel": "main", "p_value": 0.3, "folds": 2}]
    note_admission([dz, grav, ok, other], tested, path=1, alpha=0.05)
    assert dz.evidence.endswith("accepted by the test over both folds (fitted on either half of the windows, judged on the other: "
                                "p = 0.016)")
    assert "both folds" in grav.evidence and "p = 0.0078" in grav.evidence
    assert "both folds" not in ok.evidence and "both folds" not in other.evidence


def test_a_candidate_met_in_a_few_windows_is_vouched_for_by_them_alone():
    """A yaw stop the beam met in three windows changes too few for the signed-rank test to pass whatever the data
    (p >= 2^-3 over them); over both folds, every window it changes by ten times the noise's cost of a window or
    more must improve, at least one in each fold, and what it costs elsewhere stay below one such window. The
    differences are truth-plant seed 255's (in units of the noise's cost of a window)."""
    val = np.r_[4283.8, np.zeros(16)]
    est = np.r_[2184.1, 98.7, -0.13, np.zeros(14)]
    assert not paired_test(np.r_[val, est])[1] < 0.05 and few_windows_vouch(val, est, 1.0)
    assert not few_windows_vouch(val, np.r_[2184.1, -98.7, np.zeros(15)], 1.0)  # one changed window worse
    assert not few_windows_vouch(np.zeros(17), est, 1.0)  # no validation window changed: nothing predicted there
    assert not few_windows_vouch(val, np.zeros(17), 1.0)  # ... nor in the estimation fold
    assert not few_windows_vouch(val, np.r_[2184.1, 98.7, -4.0 * np.ones(5), np.zeros(10)], 1.0)  # 20 worse elsewhere
    assert not few_windows_vouch(val, np.r_[2184.1, 98.7, 50.0, 40.0, np.zeros(13)], 1.0)  # five changed: the rank test's
    assert not few_windows_vouch(val / 1000.0, est / 1000.0, 1.0)  # within ten times the noise: nothing changed
    findings = [Finding("yaw_stopper", "yaw", {}, {"yaw": 90.0}, "lower error in 1 of 1 validation windows (p = 0.5)", 0.5)]
    note_admission(findings, [{"effect": "yaw_stopper", "channel": "yaw", "p_value": 0.054, "folds": 2, "few_windows": True}],
                   path=1, alpha=0.05)
    assert "accepted by the few windows it changes" in findings[0].evidence, findings[0].evidence


def test_a_term_accepted_over_two_folds_is_not_eliminated_by_one():
    """30 s in windows of 3 s: three validation windows, whose test alone cannot go below p = 0.125. Both
    wrong inertias are accepted over two folds, and both stay: backward elimination judged them by the
    validation windows alone before, and took the yaw inertia out."""
    case = make_case(103, "open_loop", 30.0, n_effects=0, n_groups=2)  # pitch inertia x 0.71, yaw inertia x 1.15
    d = diagnose(case.data, window_s=3.0)
    named = {f.group: f for f in d.findings}
    assert set(named) == {"pitch_inertia", "yaw_inertia"} and "3) validate" in d.split
    for group, name, nominal in (("pitch_inertia", "I1", 0.068), ("yaw_inertia", "I2", 0.02)):
        assert named[group].parameters[name]["value"] == pytest.approx(nominal * case.factors[name], rel=0.05)
        assert "both folds" in named[group].evidence


@pytest.mark.parametrize("num, den", [((0.9,), (1.0, 0.8)), ((0.55,), (1.0, 1 / 1.1 + 0.5, 0.5 / 1.1)), ((2.0,), (1.0, 30.0, 200.0)),
                                      ((1.0,), (1.0, 2.0, 1.0)), ((1.0, 2.0), (1.0, 3.0, 2.0))])
def test_the_rotor_models_closed_form_zoh_matches_scipy(num, den):
    """The closed-form zero-order hold of the rotor and cross-reaction filters (and the fallback for
    repeated poles or a numerator with a zero) gives scipy's coefficients."""
    from scipy import signal

    n, d = zoh.__wrapped__(num, den, 0.01)
    n_ref, d_ref, _ = signal.cont2discrete((list(num), list(den)), 0.01, method="zoh")
    np.testing.assert_allclose(np.squeeze(n), np.squeeze(n_ref), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(d, d_ref, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("low_v", [1.0, 0.0])
def test_a_dead_zone_the_voltage_never_enters_is_named_as_the_offset_it_shows(low_v):
    """Main voltage held in [low_v, 1.8] V over a 0.4 V dead zone: from 1.0 V up the data never enters it, so
    the finding says it shows only a voltage offset (a weaker thrust curve there, or a heavier beam at one
    hover, looks the same); from 0 V up it does, and the finding says nothing of the kind."""
    rng = np.random.default_rng(7)
    n, hold = 9000, 200
    u = np.column_stack([np.repeat(rng.uniform(low_v, 1.8, n // hold), hold), np.repeat(rng.uniform(-0.6, 0.6, n // hold), hold)])
    r = simulate(u, 0.01, effects=build_effects({"dead_zone": {"channel": "main", "threshold_v": 0.4}}))
    cols = {"t": 0.01 * np.arange(n), "u_main": u[:, 0], "u_tail": u[:, 1], "pitch": r.pitch[:n] + rng.normal(0, 0.002, n),
            "yaw": r.yaw[:n] + rng.normal(0, 0.002, n)}
    d = diagnose(from_columns("dead zone", cols))
    [f] = [f for f in d.findings if f.effect == "dead_zone"]
    assert f.channel == "main" and f.parameters["threshold_v"]["value"] == pytest.approx(0.4, rel=0.05)
    assert ("shows only a voltage offset of 0.4" in f.evidence) == (low_v > 0.4)


def test_a_change_within_the_record_is_where_every_window_after_costs_more_than_every_one_before():
    """The rule on window costs: a jump with six windows or more on each side is a change (up or down, at the
    boundary with the largest ratio); a drift that grows by degrees, a few bad windows on both sides, or a
    jump with fewer than six windows on a side is not."""
    t0 = 5.0 * np.arange(16)
    t1 = t0 + 4.99
    rng = np.random.default_rng(3)
    low, high = rng.uniform(0.01, 0.02, 16), rng.uniform(0.2, 0.4, 16)
    c = change_point(np.r_[low[:7], high[7:]], t0, t1)
    assert c is not None and (c["at_s"], c["error"], c["windows_before"], c["windows_after"]) == (35.0, "rises", 7, 9)
    assert c["last_window_before_s"] == [30.0, 34.99] and c["cost_ratio"] >= 10
    c = change_point(np.r_[high[:9], low[9:]], t0, t1)
    assert c is not None and (c["at_s"], c["error"]) == (45.0, "falls")
    assert change_point(np.linspace(0.01, 1.0, 16), t0, t1) is None  # a drift: neighbours differ by little
    spikes = low.copy()
    spikes[[2, 11]] = 1.0  # a stop met twice
    assert change_point(spikes, t0, t1) is None
    assert change_point(np.r_[low[:5], high[5:]], t0, t1) is None  # five windows before: too few to diagnose alone
    two = change_point(np.r_[np.full(7, 0.01), 0.08, np.full(8, 1.0)], t0, t1)  # x 8 at 35 s, x 12.5 at 40 s
    assert (two["at_s"], two["cost_ratio"]) == (40.0, 12.5)


def test_a_parameter_changed_during_the_record_is_reported_with_where_it_changed(tmp_path, capsys):
    """120 s of held random voltages; at 60 s the beam gets heavier (Mg x 1.6), simulated on from the state
    it had: the report says the error changes there and to diagnose each part. The same record without the
    change says nothing of the kind."""
    rng = np.random.default_rng(11)
    n, hold, k = 12000, 200, 6000
    u = np.column_stack([np.repeat(rng.uniform(0.0, 1.6, n // hold), hold), np.repeat(rng.uniform(-0.6, 0.6, n // hold), hold)])
    first = simulate(u[:k], 0.01)
    heavier = simulate(u[k:], 0.01, params={**load_config(None).params.as_dict(), "Mg": 1.6 * 0.32}, x0=first.x[-1], t0=0.01 * k)
    same = simulate(u[k:], 0.01, x0=first.x[-1], t0=0.01 * k)
    for second, changed in ((heavier, True), (same, False)):
        y = np.vstack([first.y[:k], second.y[:-1]]) + rng.normal(0, 0.002, (n, 2))
        cols = {"t": 0.01 * np.arange(n), "u_main": u[:, 0], "u_tail": u[:, 1], "pitch": y[:, 0], "yaw": y[:, 1]}
        csv = write_csv(from_columns("run", cols), tmp_path / f"run_{changed}.csv")
        assert main([str(csv), "--no-parameters", "--quiet", "--out", str(tmp_path / str(changed))]) == 0
        rep = json.loads((tmp_path / str(changed) / "report.json").read_text())
        out = capsys.readouterr().out
        if changed:
            c = rep["change_point"]
            assert c["error"] == "rises" and 55.0 <= c["at_s"] <= 65.0
            assert "error changes at about" in out and f"--from {c['at_s']:g}" in (tmp_path / "True" / "report.md").read_text()
        else:
            assert rep["change_point"] is None and "error changes" not in out


def test_a_model_far_off_keeps_a_finite_sum_of_squares():
    """A trial step of the least-squares fit to an unstable set (a beam 10^6 times lighter under a gravity
    torque 10^6 times larger) gives residuals held to RESIDUAL_CAP: their sum of squares, which least_squares
    takes as a dot product, stays finite (it overflowed, with a RuntimeWarning, before); a sane set is not
    touched."""
    case = make_case(131, "open_loop", 120.0, n_effects=1, n_groups=2)
    params = load_config(None).params
    win = Windows(case.data, params, 5.0, False, False)
    every = np.arange(win.starts.size)
    base = params.as_dict()
    wild = residuals(win, [], every, {"I1": np.array([base["I1"] * 1e-6]), "Mg": np.array([base["Mg"] * 1e6])}, 1)[0]
    assert np.all(np.isfinite(wild)) and np.max(np.abs(wild)) == RESIDUAL_CAP
    with np.errstate(over="raise"):
        assert np.isfinite(np.dot(wild, wild))
    sane = residuals(win, [], every, None, 1)[0]
    y = win.simulate([], 1, every)
    assert np.array_equal(sane, ((y - win.y_win[every][None]) / np.sqrt(win.energy)).reshape(-1))


def test_a_batch_row_is_the_simulation_alone_bit_for_bit():
    """The least-squares Jacobian takes its base point from the function's last evaluation instead of
    simulating it again in the batch: that is only the same fit if a row of a batch is computed exactly as
    the same parameters alone (parameter factors and an effect's parameter varied across the batch)."""
    from trms_sim.effects import DeadZone
    from trms_sim.params import default_params

    case = make_case(4, "open_loop", 60.0)
    win = Windows(case.data, default_params(), 5.0, False, False)
    windows = np.arange(len(win.starts))
    free = [("Mg",), ("a1", "b1"), ("T11",)]
    X = np.array([[0.1, -0.05, 0.2], [0.1001, -0.05, 0.2], [0.1, -0.0499, 0.2], [0.1, -0.05, 0.2001]])
    threshold = np.array([0.2, 0.2, 0.2, 0.2001])
    base = default_params().as_dict()
    batch = residuals(win, [DeadZone("main", threshold)], windows, overrides(base, free, X), 4)
    for i in range(4):
        alone = residuals(win, [DeadZone("main", threshold[i:i + 1])], windows, overrides(base, free, X[i:i + 1]), 1)[0]
        assert np.array_equal(alone, batch[i])
    # and a fit with nothing continuous to fit (an input delay's whole samples are its grid's): the base point alone
    delay = next(c for c in candidates(case.data) if c.key == "input_delay:both")
    fit = lsq(win, [], windows, [], slots=[(delay, {"delay_s": 0.1})])
    assert fit.x.size == 0 and fit.effect_values == [{"delay_s": 0.1}] and fit.cost > 0


def test_a_fit_that_starts_at_a_bound_steps_its_jacobian_inside_it():
    """The least-squares Jacobian's forward step from a parameter at its upper bound would build an effect its
    constructor refuses (a thrust drift of 0.50005 per minute): it steps backwards there, and the fit stays within
    the bounds (truth-plant seed 267: a tail thrust gain tried as a drift that saturates, started at 0.48 per minute,
    raised there)."""
    from trms_sim.params import default_params

    case = make_case(4, "open_loop", 60.0)
    win = Windows(case.data, default_params(), 5.0, False, False)
    windows = np.arange(len(win.starts))
    drift = next(c for c in candidates(case.data) if c.key == "thrust_drift:main")
    fit = lsq(win, [], windows, [], slots=[(drift, {"drift_per_min": 0.5})])
    assert -0.5 <= fit.effect_values[0]["drift_per_min"] <= 0.5 and np.all(np.isfinite(fit.jac)), fit.effect_values


def test_members_that_share_an_input_effect_are_each_the_member_alone_bit_for_bit():
    """Members of a batch with the same input effects' parameters are given one row of voltages between them
    (windows.distinct_inputs): each member's residuals must be those of the member simulated alone, with the
    rotor parameters fixed and varied across the batch, and with repeated and distinct values in any order."""
    from trms_sim.effects import Backlash, InputDelay
    from trms_sim.params import default_params

    case = make_case(4, "open_loop", 60.0)
    win = Windows(case.data, default_params(), 5.0, False, False)
    windows = np.arange(len(win.starts))
    base = default_params().as_dict()
    width = np.array([0.1, 0.12, 0.1, 0.12, 0.1])
    delay = np.array([0.05, 0.05, 0.05, 0.03, 0.05])
    for free in ([("Mg",)], [("Mg",), ("T11",)]):
        X = np.linspace(-0.02, 0.03, 5 * len(free)).reshape(5, len(free))
        batch = residuals(win, [Backlash("main", width), InputDelay("tail", delay)], windows, overrides(base, free, X), 5)
        for i in range(5):
            alone = residuals(win, [Backlash("main", width[i:i + 1]), InputDelay("tail", delay[i:i + 1])], windows,
                              overrides(base, free, X[i:i + 1]), 1)[0]
            assert np.array_equal(alone, batch[i])


def test_a_fit_asked_again_is_remembered_exactly_and_given_as_a_copy(monkeypatch):
    """A least-squares or grid fit asked again with the same inputs on the same record is not simulated again and
    is the same to the last bit; one input differing by a bit is a new fit; what a caller changes in a result does
    not change what is remembered."""
    from trms_identification.diagnosis.fitting import exact, fit_grid
    from trms_sim import fastpath
    from trms_sim.params import default_params

    assert exact(0.0) != exact(-0.0) and exact(np.array([1.0, 2.0])) != exact(np.array([[1.0, 2.0]]))
    case = make_case(4, "open_loop", 60.0)
    win = Windows(case.data, default_params(), 5.0, False, False)
    windows = np.arange(len(win.starts))
    calls = []
    kernel = fastpath.batch_windows
    monkeypatch.setattr(fastpath, "batch_windows", lambda *a, **k: calls.append(1) or kernel(*a, **k))
    first = lsq(win, [], windows, [("Mg",)])
    n, x = len(calls), first.x.copy()
    first.x[0] += 1.0  # a caller's change
    again = lsq(win.at(default_params()), [], windows, [("Mg",)])  # a Windows derived from the same record
    assert len(calls) == n and np.array_equal(again.x, x) and np.array_equal(again.jac, first.jac) and again.cost == first.cost
    moved = lsq(win, [], windows, [("Mg",)], x0=np.array([np.nextafter(0.0, 1.0)]))
    assert len(calls) > n and moved.x.shape == (1,)
    dead = next(c for c in candidates(case.data) if c.key == "dead_zone:main")
    grid = fit_grid(win, dead, [], windows)
    n = len(calls)
    assert fit_grid(win, dead, [], windows) == grid and len(calls) == n


@pytest.mark.slow
def test_the_windows_signed_rank_test_gives_scipys_p_values():
    """Thirteen windows or fewer with a tie or a zero: the p-value is counted over every sign assignment in
    one array (scipy.stats.wilcoxon runs its permutation test there, one call per assignment); it must be
    SciPy's number exactly, else the selection would change."""
    from scipy import stats

    rng = np.random.default_rng(11)
    counted = 0
    for k in range(60):
        n = int(rng.integers(2, 11)) if k % 10 else 13
        d = [rng.integers(-3, 4, n).astype(float), rng.normal(size=n) * np.where(rng.random(n) < 0.3, 0.0, 1.0),
             np.round(rng.normal(size=n) * 3) / 7][k % 3]
        if not np.any(d != 0):
            continue
        ref = stats.wilcoxon(d, alternative="greater", zero_method="wilcox")
        assert paired_test(d) == (float(ref.statistic), float(ref.pvalue)), d
        counted += bool(np.any(d == 0) or np.unique(np.abs(d[d != 0])).size < np.count_nonzero(d))
    assert counted >= 40  # most draws take the counted path (ties or zeros), the rest SciPy's own


@pytest.mark.parametrize("counts", [2048, 4096])
def test_the_noise_of_an_encoders_record_is_not_counted_in_encoder_steps(counts):
    """An encoder's record (white noise, then rounding to its step q, now and then a sample that repeats the one
    before): the noise the residuals see is sqrt(sigma^2 + q^2 / 12). The median of the second differences is a
    whole number of steps there, and an estimate from it came in steps of 0.93 mrad (1.4826 q / sqrt(6) at 4096
    counts a turn); the estimate must follow sigma within a few per cent instead."""
    rng = np.random.default_rng(counts)
    q = 2 * np.pi / counts
    t = np.arange(0.0, 120.0, 0.01)
    motion = 0.3 * np.sin(0.7 * t) + 0.1 * np.sin(2.3 * t + 1.0)
    ratios = []
    for sigma in np.linspace(0.001, 0.006, 11):
        y = q * np.floor((motion + rng.normal(0.0, sigma, t.size)) / q + 0.5)
        late = np.flatnonzero(rng.random(t.size) < 0.003)
        y[late[late > 0]] = y[late[late > 0] - 1]
        ratios.append(noise_level(y) / np.hypot(sigma, q / np.sqrt(12.0)))
    assert 0.95 < min(ratios) and max(ratios) < 1.05, np.round(ratios, 3)


def test_a_change_is_judged_by_the_share_of_the_error_above_the_noise_it_removes():
    """With the cost the noise alone gives each output, a change's gain is its share of what a model can still
    explain (never counted on less than ABOVE_NOISE_MIN of the error); without, its share of the whole error."""
    before, after, floor = np.array([4.0, 1.0]), np.array([3.0, 1.0]), np.array([1.5, 0.5])
    assert gain(before, after) == pytest.approx(1.0 / 5.0)
    assert gain(before, after, floor) == pytest.approx(1.0 / 3.0)
    assert gain(before, after, np.array([4.0, 1.0])) == pytest.approx(1.0 / (ABOVE_NOISE_MIN * 5.0))  # at the noise
    per_window = np.array([[2.0, 0.5], [3.0, 0.5]])  # (windows, outputs): summed over the windows first
    assert gain(per_window, per_window * 0.5, floor) == pytest.approx(3.0 / 4.0)


def test_a_schedule_moves_the_parameters_of_its_windows_only():
    """A change within the record in the model (Windows' schedule): factors of 1 leave every window bit for bit as
    it was; a factor on the windows from the fifth on equals the parameter overridden there and the rest untouched;
    a rotor parameter or a wrong length is refused with the name."""
    from trms_sim.params import default_params

    case = make_case(4, "open_loop", 60.0)
    params = default_params()
    win = Windows(case.data, params, 5.0, False, False)
    n = win.starts.size
    every = np.arange(n)
    plain = win.simulate([], 1, every)
    same = Windows(case.data, params, 5.0, False, False, schedule={"Mg": np.ones(n)})
    assert np.array_equal(same.simulate([], 1, every), plain)
    jump = np.where(every < 4, 1.0, 1.3)
    moved = Windows(case.data, params, 5.0, False, False, schedule={"Mg": jump, "I1": jump})
    y = moved.simulate([], 2, every, overrides={"I1": np.array([params.I1, params.I1 * 0.9])})
    heavy = win.simulate([], 2, every, overrides={"Mg": np.full(2, params.Mg * 1.3), "I1": np.array([params.I1, params.I1 * 0.9]) * 1.3})
    light = win.simulate([], 2, every, overrides={"I1": np.array([params.I1, params.I1 * 0.9])})
    assert np.allclose(y[:, 4:], heavy[:, 4:], rtol=0, atol=1e-12) and np.allclose(y[:, :4], light[:, :4], rtol=0, atol=1e-12)
    assert not np.allclose(y[:, 4:], light[:, 4:])
    assert np.array_equal(moved.at(params).simulate([], 1, every), y[:1])  # the schedule goes with the windows
    for bad in ({"T11": np.ones(n)}, {"Mg": np.ones(n + 1)}, {"mass": np.ones(n)}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            Windows(case.data, params, 5.0, False, False, schedule=bad)
