"""The thesis's tuning study: FOMCON-style loops, the printed FOPID rows, the 48 tunings' rules."""

from __future__ import annotations

import json

import numpy as np
import pytest

from trms_control.study import fomcon_step, format_tables, main, printed_fopid_rows, recompute_printed_fopid, run_study
from trms_control.thesis_table import closed_loop_metrics, load_rows, models
from trms_control.tuning import THESIS_BOUNDS


def test_fomcon_loop_at_integer_orders_is_the_ideal_pid_loop():
    """lambda = mu = 1: the Oustaloup parts vanish and the loop is the thesis's IOPID loop (its Table 4.2 check)."""
    row = load_rows("elevation")[0]
    ref = closed_loop_metrics(models()["elevation"], row.kp, row.ki, row.kd)
    m, crit = fomcon_step(models()["elevation"], row.kp, row.ki, row.kd, 1.0, 1.0, 60.0, dt=0.001)
    assert m.overshoot == pytest.approx(ref.overshoot, rel=1e-3) and m.rise_time == pytest.approx(ref.rise_time, rel=1e-2)
    assert m.settling_time == pytest.approx(ref.settling_time, rel=1e-2) and crit["itae"] > 0


def test_fomcon_loop_with_fractional_orders_moves_the_response():
    plant = models()["azimuth"]
    base, _ = fomcon_step(plant, 0.005, 0.002, 0.006, 1.0, 1.0, 100.0)
    frac, _ = fomcon_step(plant, 0.005, 0.002, 0.006, 1.0, 0.6, 100.0)
    assert abs(frac.overshoot - base.overshoot) > 1.0  # a derivative of order 0.6 damps differently


def test_printed_fopid_rows_are_recomputed_with_the_assumption_said():
    rows = printed_fopid_rows("elevation")
    assert len(rows) == 12 and all(r.mu is None for r in rows)  # Table 4.3 lost mu
    out = recompute_printed_fopid("azimuth")
    assert len(out) == 12 and not any(r["mu_assumed"] for r in out)
    ga_iae = next(r for r in out if r["row"] == "GA-IAE")
    assert ga_iae["kd"] == 0.0992 and ga_iae["quoted_overshoot_pct"] == 10.0  # the "0.0.0992" read, and the text's figure
    assert all(np.isfinite(r["node_law"]["overshoot_pct"]) for r in out)


@pytest.mark.slow
def test_tuned_iopid_rows_score_at_least_the_thesis_gains_inside_its_box():
    """The thesis budgets (20 iterations; swarm 50, population 100): every IOPID row is at least as good as the printed
    gains under the same criterion and loop; where the printed gains lie outside the thesis's own bounds (Table 4.1),
    which the search may not leave, Nelder-Mead without the box (as the thesis's fminsearch) is."""
    study = run_study(modes=("iopid",))
    assert len(study["rows"]) == 24
    for r in study["rows"]:
        th = r["thesis"]
        inside = all(THESIS_BOUNDS[k][0] <= v <= THESIS_BOUNDS[k][1] for k, v in th["parameters"].items())
        ours, theirs = r["criteria"][r["criterion"]], th["criteria"][r["criterion"]]
        if inside:
            assert ours <= theirs * 1.001, (r["axis"], r["method"], r["criterion"], ours, theirs)
        assert all(THESIS_BOUNDS[k][0] <= v <= THESIS_BOUNDS[k][1] + 1e-12 for k, v in r["parameters"].items())
    outside = [r for r in study["rows"]
               if not all(THESIS_BOUNDS[k][0] <= v <= THESIS_BOUNDS[k][1] for k, v in r["thesis"]["parameters"].items())]
    assert {(r["axis"], r["method"]) for r in outside} == {("azimuth", "nm")}  # the thesis's fminsearch left the box
    for r in outside:
        ub = r["unbounded"]
        assert ub["at_most_theirs"] and ub["criteria"][r["criterion"]] <= r["thesis"]["criteria"][r["criterion"]]
        assert ub["evaluations"] <= 600 and all(v >= 0 for v in ub["parameters"].values())
    assert not any("unbounded" in r for r in study["rows"] if r not in outside)


@pytest.mark.slow
def test_study_writes_tables_json_and_figures(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--iterations", "1", "--population", "4", "--axes", "azimuth", "--quiet"]) == 0
    study = json.loads((tmp_path / "study.json").read_text())
    assert len(study["rows"]) == 24 and {r["mode"] for r in study["rows"]} == {"iopid", "fopid"}
    assert all("fomcon" in r for r in study["rows"] if r["mode"] == "fopid")
    text = (tmp_path / "study.md").read_text()
    assert "thesis Table 4.4" in text and "thesis Table 4.5" in text and "Printed FOPID rows recomputed" in text
    assert (tmp_path / "table_4_4_azimuth_iopid.png").stat().st_size > 10_000
    assert "24 tunings" in capsys.readouterr().out
    assert format_tables(study) == text


@pytest.mark.parametrize("args", [["--iterations", "0"], ["--population", "1"]])
def test_study_refuses_a_budget_that_is_no_search(args, capsys):
    assert main([*args, "--quiet"]) == 2
    assert "--iterations" in capsys.readouterr().err
