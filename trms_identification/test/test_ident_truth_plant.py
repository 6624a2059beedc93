"""The diagnosis on records of a plant written apart from the project's model (truth_plant.py): a fixed subset of
the accuracy benchmark's cases, one test each (the truth drawn inside the test from the case's seed, the diagnosis
given the record only), and the checks that the truth plant is the spec's model where both are nominal and that
each of its effects does something."""

from __future__ import annotations

import numpy as np
import pytest
import truth_plant

from trms_identification.diagnosis import diagnose
from trms_sim import simulate


def test_the_truth_plant_agrees_with_the_model_where_both_are_nominal():
    """Two implementations written apart (each its own integrator and code) of the same equations: 120 s of held
    random voltages without noise, every state within integration error (friction smoothed over 1 mrad/s here)."""
    exp = truth_plant.Experiment("open_loop", 120.0, 0.0, 1, quantum_rad=0.0, late_probability=0.0, rates=False)
    data, states = truth_plant.record(truth_plant.Rig(), exp)
    ours = simulate(data.u, 0.01, substeps=4).x[:-1]
    assert np.max(np.abs(ours[:, 0] - states[:, 0])) < 1e-3  # pitch, rad
    assert np.max(np.abs(ours[:, 2] - states[:, 2])) < 5e-3  # yaw, rad (it integrates)
    assert np.max(np.abs(ours[:, 4:] - states[:, 4:])) < 1e-6  # rotor and cross-filter states


@pytest.mark.parametrize("kind", truth_plant.KINDS)
def test_each_effect_of_the_truth_plant_changes_the_record(kind):
    rng = np.random.default_rng(5)
    effect = truth_plant.draw_effect(rng, kind, 120.0)
    exp = truth_plant.Experiment("open_loop", 120.0, 0.0, 2, quantum_rad=0.0, late_probability=0.0)
    plain, _ = truth_plant.record(truth_plant.Rig(), exp)
    changed, _ = truth_plant.record(truth_plant.Rig(effects=[effect]), exp)
    assert np.max(np.abs(changed.y - plain.y)) > 0.01, f"{kind} {effect.values}"


def test_a_rig_changed_during_the_record_changes_there():
    rig = truth_plant.Rig(change_at_s=60.0, change={"Mg": 1.4})
    exp = truth_plant.Experiment("open_loop", 120.0, 0.0, 3, quantum_rad=0.0, late_probability=0.0)
    plain, _ = truth_plant.record(truth_plant.Rig(), exp)
    changed, _ = truth_plant.record(rig, exp)
    before, after = plain.t < 60.0, plain.t > 61.0
    assert np.array_equal(changed.y[before], plain.y[before]) and np.max(np.abs(changed.y[after] - plain.y[after])) > 0.05


def test_a_causes_trace_is_what_the_truth_plant_makes_of_it_in_the_record():
    """The benchmark's measure of what a record shows of a cause (truth_plant.trace): the true rig's windowed replay
    is the record's own states, a stop the beam never reaches leaves none, a weaker main rotor one in every window
    on the pitch."""
    stop = truth_plant.TruthEffect("yaw_stopper", "yaw", {"limit_rad": 8.0, "contact_stiffness": 20.0, "contact_damping": 0.8})
    rig = truth_plant.Rig(factors={"a1": 0.8, "b1": 0.8}, effects=[stop])
    exp = truth_plant.Experiment("closed_loop", 60.0, 0.002, 4)
    data, states = truth_plant.record(rig, exp)
    case = truth_plant.Case(4, "mixed", rig, exp, data, states)
    n_win = 500
    starts = np.arange(0, states.shape[0] - n_win + 1, n_win)
    y = np.zeros((starts.size, n_win, 2))
    truth_plant._replay(*truth_plant._rows(rig), np.ascontiguousarray(data.u, dtype=float), states, starts, n_win, y)
    at = starts[:, None] + np.arange(n_win)[None, :]
    assert np.array_equal(y[..., 0], states[at, 0]) and np.array_equal(y[..., 1], states[at, 2])
    assert np.max(np.abs(states[:, 2])) < 8.0  # the stop is never met
    unmet = truth_plant.trace(case, ("yaw_stopper", "yaw"))
    assert unmet["rms_noise"] == {"pitch": 0.0, "yaw": 0.0} and unmet["windows"] == {"pitch": 0, "yaw": 0}, unmet
    weak = truth_plant.trace(case, ("parameter", "main"))
    assert weak["windows"]["pitch"] == weak["n_windows"] == 12 and weak["rms_noise"]["pitch"] > 10.0, weak


