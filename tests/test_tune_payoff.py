"""What the diagnosis is worth for control: retuned on the diagnosed model, the loop does better on the true rig."""

from __future__ import annotations

from trms_bringup.studies.payoff import CASES, format_table, main, run_case


def test_gains_tuned_on_the_diagnosed_model_do_better_on_the_true_rig():
    case = next(c for c in CASES if c.name == "weak_main_rotor")
    r = run_case(case, iterations=10, population=20)
    assert "parameter main_thrust" in r["findings"]  # the diagnosis saw the record only, and named the cause
    nominal, extended = r["nominal_gains_on_true_plant"], r["extended_gains_on_true_plant"]
    assert extended["cost"] < 0.5 * nominal["cost"]  # the nominal gains overshoot on this rig; the retuned ones do not
    assert extended["overshoot_yaw_pct"] < nominal["overshoot_yaw_pct"]
    assert "main rotor thrust 20 % weaker" in format_table([r])


def test_an_unknown_case_is_refused_with_the_list(capsys):
    assert main(["--cases", "no_such_rig"]) == 2
    assert "heavy_beam" in capsys.readouterr().err