#: Seeds of the benchmark's cases that CI runs (benchmarks/bench_diagnosis_accuracy.py draws the same cases), and the
#: ones the diagnosis gets wrong today, with why. 0: a yaw friction that a yaw stop takes in until a term replaces the
#: stop; 4: a heavier beam from 72 s on, which a thrust drift imitates; 14: a stiffening cable and a yaw friction
#: 11 % high, which a yaw stop and a term stood in for until the term gave way to the group; 31: a mass put on the
#: beam at 46 s of a 90 s closed-loop record (its gravity and inertia up together) beside a pitch inertia 7 % high
#: throughout, found once the change is in the model; 24: a tail dead zone and a yaw stop in closed loop, the stop
#: changing two validation windows only once a yaw friction beside it went (kept by the test over both folds); 22:
#: gravity 15 % and the pitch inertia 10 % low in 90 s of closed loop, which neither group explains alone (the pair);
#: 27: a yaw inertia 6 % low beside a main thrust drift, 8 % of the whole error and 11 % of what is above the noise;
#: 2: a main thrust that saturates down by 12 % (time constant 234 s) over 120 s beside a stiffening cable, the drift
#: hidden in selection by the cable's gyroscopic echo on the pitch until the cable's cube came in as a phi^3 term,
#: then tried again beside it (selection.readmit with effects); 15: a pitch friction 22 % high beside a cable that
#: stiffens, tried again once the cable's phi^3 term had moved the pitch's error (core.READMIT_ECHO); 288 (of the
#: held-out set 240-419, the record the change was made from): a pitch friction 28 % high beside a pitch sensor's
#: offset and a weaker tail rotor, accepted over both folds and then dropped by the elimination's test over the
#: validation windows alone (selection.eliminate); 389 (of the same set, the record the next change was made from):
#: a clean closed-loop record whose pitch rate column is 26 ms late, named a main thrust 3 % high from it (the pitch
#: now starts from its angle: windows.RATE_FROM_ANGLE_IF_LATE); 417: a heavier beam from 52 s on beside a pitch
#: friction 20 % low, the friction found once the two windows beside the change are judged on neither side
#: (core.beside_change); 325: a beam 15 % heavier in gravity and inertia, named as its equivalent (a main rotor 12 %
#: weaker, less pitch friction: truth_plant.equivalent); 373: a heavier beam from 75 s on (gravity x 1.39, inertia x
#: 1.14) beside a pitch sensor's offset, located as the beam's load once the splits that pass are compared refined
#: (change._refined_cost; the gravity alone's finer grid had won, and a main thrust drift took the inertia's part);
#: 318: a main rotor 21 % up with a time constant of 144 s beside a heavier beam from 129 s on, named a drift that
#: saturates where it had been a main thrust gain (selection.saturating_drift tries a gain alone); 255: a yaw stop the
#: beam met in three windows, vouched for by them over both folds (statistics.few_windows_vouch; found nothing before);
#: 282: a yaw inertia 17 % high beside a tail rotor's backward gain at 0.56 in 90 s of closed loop, accepted over both
#: folds (p = 0.042) and then dropped by the elimination's second test at half the level (p = 0.025), which left the
#: yaw at seven times its noise (selection.eliminate: at the full level where an item brings down an output that lags
#: without it).
SUBSET = (0, 2, 3, 4, 6, 11, 14, 15, 22, 24, 27, 31, 255, 282, 288, 318, 325, 373, 389, 417)
KNOWN_MISSES: dict[int, str] = {}


def _cases():
    for seed in SUBSET:
        marks = [pytest.mark.suite]
        if seed in KNOWN_MISSES:
            marks.append(pytest.mark.xfail(strict=True, reason=KNOWN_MISSES[seed]))
        yield pytest.param(seed, marks=marks, id=f"seed-{seed}")


@pytest.mark.parametrize("seed", list(_cases()))
def test_the_diagnosis_names_the_causes_of_an_independent_rig(seed, record_property):
    case = truth_plant.draw_case(seed)
    d = diagnose(case.data)  # sees the data only
    result = truth_plant.judge(case, d)
    rows = [(key.split(":")[0], key.split(":")[0] if how == "right" else "none") for key, how in result["causes"].items()]
    rows += [("(extra)", key.split(":")[0]) for key in result["false"]]
    record_property("truth_plant", {"suite": case.kind, "seed": seed, "ok": result["right"], "rows": rows, "verdict": d.verdict})
    print(f"seed {seed} ({case.kind}): {case.describe()} -> {d.verdict} {[(f.effect, f.channel) for f in d.findings]}")
    assert result["right"] and result["honest"], f"{case.describe()}: {result}"


def test_the_pitch_starts_from_its_angle_where_the_rate_column_is_late_and_fitted_rates_take_the_rest(monkeypatch):
    """On a record of the truth plant that carries the rig's rates (differences through its filter: late, and
    noisier than the angle), the windows at the rig's true parameters are many times the noise off where they start
    from the rate column: each window starts from a wrong rate. The column is found late (some 25 ms), so the pitch
    starts from its angle's derivative and is within three times the noise's cost; the yaw, from its column, is not.
    With each window's initial rates fitted (``fit_rates``) both are within twice the noise's cost; off, no
    sensitivity is taken (the windows simulate as before)."""
    import dataclasses

    from trms_identification.diagnosis import windows
    from trms_identification.diagnosis.windows import Windows, rate_lag_s
    from trms_sim.params import default_params

    rig = truth_plant.Rig(factors={"B1psi": 1.1, "B2psi": 1.1, "T11": 0.8})
    exp = truth_plant.Experiment("closed_loop", 180.0, 0.0012, 176, quantum_rad=2 * np.pi / 2048, rates=True)
    data, _ = truth_plant.record(rig, exp)
    nominal = default_params()
    true = dataclasses.replace(nominal, **{k: getattr(nominal, k) * v for k, v in rig.factors.items()})
    sigma = float(np.hypot(exp.noise_rad, exp.quantum_rad / np.sqrt(12)))  # the noise and the encoder's rounding

    def ratios(fit: bool) -> np.ndarray:
        win = Windows(data, nominal, 5.0, False, False, fit_rates=fit)
        every = np.arange(win.starts.size)
        at_truth = win.at(true)
        floor = win.noise_costs(every, {"pitch": sigma, "yaw": sigma})
        assert (win.rate_sensitivity is None) is not fit
        return at_truth.output_costs(at_truth.simulate([], 1, every), every)[0] / floor

    assert 0.015 < rate_lag_s(data, 0) < 0.04 and 0.015 < rate_lag_s(data, 1) < 0.04
    assert Windows(data, nominal, 5.0, False, False).rate_source == {"pitch": "angle", "yaw": "column"}
    default, fitted = ratios(False), ratios(True)
    assert default[0] < 3.0 and default[1] > 8.0 and np.all(fitted < 2.0), (default, fitted)
    monkeypatch.setattr(windows, "RATE_FROM_ANGLE_IF_LATE", ())  # the pitch from its late column
    assert ratios(False)[0] > 8.0


def test_a_rig_with_the_pitch_scaled_by_one_factor_gives_the_same_record():
    """Why the judge compares up to the pitch's common factor (truth_plant.PITCH_SCALE): a beam 15 % heavier in gravity
    and inertia takes, with the same voltages, the record of a main rotor 13 % weaker with 13 % less pitch friction."""
    heavier = truth_plant.Rig(factors={"I1": 1.14, "Mg": 1.15})
    exp = truth_plant.Experiment("open_loop", 60.0, 0.0, 6, quantum_rad=0.0, late_probability=0.0, rates=False)
    _, x = truth_plant.record(heavier, exp)
    _, x_eq = truth_plant.record(truth_plant.scaled(heavier, 1 / 1.145), exp)
    _, x_light = truth_plant.record(truth_plant.Rig(factors={"I1": 1.14}), exp)
    assert np.max(np.abs(x_eq - x)) < 1e-9 < 0.01 < np.max(np.abs(x_light[:, 0] - x[:, 0]))


def test_the_judge_counts_the_equivalent_rig_only_with_its_values():
    """A diagnosis that names the heavier beam's equivalent (a weaker main rotor, less pitch friction, the values
    within 10 %) is right, with the factor said; the same groups at values no equivalent rig has are not, nor is a
    main thrust named beside the beam's own groups."""
    from types import SimpleNamespace as NS

    rig = truth_plant.Rig(factors={"I1": 1.14, "Mg": 1.15})
    exp = truth_plant.Experiment("closed_loop", 60.0, 0.002, 7)
    data, states = truth_plant.record(rig, exp)
    case = truth_plant.Case(7, "parameters", rig, exp, data, states)
    nom = truth_plant.NOMINAL

    def diagnosis(**factors):
        groups = {"main": ("a1", "b1"), "friction": ("B1psi", "B2psi"), "gravity": ("Mg",), "inertia": ("I1",)}
        findings = [NS(effect="parameter", channel="main" if g == "main" else "pitch", group=g,
                       parameters={n: {"value": nom[n] * f} for n in groups[g]}) for g, f in factors.items()]
        return NS(findings=findings, verdict="explained", rms_extended_rad={"pitch": 0.002, "yaw": 0.002},
                  noise_rad={"pitch": 0.002, "yaw": 0.002}, change=None)

    own = truth_plant.judge(case, diagnosis(gravity=1.15, inertia=1.14))
    assert own["right"] and own["gauge"] == 1.0
    eq = truth_plant.judge(case, diagnosis(main=0.88, friction=0.87))
    assert eq["right"] and abs(eq["gauge"] - 0.88) < 0.02
    assert not truth_plant.judge(case, diagnosis(main=0.7, friction=0.87))["right"]
    beside = truth_plant.judge(case, diagnosis(main=0.88, gravity=1.15, inertia=1.14))
    assert not beside["right"] and beside["false"] == ["parameter:main"]


def test_the_judge_takes_a_stiffening_cables_linear_equivalent_where_no_cube_is_named():
    """A cable that stiffens (``-k e - k3 e^3``) named as a linear cable has the stiffness of the line that fits its
    torque best over the record's yaw, not k (truth-plant seeds 316 and 351: found within 9 % and 1 % of it, 73 % and
    30 % above k); beside the cube named as a term it is k again."""
    from types import SimpleNamespace as NS

    cable = truth_plant.TruthEffect("yaw_cable", "yaw", {"stiffness": 0.08, "stiffening": 0.024, "rest_rad": 0.1},
                                    {"stiffness_nm_per_rad": 0.08})
    rig = truth_plant.Rig(effects=[cable])
    exp = truth_plant.Experiment("open_loop", 60.0, 0.002, 7)
    data, states = truth_plant.record(rig, exp)
    case = truth_plant.Case(7, "effects", rig, exp, data, states)
    e = states[:, 2] - 0.1
    line = 0.08 + 0.024 * np.mean(e ** 4) / np.mean(e ** 2)
    assert line > 1.3 * 0.08  # the record's yaw goes far enough for the two to differ beyond the tolerance

    def judged(stiffness, cube=False):
        findings = [NS(effect="yaw_cable", channel="yaw", group="",
                       parameters={"stiffness_nm_per_rad": {"value": stiffness}, "rest_rad": {"value": 0.1}})]
        if cube:
            findings.append(NS(effect="term", channel="yaw", group="", parameters={"phi^3": {"value": -0.024}}))
        d = NS(findings=findings, verdict="explained", rms_extended_rad={"pitch": 0.002, "yaw": 0.002},
               noise_rad={"pitch": 0.002, "yaw": 0.002}, change=None)
        j = truth_plant.judge(case, d)
        assert j["right"], j
        return j["parameters_ok"]

    assert judged(1.05 * line) and not judged(0.08)
    assert judged(0.08, cube=True) and not judged(line, cube=True)


@pytest.mark.suite
def test_a_drift_that_saturates_is_one_cause_and_a_rotor_weaker_from_the_start_beside_a_drift_two():
    """A main rotor warming up, 30 % down with a time constant of 120 s over a 180 s closed-loop record, is a line and
    a constant over the record: named one drift that saturates (its initial slope and time constant found), not a
    linear drift beside a main thrust gain. A main rotor 12 % weak from the start beside a drift that hardly
    saturates (time constant 1000 s) keeps its thrust gain: a drift starts from the nominal thrust."""
    exp = truth_plant.Experiment("closed_loop", 180.0, 0.002, 7)

    texts = {}

    def named(rig):
        data, _ = truth_plant.record(rig, exp)
        d = diagnose(data)  # sees the data only
        texts.update({(f.effect, f.channel): f.evidence for f in d.findings})
        return {(f.effect, f.channel): {k: v["value"] for k, v in f.parameters.items()} for f in d.findings}

    warm = truth_plant.TruthEffect("thrust_drift", "main", {"loss": -0.3, "time_constant_s": 120.0})
    found = named(truth_plant.Rig(effects=[warm]))
    assert set(found) == {("thrust_drift", "main")}, found
    assert "levelling off with a time constant of" in texts[("thrust_drift", "main")], texts
    drift = found[("thrust_drift", "main")]
    assert abs(drift["drift_per_min"] / (-0.3 / 120.0 * 60.0) - 1.0) < 0.1, drift  # the slope at the start, 1/min
    assert abs(60.0 / drift["saturation_per_min"] / 120.0 - 1.0) < 0.2, drift  # its time constant, s
    slow = truth_plant.TruthEffect("thrust_drift", "main", {"loss": -0.5, "time_constant_s": 1000.0})
    found = named(truth_plant.Rig(factors={"a1": 0.88, "b1": 0.88}, effects=[slow]))
    assert set(found) == {("thrust_drift", "main"), ("parameter", "main")}, found
    assert abs(found[("parameter", "main")]["a1"] / truth_plant.NOMINAL["a1"] - 0.88) < 0.03, found


def test_a_drift_in_a_gains_place_must_be_resolved_by_the_record():
    """A drift that saturates replaces a thrust gain alone only where the record resolves it: a slope at its bound
    or a time constant at its shortest is a gain with a ramp at the start (truth-plant seeds 363 and 333, rotors
    30 % and 9 % strong from the start), and a mean slope over the record within the drift's detection limit
    (0.02 per minute) is no drift the record shows (seed 287: 0.0201 per minute at the start, 0.016 on average)."""
    from trms_identification.diagnosis.candidates import Candidate
    from trms_identification.diagnosis.model import Selected
    from trms_identification.diagnosis.selection import _resolved_drift
    from trms_sim.effects import SaturatingThrustDrift

    cand = Candidate(SaturatingThrustDrift, "main", {})
    t = np.arange(0.0, 240.0 + 1e-9, 0.01)

    def resolved(slope, saturation):
        return _resolved_drift(Selected.of(cand, {"drift_per_min": slope, "saturation_per_min": saturation}), t)

    assert resolved(0.139, 1.41)  # seed 318's fit: 0.139 per minute at the start, a time constant of 42 s
    assert not resolved(0.5, 1.82)  # the slope at its bound
    assert not resolved(0.36, 5.98)  # the time constant at its shortest (10 s)
    assert not resolved(-0.0201, 0.5)  # beyond the limit at the start, 0.0087 per minute over the record
    assert resolved(-0.06, 0.5)  # 0.026 per minute over the record
